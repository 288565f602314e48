"""The benchmark (studies/benchmark.py, benchmark_report.py): an interrupted run resumes to
the same tables, a bad spec is an error naming its field, the summary's paired statistics,
per-car failures and the time traces."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from regen_suspension.cli import main
from regen_suspension.common.config import ConfigFileError
from regen_suspension.control.closed_loop import passive_rollout, rollout, trace_rollout
from regen_suspension.control.controllers import FixedLoad, Skyhook
from regen_suspension.designs.presets import RSA_PRESETS
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.quarter_car import EndStops, QuarterCar
from regen_suspension.models.road import IsoRoad
from regen_suspension.studies import benchmark as B
from regen_suspension.studies import benchmark_report as R

SPEC = """\
name: tiny
question: does the benchmark resume to the same table?
road_classes: [C]
speeds_m_s: [20]
seeds: 0-1
duration_s: 2
warmup_s: 0.5
fixed_loads_n_s_per_m: [150, 300, 600]
controllers:
  - controller: skyhook
  - controller: passive
    params: {damping_n_s_per_m: 1000}
trace: {labels: [best-fixed, skyhook], road_class: C, speed_m_s: 20, seed: 1, start_s: 0.5,
        seconds: 1}
"""


def _study(folder, text=SPEC):
    folder.mkdir()
    path = folder / "experiment.yaml"
    path.write_text(text)
    return B.load_spec(path)


def test_an_interrupted_benchmark_resumes_to_the_same_tables(tmp_path):
    whole = _study(tmp_path / "whole")
    runs = B.run_benchmark(whole, tmp_path / "whole")
    R.write_results(runs, whole, tmp_path / "whole")

    spec = _study(tmp_path / "cut")
    computed = []

    def interrupt(unit, was_computed):
        computed.append((unit.label, was_computed))
        if len(computed) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        B.run_benchmark(spec, tmp_path / "cut", on_unit=interrupt)
    assert len(list((tmp_path / "cut" / B.UNITS_FOLDER).glob("*.parquet"))) == 2
    assert not (tmp_path / "cut" / "summary.csv").exists()  # nothing half written

    resumed = []
    runs_cut = B.run_benchmark(spec, tmp_path / "cut", on_unit=lambda u, c: resumed.append(c))
    assert resumed == [False, False, True, True, True]  # the two saved units are not redone
    pd.testing.assert_frame_equal(runs, runs_cut, check_exact=True)
    R.write_results(runs_cut, spec, tmp_path / "cut")
    for name in ("runs.csv", "summary.csv", "summary.md"):
        assert (tmp_path / "cut" / name).read_text() == (tmp_path / "whole" / name).read_text()
    assert (tmp_path / "cut" / "experiment.yaml").exists()  # the spec is kept


def test_a_damaged_saved_unit_is_recomputed_and_stale_ones_removed(tmp_path):
    spec = _study(tmp_path / "s")
    B.run_benchmark(spec, tmp_path / "s")
    cache = tmp_path / "s" / B.UNITS_FOLDER
    damaged = sorted(cache.glob("*.parquet"))[0]
    damaged.write_bytes(b"not parquet")
    (cache / "0000stale.parquet").write_bytes(b"old")
    flags = []
    B.run_benchmark(spec, tmp_path / "s", on_unit=lambda u, c: flags.append(c))
    assert flags.count(True) == 1
    assert not (cache / "0000stale.parquet").exists()


def test_the_outputs_record_the_spec_version_and_commit(tmp_path):
    spec = _study(tmp_path / "s")
    runs = B.run_benchmark(spec, tmp_path / "s")
    R.write_results(runs, spec, tmp_path / "s")
    folder = tmp_path / "s"
    assert {p.name for p in folder.iterdir()} >= set(R.OUTPUTS) - {"perturbation.csv"}
    import json

    meta = json.loads((folder / "provenance.json").read_text())
    assert meta["config"]["name"] == "tiny" and meta["version"] and meta["git_commit"]
    assert [u["label"] for u in meta["config"]["units"]] == [
        "fixed 150", "fixed 300", "fixed 600", "skyhook", "passive"]  # fmt: skip
    assert "git_commit" in pd.read_parquet(folder / "summary.parquet").attrs["provenance"]
    # one row per run: units x cells x seeds
    assert len(pd.read_csv(folder / "runs.csv")) == 5 * 1 * 2


BAD = [
    ("road_clases: [C]\n", "road_clases: Extra inputs are not permitted"),
    ("seeds: [0, 1000]\n", "seeds: .*tuning roads"),
    ("fixed_loads_n_s_per_m: [300, 150, 600]\n", "fixed_loads_n_s_per_m: .*increasing"),
    ("controllers:\n  - controller: skyhook\n    params: {sky_damping_n_s_per_m: -1}\n",
     "controllers.0.*sky_damping_n_s_per_m"),
    ("controllers:\n  - controller: skyhok\n", "controllers.0.controller: unknown controller"),
    ("controllers:\n  - controller: passive\n    params: {damping: 1}\n",
     "controllers.0: .*damping_n_s_per_m only"),
    ("controllers:\n  - controller: skyhook\n  - controller: skyhook\n", "labels must be unique"),
    ("trace: {labels: [lqr]}\n", "trace.labels"),
    ("trace: {labels: [best-fixed], start_s: 1.5, seconds: 1}\n", "beyond the window"),
    ("speeds_m_s: [20, 400]\n", r"speeds_m_s\[1\]"),
]  # fmt: skip


@pytest.mark.parametrize(("override", "message"), BAD)
def test_a_bad_spec_is_an_error_naming_the_field(tmp_path, override, message):
    document = {**yaml.safe_load(SPEC), **yaml.safe_load(override)}
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    with pytest.raises(ConfigFileError, match=message):
        B.load_spec(path)
    result = CliRunner().invoke(main, ["benchmark", str(path), "--no-progress"])
    assert result.exit_code == 2 and "experiment.yaml:" in result.output


def _runs(aw, harvest, tyre, travel, labels, fixed):
    """A synthetic runs table: one class and speed, rows per label x seed."""
    rows = []
    for k, label in enumerate(labels):
        for s in range(len(aw[k])):
            rows.append({"label": label, "controller": "fixed-load" if fixed[k] else "skyhook",
                         "fixed_damping_n_s_per_m": fixed[k] or math.nan, "road_class": "C",
                         "speed_m_s": 20.0, "seed": s, "road_perturbation_ulp": 0,
                         "failure_code": 0,
                         "weighted_rms_accel": aw[k][s], "mean_harvested_power_w": harvest[k][s],
                         "rms_dynamic_tire_load_ratio": tyre[k][s],
                         "max_suspension_travel": travel[k][s], "bump_stop_hits": 0.0})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_summary_pairs_every_entry_with_the_best_fixed_load():
    spec = B.BenchmarkSpec(name="s", question="q", road_classes=("C",), speeds_m_s=(20.0,),
                           seeds=(0, 1, 2), duration_s=1.0,
                           fixed_loads_n_s_per_m=(100.0, 200.0, 400.0))  # fmt: skip
    aw = [[1.0, 1.2, 1.1], [0.9, 1.0, 0.95], [1.1, 1.3, 1.2], [0.8, 0.95, 0.9]]
    harvest = [[10, 11, 12], [20, 22, 21], [30, 31, 32], [21, 23, 22]]
    tyre = [[0.3] * 3, [0.35] * 3, [0.4] * 3, [0.34, 0.35, 0.36]]
    labels = ["fixed 100", "fixed 200", "fixed 400", "law"]
    runs = _runs(aw, harvest, tyre, tyre, labels, [100.0, 200.0, 400.0, None])
    summary, best = R.summarize(runs, spec)
    assert best[0]["label"] == "fixed 200" and not best[0]["at_sweep_end"]
    law = summary.set_index("label").loc["law"]
    change = 100 * (np.array(aw[3]) / np.array(aw[1]) - 1)  # paired per road
    assert law["d_aw_pct"] == pytest.approx(change.mean())
    half = 4.302652729911275 * change.std(ddof=1) / math.sqrt(3)  # t(0.975, 2)
    assert law["d_aw_pct_ci"] == pytest.approx(half)
    assert law["d_harvest_w"] == pytest.approx(1.0) and law["d_harvest_w_ci"] == pytest.approx(0)
    assert law["weighted_rms_accel"] == pytest.approx(np.mean(aw[3]))
    front = summary.set_index("label")["on_fixed_front"]
    # 200 beats 100 in both; 400 harvests most
    assert not front["fixed 100"] and front["fixed 200"] and front["fixed 400"]
    table = R.law_table(summary, "law", spec)
    assert f"{change.mean():+.1f} ± {half:.1f} %" in table


SOFT = QuarterCar(
    end_stops=EndStops(stiffness_n_per_m=1e3, cubic_stiffness_n_per_m3=0.0,
                       solid_stiffness_n_per_m=0.0, damping_n_s_per_m=0.0)
)  # fmt: skip


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide")
def test_a_failed_car_is_recorded_and_the_others_go_on():
    preset = RSA_PRESETS["vehicle"]()
    roads = [IsoRoad(road_class=c).profile(400.0, np.random.default_rng(3)) for c in "HB"]
    law = FixedLoad(load_resistance_ohm=math.inf)  # open circuit: the stops alone
    m = rollout(preset, [SOFT, QuarterCar()], law, roads, 20.0, 3.0, 0.5, failures="record")
    assert list(m["failure_code"]) == [1, 0]
    assert np.isnan(m["weighted_rms_accel"][0]) and np.isfinite(m["weighted_rms_accel"][1])
    with pytest.raises(RuntimeError, match="car 0"):
        rollout(preset, [SOFT, QuarterCar()], law, roads, 20.0, 3.0, 0.5)
    # a passive damper has no mechanism to leave: the same stops only travel further
    m = passive_rollout(LinearDamper(coefficient_n_s_per_m=1.0), [SOFT, QuarterCar()], roads,
                        20.0, 3.0, 0.5, failures="record")  # fmt: skip
    assert list(m["failure_code"]) == [0, 0] and np.all(np.isfinite(m["weighted_rms_accel"]))


def test_a_trace_is_the_rollouts_run_on_that_road():
    preset, car = RSA_PRESETS["vehicle_v1"](), QuarterCar()
    road = IsoRoad(road_class="C").profile(100.0, np.random.default_rng(1))
    law = Skyhook()
    m = rollout(preset, car, law, [road], 20.0, 2.0, 0.5)
    whole = trace_rollout(preset, car, law, road, 20.0, 0.0, 2.0, 0.5)
    # samples at the start of each physics step (the rectangle rule of the window's sums)
    assert whole["time_s"][0] == pytest.approx(0.0, abs=1e-12)
    assert whole["time_s"][-1] == pytest.approx(2.0 - 0.001)
    a_w = math.sqrt(np.mean(whole["weighted_accel_m_s2"] ** 2))
    assert a_w == pytest.approx(m["weighted_rms_accel"][0], rel=1e-9)
    part = trace_rollout(preset, car, law, road, 20.0, 1.0, 0.5, 0.5)
    assert np.array_equal(part["body_accel_m_s2"], whole["body_accel_m_s2"][1000:1500])
    assert np.all(part["load_resistance_ohm"] > 0)


def test_worker_processes_give_the_sequential_table_and_the_cli_writes_the_set(tmp_path):
    sequential = _study(tmp_path / "one")
    runs = B.run_benchmark(sequential, tmp_path / "one")
    spec = _study(tmp_path / "two")
    pooled = B.run_benchmark(spec, tmp_path / "two", workers=2)
    pd.testing.assert_frame_equal(runs, pooled, check_exact=True)
    result = CliRunner().invoke(main, ["benchmark", str(tmp_path / "two" / "experiment.yaml"),
                                       "--no-progress"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "class C 20 m/s: best fixed load" in result.output
    assert {p.name for p in (tmp_path / "two").iterdir()} >= set(R.OUTPUTS) - {"perturbation.csv"}


def test_a_saved_units_key_covers_every_module_its_rows_depend_on():
    """The key hashes UNIT_ROOTS and every package module they import: every module a unit
    loads must be among them; the report's code is not, so a change there reuses the saved
    units."""
    import subprocess
    import sys

    from regen_suspension.common import sources

    code = (
        "import sys, regen_suspension.studies.benchmark\n"
        "print('\\n'.join(m for m in list(sys.modules) if m.startswith('regen_suspension.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    hashed = sources.import_closure(B.UNIT_ROOTS)
    missing = sorted(set(out.stdout.split()) - hashed)
    assert not missing, missing
    assert "regen_suspension.studies.benchmark_report" not in hashed


def test_a_units_rows_are_its_cars_each_run_alone(tmp_path):
    """The unit runs its cars seed-major (balanced_order: every chunk of the batch gets a share
    of every cell) and gives each row back to its class, speed and seed: each equal, to the bit,
    to that car run alone."""
    spec = _study(tmp_path / "s", SPEC.replace("road_classes: [C]", "road_classes: [C, E]")
                  .replace("speeds_m_s: [20]", "speeds_m_s: [10, 20]"))  # fmt: skip
    roads, speeds, index = B.study_roads(spec)
    order = B.balanced_order(index)
    assert [index[k][2] for k in order] == [0, 0, 0, 0, 1, 1, 1, 1]  # seed-major
    unit = next(u for u in B.units(spec) if u.label == "skyhook")
    rows = B.run_unit(spec, unit)
    assert list(zip(rows["road_class"], rows["speed_m_s"], rows["seed"], strict=True)) == index
    for k in (3, 6):  # (C, 20 m/s, seed 1) and (E, 20 m/s, seed 0)
        alone = rollout(RSA_PRESETS[spec.rsa_preset](), spec.corner, unit.law, [roads[k]],
                        speeds[k], spec.duration_s, spec.warmup_s, failures="record")  # fmt: skip
        for name, values in alone.items():
            assert np.array_equal(rows[name].iloc[k], values[0], equal_nan=True), name
