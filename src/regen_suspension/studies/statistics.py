"""The statistics every study reports: means with 95 % t-intervals over road seeds, paired
differences on the same roads, the fixed-load optimum located in a sweep, and the convex front
of comfort against harvest that a weighted reward picks from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..numerics import portable_math as pm


def student_t_cdf_central(t: float, dof: int) -> float:
    """P(|T| <= t) for Student's t with ``dof`` (integer) degrees of freedom, by the finite
    sums of Abramowitz & Stegun 26.7.3-4 in θ = atan(t / sqrt(dof)): even dof need only
    sqrt (sin θ and cos θ are algebraic in t), odd dof one portable atan."""
    if t <= 0.0:
        return 0.0
    denominator = dof + t * t
    sin, cos2 = t / math.sqrt(denominator), dof / denominator
    term, total = 1.0, 1.0
    if dof % 2 == 0:  # sin θ (1 + cos²θ/2 + 1·3 cos⁴θ/(2·4) + ...)
        for k in range(1, dof // 2):
            term *= cos2 * (2 * k - 1) / (2 * k)
            total += term
        return sin * total
    theta = pm.atan(t / math.sqrt(dof))
    if dof == 1:
        return 2.0 * theta / pm.PI
    cos = math.sqrt(cos2)  # (2/π)(θ + sin θ cos θ (1 + 2 cos²θ/3 + 2·4 cos⁴θ/(3·5) + ...))
    for k in range(1, (dof - 1) // 2):
        term *= cos2 * (2 * k) / (2 * k + 1)
        total += term
    return 2.0 / pm.PI * (theta + sin * cos * total)


def student_t_quantile(probability: float, dof: int) -> float:
    """The ``probability`` quantile (> 0.5) of Student's t with integer ``dof``: the root of
    the central CDF by bisection to the last bit, the same on every host (scipy's comes
    through the C library's functions)."""
    if not (0.5 < probability < 1.0) or dof < 1 or int(dof) != dof:
        raise ValueError(f"student_t_quantile needs 0.5 < p < 1 and an integer dof >= 1; got "
                         f"p={probability}, dof={dof}")  # fmt: skip
    central = 2.0 * probability - 1.0
    low, high = 0.0, 1.0
    while student_t_cdf_central(high, int(dof)) < central:
        high *= 2.0
    while True:
        middle = 0.5 * (low + high)
        if middle in (low, high):
            return high
        if student_t_cdf_central(middle, int(dof)) < central:
            low = middle
        else:
            high = middle


def _half_width(values: np.ndarray) -> float:
    """Half the 95 % t-interval of the mean of ``values`` (NaN for fewer than two)."""
    n = values.size
    if n < 2:
        return math.nan
    return float(student_t_quantile(0.975, n - 1) * values.std(ddof=1) / math.sqrt(n))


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
    x0, x1, x2 = (pm.log(float(c)) for c in damping[j - 1 : j + 2])
    y0, y1, y2 = (float(v) for v in a_w[j - 1 : j + 2])
    # the parabola through the three points (divided differences): y = y0 + d1 (x - x0) +
    # a (x - x0)(x - x1), its vertex at x = (x0 + x1)/2 - d1 / (2a)
    d1 = (y1 - y0) / (x1 - x0)
    a = ((y2 - y1) / (x2 - x1) - d1) / (x2 - x0)
    if a <= 0:  # ties (flat): no vertex
        return float(damping[j])
    vertex = pm.exp(0.5 * (x0 + x1) - d1 / (2.0 * a))
    return float(min(max(vertex, damping[j - 1]), damping[j + 1]))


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
