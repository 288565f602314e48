"""The integrator against DOP853: the exponential armature update through end-stop hits, and RK4
(ETDRK4) converging at its order with inductance."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import rhs_batch
from regen_suspension.models.quarter_car import QuarterCar
from regen_suspension.models.road import BumpRoad, IsoRoad, road_sample
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

PRESET = vehicle_scale_rsa()


def _inductive(absorber, inductance_h=2.5e-4, **generator):
    machine = absorber.generator.model_copy(update={"inductance_h": inductance_h, **generator})
    return absorber.model_copy(update={"generator": machine})


def _dop853(sim, command, t_end, t_eval=None):
    """Car 0 of ``sim`` by scipy's DOP853 on the compiled right-hand side (tight tolerances,
    dense output), from the simulator's initial state, with the armature's decay -λ i and
    the magnetic power L i di/dt (not harvested) rebuilt, and one more state: the load's
    energy ∫ i² R_L dt (what reaches the load, by another route)."""
    veh, kind, params = sim.veh[:1], sim.kind, sim.absorber_params
    road, spacing, speed = sim.road[0], sim.spacing, sim.speed[0]
    inductance = sim.absorber.generator.inductance_h
    inductive = inductance > 0
    cmd = np.array([command])

    def rhs(t, y):
        z, slope = road_sample(road, spacing, sim.distance0[0] + speed * t)
        dy, aux, _ = rhs_batch(y[None, : L.N_STATE], veh, kind, params, cmd, np.array([z]),
                               np.array([speed * slope]))  # fmt: skip
        dy = dy[0]
        if inductive:
            dy[L.CURRENT] -= aux[0, L.X_DECAY] * y[L.CURRENT]
            dy[L.E_HARVESTED] -= inductance * y[L.CURRENT] * dy[L.CURRENT]
        return np.append(dy, aux[0, L.X_CURRENT] ** 2 * command)

    y0 = np.append(sim.y[0], 0.0)
    return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-11, atol=1e-13,
                     max_step=2e-4, dense_output=True, t_eval=t_eval)  # fmt: skip


def test_exponential_armature_update_through_end_stop_hits_matches_dop853():
    """With L = 0.25 mH the bump of the DOP853 test drives the car into its stops, where the
    kernel sub-steps (sizes re-chosen within each physics step): the states and every
    energy flow against DOP853 on the same right-hand side (without the threshold and the
    ratings, whose switches DOP853 would have to resolve)."""
    absorber = _inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(), installation=PRESET.installation)
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = _dop853(sim, load, t_end)
    sums, _ = sim.run(t_end, load)
    assert sums.substeps_added[0] > 50
    end = reference.y[: L.N_STATE, -1]
    scale = np.max(np.abs(reference.y[: L.N_STATE]), axis=1)
    deviation = np.abs(sim.y[0] - end) / np.maximum(scale, 1e-12)
    states = [L.ZS, L.ZU, L.VS, L.VU, L.CURRENT]
    assert np.max(deviation[states]) <= 1.5e-5  # achieved 5.1e-6 (the current: 1.4e-6)
    assert np.max(deviation[L.E_ROAD :]) <= 1.1e-3  # achieved 3.6e-4 (the stops' damping)


def test_rk4_converges_at_its_order_with_inductance():
    """RK4 with its exponential armature update (ETDRK4) against DOP853 on class C with
    L = 0.25 mH: halving the step from 0.5 ms divides the error in the states and in the
    current by about 2^4 (at least 2^3.2). (Euler and Heun, which the helper's first version
    also checked, are no longer offered.)"""
    absorber = _inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = IsoRoad(road_class="C").profile(20.0 * 2, np.random.default_rng(3))
    load, t_end = 0.3, 0.5
    reference = None
    errors = []
    for step in (5e-4, 2.5e-4):
        config = SimulationConfig(physics_step_s=step)
        sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(),
                                  installation=PRESET.installation, config=config)  # fmt: skip
        sim.reset(road, 20.0)
        if reference is None:
            reference = _dop853(sim, load, t_end)
        sim.run(t_end, load)
        end = reference.y[: L.N_STATE, -1]
        scale = np.max(np.abs(reference.y[: L.N_STATE]), axis=1)
        deviation = np.abs(sim.y[0] - end) / np.maximum(scale, 1e-12)
        errors.append([np.max(deviation[[L.ZS, L.ZU, L.VS, L.VU]]), deviation[L.CURRENT]])
    observed = np.log2(np.divide(*errors))  # achieved at d1cb6bd: 3.8 (states), 3.5 (current)
    assert np.all(observed >= 0.8 * 4), observed
