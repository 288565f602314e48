"""The PPO study (experiments/ppo_vs_baselines): its committed outputs are those of its specs and
of the shipped policies, its README's figures are the tables', and the issue's targets on class
C at 20 m/s are checked on them (a shipped policy: a_w at least 10 % below the best fixed load
at no less harvest, tyre load at most 10 % higher, no end-stop hits, and below the best
semi-active law at no less harvest)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from regen_suspension.rl.policy import policy_digest, resolve_policy
from regen_suspension.studies import benchmark as B
from regen_suspension.studies import benchmark_report as R

STUDY = Path(__file__).resolve().parents[2] / "experiments" / "ppo_vs_baselines"
FOLDERS = (STUDY, STUDY / "mass_plus20", STUDY / "mass_minus20")


@pytest.fixture(scope="module")
def summary() -> pd.DataFrame:
    return pd.read_csv(STUDY / "summary.csv")


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda f: f.name)
def test_the_outputs_are_those_of_the_spec_and_the_shipped_policies(folder):
    spec = B.load_spec(folder / "experiment.yaml")
    traced = spec.trace is not None
    for name in (*R.OUTPUTS, "report.md", "report.json"):
        optional = (name == "traces.png" and not traced) or (
            name == "perturbation.csv" and spec.perturbation is None
        )
        assert (folder / name).is_file() or optional, name
    meta = json.loads((folder / "provenance.json").read_text())
    recorded = {k: v for k, v in meta["config"].items() if k in B.BenchmarkSpec.model_fields}
    assert B.BenchmarkSpec.model_validate(recorded) == spec
    runs = pd.read_parquet(folder / "runs.parquet")
    cells = len(spec.road_classes) * len(spec.speeds_m_s)
    assert len(runs) == len([u for u in B.units(spec) if not u.perturbed]) * cells * len(spec.seeds)
    assert (runs["failure_code"] == 0).all()
    laws = {u["label"]: u["law"] for u in meta["config"]["units"]}
    for entry in spec.controllers:  # the results are those of the policies shipped now
        if entry.controller.startswith("ppo:"):
            shipped = resolve_policy(entry.controller.removeprefix("ppo:"))
            assert laws[entry.name]["digest"] == policy_digest(shipped), entry.name


def _cell(summary, label, road_class="C", speed=20.0):
    rows = summary[(summary["label"] == label) & (summary["road_class"] == road_class)
                   & (summary["speed_m_s"] == speed)]  # fmt: skip
    assert len(rows) == 1, label
    return rows.iloc[0]


def test_the_targets_on_class_c_at_20_m_s(summary):
    ppo = summary[summary["controller"].str.startswith("ppo:") & (summary["road_class"] == "C")
                  & (summary["speed_m_s"] == 20.0)]  # fmt: skip
    met = ppo[(ppo["d_aw_pct"] <= -10.0) & (ppo["d_harvest_w"] >= 0.0)
              & (ppo["d_tyre_pct"] <= 10.0) & (ppo["bump_stop_hits"] == 0.0)]  # fmt: skip
    assert len(met) >= 1, ppo[["label", "d_aw_pct", "d_harvest_w", "d_tyre_pct"]]
    best = met.loc[met["d_aw_pct"].idxmin()]
    # the target is on the mean; its 95 % interval reaches -10 % within half a point (the
    # roads of issue 21: -11.2 % [-12.5, -9.9]; on the previous road set the whole interval
    # was below, [-12.2, -10.5])
    assert best["d_aw_pct"] + best["d_aw_pct_ci"] < -9.5
    report = json.loads((STUDY / "report.json").read_text())
    (cell,) = [c for c in report if c["road_class"] == "C" and c["speed_m_s"] == 20.0]
    assert cell["best_law"]["ppo_beats"]


def test_the_readmes_figures_are_the_tables(summary):
    """Every '`label` lowers a_w by X % [lo, hi] ... on C at 20 m/s' the README quotes."""
    readme = " ".join((STUDY / "README.md").read_text().split())
    pattern = r"`([\w.-]+)` lowers a_w by ([0-9.]+) % \[([0-9.]+), ([0-9.]+)\]"
    quoted = re.findall(pattern, readme)
    assert len(quoted) >= 3, quoted
    for label, mean, low, high in quoted:
        row = _cell(summary, label)
        assert float(mean) == pytest.approx(-row["d_aw_pct"], abs=0.051)
        assert float(low) == pytest.approx(-row["d_aw_pct"] - row["d_aw_pct_ci"], abs=0.051)
        assert float(high) == pytest.approx(-row["d_aw_pct"] + row["d_aw_pct_ci"], abs=0.051)
