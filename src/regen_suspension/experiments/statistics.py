"""The statistics every study reports: means with 95 % t-intervals over road seeds, paired
differences on the same roads, the fixed-load optimum located in a sweep, and the convex front
of comfort against harvest that a weighted reward picks from."""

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


def lower_hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The lower convex hull of a_w² over harvest, (a_w², P) points by rising harvest: the
    points a linear reward ``-a_w² + w P`` can pick for some w >= 0 (a monotone chain)."""
    hull: list[tuple[float, float]] = []
    for a2, p in sorted(points, key=lambda q: (q[1], q[0])):
        while len(hull) >= 2:
            (a0, p0), (a1, p1) = hull[-2], hull[-1]
            if (a1 - a0) * (p - p0) >= (a2 - a0) * (p1 - p0):  # hull[-1] above the chord
                hull.pop()
            else:
                break
        hull.append((a2, p))
    # only the rising part: a point past the least a_w² with less harvest is never chosen
    start = min(range(len(hull)), key=lambda k: hull[k][0])
    return hull[start:]


def weight_range(hull: list[tuple[float, float]], harvest_w: float) -> tuple[float, float]:
    """The energy weights that make the first hull vertex with at least ``harvest_w`` the
    reward's optimum: between the slopes of its two edges."""
    k = next(k for k, (_, p) in enumerate(hull) if p >= harvest_w)
    slope = lambda i: (hull[i + 1][0] - hull[i][0]) / (hull[i + 1][1] - hull[i][1])  # noqa: E731
    low = slope(k - 1) if k > 0 else 0.0
    high = slope(k) if k + 1 < len(hull) else float("inf")
    return low, high
