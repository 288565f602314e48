"""The compliant top mount (docs/physics.md §5.2): the absorber between a node (its housing) and
the wheel, the node on the body through a spring and a damper. Checked against the equations
assembled here from the models' fields, an exact linear frequency-domain response, the rigid
limit, and the closed ledger."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.designs.presets import VEHICLES, passenger_v1, vehicle_rsa_v1
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import rhs_batch
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.metrics.iso2631 import wk_analog
from regen_suspension.metrics.ride import ride_metrics_from_sums
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.quarter_car import QuarterCar, TopMount, car_kernel_parameters
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator

MOUNT = TopMount(stiffness_n_per_m=1.0e6, damping_n_s_per_m=600.0, node_mass_kg=9.0)


def mounted(car: QuarterCar, mount: TopMount = MOUNT) -> QuarterCar:
    return car.model_copy(update={"top_mount": mount})


def test_compiled_right_hand_side_equals_the_three_mass_equations(rng):
    """Body, node and wheel equations built here from the fields: the body carries spring,
    stops and the mount; the node the mount and the absorber (its inertance to the wheel)."""
    preset = vehicle_rsa_v1()
    car = mounted(VEHICLES["passenger_v1"])
    absorber, installation = preset.absorber, preset.installation
    kind, params = absorber.kernel_parameters()
    n = 3000
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZU] = rng.uniform(-0.03, 0.03, n)
    y[:, L.ZS] = y[:, L.ZU] + rng.uniform(-0.06, 0.06, n)
    y[:, L.ZN] = y[:, L.ZS] + rng.uniform(-2e-3, 2e-3, n)
    y[:, L.VS], y[:, L.VU] = rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)
    y[:, L.VN] = y[:, L.VS] + rng.uniform(-0.5, 0.5, n)
    z_road = y[:, L.ZU] + rng.uniform(-0.01, 0.02, n)
    zd_road, load = rng.uniform(-2, 2, n), 10 ** rng.uniform(-2, 1, n)
    veh = np.tile(car_kernel_parameters(car, installation), (n, 1))
    dy, _, status = rhs_batch(y, veh, kind, params, load, z_road, zd_road)
    assert not status.any()
    mr, mount = installation.motion_ratio, car.top_mount
    m_n, m_u = mount.node_mass_kg, car.unsprung_mass_kg
    m_b = car.sprung_mass_kg - m_n
    s = y[:, L.ZS] - y[:, L.ZU]
    e, ed = y[:, L.ZN] - y[:, L.ZS], y[:, L.VN] - y[:, L.VS]
    a_n, a_u = dy[:, L.VN], dy[:, L.VU]
    port = absorber.evaluate(mr * (y[:, L.ZN] - y[:, L.ZU]), mr * (y[:, L.VN] - y[:, L.VU]),
                             mr * (a_n - a_u), load)  # fmt: skip
    f_abs = mr * port.force_n  # at the wheel, inertial term included
    f_mount = mount.stiffness_n_per_m * e + mount.damping_n_s_per_m * ed  # pulls node to body
    free = np.abs(s) < car.end_stops.bump_travel_m
    compression = car.static_tire_compression_m + z_road - y[:, L.ZU]
    rate = zd_road - y[:, L.VU]
    f_tyre = car.tire_stiffness_n_per_m * compression + car.tire_damping_n_s_per_m * rate
    f_tyre = np.where((compression > 0) & (f_tyre > 0), f_tyre, 0.0)
    k_s = car.spring_stiffness_n_per_m
    body = m_b * dy[:, L.VS] - (-k_s * s + f_mount)  # gravity: spring preload m_s g
    node = m_n * a_n - (-f_mount + f_abs)  # gravity: the mount's preload m_n g
    wheel = m_u * a_u - (-m_u * car.gravity_m_s2 - (car.sprung_mass_kg * car.gravity_m_s2
                                                   - k_s * s) - f_abs + f_tyre)  # fmt: skip
    for name, residual in (("body", body), ("node", node), ("wheel", wheel)):
        np.testing.assert_allclose(residual[free], 0.0, atol=1e-7, err_msg=name)
    np.testing.assert_allclose(dy[:, L.E_MOUNT], mount.damping_n_s_per_m * ed**2, rtol=1e-12)
    np.testing.assert_array_equal(dy[:, L.ZN], y[:, L.VN])


def _linear_mounted_response(car, road, speed, damping):
    """Exact stationary a_w and damper power of the linear three-mass car: body m_b, node m_n
    (mount k_m, c_m to the body), wheel m_u (spring k_s to the body, damper c to the node,
    tyre k_t)."""
    f = np.geomspace(road.n_min_cycles_per_m * speed, road.n_max_cycles_per_m * speed, 100001)
    w = 2 * np.pi * f
    mount = car.top_mount
    m_n, m_u = mount.node_mass_kg, car.unsprung_mass_kg
    m_b = car.sprung_mass_kg - m_n
    k_s, k_t = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m
    mount_z = mount.stiffness_n_per_m + 1j * w * mount.damping_n_s_per_m
    damper_z = 1j * w * damping
    a = np.zeros((w.size, 3, 3), dtype=complex)  # (body, node, wheel)
    a[:, 0, 0] = -(w**2) * m_b + k_s + mount_z
    a[:, 0, 1] = a[:, 1, 0] = -mount_z
    a[:, 0, 2] = a[:, 2, 0] = -k_s
    a[:, 1, 1] = -(w**2) * m_n + mount_z + damper_z
    a[:, 1, 2] = a[:, 2, 1] = -damper_z
    a[:, 2, 2] = -(w**2) * m_u + k_s + damper_z + k_t
    rhs = np.zeros((w.size, 3), dtype=complex)
    rhs[:, 2] = k_t
    z = np.linalg.solve(a, rhs[..., None])[..., 0]
    s_road = road.psd(f / speed) / speed
    accel = -(w**2) * z[:, 0]
    a_w = np.sqrt(np.trapezoid(np.abs(accel * wk_analog(f)) ** 2 * s_road, f))
    rate = 1j * w * (z[:, 1] - z[:, 2])
    power = damping * np.trapezoid(np.abs(rate) ** 2 * s_road, f)
    return float(a_w), float(power)


def test_linear_damper_on_a_mount_matches_the_exact_linear_response():
    """Class C at 20 m/s, 1200 N s/m on a 1 MN/m mount with 9 kg on its node: the simulator
    (unilateral tyre, stops, lift-off rare there) against the exact linear response."""
    car = mounted(QuarterCar())
    road, speed, duration = IsoRoad(road_class="C"), 20.0, 120.0
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=1200.0), vehicle=car)
    sim.reset([road.profile(speed * (duration + 1), np.random.default_rng([9, s]))
               for s in range(4)], speed)  # fmt: skip
    sums, _ = sim.run(duration, 1200.0)
    ride, energy = ride_metrics_from_sums(sums), energy_metrics_from_sums(sums)
    a_w, power = _linear_mounted_response(car, road, speed, 1200.0)
    assert np.mean(ride["weighted_rms_accel"]) == pytest.approx(a_w, rel=0.002)  # 0.05 %
    assert np.mean(energy["mean_damper_loss_w"]) == pytest.approx(power, rel=0.002)  # 0.05 %
    rigid = _linear_mounted_response(
        mounted(QuarterCar(), MOUNT.model_copy(update={"stiffness_n_per_m": 1e12})), road,
        speed, 1200.0,
    )  # fmt: skip
    assert a_w > 1.02 * rigid[0]  # the mount is visible in the response


def test_a_stiff_mount_is_the_rigid_car():
    preset = vehicle_rsa_v1()
    car = VEHICLES["passenger_v1"].model_copy(update={"top_mount": None})  # rigid
    stiff = mounted(car, TopMount(stiffness_n_per_m=1e9, node_mass_kg=9.0))
    road = IsoRoad(road_class="C")
    profiles = [road.profile(20.0 * 11, np.random.default_rng([3, s])) for s in range(2)]
    results = []
    for vehicle in (car, stiff):
        sim = QuarterCarSimulator(
            preset.absorber, vehicle=vehicle, installation=preset.installation,
            battery=preset.battery,
        )  # fmt: skip
        sim.reset(profiles, 20.0)
        sums, _ = sim.run(10.0, preset.nominal_load_resistance_ohm)
        results.append(ride_metrics_from_sums(sums)["weighted_rms_accel"])
    np.testing.assert_allclose(results[1], results[0], rtol=2e-4)


def test_the_ledger_closes_with_the_mount_on_a_rough_road():
    preset = vehicle_rsa_v1()
    car = mounted(VEHICLES["passenger_v1"])
    sim = QuarterCarSimulator(preset.absorber, vehicle=car, installation=preset.installation,
                              battery=preset.battery)  # fmt: skip
    sim.reset(IsoRoad(road_class="D").profile(20.0 * 11, np.random.default_rng(2)), 20.0)
    sums, _ = sim.run(10.0, preset.nominal_load_resistance_ohm)
    metrics = energy_metrics_from_sums(sums)
    assert metrics["energy_balance_error"][0] < 2e-5
    assert metrics["mean_mount_loss_w"][0] > 0.1


def test_the_node_mass_is_part_of_the_sprung_mass():
    with pytest.raises(ValidationError, match="node_mass_kg"):
        QuarterCar(top_mount=TopMount(stiffness_n_per_m=1e6, node_mass_kg=300.0))


def test_stored_energy_counts_the_node_and_the_mount(rng):
    """The kernel's stored energy against kinetic and potential energy built here: body and
    node each with its own mass and speed, the preloaded mount's ½ k e² (its preload's
    -m_n g e cancelling the node's extra height), on a level road inside the stops."""
    from regen_suspension.engine.dynamics import mechanical_energy

    preset = vehicle_rsa_v1()
    car = VEHICLES["passenger_v1"]
    kind, params = preset.absorber.kernel_parameters()
    veh = car_kernel_parameters(car, preset.installation)
    mount, g = car.top_mount, car.gravity_m_s2
    m_n, m_s, m_u = mount.node_mass_kg, car.sprung_mass_kg, car.unsprung_mass_kg
    mr = preset.installation.motion_ratio
    for _ in range(200):
        y = np.zeros(L.N_STATE)
        y[L.ZU], y[L.VU] = rng.uniform(-0.01, 0.01), rng.uniform(-2, 2)
        y[L.ZS], y[L.VS] = y[L.ZU] + rng.uniform(-0.05, 0.05), rng.uniform(-1, 1)
        y[L.ZN], y[L.VN] = y[L.ZS] + rng.uniform(-2e-3, 2e-3), y[L.VS] + rng.uniform(-1, 1)
        s, e = y[L.ZS] - y[L.ZU], y[L.ZN] - y[L.ZS]
        rate = y[L.VN] - y[L.VU]
        port = preset.absorber.evaluate(mr * (y[L.ZN] - y[L.ZU]), mr * rate, 0.0, 1.0)
        compression = car.static_tire_compression_m - y[L.ZU]
        expected = (
            0.5 * (m_s - m_n) * y[L.VS] ** 2 + 0.5 * m_n * y[L.VN] ** 2
            + 0.5 * m_u * y[L.VU] ** 2
            + (m_s - m_n) * g * y[L.ZS] + m_n * g * y[L.ZN] + m_u * g * y[L.ZU]
            - m_s * g * s + 0.5 * car.spring_stiffness_n_per_m * s * s
            + 0.5 * mount.stiffness_n_per_m * e * e - m_n * g * e
            + 0.5 * car.tire_stiffness_n_per_m * compression**2
            + float(port.kinetic_energy_j)
        )  # fmt: skip
        assert mechanical_energy(y, veh, kind, params, 0.0) == pytest.approx(expected, abs=1e-9)


LEDGER_TOLERANCE = 1e-4


def _mounted(stiffness_n_per_m: float, damping_n_s_per_m: float, **mount) -> QuarterCar:
    car = passenger_v1().model_dump()
    car["top_mount"].update(
        stiffness_n_per_m=stiffness_n_per_m, damping_n_s_per_m=damping_n_s_per_m, **mount
    )
    return QuarterCar(**car)


KNOWN_MOUNT_LIMIT = (
    "known limit (review8 finding 2): RK4 at ω h <= 0.25 lets a stiff, undamped mount's node "
    "mode err (docs/physics.md §5.2)"
)


@pytest.mark.xfail(strict=True, reason=KNOWN_MOUNT_LIMIT)
def test_a_stiff_lightly_damped_mount_closes_the_ledger_on_rough_roads():
    """A top mount of 1e8 N/m without damping (accepted; the rigid-mount limit of the
    sensitivity study) on class H at 20 m/s, open circuit, 16 cars for 1 s: worst ledger
    error 2.88e-4, 7 of 16 cars above 1e-4 (class G: 2.4e-4; 3e7 N/m on G: 2.4e-4; 1e7 N/m:
    1.06e-4; 100 N s/m of damping: 1.8e-4). It is the integration, not the new losses (2.9e-4
    with a 0.25 ms step, 1.9e-5 with 0.1 ms; 5.5e-4 with lossless gears): the sub-step rule
    (RK4 at ω h <= 0.25) lets the undamped node mode's energy error accumulate. The preset's
    2 MN/m with loss factor 0.15 stays below 2.3e-5."""
    preset = vehicle_rsa_v1()
    sim = QuarterCarSimulator(preset.absorber, installation=preset.installation,
                              vehicle=_mounted(1e8, 0.0), battery=preset.battery)  # fmt: skip
    road = IsoRoad(road_class="H")
    sim.reset([road.profile(25.0, np.random.default_rng([7, k])) for k in range(16)], 20.0)
    for _ in range(100):
        sim.step(np.full(16, np.inf))
    worst = float(np.max(energy_metrics_from_sums(sim.sums())["energy_balance_error"]))
    assert worst <= LEDGER_TOLERANCE, worst


@pytest.mark.parametrize(
    ("mount", "inertance"),
    [({"stiffness_n_per_m": 1e12}, True), ({"node_mass_kg": 1e-6}, False)],
    ids=["stiff-mount", "light-node"],
)
def test_a_too_stiff_mount_is_refused_naming_the_mount(mount, inertance):
    """A mount of 1e12 N/m under the v1 RSA (stiffest mode 3.2e5 1/s), or a node of 1 mg under
    a linear damper (no inertance to load the node: 1.4e6 1/s), was refused at 1 ms naming
    'end_stops (solid_stiffness_n_per_m, ...)': the mount was not among the causes the check
    tried (simulator._check_stiffness). (Under the RSA a 1 mg node is not stiff: the
    absorber's inertance moves with it.)"""
    preset = vehicle_rsa_v1()
    car = _mounted(**{"stiffness_n_per_m": 2e6, "damping_n_s_per_m": 670.0, **mount})
    if inertance:
        args = {"installation": preset.installation, "battery": preset.battery}
        absorber = preset.absorber
    else:
        args, absorber = {}, LinearDamper(coefficient_n_s_per_m=1200.0)
    with pytest.raises(ValueError, match="top_mount"):
        QuarterCarSimulator(absorber, vehicle=car, **args)
