"""The kernel's first compilation on both cores.

numba compiles in one thread per process (it holds a lock while it compiles), and on a first
run the batch kernel is most of what a study compiles: the driver (``engine.integrator.
_advance_chunks``) and its two halves, a physics step's passes (``engine.integrator.
_physics_step``) and the sub-step path (``engine.substep_path._substep_cars``), which do not call
each other. Where the process may use two cores, :func:`start_helper` compiles the sub-step
path in a second process into the same on-disk cache while the caller compiles the physics
step (:func:`compile_half`) and the simulator's set-up; the driver, compiled after both, then
loads the sub-step path from the cache instead of compiling it (on one core the two would
only take turns, and both compile the few callees they share). What is compiled is the same
either way: a helper that cannot start, fails, hangs or is killed costs time and a warning,
never a result. The callees both halves compile (``rhs_slots``, ``_substeps``, a few small
ones) have one signature each, so the two processes write the same numba cache entries
(numba numbers an index's data files without a lock: two new signatures of one function
saved at once could take the same file).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

HALVES = ("physics_step", "substep_path")


def simulator_arguments() -> tuple:
    """The batch kernel's arguments (after ``chunks``) of one car of the vehicle RSA on a flat
    road, at zero steps; building them compiles the simulator's set-up checks."""
    from ..designs.presets import RSA_PRESETS, VEHICLES
    from ..models.road import RoadProfile
    from .simulator import QuarterCarSimulator

    preset = RSA_PRESETS["vehicle_v1"]()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    # reset fills the sensors by a kernel call of zero steps, which would compile the whole
    # driver here: skipped (nothing reads them)
    sim._kernel = lambda command, n_sub, trace: 0
    sim.reset(RoadProfile(0.05, np.zeros(64), "flat"), 1.0)
    return (*sim.packed(), sim.road, np.zeros(1), 0, sim._no_trace, False)


def placeholder_arguments() -> tuple:
    """Arguments of the batch kernel's types (after ``chunks``) without a simulator, so that
    nothing else compiles: the kernel takes a pack's two buffers, the road, the command, the
    steps and the trace, whatever the absorber, vehicle and batch size (a test holds their
    types equal to :func:`simulator_arguments`'); it reads nothing of them at zero steps."""
    return (np.zeros(1), np.zeros(1, np.int64), np.zeros((1, 1)), np.zeros(1), 0,
            np.zeros((1, 1, 1)), False)  # fmt: skip


def compile_half(half: str, arguments: tuple | None = None) -> None:
    """Compile one half of the batch kernel (:data:`HALVES`) for ``arguments`` (by default
    :func:`placeholder_arguments`), running nothing."""
    from .. import engine

    if half not in HALVES:
        raise ValueError(f"half must be one of {HALVES}; got {half!r}")
    compile_for = {"physics_step": engine.precompile_physics_step,
                   "substep_path": engine.precompile_substep_path}[half]  # fmt: skip
    compile_for((0, 1), *(arguments or placeholder_arguments()))


def helper_job() -> None:
    """The helper process's share: the sub-step path, then a road's generation (its kernels
    are the same for every class and length). It ends itself if its parent goes (a parent
    killed by a signal runs no clean-up)."""
    from ..models.road import IsoRoad

    parent = int(os.environ.get(PARENT_VARIABLE, "0"))

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(3)

    if parent:
        threading.Thread(target=watch, daemon=True).start()
    compile_half("substep_path")
    IsoRoad(road_class="C").profile(10.0, np.random.default_rng(0))


def kernel_cached() -> bool:
    """Whether numba's cache holds the batch driver for this process (these sources, this
    Python, numba and CPU), read from numba's own index of it; if that (numba's private API)
    cannot be read, False (a helper then costs a warm run its start on the other core)."""
    from .. import engine

    try:
        dispatcher = engine.advance_chunks
        magic = dispatcher.targetctx.codegen().magic_tuple()
        index = dispatcher._cache._cache_file._load_index()
        return any(key[1] == magic for key in index)
    except Exception:  # whatever numba's internals did: compile as if cold
        return False


def usable_cores() -> int:
    """The cores this process may run on (its affinity where the OS says, else the count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (not on every OS)
        return os.cpu_count() or 1


HELPER_JOB = "from regen_suspension.simulation.precompile import helper_job; helper_job()"
PARENT_VARIABLE = "REGEN_SUSPENSION_HELPER_PARENT"
#: how long the caller waits for the helper before it stops it and compiles the rest itself
#: (the helper takes about 20 s on this project's 2-core host)
HELPER_TIMEOUT_S = 300.0


@dataclass
class Helper:
    """A helper process and the file that holds what it writes to stderr (a file, not a
    pipe: a full pipe would block it)."""

    process: subprocess.Popen
    errors: IO[bytes]

    def finish(self, timeout_s: float = HELPER_TIMEOUT_S) -> None:
        """Wait for it (at most ``timeout_s``, then stop it); if it failed, warn with the end
        of what it wrote (the caller then compiles the sub-step path itself: the same results,
        a longer first run)."""
        try:
            code = self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            warnings.warn(f"the first run's compile helper did not finish within {timeout_s:g} "
                          "s: stopped, compiling here", RuntimeWarning, stacklevel=2)  # fmt: skip
            return
        self.errors.seek(0)
        text = self.errors.read().decode(errors="replace").strip()
        self.errors.close()
        if code != 0:
            how = f"was killed by signal {-code}" if code < 0 else f"exited with {code}"
            tail = "\n".join(text.splitlines()[-5:])
            warnings.warn(f"the first run's compile helper {how}: {tail}", RuntimeWarning,
                          stacklevel=2)  # fmt: skip

    def stop(self) -> None:
        """End it now (the caller was interrupted); nothing if it has ended."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self.errors.close()


def spawn_helper(job: str = HELPER_JOB) -> Helper | None:
    """Run ``job`` (Python code) in a second process with this one's numba cache folder and
    this copy of the package first on its path; None (and a warning) if it cannot start."""
    folder = numba_cache_folder()
    src = str(Path(__file__).resolve().parents[2])  # the folder holding this package
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(folder),
        PARENT_VARIABLE: str(os.getpid()),
        "PYTHONPATH": os.pathsep.join(filter(None, [src, os.environ.get("PYTHONPATH")])),
    }
    errors = tempfile.TemporaryFile()  # noqa: SIM115 (open until Helper.finish or stop)
    try:
        process = subprocess.Popen([sys.executable, "-c", job], env=env,
                                   stdout=subprocess.DEVNULL, stderr=errors)  # fmt: skip
    except OSError as error:
        errors.close()
        warnings.warn(f"the first run's compile helper did not start: {error}", RuntimeWarning,
                      stacklevel=2)  # fmt: skip
        return None
    return Helper(process, errors)


def numba_cache_folder() -> str:
    """numba's cache folder for this process (:mod:`regen_suspension.common.numba_cache`)."""
    import numba

    return numba.config.CACHE_DIR


def start_helper() -> Helper | None:
    """The helper compiling the sub-step path (:func:`helper_job`), or None where it would
    not help: one usable core, no cache folder, a frozen application (whose executable may
    not run Python code), or the kernel cached already. :meth:`Helper.finish` it before the
    driver compiles."""
    if usable_cores() < 2 or not numba_cache_folder() or getattr(sys, "frozen", False):
        return None
    if kernel_cached():
        return None
    return spawn_helper()
