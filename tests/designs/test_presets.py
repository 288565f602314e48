"""Vehicle-scale RSA design requirements (docs/physics.md §8) and the prototype preset."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES, passive_absorber
from regen_suspension.models.quarter_car import QuarterCar


def wheel_damping(preset, load_ohm, wheel_speed=0.5):
    """Secant damping at the wheel (N s/m) at mid-stroke from the odd part of the force."""
    mr = preset.installation.motion_ratio
    v = mr * wheel_speed
    up = preset.absorber.evaluate(0.0, v, 0.0, load_ohm).force_n
    down = preset.absorber.evaluate(0.0, -v, 0.0, load_ohm).force_n
    return float(mr * (down - up) / (2 * wheel_speed))


@pytest.mark.parametrize("name", list(RSA_PRESETS))
def test_travel_fits_the_stroke_with_15_pct_margin_to_the_toggle(name):
    preset = RSA_PRESETS[name]()
    mech, inst = preset.absorber.mechanism, preset.installation
    stops = QuarterCar().end_stops
    rebound_stroke = inst.static_stroke_m + inst.motion_ratio * stops.rebound_travel_m
    bump_stroke = inst.static_stroke_m - inst.motion_ratio * stops.bump_travel_m
    margin = (mech.stroke_max_m - rebound_stroke) / (mech.stroke_max_m - inst.static_stroke_m)
    assert margin >= 0.15
    assert bump_stroke > mech.stroke_min_m


def test_vehicle_rsa_spans_the_damping_range_by_the_load_alone():
    preset = RSA_PRESETS["vehicle"]()
    assert wheel_damping(preset, np.inf) <= 300.0
    assert wheel_damping(preset, 0.0) >= 3000.0
    nominal = wheel_damping(preset, preset.nominal_load_resistance_ohm)
    assert 1000.0 <= nominal <= 1500.0  # the reference quarter cars' range
    loads = [0.0, 0.1, 0.3, 1.0, 10.0, np.inf]
    damping = [wheel_damping(preset, r) for r in loads]
    assert all(a > b for a, b in itertools.pairwise(damping))


def test_vehicle_rsa_inertance_and_rating():
    preset = RSA_PRESETS["vehicle"]()
    mr = preset.installation.motion_ratio
    b_mid = float(preset.absorber.reflected_mass_kg(0.0)) * mr**2
    # by hand: plate + prototype gear scaled x2.5 (inertias as s^5) + rotor r², times
    # g(0)² = (2 / (L √3/2))² for equal rods of 0.25 m and MR²: 7.29 kg (docs/physics.md §8)
    ratio = (1 + 64 / 14) * (1 + 64 / 8)
    j_eq = 5.6772558731e-4  # the prototype's Eq. 7 sum, by hand in test_gears.py
    j_tot = 2.6e-3 + j_eq * 2.5**5 + 3.0e-5 * ratio**2
    b_hand = j_tot * (2 / (0.25 * np.sqrt(3) / 2)) ** 2 * mr**2
    assert b_mid == pytest.approx(b_hand, rel=1e-10)  # [3.2e-12]
    assert b_mid == pytest.approx(7.3, abs=0.05)
    gen = preset.absorber.generator
    assert gen.rated_power_w == 2000.0 and gen.rated_current_a == 150.0


def test_passive_presets():
    assert passive_absorber("linear").coefficient_n_s_per_m == 1200.0
    assert passive_absorber("linear", 800.0).coefficient_n_s_per_m == 800.0
    with pytest.raises(ValueError, match="valid: linear, hydraulic"):
        passive_absorber("magic")
    with pytest.raises(ValueError, match="linear damper only"):
        passive_absorber("hydraulic", 1000.0)
    car = VEHICLES["passenger"]
    assert car.body_frequency_hz == pytest.approx(1.21, abs=0.01)
    assert car.wheel_hop_frequency_hz == pytest.approx(11.3, abs=0.1)


# -- the v1 design (docs/physics.md §8.2) --------------------------------------------------------
def test_v1_nominal_load_sets_the_reference_damping_and_the_rotor_follows_t_mech():
    from regen_suspension.designs.load_map import LoadMap
    from regen_suspension.designs.presets import vehicle_rsa_v1
    from regen_suspension.models.machine import SIEMENS_1FT7044

    preset = vehicle_rsa_v1()
    lm = LoadMap.of(preset)
    assert float(lm.damping_n_s_per_m(preset.nominal_load_resistance_ohm)) == pytest.approx(400)
    c_sc = float(lm.short_circuit_damping_n_s_per_m())
    assert c_sc == pytest.approx(3928, rel=1e-3)
    # b_rotor = c_sc T_mech: the rotor's inertance at the wheel over the machine's
    # short-circuit damping there (both without the mesh's 1 + μ)
    absorber = preset.absorber
    lever = float(lm.lever_rad_per_m())
    b_rotor = absorber.rotor_inertia_kg_m2 * lever**2
    assert b_rotor / (c_sc / (1 + absorber.mesh_loss_factor)) == pytest.approx(
        SIEMENS_1FT7044.mechanical_time_constant_s, rel=1e-12
    )
    assert b_rotor == pytest.approx(4.98, abs=0.01)


def test_v1_stages_make_the_catalogue_efficiency_at_their_rating():
    """1/η = 1 + μ_k + T_0/T_N at the stage's fast-shaft rated torque T_N (the machine's
    23 N m reflected) and 3000 rpm: the catalogue's 97 %."""
    from regen_suspension.designs.presets import (
        BUS_VOLTAGE_V,
        CONTROLLED_SPEED_RAD_S,
        DRAG_REFERENCE_SPEED_RAD_S,
        sized_gear,
    )
    from regen_suspension.models.machine import SIEMENS_1FT7044

    machine = SIEMENS_1FT7044.rewound_for_bus(BUS_VOLTAGE_V, CONTROLLED_SPEED_RAD_S)
    gear, sizings = sized_gear(machine)
    assert gear.loss_model == "transmitted_torque"
    fast_torque = [z.carrier_torque_n_m / z.stage.speed_ratio for z in sizings]
    assert fast_torque[1] == pytest.approx(23.0) and fast_torque[0] == pytest.approx(23 * 3.6)
    for stage, rated in zip(gear.stages, fast_torque, strict=True):
        drag = stage.drag_torque_nm + stage.drag_viscous_n_m_s * DRAG_REFERENCE_SPEED_RAD_S
        assert drag / rated == pytest.approx(0.025)
        efficiency = 1.0 / (1.0 / stage.efficiency + drag / rated)
        assert efficiency == pytest.approx(0.97, rel=1e-12)
    for z in sizings:  # sized for the machine's torque times K_A 1.25 at the safety factors
        assert z.stresses.contact_safety_factor >= 1.2 and z.stresses.bending_safety_factor >= 1.5


def test_v1_corner_carries_the_absorbers_mass_and_tyre_damping():
    from regen_suspension.designs.presets import VEHICLES, rsa_v1_masses

    base, v1 = VEHICLES["passenger"], VEHICLES["passenger_v1"]
    sprung, unsprung = rsa_v1_masses()
    assert sprung == pytest.approx(7.2 + 2.048 + 0.624 + 1.0, abs=2e-3)
    assert unsprung == pytest.approx(0.5)
    assert v1.sprung_mass_kg == pytest.approx(base.sprung_mass_kg + sprung)
    assert v1.unsprung_mass_kg == pytest.approx(base.unsprung_mass_kg + unsprung)
    assert v1.tire_damping_n_s_per_m == 60.0


def test_v1_runs_on_class_d_with_its_ledger_closed():
    from regen_suspension.designs.presets import VEHICLES, vehicle_rsa_v1
    from regen_suspension.metrics.energy import energy_metrics_from_sums
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    preset = vehicle_rsa_v1()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    sim.reset(IsoRoad(road_class="D").profile(20.0 * 11, np.random.default_rng(8)), 20.0)
    sums, _ = sim.run(10.0, preset.nominal_load_resistance_ohm)
    metrics = energy_metrics_from_sums(sums)
    assert metrics["energy_balance_error"][0] < 2e-5
    assert metrics["mean_converter_loss_w"][0] > 3.0  # at least the standby
    assert metrics["mean_harvested_power_w"][0] > 50.0
