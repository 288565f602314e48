"""The statistics every study reports: means with 95 % t-intervals over road seeds, paired
differences on the same roads, and the fixed-load optimum located in a sweep."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats


def _half_width(values: np.ndarray) -> float:
    """Half the 95 % t-interval of the mean of ``values`` (NaN for fewer than two)."""
    n = values.size
    if n < 2:
        return math.nan
    return float(stats.t.ppf(0.975, n - 1) * values.std(ddof=1) / math.sqrt(n))


def confidence(values: np.ndarray) -> dict[str, Any]:
    """Mean and the 95 % t-interval of the mean over the seeds."""
    values = np.asarray(values, dtype=np.float64)
    mean, half = float(values.mean()), _half_width(values)
    return {"mean": mean, "ci95": [mean - half, mean + half]}


def paired_change(base: np.ndarray, other: np.ndarray) -> dict[str, float]:
    """Mean relative change (%) of ``other`` against ``base`` on the same roads (per road,
    then averaged) with the half width of its 95 % t-interval."""
    change = 100.0 * (np.asarray(other) / np.asarray(base) - 1.0)
    return {"mean_pct": float(change.mean()), "ci95_pct": _half_width(change)}


def paired_difference(base: np.ndarray, other: np.ndarray) -> dict[str, float]:
    """Mean difference ``other - base`` on the same roads with its 95 % half width."""
    difference = np.asarray(other) - np.asarray(base)
    return {"mean": float(difference.mean()), "ci95": _half_width(difference)}


def best_damping(damping: np.ndarray, a_w: np.ndarray) -> float:
    """The damping (N s/m) of least a_w: the vertex of a parabola in log damping through the
    sweep's best point and its neighbours, kept between them (the best point itself at an
    end of the sweep or next to a zero damping, an open circuit, which has no logarithm)."""
    j = int(np.argmin(a_w))
    if j in (0, len(a_w) - 1) or damping[j - 1] <= 0:
        return float(damping[j])
    x = np.log(damping[j - 1 : j + 2])
    a, b, _ = np.polyfit(x, a_w[j - 1 : j + 2], 2)
    if a <= 0:  # ties (flat): no vertex
        return float(damping[j])
    return float(np.clip(np.exp(-b / (2 * a)), damping[j - 1], damping[j + 1]))
