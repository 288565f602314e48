"""Generator models: the paper's test-bench law and the resistive-load machine."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.physics.generator import (
    ResistiveGenerator,
    TestBenchGenerator,
    calibrate_to_test_bench,
)

MACHINE = ResistiveGenerator(
    emf_constant_v_s_per_rad=0.05, armature_resistance_ohm=0.25, threshold_voltage_v=0.7
)


# -- test bench ------------------------------------------------------------------------------
def test_bench_dead_zone_and_breakpoints_match_eqs_10_and_17():
    bench = TestBenchGenerator()
    assert bench.current_dead_zone_rad_s == pytest.approx(27.31, abs=5e-3)
    np.testing.assert_allclose(
        bench.voltage_breakpoints_rad_s, [37.83, 41.84, 44.84, 46.23], atol=5e-3
    )
    assert bench.current(27.0) == 0.0
    assert bench.current(100.0) == pytest.approx(0.001008 * 100 - 0.02753)


def test_bench_voltage_is_continuous_and_zero_below_the_first_line():
    bench = TestBenchGenerator()
    for w in bench.voltage_breakpoints_rad_s:
        below, above = bench.voltage([w - 1e-9, w + 1e-9])
        assert above == pytest.approx(below, abs=1e-6)
    assert bench.voltage(30.0) == 0.0
    assert bench.voltage(100.0) == pytest.approx(0.000775 * 100 + 12.93)


def test_eq_13_lines_are_tangents_of_the_eq_11_exponential():
    """Independent check of the voltage table: the slopes of Eq. 13 are the derivatives of
    V = 7.248e-9 exp(0.461 ω) (Eq. 11) at ω̄ = 40, 43, 46 rad/s (to the paper's rounding)."""
    bench = TestBenchGenerator()
    for line, w_bar in zip(bench.voltage_lines[:3], (40, 43, 46), strict=True):
        derivative = 0.461 * 7.248e-9 * np.exp(0.461 * w_bar)
        assert line.slope_v_s_per_rad == pytest.approx(derivative, rel=0.01)


def test_bench_torque_is_v_i_over_omega_and_signed():
    bench = TestBenchGenerator()
    w = np.array([-300.0, -50.0, 0.0, 20.0, 50.0, 300.0])
    out = bench.evaluate(w)
    expected = bench.voltage(w) * bench.current(w) / np.maximum(np.abs(w), 1e-300)
    np.testing.assert_allclose(np.abs(out.torque_nm), expected)
    assert np.all(out.torque_nm * w >= 0)
    np.testing.assert_allclose(out.torque_nm * w, out.harvested_power_w)


def test_bench_rating_caps_harvested_power():
    bench = TestBenchGenerator(rated_power_w=20.0)
    out = bench.evaluate(np.array([100.0, 2000.0, 5000.0]))
    assert out.harvested_power_w[0] < 20.0
    np.testing.assert_allclose(out.harvested_power_w[1:], 20.0)


def test_bench_takes_no_load_command():
    with pytest.raises(ValueError, match="takes no load_resistance_ohm"):
        TestBenchGenerator().evaluate(100.0, 5.0)


# -- resistive machine ------------------------------------------------------------------------
def test_resistive_current_and_power_split(rng):
    w = rng.uniform(-800, 800, 5000)
    r_load = rng.uniform(0, 20, 5000)
    out = MACHINE.evaluate(w, r_load)
    emf = 0.05 * w
    expected = np.sign(emf) * np.maximum(np.abs(emf) - 0.7, 0) / (0.25 + r_load)
    np.testing.assert_allclose(out.current_a, expected, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out.harvested_power_w, expected**2 * r_load, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(out.copper_loss_w, expected**2 * 0.25, rtol=1e-14)
    np.testing.assert_allclose(out.threshold_loss_w, 0.7 * np.abs(expected), rtol=1e-14)
    ledger = out.torque_nm * w - out.harvested_power_w - out.copper_loss_w - out.threshold_loss_w
    assert np.max(np.abs(ledger)) <= 1e-12 * np.max(np.abs(out.torque_nm * w))
    assert np.all(out.harvested_power_w >= -1e-15)


def test_resistive_dead_zone_short_and_open_circuit():
    below = MACHINE.evaluate(0.7 / 0.05 * 0.99, 1.0)
    assert below.current_a == 0.0 and below.torque_nm == 0.0
    short = MACHINE.evaluate(200.0, 0.0)
    assert short.current_a == pytest.approx((10 - 0.7) / 0.25)
    assert short.harvested_power_w == pytest.approx(0.0, abs=1e-12)
    open_circuit = MACHINE.evaluate(200.0, np.inf)
    assert open_circuit.current_a == 0.0 and open_circuit.torque_nm == 0.0


def test_rotary_damping_is_the_torque_slope():
    w, h = 300.0, 1e-3
    for r_load in (0.0, 1.0, 10.0):
        slope = (
            MACHINE.evaluate(w + h, r_load).torque_nm - MACHINE.evaluate(w - h, r_load).torque_nm
        ) / (2 * h)
        assert slope == pytest.approx(MACHINE.rotary_damping_n_m_s(r_load), rel=1e-9)
    assert MACHINE.short_circuit_damping_n_m_s == pytest.approx(0.05**2 / 0.25)


def test_ratings_limit_current_and_load_power():
    rated = MACHINE.model_copy(update={"rated_current_a": 10.0, "rated_power_w": 50.0})
    w = np.linspace(0, 2000, 2001)
    for r_load in (0.05, 0.25, 2.0, 20.0):
        out = rated.evaluate(w, r_load)
        assert np.all(np.abs(out.current_a) <= 10.0 + 1e-12)
        assert np.all(out.harvested_power_w <= 50.0 + 1e-9)
        ledger = (
            out.torque_nm * w - out.harvested_power_w - out.copper_loss_w - out.threshold_loss_w
        )
        assert np.max(np.abs(ledger)) <= 1e-9
    # a binding power rating holds the load power at the rating (current rating loose)
    power_only = MACHINE.model_copy(update={"rated_power_w": 50.0})
    assert power_only.evaluate(1000.0, 2.0).harvested_power_w == pytest.approx(50.0)


def test_inductance_relaxes_to_the_quasi_static_current():
    lag = MACHINE.model_copy(update={"inductance_h": 1e-3})
    w, r_load, dt = 400.0, 1.0, 1e-6
    current = 0.0
    for _ in range(20000):  # 20 ms = 16 time constants; explicit Euler is plenty here
        current += dt * lag.evaluate(w, r_load, current_a=current).current_rate_a_s
    assert current == pytest.approx(MACHINE.evaluate(w, r_load).current_a, rel=1e-6)
    out = lag.evaluate(w, r_load, current_a=0.5 * current)
    ledger = (
        out.torque_nm * w
        - out.harvested_power_w
        - out.copper_loss_w
        - out.threshold_loss_w
        - out.magnetic_power_w
    )
    assert abs(ledger) <= 1e-12
    assert out.harvested_power_w == pytest.approx((0.5 * current) ** 2 * r_load)


def test_inductance_needs_the_current_state_and_no_interrupted_current():
    lag = MACHINE.model_copy(update={"inductance_h": 1e-3})
    with pytest.raises(ValueError, match="current_a"):
        lag.evaluate(100.0, 1.0)
    with pytest.raises(ValueError, match="open circuit"):
        lag.evaluate(100.0, np.inf, current_a=2.0)
    idle = lag.evaluate(100.0, np.inf, current_a=0.0)  # open circuit: no current can start
    assert idle.current_rate_a_s == 0.0 and idle.harvested_power_w == 0.0
    with pytest.raises(ValueError, match="inductance_h > 0"):
        MACHINE.evaluate(100.0, 1.0, current_a=0.0)


@pytest.mark.parametrize("bad", [-1.0, np.nan])
def test_bad_load_resistance_is_an_error(bad):
    with pytest.raises(ValueError, match="load_resistance_ohm"):
        MACHINE.evaluate(100.0, bad)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"armature_resistance_ohm": -0.1}, "armature_resistance_ohm"),
        ({"armature_resistance_ohm": 0.0}, "armature_resistance_ohm"),
        ({"emf_constant_v_s_per_rad": 0.0}, "emf_constant_v_s_per_rad"),
        ({"threshold_voltage_v": -1.0}, "threshold_voltage_v"),
        ({"inductance_h": -1e-3}, "inductance_h"),
        ({"rated_power_w": 0.0}, "rated_power_w"),
        ({"resistance": 1.0}, "resistance"),
    ],
)
def test_bad_machine_is_rejected_naming_the_field(change, field):
    params = {**MACHINE.model_dump(), **change}
    with pytest.raises(ValidationError, match=field):
        ResistiveGenerator(**params)


def test_calibration_reproduces_the_test_bench_current_law():
    bench = TestBenchGenerator()
    cal = calibrate_to_test_bench(bench)
    gen = cal.generator
    w = np.linspace(30, 600, 200)
    np.testing.assert_allclose(
        np.abs(gen.evaluate(w, cal.load_resistance_ohm).current_a),
        bench.current(w),
        rtol=1e-12,
    )
    assert gen.threshold_voltage_v / gen.emf_constant_v_s_per_rad == pytest.approx(
        27.3115, rel=1e-4
    )
    at_ref = gen.evaluate(cal.reference_speed_rad_s, cal.load_resistance_ohm)
    assert at_ref.torque_nm * cal.reference_speed_rad_s == pytest.approx(
        float(bench.evaluate(cal.reference_speed_rad_s).harvested_power_w)
    )
    with pytest.raises(ValueError, match="reference_speed_rad_s"):
        calibrate_to_test_bench(bench, reference_speed_rad_s=10.0)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {
                "voltage_lines": [
                    {"slope_v_s_per_rad": 1.0, "offset_v": -10.0},
                    {"slope_v_s_per_rad": 1.0, "offset_v": -5.0},
                ]
            },
            "parallel",
        ),
        (
            {
                "voltage_lines": [
                    {"slope_v_s_per_rad": 1.0, "offset_v": -10.0},
                    {"slope_v_s_per_rad": 2.0, "offset_v": -5.0},
                ]
            },
            "increasing",
        ),
        ({"voltage_lines": [{"slope_v_s_per_rad": -1.0, "offset_v": 10.0}]}, "slope_v_s_per_rad"),
        ({"current_slope_a_s_per_rad": -0.001}, "current_slope_a_s_per_rad"),
        ({"rated_power_w": -20.0}, "rated_power_w"),
        ({"kind": "resistive"}, "kind"),
        ({"volts": 12}, "volts"),
    ],
)
def test_bad_test_bench_is_rejected_naming_the_field(data, message):
    with pytest.raises(ValidationError, match=message):
        TestBenchGenerator.model_validate(data)
