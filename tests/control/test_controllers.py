"""Controllers and the closed loop (control/controllers.py, control/closed_loop.py): the laws'
formulas, the body-velocity estimator against its closed form, the damping-to-load map's
realizable loads, the stationary window, and what theory says the laws must do."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.control.closed_loop import realizable_load, rollout
from regen_suspension.control.controllers import (
    BodyVelocityEstimator,
    ControllerState,
    FixedDamping,
    FixedLoad,
    Groundhook,
    Measurements,
    SensorLaw,
    Skyhook,
    SkyhookOnOff,
)
from regen_suspension.designs.load_map import LoadMap
from regen_suspension.designs.presets import VEHICLES, vehicle_rsa_v1
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator

PRESET, CAR = vehicle_rsa_v1(), VEHICLES["passenger_v1"]


def _m(v_s, v_u, a_s=None):
    v_s, v_u = np.asarray(v_s, float), np.asarray(v_u, float)
    zeros = np.zeros_like(v_s)
    return Measurements(
        dt_s=0.01, body_accel_m_s2=zeros if a_s is None else np.asarray(a_s, float),
        wheel_accel_m_s2=zeros, deflection_m=zeros, deflection_rate_m_s=v_s - v_u,
        stroke_m=zeros, rotor_speed_rad_s=zeros, current_a=zeros, speed_m_s=zeros + 20.0,
        body_velocity_m_s=v_s, wheel_velocity_m_s=v_u,
    )  # fmt: skip


def _roads(road_class, seeds, seconds=70.0, stream=21):
    road = IsoRoad(road_class=road_class)
    return [road.profile(20.0 * seconds, np.random.default_rng([stream, s])) for s in seeds]


def test_skyhook_realizes_the_sky_force_where_it_dissipates_and_the_floor_elsewhere():
    law = Skyhook(sky_damping_n_s_per_m=2000, min_damping_n_s_per_m=200,
                  max_damping_n_s_per_m=3000)  # fmt: skip
    # v_s = 0.2, v_rel = 0.5: c = 2000 * 0.2 / 0.5 = 800; v_s = 0.2, v_rel = -0.5: active
    # (floor); v_s = 0.5, v_rel = 0.1: 10000, clipped to 3000
    c = law.command(_m([0.2, 0.2, 0.5], [-0.3, 0.7, 0.4]), ControllerState(3))
    np.testing.assert_allclose(c, [800.0, 200.0, 3000.0])
    on_off = SkyhookOnOff(min_damping_n_s_per_m=100, max_damping_n_s_per_m=2500)
    np.testing.assert_array_equal(on_off.command(_m([0.2, 0.2], [-0.3, 0.7]), None), [2500, 100])
    # groundhook: the wheel force -c_g v_u = +c v_rel: v_u = -0.3, v_rel = 0.5: c = 0.6 c_g
    ground = Groundhook(ground_damping_n_s_per_m=1000, min_damping_n_s_per_m=50)
    np.testing.assert_allclose(ground.command(_m([0.2], [-0.3]), None), [600.0])


def test_bad_gains_are_errors_naming_the_field():
    with pytest.raises(ValidationError, match="max_damping_n_s_per_m"):
        Skyhook(min_damping_n_s_per_m=500, max_damping_n_s_per_m=400)
    with pytest.raises(ValidationError, match="sky_damping_n_s_per_m"):
        Skyhook(sky_damping_n_s_per_m=-1)
    with pytest.raises(ValidationError, match="extra"):
        Skyhook(sky_gain=1.0)
    with pytest.raises(ValueError, match="body velocity"):
        Skyhook().command(Measurements(**{**_m([0.1], [0.0]).__dict__,
                                          "body_velocity_m_s": None}), None)  # fmt: skip


def test_the_estimator_is_the_exact_leaky_integrator():
    """A sinusoidal acceleration at 1.2 Hz sampled at 100 Hz: after the transient the estimate
    is the velocity through the high-pass ω/sqrt(ω² + ω_c²), phase lead atan(ω_c/ω)."""
    est, dt, f = BodyVelocityEstimator(cutoff_hz=0.2), 0.01, 1.2
    w, wc = 2 * np.pi * f, 2 * np.pi * 0.2
    t = np.arange(0, 40.0, dt)
    state = ControllerState(1)
    out = np.array([est.update(state, np.array([np.cos(w * tk)]), dt)[0] for tk in t])
    tail = t > 30.0
    gain = w / np.hypot(w, wc)
    expected = gain / w * np.sin(w * t + np.arctan(wc / w))  # of the continuous filter
    # an acceleration held over the step that follows its sample reaches the estimate half a
    # step early: the update at t_k is the continuous filter's output at t_k + dt/2
    expected_half = gain / w * np.sin(w * (t + dt / 2) + np.arctan(wc / w))
    assert np.max(np.abs(out[tail] - expected_half[tail])) < 2e-3 * gain / w
    assert np.max(np.abs(out[tail] - expected[tail])) > 1e-3 * gain / w  # the half-step shows


def test_realizable_load_sets_the_commanded_damping_where_it_can():
    load_map = LoadMap.of(PRESET)
    stroke = np.linspace(-0.05, 0.05, 11)
    top = load_map.short_circuit_damping_n_s_per_m(stroke)
    wanted = np.concatenate([[0.0], np.full(9, 1200.0), [1e6]])
    load = realizable_load(load_map, wanted, stroke)
    assert load[0] == np.inf and load[-1] == 0.0  # open circuit; beyond the band: short
    np.testing.assert_allclose(load_map.damping_n_s_per_m(load[1:-1], stroke[1:-1]), 1200.0,
                               rtol=1e-12)  # fmt: skip
    assert np.all(load >= 0.0) and top[-1] < 1e6


def test_a_window_from_the_start_is_the_plain_run_and_its_ledger_closes():
    sim_a = QuarterCarSimulator(PRESET.absorber, vehicle=CAR, installation=PRESET.installation,
                                battery=PRESET.battery)  # fmt: skip
    sim_b = QuarterCarSimulator(PRESET.absorber, vehicle=CAR, installation=PRESET.installation,
                                battery=PRESET.battery)  # fmt: skip
    roads = _roads("D", range(2), 12.0)
    for sim in (sim_a, sim_b):
        sim.reset(roads, 20.0)
    sim_b.restart_statistics()  # at the start: nothing to discard
    for sim in (sim_a, sim_b):
        sim.run(5.0, PRESET.nominal_load_resistance_ohm)
    a, b = energy_metrics_from_sums(sim_a.sums()), energy_metrics_from_sums(sim_b.sums())
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    sim_a.restart_statistics()  # a window after 5 s
    sim_a.run(5.0, PRESET.nominal_load_resistance_ohm)
    window = sim_a.sums()
    np.testing.assert_allclose(window.duration_s, 5.0)
    assert energy_metrics_from_sums(window)["energy_balance_error"].max() < 2e-5


def test_skyhook_with_a_floor_beats_the_nominal_fixed_load_and_travel_falls_with_damping():
    """Class C at 20 m/s, 4 roads x 30 s after 5 s: continuous skyhook (floor 200 N s/m) lowers
    a_w against the preset's nominal load (400 N s/m), on sensors too; maximum and rms travel
    fall monotonically with fixed damping."""
    roads = _roads("C", range(4), 40.0)
    run = lambda law: rollout(PRESET, CAR, law, roads, 20.0, 30.0, 5.0)  # noqa: E731
    nominal = run(FixedLoad(load_resistance_ohm=PRESET.nominal_load_resistance_ohm))
    sky = Skyhook(sky_damping_n_s_per_m=2500, min_damping_n_s_per_m=200)
    for law in (sky, SensorLaw(law=sky)):
        result = run(law)
        # measured 5-7 % lower on every road
        assert np.all(result["weighted_rms_accel"] < 0.97 * nominal["weighted_rms_accel"])
    travel = [run(FixedDamping(damping_n_s_per_m=c)) for c in (150, 400, 1200, 3000)]
    for key in ("rms_suspension_travel", "max_suspension_travel"):
        means = [np.mean(t[key]) for t in travel]
        assert all(a > b for a, b in itertools.pairwise(means)), (key, means)


def test_the_lqr_gain_is_optimal_for_its_design_model():
    """The Riccati gain against perturbed gains: with white road velocity (it enters the tyre
    deflection's rate), the stationary cost rate trace(Gᵀ P G), P from the closed loop's
    Lyapunov equation with the stage cost [x; F]ᵀ [[Q, S], [Sᵀ, R]] [x; F] at F = -K x,
    is least at K; the closed loop is stable."""
    from scipy.linalg import solve_continuous_lyapunov

    from regen_suspension.control.controllers import ClippedLqr

    law = ClippedLqr()
    k_opt = law.gain()
    car = VEHICLES[law.vehicle]
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    k, k_t = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m
    a = np.array([[0, 1, 0, -1], [-k / m_s, 0, 0, 0], [0, 0, 0, 1],
                  [k / m_u, 0, -k_t / m_u, 0]], dtype=float)  # fmt: skip
    b = np.array([0.0, 1 / m_s, 0.0, -1 / m_u])
    g = np.array([0.0, 0.0, -1.0, 0.0])

    def cost(gain):
        a_cl = a - np.outer(b, gain)
        assert np.all(np.linalg.eigvals(a_cl).real < 0)
        accel = np.array([-k / m_s, 0, 0, 0]) - gain / m_s  # a_s = (-k s + F)/m_s
        stage = np.outer(accel, accel) + np.diag([law.travel_weight_1_per_s4, 0,
                                                   law.tyre_weight_1_per_s4, 0])  # fmt: skip
        stage += law.force_weight_1_per_kg2 * np.outer(gain, gain)
        p = solve_continuous_lyapunov(a_cl.T, -stage)
        return g @ p @ g

    best = cost(k_opt)
    rng = np.random.default_rng(4)
    for _ in range(20):
        assert cost(k_opt * (1 + 0.05 * rng.standard_normal(4))) > best


def test_the_tyre_deflection_from_the_accelerometers_follows_the_true_one():
    """The sensors' LQR reads the tyre deflection from the corner's force balance: at the
    nominal load its error is under 10 % of the true deflection's rms on classes B and C
    (measured 7 and 4.5 %) and under 25 % on D (17 %: the end stops' hits excite the tyre's
    damping and the mount's node, which the balance leaves out); dropping the wheel's mass
    from the balance (a plausible slip) fails."""
    from regen_suspension.control.closed_loop import _simulator, measurements
    from regen_suspension.control.controllers import tyre_deflection_from_accelerations

    sim = _simulator(PRESET, CAR, None)
    sim.reset([IsoRoad(road_class=c).profile(600.0, np.random.default_rng(0)) for c in "BCD"], 20.0)
    view, estimate, true, body_only = sim.kernel_view(), [], [], []
    for k in range(1500):
        sim.step(PRESET.nominal_load_resistance_ohm)
        m = measurements(view, 0.01, True)
        if k >= 200:
            estimate.append(tyre_deflection_from_accelerations(
                "passenger_v1", m.body_accel_m_s2, m.wheel_accel_m_s2))  # fmt: skip
            body_only.append(-CAR.sprung_mass_kg * m.body_accel_m_s2 / CAR.tire_stiffness_n_per_m)
            true.append(m.tyre_deflection_m)
    estimate, true, body_only = np.array(estimate), np.array(true), np.array(body_only)
    error = (estimate - true).std(axis=0) / true.std(axis=0)
    assert np.all(error < [0.1, 0.1, 0.25]), error
    assert np.all((body_only - true).std(axis=0) > 0.3 * true.std(axis=0))


def test_the_lqr_runs_on_sensors_and_stays_close_to_its_full_state_self():
    from regen_suspension.control.controllers import ClippedLqr

    roads = _roads("C", range(3), 25.0)
    law = ClippedLqr()
    full = rollout(PRESET, CAR, law, roads, 20.0, 20.0, 3.0)
    sensors = rollout(PRESET, CAR, SensorLaw(law=law), roads, 20.0, 20.0, 3.0)
    ratio = sensors["weighted_rms_accel"] / full["weighted_rms_accel"]
    assert np.all(np.abs(ratio - 1) < 0.1), ratio
