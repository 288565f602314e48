"""The compiled batch engine: the per-car layout, the right-hand side, the integrator and the
chunked driver (numba, float64, SI units).

Outside the engine, code imports this package's names and the two declared layouts,
:mod:`.layout` (the columns of the state, sensors, statistics and traces) and :mod:`.state`
(the pack of a batch's arrays); the modules behind them are the engine's own (an
import-linter contract holds it).
"""

from ._jit import JIT, borrowed
from .dynamics import N_PORT, P_DAMPING, P_INERTANCE, port_batch
from .integrator import (
    advance_chunks,
    advance_for,
    energies,
    precompile_physics_step,
    precompile_substep_path,
    work_arrays,
)
from .interval import OFF_ROAD, ROAD_LIMIT_TOLERANCE, interval_one_car, runs_off_road
from .packing import IncompatibleStateError, Pack, PackLayout, Slot, view1, view2, view3
from .stages import RK_METHODS
from .step_size import (
    CONTACT_OSCILLATION_STEP,
    DAMPING_STEP,
    MAX_SUBSTEPS,
    OSCILLATION_STEP,
    stiffest_rate,
    substeps_for,
)

__all__ = [
    "CONTACT_OSCILLATION_STEP",
    "DAMPING_STEP",
    "JIT",
    "MAX_SUBSTEPS",
    "N_PORT",
    "OFF_ROAD",
    "OSCILLATION_STEP",
    "P_DAMPING",
    "P_INERTANCE",
    "RK_METHODS",
    "ROAD_LIMIT_TOLERANCE",
    "IncompatibleStateError",
    "Pack",
    "PackLayout",
    "Slot",
    "advance_chunks",
    "advance_for",
    "borrowed",
    "energies",
    "interval_one_car",
    "port_batch",
    "precompile_physics_step",
    "precompile_substep_path",
    "runs_off_road",
    "stiffest_rate",
    "substeps_for",
    "view1",
    "view2",
    "view3",
    "work_arrays",
]
