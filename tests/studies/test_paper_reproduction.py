"""Paper reproduction: paper mode within 0.3 % of every published figure; the CLI and its files."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from pydantic import ValidationError

from regen_suspension.cli import main
from regen_suspension.studies.paper import PUBLISHED, PaperTestConfig, reproduce
from regen_suspension.studies.paper_report import table_markdown

FAST = PaperTestConfig(sweep_amplitudes_m=(0.005, 0.01, 0.02), sweep_frequencies_hz=(1.0, 3.0, 5.0))


@pytest.fixture(scope="module")
def rep():
    return reproduce(FAST)


#: The reproduction claim of docs/physics.md §4 (worst achieved: +0.20 %, the mechanical force
#: at the peak, 19.08 N for 19.04 N).
PAPER_RTOL = 0.003


@pytest.mark.parametrize("name", list(PUBLISHED))
def test_paper_mode_reproduces_each_published_figure_within_0_3_pct(rep, name):
    assert rep.paper_figures[name] == pytest.approx(PUBLISHED[name], rel=PAPER_RTOL)


def test_paper_mode_shares_at_the_peak(rep):
    mech, elec = (rep.paper_figures[k] for k in ("mech_force_at_peak_n", "elec_force_at_peak_n"))
    assert 100 * mech / (mech + elec) == pytest.approx(42.74, abs=0.15)  # [0.05 points]


def test_physical_block(rep):
    block = rep.physical_block
    assert block["gear_ratio"] == pytest.approx(50.143, abs=5e-4)
    # the paper's figures, within half a unit of their last digit
    assert block["total_inertia_kg_m2"] == pytest.approx(1.2262e-3, abs=5e-8)
    assert block["transmission_mid_stroke_rad_per_m"] == pytest.approx(-46.19, abs=0.005)
    g_mid = 2 / (0.05 * np.sqrt(3) / 2)  # |g(0)| for equal rods of 0.05 m
    assert block["reflected_mass_mid_stroke_kg"] == pytest.approx(1.2262e-3 * g_mid**2, rel=5e-5)
    # peak generator speed max |r g(x) x'| over the cycle, on a dense grid by hand
    t = np.linspace(0, 1 / 3, 200001)
    x, v = 0.01 * np.sin(6 * np.pi * t), 0.01 * 6 * np.pi * np.cos(6 * np.pi * t)
    speed = (1 + 64 / 14) * (1 + 64 / 8) * 2 / np.sqrt(0.05**2 - (x + 0.025) ** 2) * np.abs(v)
    assert block["max_generator_speed_rad_s"] == pytest.approx(speed.max(), rel=5e-9)  # [1.5e-9]
    assert block["energy_balance_error"] <= 5e-8  # [1.6e-8]


def test_physical_model_departs_where_the_paper_is_not_physical(rep):
    """The physical valley is set by the electrical force (~30 N at mid-stroke on both
    strokes), far from the published -17.69 N (docs/physics.md §4)."""
    assert rep.physical_figures["valley_force_n"] < -25.0
    assert rep.physical_figures["valley_force_n"] == pytest.approx(-46.87, abs=0.005)  # docs
    # with the 20 %-per-stage loss applied consistently the energy efficiency is 0.8^2
    assert rep.physical_block["cycle_efficiency_pct"] == pytest.approx(64.0, rel=1e-6)


def test_sweep_grows_with_amplitude_and_frequency(rep):
    for sweep in (rep.paper_sweep, rep.physical_sweep):
        assert (sweep.peak_force_n[1:, :] > sweep.peak_force_n[:-1, :]).all()
        assert (sweep.peak_force_n[:, 1:] > sweep.peak_force_n[:, :-1]).all()
        assert (abs(sweep.mech_share_pct + sweep.elec_share_pct - 100) < 1e-9).all()
    # the paper's own sweep: efficiency falls as the mechanical share rises (Sect. 4.2)
    assert rep.paper_sweep.efficiency_pct[0, 0] == pytest.approx(101.3, rel=PAPER_RTOL)
    assert rep.paper_sweep.efficiency_pct[-1, -1] < rep.paper_sweep.efficiency_pct[0, 0]


def test_table_lists_every_figure(rep):
    text = table_markdown(rep)
    for name in PUBLISHED:
        assert f"{PUBLISHED[name]:.4g}" in text


def test_cli_json_and_files(tmp_path, monkeypatch):
    import regen_suspension.studies.paper as paper_module

    monkeypatch.setattr(paper_module, "PaperTestConfig", lambda: FAST)
    result = CliRunner().invoke(main, ["paper", "--out", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert set(doc["figures"]) == set(PUBLISHED)
    for entry in doc["figures"].values():
        assert set(entry) == {"published", "paper_mode", "physical"}
    assert {
        "gear_ratio",
        "total_inertia_kg_m2",
        "reflected_mass_mid_stroke_kg",
        "transmission_mid_stroke_rad_per_m",
        "max_generator_speed_rad_s",
        "energy_balance_error",
    } <= set(doc["physical"])
    assert doc["figures"]["peak_force_n"]["paper_mode"] > 0  # the paper's sign

    names = {p.name for p in tmp_path.iterdir()}
    assert {
        "table.csv",
        "table.md",
        "results.json",
        "fig6_force.png",
        "fig7_force_components.png",
        "fig8_power.png",
        "fig9_sweep_force.png",
        "fig10_sweep_energy.png",
    } <= names
    assert not [n for n in names if n.endswith(".tmp")]
    results = json.loads((tmp_path / "results.json").read_text())
    meta = results["provenance"]
    assert meta["version"] and meta["git_commit"]
    assert meta["config"]["test"]["amplitude_m"] == 0.01
    rows = list(
        csv.DictReader(
            line
            for line in (tmp_path / "table.csv").read_text().splitlines()
            if not line.startswith("#")
        )
    )
    assert {row["figure"] for row in rows} == set(PUBLISHED)
    for row in rows:
        assert abs(float(row["paper_deviation_pct"])) < 100 * PAPER_RTOL


@pytest.mark.parametrize(
    "command",
    [[sys.executable, "-m", "regen_suspension"], [shutil.which("regen-suspension") or "missing"]],
)
def test_entry_points(command):
    out = subprocess.run([*command, "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and "regen-suspension" in out.stdout


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"amplitude_m": -0.01}, "amplitude_m"),
        ({"samples_per_cycle": 10}, "samples_per_cycle"),
        ({"sweep_frequencies_hz": [3.0]}, "sweep_frequencies_hz"),
        ({"frequency": 3.0}, "frequency"),
    ],
)
def test_bad_test_config_names_the_field(data, field):
    with pytest.raises(ValidationError, match=field):
        PaperTestConfig.model_validate(data)


def test_amplitude_beyond_the_stroke_is_a_clear_error():
    from regen_suspension.models.mechanism import StrokeError

    with pytest.raises(StrokeError, match="outside the open stroke interval"):
        reproduce(PaperTestConfig(amplitude_m=0.03))
