"""The kernel's energy ledger: the stored energy it subtracts (the models' energies), the road's
work (integrator._book_road_work's identity) and the ∫|P_road| dt that scales the error, the
harvested power and energy with inductance; short runs on rough roads within issue 7's 1e-4
bound; and, strict expected failures, the known limits of the legacy generator options (power
rating, inductive armature)."""

from __future__ import annotations

import numpy as np
import pytest
from dop853_reference import dop853, inductive
from scipy.integrate import quad

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import rhs_batch
from regen_suspension.engine.integrator import energies
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.quarter_car import QuarterCar, car_kernel_parameters, stop_elastic
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

LEDGER_TOLERANCE = 1e-4


def _short_run_ledgers(road_class: str, speed: float, seconds: float) -> np.ndarray:
    """Ledger errors of 64 vehicle-RSA cars on their own roads after ``seconds`` at 1 ms,
    the load switched at random between short and open circuit every 10 ms."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    road = IsoRoad(road_class=road_class)
    sim.reset([road.profile(3 * speed, np.random.default_rng([7, k])) for k in range(64)], speed)
    loads = np.random.default_rng(0)
    for _ in range(round(seconds / sim.config.control_interval_s)):
        sim.step(np.where(loads.random(64) < 0.5, 0.0, np.inf))
    return energy_metrics_from_sums(sim.sums())["energy_balance_error"]


@pytest.mark.parametrize(
    ("road_class", "speed", "seconds"),
    [("H", 40.0, 0.05), ("G", 50.0, 0.2), ("H", 50.0, 1.5)],
    ids=["H-40-short", "G-50", "H-50-long"],
)
def test_short_runs_on_rough_roads_close_the_ledger(road_class, speed, seconds):
    """Found: 2 263 of 23 181 fuzzed episodes broke the bound, nearly all shorter than 1 s on
    classes F-H at 1 ms (worst 2.6e-2). The state was right (1e-7 against a 10 us run); the
    road's work, integrated as the quadrature of F z_r', was not: its terms are many times
    their sum (5 % of one step's work on class H at 10 m/s). Now it comes from an identity
    (stages._book_road_work). Here before: 3.1e-4, 5.9e-4, 1.3e-4; after: 1.8e-6, 2.7e-5,
    2.3e-5."""
    worst = float(np.max(_short_run_ledgers(road_class, speed, seconds)))
    assert worst <= LEDGER_TOLERANCE / 2, worst


PRESET = vehicle_scale_rsa()


CAR = QuarterCar(tire_damping_n_s_per_m=150.0)


N = 2000


def _random_states(rng, n=N):
    """States over the whole travel (both stops and their solid contact, tyre lift-off)."""
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZU] = rng.uniform(-0.05, 0.05, n)
    y[:, L.ZS] = y[:, L.ZU] + rng.uniform(-0.1, 0.1, n)
    y[:, L.VS], y[:, L.VU] = rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)
    z_road = y[:, L.ZU] + rng.uniform(-0.04, 0.05, n)
    return y, z_road


def test_stored_energy_is_the_sum_of_the_models_energies(rng):
    """The stored energy whose change closes the ledger, at random states (stops engaged to
    their solid contact, tyre off the ground, an armature current): masses, gravity, the
    preloaded spring, the tyre, the stops (their force law integrated numerically), the
    rotor train (½ B(x) x'² from the absorber model) and the armature's ½ L i²."""
    absorber = inductive(PRESET.absorber)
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


def _worst(kernel, reference):
    scale = np.maximum(np.abs(reference), np.max(np.abs(reference)) * 1e-9)
    return np.max(np.abs(kernel - reference) / scale)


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
    absorber = inductive(PRESET.absorber, rated_current_a=None, rated_power_w=None)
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


def test_harvested_energy_is_the_load_energy_with_inductance():
    """With L = 1 mH (a 2.4 ms time constant at 0.3 ohm) the harvested energy at each control
    step is the load's ∫ i² R_L dt by DOP853; the magnetic energy ½ L i² stays in the
    armature (the ledger counts it as stored) and is not harvested."""
    absorber = inductive(PRESET.absorber, 1e-3, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = IsoRoad(road_class="C").profile(20.0 * 2, np.random.default_rng(3))
    sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(), installation=PRESET.installation)
    sim.reset(road, 20.0)
    load, steps = 0.3, 50
    t_eval = 0.01 * np.arange(1, steps + 1)
    reference = dop853(sim, load, t_eval[-1], t_eval)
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


def _airborne_from_the_start():
    """A car with tyre damping 500 N s/m started on class H at 10 m/s without a lead-in: the
    road falls away faster than k_t δ0 / c_t at its first instant, so the tyre never presses
    over 50 ms (its force is clipped to zero while it is still compressed, then it is off the
    ground)."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(
        rsa.absorber,
        vehicle=QuarterCar(tire_damping_n_s_per_m=500.0),
        installation=rsa.installation,
        config=SimulationConfig(lead_in_s=0.0),
    )
    sim.reset(IsoRoad(road_class="H").profile(40.0, np.random.default_rng([0, 14])), 10.0)
    sums, _ = sim.run(0.05, 0.3)
    assert sums.road_energy_throughput_j[0] == 0.0  # the tyre force is zero throughout
    return sums


def test_a_tyre_that_never_presses_takes_no_work_from_the_road():
    """F = 0 throughout, so ∫ F z_r' dt = 0 exactly (the plain quadrature of 37ffc2c gave 0.0).
    Found: the identity of stages._book_road_work booked k_t δ⁺²/2's exact change plus the
    quadrature of the tyre-loss integrand (-k_t δ δ' on the clipped branch), which do not
    cancel: -5.1e-3 J at 1 ms (-4.7e-7 J at 0.1 ms) against a tyre loss of 24.4 J. Now a
    (sub-)step whose tyre force is zero at every stage books no road work and the tyre's loss
    exactly."""
    sums = _airborne_from_the_start()
    assert abs(sums.energies_j["road_input"][0]) <= 1e-9, sums.energies_j["road_input"][0]


def test_the_ledger_error_is_finite_when_the_road_does_no_work():
    """energy_balance_error is |residual| / ∫|F z_r'| dt: with no throughput it is inf (the
    residual is -6e-6 J, the tyre loss's quadrature against the exact elastic change). The
    same on 37ffc2c; reachable with c_t > 0 and lead_in_s = 0. Now the scale is the energy that
    moved (dissipated plus |ΔE|) where the road did no work."""
    error = energy_metrics_from_sums(_airborne_from_the_start())["energy_balance_error"][0]
    # finite, and not a blind 0: the residual (the absorber's quadrature) is 1.7e-8 of it
    assert 0.0 < error <= LEDGER_TOLERANCE, error


KNOWN_LIMIT = pytest.mark.xfail(
    strict=True,
    reason="known limit of the legacy generator options (power rating, inductance), unused by "
    "the v1 chain: the ratings' kinks and the inductive armature's quadrature",
)


def _bang_bang_ledger(absorber, vehicle, road_class, speed, car, length_m):
    """Ledger error after 0.2 s of car ``car`` on a road of ``length_m`` seeded as in
    tests/test_fuzz_findings.py::_short_run_ledgers, with its bang-bang loads, run alone."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(absorber, vehicle=vehicle, installation=rsa.installation)
    road = IsoRoad(road_class=road_class).profile(length_m, np.random.default_rng([7, car]))
    sim.reset(road, speed)
    loads = np.random.default_rng(0)
    for _ in range(20):
        sim.step(np.where(loads.random(64) < 0.5, 0.0, np.inf)[car])
    return float(energy_metrics_from_sums(sim.sums())["energy_balance_error"][0])


@KNOWN_LIMIT
def test_an_inductive_armature_switched_bang_bang_closes_the_ledger():
    """The vehicle preset with L = 0.25 mH, the default configuration (1 ms, lead-in 0.1 s),
    class H at 10 m/s, the load switched at random between short and open circuit every 10 ms
    (as tests/test_fuzz_findings.py::_short_run_ledgers, car 45 of its 64): after 0.2 s the
    ledger error is 7.7e-4 (8.7e-4 on 37ffc2c; 2.5e-6 at 0.1 ms; 5.4e-6 without inductance).
    Switching between 0 and 3 ohm instead gives 4.5e-4: the harvested energy is the quadrature
    of the armature's power over the ETDRK4 stages, whose current re-settles within the step
    after every switch (λh = 0.5 at short circuit, 12 at 3 ohm). Of 54 such 64-car runs (c_t
    0/150/500, classes F and H, 10-50 m/s, 0.2-1.5 s) 16 exceeded 1e-4, worst 1.2e-3."""
    rsa = vehicle_scale_rsa()
    machine = rsa.absorber.generator.model_copy(update={"inductance_h": 2.5e-4})
    absorber = rsa.absorber.model_copy(update={"generator": machine})
    error = _bang_bang_ledger(absorber, QuarterCar(), "H", 10.0, 45, 32.0)
    assert error <= LEDGER_TOLERANCE, error


@KNOWN_LIMIT
def test_a_rating_change_within_a_step_closes_the_ledger():
    """The generator's ratings are kinks of the absorber's force (unconstrained, 150 A, 2 kW)
    that step_size._branches does not sign, so a step that crosses one is not redone. Here
    (class H at 25 m/s on a 32 m road, the default configuration, c_t = 500 N s/m, bang-bang
    as _short_run_ledgers, car 27 of its 64, the wheel airborne) one 1 ms step ending at
    104 ms, passing from the power rating (91 A) to the current rating (150 A), adds 2.8e-3 J
    to the ledger's residual (the rest of the run -3.4e-4 J; throughput 14.8 J): the error is
    1.6e-4; at 0.1 ms 3.4e-7; with the ratings out of reach (1e5 A, 1 GW) 1.5e-5. With the
    preset tyre (c_t = 0) the run's error is 2.3e-5. Of 324 such 64-car runs (c_t 0/150/500,
    classes F-H, 10-50 m/s, roads of 16-128 m, 0.2 s) five were over 1e-4, each at such a
    step (wheel airborne, power to current rating); this one the worst."""
    car = QuarterCar(tire_damping_n_s_per_m=500.0)
    error = _bang_bang_ledger(vehicle_scale_rsa().absorber, car, "H", 25.0, 27, 32.0)
    assert error <= LEDGER_TOLERANCE, error
