"""The compiled path against references it does not share: the kernel's absorber terms against
the numpy models at thousands of random states, the compiled right-hand side against the
quarter-car equations assembled here from the models' fields, the RSA car at a fixed load
against its exact linearized response, and the adaptive integrator against scipy's DOP853."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import port_batch, rhs_batch
from regen_suspension.engine.stages import etd_coefficients, phi_functions
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.metrics.iso2631 import wk_analog
from regen_suspension.metrics.ride import ride_metrics_from_sums
from regen_suspension.models.absorber import Friction
from regen_suspension.models.damper import HydraulicDamper, LinearDamper
from regen_suspension.models.quarter_car import (
    QuarterCar,
    car_kernel_parameters,
    stop_elastic,
    stop_force,
)
from regen_suspension.models.road import BumpRoad, IsoRoad, road_sample
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

PRESET = vehicle_scale_rsa()
CAR = QuarterCar()
N = 4000


def _random_strokes(rng, absorber, n=N):
    mech = absorber.mechanism
    x = rng.uniform(0.97 * mech.stroke_min_m, 0.97 * mech.stroke_max_m, n)
    v = rng.uniform(-3.0, 3.0, n)
    return x, v


def _close(kernel, reference, what, rtol=1e-12):
    scale = np.maximum(np.abs(reference), np.max(np.abs(reference)) * 1e-9)
    worst = np.max(np.abs(kernel - reference) / scale)
    assert worst <= rtol, f"{what}: worst relative deviation {worst:.3g}"


def test_kernel_rsa_terms_equal_the_absorber_model(rng):
    """Inertance, force, every power and the current of the compiled port against
    ``RegenerativeAbsorber.evaluate`` (which reads the model's fields, not the packed
    parameters), with the ratings binding on part of the samples."""
    absorber = PRESET.absorber
    kind, params = absorber.kernel_parameters()
    x, v = _random_strokes(rng, absorber)
    loads = np.concatenate([[0.0, np.inf], 10 ** rng.uniform(-3, 3, N - 2)])
    out = port_batch(kind, params, loads, x, v, np.zeros(N))
    ref = absorber.evaluate(x, v, np.zeros(N), loads)
    gen = ref.generator
    _close(out[:, 0], ref.inertance_kg, "inertance")
    _close(out[:, 1], ref.non_inertial_force_n, "force")
    _close(out[:, 3], gen.harvested_power_w, "harvested power")
    _close(out[:, 4], gen.copper_loss_w, "copper loss")
    _close(out[:, 5], gen.threshold_loss_w, "threshold loss")
    _close(out[:, 6], ref.friction_loss_w, "friction loss")
    _close(out[:, 7], gen.current_a, "current")
    _close(out[:, 10], ref.rotor_speed_rad_s, "rotor speed")
    rated_current, rated_power = absorber.generator.kernel_ratings
    at_current = np.isclose(np.abs(gen.current_a), rated_current, rtol=1e-12)
    at_power = np.isclose(gen.harvested_power_w, rated_power, rtol=1e-9)
    assert at_current.mean() > 0.02 and at_power.mean() > 0.02  # both ratings are exercised
    assert (np.abs(out[:, 7]) < 1e-300).mean() > 0.005  # and the threshold's dead zone


def test_kernel_inductive_terms_equal_the_machine_model(rng):
    """With inductance the port returns the current's forcing and decay rate: N - λ i is the
    model's di/dt, and the armature's electrical power is the load's plus the magnetic."""
    machine = PRESET.absorber.generator.model_copy(update={"inductance_h": 2.5e-4})
    absorber = PRESET.absorber.model_copy(update={"generator": machine})
    kind, params = absorber.kernel_parameters()
    x, v = _random_strokes(rng, absorber)
    loads = 10 ** rng.uniform(-3, 3, N)
    current = rng.uniform(-200.0, 200.0, N)
    out = port_batch(kind, params, loads, x, v, current)
    ref = absorber.evaluate(x, v, np.zeros(N), loads, current_a=current)
    gen = ref.generator
    _close(out[:, 8] - out[:, 9] * current, gen.current_rate_a_s, "di/dt", rtol=1e-10)
    # the model subtracts L i di/dt from e i and the test adds it back: cancellation
    _close(out[:, 3], gen.harvested_power_w + gen.magnetic_power_w, "electrical", rtol=5e-10)
    _close(out[:, 1], ref.non_inertial_force_n, "force")
    _close(out[:, 9], (machine.armature_resistance_ohm + loads) / 2.5e-4, "decay rate")


@pytest.mark.parametrize("damper", [LinearDamper(), HydraulicDamper()])
def test_kernel_damper_terms_equal_the_damper_models(damper, rng):
    kind, params = damper.kernel_parameters()
    v = rng.uniform(-2.0, 2.0, N)
    coefficient = rng.uniform(0.0, 5000.0, N)
    out = port_batch(kind, params, coefficient, np.zeros(N), v, np.zeros(N))
    if isinstance(damper, LinearDamper):
        reference = np.array([LinearDamper(coefficient_n_s_per_m=c).force(u)
                              for c, u in zip(coefficient, v, strict=True)])  # fmt: skip
    else:
        reference = damper.force(v)
    _close(out[:, 1], reference, "damper force")
    _close(out[:, 2], -reference * v, "damper loss")


def _reference_rhs(car, installation, absorber, y, z_road, zd_road, load):
    """The quarter-car equations (docs/physics.md §5) assembled from the models' fields."""
    m_s, m_u, g = car.sprung_mass_kg, car.unsprung_mass_kg, car.gravity_m_s2
    mr, x0 = installation.motion_ratio, installation.static_stroke_m
    stops = car.end_stops
    s = y[:, L.ZS] - y[:, L.ZU]
    sd = y[:, L.VS] - y[:, L.VU]
    port = absorber.evaluate(x0 + mr * s, mr * sd, np.zeros(s.size), load)
    b = mr * mr * port.inertance_kg
    f_wheel = mr * port.non_inertial_force_n
    stop_args = (stops.bump_travel_m, stops.rebound_travel_m, stops.stiffness_n_per_m,
                 stops.cubic_stiffness_n_per_m3, stops.solid_penetration_m,
                 stops.solid_stiffness_n_per_m, stops.solid_onset_m)  # fmt: skip
    f_stop = stop_force(s, sd, *stop_args, stops.damping_n_s_per_m, stops.damping_ramp_m)
    compression = car.static_tire_compression_m + z_road - y[:, L.ZU]
    rate = zd_road - y[:, L.VU]
    f_tyre = car.tire_stiffness_n_per_m * compression + car.tire_damping_n_s_per_m * rate
    f_tyre = np.where((compression > 0) & (f_tyre > 0), f_tyre, 0.0)  # it only pushes
    q_s = -car.spring_stiffness_n_per_m * s + f_wheel + f_stop
    q_u = -m_u * g - (m_s * g - car.spring_stiffness_n_per_m * s) - f_wheel - f_stop + f_tyre
    det = m_s * m_u + b * (m_s + m_u)
    a_s = ((m_u + b) * q_s + b * q_u) / det
    a_u = (b * q_s + (m_s + b) * q_u) / det
    elastic = np.zeros_like(s)
    for side, p in ((-1.0, -stops.bump_travel_m - s), (1.0, s - stops.rebound_travel_m)):
        force, _ = stop_elastic(p, *stop_args[2:])
        elastic += np.where(p > 0, side * force * sd, 0.0)
    gen = port.generator
    return {
        "body acceleration": (L.VS, a_s),
        "wheel acceleration": (L.VU, a_u),
        "road power": (L.E_ROAD, f_tyre * zd_road),
        "tyre damping": (
            L.E_TYRE,
            f_tyre * rate - car.tire_stiffness_n_per_m * np.maximum(compression, 0) * rate,
        ),
        "stop damping": (L.E_STOP, -f_stop * sd - elastic),
        "harvested": (L.E_HARVESTED, gen.harvested_power_w),
        "copper": (L.E_COPPER, gen.copper_loss_w),
        "threshold": (L.E_THRESHOLD, gen.threshold_loss_w),
        "friction": (L.E_FRICTION, port.friction_loss_w),
    }


def test_compiled_right_hand_side_equals_the_quarter_car_equations(rng):
    """Random states over the whole travel (stops and their solid contact, tyre lift-off)
    through the compiled right-hand side against the equations built here."""
    absorber, installation = PRESET.absorber, PRESET.installation
    kind, params = absorber.kernel_parameters()
    y = np.zeros((N, L.N_STATE))
    y[:, L.ZU] = rng.uniform(-0.05, 0.05, N)
    y[:, L.ZS] = y[:, L.ZU] + rng.uniform(-0.1, 0.1, N)
    y[:, L.VS], y[:, L.VU] = rng.uniform(-2, 2, N), rng.uniform(-4, 4, N)
    z_road = y[:, L.ZU] + rng.uniform(-0.04, 0.05, N)
    zd_road = rng.uniform(-3, 3, N)
    load = 10 ** rng.uniform(-2, 2, N)
    car = CAR.model_copy(update={"tire_damping_n_s_per_m": 150.0})
    veh = np.tile(car_kernel_parameters(car, installation), (N, 1))
    dy, _, status = rhs_batch(y, veh, kind, params, load, z_road, zd_road)
    assert not status.any()
    reference = _reference_rhs(car, installation, absorber, y, z_road, zd_road, load)
    for what, (column, value) in reference.items():
        _close(dy[:, column], value, what, rtol=1e-11)
    s = y[:, L.ZS] - y[:, L.ZU]
    stops = CAR.end_stops
    assert (s < -stops.bump_travel_m - stops.solid_penetration_m).mean() > 0.02  # solid
    assert (z_road - y[:, L.ZU] + CAR.static_tire_compression_m < 0).mean() > 0.02  # lift-off


def _linear_response(car, road, speed, damping, inertance):
    """Stationary RMS responses of the linear quarter car with an inerter b between body and
    wheel, by the frequency integral over the road's band."""
    f = np.geomspace(road.n_min_cycles_per_m * speed, road.n_max_cycles_per_m * speed, 200001)
    w = 2 * np.pi * f
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    k, k_t, c, b = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m, damping, inertance
    a11 = -(w**2) * (m_s + b) + 1j * w * c + k
    a12 = w**2 * b - (1j * w * c + k)
    a22 = -(w**2) * (m_u + b) + 1j * w * c + k + k_t
    det = a11 * a22 - a12 * a12
    z_s, z_u = -a12 * k_t / det, a11 * k_t / det
    s_road = road.psd(f / speed) / speed

    def band_rms(h):
        return float(np.sqrt(np.trapezoid(np.abs(h) ** 2 * s_road, f)))

    accel = -(w**2) * z_s
    return {
        "weighted_rms_accel": band_rms(accel * wk_analog(f)),
        "rms_body_accel": band_rms(accel),
        "rms_suspension_travel": band_rms(z_s - z_u),
        "rms_dynamic_tire_load_ratio": band_rms(k_t * (1 - z_u)) / car.static_tire_load_n,
    }


def test_rsa_car_at_a_fixed_load_matches_its_exact_linearized_response():
    """On class A at 20 m/s the stroke stays within ±6 mm, where g varies by ±1.5 %: the RSA
    (no threshold, friction or ratings) is then an inerter b = MR² J_tot g(x0)² in parallel
    with a damper c = MR² (r g(x0) k)² (1 + mesh loss) / (R_a + R_L)."""
    gen = PRESET.absorber.generator.model_copy(
        update={"threshold_voltage_v": 0.0, "rated_current_a": None, "rated_power_w": None}
    )
    absorber = PRESET.absorber.model_copy(update={"generator": gen, "friction": Friction()})
    installation = PRESET.installation
    mr, x0 = installation.motion_ratio, installation.static_stroke_m
    g0 = float(absorber.mechanism.transmission(x0)[0])
    load = 0.1
    lever = mr * absorber.gear_ratio * g0 * gen.emf_constant_v_s_per_rad
    damping = lever**2 * (1 + absorber.mesh_loss_factor) / (gen.armature_resistance_ohm + load)
    inertance = mr**2 * absorber.total_inertia_kg_m2 * g0**2
    road, speed, duration = IsoRoad(road_class="A"), 20.0, 200.0
    sim = QuarterCarSimulator(absorber, vehicle=CAR, installation=installation)
    profiles = [road.profile(speed * (duration + 1), np.random.default_rng(s)) for s in range(4)]
    sim.reset(profiles, speed)
    sums, _ = sim.run(duration, load)
    simulated = ride_metrics_from_sums(sums)
    exact = _linear_response(CAR, road, speed, damping, inertance)
    assert np.max(sums.max_deflection) < 0.008
    for name, value in exact.items():  # achieved: within 0.06 %
        assert np.mean(simulated[name]) == pytest.approx(value, rel=0.002), name
    no_inerter = _linear_response(CAR, road, speed, damping, 0.0)  # the inerter is visible:
    key = "rms_dynamic_tire_load_ratio"
    assert abs(no_inerter[key] / exact[key] - 1) > 0.03


def _reference_run(sim, command, t_end):
    """Integrate the compiled right-hand side of car 0 with scipy's DOP853 (tight
    tolerances, its own step control) from the simulator's initial state. The armature's
    di/dt = N - λ i and the load's power (the armature's less the magnetic) are rebuilt from
    the right-hand side's outputs."""
    veh, kind, params = sim.veh[:1], sim.kind, sim.absorber_params
    road, spacing, speed = sim.road[0], sim.spacing, sim.speed[0]
    inductance = sim.absorber.generator.inductance_h
    cmd = np.array([command])

    def rhs(t, y):
        z, slope = road_sample(road, spacing, sim.distance0[0] + speed * t)
        dy, aux, _ = rhs_batch(y[None, :], veh, kind, params, cmd, np.array([z]),
                               np.array([speed * slope]))  # fmt: skip
        dy = dy[0]
        if inductance > 0:
            dy[L.CURRENT] -= aux[0, L.X_DECAY] * y[L.CURRENT]
            dy[L.E_HARVESTED] -= inductance * y[L.CURRENT] * dy[L.CURRENT]
        return dy

    return solve_ivp(rhs, (0.0, t_end), sim.y[0].copy(), method="DOP853", rtol=1e-11,
                     atol=1e-13, max_step=2e-4)  # fmt: skip


def _deviations(sim, reference):
    """Largest deviation of the states and of the energy flows, each relative to its range
    over the run."""
    end = reference.y[:, -1]
    scale = np.maximum(np.max(np.abs(reference.y), axis=1), 1e-12)
    deviation = np.abs(sim.y[0] - end) / scale
    states = [L.ZS, L.ZU, L.VS, L.VU, L.CURRENT]
    return np.max(deviation[states]), np.max(deviation[L.E_ROAD :])


@pytest.mark.parametrize("step", [1e-3, 1e-4])
def test_adaptive_integrator_matches_dop853_through_end_stop_hits(step):
    """A 12 cm bump at 12 m/s drives the RSA car into its bump stop, into the solid contact,
    and the wheel off the ground: the kernel's sub-stepped RK4 against DOP853 on the same
    right-hand side, states and every energy flow; tenfold finer steps, tenfold closer."""
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    config = SimulationConfig(physics_step_s=step, control_interval_s=0.01)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=CAR, installation=PRESET.installation,
                              config=config)  # fmt: skip
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = _reference_run(sim, load, t_end)
    sums, _ = sim.run(t_end, load)
    assert sums.max_solid_penetration_m[0] > 1e-4 and sums.substeps_added[0] > 50
    assert sums.liftoff_time_s[0] > 0.0
    states, energies = _deviations(sim, reference)
    # achieved at 1 ms: 2.9e-5 (states), 1.9e-4 (energies)
    assert states <= 1e-4 * (step / 1e-3) and energies <= 6e-4 * (step / 1e-3), (states, energies)
    assert energy_metrics_from_sums(sums)["energy_balance_error"][0] < 2e-5


def test_exponential_armature_update_matches_dop853():
    """With L = 0.25 mH at 0.3 ohm (a 0.6 ms time constant) on class C, the exponential
    update of the current against DOP853 on the same right-hand side (without the diode
    threshold, whose sign switch at zero current would stall DOP853's step control)."""
    machine = PRESET.absorber.generator.model_copy(
        update={"inductance_h": 2.5e-4, "threshold_voltage_v": 0.0}
    )
    absorber = PRESET.absorber.model_copy(update={"generator": machine})
    road = IsoRoad(road_class="C").profile(20.0 * 2, np.random.default_rng(3))
    sim = QuarterCarSimulator(absorber, vehicle=CAR, installation=PRESET.installation)
    sim.reset(road, 20.0)
    reference = _reference_run(sim, 0.3, 1.0)
    sim.run(1.0, 0.3)
    states, energies = _deviations(sim, reference)
    assert states <= 6e-5 and energies <= 5e-4, (states, energies)  # achieved 2.0e-5, 1.5e-4


def test_exponential_update_is_exact_for_a_constant_forcing():
    """di/dt = N - λ i with N constant: ETDRK4 gives the exact
    e^{-λh} i + (1 - e^{-λh}) N/λ for every λh from 1e-8 to 1e8 and at open circuit."""
    h, i0, forcing = 1e-3, 3.0, 5e4
    for decay in np.concatenate([np.geomspace(1e-5, 1e11, 60), [np.inf]]):
        z = -decay * h
        exact = 0.0 if np.isinf(decay) else np.exp(z) * i0 - np.expm1(z) / decay * forcing
        coefficients = np.zeros((7, 1))
        etd_coefficients(decay, h, coefficients, 0)
        co = coefficients[:, 0]
        update = co[1] * i0 + (co[4] + 4 * co[5] + co[6]) * forcing
        assert update == pytest.approx(exact, rel=1e-12, abs=1e-300), decay
        stage = co[2] * i0 + co[3] * forcing  # the half step, exactly
        half = 0.0 if np.isinf(decay) else np.exp(z / 2) * i0 - np.expm1(z / 2) / decay * forcing
        assert stage == pytest.approx(half, rel=1e-12, abs=1e-300), decay
    for z in (-0.49, -0.5, -0.51, -3.0):  # series and closed forms agree where they meet
        p1, p2, p3 = phi_functions(z)
        e = np.exp(z)
        assert p1 == pytest.approx((e - 1) / z, rel=1e-14)
        assert p2 == pytest.approx((e - 1 - z) / z**2, rel=1e-13)
        assert p3 == pytest.approx((e - 1 - z - z * z / 2) / z**3, rel=1e-12)


def test_inductive_armature_is_stable_up_to_open_circuit():
    """L = 0.25 mH gives electrical time constants from 2 ms (short circuit) to 0 (open
    circuit): every load, and bang-bang switching between the two, runs finite with the
    ledger closed; at open circuit the current stays zero, as without inductance."""
    machine = PRESET.absorber.generator.model_copy(update={"inductance_h": 2.5e-4})
    absorber = PRESET.absorber.model_copy(update={"generator": machine})
    road = IsoRoad(road_class="D")
    profiles = [road.profile(20.0 * 11, np.random.default_rng(s)) for s in range(6)]
    loads = np.array([0.0, 0.3, 3.0, 30.0, np.inf, 0.0])
    sims = {}
    for name, rsa in (("inductive", absorber), ("quasi-static", PRESET.absorber)):
        sim = QuarterCarSimulator(rsa, vehicle=CAR, installation=PRESET.installation)
        sim.reset(profiles, 20.0)
        for k in range(1000):
            command = loads.copy()
            command[5] = np.inf if (k // 3) % 2 else 0.0  # bang-bang every 30 ms
            sim.step(command)
        sims[name] = sim
    sim = sims["inductive"]
    assert np.all(np.isfinite(sim.y)) and not sim.status.any()
    energy = energy_metrics_from_sums(sim.sums())
    assert np.all(energy["energy_balance_error"] <= 1e-4)
    assert np.all(energy["mean_harvested_power_w"][[0, 1, 2, 3, 5]] > 0)
    assert np.array_equal(sim.y[4], sims["quasi-static"].y[4])  # open circuit: no current
    # a 2 ms time constant lags the current a little: the ride moves by about 1 % where no
    # stop is hit (where one is, a hit more or less moves a_w by several per cent)
    lag = ride_metrics_from_sums(sim.sums())["weighted_rms_accel"][:3]
    quasi = ride_metrics_from_sums(sims["quasi-static"].sums())["weighted_rms_accel"][:3]
    assert np.all(np.abs(lag / quasi - 1) < 0.025)


def test_a_stiff_damper_is_sub_stepped_to_the_exact_response():
    """9e4 N s/m puts the damping rate c/μ (2900 1/s) past RK4's stability limit at 1 ms,
    where the run once went silently wrong (a_w of 12 298 m/s² on class C). Sub-stepped, the
    car's body acceleration on class A (no lift-off, no stops: a linear car) is the exact
    response of the linear model to the road it drove (scipy's lsim, a matrix exponential
    with the road linear between the trace's samples): the residual within 1e-3 of the
    response's RMS (measured 2.3e-4 and 2.8e-4), the RMS itself within 2e-4 (6e-5); past the
    sub-step cap the command is refused, naming the damping and the largest allowed."""
    from scipy import signal

    car, road, c = QuarterCar(), IsoRoad(road_class="A"), 9e4
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=c), vehicle=car)
    sim.reset([road.profile(20.0 * 21, np.random.default_rng(s)) for s in range(2)], 20.0)
    sums, trace = sim.run(20.0, c, record=True)
    assert np.all(sums.substeps_added >= 8e4)  # about five sub-steps per physics step
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    k, k_t = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m
    a = np.array([[0, 1, 0, 0], [-k / m_s, -c / m_s, k / m_s, c / m_s], [0, 0, 0, 1],
                  [k / m_u, c / m_u, -(k + k_t) / m_u, -c / m_u]])  # fmt: skip
    model = (a, np.array([[0], [0], [0], [k_t / m_u]]), a[1:2], np.zeros((1, 1)))
    for car_index in range(2):
        z_r, t = trace["road_m"][car_index], trace["time_s"][car_index]
        start = [z_r[0], 0.0, z_r[0], 0.0]  # the car starts level on its road, at rest
        _, exact, _ = signal.lsim(model, z_r, t - t[0], X0=start, interp=True)
        simulated = trace["body_accel_m_s2"][car_index]
        scale = np.sqrt(np.mean(exact**2))
        assert np.sqrt(np.mean((simulated - exact) ** 2)) < 1e-3 * scale
        assert np.sqrt(np.mean(simulated**2)) == pytest.approx(scale, rel=2e-4)
    assert np.all(energy_metrics_from_sums(sums)["energy_balance_error"] < 1e-8)
    with pytest.raises(ValueError, match=r"damping .* the largest this car allows is"):
        sim.step(1e7)


def test_a_contact_too_stiff_for_the_step_is_refused_naming_it():
    stiff = QuarterCar(end_stops=CAR.end_stops.model_copy(update={"solid_stiffness_n_per_m": 1e12}))
    with pytest.raises(
        ValueError, match=r"end_stops .*solid_stiffness_n_per_m.* physics_step_s <="
    ):
        QuarterCarSimulator(PRESET.absorber, vehicle=stiff, installation=PRESET.installation)


KNOWN_LIMIT = pytest.mark.xfail(
    strict=True,
    reason="known limit of the legacy generator options (power rating, inductance), unused by "
    "the v1 chain: the ratings' kinks and the inductive armature's quadrature",
)


@KNOWN_LIMIT
def test_an_inductive_armature_at_its_current_rating_matches_dop853():
    """The 12 cm bump of test_kernel_independent at 12 m/s with L = 0.25 mH (no diode
    threshold, so that DOP853's step control does not stall): the current reaches its 150 A
    rating, where di/dt jumps to zero (generator.inductive_current_split) inside a step that
    is not redone; at 1 ms it overshoots to 151.7 A and stays there. States against DOP853:
    1.2e-3 at 1 ms and 2.7e-4 at 0.1 ms (first order); with the rating out of reach (1e5 A,
    1 GW) 5.0e-6 and 6.0e-7. Bound: the 1 ms bound of the non-inductive test (1e-4)."""
    from regen_suspension.models.road import BumpRoad

    rsa = vehicle_scale_rsa()
    machine = rsa.absorber.generator.model_copy(
        update={"inductance_h": 2.5e-4, "threshold_voltage_v": 0.0}
    )
    absorber = rsa.absorber.model_copy(update={"generator": machine})
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    config = SimulationConfig(control_interval_s=0.01)
    sim = QuarterCarSimulator(absorber, installation=rsa.installation, config=config)
    sim.reset(road, 12.0)
    reference = _reference_run(sim, 0.3, 0.6)
    sim.run(0.6, 0.3)
    assert np.max(np.abs(reference.y[4])) >= 150.0 - 1e-6  # the rating binds
    states, _ = _deviations(sim, reference)
    assert states <= 1e-4, states
