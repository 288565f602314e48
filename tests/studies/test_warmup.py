from __future__ import annotations

import time

import numba
import numpy as np
import pytest

from regen_suspension.simulation import precompile
from regen_suspension.studies import benchmark as B
from regen_suspension.studies.warmup import MESSAGE, compiling, representative_units, warm_up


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


def test_an_interrupted_warm_up_leaves_no_helper_behind(monkeypatch):
    started = []

    def start():
        started.append(precompile.spawn_helper(job="import time; time.sleep(60)"))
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


def test_a_running_helper_counts_as_compiling(monkeypatch):
    """While the main process only waits for the helper (its own half cached), the progress
    still says it compiles."""
    from regen_suspension.studies import warmup

    lines = []
    with compiling(lambda text, done: lines.append((text, done)), tick_s=0.01) as record:
        monkeypatch.setattr(warmup, "helpers_started", warmup.helpers_started + 1)
        time.sleep(0.05)
    assert record["compiled"] == 0 and lines and lines[-1][1]
