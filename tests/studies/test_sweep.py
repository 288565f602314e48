"""Issue 11: a 2-trial sweep on local Ray in a temporary folder (tiny budgets), and a resumed
sweep that reads its finished trials back instead of training them again."""

from __future__ import annotations

import pandas as pd
import pytest
from click.testing import CliRunner

pytest.importorskip("ray")

from regen_suspension.cli import main
from regen_suspension.studies.sweep import SweepSpec

SPEC = """\
name: tiny_sweep
question: does a sweep run, aggregate and resume?
train: {timesteps: 256, eval_freq: 128, save_freq: 128, eval_episodes: 2}
seeds: [0]
grid:
  override.reward.weights.energy: [0.01, 0.03]
  override.episode_duration_s: [2.0]
  ppo.n_envs: [4]
  ppo.n_steps: [32]
  ppo.batch_size: [64]
  ppo.n_epochs: [1]
max_concurrent: 2
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "sweep.yaml").write_text(SPEC)
    result = CliRunner().invoke(main, ["sweep", str(folder / "sweep.yaml")])
    assert result.exit_code == 0, result.output
    yield folder
    import ray

    ray.shutdown()


def test_a_two_trial_sweep_writes_its_tables(swept):
    trials = pd.read_csv(swept / "trials.csv")
    assert len(trials) == 2 and trials["trial"].is_unique
    assert sorted(trials["override.reward.weights.energy"]) == [0.01, 0.03]
    assert (trials["timesteps"] == 256).all()
    summary = pd.read_csv(swept / "summary.csv")
    assert len(summary) == 2 and (summary["n_seeds"] == 1).all()
    assert {"weighted_rms_accel_lo", "mean_harvested_power_w_hi"} <= set(summary.columns)
    assert (swept / "sweep.png").stat().st_size > 10_000
    assert (swept / "provenance.json").is_file()


def test_a_resumed_sweep_reads_its_finished_trials_back(swept):
    models = sorted(swept.glob("trials/*/regen_suspension-QuarterCarRSA-v1.zip"))
    stamps = [p.stat().st_mtime_ns for p in models]
    before = pd.read_csv(swept / "trials.csv")
    refused = CliRunner().invoke(main, ["sweep", str(swept / "sweep.yaml")])
    assert refused.exit_code != 0 and "--resume" in refused.output
    result = CliRunner().invoke(main, ["sweep", str(swept / "sweep.yaml"), "--resume"])
    assert result.exit_code == 0, result.output
    assert [p.stat().st_mtime_ns for p in models] == stamps  # nothing trained again
    pd.testing.assert_frame_equal(pd.read_csv(swept / "trials.csv"), before)


def test_a_bad_sweep_key_is_named():
    with pytest.raises(ValueError, match=r"override\.<env spec field>"):
        SweepSpec.model_validate({"name": "s", "question": "q", "seeds": [0],
                                  "grid": {"reward.weights.energy": [0.01]}})  # fmt: skip
    with pytest.raises(ValueError, match="energy_weight"):
        SweepSpec.model_validate({"name": "s", "question": "q", "seeds": [0],
                                  "grid": {"override.reward.energy_weight": [0.01]}})  # fmt: skip
    with pytest.raises(ValueError, match="a search runs one seed"):
        SweepSpec.model_validate(
            {
                "name": "s",
                "question": "q",
                "seeds": [0, 1],
                "search": {
                    "num_samples": 2,
                    "space": {"override.reward.weights.energy": [0.01, 0.03]},
                },
            }
        )
    with pytest.raises(ValueError, match="n_stepz"):
        SweepSpec.model_validate({"name": "s", "question": "q", "seeds": [0],
                                  "grid": {"ppo.n_stepz": [8]}})  # fmt: skip


def test_an_optuna_search_through_tune(swept, tmp_path):
    """Two samples of the energy weight drawn by Optuna within its bounds."""
    text = SPEC.replace("  override.reward.weights.energy: [0.01, 0.03]\n", "") + (
        "search: {num_samples: 2, metric: mean_reward, mode: max,\n"
        "         space: {override.reward.weights.energy: [0.01, 0.03]}}\n"
    )
    (tmp_path / "sweep.yaml").write_text(text)
    result = CliRunner().invoke(main, ["sweep", str(tmp_path / "sweep.yaml")])
    assert result.exit_code == 0, result.output
    trials = pd.read_csv(tmp_path / "trials.csv")
    weights = trials["override.reward.weights.energy"]
    assert len(trials) == 2 and weights.between(0.01, 0.03).all() and weights.nunique() == 2


BENCH = """\
name: tiny_bench
question: does the Ray engine give the local run's tables?
road_classes: [B, C]
speeds_m_s: [20]
seeds: 0-1
duration_s: 2
warmup_s: 0.5
fixed_loads_n_s_per_m: [100, 200, 400]
controllers:
  - controller: skyhook
    sensors: true
  - controller: ppo:v1-seed0
"""


def test_the_ray_benchmark_equals_the_local_one(swept, tmp_path):
    (tmp_path / "experiment.yaml").write_text(BENCH)
    tables = {}
    for engine in ("local", "ray"):
        out = tmp_path / engine
        result = CliRunner().invoke(main, ["benchmark", str(tmp_path / "experiment.yaml"),
                                           "--out", str(out), "--no-progress",
                                           "--engine", engine])  # fmt: skip
        assert result.exit_code == 0, result.output
        tables[engine] = (pd.read_parquet(out / "runs.parquet"),
                          pd.read_csv(out / "summary.csv"))  # fmt: skip
    assert len(tables["ray"][0]) == 5 * 2 * 2  # 3 fixed loads + 2 entries, 2 cells, 2 roads
    pd.testing.assert_frame_equal(tables["local"][0], tables["ray"][0])
    pd.testing.assert_frame_equal(tables["local"][1], tables["ray"][1])
    refused = CliRunner().invoke(main, ["benchmark", str(tmp_path / "experiment.yaml"),
                                        "--address", "auto"])  # fmt: skip
    assert refused.exit_code != 0 and "--engine ray" in refused.output
