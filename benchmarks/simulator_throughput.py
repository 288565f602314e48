"""Simulated car-seconds per wall-second of the batched quarter-car simulator.

    python benchmarks/simulator_throughput.py [--repeats 5] [--json]

1 kHz physics (RK4), 100 Hz control, class C road at 20 m/s, each absorber at its default or
nominal command; the v1 RSA on its corner with a rigid mount and with its top mount. Each case
is warmed up (compilation excluded), then timed ``--repeats`` times; the best and the median
are reported (the machine is shared: the best is the least disturbed).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np

from regen_suspension import __version__
from regen_suspension.common.provenance import git_commit
from regen_suspension.designs.presets import (
    VEHICLES,
    passive_absorber,
    vehicle_rsa_v1,
    vehicle_scale_rsa,
)
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator


def cases():
    """(name, absorber, installation, command, vehicle, battery) of each case."""
    rsa, v1 = vehicle_scale_rsa(), vehicle_rsa_v1()
    yield "linear", passive_absorber("linear"), None, 1200.0, None, None
    yield "hydraulic", passive_absorber("hydraulic"), None, None, None, None
    yield "rsa", rsa.absorber, rsa.installation, rsa.nominal_load_resistance_ohm, None, None
    v1_case = (v1.absorber, v1.installation, v1.nominal_load_resistance_ohm)
    rigid = VEHICLES["passenger_v1"].model_copy(update={"top_mount": None})
    yield "rsa_v1", *v1_case, rigid, v1.battery
    yield "rsa_v1_mount", *v1_case, VEHICLES["passenger_v1"], v1.battery


def measure(absorber, installation, command, vehicle, battery, n_cars, seconds, repeats, road):
    sim = QuarterCarSimulator(absorber, vehicle=vehicle, installation=installation,
                              battery=battery)  # fmt: skip
    sim.reset([road], np.full(n_cars, 20.0))
    sim.run(0.05, command)  # compile and warm up
    rates = []
    for _ in range(repeats):
        sim.reset([road], np.full(n_cars, 20.0))
        start = time.perf_counter()
        sim.run(seconds, command)
        rates.append(n_cars * seconds / (time.perf_counter() - start))
    return max(rates), statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    road = IsoRoad(road_class="C").profile(20.0 * 25.0, np.random.default_rng(0))
    rows = []
    for name, absorber, installation, command, vehicle, battery in cases():
        for n_cars, seconds in ((1, 20.0), (1024, 0.5)):
            best, median = measure(
                absorber, installation, command, vehicle, battery, n_cars, seconds,
                args.repeats, road,
            )  # fmt: skip
            rows.append(
                {
                    "absorber": name,
                    "cars": n_cars,
                    "best_car_s_per_s": best,
                    "median_car_s_per_s": median,
                }
            )
    meta = {
        "version": __version__,
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps({"results": rows, "meta": meta}, indent=2))
        return
    print(f"regen-suspension {meta['version']} ({meta['git_commit'][:12]}), 1 kHz RK4 physics")
    print(f"{'absorber':<13} {'cars':>5} {'best car-s/s':>13} {'median':>9}")
    for row in rows:
        print(
            f"{row['absorber']:<13} {row['cars']:>5} {row['best_car_s_per_s']:>13.0f} "
            f"{row['median_car_s_per_s']:>9.0f}"
        )


if __name__ == "__main__":
    main()
