"""The simulator's read API for the environments: kernel_view and the per-car readings against the
roads and the clock, and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from regen_suspension.designs import presets
from regen_suspension.engine.layout import S_TIME, SENSOR_NAMES, ZS, ZU
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator


def _simulator(speeds=(20.0, 35.0), starts=(0.0, 10.0), length=120.0):
    rsa = presets.vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    roads = [
        IsoRoad(road_class="D").profile(length, np.random.default_rng(seed))
        for seed in range(len(speeds))
    ]
    sim.reset(roads, np.array(speeds), np.array(starts))
    lead_in = sim.config.lead_in_s
    driven = zip(roads, starts, speeds, strict=True)
    return sim, [r.blended_in(x0, v * lead_in) for r, x0, v in driven]


def test_per_car_readings_against_the_roads_and_the_clock():
    sim, roads = _simulator()
    dt = sim.config.control_interval_s
    behind = sim.road_ahead_m(0, [-5.0, 0.0, 2.0])  # at the start: behind is the road's start
    assert np.array_equal(behind, roads[0].elevation_at([0.0, 0.0, 2.0]))
    assert np.array_equal(sim.road_ahead_m(1, [-5.0]), roads[1].elevation_at([5.0]))
    steps = 40
    for _ in range(steps):
        sim.step(0.3)
    for car, (speed, start) in enumerate([(20.0, 0.0), (35.0, 10.0)]):
        assert sim.car_time_s(car) == pytest.approx(steps * dt, rel=1e-12)
        assert sim.car_speed_m_s(car) == speed
        here = start + speed * steps * dt
        assert sim.car_position_m(car) == pytest.approx(here, rel=1e-12)
        offsets = np.array([-3.0, 0.0, 0.7, 12.5])
        expected = roads[car].elevation_at(here + offsets)
        assert np.allclose(sim.road_ahead_m(car, offsets), expected, rtol=0, atol=1e-15)
        # the sensors by name: the road under the tyre, the deflection of the state
        readings = sim.sensor_readings(car)
        assert tuple(readings) == SENSOR_NAMES
        assert readings["road_m"] == pytest.approx(expected[1], abs=1e-15)
        state = sim.car_state(car)
        deflection = state["body_m"] - state["wheel_m"]
        assert sim.sensor(car, "deflection_m") == pytest.approx(deflection, rel=1e-12)
        mr = sim.installation.motion_ratio
        assert readings["stroke_m"] == pytest.approx(mr * deflection, rel=1e-12)
    end = roads[0].length_m
    far = sim.road_ahead_m(0, [1e4])  # past the road's end: its end
    assert far[0] == pytest.approx(roads[0].elevation_at([end])[0], abs=1e-15)


def test_kernel_view_is_live_frozen_and_replaced_by_a_reset():
    sim, _ = _simulator()
    view = sim.kernel_view()
    before = view.car_time_s.copy(), view.stats.copy()
    sim.step(0.3)
    assert np.all(view.car_time_s == before[0] + sim.config.control_interval_s)  # live
    assert view.stats[:, S_TIME] == pytest.approx(before[1][:, S_TIME] + 0.01, rel=1e-14)
    assert np.array_equal(view.state[:, ZS] - view.state[:, ZU], view.sensors[:, 2])
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.state = np.zeros(1)
    longer = IsoRoad(road_class="A").profile(400.0, np.random.default_rng(9))
    sim.reset_cars([1], [longer], 30.0)
    fresh = sim.kernel_view()
    assert fresh.road_m.shape[1] > view.road_m.shape[1]  # the road array was replaced
    driven = longer.blended_in(0.0, 30.0 * sim.config.lead_in_s)
    assert np.array_equal(fresh.road_m[1, : longer.elevation_m.size], driven.elevation_m)


def test_read_api_errors():
    rsa = presets.vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    with pytest.raises(RuntimeError, match="call reset"):
        sim.kernel_view()
    with pytest.raises(RuntimeError, match="call reset"):
        sim.car_time_s(0)
    sim, _ = _simulator()
    with pytest.raises(IndexError, match=r"car 2: the batch has cars 0\.\.1"):
        sim.car_position_m(2)
    with pytest.raises(IndexError, match="car -1"):
        sim.sensor_readings(-1)
    with pytest.raises(ValueError, match="unknown sensor 'stroke'; valid: body_accel_m_s2"):
        sim.sensor(0, "stroke")
    with pytest.raises(ValueError, match="offsets_m must be finite"):
        sim.road_ahead_m(0, [np.nan])
