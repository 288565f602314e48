"""Energy metrics: mean powers of each flow and the closure of the energy ledger.

Ledger of a quarter car over a run (all in J):

    road input = Δ(mechanical energy) + tyre damping + end-stop damping + damper
                 + harvested + copper + threshold + friction

where the mechanical energy is kinetic (masses and the absorber's rotor train) plus potential
(spring, gravity, tyre, stops) plus the armature's magnetic energy. The error is reported
relative to the road's energy throughput ``∫ |P_road| dt``.
"""

from __future__ import annotations

import numpy as np

DISSIPATIONS = (
    "tire_damping", "end_stop_damping", "damper", "harvested", "copper", "threshold", "friction",
)  # fmt: skip
ABSORBER_FLOWS = ("damper", "harvested", "copper", "threshold", "friction")


def energy_metrics_from_sums(sums) -> dict[str, np.ndarray]:
    """Mean powers (W) and the relative ledger error from the simulator's ``RunSums``."""
    t = sums.duration_s
    e = sums.energies_j
    dissipated = sum(e[name] for name in DISSIPATIONS)
    residual = e["road_input"] - sums.mechanical_energy_change_j - dissipated
    out = {
        "harvested_energy_j": e["harvested"],
        "mean_harvested_power_w": e["harvested"] / t,
        "mean_input_power_w": e["road_input"] / t,
        "mean_absorber_power_w": sum(e[name] for name in ABSORBER_FLOWS) / t,
        "energy_balance_error": np.abs(residual) / sums.road_energy_throughput_j,
    }
    for name in DISSIPATIONS:
        if name != "harvested":
            out[f"mean_{name}_loss_w"] = e[name] / t
    out["mean_battery_power_w"] = sums.battery_energy_j / t
    out["battery_state_of_charge"] = sums.battery_soc
    out["curtailed_energy_j"] = sums.curtailed_energy_j
    return out
