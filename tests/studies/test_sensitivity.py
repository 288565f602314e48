"""The sensitivity study (studies/sensitivity.py): the best-load interpolation, the tornado's
spans, the variants changing what they name, and a small run whose README agrees with its
results.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from regen_suspension.designs.presets import VEHICLES, vehicle_rsa_v1
from regen_suspension.studies import sensitivity as S


def test_best_damping_is_the_parabolas_vertex_in_log_damping():
    damping = np.array([100.0, 200.0, 400.0, 800.0])
    x = np.log(damping)
    a_w = (x - np.log(300.0)) ** 2 + 1.0  # least a_w at 300 N s/m
    assert S.best_damping(damping, a_w) == pytest.approx(300.0, rel=1e-9)
    assert S.best_damping(damping, a_w[::-1] * 0 + np.arange(4.0)) == 100.0  # at the end


@pytest.mark.parametrize("parameter", S.PARAMETERS, ids=lambda p: p.name)
def test_each_variant_changes_its_parameter_and_keeps_the_baseline_at_its_value(parameter):
    preset, vehicle = vehicle_rsa_v1(), VEHICLES["passenger_v1"]
    same = parameter.apply(preset, vehicle, parameter.baseline)
    assert same[0].absorber == preset.absorber and same[1] == vehicle
    other = parameter.apply(preset, vehicle, parameter.values[0])
    assert (other[0].absorber, other[1]) != (preset.absorber, vehicle)


def test_stage_efficiency_variant_sets_the_catalogue_figure():
    preset, vehicle = vehicle_rsa_v1(), VEHICLES["passenger_v1"]
    varied, _ = S._stage_efficiency(preset, vehicle, 0.8)
    for stage in varied.absorber.gear.stages:
        assert 1.0 / (1.0 / stage.efficiency + S.DRAG_FRACTION_OF_RATED) == pytest.approx(0.8)


def test_a_small_study_writes_outputs_that_agree(tmp_path):
    result = S.run_sensitivity(duration_s=3.0, seeds=2)
    paths = S.write_outputs(result, tmp_path / "study")
    assert [p.name for p in paths] == list(S.OUTPUT_FILES)
    stored = json.loads((tmp_path / "study" / "results.json").read_text())["sensitivity"]
    readme = (tmp_path / "study" / "README.md").read_text()
    assert (tmp_path / "study" / "tornado.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(stored["cases"]) == 1 + sum(len(p.values) for p in S.PARAMETERS)
    for case in stored["cases"]:
        for row in case["rows"]:
            assert f"{row['weighted_rms_accel']:.4g}" in readme
            assert row["worst_ledger_error"] < 1e-4
    baseline = stored["cases"][0]["rows"]
    assert all(r["weighted_rms_accel_change"]["mean_pct"] == 0.0 for r in baseline)
    # the ranking lines are the spans, largest first
    bars = S.spans(stored, "C", "weighted_rms_accel")
    assert [b[2] - b[1] for b in bars] == sorted((b[2] - b[1] for b in bars), reverse=True)
    name, low, high = bars[0]
    assert f"a_w, class C: {name} {low:+.1f} to {high:+.1f} %" in readme
