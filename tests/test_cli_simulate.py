"""The simulate command: JSON document, plot, and clear errors."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from regen_suspension.cli import main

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
    doc = json.loads(result.output)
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
    assert doc["provenance"]["git_commit"]


def test_plot_is_written(tmp_path):
    target = tmp_path / "run.png"
    result = CliRunner().invoke(main, ["simulate", "--duration", "2", "--plot", str(target)])
    assert result.exit_code == 0, result.output
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--road-class", "Q"], "valid classes are A, B, C"),
        (["--speed", "0"], "speed_m_s"),
        (["--duration", "-3"], "duration_s"),
        (["--absorber", "hydraulic", "--damping", "100"], "applies to the linear"),
        (["--load-resistance", "-1"], "load_resistance_ohm"),
        (["--vehicle", "tank"], "valid: passenger"),
        (["--rsa-preset", "huge"], "valid: vehicle, prototype"),
    ],
)
def test_bad_input_is_a_usage_error(args, message):
    result = CliRunner().invoke(main, ["simulate", "--duration", "1", *args])
    assert result.exit_code == 2
    assert message in result.output
