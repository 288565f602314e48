"""The first run's compilation is said as it happens ("compiling kernels (first run only)"
with the elapsed seconds), and nothing is said when every kernel comes from the cache."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from regen_suspension.experiments import benchmark as B
from regen_suspension.experiments.warmup import (
    MESSAGE,
    compiling,
    representative_units,
    warm_up,
)
from regen_suspension.physics import precompile


def test_a_compilation_is_announced_with_its_time():
    lines = []

    @numba.njit  # a new function: it compiles inside the block
    def fresh(x):
        return x * 2.0 + 1.0

    with compiling(lambda text, done: lines.append((text, done)), tick_s=0.01) as record:
        fresh(np.float64(1.0))
    assert record["compiled"] >= 1
    assert lines[-1][1] and lines[-1][0].startswith(f"{MESSAGE}: done in ")


def test_nothing_is_said_when_nothing_compiles():
    lines = []
    with compiling(lambda text, done: lines.append(text), tick_s=0.01) as record:
        sum(range(1000))
    assert record["compiled"] == 0 and lines == []


def test_one_unit_of_each_kind_of_law_warms_the_study_up():
    spec = B.BenchmarkSpec(name="w", question="q", road_classes=("C",), speeds_m_s=(20.0,),
                           seeds=(0, 1), duration_s=1.0, fixed_loads_n_s_per_m=(0, 100, 200),
                           controllers=[{"controller": "skyhook"}, {"controller": "groundhook"},
                                        {"controller": "passive"}],
                           perturbation={"labels": ["fixed 100"]})  # fmt: skip
    picked = [u.label for u in representative_units(spec)]
    assert picked == ["open circuit", "skyhook", "groundhook", "passive"]


def test_the_helpers_placeholders_have_the_kernels_argument_types():
    """The helper process compiles the sub-step path for placeholder arguments: it is only of
    use if they have the types the simulator gives the kernel (else the driver compiles it
    again, and a first run takes the helper's time longer)."""
    placeholders = [numba.typeof(a) for a in precompile.placeholder_arguments()]
    assert placeholders == [numba.typeof(a) for a in precompile.simulator_arguments()]
    with pytest.raises(ValueError, match="half must be one of"):
        precompile.compile_half("driver")


def test_no_helper_starts_where_the_kernel_is_cached(tmp_path):
    assert not precompile.kernel_cached(tmp_path)
    nested = tmp_path / "physics_0123"
    nested.mkdir()
    (nested / "integrator._advance_chunks-697.py311.nbi").write_bytes(b"")
    assert precompile.kernel_cached(tmp_path) and precompile.start_helper(tmp_path) is None


def test_a_failed_helper_is_a_warning_that_says_why(tmp_path):
    helper = precompile.start_helper(tmp_path, job="raise SystemExit('no compiler here')")
    with pytest.warns(RuntimeWarning, match="exited with 1: no compiler here"):
        helper.finish()


def test_an_interrupted_warm_up_leaves_no_helper_behind(tmp_path, monkeypatch):
    started, real_start = [], precompile.start_helper

    def start(folder):
        started.append(real_start(tmp_path, job="import time; time.sleep(60)"))
        return started[-1]

    def interrupted(half, arguments=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(precompile, "start_helper", start)
    monkeypatch.setattr(precompile, "simulator_arguments", lambda: ())
    monkeypatch.setattr(precompile, "compile_half", interrupted)
    spec = B.BenchmarkSpec(name="w", question="q", road_classes=("C",), speeds_m_s=(20.0,),
                           seeds=(0, 1), duration_s=1.0,
                           fixed_loads_n_s_per_m=(0, 100, 200))  # fmt: skip
    with pytest.raises(KeyboardInterrupt):
        warm_up(spec)
    assert started[0].process.returncode is not None and started[0].errors.closed
    started[0].stop()  # once more: nothing
