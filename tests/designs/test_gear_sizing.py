"""Planetary stage sizing: the strength rule by hand, the sizer's choice, masses and inertias."""

from __future__ import annotations

import itertools
import math

import pytest

from regen_suspension.designs.gear_sizing import (
    ISO_54_MODULES_M,
    ZONE_FACTOR,
    SizingRule,
    StageTeeth,
    build_stage,
    lewis_form_factor,
    mesh_stresses,
    size_stage,
)

# The lead's first-stage candidate: ratio 1 + 72/18 = 5, three planets.
TEETH = StageTeeth(sun_teeth=18, planet_teeth=27, ring_teeth=72, planet_count=3)
RULE = SizingRule()


def test_lewis_form_factor_interpolates_the_table():
    assert lewis_form_factor(18) == pytest.approx(0.308)  # a table row
    assert lewis_form_factor(27) == pytest.approx((0.344 + 0.352) / 2)  # between 26 and 28
    with pytest.raises(ValueError, match="teeth=9"):
        lewis_form_factor(9)


def test_stresses_by_hand_at_one_point():
    """T_c = 230 N m, m = 2 mm, b = 20 mm, K_A = 1, K_v = 1.1, equal sharing."""
    assert abs(ZONE_FACTOR - 2.495) < 5e-4
    got = mesh_stresses(230.0, TEETH, 2e-3, 20e-3, RULE)
    # T_s = 230 / 5 = 46 N m; r_s = 18 * 2 mm / 2 = 18 mm; F_t = 46 / (0.018 * 3) = 851.852 N
    assert got.tangential_force_n == pytest.approx(851.852, abs=0.003)
    # K F_t = 1.1 * 851.852 = 937.037 N; u = 27/18 = 1.5; d_s = 36 mm
    # sigma_H = 189.8e3 * 2.49457 * sqrt(937.037 * 2.5 / (0.020 * 0.036 * 1.5)) = 697.31 MPa
    assert got.contact_stress_pa == pytest.approx(697.31e6, rel=3e-5)
    # sigma_F = 937.037 / (0.020 * 0.002 * Y): Y(18) = 0.308 -> 76.058 MPa; Y(27) = 0.348 -> 67.316
    assert got.sun_bending_stress_pa == pytest.approx(76.058e6, rel=3e-5)
    assert got.planet_bending_stress_pa == pytest.approx(67.316e6, rel=3e-5)
    # grade 1: 1241 / 697.31 = 1.7797; bending min(380 / 76.058, 0.7 * 380 / 67.316) = 3.9515
    assert got.contact_safety_factor == pytest.approx(1.7797, abs=1e-4)
    assert got.bending_safety_factor == pytest.approx(3.9515, abs=1e-4)
    shared = mesh_stresses(230.0, TEETH, 2e-3, 20e-3, SizingRule(load_sharing_factor=1.2))
    assert shared.tangential_force_n == pytest.approx(1.2 * 851.852, abs=0.003)
    with pytest.raises(ValueError, match=r"carrier_torque_n_m=0\.0 must be positive"):
        mesh_stresses(0.0, TEETH, 2e-3, 20e-3, RULE)


def test_sizer_returns_the_smallest_feasible_module_and_width():
    sized = size_stage(373.0, TEETH)
    assert sized.module_m == 2e-3
    assert sized.stresses.contact_safety_factor >= RULE.contact_safety_factor
    assert sized.stresses.bending_safety_factor >= RULE.bending_safety_factor
    assert sized.face_width_m * 1e3 == pytest.approx(round(sized.face_width_m * 1e3), abs=1e-9)
    # The next smaller module fails even at its widest guideline face, 12 m = 18 mm ...
    smaller = mesh_stresses(373.0, TEETH, 1.5e-3, 18e-3, RULE)
    assert smaller.contact_safety_factor < RULE.contact_safety_factor
    # ... and one millimetre less face fails at the chosen module.
    narrower = mesh_stresses(373.0, TEETH, 2e-3, sized.face_width_m - 1e-3, RULE)
    assert narrower.contact_safety_factor < RULE.contact_safety_factor


def test_masses_and_inertias_against_closed_forms():
    module_m, width_m, rho = 2e-3, 20e-3, 7850.0
    sized = build_stage(230.0, TEETH, module_m, width_m, RULE, efficiency=0.97)
    stage = sized.stage
    r_s, r_p, r_bore = 0.018, 0.027, 0.4 * 0.027
    r_c = 0.045  # 2 mm * (18 + 27) / 2
    assert stage.carrier_radius_m == pytest.approx(r_c)
    assert stage.efficiency == 0.97
    # Solid sun: J = pi rho b r^4 / 2.
    assert sized.sun_mass_kg == pytest.approx(rho * math.pi * r_s**2 * width_m)
    assert stage.sun_inertia_kg_m2 == pytest.approx(math.pi * rho * width_m * r_s**4 / 2)
    # Bored planet: J = pi rho b (r_o^4 - r_i^4) / 2.
    assert stage.planet_mass_kg == pytest.approx(rho * math.pi * (r_p**2 - r_bore**2) * width_m)
    assert stage.planet_inertia_kg_m2 == pytest.approx(
        math.pi * rho * width_m * (r_p**4 - r_bore**4) / 2
    )
    # Carrier: two plates of radius r_c + r_p, 0.3 b each, and three pins orbiting at r_c.
    r_plate, plate_t = r_c + r_p, 0.3 * width_m
    plates_j = math.pi * rho * 2 * plate_t * r_plate**4 / 2
    pin_kg = rho * math.pi * r_bore**2 * width_m
    pins_j = 3 * (pin_kg * r_bore**2 / 2 + pin_kg * r_c**2)
    assert stage.carrier_inertia_kg_m2 == pytest.approx(plates_j + pins_j)
    # Ring: annulus from the pitch circle (72 mm radius) to root + 3 m = 72 + 2.5 + 6 mm.
    ring_kg = rho * math.pi * (0.0805**2 - 0.072**2) * width_m
    assert sized.ring_mass_kg == pytest.approx(ring_kg)
    total = sized.sun_mass_kg + 3 * stage.planet_mass_kg + sized.carrier_mass_kg + ring_kg
    assert sized.stage_mass_kg == pytest.approx(total)


@pytest.mark.parametrize(
    "teeth",
    [TEETH, StageTeeth(sun_teeth=24, planet_teeth=18, ring_teeth=60, planet_count=4)],
)
def test_more_torque_never_gives_a_smaller_stage(teeth):
    designs = [size_stage(t, teeth) for t in (10.0, 40.0, 100.0, 230.0, 373.0, 520.0, 900.0)]
    for design in designs:
        assert 6 * design.module_m <= design.face_width_m <= 12 * design.module_m + 1e-12
        assert design.stresses.contact_safety_factor >= RULE.contact_safety_factor
        assert design.stresses.bending_safety_factor >= RULE.bending_safety_factor
    for lighter, heavier in itertools.pairwise(designs):
        assert heavier.module_m >= lighter.module_m
        assert heavier.stage_mass_kg >= lighter.stage_mass_kg
    assert designs[-1].module_m > designs[0].module_m


def test_impossible_torque_is_a_clear_error():
    with pytest.raises(ValueError, match=r"carrier_torque_n_m=100000\.0: no module up to 8 mm"):
        size_stage(1e5, TEETH)
    assert max(ISO_54_MODULES_M) == 8e-3


def test_teeth_that_do_not_assemble_are_refused():
    with pytest.raises(ValueError, match="ring_teeth=70 does not mesh"):
        size_stage(230.0, StageTeeth(sun_teeth=18, planet_teeth=27, ring_teeth=70, planet_count=3))
