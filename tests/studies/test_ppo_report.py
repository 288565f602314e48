"""The PPO study's report (studies.ppo_report) on a small benchmark with three tiny
policies: its aggregates recomputed from the runs by hand, and its dominance logic on a
constructed front."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from regen_suspension.cli import main
from regen_suspension.rl.policy import export_policy
from regen_suspension.rl.training import train
from regen_suspension.studies import ppo_report
from regen_suspension.studies.statistics import paired_change

TINY = """\
regen_suspension/QuarterCarRSA-v1:
  n_envs: 4
  n_timesteps: 512
  frame_stack: 2
  n_steps: 32
  batch_size: 64
  n_epochs: 1
  policy_kwargs: {net_arch: [8], log_std_init: -1.0}
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ppo_study")
    (root / "ppo.yaml").write_text(TINY)
    args = {"eval_freq": 512, "save_freq": 512, "eval_episodes": 2,
            "overrides": {"episode_duration_s": 2.0}}  # fmt: skip
    for seed in range(3):
        run = train({**args, "seed": seed}, root / f"run{seed}", root / "ppo.yaml",
                    progress=False)  # fmt: skip
        export_policy(run.run_dir, root / f"v1-seed{seed}")
    spec = root / "study" / "experiment.yaml"
    spec.parent.mkdir()
    spec.write_text(f"""\
name: tiny_ppo
question: does the report aggregate?
road_classes: [C]
speeds_m_s: [20]
seeds: 0-2
duration_s: 3
warmup_s: 1
fixed_loads_n_s_per_m: [100, 200, 400, 800]
controllers:
  - controller: ppo:{root}/v1-seed0
  - controller: ppo:{root}/v1-seed1
  - controller: ppo:{root}/v1-seed2
  - controller: skyhook
    sensors: true
""")
    result = CliRunner().invoke(main, ["benchmark", str(spec), "--no-progress"])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(main, ["ppo-report", str(spec.parent)])
    assert result.exit_code == 0, result.output
    return spec.parent


def test_the_seed_aggregate_is_the_seed_mean_per_road_against_the_best_fixed_load(study):
    runs = pd.read_parquet(study / "runs.parquet")
    summary = pd.read_parquet(study / "summary.parquet")
    (cell,) = ppo_report.study_report(study)
    best = summary.best_fixed.iloc[0]
    assert cell["best_fixed"] == best

    def a_w(label):
        return runs[runs.label == label].sort_values("seed").weighted_rms_accel.to_numpy()

    labels = [f"ppo-v1-seed{s}" for s in range(3)]
    expected = paired_change(a_w(best), np.mean([a_w(label) for label in labels], axis=0))
    assert cell["seeds"]["labels"] == labels
    assert cell["seeds"]["d_aw_pct"] == pytest.approx(expected["mean_pct"], rel=1e-12)
    per_seed = [paired_change(a_w(best), a_w(label))["mean_pct"] for label in labels]
    assert cell["seeds"]["d_aw_pct_per_seed"] == pytest.approx(per_seed, rel=1e-12)
    assert (study / "report.md").read_text().count("ppo-v1-seed") >= 3
    assert (study / "report.json").is_file()


def test_dominance_counts_fixed_loads_beaten_at_no_less_harvest():
    """A constructed cell: PPO points (30 W, 0.80) and (32 W, 0.81); the fixed loads at 29 W /
    0.85 and 31 W / 0.82 are dominated (a PPO point with no less harvest and less a_w), 31.5 W
    / 0.805 is not (only the 32 W point has the harvest, at more a_w), 33 W is above the PPO
    range; the law at 31.2 W / 0.815 (no less harvest than the best fixed load's 31 W) is
    beaten by the 32 W point, and a law below the best fixed load's harvest is not a rival."""
    rows = [("ppo-v1-seed0", "ppo:a", 30.0, 0.80), ("ppo-x", "ppo:b", 32.0, 0.81),
            ("fixed 100", "fixed-load", 29.0, 0.85), ("fixed 200", "fixed-load", 31.0, 0.82),
            ("fixed 300", "fixed-load", 31.5, 0.805), ("fixed 400", "fixed-load", 33.0, 0.90),
            ("skyhook-sensors", "skyhook", 31.2, 0.815),
            ("hybrid", "hybrid", 30.9, 0.70)]  # fmt: skip
    summary = pd.DataFrame([{"label": lab, "controller": ctl, "road_class": "C",
                             "speed_m_s": 20.0, "best_fixed": "fixed 200",
                             "mean_harvested_power_w": p, "weighted_rms_accel": a,
                             "d_aw_pct": 0.0} for lab, ctl, p, a in rows])  # fmt: skip
    runs = pd.DataFrame([{"label": lab, "road_class": "C", "speed_m_s": 20.0, "seed": s,
                          "weighted_rms_accel": a, "mean_harvested_power_w": p}
                         for lab, _, p, a in rows for s in (0, 1)])  # fmt: skip
    cell = ppo_report.cell_report(runs, summary, "C", 20.0)
    front = cell["front"]
    assert (front["fixed_in_range"], front["fixed_above_range"]) == (3, 1)
    assert front["fixed_not_dominated"] == ["fixed 300"] and not front["dominates"]
    law = cell["best_law"]
    assert law["label"] == "skyhook-sensors"
    assert law["ppo_at_no_less_harvest"] == "ppo-x" and law["ppo_beats"]
