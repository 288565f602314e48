"""Checks of the compiled path that mutation testing found missing
(``benchmarks/mutation_runner.py``, ``benchmarks/results/mutations.md``): the stored energy
the ledger subtracts and the road-energy throughput that scales it; the harvested power and
energy with inductance; the port's incremental damping that sizes the sub-steps; where the
kernel holds the stroke and which state a failed car keeps; the statistics that only the
sub-steps can see (the deepest solid penetration) and the others (largest deflection, stop
hits, sub-step count); the exponential update through sub-steps; Heun and Euler; the sensors.
References: the models' fields, closed forms, scipy (quad, DOP853)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.chunk import N_ROWS, R_AUX, R_Y
from regen_suspension.engine.dynamics import port_batch, rhs_batch
from regen_suspension.engine.integrator import energies
from regen_suspension.engine.step_size import DAMPING_STEP, KINK_SUBSTEPS, _branches, _substeps
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.quarter_car import (
    V_BUMP,
    V_CT,
    V_DELTA0,
    V_KT,
    V_REBOUND,
    EndStops,
    QuarterCar,
    car_kernel_parameters,
    stop_elastic,
)
from regen_suspension.models.road import BumpRoad, IsoRoad, road_sample
from regen_suspension.simulation.simulator import (
    FAILURE_STROKE,
    QuarterCarSimulator,
    SimulationConfig,
)

PRESET = vehicle_scale_rsa()
CAR = QuarterCar(tire_damping_n_s_per_m=150.0)
N = 2000


def _inductive(absorber, inductance_h=2.5e-4, **generator):
    machine = absorber.generator.model_copy(update={"inductance_h": inductance_h, **generator})
    return absorber.model_copy(update={"generator": machine})


def _random_states(rng, n=N):
    """States over the whole travel (both stops and their solid contact, tyre lift-off)."""
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZU] = rng.uniform(-0.05, 0.05, n)
    y[:, L.ZS] = y[:, L.ZU] + rng.uniform(-0.1, 0.1, n)
    y[:, L.VS], y[:, L.VU] = rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)
    z_road = y[:, L.ZU] + rng.uniform(-0.04, 0.05, n)
    return y, z_road


def _worst(kernel, reference):
    scale = np.maximum(np.abs(reference), np.max(np.abs(reference)) * 1e-9)
    return np.max(np.abs(kernel - reference) / scale)


def test_stored_energy_is_the_sum_of_the_models_energies(rng):
    """The stored energy whose change closes the ledger, at random states (stops engaged to
    their solid contact, tyre off the ground, an armature current): masses, gravity, the
    preloaded spring, the tyre, the stops (their force law integrated numerically), the
    rotor train (½ B(x) x'² from the absorber model) and the armature's ½ L i²."""
    absorber = _inductive(PRESET.absorber)
    installation = PRESET.installation
    kind, params = absorber.kernel_parameters()
    n = 400  # one quadrature per stop penetration
    y, z_road = _random_states(rng, n)
    y[:, L.CURRENT] = rng.uniform(-200.0, 200.0, n)
    road = np.repeat(z_road[:, None], 2, axis=1)  # a level road at z_road under each car
    veh = np.tile(car_kernel_parameters(CAR, installation), (n, 1))
    stored = energies(y, veh, kind, params, road, 1.0, np.full(n, 0.5))

    m_s, m_u, g = CAR.sprung_mass_kg, CAR.unsprung_mass_kg, CAR.gravity_m_s2
    stops = CAR.end_stops
    mr, x0 = installation.motion_ratio, installation.static_stroke_m
    s = y[:, L.ZS] - y[:, L.ZU]
    sd = y[:, L.VS] - y[:, L.VU]
    compression = np.maximum(CAR.static_tire_compression_m + z_road - y[:, L.ZU], 0.0)
    terms = {
        "kinetic": 0.5 * m_s * y[:, L.VS] ** 2 + 0.5 * m_u * y[:, L.VU] ** 2,
        "gravity": g * (m_s * y[:, L.ZS] + m_u * y[:, L.ZU]),
        # F_spring = m_s g - k s acts on s: its potential is -m_s g s + k s²/2
        "spring": -m_s * g * s + 0.5 * CAR.spring_stiffness_n_per_m * s * s,
        "tyre": 0.5 * CAR.tire_stiffness_n_per_m * compression**2,
        "rotor": 0.5 * absorber.reflected_mass_kg(x0 + mr * s) * (mr * sd) ** 2,
        "magnetic": 0.5 * absorber.generator.inductance_h * y[:, L.CURRENT] ** 2,
    }
    law = (stops.stiffness_n_per_m, stops.cubic_stiffness_n_per_m3, stops.solid_penetration_m,
           stops.solid_stiffness_n_per_m, stops.solid_onset_m)  # fmt: skip
    kinks = [stops.solid_penetration_m, stops.solid_penetration_m + stops.solid_onset_m]

    def stop_energy(depth):
        if depth <= 0.0:
            return 0.0
        force = lambda p: float(stop_elastic(p, *law)[0])  # noqa: E731
        return quad(force, 0.0, depth, points=[k for k in kinks if k < depth], epsabs=0,
                    epsrel=1e-13, limit=200)[0]  # fmt: skip

    bump = [stop_energy(p) for p in -stops.bump_travel_m - s]
    rebound = [stop_energy(p) for p in s - stops.rebound_travel_m]
    terms["stops"] = np.array(bump) + np.array(rebound)
    reference = sum(terms.values())
    scale = sum(np.abs(t) for t in terms.values())
    worst = np.max(np.abs(stored - reference) / scale)
    assert worst <= 5e-15, worst  # achieved 1.4e-15
    # every term is exercised: the sample reaches the solid contact and lifts the tyre off
    assert (s < -stops.bump_travel_m - stops.solid_penetration_m - stops.solid_onset_m).any()
    assert (s > stops.rebound_travel_m).any() and (compression == 0).any()
    rotor_share = np.max(terms["rotor"] / scale)
    assert rotor_share > 0.1  # a 1 % error in the rotor's energy would show


def test_road_energy_throughput_rate_is_the_absolute_road_power(rng):
    """The ledger's error is relative to ∫|P_road| dt: its rate is |F_tyre z_r'| with the
    tyre force of the model (unilateral, k_t δ + c_t δ')."""
    absorber, installation = PRESET.absorber, PRESET.installation
    kind, params = absorber.kernel_parameters()
    y, z_road = _random_states(rng)
    zd_road = rng.uniform(-3, 3, N)
    veh = np.tile(car_kernel_parameters(CAR, installation), (N, 1))
    dy, _, _ = rhs_batch(y, veh, kind, params, np.full(N, 0.3), z_road, zd_road)
    compression = CAR.static_tire_compression_m + z_road - y[:, L.ZU]
    f_tyre = CAR.tire_stiffness_n_per_m * compression + CAR.tire_damping_n_s_per_m * (
        zd_road - y[:, L.VU]
    )
    f_tyre = np.where((compression > 0) & (f_tyre > 0), f_tyre, 0.0)
    assert _worst(dy[:, L.E_ROAD_ABS], np.abs(f_tyre * zd_road)) <= 1e-15  # achieved 0
    assert (f_tyre * zd_road < 0).mean() > 0.2  # the road also takes energy back


def test_harvested_power_sensor_is_the_load_power_with_inductance(rng):
    """With inductance the sensor's harvested power is the load's, i² R_L, whatever the
    current's rate of change (the armature's e i less copper, threshold and L i di/dt)."""
    absorber = _inductive(PRESET.absorber, rated_current_a=None, rated_power_w=None)
    installation = PRESET.installation
    kind, params = absorber.kernel_parameters()
    y, z_road = _random_states(rng)
    y[:, L.CURRENT] = rng.uniform(-200.0, 200.0, N)
    y[:20, L.CURRENT] = 0.0  # from rest: conducting or not, by the emf against V_d
    load = 10 ** rng.uniform(-2, 2, N)
    veh = np.tile(car_kernel_parameters(CAR, installation), (N, 1))
    _, aux, status = rhs_batch(y, veh, kind, params, load, z_road, rng.uniform(-3, 3, N))
    assert not status.any()
    current = aux[:, L.X_CURRENT]
    assert np.array_equal(current, y[:, L.CURRENT])
    # the sensor is e i less the losses: their round-off
    assert _worst(aux[:, L.X_PHARV], current**2 * load) <= 1e-12  # achieved 3.0e-13


def test_port_damping_is_the_force_slope_at_rest(rng):
    """The port's largest incremental damping, which sizes the sub-steps, is the slope of
    the absorber model's force in the stroke rate at x' = 0 (no threshold or ratings:
    ((r g k)² (1 + mesh loss) / (R_a + R_L) + F_c / v_s + c_f), by a central difference."""
    gen = PRESET.absorber.generator.model_copy(
        update={"threshold_voltage_v": 0.0, "rated_current_a": None, "rated_power_w": None}
    )
    absorber = PRESET.absorber.model_copy(update={"generator": gen})
    kind, params = absorber.kernel_parameters()
    mech = absorber.mechanism
    n = 500
    x = rng.uniform(0.97 * mech.stroke_min_m, 0.97 * mech.stroke_max_m, n)
    loads = np.concatenate([[0.0, np.inf], 10 ** rng.uniform(-3, 3, n - 2)])
    out = port_batch(kind, params, loads, x, np.zeros(n), np.zeros(n))
    dv = 1e-6  # m/s; the difference's error is (dv/v_s)²/3 = 3.3e-9 of F_c tanh(x'/v_s)'s
    force = [absorber.evaluate(x, np.full(n, v), np.zeros(n), loads).non_inertial_force_n
             for v in (dv, -dv)]  # fmt: skip
    slope = -(force[0] - force[1]) / (2 * dv)
    assert _worst(out[:, 11], slope) <= 1e-8  # achieved 3.3e-9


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


def _dop853(sim, command, t_end, t_eval=None):
    """Car 0 of ``sim`` by scipy's DOP853 on the compiled right-hand side (tight tolerances,
    dense output), from the simulator's initial state, with the armature's decay -λ i and
    the magnetic power L i di/dt (not harvested) rebuilt, and one more state: the load's
    energy ∫ i² R_L dt (what reaches the load, by another route)."""
    veh, kind, params = sim.veh[:1], sim.kind, sim.absorber_params
    road, spacing, speed = sim.road[0], sim.spacing, sim.speed[0]
    inductance = sim.absorber.generator.inductance_h
    inductive = inductance > 0
    cmd = np.array([command])

    def rhs(t, y):
        z, slope = road_sample(road, spacing, sim.distance0[0] + speed * t)
        dy, aux, _ = rhs_batch(y[None, : L.N_STATE], veh, kind, params, cmd, np.array([z]),
                               np.array([speed * slope]))  # fmt: skip
        dy = dy[0]
        if inductive:
            dy[L.CURRENT] -= aux[0, L.X_DECAY] * y[L.CURRENT]
            dy[L.E_HARVESTED] -= inductance * y[L.CURRENT] * dy[L.CURRENT]
        return np.append(dy, aux[0, L.X_CURRENT] ** 2 * command)

    y0 = np.append(sim.y[0], 0.0)
    return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-11, atol=1e-13,
                     max_step=2e-4, dense_output=True, t_eval=t_eval)  # fmt: skip


@pytest.mark.parametrize("deepest_side", ["bump", "rebound"])
def test_deepest_solid_penetration_is_found_between_the_samples(deepest_side):
    """The solid contact rings at about 2 kHz, faster than the 1 ms physics samples: the
    deepest penetration into it, on either stop, must come from the sub-steps, as DOP853's
    dense solution finds it. A bump drives the wheel into the bump stop's solid contact; with
    20 mm of rebound travel the rebound after it goes deeper into the rebound stop's."""
    travel = 0.075 if deepest_side == "bump" else 0.02
    car = QuarterCar(end_stops=EndStops(rebound_travel_m=travel))
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=car, installation=PRESET.installation)
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = _dop853(sim, load, t_end)
    sums, trace = sim.run(t_end, load, record=True)
    stops = car.end_stops

    def depths(s):  # into the bump and the rebound stop's solid contact (m)
        beyond = np.array([-stops.bump_travel_m - s, s - stops.rebound_travel_m])
        return beyond - stops.solid_penetration_m

    # the dense solution on a 0.1 us grid around DOP853's deepest step point
    t_peak = reference.t[np.argmax(np.max(depths(reference.y[L.ZS] - reference.y[L.ZU]), 0))]
    dense = reference.sol(np.linspace(t_peak - 2e-4, t_peak + 2e-4, 4001))
    dense = depths(dense[L.ZS] - dense[L.ZU])
    deepest = np.max(dense)
    assert ["bump", "rebound"][np.argmax(np.max(dense, axis=1))] == deepest_side
    # achieved 1.2e-4 (bump), 2.1e-4 (rebound)
    assert sums.max_solid_penetration_m[0] == pytest.approx(deepest, rel=6e-4)
    # the physics samples alone see 71 % (bump), 69 % (rebound) of it
    deflection = trace["deflection_m"][0]
    assert np.max(depths(deflection)) < 0.8 * deepest
    # the statistics over the samples: the largest |s| (in compression with the short rebound
    # travel, in extension with the other), and the hits (entries into contact) of each stop
    assert sums.max_deflection[0] == np.max(np.abs(deflection))
    assert (-np.min(deflection) > np.max(deflection)) == (deepest_side == "rebound")
    contacts = (deflection < -stops.bump_travel_m, deflection > stops.rebound_travel_m)
    for hits, contact in zip((sums.bump_stop_hits, sums.rebound_stop_hits), contacts, strict=True):
        entries = np.count_nonzero(np.diff(contact.astype(int)) == 1) + int(contact[0])
        assert hits[0] == entries > 0


def test_harvested_energy_is_the_load_energy_with_inductance():
    """With L = 1 mH (a 2.4 ms time constant at 0.3 ohm) the harvested energy at each control
    step is the load's ∫ i² R_L dt by DOP853; the magnetic energy ½ L i² stays in the
    armature (the ledger counts it as stored) and is not harvested."""
    absorber = _inductive(PRESET.absorber, 1e-3, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = IsoRoad(road_class="C").profile(20.0 * 2, np.random.default_rng(3))
    sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(), installation=PRESET.installation)
    sim.reset(road, 20.0)
    load, steps = 0.3, 50
    t_eval = 0.01 * np.arange(1, steps + 1)
    reference = _dop853(sim, load, t_eval[-1], t_eval)
    harvested, magnetic = np.empty(steps), np.empty(steps)
    for k in range(steps):
        sim.step(load)
        harvested[k] = sim.y[0, L.E_HARVESTED]
        magnetic[k] = 0.5 * 1e-3 * sim.y[0, L.CURRENT] ** 2
    load_energy = reference.y[-1]
    worst = np.max(np.abs(harvested - load_energy)) / load_energy[-1]
    assert worst <= 2e-5
    # the magnetic energy would show, counted as harvest: 1.7 % of it, ~900x the tolerance
    assert np.max(magnetic) > 0.01 * load_energy[-1]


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


def test_exponential_armature_update_through_end_stop_hits_matches_dop853():
    """With L = 0.25 mH the bump of the DOP853 test drives the car into its stops, where the
    kernel sub-steps (sizes re-chosen within each physics step): the states and every
    energy flow against DOP853 on the same right-hand side (without the threshold and the
    ratings, whose switches DOP853 would have to resolve)."""
    absorber = _inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(), installation=PRESET.installation)
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = _dop853(sim, load, t_end)
    sums, _ = sim.run(t_end, load)
    assert sums.substeps_added[0] > 50
    end = reference.y[: L.N_STATE, -1]
    scale = np.max(np.abs(reference.y[: L.N_STATE]), axis=1)
    deviation = np.abs(sim.y[0] - end) / np.maximum(scale, 1e-12)
    states = [L.ZS, L.ZU, L.VS, L.VU, L.CURRENT]
    assert np.max(deviation[states]) <= 1.5e-5  # achieved 5.1e-6 (the current: 1.4e-6)
    assert np.max(deviation[L.E_ROAD :]) <= 1.1e-3  # achieved 3.6e-4 (the stops' damping)


def test_substeps_added_counts_the_sub_steps_beyond_one():
    """A still car with a linear damper whose damping rate c (1/m_s + 1/m_u) = 1750 1/s
    needs ceil(1750 h / DAMPING_STEP) = 4 sub-steps of every 1 ms step (docs/physics.md
    §9): 3 added per physics step."""
    car = QuarterCar()
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    damping = 1750.0 * m_s * m_u / (m_s + m_u)
    assert math.ceil(1750.0 * 1e-3 / DAMPING_STEP) == 4
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=damping), vehicle=car)
    sim.reset(BumpRoad(position_m=100.0).profile(10.0), 5.0)
    sums, _ = sim.run(0.5, damping)
    assert sums.substeps_added[0] == 3 * 500


def test_rk4_converges_at_its_order_with_inductance():
    """RK4 with its exponential armature update (ETDRK4) against DOP853 on class C with
    L = 0.25 mH: halving the step from 0.5 ms divides the error in the states and in the
    current by about 2^4 (at least 2^3.2). (Euler and Heun, which the helper's first version
    also checked, are no longer offered.)"""
    absorber = _inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = IsoRoad(road_class="C").profile(20.0 * 2, np.random.default_rng(3))
    load, t_end = 0.3, 0.5
    reference = None
    errors = []
    for step in (5e-4, 2.5e-4):
        config = SimulationConfig(physics_step_s=step)
        sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(),
                                  installation=PRESET.installation, config=config)  # fmt: skip
        sim.reset(road, 20.0)
        if reference is None:
            reference = _dop853(sim, load, t_end)
        sim.run(t_end, load)
        end = reference.y[: L.N_STATE, -1]
        scale = np.max(np.abs(reference.y[: L.N_STATE]), axis=1)
        deviation = np.abs(sim.y[0] - end) / np.maximum(scale, 1e-12)
        errors.append([np.max(deviation[[L.ZS, L.ZU, L.VS, L.VU]]), deviation[L.CURRENT]])
    observed = np.log2(np.divide(*errors))  # achieved at d1cb6bd: 3.8 (states), 3.5 (current)
    assert np.all(observed >= 0.8 * 4), observed


def test_sensors_are_the_state_at_the_end_of_each_interval():
    """At 10 m/s a 10 ms interval ends on a road sample (every 0.1 m): the sensors after each
    step read that sample's elevation, the deflection and rate of the state, the tyre force
    k_t (δ0 + z_r - z_u) and the stroke x0 + MR s, all at the interval's end."""
    installation = PRESET.installation
    car = QuarterCar()
    road = IsoRoad(road_class="D").profile(30.0, np.random.default_rng(4), spacing_m=0.01)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=car, installation=installation)
    sim.reset(road, 10.0)
    road = road.blended_in(0.0, 10.0 * sim.config.lead_in_s)  # the road as driven
    names = {name: j for j, name in enumerate(L.SENSOR_NAMES)}
    for k in range(1, 101):
        sim.step(0.3)
        sensors, y = sim.sensors[0], sim.y[0]
        s = y[L.ZS] - y[L.ZU]
        z_r = road.elevation_m[10 * k]
        assert sensors[names["road_m"]] == pytest.approx(z_r, rel=1e-12, abs=1e-15)
        assert sensors[names["deflection_m"]] == s
        assert sensors[names["deflection_rate_m_s"]] == y[L.VS] - y[L.VU]
        tyre = car.tire_stiffness_n_per_m * (car.static_tire_compression_m + z_r - y[L.ZU])
        assert sensors[names["tire_force_n"]] == pytest.approx(max(tyre, 0.0), rel=1e-12)
        stroke = installation.static_stroke_m + installation.motion_ratio * s
        assert sensors[names["stroke_m"]] == pytest.approx(stroke, rel=1e-15, abs=1e-18)


def _slot(y, aux=None):
    """A chunk's work array (chunk.R_*) of one car with state y and stage-0 outputs."""
    w = np.zeros((N_ROWS, 1))
    w[R_Y : R_Y + L.N_STATE, 0] = y
    if aux is not None:
        w[R_AUX : R_AUX + L.N_AUX_ALL, 0] = aux
    return w


@pytest.mark.parametrize("event", ["landing", "bump stop", "hydraulic reversal"])
def test_the_step_start_foresees_a_kink_and_sub_steps_it(event):
    """Mutation: the kink prediction disabled (`_substeps` returns the rate count). The redo of
    an unforeseen kink then gives the same states, at the cost of a wasted step each time,
    so only the decision itself shows it: a kink the start's extrapolation reaches within the
    step gets KINK_SUBSTEPS, the same state a step farther from it one."""
    veh = car_kernel_parameters(QuarterCar(), PRESET.installation)
    h = 1e-3
    outcomes = []
    for near in (True, False):
        y, aux = np.zeros(L.N_STATE), np.zeros(L.N_AUX_ALL)  # no inertance, no damping
        kinked, z_road, zd_road = False, 0.0, 0.0
        if event == "landing":  # wheel in the air, falling onto the road at 2 m/s
            gap = 1e-3 if near else 1e-2
            y[L.ZU] = veh[V_DELTA0] + gap
            y[L.VU] = -2.0
        elif event == "bump stop":  # deflection 1 mm (or 10 mm) from the stop, closing at 2 m/s
            s = -veh[V_BUMP] + (1e-3 if near else 1e-2)
            aux[L.X_S], aux[L.X_SD] = s, -2.0
        else:  # the hydraulic damper's stroke about to reverse
            kinked = True
            aux[L.X_SD], aux[L.X_AS] = 0.05, -100.0 if near else -1.0
        outcomes.append(
            _substeps(veh[None], 0, kinked, _slot(y, aux), 0, R_AUX, z_road, zd_road, h, 0.0)
        )
    assert outcomes[0] >= KINK_SUBSTEPS and outcomes[1] < KINK_SUBSTEPS, outcomes


def test_every_branch_of_a_force_law_shows_in_the_redo_signature():
    """Mutation: a branch left out of `_branches` (e.g. the bump stop). A (sub-)step is redone
    when its end's signature differs from its start's, so each piecewise law must change it:
    the tyre pressing or not (also when compressed but pulled to zero force by its damping),
    either stop engaged or not, and the kinked absorber's stroke direction."""
    car = QuarterCar(tire_damping_n_s_per_m=150.0)
    veh = car_kernel_parameters(car, PRESET.installation)
    y = np.zeros(L.N_STATE)  # static equilibrium: the tyre presses, no stop, at rest
    base = _branches(veh[None], 0, False, _slot(y), 0, 0.0, 0.0)
    variants = {}
    airborne = y.copy()
    airborne[L.ZU] = veh[V_DELTA0] + 1e-3
    variants["tyre airborne"] = _branches(veh[None], 0, False, _slot(airborne), 0, 0.0, 0.0)
    clipped = y.copy()  # compressed 1 mm, but leaving the road fast enough to pull F to 0
    clipped[L.ZU] = veh[V_DELTA0] - 1e-3
    clipped[L.VU] = 2.0 * veh[V_KT] * 1e-3 / veh[V_CT]
    variants["tyre force clipped"] = _branches(veh[None], 0, False, _slot(clipped), 0, 0.0, 0.0)
    bump = y.copy()
    bump[L.ZS] = -veh[V_BUMP] - 1e-4
    variants["bump stop"] = _branches(veh[None], 0, False, _slot(bump), 0, 0.0, 0.0)
    rebound = y.copy()
    rebound[L.ZS] = veh[V_REBOUND] + 1e-4
    variants["rebound stop"] = _branches(veh[None], 0, False, _slot(rebound), 0, 0.0, 0.0)
    extending = y.copy()
    extending[L.VS] = 0.01
    variants["kinked stroke extending"] = _branches(
        veh[None], 0, True, _slot(extending), 0, 0.0, 0.0
    )
    assert (
        _branches(veh[None], 0, False, _slot(extending), 0, 0.0, 0.0) == base
    )  # no kink: direction irrelevant
    for name, signature in variants.items():
        assert signature != base, name
