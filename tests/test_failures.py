"""Per-car failures: a car whose stroke leaves its mechanism is frozen in its last valid state
and reported with its own clock, while the other cars of the batch go on bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.models.quarter_car import EndStops, QuarterCar
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import (
    FAILURE_NONE,
    FAILURE_STROKE,
    QuarterCarSimulator,
    StrokeLimitError,
)

#: stops that cannot hold a rough road: the RSA's stroke reaches its toggle
SOFT = QuarterCar(
    end_stops=EndStops(stiffness_n_per_m=1e3, cubic_stiffness_n_per_m3=0.0,
                       solid_stiffness_n_per_m=0.0, damping_n_s_per_m=0.0)
)  # fmt: skip


def _roads(classes, seeds, length=400.0):
    return [
        IsoRoad(road_class=c).profile(length, np.random.default_rng(s))
        for c, s in zip(classes, seeds, strict=True)
    ]


def _sim(vehicles):
    rsa = vehicle_scale_rsa()
    return QuarterCarSimulator(rsa.absorber, vehicle=vehicles, installation=rsa.installation)


def test_a_failed_car_is_frozen_and_the_others_go_on():
    roads = _roads(["H", "B"], [3, 4])
    sim = _sim([SOFT, QuarterCar()])
    sim.reset(roads, 20.0)
    steps = 300
    for _ in range(steps):
        sim.step_trusted(np.array([np.inf, 0.3]))
    assert sim.status[0] == FAILURE_STROKE and sim.status[1] == FAILURE_NONE
    assert np.all(np.isfinite(sim.y)) and np.all(np.isfinite(sim.sensors))
    frozen_at = sim.car_time[0]
    assert 0.0 < frozen_at < steps * 0.01 - 1e-9  # its clock stopped when it failed
    assert sim.car_time[1] == pytest.approx(steps * 0.01)
    reason = sim.failure_reason(0)
    assert "car 0" in reason and f"{frozen_at:.6g} s after its start" in reason
    assert sim.failure_reason(1) is None

    single = _sim(QuarterCar())
    single.reset(roads[1], 20.0)
    for _ in range(steps):
        single.step_trusted(np.array([0.3]))
    assert np.array_equal(single.y[0], sim.y[1])  # the healthy car is untouched, bit for bit

    y_frozen = sim.y[0].copy()
    sim.step_trusted(np.array([np.inf, 0.3]))
    assert np.array_equal(sim.y[0], y_frozen)  # stays frozen
    sim.reset_cars([0], _roads(["A"], [5]), 20.0)
    assert sim.status[0] == FAILURE_NONE
    sim.step_trusted(np.array([0.3, 0.3]))
    assert sim.car_time[0] == pytest.approx(0.01)


def test_step_raises_with_the_cars_own_clock():
    sim = _sim(SOFT)
    sim.reset(_roads(["H"], [3]), 20.0)
    with pytest.raises(StrokeLimitError, match=r"car 0: .* at t = [0-9.]+ s after its start"):
        for _ in range(300):
            sim.step(np.inf)
