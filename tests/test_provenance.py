"""Result files: provenance fields and atomic writes."""

from __future__ import annotations

import pytest

from regen_suspension import __version__
from regen_suspension.provenance import provenance, write_atomic


def test_provenance_records_version_commit_and_config():
    meta = provenance({"a": 1})
    assert meta["version"] == __version__
    assert meta["config"] == {"a": 1}
    assert meta["git_commit"]


def test_write_atomic_keeps_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "table.csv"
    write_atomic(target, "old\n")

    with pytest.raises(TypeError):
        write_atomic(target, 12345)  # type: ignore[arg-type]
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    write_atomic(target, "new\n")
    assert target.read_text() == "new\n"


def test_core_works_without_the_training_extra():
    """The physics, metrics and CLI need no gymnasium/torch: block gymnasium and import."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import regen_suspension\n"
        "from regen_suspension.physics.simulator import QuarterCarSimulator\n"
        "from regen_suspension.cli import main\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
