"""The kernel's first compilation on both cores.

numba compiles in one thread per process (it holds a lock while it compiles), and on a first
run the batch kernel is most of what a study compiles: the driver (:func:`integrator.
_advance_chunks`) and its two halves, a physics step's passes (:func:`integrator.
_physics_step`) and the sub-step path (:func:`integrator._substep_cars`), which do not call
each other. :func:`start_helper` compiles the sub-step path in a second process into the same
on-disk cache while the caller compiles the physics step (:func:`compile_half`) and the
simulator's set-up; the driver, compiled after both, then loads the sub-step path from the
cache instead of compiling it. What is compiled is the same either way: a helper that fails
or is not there only costs time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

HALVES = ("physics_step", "substep_path")


def simulator_arguments() -> tuple:
    """The batch kernel's arguments (after ``chunks``) of one car of the vehicle RSA on a flat
    road, at zero steps; building them compiles the simulator's set-up checks."""
    from .presets import RSA_PRESETS, VEHICLES
    from .road import RoadProfile
    from .simulator import QuarterCarSimulator

    preset = RSA_PRESETS["vehicle_v1"]()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    # reset fills the sensors by a kernel call of zero steps, which would compile the whole
    # driver here: skipped (nothing reads them)
    sim._kernel = lambda command, n_sub, trace: 0
    sim.reset(RoadProfile(0.05, np.zeros(64), "flat"), 1.0)
    return (*sim._kernel_state, np.zeros(1), 0, sim._no_trace, False)


def placeholder_arguments() -> tuple:
    """Arguments of the batch kernel's types (after ``chunks``) without a simulator, so that
    nothing else compiles: what the kernel is compiled for depends on its arguments' types
    only (every absorber, vehicle and batch size gives the same), which a test holds equal
    to :func:`simulator_arguments`'."""
    from .integrator import work_arrays

    def f(*shape):
        return np.zeros(shape)

    work, iwork = work_arrays(1)
    return (f(1, 1), f(1, 1), 0, f(1), f(1, 1), 1.0, f(1), f(1), f(1), 1e-3, f(4), f(4), f(4),
            f(1, 2, 2), f(1), f(1), 0.0, f(1, 1), f(1, 1), f(1, 1), f(2),
            np.zeros(1, np.int64), f(1, 1), work, iwork, f(1), 0, f(1, 1, 1), False)  # fmt: skip


def compile_half(half: str, arguments: tuple | None = None) -> None:
    """Compile one half of the batch kernel (:data:`HALVES`) for ``arguments`` (by default
    :func:`placeholder_arguments`), running nothing."""
    from . import integrator

    if half not in HALVES:
        raise ValueError(f"half must be one of {HALVES}; got {half!r}")
    compile_for = {"physics_step": integrator.precompile_physics_step,
                   "substep_path": integrator.precompile_substep_path}[half]  # fmt: skip
    compile_for((0, 1), *(arguments or placeholder_arguments()))


def helper_job() -> None:
    """The helper process's share: the sub-step path, then a road's generation (its kernels
    are the same for every class and length)."""
    from .road import IsoRoad

    compile_half("substep_path")
    IsoRoad(road_class="C").profile(10.0, np.random.default_rng(0))


def kernel_cached(folder: Path) -> bool:
    """Whether numba's cache ``folder`` holds the batch driver already (then nothing of the
    kernel compiles and a helper would only cost its start)."""
    return any(folder.rglob("integrator._advance_chunks-*.nbi"))


HELPER_JOB = "from regen_suspension.physics.precompile import helper_job; helper_job()"


@dataclass
class Helper:
    """A helper process and the file that holds what it writes to stderr (a file, not a
    pipe: a full pipe would block it)."""

    process: subprocess.Popen
    errors: IO[bytes]

    def finish(self) -> None:
        """Wait for it; if it failed, warn with the end of what it wrote (the caller then
        compiles the sub-step path itself: the same results, a longer first run)."""
        code = self.process.wait()
        self.errors.seek(0)
        text = self.errors.read().decode(errors="replace").strip()
        self.errors.close()
        if code != 0:
            tail = "\n".join(text.splitlines()[-5:])
            warnings.warn(f"the first run's compile helper exited with {code}: {tail}",
                          RuntimeWarning, stacklevel=2)  # fmt: skip

    def stop(self) -> None:
        """End it now (the caller was interrupted); nothing if it has ended."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self.errors.close()


def start_helper(folder: Path, job: str = HELPER_JOB) -> Helper | None:
    """Run ``job`` (Python code; by default :func:`helper_job`: the sub-step path) in a second
    process compiling into the cache ``folder``, unless the kernel is cached there already;
    returns the helper (:meth:`Helper.finish` it before the driver compiles) or None."""
    if kernel_cached(folder):
        return None
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder)}  # the folder as it is (no re-keying)
    errors = tempfile.TemporaryFile()  # noqa: SIM115 (open until Helper.finish or stop)
    process = subprocess.Popen([sys.executable, "-c", job], env=env, stdout=subprocess.DEVNULL,
                               stderr=errors)  # fmt: skip
    return Helper(process, errors)
