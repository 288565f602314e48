"""The first run's compilation is said as it happens ("compiling kernels (first run only)"
with the elapsed seconds), and nothing is said when every kernel comes from the cache."""

from __future__ import annotations

import numba
import numpy as np

from regen_suspension.experiments import benchmark as B
from regen_suspension.experiments.warmup import MESSAGE, compiling, representative_units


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
