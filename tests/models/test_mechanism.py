"""Arm mechanism: exact closure, transmission, stroke limits, parameter validation."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.models.mechanism import ArmMechanism, StrokeError

GEOMETRIES = [
    ArmMechanism(),  # the paper's L_AB = L_CD = L_AD = 0.05 m
    ArmMechanism(upper_joint_spacing_m=0.06, lower_joint_spacing_m=0.04, rod_length_m=0.05),
    ArmMechanism(upper_joint_spacing_m=0.03, lower_joint_spacing_m=0.05, rod_length_m=0.045),
    ArmMechanism(upper_joint_spacing_m=0.2, lower_joint_spacing_m=0.2, rod_length_m=0.2),
]


def interior(mech: ArmMechanism, n: int = 2001, margin: float = 1e-6) -> np.ndarray:
    span = mech.stroke_max_m - mech.stroke_min_m
    return np.linspace(mech.stroke_min_m + margin * span, mech.stroke_max_m - margin * span, n)


def joint_positions(mech: ArmMechanism, x: np.ndarray) -> dict[str, np.ndarray]:
    """3-D joint positions, built from θ without the closure formula: A, B on the upper plate
    at height y on the Z axis, C, D on the bottom plate turned by θ about Y."""
    theta = mech.angle(x)
    y = x + mech.rod_length_m / 2
    half_ab, half_cd = mech.upper_joint_spacing_m / 2, mech.lower_joint_spacing_m / 2
    zeros = np.zeros_like(x)
    return {
        "A": np.stack([zeros, y, zeros + half_ab], axis=-1),
        "B": np.stack([zeros, y, zeros - half_ab], axis=-1),
        "D": np.stack([half_cd * np.sin(theta), zeros, half_cd * np.cos(theta)], axis=-1),
        "C": np.stack([-half_cd * np.sin(theta), zeros, -half_cd * np.cos(theta)], axis=-1),
    }


@pytest.mark.parametrize("mech", GEOMETRIES)
def test_closure_holds_to_round_off(mech):
    x = interior(mech)
    p = joint_positions(mech, x)
    for rod in (("A", "D"), ("B", "C")):
        length = np.linalg.norm(p[rod[0]] - p[rod[1]], axis=-1)
        assert np.max(np.abs(length - mech.rod_length_m)) <= 1e-16  # [2.8e-17 m]


def test_paper_prototype_angles_and_transmission():
    mech = ArmMechanism()
    x = np.array([-0.01, 0.0, 0.01])
    # the paper's two decimals: within half a unit of the last digit
    np.testing.assert_allclose(np.degrees(mech.angle(x)), [145.08, 120.00, 91.15], atol=0.005)
    g, _ = mech.transmission(x)
    np.testing.assert_allclose(g, [-41.93, -46.19, -56.01], atol=0.005)
    # equal lengths: g = -2 / sqrt(L^2 - y^2) (docs/physics.md §1)
    y = x + 0.025
    np.testing.assert_allclose(g, -2 / np.sqrt(0.05**2 - y**2), rtol=1e-13)
    assert mech.stroke_min_m == pytest.approx(-0.025, abs=1e-15)
    assert mech.stroke_max_m == pytest.approx(0.025, abs=1e-15)


@pytest.mark.parametrize("mech", GEOMETRIES)
def test_transmission_matches_finite_differences(mech):
    x = interior(mech, n=401, margin=0.02)
    h = 1e-7 * (mech.stroke_max_m - mech.stroke_min_m)
    g, g_slope = mech.transmission(x)
    fd_g = (mech.angle(x + h) - mech.angle(x - h)) / (2 * h)
    fd_slope = (mech.transmission(x + h)[0] - mech.transmission(x - h)[0]) / (2 * h)
    assert np.max(np.abs(fd_g / g - 1)) <= 3e-8  # [1.0e-8]
    assert np.max(np.abs(fd_slope - g_slope) / np.abs(g_slope).max()) <= 2.5e-9  # [7.4e-10]


@pytest.mark.parametrize("mech", GEOMETRIES)
def test_no_nan_anywhere_inside_the_stroke(mech):
    x = interior(mech, n=20001, margin=1e-9)
    kin = mech.kinematics(x, np.full_like(x, 0.5), np.full_like(x, -30.0))
    for value in kin.__dict__.values():
        assert np.all(np.isfinite(value))
    # the toggle end diverges: g grows without bound as x -> stroke_max
    assert abs(mech.transmission(x[-1])[0]) > 100 * abs(mech.transmission(0.0)[0])


def test_reflected_mass_doubles_near_plus_14_5_mm():
    """g² ∝ 1/(L² - y²) for equal lengths: it doubles from y = L/2 where L² - y² = 3L²/8,
    i.e. at x = L (√(5/8) - 1/2) = 14.53 mm, the paper's 14.5 mm."""
    mech = ArmMechanism()
    g0 = mech.transmission(0.0)[0]
    x_double = 0.05 * (np.sqrt(5 / 8) - 0.5)
    assert (mech.transmission(x_double)[0] / g0) ** 2 == pytest.approx(2.0, rel=1e-14)
    assert x_double == pytest.approx(0.0145, abs=5e-5)


@pytest.mark.parametrize("x", [0.025, -0.025, 0.03, -1.0])
def test_outside_the_stroke_is_a_clear_error(x):
    mech = ArmMechanism()
    with pytest.raises(StrokeError, match="outside the open stroke interval"):
        mech.angle(np.array([0.0, x]))
    with pytest.raises(StrokeError, match="toggle"):
        mech.transmission(x)


def test_nan_stroke_is_an_error():
    with pytest.raises(ValueError, match="stroke_m must be finite"):
        ArmMechanism().angle(np.array([0.0, np.nan]))


def test_lower_end_kind():
    assert not ArmMechanism().lower_end_is_fold  # equal lengths: the plates meet at y = 0
    long_rods = ArmMechanism(
        upper_joint_spacing_m=0.05, lower_joint_spacing_m=0.05, rod_length_m=0.055
    )
    assert long_rods.lower_end_is_fold
    x_end = long_rods.stroke_min_m
    assert np.degrees(long_rods.angle(x_end + 1e-12)) == pytest.approx(180, abs=1.5e-3)


def test_paper_force_ratio_is_g_cot_half_angle_for_equal_lengths():
    mech = ArmMechanism()
    x = interior(mech, n=101, margin=0.01)
    g, _ = mech.transmission(x)
    np.testing.assert_allclose(
        mech.paper_force_ratio(x), np.abs(g) / np.tan(mech.angle(x) / 2), rtol=2e-13
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"rod_length_m": -0.05}, "rod_length_m"),
        ({"upper_joint_spacing_m": 0.0}, "upper_joint_spacing_m"),
        ({"lower_joint_spacing_m": float("nan")}, "lower_joint_spacing_m"),
        ({"upper_joint_spacing_m": 0.3, "rod_length_m": 0.05}, "rod_length_m"),
        ({"rod_length_m": 0.2}, "rest separation"),
        ({"rod_lenght_m": 0.05}, "rod_lenght_m"),
    ],
)
def test_bad_geometry_is_rejected_naming_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        ArmMechanism(**kwargs)


def test_mechanism_is_frozen():
    with pytest.raises(ValidationError, match="frozen"):
        ArmMechanism().rod_length_m = 0.1  # type: ignore[misc]
