"""Epicyclic gear: meshing and assembly checks, Eq. 6 ratios, Eq. 7 inertia by hand."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from regen_suspension.models.gears import EpicyclicGear, PlanetaryStage
from regen_suspension.models.prototype import prototype_gear

STAGE = dict(
    sun_teeth=14,
    planet_teeth=25,
    ring_teeth=64,
    planet_count=3,
    sun_inertia_kg_m2=1e-7,
    carrier_inertia_kg_m2=1e-5,
    planet_inertia_kg_m2=1e-8,
    planet_mass_kg=1e-3,
    carrier_radius_m=0.01,
)


def test_speed_ratios_follow_eq_6():
    gear = prototype_gear()
    first = gear.stages[0]
    assert first.speed_ratio == pytest.approx(1 + 64 / 14)  # 5.5714
    assert gear.ratio == pytest.approx((1 + 64 / 14) * (1 + 64 / 8))  # 50.143
    assert gear.ratio == pytest.approx(50.143, abs=5e-4)
    p1, p2 = gear.planet_speed_ratios()
    assert p1 == pytest.approx(1 - 64 / 25)  # -1.5600
    assert p2 == pytest.approx((1 - 64 / 28) * (1 + 64 / 14))  # -7.1633
    assert p2 == pytest.approx(-7.1633, abs=5e-5)


def test_planet_speeds_satisfy_rolling_without_slip():
    """Independent of Eq. 6: at the sun-planet and planet-ring contacts the pitch-line
    speeds relative to the carrier must match (Willis), with the ring fixed."""
    gear = prototype_gear()
    carriers = gear.carrier_speed_ratios()
    for stage, w_c, w_s, w_p in zip(
        gear.stages, carriers, gear.sun_speed_ratios(), gear.planet_speed_ratios(), strict=True
    ):
        # ring contact (ring speed 0): n_r (0 - w_c) = n_p (w_p - w_c)
        assert stage.ring_teeth * (0 - w_c) == pytest.approx(stage.planet_teeth * (w_p - w_c))
        # sun contact: n_s (w_s - w_c) = -n_p (w_p - w_c)
        assert stage.sun_teeth * (w_s - w_c) == pytest.approx(-stage.planet_teeth * (w_p - w_c))


def test_equivalent_inertia_matches_eq_7_by_hand():
    r1 = 1 + 64 / 14
    r = r1 * (1 + 64 / 8)
    wp1, wp2 = 1 - 64 / 25, (1 - 64 / 28) * r1
    js = 1.2778e-7
    by_hand = (
        js * r1**2
        + (1.0633e-5 + 3 * 0.00135 * 0.00975**2)
        + 3 * 6.7584e-8 * wp1**2
        + js * r**2
        + (5.7181e-6 + 3 * 0.00255 * 0.011**2) * r1**2
        + 3 * 1.6073e-7 * wp2**2
    )
    gear = prototype_gear()
    assert gear.equivalent_inertia_kg_m2 == pytest.approx(by_hand, rel=1e-14)
    assert gear.equivalent_inertia_kg_m2 == pytest.approx(5.6773e-4, abs=5e-9)  # paper's digits


def test_efficiency_is_the_product_of_stages():
    assert prototype_gear(0.8).efficiency == pytest.approx(0.64)
    assert prototype_gear().efficiency == 1.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"ring_teeth": 65}, "ring_teeth=65 does not mesh"),
        ({"planet_count": 4}, "planet_count=4 cannot be assembled"),
        (
            {"sun_teeth": 12, "planet_teeth": 40, "ring_teeth": 92, "planet_count": 4},
            "would collide",
        ),
        ({"efficiency": 1.2}, "efficiency"),
        ({"sun_inertia_kg_m2": -1e-7}, "sun_inertia_kg_m2"),
        ({"carrier_radius_m": 0.0}, "carrier_radius_m"),
        ({"sun_teeth": 14.5}, "sun_teeth"),
        ({"planets": 3}, "planets"),
    ],
)
def test_bad_stage_is_rejected_naming_the_field(change, message):
    with pytest.raises(ValidationError, match=message):
        PlanetaryStage(**{**STAGE, **change})


def test_gear_needs_a_stage():
    with pytest.raises(ValidationError, match="stages"):
        EpicyclicGear(stages=())
