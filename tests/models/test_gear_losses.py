"""The gear loss model on the transmitted torque (docs/physics.md §2.1): a mesh friction
torque (1/η - 1)|T_t| against the rotation, T_t the generator torque plus the inertial torque
beyond the first carrier, and the stages' no-load drag. The kernel solves for the branch of
|T_t| (it depends on the acceleration); these tests check its accelerations against Newton's
law with the numpy model's force at the kernel's own acceleration, the closed ledger, and a
hand calculation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from regen_suspension.designs.presets import passenger_v1, vehicle_rsa_v1, vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import port_batch, rhs_batch
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.gears import EpicyclicGear
from regen_suspension.models.quarter_car import V_X0, QuarterCar, car_kernel_parameters
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, StrokeLimitError

PRESET = vehicle_scale_rsa()


def lossy_absorber(efficiency=0.9, drag_nm=0.05, viscous=1e-4, model="transmitted_torque"):
    update = {"efficiency": efficiency, "drag_torque_nm": drag_nm, "drag_viscous_n_m_s": viscous}
    stages = tuple(stage.model_copy(update=update) for stage in PRESET.absorber.gear.stages)
    gear = EpicyclicGear(stages=stages, loss_model=model)
    return PRESET.absorber.model_copy(update={"gear": gear})


def _random_states(rng, n):
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZU] = rng.uniform(-0.03, 0.03, n)
    y[:, L.ZS] = y[:, L.ZU] + rng.uniform(-0.07, 0.07, n)
    y[:, L.VS], y[:, L.VU] = rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)
    z_road = y[:, L.ZU] + rng.uniform(-0.01, 0.02, n)
    return y, z_road, rng.uniform(-2, 2, n), 10 ** rng.uniform(-2, 2, n)


def test_kernel_accelerations_obey_newton_with_the_model_force(rng):
    """Both bodies' equations with the numpy model's force evaluated at the kernel's own
    stroke acceleration: an independent check of the branch the kernel picked for |T_t|."""
    absorber, installation, car = lossy_absorber(), PRESET.installation, QuarterCar()
    kind, params = absorber.kernel_parameters()
    n = 4000
    y, z_road, zd_road, load = _random_states(rng, n)
    veh = np.tile(car_kernel_parameters(car, installation), (n, 1))
    dy, _, status = rhs_batch(y, veh, kind, params, load, z_road, zd_road)
    assert not status.any()
    mr = installation.motion_ratio
    s, sd = y[:, L.ZS] - y[:, L.ZU], y[:, L.VS] - y[:, L.VU]
    xdd = mr * (dy[:, L.VS] - dy[:, L.VU])
    port = absorber.evaluate(mr * s, mr * sd, xdd, load)
    free = np.abs(s) < car.end_stops.bump_travel_m  # no stop force: the body's equation is
    body = car.sprung_mass_kg * dy[:, L.VS] + car.spring_stiffness_n_per_m * s
    np.testing.assert_allclose(body[free], mr * port.force_n[free], atol=1e-9 * 1e4)
    np.testing.assert_allclose(dy[:, L.E_FRICTION], port.friction_loss_w, rtol=1e-12, atol=1e-9)
    assert np.all(port.friction_loss_w >= 0.0)
    np.testing.assert_allclose(port.ledger_residual_w, 0.0, atol=1e-8)
    # both branches occur: the inertial torque reverses the carried torque on part of them
    carried = (
        absorber.inertia_beyond_first_carrier_kg_m2 * (port.transmission_rad_per_m * xdd)
        + absorber.gear_ratio * port.generator.torque_nm
    )
    rotation = np.sign(port.transmission_rad_per_m * sd)
    assert 0.05 < np.mean(carried * rotation < 0) < 0.95


def test_hand_calculation_of_the_mesh_friction_and_drag():
    """At x = 0, x' = -0.5 m/s (tanh(50) = 1), x'' = 20 m/s², open circuit: the teeth carry
    only the inertial torque T_t = J_d (g x'' + g' x'²); the friction is μ|T_t| against the
    rotation, μ = 1/0.9² - 1; the drag T_C + C_v ω_c, T_C = Σ ρ_k 0.05, C_v = Σ ρ_k² 1e-4;
    the preset's linkage friction (20 N) adds 10 W."""
    absorber = lossy_absorber()
    lossless = lossy_absorber(efficiency=1.0, drag_nm=0.0, viscous=0.0)
    out = absorber.evaluate(0.0, -0.5, 20.0, np.inf)
    ref = lossless.evaluate(0.0, -0.5, 20.0, np.inf)
    g, g_slope = absorber.mechanism.transmission(np.array(0.0))
    omega = g * -0.5
    alpha = g * 20.0 + g_slope * 0.25
    j_down = (
        absorber.total_inertia_kg_m2
        - absorber.plate_inertia_kg_m2
        - absorber.gear.stages[0].carrier_assembly_inertia_kg_m2
    )
    mu = 1 / 0.81 - 1
    ratios = absorber.gear.sun_speed_ratios()
    drag = 0.05 * sum(ratios) + 1e-4 * sum(r * r for r in ratios) * omega * np.sign(omega)
    friction_torque = mu * abs(j_down * alpha) + drag  # against the rotation
    expected_loss = friction_torque * abs(omega) + 20.0 * 0.5  # and the linkage's 20 N
    assert float(out.friction_loss_w) == pytest.approx(expected_loss, rel=1e-9)
    extra_force = float(out.force_n - ref.force_n)
    assert extra_force == pytest.approx(-g * np.sign(omega) * friction_torque, rel=1e-9)


def test_the_ledger_closes_with_the_gear_losses_on_a_rough_road():
    absorber = lossy_absorber()
    sim = QuarterCarSimulator(absorber, installation=PRESET.installation)
    profile = IsoRoad(road_class="D").profile(25.0 * 6.0, np.random.default_rng(4))
    sim.reset(profile, 25.0)
    sums, _ = sim.run(5.0, 0.3)
    metrics = energy_metrics_from_sums(sums)
    assert metrics["energy_balance_error"][0] < 2e-5
    lossless = QuarterCarSimulator(
        lossy_absorber(efficiency=1.0, drag_nm=0.0, viscous=0.0),
        installation=PRESET.installation,
    )
    lossless.reset(profile, 25.0)
    sums_0, _ = lossless.run(5.0, 0.3)
    # the losses cost harvest: friction up, harvest down
    assert sums.energies_j["friction"][0] > 1.5 * sums_0.energies_j["friction"][0]
    assert sums.energies_j["harvested"][0] < sums_0.energies_j["harvested"][0]


def test_generator_torque_model_is_the_default_and_unchanged():
    """The original loss model stays the default (the published presets use it)."""
    assert EpicyclicGear(stages=PRESET.absorber.gear.stages).loss_model == "generator_torque"
    _, params = PRESET.absorber.kernel_parameters()
    from regen_suspension.models.absorber import A_DRAGC, A_DRAGV, A_TRANSMITTED

    assert params[A_TRANSMITTED] == 0.0 and params[A_DRAGC] == params[A_DRAGV] == 0.0


PORT_INERTANCE, PORT_D_INERTANCE = 0, 12  # port_batch's columns


def _v1_with_mesh_efficiency(efficiency: float):
    """The v1 preset with every stage's mesh efficiency set to ``efficiency``."""
    preset = vehicle_rsa_v1()
    absorber = preset.absorber
    gear = absorber.gear.model_dump()
    for stage in gear["stages"]:
        stage["efficiency"] = efficiency
    changed = type(absorber)(**{**absorber.model_dump(), "gear": gear})
    return dataclasses.replace(preset, absorber=changed)


def test_a_lossy_transmitted_torque_gear_keeps_a_positive_inertance_or_is_refused():
    """The mesh friction (1/η - 1)|T_t| on the transmitted torque changes the plate's inertance
    by ±μ j_down g² tanh(x'/v_s) (μ = 1/η_train - 1, j_down the inertia beyond the first
    carrier, 95 % of the total for v1). For μ > j_total/j_down = 1.056 (stage efficiency below
    0.697 with v1's two stages) the branch σ = -1 has a negative inertance: at 0.5 per stage
    (μ = 3) the port gives -1.84x the nominal inertance there (0.7: +0.014x), and v1 on
    class C at 20 m/s with loads alternating 0 / inf fails with a StrokeLimitError ('end
    stops too soft') 46 ms in; at 0.7 (μ = 1.04) it runs and closes the ledger. The stage
    efficiency accepts any value in (0, 1]: either refuse such a gear under this loss model,
    or keep the inertance positive (a friction torque at most the transmitted torque,
    self-locking)."""
    with pytest.raises(ValueError, match="self-locking"):
        _v1_with_mesh_efficiency(0.5)
    preset = _v1_with_mesh_efficiency(0.7)  # μ = 1.04: accepted, the inertance stays positive
    kind, ap = preset.absorber.kernel_parameters()
    x0 = car_kernel_parameters(passenger_v1(), preset.installation)[V_X0]
    rates = np.array([0.05, 0.1, 0.5])
    terms = port_batch(kind, ap, np.full(3, np.inf), np.full(3, x0), rates, np.zeros(3))
    lowest_branch = terms[:, PORT_INERTANCE] - np.abs(terms[:, PORT_D_INERTANCE])
    assert np.all(lowest_branch > 0.0), lowest_branch / terms[:, PORT_INERTANCE]
    sim = QuarterCarSimulator(preset.absorber, installation=preset.installation,
                              vehicle=passenger_v1(), battery=preset.battery)  # fmt: skip
    sim.reset([IsoRoad(road_class="C").profile(30.0, np.random.default_rng([7, k]))
               for k in range(4)], 20.0)  # fmt: skip
    try:
        for step in range(100):
            sim.step(np.full(4, 0.0 if step % 2 else np.inf))
    except StrokeLimitError as error:
        pytest.fail(f"a class-C road drove the lossy gear to its stroke end: {error}")
