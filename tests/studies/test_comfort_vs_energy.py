"""The comfort-vs-energy study (experiments/comfort_vs_energy): its committed outputs are those
of its spec, its README's tables and claims match its summary, and the issue's acceptance
holds on them (class C at 20 m/s: the best semi-active law lowers a_w by at least 5 % against
the best fixed load at no less harvest, the paired 95 % interval excluding zero)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from regen_suspension.studies import benchmark as B
from regen_suspension.studies import benchmark_report as R

STUDY = Path(__file__).resolve().parents[2] / "experiments" / "comfort_vs_energy"
BEGIN, END = "<!-- tables:begin -->", "<!-- tables:end -->"


@pytest.fixture(scope="module")
def summary() -> pd.DataFrame:
    return pd.read_csv(STUDY / "summary.csv")


def test_the_outputs_are_those_of_the_spec():
    spec = B.load_spec(STUDY / "experiment.yaml")
    for name in R.OUTPUTS:
        assert (STUDY / name).is_file() or (
            name == "perturbation.csv" and spec.perturbation is None
        ), name
    meta = json.loads((STUDY / "provenance.json").read_text())
    recorded = {k: v for k, v in meta["config"].items() if k in B.BenchmarkSpec.model_fields}
    assert B.BenchmarkSpec.model_validate(recorded) == spec
    # the minimum: classes A-E at 10, 20 and 30 m/s, >= 10 roads of >= 60 s
    assert spec.road_classes == tuple("ABCDE") and spec.speeds_m_s == (10.0, 20.0, 30.0)
    assert len(spec.seeds) >= 10 and spec.duration_s >= 60.0
    runs = pd.read_parquet(STUDY / "runs.parquet")
    assert len(runs) == len([u for u in B.units(spec) if not u.perturbed]) * 15 * len(spec.seeds)
    assert (runs["failure_code"] == 0).all()


def test_the_readme_tables_are_the_summarys():
    text = (STUDY / "README.md").read_text()
    block = text[text.index(BEGIN) + len(BEGIN) : text.index(END)]
    assert block.strip() == R.readme_tables(STUDY).strip()


def _cell(summary, label, road_class="C", speed=20.0):
    rows = summary[(summary["label"] == label) & (summary["road_class"] == road_class)
                   & (summary["speed_m_s"] == speed)]  # fmt: skip
    assert len(rows) == 1, label
    return rows.iloc[0]


def test_on_class_c_the_best_law_beats_the_best_fixed_load_by_5_percent(summary):
    semi_active = ~summary["controller"].isin(["fixed-load", "passive", "hydraulic"])
    laws = summary[(summary["road_class"] == "C") & (summary["speed_m_s"] == 20.0)
                   & summary["fixed_damping_n_s_per_m"].isna() & semi_active]  # fmt: skip
    eligible = laws[laws["d_harvest_w"] >= 0.0]  # no less mean harvest
    best = eligible.loc[eligible["d_aw_pct"].idxmin()]
    assert best["d_aw_pct"] <= -5.0
    assert best["d_aw_pct"] + best["d_aw_pct_ci"] < 0.0  # the 95 % interval excludes zero
    readme = (STUDY / "README.md").read_text()
    claim = f"{best['label']}` lowers a_w by {-best['d_aw_pct']:.1f} %"
    assert claim in " ".join(readme.split()), claim


def test_the_readmes_figures_are_the_summarys(summary):
    """Every 'label: Δa_w X %' figure the README's findings quote for class C at 20 m/s."""
    readme = (STUDY / "README.md").read_text()
    findings = readme[: readme.index(BEGIN)]
    pattern = r"`([\w-]+)`\s+lowers\s+a_w\s+by\s+([0-9.]+)\s+%\s+\[([0-9.]+),\s+([0-9.]+)\]"
    quoted = re.findall(pattern, findings)
    assert len(quoted) == 7, quoted  # the seven comfort laws of finding 3
    for label, mean, low, high in quoted:
        row = _cell(summary, label)
        assert float(mean) == pytest.approx(-row["d_aw_pct"], abs=0.051)
        assert float(low) == pytest.approx(-row["d_aw_pct"] - row["d_aw_pct_ci"], abs=0.051)
        assert float(high) == pytest.approx(-row["d_aw_pct"] + row["d_aw_pct_ci"], abs=0.051)
