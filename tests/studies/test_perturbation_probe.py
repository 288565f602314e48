"""The benchmark's last-bit probe (issue 21): entries run again on roads moved up by one ulp,
each cell marked chaotic where a road's a_w moved by more than the threshold, and every
summary row's a_w half width, with the roads a chaotic cell would need."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from regen_suspension.common.config import ConfigFileError
from regen_suspension.studies import benchmark as B
from regen_suspension.studies import benchmark_report as R

SPEC = """\
name: probe
question: which cells amplify a last-bit change?
road_classes: [B, H]
speeds_m_s: [25]
seeds: 0-3
duration_s: 10
warmup_s: 0.5
fixed_loads_n_s_per_m: [0, 150, 600]
perturbation: {labels: [open circuit], threshold: 1.0e-6, target_half_width_pct: 2}
"""


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("probe")
    (folder / "experiment.yaml").write_text(SPEC)
    spec = B.load_spec(folder / "experiment.yaml")
    runs = B.run_benchmark(spec, folder)
    result = R.write_results(runs, spec, folder)
    return spec, runs, result, folder


def test_the_probe_runs_its_entry_on_roads_one_ulp_up(probed):
    spec, runs, _, _ = probed
    probes = [u for u in B.units(spec) if u.perturbed]
    assert [u.label for u in probes] == ["open circuit"] and probes[0].name.endswith("ulp]")
    moved = runs[runs["road_perturbation_ulp"] == 1]
    assert set(moved["label"]) == {"open circuit"} and len(moved) == 2 * 4


def test_a_smooth_cell_is_stable_and_a_rough_one_chaotic(probed):
    folder = probed[3]
    table = pd.read_csv(folder / "perturbation.csv").set_index("road_class")
    smooth, rough = table.loc["B"], table.loc["H"]
    # the change is there and stays in the last bits (measured 1e-15); on the rough roads the
    # stops' kinks amplify it (8e-5 after 10 s, 6e-10 after 3 s: it grows with time)
    assert 0 < smooth["aw_change_max"] < 1e-12
    assert not smooth["chaotic"] and smooth["roads_over_threshold"] == 0
    assert rough["chaotic"] and rough["aw_change_max"] > 1e-5
    text = (folder / "summary.md").read_text()
    assert "## Sensitivity to the last bit" in text and "| H | 25 m/s | 4 |" in text


def test_the_summary_marks_cells_and_gives_half_widths(probed):
    folder = probed[3]
    summary = pd.read_csv(folder / "summary.csv")
    assert set(summary.loc[summary["road_class"] == "H", "chaotic"]) == {True}
    assert set(summary.loc[summary["road_class"] == "B", "chaotic"]) == {False}
    half = summary["weighted_rms_accel_hi"] - summary["weighted_rms_accel"]
    assert np.allclose(summary["aw_half_width_pct"], 100 * half / summary["weighted_rms_accel"])
    wide = summary["aw_half_width_pct"] > 2.0
    assert (summary.loc[wide, "roads_for_target"] > summary.loc[wide, "n_seeds"]).all()
    assert (summary.loc[~wide, "roads_for_target"] == summary.loc[~wide, "n_seeds"]).all()
    runs = pd.read_csv(folder / "runs.csv")  # the probe's runs are not the study's
    assert (runs["road_perturbation_ulp"] == 0).all()


def test_a_probe_of_an_unknown_entry_is_refused_by_name(tmp_path):
    path = tmp_path / "experiment.yaml"
    path.write_text(SPEC.replace("labels: [open circuit]", "labels: [skyhook]"))
    with pytest.raises(ConfigFileError, match=r"perturbation.labels: \['skyhook'\]"):
        B.load_spec(path)
