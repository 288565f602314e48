"""The benchmark report with failed runs (studies/benchmark_report.py): a failed seed never picks
or poisons the reference fixed load, and a cell where every fixed load failed is reported, not a
crash."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from test_benchmark import _runs

from regen_suspension.cli import main
from regen_suspension.studies import benchmark as B
from regen_suspension.studies import benchmark_report as R

SPEC3 = dict(name="s", question="q", road_classes=("C",), speeds_m_s=(20.0,), seeds=(0, 1, 2),
             duration_s=1.0, fixed_loads_n_s_per_m=(100.0, 200.0, 400.0, 800.0))  # fmt: skip


LABELS = ["fixed 100", "fixed 200", "fixed 400", "fixed 800", "law"]


FIXED = [100.0, 200.0, 400.0, 800.0, None]


def _failed(runs, label, seed):
    """Mark one run failed as a rollout records it: NaN metrics and a failure code."""
    rows = (runs["label"] == label) & (runs["seed"] == seed)
    metrics = [c for c in runs.columns if c not in (*B.KEY_COLUMNS, "controller", "failure_code")]
    runs.loc[rows, metrics] = math.nan
    runs.loc[rows, "failure_code"] = 1
    return runs


def test_a_sweep_point_that_failed_on_a_road_is_not_the_reference():
    # "fixed 200" has the least a_w on the two roads it finished, "fixed 400" on all three
    aw = [[1.0, 1.2, 1.1], [0.5, 0.6, 0.5], [0.9, 1.0, 0.95], [1.1, 1.3, 1.2], [0.8, 0.9, 0.9]]
    harvest = [[10, 11, 12], [20, 21, 22], [30, 31, 32], [40, 41, 42], [31, 32, 33]]
    runs = _failed(_runs(aw, harvest, aw, aw, LABELS, FIXED), "fixed 200", 1)
    summary, best = R.summarize(runs, B.BenchmarkSpec(**SPEC3))
    assert best[0]["label"] == "fixed 400" and best[0]["weighted_rms_accel"] == pytest.approx(0.95)
    assert not best[0]["at_sweep_end"] and 200.0 not in best[0]["front"]
    law = summary.set_index("label").loc["law"]
    change = 100 * (np.array(aw[4]) / np.array(aw[2]) - 1)  # paired with "fixed 400"
    assert law["best_fixed"] == "fixed 400" and law["d_aw_pct"] == pytest.approx(change.mean())
    assert law["d_harvest_w"] == pytest.approx(1.0)
    failed = summary.set_index("label").loc["fixed 200"]
    assert failed["failures"] == 1 and math.isnan(failed["weighted_rms_accel"])  # not 0.5
    assert not failed["on_fixed_front"]


def test_a_cell_where_every_fixed_load_failed_is_reported_not_a_crash(tmp_path, monkeypatch):
    aw = [[1.0, 1.2, 1.1], [0.5, 0.6, 0.5], [0.9, 1.0, 0.95], [1.1, 1.3, 1.2], [0.8, 0.9, 0.9]]
    runs = _runs(aw, aw, aw, aw, LABELS, FIXED)
    for label in LABELS:  # every entry fails on road 2
        runs = _failed(runs, label, 2)
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump({**SPEC3, "road_classes": ["C"], "speeds_m_s": [20.0],
                                    "seeds": [0, 1, 2], "fixed_loads_n_s_per_m": FIXED[:4],
                                    "trace": {"labels": ["best-fixed"], "start_s": 0.0,
                                              "seconds": 1.0}}))  # fmt: skip
    monkeypatch.setattr(B, "run_benchmark", lambda *args, **kwargs: runs)
    result = CliRunner().invoke(main, ["benchmark", str(path), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "class C 20 m/s: every fixed load failed on a road" in result.output
    summary = R.summarize(runs, B.load_spec(path))[0].set_index("label")
    assert summary.loc["law", "failures"] == 1 and math.isnan(summary.loc["law", "d_aw_pct"])
    meta = json.loads((tmp_path / "provenance.json").read_text())  # strict JSON
    assert meta["best_fixed_load"][0]["label"] is None
    assert meta["best_fixed_load"][0]["damping_n_s_per_m"] is None
    markdown = (tmp_path / "summary.md").read_text()
    assert "| C | every fixed load failed on a road |" in markdown
    assert not (tmp_path / "traces.png").exists()  # no best fixed load to trace
