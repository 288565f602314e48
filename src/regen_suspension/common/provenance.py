"""Result files: what every one records (package version, git commit, resolved config) and how
they are written: strict JSON, atomic replacement with the usual permissions, output locations
checked before any computing, and a multi-file result set replaced as a whole."""

from __future__ import annotations

import json
import os
import platform
import secrets
import shutil
import subprocess
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .version import __version__

#: What results depend on: a change here (uncommitted) marks the commit ``-dirty``; result
#: files written into ``experiments/`` do not.
SOURCE_PATHS = ("src", "envs", "agents", "pyproject.toml")


def _git(args: list[str], cwd: Path) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, capture_output=True, text=True, check=True
    ).stdout.strip()


def git_commit(where: Path | None = None) -> str:
    """The commit of the checkout holding ``where`` (default: this package), with ``-dirty``
    for uncommitted changes to tracked files under ``SOURCE_PATHS``, or ``unknown`` outside
    a git checkout."""
    here = Path(__file__).resolve().parent if where is None else Path(where)
    try:
        commit = _git(["rev-parse", "HEAD"], here)
        top = Path(_git(["rev-parse", "--show-toplevel"], here))
        dirty = _git(["status", "--porcelain", "--untracked-files=no", "--", *SOURCE_PATHS], top)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("model name", "Hardware", "cpu model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def host() -> dict[str, Any]:
    """The machine a result was computed on: the CPU, the vector level numpy dispatches to
    and the one numba compiles for, the C library and the numerical libraries' versions.
    Results do not depend on these (``docs/reproducibility.md``); they are recorded so that
    a difference can be traced."""
    import numba
    import numpy as np
    import scipy
    from llvmlite import binding
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__

    numba_cpu = numba.config.CPU_NAME or binding.get_host_cpu_name()
    features = numba.config.CPU_FEATURES
    return {
        "cpu": _cpu_model(),
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "system": f"{platform.system()} {platform.release()}",
        "libc": " ".join(platform.libc_ver()) or "unknown",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numpy_simd": {
            "baseline": list(__cpu_baseline__),
            "dispatched": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)],
        },
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "numba_target": numba_cpu + ("" if features is None else f" [{features}]"),
        "numba_svml": not numba.config.DISABLE_INTEL_SVML,
        "emulated_level": {k: os.environ[k] for k in _LEVEL_SWITCHES if k in os.environ},
    }


#: the environment switches that lower a library's CPU level (``tests/cpu_levels.py``)
_LEVEL_SWITCHES = ("NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES",
                   "GLIBC_TUNABLES", "OPENBLAS_CORETYPE", "ATEN_CPU_CAPABILITY",
                   "DNNL_MAX_CPU_ISA")  # fmt: skip


def provenance(config: Any) -> dict[str, Any]:
    """Version, commit, host and the JSON-able config of a run."""
    return {
        "package": "regen-suspension",
        "version": __version__,
        "git_commit": git_commit(),
        "host": host(),
        "config": config,
    }


def dumps(obj: Any) -> str:
    """Strict JSON (RFC 8259): a NaN or infinity is an error here, never ``NaN``/``Infinity``
    in a file that other parsers reject."""
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


# -- output locations -------------------------------------------------------------------------
class OutputLocationError(ValueError):
    """An output path that cannot be written; the message names the path and the reason."""


def _writable(path: Path) -> bool:
    return os.access(path, os.W_OK | (os.X_OK if os.path.isdir(path) else 0))


def check_output_file(path: Path) -> None:
    """Raise ``OutputLocationError`` unless ``path`` can be written as a file: its folder must
    exist (it is not created) and be writable, and ``path`` must not be a folder or a
    read-only file."""
    path = Path(path)
    parent = path.resolve().parent
    if path.is_dir():
        raise OutputLocationError(f"{path} is a folder, not a file")
    if not parent.is_dir():
        raise OutputLocationError(f"cannot write {path}: the folder {parent} does not exist")
    if not _writable(parent):
        raise OutputLocationError(f"cannot write {path}: the folder {parent} is not writable")
    if path.exists() and not _writable(path):
        raise OutputLocationError(f"cannot write {path}: the file is read-only")


def check_output_folder(path: Path) -> None:
    """Raise ``OutputLocationError`` unless a result set can replace the folder ``path``
    (see ``replaced_folder``): ``path`` is a writable folder or does not exist yet, and its
    parent folder exists and is writable (the new set is built there, then swapped in)."""
    path = Path(path)
    target = path.resolve()
    parent = target.parent
    if target.exists() and not target.is_dir():
        raise OutputLocationError(f"{path} is a file, not a folder")
    if target == parent or os.path.ismount(target):
        raise OutputLocationError(f"{path} is a file-system root; choose a folder inside it")
    if not parent.is_dir():
        raise OutputLocationError(
            f"cannot create the folder {path}: its parent {parent} does not exist"
        )
    if _contains_cwd(target):
        raise OutputLocationError(
            f"{path} is the current folder or contains it; the result set replaces the whole "
            "folder, so choose one below the current folder"
        )
    if not _writable(parent):
        raise OutputLocationError(
            f"cannot write {path}: its parent folder {parent} is not writable (the new result "
            "set is built there and swapped in)"
        )
    if target.is_dir() and not _writable(target):
        raise OutputLocationError(f"cannot write into {path}: the folder is read-only")


def _contains_cwd(target: Path) -> bool:
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the current folder was deleted
        return False
    return cwd == target or target in cwd.parents


# -- writing ----------------------------------------------------------------------------------
def write_atomic(path: Path, data: str | bytes) -> None:
    """Write a file so that readers see the old or the new content, never a partial one. The
    folder must exist. Text is UTF-8. The file gets the permissions ``open()`` would give a
    new file (0o666 less the umask)."""
    path = Path(path)
    fd, tmp = _create_exclusive(path.parent, path.name)
    try:
        binary = isinstance(data, bytes)
        with os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else "utf-8") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _create_exclusive(folder: Path, name: str) -> tuple[int, Path]:
    """A new temporary file next to the target. Unlike ``tempfile.mkstemp`` (mode 0o600) it is
    created with mode 0o666, which the kernel reduces by the umask (and a default ACL), so the
    umask is never read or changed (``os.umask`` can only be read by setting it, which races
    with other threads)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = folder / f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name for {folder / name}")


@contextmanager
def replaced_folder(out_dir: Path, outputs: Collection[str]) -> Iterator[Path]:
    """Replace the result set in ``out_dir`` as a whole.

    Yields an empty staging folder next to ``out_dir`` into which the block writes the files
    named in ``outputs`` (only those). When the block completes, every entry of the old
    ``out_dir`` that is not an output (a README, say) is linked into the staging folder, which
    then takes the place of ``out_dir`` by two renames; if the second fails the first is
    undone. An error or interruption in the block (or in the swap) leaves ``out_dir`` as it
    was. A run killed between the two renames leaves the old set complete next to
    ``out_dir``; the next run puts it back before it starts. So ``out_dir`` holds the old set
    or the new one, never a mix.
    """
    target = Path(out_dir).resolve()  # a symlinked folder: replace the folder it points to
    check_output_folder(target)
    staging = target.with_name(f".{target.name}.incoming")
    backup = target.with_name(f".{target.name}.outgoing")
    _recover(target, backup)
    _remove(staging)  # left by a killed run
    os.mkdir(staging, 0o777)  # the umask applies
    try:
        if target.is_dir():
            shutil.copymode(target, staging)
        yield staging
        _check_outputs(staging, outputs)
        if target.is_dir():
            _carry_over(target, staging, outputs)
        _swap(target, staging, backup)
    except BaseException:
        _remove(staging)
        raise
    _remove(backup)


def _recover(target: Path, backup: Path) -> None:
    """Undo what a killed run left: a complete old set whose folder was renamed away (and the
    new set never renamed in) goes back; an old set already replaced is removed."""
    if not os.path.lexists(backup):
        return
    if os.path.lexists(target):
        _remove(backup)
    else:
        os.rename(backup, target)


def _check_outputs(staging: Path, outputs: Collection[str]) -> None:
    extra = sorted(set(os.listdir(staging)) - set(outputs))
    if extra:
        raise ValueError(f"wrote {extra}, which are not among the declared outputs")


def _carry_over(target: Path, staging: Path, outputs: Collection[str]) -> None:
    """Hard-link (or copy) the entries of ``target`` that are not outputs into ``staging``."""
    for entry in os.scandir(target):
        if entry.name in outputs:
            continue
        destination = staging / entry.name
        if entry.is_symlink():
            os.symlink(os.readlink(entry.path), destination)
        elif entry.is_dir():
            shutil.copytree(entry.path, destination, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry.path, destination)


def _link_or_copy(source: str, destination: str | Path) -> None:
    try:
        os.link(source, destination)
    except OSError:  # a file system without hard links
        shutil.copy2(source, destination)


def _swap(target: Path, staging: Path, backup: Path) -> None:
    if not os.path.lexists(target):
        os.rename(staging, target)
        return
    os.rename(target, backup)
    try:
        os.rename(staging, target)
    except BaseException:
        if not os.path.lexists(target):
            os.rename(backup, target)
        raise


def _remove(path: Path) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path)
    elif os.path.lexists(path):
        os.unlink(path)


def write_report(
    out_dir: Path, config: Any, markdown_name: str, markdown: str, payload: dict[str, Any]
) -> list[Path]:
    """Replace a report's markdown file and ``results.json`` in ``out_dir`` as a set
    (:func:`replaced_folder`); the markdown ends with the version and commit, the JSON holds
    ``payload`` and the provenance of ``config``."""
    meta = provenance(config)
    footer = f"\n_regen-suspension {meta['version']}, commit {meta['git_commit']}._\n"
    out_dir = Path(out_dir)
    names = (markdown_name, "results.json")
    with replaced_folder(out_dir, names) as staging:
        write_atomic(staging / markdown_name, markdown + footer)
        write_atomic(staging / "results.json", dumps({**payload, "provenance": meta}))
    return [out_dir / name for name in names]
