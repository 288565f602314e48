"""Vehicle-scale RSA design requirements (docs/physics.md §8) and the prototype preset."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from regen_suspension.physics.presets import RSA_PRESETS, VEHICLES, passive_absorber
from regen_suspension.physics.quarter_car import QuarterCar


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
