"""When the kernel sub-steps: the port's incremental damping that sizes the sub-steps, the count
added, a kink the step start foresees, every branch of a force law in the redo signature, and a
lift-off the start does not foresee, redone in fine sub-steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.chunk import N_ROWS, R_AUX, R_Y
from regen_suspension.engine.dynamics import port_batch
from regen_suspension.engine.step_size import DAMPING_STEP, KINK_SUBSTEPS, _branches, _substeps
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.quarter_car import (
    V_BUMP,
    V_CT,
    V_DELTA0,
    V_KT,
    V_REBOUND,
    QuarterCar,
    car_kernel_parameters,
)
from regen_suspension.models.road import BumpRoad, IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig


def test_a_lift_off_the_step_start_does_not_foresee_is_sub_stepped():
    """Found with the above: the wheel lifting off within a step whose start extrapolated
    contact to its end (class H, 10 m/s, at 0.0619 s) was integrated across the tyre's kink
    in one step. Now a step that ends on another branch of a force law (tyre, stops, the
    hydraulic damper's reversal) is redone in fine sub-steps. The wheel's velocity 70 ms in,
    against a 10 us run: 1.1e-7 m/s (5.4e-5 without the redo)."""
    rsa = vehicle_scale_rsa()
    road = IsoRoad(road_class="H").profile(30.0, np.random.default_rng([8, 21]))
    loads = np.where(np.random.default_rng(8).random((7, 64))[:, 21] < 0.5, 0.0, np.inf)
    wheel_speed = []
    for step in (1e-3, 1e-5):
        sim = QuarterCarSimulator(
            rsa.absorber, installation=rsa.installation,
            config=SimulationConfig(physics_step_s=step),
        )  # fmt: skip
        sim.reset(road, 10.0)
        for load in loads:
            sim.step(load)
        wheel_speed.append(sim.car_state(0)["wheel_velocity_m_s"])
    assert abs(wheel_speed[0] - wheel_speed[1]) <= 2e-6, wheel_speed


PRESET = vehicle_scale_rsa()


def _worst(kernel, reference):
    scale = np.maximum(np.abs(reference), np.max(np.abs(reference)) * 1e-9)
    return np.max(np.abs(kernel - reference) / scale)


def test_port_damping_is_the_force_slope_at_rest(rng):
    """The port's largest incremental damping, which sizes the sub-steps, is the slope of
    the absorber model's force in the stroke rate at x' = 0 (no threshold or ratings:
    ((r g k)² (1 + mesh loss) / (R_a + R_L) + F_c / v_s + c_f), by a central difference."""
    gen = PRESET.absorber.generator.model_copy(
        update={"threshold_voltage_v": 0.0, "rated_current_a": None, "rated_power_w": None}
    )
    absorber = PRESET.absorber.model_copy(update={"generator": gen})
    kind, params = absorber.kernel_parameters()
    mech = absorber.mechanism
    n = 500
    x = rng.uniform(0.97 * mech.stroke_min_m, 0.97 * mech.stroke_max_m, n)
    loads = np.concatenate([[0.0, np.inf], 10 ** rng.uniform(-3, 3, n - 2)])
    out = port_batch(kind, params, loads, x, np.zeros(n), np.zeros(n))
    dv = 1e-6  # m/s; the difference's error is (dv/v_s)²/3 = 3.3e-9 of F_c tanh(x'/v_s)'s
    force = [absorber.evaluate(x, np.full(n, v), np.zeros(n), loads).non_inertial_force_n
             for v in (dv, -dv)]  # fmt: skip
    slope = -(force[0] - force[1]) / (2 * dv)
    assert _worst(out[:, 11], slope) <= 1e-8  # achieved 3.3e-9


def test_substeps_added_counts_the_sub_steps_beyond_one():
    """A still car with a linear damper whose damping rate c (1/m_s + 1/m_u) = 1750 1/s
    needs ceil(1750 h / DAMPING_STEP) = 4 sub-steps of every 1 ms step (docs/physics.md
    §9): 3 added per physics step."""
    car = QuarterCar()
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    damping = 1750.0 * m_s * m_u / (m_s + m_u)
    assert math.ceil(1750.0 * 1e-3 / DAMPING_STEP) == 4
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=damping), vehicle=car)
    sim.reset(BumpRoad(position_m=100.0).profile(10.0), 5.0)
    sums, _ = sim.run(0.5, damping)
    assert sums.substeps_added[0] == 3 * 500


def _slot(y, aux=None):
    """A chunk's work array (chunk.R_*) of one car with state y and stage-0 outputs."""
    w = np.zeros((N_ROWS, 1))
    w[R_Y : R_Y + L.N_STATE, 0] = y
    if aux is not None:
        w[R_AUX : R_AUX + L.N_AUX_ALL, 0] = aux
    return w


@pytest.mark.parametrize("event", ["landing", "bump stop", "hydraulic reversal"])
def test_the_step_start_foresees_a_kink_and_sub_steps_it(event):
    """Mutation: the kink prediction disabled (`_substeps` returns the rate count). The redo of
    an unforeseen kink then gives the same states, at the cost of a wasted step each time,
    so only the decision itself shows it: a kink the start's extrapolation reaches within the
    step gets KINK_SUBSTEPS, the same state a step farther from it one."""
    veh = car_kernel_parameters(QuarterCar(), PRESET.installation)
    h = 1e-3
    outcomes = []
    for near in (True, False):
        y, aux = np.zeros(L.N_STATE), np.zeros(L.N_AUX_ALL)  # no inertance, no damping
        kinked, z_road, zd_road = False, 0.0, 0.0
        if event == "landing":  # wheel in the air, falling onto the road at 2 m/s
            gap = 1e-3 if near else 1e-2
            y[L.ZU] = veh[V_DELTA0] + gap
            y[L.VU] = -2.0
        elif event == "bump stop":  # deflection 1 mm (or 10 mm) from the stop, closing at 2 m/s
            s = -veh[V_BUMP] + (1e-3 if near else 1e-2)
            aux[L.X_S], aux[L.X_SD] = s, -2.0
        else:  # the hydraulic damper's stroke about to reverse
            kinked = True
            aux[L.X_SD], aux[L.X_AS] = 0.05, -100.0 if near else -1.0
        outcomes.append(
            _substeps(veh[None], 0, kinked, _slot(y, aux), 0, R_AUX, z_road, zd_road, h, 0.0)
        )
    assert outcomes[0] >= KINK_SUBSTEPS and outcomes[1] < KINK_SUBSTEPS, outcomes


def test_every_branch_of_a_force_law_shows_in_the_redo_signature():
    """Mutation: a branch left out of `_branches` (e.g. the bump stop). A (sub-)step is redone
    when its end's signature differs from its start's, so each piecewise law must change it:
    the tyre pressing or not (also when compressed but pulled to zero force by its damping),
    either stop engaged or not, and the kinked absorber's stroke direction."""
    car = QuarterCar(tire_damping_n_s_per_m=150.0)
    veh = car_kernel_parameters(car, PRESET.installation)
    y = np.zeros(L.N_STATE)  # static equilibrium: the tyre presses, no stop, at rest
    base = _branches(veh[None], 0, False, _slot(y), 0, 0.0, 0.0)
    variants = {}
    airborne = y.copy()
    airborne[L.ZU] = veh[V_DELTA0] + 1e-3
    variants["tyre airborne"] = _branches(veh[None], 0, False, _slot(airborne), 0, 0.0, 0.0)
    clipped = y.copy()  # compressed 1 mm, but leaving the road fast enough to pull F to 0
    clipped[L.ZU] = veh[V_DELTA0] - 1e-3
    clipped[L.VU] = 2.0 * veh[V_KT] * 1e-3 / veh[V_CT]
    variants["tyre force clipped"] = _branches(veh[None], 0, False, _slot(clipped), 0, 0.0, 0.0)
    bump = y.copy()
    bump[L.ZS] = -veh[V_BUMP] - 1e-4
    variants["bump stop"] = _branches(veh[None], 0, False, _slot(bump), 0, 0.0, 0.0)
    rebound = y.copy()
    rebound[L.ZS] = veh[V_REBOUND] + 1e-4
    variants["rebound stop"] = _branches(veh[None], 0, False, _slot(rebound), 0, 0.0, 0.0)
    extending = y.copy()
    extending[L.VS] = 0.01
    variants["kinked stroke extending"] = _branches(
        veh[None], 0, True, _slot(extending), 0, 0.0, 0.0
    )
    assert (
        _branches(veh[None], 0, False, _slot(extending), 0, 0.0, 0.0) == base
    )  # no kink: direction irrelevant
    for name, signature in variants.items():
        assert signature != base, name
