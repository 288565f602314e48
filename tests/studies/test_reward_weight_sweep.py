"""The example sweep (experiments/reward_weight_sweep): its committed tables are those of its
spec, and its README quotes the summary's figures."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from regen_suspension.studies.sweep import SweepSpec, load_sweep

STUDY = Path(__file__).resolve().parents[2] / "experiments" / "reward_weight_sweep"
KEY = "override.reward.weights.energy"


def test_the_tables_are_those_of_the_spec():
    spec = load_sweep(STUDY / "sweep.yaml")
    meta = json.loads((STUDY / "provenance.json").read_text())
    assert SweepSpec.model_validate(meta["config"]) == spec
    trials = pd.read_csv(STUDY / "trials.csv")
    assert len(trials) == len(spec.seeds) * len(spec.grid[KEY])
    assert sorted(set(trials[KEY])) == sorted(spec.grid[KEY])
    assert (trials["timesteps"] >= spec.train["timesteps"]).all()
    summary = pd.read_csv(STUDY / "summary.csv")
    assert (summary["n_seeds"] == len(spec.seeds)).all() and len(summary) == len(spec.grid[KEY])
    for _, row in summary.iterrows():  # the summary is the trials' mean
        group = trials[trials[KEY] == row[KEY]]
        assert row["weighted_rms_accel"] == pytest.approx(group["weighted_rms_accel"].mean())
    assert (STUDY / "sweep.png").is_file()


def test_the_readme_quotes_the_summary():
    summary = pd.read_csv(STUDY / "summary.csv").set_index(KEY)
    readme = " ".join((STUDY / "README.md").read_text().split())
    pattern = (r"weight ([0-9.]+): a_w ([0-9.]+) \[([0-9.]+), ([0-9.]+)\] m/s² at "
               r"([0-9.]+) \[([0-9.]+), ([0-9.]+)\] W")  # fmt: skip
    quoted = re.findall(pattern, readme)
    assert len(quoted) == len(summary), quoted
    for weight, *numbers in quoted:
        row = summary.loc[float(weight)]
        expected = [
            row["weighted_rms_accel"],
            row["weighted_rms_accel_lo"],
            row["weighted_rms_accel_hi"],
            row["mean_harvested_power_w"],
            row["mean_harvested_power_w_lo"],
            row["mean_harvested_power_w_hi"],
        ]
        for got, want in zip(map(float, numbers), expected, strict=True):
            assert got == pytest.approx(want, abs=0.0051 if want < 5 else 0.051)
