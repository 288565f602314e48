"""Generator models: the paper's test-bench law and the resistive-load machine."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.models.generator import (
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
        # the printed slopes have 4 significant digits (0.3407: ±1.5e-4); achieved 1.4e-4
        assert line.slope_v_s_per_rad == pytest.approx(derivative, rel=5e-4)


#: The test bench by hand at speeds in every row of Eq. 17 (rad/s: V in V, I in A): the
#: current of Eq. 10 and the voltage row the speed falls in (docs/physics.md §3.1).
BENCH_BY_HAND = {
    20.0: (0.0, 0.0),  # below the current dead zone, 27.31 rad/s
    35.0: (0.0, 0.001008 * 35 - 0.02753),  # current flows, no voltage below 37.83
    39.0: (0.3407 * 39 - 12.887, 0.001008 * 39 - 0.02753),
    43.0: (1.3581 * 43 - 55.453, 0.001008 * 43 - 0.02753),
    45.0: (5.4146 * 45 - 237.327, 0.001008 * 45 - 0.02753),
    300.0: (0.000775 * 300 + 12.93, 0.001008 * 300 - 0.02753),
}


def test_bench_voltage_current_and_torque_by_hand():
    """Torque V I / ω (Eq. 18) signed with the speed, from the hand values of Eqs. 10, 17."""
    bench = TestBenchGenerator()
    speeds = np.array(list(BENCH_BY_HAND))
    voltage, current = (np.array(column) for column in zip(*BENCH_BY_HAND.values(), strict=True))
    for sign in (1.0, -1.0):
        out = bench.evaluate(sign * speeds)
        np.testing.assert_allclose(out.terminal_voltage_v, voltage, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(out.current_a, sign * current, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(out.harvested_power_w, voltage * current, rtol=1e-14)
        np.testing.assert_allclose(
            out.torque_nm, sign * voltage * current / speeds, rtol=1e-14, atol=1e-16
        )
    assert bench.evaluate(0.0).torque_nm == 0.0


def test_bench_rating_caps_harvested_power():
    """At 2000 and 5000 rad/s the uncapped V I (28.8 and 77.3 W) exceeds 20 W: the current
    is scaled to 20 W / V and the torque is 20 W / ω; at 100 rad/s (0.95 W) nothing changes."""
    bench = TestBenchGenerator(rated_power_w=20.0)
    w = np.array([100.0, 2000.0, 5000.0])
    voltage = 0.000775 * w + 12.93
    uncapped = voltage * (0.001008 * w - 0.02753)
    assert uncapped[0] < 20.0 < uncapped[1] < uncapped[2]
    out = bench.evaluate(w)
    np.testing.assert_allclose(out.harvested_power_w, [uncapped[0], 20.0, 20.0], rtol=1e-14)
    np.testing.assert_allclose(
        out.current_a, [uncapped[0] / voltage[0], *(20.0 / voltage[1:])], rtol=1e-14
    )
    np.testing.assert_allclose(out.torque_nm[1:], 20.0 / w[1:], rtol=1e-14)


def test_bench_takes_no_load_command():
    with pytest.raises(ValueError, match="takes no load_resistance_ohm"):
        TestBenchGenerator().evaluate(100.0, 5.0)


# -- resistive machine ------------------------------------------------------------------------
def test_resistive_current_and_power_split(rng):
    """The circuit: no current until |e| = k ω exceeds V_d, then e = V_d sign(i) + (R_a + R_L) i;
    torque k i, each power from its definition, and T ω = harvested + copper + threshold."""
    w = rng.uniform(-800, 800, 5000)
    r_load = rng.uniform(0, 20, 5000)
    out = MACHINE.evaluate(w, r_load)
    emf = 0.05 * w
    current = np.sign(emf) * np.maximum(np.abs(emf) - 0.7, 0) / (0.25 + r_load)
    np.testing.assert_allclose(out.current_a, current, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out.torque_nm, 0.05 * current, rtol=1e-14, atol=1e-16)
    harvested, copper, threshold = current**2 * r_load, current**2 * 0.25, 0.7 * np.abs(current)
    np.testing.assert_allclose(out.harvested_power_w, harvested, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out.copper_loss_w, copper, rtol=1e-14)
    np.testing.assert_allclose(out.threshold_loss_w, threshold, rtol=1e-14)
    shaft = 0.05 * current * w
    assert np.max(np.abs(shaft - harvested - copper - threshold)) <= 1e-13 * np.max(shaft)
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
        assert slope == pytest.approx(0.05**2 / (0.25 + r_load), rel=1e-10)  # [2.7e-11]
        assert MACHINE.rotary_damping_n_m_s(r_load) == pytest.approx(0.05**2 / (0.25 + r_load))
    assert MACHINE.short_circuit_damping_n_m_s == pytest.approx(0.05**2 / 0.25)


def test_ratings_limit_current_and_load_power():
    rated = MACHINE.model_copy(update={"rated_current_a": 10.0, "rated_power_w": 50.0})
    w = np.linspace(0, 2000, 2001)
    for r_load in (0.05, 0.25, 2.0, 20.0):
        out = rated.evaluate(w, r_load)
        assert np.all(np.abs(out.current_a) <= 10.0 + 1e-13)
        assert np.all(out.harvested_power_w <= 50.0 + 1e-13)
        ledger = (
            out.torque_nm * w - out.harvested_power_w - out.copper_loss_w - out.threshold_loss_w
        )
        assert np.max(np.abs(ledger)) <= 1e-13  # [2e-14 W]


@pytest.mark.parametrize(
    ("r_load", "branch"),
    [(2.0, "low"), (20.0, "low"), (0.02, "high")],
)
def test_power_rating_band_solved_by_hand(r_load, branch):
    """At ω = 1000 rad/s the drive voltage is u = k ω - V_d = 49.3 V. A load power
    i (u - i R_a) above 50 W is the band between the roots of R_a i² - u i + 50 = 0; the
    converter takes the root nearest the unlimited current u / (R_a + R_L), so the load power
    sits at the rating. Roots by the quadratic formula: 1.0194 A and 196.18 A."""
    power_only = MACHINE.model_copy(update={"rated_power_w": 50.0})
    u = 0.05 * 1000.0 - 0.7
    root = np.sqrt(u**2 - 4 * 0.25 * 50.0)
    low, high = (u - root) / (2 * 0.25), (u + root) / (2 * 0.25)
    assert low == pytest.approx(1.0194, abs=1e-4) and high == pytest.approx(196.18, abs=1e-2)
    unlimited = u / (0.25 + r_load)
    assert unlimited**2 * r_load > 50.0  # the rating binds
    expected = low if branch == "low" else high
    assert abs(unlimited - expected) < abs(unlimited - (high if branch == "low" else low))
    out = power_only.evaluate(1000.0, r_load)
    assert out.current_a == pytest.approx(expected, rel=1e-12)
    assert out.harvested_power_w == pytest.approx(50.0, rel=1e-12)
    assert out.copper_loss_w == pytest.approx(expected**2 * 0.25, rel=1e-12)


def test_current_rating_clips_the_circuit_current():
    """Power unlimited: |i| = min(u / (R_a + R_L), 10 A), with u = 49.3 V at 1000 rad/s."""
    current_only = MACHINE.model_copy(update={"rated_current_a": 10.0})
    for r_load, expected in ((2.0, 10.0), (20.0, 49.3 / 20.25), (1e3, 49.3 / 1000.25)):
        out = current_only.evaluate(-1000.0, r_load)
        assert out.current_a == pytest.approx(-expected, rel=1e-13)


def test_inductance_relaxes_to_the_quasi_static_current():
    lag = MACHINE.model_copy(update={"inductance_h": 1e-3})
    w, r_load, dt = 400.0, 1.0, 1e-6
    current = 0.0
    for _ in range(20000):  # 20 ms = 16 time constants; explicit Euler is plenty here
        current += dt * lag.evaluate(w, r_load, current_a=current).current_rate_a_s
    assert current == pytest.approx((0.05 * w - 0.7) / (0.25 + r_load), rel=5e-11)  # [1.4e-11]
    out = lag.evaluate(w, r_load, current_a=0.5 * current)
    # L di/dt = e - V_d - (R_a + R_L) i while conducting
    rate = (0.05 * w - 0.7 - (0.25 + r_load) * 0.5 * current) / 1e-3
    assert out.current_rate_a_s == pytest.approx(rate, rel=1e-13)
    assert out.magnetic_power_w == pytest.approx(1e-3 * 0.5 * current * rate, rel=1e-13)
    ledger = (
        out.torque_nm * w
        - out.harvested_power_w
        - out.copper_loss_w
        - out.threshold_loss_w
        - out.magnetic_power_w
    )
    assert abs(ledger) <= 1e-13  # [2.8e-14 W]
    assert out.harvested_power_w == pytest.approx((0.5 * current) ** 2 * r_load, rel=1e-13)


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
        rtol=1e-14,
    )
    assert gen.threshold_voltage_v / gen.emf_constant_v_s_per_rad == pytest.approx(
        0.02753 / 0.001008, rel=1e-14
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
