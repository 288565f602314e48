"""The integrator against DOP853: the exponential armature update through end-stop hits, and RK4
(ETDRK4) converging at its order with inductance."""

from __future__ import annotations

import numpy as np
from dop853_reference import dop853, inductive

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.models.quarter_car import QuarterCar
from regen_suspension.models.road import BumpRoad, IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

PRESET = vehicle_scale_rsa()


def test_exponential_armature_update_through_end_stop_hits_matches_dop853():
    """With L = 0.25 mH the bump of the DOP853 test drives the car into its stops, where the
    kernel sub-steps (sizes re-chosen within each physics step): the states and every
    energy flow against DOP853 on the same right-hand side (without the threshold and the
    ratings, whose switches DOP853 would have to resolve)."""
    absorber = inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
                          rated_power_w=None)  # fmt: skip
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    sim = QuarterCarSimulator(absorber, vehicle=QuarterCar(), installation=PRESET.installation)
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = dop853(sim, load, t_end)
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
    absorber = inductive(PRESET.absorber, threshold_voltage_v=0.0, rated_current_a=None,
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
            reference = dop853(sim, load, t_end)
        sim.run(t_end, load)
        end = reference.y[: L.N_STATE, -1]
        scale = np.max(np.abs(reference.y[: L.N_STATE]), axis=1)
        deviation = np.abs(sim.y[0] - end) / np.maximum(scale, 1e-12)
        errors.append([np.max(deviation[[L.ZS, L.ZU, L.VS, L.VU]]), deviation[L.CURRENT]])
    observed = np.log2(np.divide(*errors))  # achieved at d1cb6bd: 3.8 (states), 3.5 (current)
    assert np.all(observed >= 0.8 * 4), observed
