"""Ride and road-holding metrics of recorded signals (SI), and of the simulator's running sums.

Definitions (sampled at a constant rate, rectangle rule, as the simulator accumulates them):

* suspension travel: deflection ``s = z_s - z_u`` from static; RMS and maximum |s|;
* end-stop hits: entries into the bump (``s < -bump``) or rebound (``s > rebound``) range;
* dynamic tyre load: RMS of ``F_tyre - F_static`` over ``F_static``;
* lift-off fraction: share of samples with zero tyre force;
* crest factor: peak over RMS of the W_k-weighted acceleration, 0 for a weighted acceleration
  that is identically zero (no peaks; ISO 2631-1's basic method applies).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .iso2631 import rms, vibration_dose_value, weighted_acceleration


def end_stop_hits(deflection_m: ArrayLike, bump_travel_m: float, rebound_travel_m: float):
    """(bump hits, rebound hits): entries into each stop's range over the last axis."""
    s = np.asarray(deflection_m, dtype=np.float64)
    counts = []
    for inside in (s < -bump_travel_m, s > rebound_travel_m):
        entering = inside[..., 1:] & ~inside[..., :-1]
        counts.append(entering.sum(axis=-1) + inside[..., 0])
    return counts[0], counts[1]


def _crest_factor(peak: np.ndarray, rms_value: np.ndarray) -> np.ndarray:
    """peak / RMS, 0 where the RMS is 0 (where 0/0 would give NaN)."""
    peak, rms_value = np.broadcast_arrays(np.asarray(peak, float), np.asarray(rms_value, float))
    return np.divide(peak, rms_value, out=np.zeros(peak.shape), where=rms_value > 0)


def ride_metrics_from_signals(
    body_accel_m_s2: ArrayLike,
    deflection_m: ArrayLike,
    tire_force_n: ArrayLike,
    static_tire_load_n: float,
    sample_rate_hz: float,
    bump_travel_m: float,
    rebound_travel_m: float,
) -> dict[str, np.ndarray]:
    """Comfort, travel and road-holding metrics of recorded signals (last axis = time)."""
    accel = np.asarray(body_accel_m_s2, dtype=np.float64)
    weighted = weighted_acceleration(accel, sample_rate_hz)
    s = np.asarray(deflection_m, dtype=np.float64)
    force = np.asarray(tire_force_n, dtype=np.float64)
    bump, rebound = end_stop_hits(s, bump_travel_m, rebound_travel_m)
    return {
        "weighted_rms_accel": rms(weighted),
        "rms_body_accel": rms(accel),
        "vdv": vibration_dose_value(weighted, sample_rate_hz),
        "crest_factor": _crest_factor(np.max(np.abs(weighted), axis=-1), rms(weighted)),
        "rms_suspension_travel": rms(s),
        "max_suspension_travel": np.max(np.abs(s), axis=-1),
        "bump_stop_hits": bump,
        "rebound_stop_hits": rebound,
        "rms_dynamic_tire_load_ratio": rms(force - static_tire_load_n) / static_tire_load_n,
        "tire_liftoff_fraction": np.mean(force <= 0.0, axis=-1),
    }


def ride_metrics_from_sums(sums) -> dict[str, np.ndarray]:
    """The same metrics from the simulator's running sums (``RunSums``)."""
    t = sums.duration_s
    a_w = np.sqrt(sums.sum_weighted_accel_sq / t)
    return {
        "weighted_rms_accel": a_w,
        "rms_body_accel": np.sqrt(sums.sum_body_accel_sq / t),
        "vdv": np.sqrt(np.sqrt(sums.sum_weighted_accel_4)),
        "crest_factor": _crest_factor(sums.max_weighted_accel, a_w),
        "rms_suspension_travel": np.sqrt(sums.sum_deflection_sq / t),
        "max_suspension_travel": sums.max_deflection,
        "bump_stop_hits": sums.bump_stop_hits,
        "rebound_stop_hits": sums.rebound_stop_hits,
        "rms_dynamic_tire_load_ratio": np.sqrt(sums.sum_dynamic_tire_load_sq / t)
        / sums.static_tire_load_n,
        "tire_liftoff_fraction": sums.liftoff_time_s / t,
    }
