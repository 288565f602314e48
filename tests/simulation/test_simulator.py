"""Batched quarter-car simulator: validation against exact results, the energy ledger,
determinism, batching, robustness over ISO classes, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.designs.presets import RSA_PRESETS, vehicle_scale_rsa
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.metrics.ride import ride_metrics_from_signals, ride_metrics_from_sums
from regen_suspension.models.absorber import PaperForceModel, RegenerativeAbsorber
from regen_suspension.models.battery import Battery
from regen_suspension.models.damper import HydraulicDamper, LinearDamper
from regen_suspension.models.quarter_car import Installation, QuarterCar
from regen_suspension.models.road import ISO_CLASSES, IsoRoad, SineRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig
from regen_suspension.studies.validation import linear_car_check, power_law_check

CAR = QuarterCar()
DAMPING = 1200.0


def iso_roads(road_class, speed, duration, seeds):
    road = IsoRoad(road_class=road_class)
    return [road.profile(speed * (duration + 1.0), np.random.default_rng(s)) for s in seeds]


def test_linear_car_matches_the_exact_stationary_response():
    """RMS body acceleration (raw and W_k), travel and dynamic tyre load of a linear car on
    class C at 20 m/s, 4 cars x 200 s, against the frequency integral over the same band."""
    for row in linear_car_check(duration_s=200.0, cars=4):
        assert row["simulated"] == pytest.approx(row["reference"], rel=0.03), row


def test_dissipated_power_is_pi2_kt_gd_n0_v():
    """Mean suspension dissipation on a w = 2 road is π² k_t G_d(n0) n0² V, whatever the
    damper (docs/physics.md §6): three speeds in one batch, road band 0.005-8 cycles/m."""
    rows = power_law_check(duration_s=100.0)
    assert len(rows) == 3
    for row in rows:
        assert row["simulated"] == pytest.approx(row["reference"], rel=0.03), row


def test_energy_ledger_closes_with_the_rsa_hitting_its_end_stops():
    """Dozens of stop hits, a few bottoming on the solid contact (which the kernel sub-steps
    through): the ledger closes and no hit goes more than 5 mm into the solid contact."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, vehicle=CAR, installation=rsa.installation)
    sim.reset(iso_roads("D", 20.0, 30.0, seeds=[1, 2]), 20.0)
    sums, _ = sim.run(30.0, np.array([3.0, 5.0]))
    assert np.all(sums.bump_stop_hits + sums.rebound_stop_hits > 20)
    assert np.all(sums.max_solid_penetration_m <= 0.005)
    energy = energy_metrics_from_sums(sums)
    assert np.all(energy["energy_balance_error"] <= 1e-4)
    assert np.all(energy["mean_harvested_power_w"] > 0)


def test_streaming_metrics_equal_offline_metrics_of_the_trace():
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    sim.reset(iso_roads("D", 15.0, 10.0, seeds=[5]), 15.0)
    sums, tr = sim.run(10.0, 0.5, record=True)
    online = ride_metrics_from_sums(sums)
    stops = CAR.end_stops
    offline = ride_metrics_from_signals(
        tr["body_accel_m_s2"], tr["deflection_m"], tr["tire_force_n"], CAR.static_tire_load_n,
        1000.0, stops.bump_travel_m, stops.rebound_travel_m,
    )  # fmt: skip
    for key, value in offline.items():
        np.testing.assert_allclose(online[key], value, rtol=1e-13, err_msg=key)  # [1.1e-14]
    assert np.trapezoid(tr["harvested_power_w"][0], dx=1e-3) == pytest.approx(
        sums.energies_j["harvested"][0], rel=5e-4
    )  # trapezoid of the samples against the integrated state [1.7e-4]


def iso_wk_cascade():
    """ISO 2631-1:1997 Annex A W_k written here from the standard's sections and corner
    frequencies, each in the standard's normalised form, as one analog state space."""
    from scipy.signal import TransferFunction

    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (0.4, 100.0, 12.5, 12.5, 2.37, 3.35))
    q1 = q2 = 1 / np.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    step_gain = (w5 / w6) ** 2
    sections = [
        ([1, 0, 0], [1, w1 / q1, w1**2]),  # high pass s² / (s² + ω1 s / Q1 + ω1²)
        ([1], [1 / w2**2, 1 / (q2 * w2), 1]),  # low pass 1 / (1 + s/(Q2 ω2) + s²/ω2²)
        ([1 / w3, 1], [1 / w4**2, 1 / (q4 * w4), 1]),  # acceleration-velocity transition
        (  # upward step
            [step_gain / w5**2, step_gain / (q5 * w5), step_gain],
            [1 / w6**2, 1 / (q6 * w6), 1],
        ),
    ]
    cascade = None
    for num, den in sections:
        section = TransferFunction(num, den).to_ss()
        cascade = section if cascade is None else section * cascade  # series connection
    return cascade


def test_kernel_wk_is_the_iso_cascade_sampled_with_a_hold():
    """The a_w the simulator accumulates, on a random road: its trace against the ISO
    cascade driven by the same body-acceleration samples held over each physics step
    (scipy.signal.lsim, zero-order hold), and ∫ a_w² dt against the same integral of it."""
    from scipy.signal import lsim

    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=DAMPING))
    sim.reset(iso_roads("C", 20.0, 10.0, seeds=[5]), 20.0)
    sums, tr = sim.run(10.0, DAMPING, record=True)
    t, accel = tr["time_s"][0], tr["body_accel_m_s2"][0]
    _, reference, _ = lsim(iso_wk_cascade(), accel, t - t[0], interp=False)
    weighted = tr["weighted_accel_m_s2"][0]
    assert np.max(np.abs(weighted - reference)) <= 1e-12 * np.max(np.abs(reference))  # [2.8e-13]
    assert sums.sum_weighted_accel_sq[0] == pytest.approx(
        np.sum(reference**2) * 1e-3, rel=1e-12
    )  # [1.9e-13]


def test_kernel_wk_gain_on_sine_roads_is_the_iso_table():
    """Sine roads of 2 m wavelength at 2-32 m/s shake the linear car at 1-16 Hz; after 10 s
    (transients decayed) the ratio of the kernel's a_w to the body acceleration over two
    seconds is ISO 2631-1 Table 3 (3 digits). Worst achieved 0.10 % (1 Hz)."""
    from regen_suspension.metrics.iso2631 import WK_TABLE

    frequencies = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    speeds = 2.0 * frequencies
    road = SineRoad(amplitude_m=1e-3, wavelength_m=2.0).profile(speeds.max() * 13.0)
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=DAMPING))
    sim.reset([road] * frequencies.size, speeds)
    _, tr = sim.run(12.0, DAMPING, record=True)
    tail = slice(-2000, None)  # two seconds: whole cycles at every frequency
    gain = np.sqrt(
        np.mean(tr["weighted_accel_m_s2"][:, tail] ** 2, axis=1)
        / np.mean(tr["body_accel_m_s2"][:, tail] ** 2, axis=1)
    )
    table = np.array([WK_TABLE[f] for f in frequencies]) / 1000
    np.testing.assert_allclose(gain, table, rtol=3e-3)


def test_flat_road_keeps_static_equilibrium():
    flat = SineRoad(amplitude_m=1e-12, wavelength_m=10.0).profile(40.0)
    for absorber, command in ((LinearDamper(), 1000.0), (HydraulicDamper(), None)):
        sim = QuarterCarSimulator(absorber)
        sim.reset(flat, 10.0)
        sim.run(2.0, command)
        assert np.max(np.abs(sim.y[:, :4])) < 1e-9


def test_seeded_runs_are_bit_identical_and_batches_equal_single_cars():
    rsa = vehicle_scale_rsa()
    roads = iso_roads("C", 20.0, 3.0, seeds=range(40))
    loads = np.linspace(0.1, 5.0, 40)
    vehicles = [CAR, QuarterCar(sprung_mass_kg=320.0)] * 20

    def batch():
        sim = QuarterCarSimulator(rsa.absorber, vehicle=vehicles, installation=rsa.installation)
        sim.reset(roads, 20.0)  # 40 cars: the parallel kernel
        sim.run(3.0, loads)
        return sim.y.copy(), sim.sums()

    (y1, s1), (y2, s2) = batch(), batch()
    assert np.array_equal(y1, y2)
    assert np.array_equal(s1.sum_weighted_accel_sq, s2.sum_weighted_accel_sq)
    for i in (0, 1, 17):
        single = QuarterCarSimulator(
            rsa.absorber, vehicle=vehicles[i], installation=rsa.installation
        )
        single.reset(roads[i], 20.0)  # one car: the serial kernel
        single.run(3.0, loads[i])
        assert np.array_equal(single.y[0], y1[i])
        assert single.sums().sum_weighted_accel_sq[0] == s1.sum_weighted_accel_sq[i]
    assert not np.array_equal(y1[0], y1[1])  # vehicles differ


def test_battery_charges_with_the_converter_efficiency():
    rsa = vehicle_scale_rsa()
    battery = Battery(capacity_ah=1e-3, initial_state_of_charge=0.2, converter_efficiency=0.9)
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation, battery=battery)
    sim.reset(iso_roads("C", 20.0, 12.0, seeds=[0]), 20.0)
    sums, _ = sim.run(0.5, 0.3)
    harvested = sums.energies_j["harvested"][0]
    assert sums.battery_energy_j[0] == pytest.approx(0.9 * harvested)
    assert sums.battery_soc[0] == pytest.approx(0.2 + 0.9 * harvested / battery.capacity_j)
    sums, _ = sim.run(10.0, 0.3)  # fills the tiny battery: the rest is curtailed
    assert sums.battery_soc[0] == pytest.approx(1.0)
    assert sums.curtailed_energy_j[0] > 0
    total = sums.battery_energy_j[0] + sums.curtailed_energy_j[0]
    assert total == pytest.approx(0.9 * sums.energies_j["harvested"][0])


@pytest.mark.parametrize("road_class", ISO_CLASSES)
def test_no_nan_or_error_over_classes_speeds_and_loads(road_class):
    """RSA presets at short circuit, nominal and open circuit at 5, 20 and 40 m/s, end stops
    included: nine cars per preset in one batch."""
    speeds = np.repeat([5.0, 20.0, 40.0], 3)
    for name, make in RSA_PRESETS.items():
        preset = make()
        loads = np.tile([0.0, preset.nominal_load_resistance_ohm, np.inf], 3)
        sim = QuarterCarSimulator(
            preset.absorber, installation=preset.installation, battery=preset.battery
        )
        sim.reset(iso_roads(road_class, 40.0, 4.0, seeds=range(9)), speeds)
        sums, _ = sim.run(4.0, loads)
        metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
        for key, value in metrics.items():
            assert np.all(np.isfinite(value)), (name, key)
        assert np.all(np.isfinite(sim.y)), name


def test_bad_configuration_and_commands_are_clear_errors():
    with pytest.raises(ValidationError, match="not a whole number of physics steps"):
        SimulationConfig(physics_step_s=1e-3, control_interval_s=0.0105)
    with pytest.raises(ValidationError, match="physics_stepp_s"):
        SimulationConfig(physics_stepp_s=1e-3)
    sim = QuarterCarSimulator(LinearDamper())
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(1000.0)
    road = iso_roads("C", 20.0, 1.0, seeds=[0])
    for bad_speed in (0.0, np.nan, 1e5):
        with pytest.raises(ValueError, match=r"speed_m_s=.* is outside 0.5..70 m/s"):
            sim.reset(road, bad_speed)
    with pytest.raises(ValueError, match="GiB, above the limit"):
        sim.reset(road * 2_000_000, 20.0)
    sim.reset(road, 20.0)
    for bad in (np.nan, -1.0, np.inf):
        with pytest.raises(ValueError, match="damping"):
            sim.step(bad)
    with pytest.raises(ValueError, match="a command is needed"):
        sim.step()
    with pytest.raises(ValueError, match="duration_s"):
        sim.run(-1.0, 1000.0)
    with pytest.raises(ValueError, match="runs off its road"):
        sim.run(5.0, 1000.0)
    hydraulic = QuarterCarSimulator(HydraulicDamper())
    hydraulic.reset(road, 20.0)
    with pytest.raises(ValueError, match="passive"):
        hydraulic.step(1000.0)
    rsa = vehicle_scale_rsa()
    rsa_sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    rsa_sim.reset(road, 20.0)
    with pytest.raises(ValueError, match="load resistance"):
        rsa_sim.step(np.nan)
    with pytest.raises(ValueError, match="2 values for 3 cars"):
        rsa_sim.reset(road * 3, [20.0, 10.0])


def test_absorbers_the_simulator_cannot_run_are_rejected():
    with pytest.raises(ValueError, match="paper force model"):
        QuarterCarSimulator(RegenerativeAbsorber(force_model=PaperForceModel()))
    with pytest.raises(ValueError, match="load-controllable generator"):
        QuarterCarSimulator(RegenerativeAbsorber())
    rsa = vehicle_scale_rsa()
    with pytest.raises(ValueError, match="outside the mechanism's stroke"):
        QuarterCarSimulator(rsa.absorber, installation=Installation(motion_ratio=2.0))


def test_restarting_some_cars_equals_fresh_single_cars():
    rsa = vehicle_scale_rsa()
    roads = iso_roads("C", 20.0, 6.0, seeds=[0, 1, 2])
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    sim.reset(roads[:2], 20.0)
    sim.run(2.0, 0.3)
    sim.reset_cars([1], [roads[2]], 10.0)
    sim.run(3.0, 0.3)
    fresh = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    fresh.reset(roads[2], 10.0)
    fresh.run(3.0, 0.3)
    assert np.array_equal(sim.y[1], fresh.y[0])
    assert np.array_equal(sim.stats[1], fresh.stats[0])
    assert np.array_equal(sim.sensors[1], fresh.sensors[0])
    assert sim.sums().duration_s[0] == pytest.approx(5.0)
    with pytest.raises(ValueError, match="2 profiles for 1 cars"):
        sim.reset_cars([0], roads[:2], 10.0)


def test_tyre_damping_keeps_the_ledger_closed():
    rsa = vehicle_scale_rsa()
    road = iso_roads("D", 20.0, 10.0, seeds=[0])
    damped = QuarterCarSimulator(rsa.absorber, vehicle=QuarterCar(tire_damping_n_s_per_m=200.0),
                                 installation=rsa.installation)  # fmt: skip
    damped.reset(road, 20.0)
    sums, _ = damped.run(10.0, 0.3)
    energy = energy_metrics_from_sums(sums)
    assert energy["mean_tire_damping_loss_w"][0] > 10.0
    assert energy["energy_balance_error"][0] <= 1e-4
    assert energy["energy_balance_error"][0] <= 1e-4
