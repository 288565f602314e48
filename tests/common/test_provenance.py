"""Result files: provenance (version, commit, config), strict JSON, atomic writes with the usual
permissions, output locations, and result sets replaced as a whole."""

from __future__ import annotations

import os
import stat
import subprocess
from pathlib import Path

import pytest
from provenance_helpers import COMMIT, IN_CHECKOUT, strict_loads

from regen_suspension import __version__
from regen_suspension.common import provenance
from regen_suspension.common.provenance import (
    OutputLocationError,
    check_output_file,
    check_output_folder,
    dumps,
    git_commit,
    replaced_folder,
    write_atomic,
)


# -- provenance -------------------------------------------------------------------------------
def test_commit_of_this_checkout_is_a_sha():
    if not IN_CHECKOUT:
        pytest.skip("the package is not imported from this git checkout")
    assert COMMIT.fullmatch(git_commit()), git_commit()
    meta = provenance.provenance({"a": 1})
    assert meta["version"] == __version__
    assert meta["config"] == {"a": 1}
    assert meta["git_commit"] == git_commit()


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@example.org", *args],
        cwd=repo, capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip


def test_commit_is_dirty_only_for_uncommitted_source_changes(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "experiments").mkdir()
    (tmp_path / "src" / "model.py").write_text("K = 1\n")
    (tmp_path / "experiments" / "results.json").write_text("{}\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "init")
    head = _git(tmp_path, "rev-parse", "HEAD")

    assert git_commit(tmp_path / "src") == head
    (tmp_path / "experiments" / "results.json").write_text('{"new": 1}\n')
    assert git_commit(tmp_path / "src") == head  # results are not sources
    (tmp_path / "src" / "model.py").write_text("K = 2\n")
    assert git_commit(tmp_path / "src") == head + "-dirty"


def test_commit_outside_a_checkout_is_unknown(tmp_path):
    assert git_commit(tmp_path) == "unknown"


def test_dumps_is_strict_json():
    assert strict_loads(dumps({"a": [1.5, None, "x"]})) == {"a": [1.5, None, "x"]}
    for value in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="JSON compliant"):
            dumps({"a": value})


# -- atomic writes ----------------------------------------------------------------------------
def test_write_atomic_keeps_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "table.csv"
    write_atomic(target, "old\n")

    with pytest.raises(TypeError):
        write_atomic(target, 12345)  # type: ignore[arg-type]
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    write_atomic(target, "new ±\n")
    assert target.read_bytes() == "new ±\n".encode()


@pytest.mark.parametrize(
    ("umask", "mode", "folder_mode"),
    [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775), (0o077, 0o600, 0o700)],
)
def test_files_and_result_folders_get_the_umask_permissions(tmp_path, umask, mode, folder_mode):
    previous = os.umask(umask)
    try:
        write_atomic(tmp_path / "a.txt", "x")
        write_atomic(tmp_path / "a.txt", "y")  # a replacement too
        with replaced_folder(tmp_path / "out", {"b.bin"}) as staging:
            write_atomic(staging / "b.bin", b"\x00")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "out" / "b.bin").stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == folder_mode


def test_write_atomic_creates_no_folder(tmp_path):
    with pytest.raises(FileNotFoundError):
        write_atomic(tmp_path / "missing" / "run.png", b"png")
    assert not (tmp_path / "missing").exists()


# -- result sets ------------------------------------------------------------------------------
OUTPUTS = ("table.md", "results.json", "fig.png")


def _old_set(out: Path) -> dict[str, bytes]:
    out.mkdir()
    (out / "README.md").write_text("not an output\n")
    (out / "notes").mkdir()
    (out / "notes" / "log.txt").write_text("kept\n")
    for name in OUTPUTS:
        (out / name).write_text(f"old {name}\n")
    return _contents(out)


def _contents(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_a_new_set_replaces_the_outputs_and_keeps_other_files(tmp_path):
    out = tmp_path / "results"
    old = _old_set(out)
    out.chmod(0o750)
    with replaced_folder(out, OUTPUTS) as staging:
        write_atomic(staging / "table.md", "new table\n")
        write_atomic(staging / "results.json", "{}\n")  # fig.png is no longer produced
    assert _contents(out) == {
        "README.md": old["README.md"],
        "notes/log.txt": old["notes/log.txt"],
        "table.md": b"new table\n",
        "results.json": b"{}\n",
    }
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # nothing left beside


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_interrupted_set_leaves_the_old_one(tmp_path, error):
    out = tmp_path / "results"
    old = _old_set(out)
    with pytest.raises(error), replaced_folder(out, OUTPUTS) as staging:
        write_atomic(staging / "table.md", "new table\n")
        raise error("interrupted between two files")
    assert _contents(out) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_failed_swap_is_undone(tmp_path, monkeypatch):
    out = tmp_path / "results"
    old = _old_set(out)
    rename = os.rename

    def rename_fails_into_place(source, destination):
        if Path(source).name == ".results.incoming":
            raise OSError("disk gone")
        rename(source, destination)

    monkeypatch.setattr(os, "rename", rename_fails_into_place)
    with pytest.raises(OSError, match="disk gone"), replaced_folder(out, OUTPUTS) as staging:
        write_atomic(staging / "table.md", "new table\n")
    assert _contents(out) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_set_killed_between_the_renames_is_recovered(tmp_path):
    out = tmp_path / "results"
    old = _old_set(out)
    os.rename(out, tmp_path / ".results.outgoing")  # the state a SIGKILL there leaves
    (tmp_path / ".results.incoming").mkdir()
    with replaced_folder(out, OUTPUTS) as staging:
        assert _contents(out) == old  # put back before the new run writes anything
        write_atomic(staging / "fig.png", b"new")
    assert _contents(out)["README.md"] == old["README.md"]
    assert _contents(out)["fig.png"] == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_an_undeclared_output_is_refused(tmp_path):
    out = tmp_path / "results"
    old = _old_set(out)
    with pytest.raises(ValueError, match=r"README\.md"), replaced_folder(out, OUTPUTS) as staging:
        write_atomic(staging / "README.md", "overwritten\n")
    assert _contents(out) == old


def test_a_symlinked_folder_is_replaced_behind_its_link(tmp_path):
    real = tmp_path / "real"
    _old_set(real)
    (tmp_path / "link").symlink_to(real)
    with replaced_folder(tmp_path / "link", OUTPUTS) as staging:
        write_atomic(staging / "table.md", "new\n")
    assert (tmp_path / "link").is_symlink()
    assert (real / "table.md").read_text() == "new\n"
    assert (real / "README.md").exists()


# -- output locations -------------------------------------------------------------------------
@pytest.fixture
def read_only(monkeypatch):
    """Make a path read-only (mode bits; as root, which ignores them, also for the check)."""
    made = []

    def make(path: Path) -> Path:
        path = path.resolve()
        path.chmod(0o555 if path.is_dir() else 0o444)
        made.append(path)
        if os.geteuid() == 0:
            writable = provenance._writable
            monkeypatch.setattr(
                provenance, "_writable", lambda p: Path(p).resolve() != path and writable(p)
            )
        return path

    yield make
    for path in made:
        path.chmod(0o755)


def test_good_output_locations_pass(tmp_path):
    check_output_folder(tmp_path / "new")
    check_output_folder(tmp_path)
    check_output_file(tmp_path / "run.png")
    (tmp_path / "run.png").write_bytes(b"old")
    check_output_file(tmp_path / "run.png")


def _file(folder: Path, name: str = "f") -> Path:
    (folder / name).write_text("")
    return folder / name


def _folder(folder: Path, name: str = "out") -> Path:
    (folder / name).mkdir()
    return folder / name


BAD_FOLDERS = {
    "a file": (lambda t, ro: _file(t), "is a file, not a folder"),
    "no parent": (lambda t, ro: t / "missing" / "out", "its parent .*missing does not exist"),
    "read-only parent": (lambda t, ro: ro(t) / "out", "parent folder .* is not writable"),
    "read-only folder": (lambda t, ro: ro(_folder(t)), "the folder is read-only"),
    "a root": (lambda t, ro: Path("/"), "file-system root"),
}
BAD_FILES = {
    "a folder": (lambda t, ro: t, "is a folder, not a file"),
    "no folder": (lambda t, ro: t / "missing" / "run.png", "folder .*missing does not exist"),
    "read-only folder": (lambda t, ro: ro(t) / "run.png", "folder .* is not writable"),
    "read-only file": (lambda t, ro: ro(_file(t)), "the file is read-only"),
}


@pytest.mark.parametrize(
    ("check", "case"),
    [(check_output_folder, case) for case in BAD_FOLDERS]
    + [(check_output_file, case) for case in BAD_FILES],
)
def test_bad_output_locations_name_the_path_and_the_reason(tmp_path, read_only, check, case):
    make, message = (BAD_FOLDERS if check is check_output_folder else BAD_FILES)[case]
    path = make(tmp_path, read_only)
    with pytest.raises(OutputLocationError, match=message) as error:
        check(path)
    assert str(path) in str(error.value)


def test_the_current_folder_cannot_be_replaced(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    for path in (Path("."), tmp_path, tmp_path / "sub"):
        with pytest.raises(OutputLocationError, match="is the current folder or contains it"):
            check_output_folder(path)
    check_output_folder(Path("below"))


def test_core_works_without_the_training_extra():
    """The physics, metrics and CLI need no gymnasium/torch: block gymnasium and import."""
    import sys

    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import regen_suspension\n"
        "from regen_suspension.simulation.simulator import QuarterCarSimulator\n"
        "from regen_suspension.cli import main\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
