"""The converter between machine and battery (docs/physics.md §9): resistor emulation with a
minimum input voltage, standby/conduction/switching losses, the battery's charge limit and
the brake path that keeps the commanded damping; the ledger with every new loss."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.designs.presets import (
    BUS_VOLTAGE_V,
    CONTROLLED_SPEED_RAD_S,
    vehicle_rsa_v1,
    vehicle_scale_rsa,
)
from regen_suspension.engine import layout as L
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.absorber import RegenerativeAbsorber
from regen_suspension.models.battery import Battery
from regen_suspension.models.converter import Converter
from regen_suspension.models.generator import ResistiveGenerator
from regen_suspension.models.machine import SIEMENS_1FT7044
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator

CONVERTER = Converter(
    bus_voltage_v=48.0,
    minimum_input_voltage_v=2.0,
    standby_power_w=5.0,
    conduction_resistance_ohm=0.01,
    switching_loss_v=0.15,
    charge_current_limit_a=10.0,
)
BATTERY = Battery(nominal_voltage_v=48.0, capacity_ah=10.0, converter_efficiency=1.0)


def machine(converter: Converter | None = CONVERTER, **update) -> ResistiveGenerator:
    """The legacy vehicle preset's machine (k 0.06, R_a 0.12, V_d 0.7) behind a converter."""
    fields = {
        **vehicle_scale_rsa().absorber.generator.model_dump(),
        "rated_power_w": None,
        "converter": None if converter is None else converter.model_dump(),
        **update,
    }
    return ResistiveGenerator(**fields)


def absorber_with(generator: ResistiveGenerator) -> RegenerativeAbsorber:
    return vehicle_scale_rsa().absorber.model_copy(update={"generator": generator})


def test_hand_calculation_at_three_operating_points():
    """ω = 500 rad/s into 0.3 ohm: e = 30 V, i = (30 - 0.7 - 2)/0.42 = 65 A, load power
    30*65 - 0.12*65² - 0.7*65 = 1397.5 W (v = 21.5 V = 0.3*65 + 2), loss 5 + 0.01*65² +
    0.15*65 = 57 W, battery min(1340.5, 48*10) = 480 W, brake 860.5 W. ω = 100: i = 3.3/0.42,
    battery 27.438776 W, no brake. ω = 40: e = 2.4 V < 2.7 V: no current, the battery pays
    the standby 5 W."""
    out = machine().evaluate(np.array([500.0, 100.0, 40.0]), 0.3)
    i_mid = 3.3 / 0.42
    np.testing.assert_allclose(out.current_a, [65.0, i_mid, 0.0], rtol=1e-13)
    np.testing.assert_allclose(out.torque_nm, [3.9, 0.06 * i_mid, 0.0], rtol=1e-13)
    np.testing.assert_allclose(out.terminal_voltage_v[:2], [21.5, 0.3 * i_mid + 2.0], rtol=1e-13)
    np.testing.assert_allclose(out.threshold_loss_w, [45.5, 0.7 * i_mid, 0.0], rtol=1e-13)
    loss_mid = 5.0 + 0.01 * i_mid**2 + 0.15 * i_mid
    np.testing.assert_allclose(out.converter_loss_w, [57.0, loss_mid, 5.0], rtol=1e-13)
    np.testing.assert_allclose(out.brake_loss_w, [860.5, 0.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(out.harvested_power_w, [480.0, 27.438776, -5.0], rtol=1e-7)


def test_minimum_input_voltage_starts_the_current_continuously():
    """No current up to |e| = V_d + V_min, then linear in the excess: the converter's
    threshold is not a loss (the threshold loss stays V_d |i|)."""
    onset = (0.7 + 2.0) / 0.06  # rad/s
    w = onset * np.array([-1.5, -1.0, 0.999, 1.0, 1.001, 1.5])
    out = machine().evaluate(w, 1.0)
    expected = np.sign(w) * np.maximum(0.06 * np.abs(w) - 2.7, 0.0) / 1.12
    np.testing.assert_allclose(out.current_a, expected, rtol=1e-12, atol=1e-15)
    assert out.current_a[2] == 0.0 and out.current_a[4] > 0.0
    no_converter = machine(None, threshold_voltage_v=2.7).evaluate(w, 1.0)
    np.testing.assert_allclose(out.current_a, no_converter.current_a, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out.threshold_loss_w, 0.7 * np.abs(out.current_a), rtol=1e-14)


def test_generator_ledger_closes_with_the_converter_losses(rng):
    w = rng.uniform(-900.0, 900.0, 2000)
    loads = 10 ** rng.uniform(-3, 2, 2000)
    out = machine().evaluate(w, loads)
    residual = (
        out.torque_nm * w
        - out.harvested_power_w
        - out.copper_loss_w
        - out.threshold_loss_w
        - out.converter_loss_w
        - out.brake_loss_w
    )
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    assert (out.brake_loss_w > 0).mean() > 0.05  # the charge limit binds on part of them
    assert np.all(out.brake_loss_w >= 0.0) and np.all(out.harvested_power_w <= 480.0 + 1e-9)


def test_power_rating_is_the_brake_paths_job():
    with pytest.raises(ValidationError, match="rated_power_w"):
        machine(rated_power_w=2000.0)


def _run(absorber, battery, road_class="D", seconds=4.0, load=0.3, seed=5):
    preset = vehicle_scale_rsa()
    sim = QuarterCarSimulator(absorber, installation=preset.installation, battery=battery)
    road = IsoRoad(road_class=road_class).profile(25.0 * (seconds + 1), np.random.default_rng(seed))
    sim.reset(road, 25.0)
    sums, traces = sim.run(seconds, load, record=True)
    return sim, sums, traces


def test_brake_keeps_the_damping_and_the_ledger_closes():
    """The same road with and without the battery's charge limit: the car moves bit for bit
    the same (the limit acts on the power's destination, not on the current), the limited one
    brakes what the other stores, and both ledgers close with every new loss booked."""
    _, sums_l, traces_l = _run(absorber_with(machine()), BATTERY)
    free_converter = CONVERTER.model_copy(update={"charge_current_limit_a": None})
    _, sums_f, traces_f = _run(absorber_with(machine(free_converter)), BATTERY)
    for name in ("body_m", "wheel_m", "tire_force_n"):
        np.testing.assert_array_equal(traces_l[name], traces_f[name])
    e_l, e_f = sums_l.energies_j, sums_f.energies_j
    assert e_f["brake"][0] == 0.0
    assert e_l["brake"][0] > 0.05 * e_f["harvested"][0]  # the limit binds on class D
    np.testing.assert_allclose(
        e_l["harvested"] + e_l["brake"], e_f["harvested"], rtol=1e-12
    )  # brake = what the unlimited battery took above the limit
    np.testing.assert_array_equal(e_l["converter"], e_f["converter"])
    assert e_l["converter"][0] > 5.0 * 4.0  # standby for 4 s plus conduction and switching
    for sums in (sums_l, sums_f):
        metrics = energy_metrics_from_sums(sums)
        assert metrics["energy_balance_error"][0] < 2e-5
    metrics = energy_metrics_from_sums(sums_l)
    assert metrics["mean_brake_loss_w"][0] == pytest.approx(e_l["brake"][0] / 4.0)
    assert metrics["mean_converter_loss_w"][0] == pytest.approx(e_l["converter"][0] / 4.0)
    # the battery stores the net harvest (its efficiency is the converter's, already booked)
    np.testing.assert_allclose(sums_l.battery_energy_j, e_l["harvested"], rtol=1e-12)


def test_open_circuit_drains_the_standby_power():
    """On class A the EMF stays under the bus's 48/√2 V (the diodes never conduct): an open
    circuit harvests nothing and the battery pays the standby; on class B at 25 m/s the EMF
    exceeds it at times and the diodes charge the battery against the command."""
    _, sums, _ = _run(absorber_with(machine()), BATTERY, road_class="A", load=np.inf)
    e = sums.energies_j
    assert e["harvested"][0] == pytest.approx(-5.0 * 4.0, rel=1e-9)
    assert e["converter"][0] == pytest.approx(5.0 * 4.0, rel=1e-9)
    _, sums, _ = _run(absorber_with(machine()), BATTERY, road_class="B", load=np.inf)
    assert sums.energies_j["harvested"][0] > -5.0 * 4.0 + 1.0


def test_the_converter_losses_leave_the_motion_unchanged():
    """Losses come out of the power the converter takes in: doubling them moves nothing."""
    doubled = CONVERTER.model_copy(
        update={"standby_power_w": 10.0, "conduction_resistance_ohm": 0.02,
                "switching_loss_v": 0.3}
    )  # fmt: skip
    _, sums_a, traces_a = _run(absorber_with(machine()), BATTERY)
    _, sums_b, traces_b = _run(absorber_with(machine(doubled)), BATTERY)
    np.testing.assert_array_equal(traces_a["body_m"], traces_b["body_m"])
    assert sums_b.energies_j["converter"][0] > 1.9 * sums_a.energies_j["converter"][0]


@pytest.mark.parametrize(
    ("battery", "match"),
    [
        (Battery(nominal_voltage_v=48.0), "converter_efficiency"),
        (Battery(nominal_voltage_v=12.0, converter_efficiency=1.0), "bus_voltage_v"),
    ],
)
def test_battery_must_sit_on_the_converters_bus(battery, match):
    with pytest.raises(ValueError, match=match):
        QuarterCarSimulator(absorber_with(machine()), battery=battery)


def test_kernel_books_the_converter_columns():
    """The compiled right-hand side's converter and brake columns against the model."""
    from regen_suspension.engine.dynamics import rhs_batch
    from regen_suspension.models.quarter_car import QuarterCar, car_kernel_parameters

    absorber = absorber_with(machine())
    preset = vehicle_scale_rsa()
    kind, params = absorber.kernel_parameters()
    rng = np.random.default_rng(3)
    n = 3000
    y = np.zeros((n, L.N_STATE))
    y[:, L.ZS] = rng.uniform(-0.05, 0.05, n)
    y[:, L.VS] = rng.uniform(-2.5, 2.5, n)
    load = 10 ** rng.uniform(-2, 2, n)
    veh = np.tile(car_kernel_parameters(QuarterCar(), preset.installation), (n, 1))
    dy, aux, status = rhs_batch(y, veh, kind, params, load, np.zeros(n), np.zeros(n))
    assert not status.any()
    mr = preset.installation.motion_ratio
    port = absorber.evaluate(mr * y[:, L.ZS], mr * y[:, L.VS], np.zeros(n), load)
    gen = port.generator
    for column, reference in (
        (L.E_HARVESTED, gen.harvested_power_w),
        (L.E_CONVERTER, gen.converter_loss_w),
        (L.E_BRAKE, gen.brake_loss_w),
    ):
        np.testing.assert_allclose(dy[:, column], reference, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(aux[:, L.X_PHARV], gen.harvested_power_w, rtol=1e-12, atol=1e-9)
    assert (gen.brake_loss_w > 0).mean() > 0.05 and (gen.current_a == 0).mean() > 0.01


def test_above_the_bus_the_bridges_diodes_conduct_whatever_the_command():
    """The v1 machine at 1.3 x its controlled speed, open circuit commanded: the dc-equivalent
    EMF e = k ω exceeds the bus's 48/√2 V, so the diodes conduct (e - 48/√2)/|Z|, |Z| =
    sqrt(R_a² + (p L ω)²) (p = 3, L = 0.107 mH: the reactance dominates); below it the open
    circuit holds; the current limit does not apply to the diodes."""
    from regen_suspension.designs.presets import CONTROLLED_SPEED_RAD_S, vehicle_rsa_v1

    gen = vehicle_rsa_v1().absorber.generator
    k, r_a = gen.emf_constant_v_s_per_rad, gen.armature_resistance_ohm
    omega = 1.3 * CONTROLLED_SPEED_RAD_S
    reactance = 3 * gen.synchronous_inductance_h * omega
    expected = (k * omega - 48 / np.sqrt(2)) / np.hypot(r_a, reactance)
    out = gen.evaluate(np.array([omega, -omega, 0.8 * CONTROLLED_SPEED_RAD_S]), np.inf)
    np.testing.assert_allclose(out.current_a, [expected, -expected, 0.0], rtol=1e-12)
    assert 30.0 < expected < 45.0 and reactance > 5 * r_a
    # the reactance limits the current; the power e i less the copper's reaches the converter
    load_power = out.harvested_power_w[0] + out.converter_loss_w[0] + out.brake_loss_w[0]
    assert load_power == pytest.approx(k * omega * expected - r_a * expected**2, rel=1e-12)
    # a commanded current above the floor is kept (the floor only bounds it from below)
    heavy = gen.evaluate(np.array([omega]), 0.0)
    assert abs(float(heavy.current_a[0])) == pytest.approx(gen.rated_current_a)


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
