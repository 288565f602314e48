"""Review of issue 8 (v1 RSA: converter, transmitted-torque gear losses, PMSM, top mount): the
defects found, with what was measured. Four are fixed (a self-locking gear refused, the mount
named when it is too stiff, the bridge's diodes above the bus, an empty battery); one is a
known limit of the integrator, a strict expected failure."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from regen_suspension.designs.presets import (
    BATTERY_48V,
    BUS_VOLTAGE_V,
    CONTROLLED_SPEED_RAD_S,
    passenger_v1,
    vehicle_rsa_v1,
)
from regen_suspension.engine.dynamics import port_batch
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.machine import SIEMENS_1FT7044
from regen_suspension.models.quarter_car import V_X0, QuarterCar, car_kernel_parameters
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, StrokeLimitError

LEDGER_TOLERANCE = 1e-4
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


def _mounted(stiffness_n_per_m: float, damping_n_s_per_m: float, **mount) -> QuarterCar:
    car = passenger_v1().model_dump()
    car["top_mount"].update(
        stiffness_n_per_m=stiffness_n_per_m, damping_n_s_per_m=damping_n_s_per_m, **mount
    )
    return QuarterCar(**car)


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


def test_above_the_controlled_speed_the_bridge_cannot_present_an_open_circuit():
    """v1's machine is rewound so that its line-to-line EMF peak reaches 90 % of the 48 V bus
    at 3600 rpm (docs/physics.md §3.4: 'the bridge controls the current while the EMF peak
    stays below the bus'). Above 4000 rpm the peak exceeds the bus and the bridge's body
    diodes rectify whatever the converter commands: no open circuit, no large R_L. The
    model has no such limit: at 1.3 x 3600 rpm and R_L = inf the current is 0. It matters
    where a policy commands soft damping on rough roads: class E at 20 m/s, open circuit,
    8 roads x 20 s: 2.9 % of the time above 3600 rpm (at 3.5 ohm 2.6 %, at the nominal
    0.035 ohm 0.8 %; class D open 0.11 %), up to 7641 rpm."""
    generator = vehicle_rsa_v1().absorber.generator
    machine = SIEMENS_1FT7044.rewound_for_bus(BUS_VOLTAGE_V, CONTROLLED_SPEED_RAD_S)
    speed = 1.3 * CONTROLLED_SPEED_RAD_S
    assert machine.controlled_speed_rad_s(BUS_VOLTAGE_V) < speed  # the EMF exceeds the bus
    out = generator.evaluate(np.array([speed]), np.array([np.inf]))
    assert abs(float(out.current_a[0])) > 0.0


def test_the_standby_cannot_drain_the_battery_below_empty():
    """Behind v1's converter the harvest is negative whenever the standby (3 W) exceeds what
    comes in (open circuit: -3 W for ever). Battery.charge books it with no floor: from an
    empty 48 V pack, -100 J leaves a state of charge of -5.6e-5 (the field itself must be in
    [0, 1]), and the energy 'stored' is -100 J that the pack does not have."""
    soc, stored, _ = BATTERY_48V.charge(0.0, -100.0)
    assert float(soc) >= 0.0, (float(soc), float(stored))
