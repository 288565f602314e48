"""The exchange rate of comfort for harvest along the semi-active front: the energy weight of the
env v1 reward (``envs/quarter_car_rsa_v1.yaml``, docs/control.md).

    python benchmarks/reward_exchange_rate.py [--seeds 6] [--duration 60]

On the tuning roads (``default_rng(1000 + s)``, class C at 20 m/s, ``vehicle_v1`` on
``passenger_v1``), a fixed-load sweep and a sweep of the tuned skyhook's floor and ceiling; the
skyhook points in (mean a_w², mean harvest) form the front a load controller can reach. A
reward ``-a_w² + w_e P`` is maximized at a vertex of that front's lower convex hull (a_w² over
P): the vertex whose two edges' slopes d(a_w²)/dP bracket ``w_e``. The script reports the
range of ``w_e`` that puts the optimum at the first hull vertex with no less harvest than the
best fixed load: there the reward's optimum is not bought with harvest (a smaller ``w_e``
drifts to the comfort-heavy, lower-harvest side; a larger one buys harvest with comfort).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from regen_suspension.control.closed_loop import rollout
from regen_suspension.control.controllers import FixedLoad, Skyhook
from regen_suspension.designs.load_map import LoadMap
from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES
from regen_suspension.models.road import IsoRoad
from regen_suspension.studies.statistics import lower_hull, weight_range
from regen_suspension.studies.tuning import TUNING_SEED_BASE, load_baselines

FIXED_N_S_PER_M = (140.0, 170.0, 200.0, 240.0, 280.0, 340.0, 400.0)
FLOORS_N_S_PER_M = (100.0, 140.0, 200.0, 260.0, 320.0)
CEILINGS_N_S_PER_M = (400.0, 500.0, 800.0, 1200.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    preset, car = RSA_PRESETS["vehicle_v1"](), VEHICLES["passenger_v1"]
    roads = [IsoRoad(road_class="C").profile(20.0 * (args.duration + 6.0),
                                             np.random.default_rng(TUNING_SEED_BASE + s))
             for s in range(args.seeds)]  # fmt: skip

    def score(law) -> tuple[float, float]:
        m = rollout(preset, car, law, roads, 20.0, args.duration, 5.0)
        return float(np.mean(m["weighted_rms_accel"] ** 2)), float(
            np.mean(m["mean_harvested_power_w"])
        )

    loads = LoadMap.of(preset).load_resistance_ohm(np.array(FIXED_N_S_PER_M))
    fixed = {c: score(FixedLoad(load_resistance_ohm=float(r)))
             for c, r in zip(FIXED_N_S_PER_M, loads, strict=True)}  # fmt: skip
    best_c = min(fixed, key=lambda c: fixed[c][0])
    sky = load_baselines()["skyhook"]
    laws = [score(Skyhook(**{**sky, "min_damping_n_s_per_m": lo, "max_damping_n_s_per_m": hi}))
            for lo, hi in itertools.product(FLOORS_N_S_PER_M, CEILINGS_N_S_PER_M)]  # fmt: skip
    hull = lower_hull(laws)
    print(
        f"best fixed load {best_c:g} N s/m: a_w² {fixed[best_c][0]:.4f}, {fixed[best_c][1]:.2f} W"
    )
    for a2, p in hull:
        print(f"hull: a_w {a2**0.5:.4f} m/s² (a_w² {a2:.4f}) at {p:.2f} W")
    low, high = weight_range(hull, fixed[best_c][1])
    print(
        f"energy weights putting the optimum at no less harvest: {low:.4f} to {high:.4f} "
        f"(geometric mean {(low * high) ** 0.5:.4f}) per W, comfort weight 1"
    )


if __name__ == "__main__":
    main()
