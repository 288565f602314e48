"""`regen-suspension evaluate`: one benchmark cell, its JSON, and its refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from pydantic import ValidationError

from regen_suspension.cli import main
from regen_suspension.studies.evaluate import EvaluateSpec, confidence, evaluate
from regen_suspension.studies.tuning import load_baselines


def test_the_cells_json_has_the_resolved_gains_the_intervals_and_the_seeds():
    result = CliRunner().invoke(main, [
        "evaluate", "--controller", "skyhook", "--param", "sky_damping_n_s_per_m=2000",
        "--seeds", "0-2", "--duration", "5", "--warmup", "1", "--json",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    cell = json.loads(result.output)
    assert cell["controller"]["sky_damping_n_s_per_m"] == 2000.0
    # the tuned floor from agents/baselines.yaml, resolved beside the overridden gain
    tuned = load_baselines()["skyhook"]["min_damping_n_s_per_m"]
    assert cell["controller"]["min_damping_n_s_per_m"] == tuned
    assert [row["seed"] for row in cell["per_seed"]] == [0, 1, 2]
    for name in ("weighted_rms_accel", "mean_harvested_power_w", "rms_dynamic_tire_load_ratio",
                 "max_suspension_travel", "bump_stop_hits", "energy_balance_error"):  # fmt: skip
        m = cell["metrics"][name]
        values = [row[name] for row in cell["per_seed"]]
        assert m["mean"] == pytest.approx(np.mean(values))
        assert m["ci95"][0] <= m["mean"] <= m["ci95"][1]
    assert cell["provenance"]["config"]["seeds"] == [0, 1, 2]


def test_the_interval_is_students_t():
    """Three values 1, 2, 3: mean 2, s = 1, t(0.975, 2) = 4.3027: half-width 2.4841."""
    ci = confidence(np.array([1.0, 2.0, 3.0]))
    assert ci["mean"] == 2.0
    assert ci["ci95"] == pytest.approx([2 - 2.48414, 2 + 2.48414], abs=1e-5)


def test_a_passive_plant_runs_on_the_same_roads():
    cell = evaluate(EvaluateSpec(controller="passive", params={"damping_n_s_per_m": 1200.0},
                                 seeds=(0, 1), duration_s=5.0, warmup_s=1.0))  # fmt: skip
    assert cell["metrics"]["mean_harvested_power_w"]["mean"] == 0.0
    assert cell["metrics"]["mean_damper_loss_w"]["mean"] > 0.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "sky"], "unknown controller 'sky'"),
        (["--controller", "skyhook", "--param", "sky_gain=2"], "sky_gain"),
        (["--controller", "skyhook", "--param", "min_damping_n_s_per_m=-5"],
         "min_damping_n_s_per_m"),
        (["--controller", "skyhook", "--seeds", "a-b"], "FIRST-LAST"),
        (["--controller", "skyhook", "--seeds", "3,3"], "distinct"),
        (["--controller", "skyhook", "--param", "oops"], "key=value"),
        (["--controller", "hydraulic", "--param", "damping_n_s_per_m=1"], "no params"),
    ],
)  # fmt: skip
def test_bad_input_is_an_error_naming_it(args, message):
    result = CliRunner().invoke(main, ["evaluate", *args, "--duration", "2", "--warmup", "0"])
    assert result.exit_code == 2, result.output
    assert message in result.output


def test_the_spec_refuses_unknown_keys():
    with pytest.raises(ValidationError, match="extra"):
        EvaluateSpec(controller="skyhook", seed=3)


def test_untuned_starts_from_the_class_defaults():
    result = CliRunner().invoke(main, [
        "evaluate", "--controller", "skyhook", "--untuned", "--seeds", "0-1", "--duration",
        "2", "--warmup", "0", "--json",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["controller"]["min_damping_n_s_per_m"] == 200.0
