"""Packaging: the wheel carries the code and the shipped declarative files, and an installed
wheel loads the default spec by name from anywhere.

The dependency floors of pyproject.toml were checked once by installing exactly them in a fresh
virtual environment and running the whole suite there (Python 3.11):

    python3 -m venv /tmp/floors/venv && . /tmp/floors/venv/bin/activate
    pip install -c floors.txt -e ".[dev,train]" && python -m pytest -q

with floors.txt: numpy==2.0.0 scipy==1.13.0 numba==0.60.0 pydantic==2.6.0 click==8.1.0
matplotlib==3.8.4 pyyaml==6.0 gymnasium==1.1.0 stable-baselines3==2.6.0 torch==2.13.0
pytest==8.0.0 ruff==0.8.0 import-linter==2.0 hypothesis==6.100.0 (one a line). The benchmark's
pandas==2.2.2 pyarrow==16.1.0 tqdm==4.66.0 were checked the same way with the benchmark, evaluate
and tuning tests (2026-12-13).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_the_package_list_names_every_code_package_and_the_shipped_folders():
    code = sorted(
        ".".join(init.parent.relative_to(ROOT / "src").parts)
        for init in (ROOT / "src").rglob("__init__.py")
    )
    listed = PYPROJECT["packages"]
    data = [name for name in listed if name.startswith("regen_suspension._data.")]
    assert sorted(set(listed) - set(data)) == code
    for name in data:
        folder = ROOT / PYPROJECT["package-dir"][name]
        assert folder.is_dir() and folder.name == name.rsplit(".", 1)[1]
        assert PYPROJECT["package-data"][name]


def pip(*args: str, cwd: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run(
        [sys.executable, "-m", "pip", *args, "--quiet"],
        cwd=cwd, env=env, check=True, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


PROBE = """
import json, numpy as np, regen_suspension
from regen_suspension.rl.policy import TrainedPolicy
from regen_suspension.envs.spec import QuarterCarEnvConfig, available_specs, load_env_config
from regen_suspension.envs.spec import spec_folder
policy = TrainedPolicy("v1-seed0")  # a shipped policy, by name
width = len(policy.channels) * policy.frame_stack
print(json.dumps({
    "package": regen_suspension.__file__, "folder": str(spec_folder()),
    "specs": available_specs(),
    "default": load_env_config("quarter_car_rsa_v0") == QuarterCarEnvConfig(),
    "policy_folder": str(policy.folder), "policy_env": policy.env_id,
    "policy_action": float(policy.act(np.zeros((1, width), np.float32))[0]),
}))
"""


def test_an_installed_wheel_loads_the_default_spec_by_name(tmp_path):
    tree = tmp_path / "tree"  # a clean copy: an in-tree build would leave build/ behind
    tree.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, tree / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("src", "envs", "agents"):
        shutil.copytree(ROOT / name, tree / name, ignore=ignore)
    pip("wheel", "--no-deps", "-w", str(tmp_path / "dist"), str(tree), cwd=tmp_path)
    (wheel,) = (tmp_path / "dist").glob("regen_suspension-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        packed = {n for n in archive.namelist() if n.startswith("regen_suspension/_data/")}
    folders = [(tree / folder).rglob("*") for folder in ("envs", "agents")]
    files = {p.relative_to(tree).as_posix() for paths in folders for p in paths if p.is_file()}
    assert packed == {f"regen_suspension/_data/{name}" for name in files}  # every shipped file
    shipped = sorted(p.name for p in (ROOT / "envs").glob("*.yaml"))

    site = tmp_path / "site"
    pip("install", "--no-deps", "--target", str(site), str(wheel), cwd=tmp_path)
    neutral = tmp_path / "elsewhere"  # no envs/ folder, no source tree
    neutral.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=neutral, env=env, capture_output=True, text=True,
        check=True, timeout=120,
    )  # fmt: skip
    probe = json.loads(done.stdout)
    assert Path(probe["package"]).is_relative_to(site)
    assert Path(probe["folder"]) == site / "regen_suspension" / "_data" / "envs"
    assert probe["specs"] == [name.removesuffix(".yaml") for name in shipped]
    assert probe["default"]
    assert Path(probe["policy_folder"]) == site / "regen_suspension/_data/agents/trained/v1-seed0"
    assert probe["policy_env"] == "regen_suspension/QuarterCarRSA-v1"
    assert -1.0 <= probe["policy_action"] <= 1.0
