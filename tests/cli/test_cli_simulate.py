"""The simulate command: strict JSON document, plot, and clear errors."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner
from provenance_helpers import COMMIT, strict_loads

from regen_suspension import __version__
from regen_suspension.cli import main
from regen_suspension.common.provenance import dumps
from regen_suspension.metrics.ride import ride_metrics_from_signals, ride_metrics_from_sums
from regen_suspension.studies.simulate import SimulateSpec, simulate

METRICS = {
    "weighted_rms_accel", "rms_body_accel", "vdv", "rms_suspension_travel",
    "max_suspension_travel", "rms_dynamic_tire_load_ratio", "tire_liftoff_fraction",
    "mean_harvested_power_w", "mean_input_power_w", "mean_absorber_power_w",
    "energy_balance_error",
}  # fmt: skip


@pytest.mark.parametrize(
    "args",
    [
        ["--absorber", "rsa"],
        ["--absorber", "rsa", "--load-resistance", "inf"],
        ["--absorber", "linear", "--damping", "1500"],
        ["--absorber", "hydraulic", "--vehicle", "passenger"],
    ],
)
def test_json_document(args):
    result = CliRunner().invoke(
        main, ["simulate", *args, "--road-class", "C", "--speed", "20", "--duration", "5",
               "--seed", "3", "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    doc = strict_loads(result.output)
    assert set(doc["metrics"]) >= METRICS
    assert set(doc["vehicle"]) == {
        "sprung_mass",
        "unsprung_mass",
        "spring_stiffness",
        "tire_stiffness",
        "tire_damping",
    }
    assert {"class", "gd_n0", "n0", "waviness", "n_min", "n_max", "speed"} <= set(doc["road"])
    assert doc["road"]["gd_n0"] == pytest.approx(256e-6)
    assert doc["metrics"]["energy_balance_error"] < 1e-4
    assert doc["undefined_metrics"] == {}
    meta = doc["provenance"]
    assert meta["version"] == __version__ and COMMIT.fullmatch(meta["git_commit"])
    assert meta["config"]["seed"] == 3 and meta["config"]["absorber"] == args[1]


def test_open_circuit_is_a_string_in_json():
    result = CliRunner().invoke(
        main, ["simulate", "--load-resistance", "inf", "--duration", "2", "--json"]
    )
    assert result.exit_code == 0, result.output
    doc = strict_loads(result.output)
    assert doc["absorber"]["load_resistance_ohm"] == "open_circuit"
    assert doc["provenance"]["config"]["load_resistance_ohm"] == "open_circuit"


def test_undefined_metrics_are_null_with_a_reason():
    run = simulate(SimulateSpec(duration_s=1.0), record=False)
    broken = dataclasses.replace(
        run, metrics={**run.metrics, "energy_balance_error": math.nan, "vdv": math.inf}
    )
    doc = strict_loads(dumps(broken.as_json()))  # dumps raises on NaN or infinity
    assert doc["metrics"]["energy_balance_error"] is None and doc["metrics"]["vdv"] is None
    assert "zero energy throughput" in doc["undefined_metrics"]["energy_balance_error"]
    assert doc["undefined_metrics"]["vdv"] == "the value is inf"
    assert doc["metrics"]["weighted_rms_accel"] == run.metrics["weighted_rms_accel"]


def test_crest_factor_of_a_still_car_is_finite():
    """a_w = 0 (a car at rest): the crest factor is 0, not 0/0."""
    zeros = np.zeros(2)
    sums = SimpleNamespace(
        duration_s=np.ones(2), sum_weighted_accel_sq=zeros, sum_body_accel_sq=zeros,
        sum_weighted_accel_4=zeros, max_weighted_accel=zeros, sum_deflection_sq=zeros,
        max_deflection=zeros, bump_stop_hits=zeros, rebound_stop_hits=zeros,
        sum_dynamic_tire_load_sq=zeros, static_tire_load_n=3000.0, liftoff_time_s=zeros,
    )  # fmt: skip
    for metrics in (
        ride_metrics_from_sums(sums),
        ride_metrics_from_signals(np.zeros((2, 500)), np.zeros((2, 500)), np.full((2, 500), 3e3),
                                  3e3, 1000.0, 0.075, 0.075),
    ):  # fmt: skip
        assert all(np.isfinite(v).all() for v in metrics.values())
        assert metrics["crest_factor"].tolist() == [0.0, 0.0]
    sums.max_weighted_accel, sums.sum_weighted_accel_sq = np.full(2, 3.0), np.full(2, 4.0)
    assert ride_metrics_from_sums(sums)["crest_factor"].tolist() == [1.5, 1.5]


def test_plot_is_written(tmp_path):
    target = tmp_path / "run.png"
    result = CliRunner().invoke(main, ["simulate", "--duration", "2", "--plot", str(target)])
    assert result.exit_code == 0, result.output
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--road-class", "Q"], "valid classes are A, B, C"),
        (["--speed", "0"], "speed_m_s"),
        (["--duration", "-3"], "duration_s"),
        (["--absorber", "hydraulic", "--damping", "100"], "applies to the linear"),
        (["--load-resistance", "-1"], "load_resistance_ohm"),
        (["--vehicle", "tank"], "valid: passenger"),
        (["--rsa-preset", "huge"], "valid: vehicle, vehicle_v1, prototype"),
    ],
)
def test_bad_input_is_a_usage_error(args, message):
    result = CliRunner().invoke(main, ["simulate", "--duration", "1", *args])
    assert result.exit_code == 2
    assert message in result.output
