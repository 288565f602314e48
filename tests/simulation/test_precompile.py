"""The first run's helper process (simulation/precompile.py): its placeholder arguments, when it
starts, a failed, hung or orphaned helper."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numba
import numpy as np
import pytest

from regen_suspension.simulation import precompile


def test_the_helpers_placeholders_have_the_kernels_argument_types():
    """The helper process compiles the sub-step path for placeholder arguments: it is only of
    use if they have the types the simulator gives the kernel (else the driver compiles it
    again, and a first run takes the helper's time longer)."""
    placeholders = [numba.typeof(a) for a in precompile.placeholder_arguments()]
    assert placeholders == [numba.typeof(a) for a in precompile.simulator_arguments()]
    with pytest.raises(ValueError, match="half must be one of"):
        precompile.compile_half("driver")


def test_no_helper_starts_where_it_would_not_help(monkeypatch):
    """None where numba's own index holds the driver for this process (after a run), on one
    usable core, or without a cache folder."""
    from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    preset = RSA_PRESETS["vehicle_v1"]()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    sim.reset(IsoRoad(road_class="C").profile(50.0, np.random.default_rng(0)), 20.0)
    sim.run(0.02, 1.0)
    assert precompile.kernel_cached() and precompile.start_helper() is None
    monkeypatch.setattr(precompile, "kernel_cached", lambda: False)
    monkeypatch.setattr(precompile, "usable_cores", lambda: 1)
    assert precompile.start_helper() is None
    monkeypatch.setattr(precompile, "usable_cores", lambda: 2)
    monkeypatch.setattr(precompile, "numba_cache_folder", lambda: "")
    assert precompile.start_helper() is None


def test_an_empty_cache_holds_no_driver(tmp_path):
    code = "from regen_suspension.simulation import precompile as p; print(p.kernel_cached())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.strip() == "False"


def test_a_failed_helper_is_a_warning_that_says_why():
    helper = precompile.spawn_helper(job="raise SystemExit('no compiler here')")
    with pytest.warns(RuntimeWarning, match="exited with 1: no compiler here"):
        helper.finish()
    helper = precompile.spawn_helper(job="import os, signal; os.kill(os.getpid(), signal.SIGKILL)")
    with pytest.warns(RuntimeWarning, match="was killed by signal 9"):
        helper.finish()


def test_a_hung_helper_is_stopped_and_one_that_cannot_start_is_none(monkeypatch):
    helper = precompile.spawn_helper(job="import time; time.sleep(60)")
    with pytest.warns(RuntimeWarning, match="did not finish within 0.5 s"):
        helper.finish(timeout_s=0.5)
    assert helper.process.returncode is not None and helper.errors.closed
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    with pytest.warns(RuntimeWarning, match="did not start"):
        assert precompile.spawn_helper() is None


def test_the_helper_ends_when_its_parent_goes():
    """A parent killed by a signal cleans nothing up: the helper watches for it."""
    helper_code = (
        "import os, time\n"
        "os.environ['REGEN_SUSPENSION_HELPER_PARENT'] = str(os.getppid())\n"
        "import regen_suspension.simulation.precompile as p\n"
        "p.compile_half = lambda half: time.sleep(60)\n"
        "p.helper_job()\n"
    )
    parent_code = (
        "import subprocess, sys, time\n"
        f"child = subprocess.Popen([sys.executable, '-c', {helper_code!r}])\n"
        "print(child.pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", parent_code], stdout=subprocess.PIPE,
                              text=True)  # fmt: skip
    child = int(parent.stdout.readline())
    time.sleep(3.0)  # the helper imports the package and starts its watch
    parent.kill()
    parent.wait()
    for _ in range(50):  # the watch looks once a second
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(child, signal.SIGKILL)
    pytest.fail("the helper outlived its parent")
