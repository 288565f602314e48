"""The commands' outputs: locations checked before any computing, the paper's result set
replaced as a whole, strict JSON with provenance."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from click.testing import CliRunner
from PIL import Image
from provenance_helpers import COMMIT, strict_loads

import regen_suspension.studies.paper as paper_module
import regen_suspension.studies.simulate as simulate_module
import regen_suspension.studies.validation as validation_module
from regen_suspension import __version__
from regen_suspension.cli import main
from regen_suspension.common import provenance
from regen_suspension.studies import paper_report
from regen_suspension.studies.paper import PaperTestConfig, reproduce

FAST = PaperTestConfig(sweep_amplitudes_m=(0.005, 0.01, 0.02), sweep_frequencies_hz=(1.0, 3.0, 5.0))


@pytest.fixture
def no_computing(monkeypatch):
    """Every command's computation raises: a location error must come before it."""

    def computed(*args, **kwargs):
        raise AssertionError("the computation ran")

    monkeypatch.setattr(paper_module, "reproduce", computed)
    monkeypatch.setattr(simulate_module, "simulate", computed)
    monkeypatch.setattr(validation_module, "run_validation", computed)


@pytest.fixture
def unwritable(monkeypatch):
    """A folder the check sees as unwritable (as root, mode bits alone do not stop writing)."""

    def make(folder: Path) -> Path:
        folder.mkdir(exist_ok=True)
        folder.chmod(0o555)
        if os.geteuid() == 0:
            writable = provenance._writable
            monkeypatch.setattr(
                provenance, "_writable", lambda p: Path(p).resolve() != folder and writable(p)
            )
        return folder

    return make


def _bad_locations(tmp: Path, unwritable) -> list[tuple[list[str], Path, str]]:
    (tmp / "a_file").write_text("")
    return [
        (["paper", "--out", str(tmp / "a_file")], tmp / "a_file", "file"),
        (["paper", "--out", str(tmp / "no" / "out")], tmp / "no", "does not exist"),
        (["validate", "--out", str(unwritable(tmp / "ro"))], tmp / "ro", "read-only"),
        (["validate", "--out", str(tmp / "ro" / "out")], tmp / "ro", "not writable"),
        (["simulate", "--plot", str(tmp / "no" / "run.png")], tmp / "no", "does not exist"),
        (["simulate", "--plot", str(tmp / "ro" / "run.png")], tmp / "ro", "not writable"),
        (["simulate", "--plot", str(tmp)], tmp, "is a directory"),
    ]


def test_bad_output_locations_fail_before_computing_without_traceback(
    tmp_path, no_computing, unwritable
):
    for args, named, reason in _bad_locations(tmp_path, unwritable):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2, (args, result.output)
        assert "Traceback" not in result.output
        assert str(named) in result.output and reason in result.output, result.output
    assert not (tmp_path / "no").exists()  # --plot and --out create no parent folders
    (tmp_path / "ro").chmod(0o755)


def test_paper_result_set_is_replaced_as_a_whole(tmp_path, monkeypatch):
    out = tmp_path / "paper_reproduction"
    out.mkdir()
    (out / "README.md").write_text("committed, not an output\n")
    rep = reproduce(FAST)
    paper_report.write_outputs(rep, out)
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(first) == {"README.md", *paper_report.OUTPUT_FILES}

    def interrupted(rep, path):
        raise KeyboardInterrupt

    monkeypatch.setitem(paper_report.FIGURES, "fig8_power.png", interrupted)
    with pytest.raises(KeyboardInterrupt):
        paper_report.write_outputs(rep, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_reproduction"]


def test_paper_json_and_files_are_strict_with_provenance(tmp_path, monkeypatch):
    monkeypatch.setattr(paper_module, "PaperTestConfig", lambda: FAST)
    result = CliRunner().invoke(main, ["paper", "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    assert set(strict_loads(result.output)["figures"]) == set(paper_module.PUBLISHED)
    out = tmp_path / "out"
    meta = strict_loads((out / "results.json").read_text())["provenance"]
    assert meta["version"] == __version__ and COMMIT.fullmatch(meta["git_commit"])
    assert meta["config"]["test"]["sweep_amplitudes_m"] == [0.005, 0.01, 0.02]
    stamp = f"regen-suspension {__version__}, commit {meta['git_commit']}"
    assert (out / "table.csv").read_text().startswith(f"# {stamp}")
    assert stamp in (out / "table.md").read_text()
    for name in paper_report.FIGURES:
        png = Image.open(out / name)
        assert png.text["Software"] == stamp
        assert strict_loads(png.text["Comment"]) == meta["config"]
