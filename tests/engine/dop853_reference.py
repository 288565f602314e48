"""What the kernel's tests against DOP853 share: the reference run of one car on the compiled
right-hand side, and an absorber with an inductive armature."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from regen_suspension.engine import layout as L
from regen_suspension.engine.dynamics import rhs_batch
from regen_suspension.models.road import road_sample


def inductive(absorber, inductance_h=2.5e-4, **generator):
    machine = absorber.generator.model_copy(update={"inductance_h": inductance_h, **generator})
    return absorber.model_copy(update={"generator": machine})


def dop853(sim, command, t_end, t_eval=None):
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
