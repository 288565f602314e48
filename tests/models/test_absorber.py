"""Absorber port: Lagrange force, reflected inertance, the energy ledger, paper mode.

The numerical references here are built without the package's formulas: the bottom-plate
angle θ(x) by bisection on the rod length |AD| = L_AD with the joints placed in 3-D, its
derivatives by finite differences, J_tot and the gear ratio by hand from Table 1, the
generator current from the circuit, and the losses from their definitions.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.models.absorber import Friction, PaperForceModel, RegenerativeAbsorber
from regen_suspension.models.generator import ResistiveGenerator
from regen_suspension.models.mechanism import StrokeError
from regen_suspension.models.prototype import prototype_gear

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
#: The same absorber with an unrated machine, so that its current follows from the circuit.
UNRATED = LOSSY.model_copy(update={"generator": MACHINE.model_copy(update={"rated_power_w": None})})

# -- references by hand from Table 1 (L_AB = L_CD = L_AD = 0.05 m) ----------------------------
ROD_M = 0.05
RATIO = (1 + 64 / 14) * (1 + 64 / 8)  # Eq. 6: ω_sun2 / ω_carrier1 = 50.143
_R1 = 1 + 64 / 14
J_EQ = (  # Eq. 7: each body's inertia times its squared speed ratio
    1.2778e-7 * _R1**2
    + (1.0633e-5 + 3 * 0.00135 * 0.00975**2)
    + 3 * 6.7584e-8 * (1 - 64 / 25) ** 2
    + 1.2778e-7 * RATIO**2
    + (5.7181e-6 + 3 * 0.00255 * 0.011**2) * _R1**2
    + 3 * 1.6073e-7 * ((1 - 64 / 28) * _R1) ** 2
)
J_TOT = 3.3717e-4 + J_EQ + 1.2778e-7 * RATIO**2  # plate + gear + rotor, at the bottom plate
MESH_EFFICIENCY = 0.8**2

# Tolerances about 3x the achieved (in brackets): the references' own finite differences and
# the trapezoid rule set them, not the model.
LEDGER_RTOL = 1.2e-6  # [4.1e-7, near the lower stroke end where bisection is ill-conditioned]
GEN_RTOL = 6e-9  # [1.8e-9]
LAGRANGE_RTOL = 1e-5  # [3.0e-6]
CYCLE_RTOL = 1e-12  # [2.2e-13]
TRANSIENT_RTOL = 1e-10  # [3.7e-11]


def angle_by_bisection(x: np.ndarray) -> np.ndarray:
    """θ(x) such that the rod A-D has length L_AD: A = (0, y, L_AB/2) on the upper plate at
    height y = x + L_AD/2, D = (L_CD/2 sin θ, 0, L_CD/2 cos θ) on the bottom plate. |AD|
    grows with θ on (0, π), so bisection converges to round-off."""
    y = np.asarray(x, dtype=np.float64) + ROD_M / 2

    def rod_length(theta):
        d_x, d_z = ROD_M / 2 * np.sin(theta), ROD_M / 2 * np.cos(theta)
        return np.sqrt(d_x**2 + y**2 + (ROD_M / 2 - d_z) ** 2)

    lo, hi = np.zeros_like(y), np.full_like(y, np.pi)
    for _ in range(64):  # π / 2^64 is below the round-off of θ
        mid = 0.5 * (lo + hi)
        short = rod_length(mid) < ROD_M
        lo, hi = np.where(short, mid, lo), np.where(short, hi, mid)
    return 0.5 * (lo + hi)


def transmission_by_differences(x: np.ndarray) -> np.ndarray:
    """g = dθ/dx by a five-point central difference of the bisected angle (rad/m)."""
    h = 1e-6
    th = {k: angle_by_bisection(x + k * h) for k in (-2, -1, 1, 2)}
    return (th[-2] - 8 * th[-1] + 8 * th[1] - th[2]) / (12 * h)


def transmission_slope_by_differences(x: np.ndarray) -> np.ndarray:
    """g' = d²θ/dx² by a five-point central difference of the bisected angle (rad/m²)."""
    h = 5e-6
    th = {k: angle_by_bisection(x + k * h) for k in (-2, -1, 0, 1, 2)}
    return (-th[-2] + 16 * th[-1] - 30 * th[0] + 16 * th[1] - th[2]) / (12 * h**2)


def circuit_current(rotor_speed, load_ohm, k=0.02, r_a=2.0, v_d=0.5):
    """Armature current of the unrated machine: no current until |e| exceeds V_d, then
    Kirchhoff's voltage law e = V_d sign(i) + (R_a + R_L) i."""
    emf = k * rotor_speed
    return np.sign(emf) * np.maximum(np.abs(emf) - v_d, 0.0) / (r_a + load_ohm)


def loss_power(v, rotor_speed, load_ohm):
    """Power dissipated or harvested (W) in the UNRATED absorber: electrical e i (load +
    copper + threshold), the gear's mesh loss e i (1/η - 1) on the generator's torque, and
    the linkage friction (F_c tanh(v/v_s) + c_f v) v."""
    electrical = 0.02 * rotor_speed * circuit_current(rotor_speed, load_ohm)
    mesh = electrical * (1 / MESH_EFFICIENCY - 1)
    linkage = (2.0 * np.tanh(v / 1e-3) + 15.0 * v) * v
    return electrical + mesh + linkage


def kinetic_energy(x, v):
    """T = J_tot (θ' )² / 2 with θ' = g x' (J)."""
    return 0.5 * J_TOT * (transmission_by_differences(x) * v) ** 2


def test_total_inertia_and_reflected_mass():
    absorber = RegenerativeAbsorber()
    assert absorber.total_inertia_kg_m2 == pytest.approx(J_TOT, rel=1e-14)
    assert absorber.total_inertia_kg_m2 == pytest.approx(1.2262e-3, abs=5e-8)  # paper §2.3
    assert absorber.gear_ratio == pytest.approx(RATIO, rel=1e-15)
    x = np.array([-0.02, -0.01, 0.0, 0.004, 0.01, 0.02])
    g_closed = -2 / np.sqrt(ROD_M**2 - (x + ROD_M / 2) ** 2)  # equal lengths, docs §1
    np.testing.assert_allclose(absorber.reflected_mass_kg(x), J_TOT * g_closed**2, rtol=1e-13)
    # the inertance is what multiplies -x'': the force's slope in the acceleration
    slope = absorber.evaluate(x, 0.3, 1.0).force_n - absorber.evaluate(x, 0.3, 0.0).force_n
    np.testing.assert_allclose(-slope, J_TOT * g_closed**2, rtol=1e-12)
    np.testing.assert_allclose(absorber.evaluate(x, 0.3, 0.0).inertance_kg, -slope, rtol=1e-12)


def test_force_balances_the_power_ledger_pointwise(rng):
    """-F x' = dT/dt + losses at random states, every term built independently:
    dT/dt = J_tot ω α with ω = g x', α = g x'' + g' x'² from the bisected angle."""
    n = 20000
    x = rng.uniform(-0.024, 0.024, n)
    v = rng.uniform(-1.0, 1.0, n)
    a = rng.uniform(-100, 100, n)
    r_load = rng.uniform(0, 50, n)
    out = UNRATED.evaluate(x, v, a, r_load)
    g, g_slope = transmission_by_differences(x), transmission_slope_by_differences(x)
    omega, alpha = g * v, g * a + g_slope * v * v
    expected = J_TOT * omega * alpha + loss_power(v, RATIO * omega, r_load)
    scale = np.abs(out.input_power_w) + np.abs(J_TOT * omega * alpha)
    assert np.max(np.abs(out.input_power_w - expected) / scale) <= LEDGER_RTOL
    # the reported parts add up to the same ledger
    assert np.max(np.abs(out.ledger_residual_w) / scale) <= 1e-12
    assert np.all(out.friction_loss_w >= 0)


def test_generator_runs_at_the_linkage_speed_within_its_ratings(rng):
    """The rated machine sees ω_G = r g x'; its current is the generator model's at that
    speed and its torque reaches the plate through r g."""
    x = rng.uniform(-0.024, 0.024, 2000)
    v = rng.uniform(-1.0, 1.0, 2000)
    r_load = rng.uniform(0, 50, 2000)
    out = LOSSY.evaluate(x, v, 0.0, r_load)
    g = transmission_by_differences(x)
    alone = MACHINE.evaluate(RATIO * g * v, r_load)
    assert np.any(alone.harvested_power_w >= 40.0 - 1e-9)  # the rating binds somewhere
    np.testing.assert_allclose(out.generator.current_a, alone.current_a, rtol=GEN_RTOL, atol=1e-12)
    np.testing.assert_allclose(
        out.generator_force_n, -g * RATIO * alone.torque_nm, rtol=GEN_RTOL, atol=1e-9
    )


def test_inertial_force_follows_lagrange_numerically():
    """From T(x, x') = J_tot (θ'(x) x')² / 2 alone, θ bisected: the generalised inertial
    force d/dt ∂T/∂x' - ∂T/∂x by finite differences in x, x' and t."""
    absorber = RegenerativeAbsorber()
    t = np.linspace(0, 0.2, 4001)
    w1, w2 = 2 * np.pi * 4, 2 * np.pi * 9
    x = 0.015 * np.sin(w1 * t) + 0.004 * np.sin(w2 * t)
    v = 0.015 * w1 * np.cos(w1 * t) + 0.004 * w2 * np.cos(w2 * t)
    a = -0.015 * w1**2 * np.sin(w1 * t) - 0.004 * w2**2 * np.sin(w2 * t)
    dv, dx = 1e-4, 1e-5
    momentum = (kinetic_energy(x, v + dv) - kinetic_energy(x, v - dv)) / (2 * dv)
    d_momentum = np.gradient(momentum, t, edge_order=2)
    dk_dx = (kinetic_energy(x + dx, v) - kinetic_energy(x - dx, v)) / (2 * dx)
    expected = -(d_momentum - dk_dx)  # reaction on the plate is minus the driving force
    out = absorber.evaluate(x, v, a)
    mech_force = out.inertial_force_n + out.velocity_squared_force_n
    err = np.abs(mech_force - expected).max() / np.abs(expected).max()
    assert err < LAGRANGE_RTOL


def bench_power(rotor_speed):
    """The test bench's electrical power V I (W) from the paper's numbers: I of Eq. 10,
    V the Eq. 13 tangents of the convex exponential (so their maximum) capped by the
    linear region of Eq. 11."""
    w = np.abs(rotor_speed)
    current = np.maximum(0.001008 * w - 0.02753, 0.0)
    tangents = np.maximum.reduce(
        [0 * w, 0.3407 * w - 12.887, 1.3581 * w - 55.453, 5.4146 * w - 237.327]
    )
    return np.minimum(tangents, 0.000775 * w + 12.93) * current


def work_balance(absorber, t, x, v, a, load=None, losses=None):
    """(input work ∫ -F x' dt, ΔT + ∫ losses dt) over a sampled motion, the second from the
    independent references; ``losses(v, rotor speed)`` gives the dissipated power (W)."""
    out = absorber.evaluate(x, v, a, load)
    work_in = np.trapezoid(out.input_power_w, t)
    ends = np.array([0, -1])
    g = transmission_by_differences(x)
    delta_t = np.diff(kinetic_energy(x[ends], v[ends]))[0]
    return work_in, delta_t + np.trapezoid(losses(v, RATIO * g * v), t)


def sinusoid(amplitude, frequency, samples=20000):
    t = np.linspace(0, 1 / frequency, samples + 1)
    w = 2 * np.pi * frequency
    return (
        t,
        amplitude * np.sin(w * t),
        amplitude * w * np.cos(w * t),
        -amplitude * w**2 * np.sin(w * t),
    )


def test_input_work_equals_losses_over_a_cycle():
    """Over one 0.01 m / 3 Hz cycle ΔT = 0: the input work is what the generator (the
    bench's V I), the mesh (e i (1/η - 1)) and the linkage friction take."""
    motion = sinusoid(0.01, 3.0)
    bench = RegenerativeAbsorber()
    lossy_bench = RegenerativeAbsorber(gear=prototype_gear(0.8))
    cases = (
        (bench, None, lambda v, w: bench_power(w)),
        (lossy_bench, None, lambda v, w: bench_power(w) / MESH_EFFICIENCY),
        (UNRATED, 3.0, lambda v, w: loss_power(v, w, 3.0)),
    )
    for absorber, load, losses in cases:
        work_in, work_out = work_balance(absorber, *motion, load=load, losses=losses)
        assert work_in == pytest.approx(work_out, rel=CYCLE_RTOL)


def test_input_work_equals_losses_over_a_transient():
    """A non-periodic stroke that ends faster than it starts (ΔT ≠ 0), the load modulated:
    input work = ΔT + ∫ losses dt, with ΔT from the bisected angle and J_tot by hand."""
    t = np.linspace(0.0, 0.37, 50001)
    w = 2 * np.pi * 2.2
    x = 0.018 * np.sin(w * t) * np.exp(-t) + 0.003 * t
    v = 0.018 * np.exp(-t) * (w * np.cos(w * t) - np.sin(w * t)) + 0.003
    a = 0.018 * np.exp(-t) * ((1 - w**2) * np.sin(w * t) - 2 * w * np.cos(w * t))
    load = 2.0 + 4.0 * (1 + np.sin(2 * np.pi * 7 * t))
    work_in, work_out = work_balance(UNRATED, t, x, v, a, load, lambda v, w: loss_power(v, w, load))
    delta_t = np.diff(kinetic_energy(x[[0, -1]], v[[0, -1]]))[0]
    assert abs(delta_t) > 0.01 * abs(work_in)
    assert work_in == pytest.approx(work_out, rel=TRANSIENT_RTOL)


def test_resistive_absorber_damping_at_mid_stroke():
    """Below rating and far above the threshold the force is viscous:
    c = (r g)^2 k^2 / (R_a + R_L) (docs/physics.md §3), g(0) = -2/(L √3/2) for equal rods."""
    machine = MACHINE.model_copy(update={"threshold_voltage_v": 0.0, "rated_power_w": None})
    absorber = RegenerativeAbsorber(generator=machine)
    v = 0.05
    plus = absorber.evaluate(0.0, v, 0.0, 5.0)
    minus = absorber.evaluate(0.0, -v, 0.0, 5.0)
    c_numeric = -(plus.force_n - minus.force_n) / (2 * v)
    g = -2 / (ROD_M * np.sqrt(3) / 2)
    c_theory = (RATIO * g) ** 2 * 0.02**2 / (2.0 + 5.0)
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
    t, x, v, a = sinusoid(0.01, 3.0)
    out = paper.evaluate(x, v, a)
    assert not out.energy_consistent
    # over a cycle ΔT = 0, the bench has no other loss: the input work should be the harvest
    work_in, harvested = (np.trapezoid(p, t) for p in (out.input_power_w, out.harvested_power_w))
    assert abs(work_in / harvested - 1) > 0.01  # 2.5 % (docs/physics.md §4.2)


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
