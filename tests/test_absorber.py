"""Absorber port: Lagrange force, reflected inertance, the energy ledger, paper mode."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.experiments.paper import energy_balance_error, run_sinusoid
from regen_suspension.physics.absorber import (
    Friction,
    PaperForceModel,
    RegenerativeAbsorber,
)
from regen_suspension.physics.generator import ResistiveGenerator
from regen_suspension.physics.mechanism import StrokeError
from regen_suspension.physics.prototype import prototype_gear

MACHINE = ResistiveGenerator(
    emf_constant_v_s_per_rad=0.02,
    armature_resistance_ohm=2.0,
    threshold_voltage_v=0.5,
    rated_power_w=40.0,
)
LOSSY = RegenerativeAbsorber(
    generator=MACHINE,
    gear=prototype_gear(0.8),
    friction=Friction(coulomb_force_n=2.0, viscous_coefficient_n_s_per_m=15.0),
)


def test_total_inertia_and_reflected_mass():
    absorber = RegenerativeAbsorber()
    assert absorber.total_inertia_kg_m2 == pytest.approx(1.2262e-3, rel=1e-4)
    assert absorber.total_inertia_kg_m2 == pytest.approx(
        3.3717e-4 + absorber.gear.equivalent_inertia_kg_m2 + 1.2778e-7 * absorber.gear_ratio**2
    )
    g = absorber.mechanism.transmission(0.0)[0]
    assert float(absorber.reflected_mass_kg(0.0)) == pytest.approx(1.2262e-3 * g**2, rel=1e-4)
    out = absorber.evaluate(0.004, 0.0, 1.0)
    assert out.inertance_kg == pytest.approx(float(absorber.reflected_mass_kg(0.004)))
    assert out.inertial_force_n == pytest.approx(-out.inertance_kg * 1.0)


def test_ledger_closes_pointwise(rng):
    n = 20000
    x = rng.uniform(-0.024, 0.024, n)
    v = rng.uniform(-1.0, 1.0, n)
    a = rng.uniform(-100, 100, n)
    r_load = rng.uniform(0, 50, n)
    out = LOSSY.evaluate(x, v, a, r_load)
    assert out.energy_consistent
    scale = np.abs(out.input_power_w) + np.abs(out.kinetic_power_w) + 1e-9
    assert np.max(np.abs(out.ledger_residual_w) / scale) <= 1e-12
    assert np.all(out.friction_loss_w >= 0)
    np.testing.assert_allclose(
        out.force_n,
        out.inertial_force_n + out.non_inertial_force_n,
        rtol=1e-14,
        atol=1e-12,
    )


def test_inertial_force_follows_lagrange_numerically():
    """Independent of the closed form: from T(x, x') = J_tot (θ(x) x')^2 / 2 with θ(x)
    differentiated numerically, the generalised inertial force d/dt ∂T/∂x' - ∂T/∂x."""
    absorber = RegenerativeAbsorber()
    mech, j = absorber.mechanism, absorber.total_inertia_kg_m2
    t = np.linspace(0, 0.2, 4001)
    x = 0.015 * np.sin(2 * np.pi * 4 * t) + 0.004 * np.sin(2 * np.pi * 9 * t)
    v = np.gradient(x, t, edge_order=2)
    a = np.gradient(v, t, edge_order=2)
    h = 1e-7

    def kinetic(xx, vv):
        g = (mech.angle(xx + h) - mech.angle(xx - h)) / (2 * h)
        return 0.5 * j * (g * vv) ** 2

    dv = 1e-6
    momentum = (kinetic(x, v + dv) - kinetic(x, v - dv)) / (2 * dv)
    d_momentum = np.gradient(momentum, t, edge_order=2)
    dk_dx = (kinetic(x + 1e-6, v) - kinetic(x - 1e-6, v)) / 2e-6
    expected = -(d_momentum - dk_dx)  # reaction on the plate is minus the driving force
    out = absorber.evaluate(x, v, a)
    mech_force = out.inertial_force_n + out.velocity_squared_force_n
    inner = slice(50, -50)
    err = np.abs(mech_force[inner] - expected[inner]).max() / np.abs(expected).max()
    assert err < 2e-3


def test_energy_ledger_closes_over_a_cycle():
    for absorber, load in (
        (RegenerativeAbsorber(), None),
        (RegenerativeAbsorber(gear=prototype_gear(0.8)), None),
        (LOSSY, 3.0),
    ):
        run = run_sinusoid(absorber, 0.01, 3.0, 20000, load)
        out = run.output
        assert out.kinetic_energy_j[0] == pytest.approx(out.kinetic_energy_j[-1], rel=1e-9)
        assert energy_balance_error(run.time_s, run.stroke_m, out) <= 1e-6


def test_energy_ledger_closes_over_a_transient():
    """A non-periodic stroke that ends faster than it starts: the kinetic energy changes and
    the load resistance is modulated; input work must still equal ΔT plus all losses."""
    t = np.linspace(0.0, 0.37, 200001)
    x = 0.018 * np.sin(2 * np.pi * 2.2 * t) * np.exp(-t) + 0.003 * t
    v = (
        0.018
        * np.exp(-t)
        * (2 * np.pi * 2.2 * np.cos(2 * np.pi * 2.2 * t) - np.sin(2 * np.pi * 2.2 * t))
        + 0.003
    )
    w = 2 * np.pi * 2.2
    a = 0.018 * np.exp(-t) * ((1 - w**2) * np.sin(w * t) - 2 * w * np.cos(w * t))
    load = 2.0 + 4.0 * (1 + np.sin(2 * np.pi * 7 * t))  # smooth: trapezoid-friendly
    out = LOSSY.evaluate(x, v, a, load)
    assert abs(out.kinetic_energy_j[-1] - out.kinetic_energy_j[0]) > 1e-3
    assert energy_balance_error(t, x, out) <= 1e-6


def test_resistive_absorber_damping_at_mid_stroke():
    """Below rating and far above the threshold the force is viscous:
    c = (r g)^2 k^2 / (R_a + R_L) (docs/physics.md §3)."""
    machine = MACHINE.model_copy(update={"threshold_voltage_v": 0.0, "rated_power_w": None})
    absorber = RegenerativeAbsorber(generator=machine)
    v = 0.05
    plus = absorber.evaluate(0.0, v, 0.0, 5.0)
    minus = absorber.evaluate(0.0, -v, 0.0, 5.0)
    c_numeric = -(plus.force_n - minus.force_n) / (2 * v)
    g = absorber.mechanism.transmission(0.0)[0]
    c_theory = (absorber.gear_ratio * g) ** 2 * 0.02**2 / (2.0 + 5.0)
    assert c_numeric == pytest.approx(c_theory, rel=1e-12)


def test_force_opposes_motion_with_the_papers_sign():
    out = RegenerativeAbsorber().evaluate(0.0, -0.1, 0.0)  # compression
    assert out.force_n > 0 and out.input_power_w > 0


def test_outside_the_stroke_raises():
    with pytest.raises(StrokeError):
        RegenerativeAbsorber().evaluate(np.array([0.0, 0.026]), 0.0, 0.0)


def test_nan_inputs_are_errors():
    with pytest.raises(ValueError, match="velocity_m_s"):
        RegenerativeAbsorber().evaluate(0.0, np.nan, 0.0)
    with pytest.raises(ValueError, match="load_resistance_ohm"):
        RegenerativeAbsorber(generator=MACHINE).evaluate(0.0, 0.1, 0.0, np.nan)
    with pytest.raises(ValueError, match="needs load_resistance_ohm"):
        RegenerativeAbsorber(generator=MACHINE).evaluate(0.0, 0.1, 0.0)


def test_paper_mode_is_labelled_and_does_not_close_the_ledger():
    paper = RegenerativeAbsorber(force_model=PaperForceModel())
    run = run_sinusoid(paper, 0.01, 3.0, 20000)
    assert not run.output.energy_consistent
    assert energy_balance_error(run.time_s, run.stroke_m, run.output) > 0.01


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"generator": MACHINE}, "test_bench generator"),
        ({"friction": Friction(coulomb_force_n=1.0)}, "no friction"),
        ({"gear": prototype_gear(0.8)}, "loss_factor"),
    ],
)
def test_paper_mode_rejects_what_it_cannot_represent(kwargs, message):
    with pytest.raises(ValidationError, match=message):
        RegenerativeAbsorber(force_model=PaperForceModel(), **kwargs)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"plate_inertia_kg_m2": -1.0}, "plate_inertia_kg_m2"),
        ({"rotor_inertia": 1e-7}, "rotor_inertia"),
        ({"generator": {"kind": "magic"}}, "kind"),
        (
            {
                "generator": {
                    "kind": "resistive",
                    "emf_constant_v_s_per_rad": 0.02,
                    "armature_resistance_ohm": -2,
                }
            },
            "armature_resistance_ohm",
        ),
        ({"force_model": {"kind": "paper", "loss_factor": 1.5}}, "loss_factor"),
        ({"friction": {"coulomb_force_n": -1}}, "coulomb_force_n"),
        ({"mechanism": {"rod_length_m": 0.05, "extra": 1}}, "extra"),
    ],
)
def test_bad_absorber_config_names_the_field(data, field):
    with pytest.raises(ValidationError, match=field):
        RegenerativeAbsorber.model_validate(data)


def test_config_round_trips_through_json():
    dumped = LOSSY.model_dump(mode="json")
    assert RegenerativeAbsorber.model_validate(dumped) == LOSSY


def test_friction_dissipates_and_is_validated():
    friction = Friction(coulomb_force_n=3.0, viscous_coefficient_n_s_per_m=10.0)
    v = np.linspace(-1, 1, 101)
    assert np.all(friction.force(v) * v <= 0)
    assert friction.force(np.array([1.0]))[0] == pytest.approx(-13.0, rel=1e-6)
    with pytest.raises(ValidationError, match="smoothing_velocity_m_s"):
        Friction(smoothing_velocity_m_s=0.0)
