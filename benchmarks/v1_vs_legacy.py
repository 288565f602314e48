"""The v1 RSA against the legacy vehicle preset on classes B-D (docs/physics.md §8.2's table).

    python benchmarks/v1_vs_legacy.py [--duration 120] [--seeds 4]

Each preset on its corner (`vehicle` on `passenger`, `vehicle_v1` on `passenger_v1`) at its
nominal load, 20 m/s, through `simulate` with road seeds 0..seeds-1 (the same roads for both):
means over the seeds of a_w, net harvest, absorbed power, their ratio and v1's main losses.
"""

from __future__ import annotations

import argparse

import numpy as np

from regen_suspension.studies.simulate import SimulateSpec, simulate

CASES = (("vehicle", "passenger"), ("vehicle_v1", "passenger_v1"))
KEYS = (
    "weighted_rms_accel", "mean_harvested_power_w", "mean_absorber_power_w",
    "mean_friction_loss_w", "mean_converter_loss_w", "mean_copper_loss_w",
)  # fmt: skip


def run(road_class: str, preset: str, vehicle: str, duration_s: float, seeds: int) -> dict:
    rows = [
        simulate(
            SimulateSpec(rsa_preset=preset, vehicle=vehicle, road_class=road_class,
                         speed_m_s=20.0, duration_s=duration_s, seed=seed),
            record=False,
        ).metrics
        for seed in range(seeds)
    ]  # fmt: skip
    return {key: float(np.mean([r[key] for r in rows])) for key in KEYS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    print("| class | a_w legacy → v1 (m/s²) | harvest (W) | absorbed (W) | harvested / absorbed "
          "| v1 losses (W): friction+drag / converter / copper |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for road_class in "BCD":
        old, new = (run(road_class, p, v, args.duration, args.seeds) for p, v in CASES)

        def pair(key, fmt, a=old, b=new):
            return f"{a[key]:{fmt}} → {b[key]:{fmt}}"

        ratio = [m["mean_harvested_power_w"] / m["mean_absorber_power_w"] for m in (old, new)]
        losses = " / ".join(f"{new[k]:.1f}" for k in KEYS[3:])
        print(f"| {road_class} | {pair('weighted_rms_accel', '.3f')} | "
              f"{pair('mean_harvested_power_w', '.1f')} | {pair('mean_absorber_power_w', '.1f')} "
              f"| {ratio[0]:.2f} → {ratio[1]:.2f} | {losses} |")  # fmt: skip


if __name__ == "__main__":
    main()
