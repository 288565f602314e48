"""Per-car failures: a car whose stroke leaves its mechanism is frozen in its last valid state
and reported with its own clock, while the other cars of the batch go on bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import rhs_batch
from regen_suspension.models.quarter_car import EndStops, QuarterCar, car_kernel_parameters
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import (
    FAILURE_NONE,
    FAILURE_STROKE,
    QuarterCarSimulator,
    SimulationConfig,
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


PRESET = vehicle_scale_rsa()


def test_the_kernel_holds_the_stroke_only_at_the_mechanisms_ends():
    """A stroke 0.01 % of the stroke range inside either end of the mechanism runs freely;
    beyond an end the kernel holds it just inside and reports it (status 1)."""
    absorber, installation = PRESET.absorber, PRESET.installation
    kind, params = absorber.kernel_parameters()
    mech = absorber.mechanism
    span = mech.stroke_max_m - mech.stroke_min_m
    inside = 1e-4 * span
    strokes = np.array([mech.stroke_min_m + inside, mech.stroke_max_m - inside,
                        mech.stroke_min_m - inside, mech.stroke_max_m + inside])  # fmt: skip
    n = strokes.size
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZS] = (strokes - installation.static_stroke_m) / installation.motion_ratio
    veh = np.tile(car_kernel_parameters(QuarterCar(), installation), (n, 1))
    _, aux, status = rhs_batch(y, veh, kind, params, np.full(n, 0.3), np.zeros(n), np.zeros(n))
    assert status.tolist() == [0, 0, 1, 1]
    held = aux[:, L.X_STROKE]
    assert held[:2] == pytest.approx(strokes[:2], rel=1e-12)
    assert mech.stroke_min_m < held[2] < mech.stroke_min_m + 1e-5 * span
    assert mech.stroke_max_m - 1e-5 * span < held[3] < mech.stroke_max_m


def test_a_failing_car_is_frozen_in_the_state_before_its_failing_step():
    """Stops too soft for a class H road let the stroke reach the toggle: the car is frozen
    in the state it had before the physics step in which the stroke left the mechanism
    (one physics step per control interval, so that state is observable), a state inside
    the mechanism's stroke, with its clock at that state's time."""
    soft = QuarterCar(
        end_stops=EndStops(stiffness_n_per_m=1e3, cubic_stiffness_n_per_m3=0.0,
                           solid_stiffness_n_per_m=0.0, damping_n_s_per_m=0.0)
    )  # fmt: skip
    config = SimulationConfig(physics_step_s=1e-3, control_interval_s=1e-3)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=soft, installation=PRESET.installation,
                              config=config)  # fmt: skip
    sim.reset(IsoRoad(road_class="H").profile(100.0, np.random.default_rng(3)), 20.0)
    command = np.array([np.inf])
    steps = 0
    while not sim.status[0] and steps < 3000:
        before = sim.y[0].copy()
        sim.step_trusted(command)
        steps += 1
    assert sim.status[0] == FAILURE_STROKE and steps > 10
    assert np.array_equal(sim.y[0], before)
    assert sim.car_time[0] == pytest.approx((steps - 1) * 1e-3, rel=1e-12)
    installation, mech = PRESET.installation, PRESET.absorber.mechanism
    stroke = installation.static_stroke_m + installation.motion_ratio * (
        before[L.ZS] - before[L.ZU]
    )
    mech.check_stroke(stroke)  # inside the open stroke
