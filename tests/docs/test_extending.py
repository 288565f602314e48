"""The worked examples of docs/extending.md, applied to a scratch copy of the package: a per-car
array is one declaration (a Slot of engine/state.py) plus where it is built and what reads it;
an absorber parameter is one name in models/absorber.py's declaration plus its value and its
formula. Each edit must occur in the docs as written here, so the docs cannot drift from what
is tested; the sources must hold the text each edit replaces, once."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = (ROOT / "docs" / "extending.md").read_text()

PER_CAR_ARRAY = [
    ("engine/state.py",
     '    Slot("setup", I, None, "(N_SETUP,) the integer set-up (N_*)"),\n',
     '    Slot("setup", I, None, "(N_SETUP,) the integer set-up (N_*)"),\n'
     '    Slot("stop_hits", I, "stop_hits", "(cars,) end-stop hits since the reset"),\n'),
    ("engine/state.py",
     'STATUS, IWORK, SETUP = SIMULATOR.slot("status"), SIMULATOR.slot("iwork"), '
     'SIMULATOR.slot("setup")\n',
     'STATUS, IWORK, SETUP = SIMULATOR.slot("status"), SIMULATOR.slot("iwork"), '
     'SIMULATOR.slot("setup")\nSTOP_HITS = SIMULATOR.slot("stop_hits")\n'),
    ("simulation/simulator.py",
     "no_trace=self._no_trace, status=self.status, iwork=iwork, setup=setup,\n",
     "no_trace=self._no_trace, status=self.status, iwork=iwork, setup=setup,\n"
     "            stop_hits=np.zeros(self.n_cars, dtype=np.int64),\n"),
]  # fmt: skip
ABSORBER_PARAMETER = [
    ("models/absorber.py",
     " A_TRANSMITTED, A_JDOWN, A_DRAGC, A_DRAGV, A_BUSEMF, A_XPERW,\n",
     " A_TRANSMITTED, A_JDOWN, A_DRAGC, A_DRAGV, A_BUSEMF, A_XPERW, A_SEAL,\n"),
    ("models/absorber.py",
     "        params[A_DRAGC], params[A_DRAGV] = self.gear.drag_at_input\n",
     "        params[A_DRAGC], params[A_DRAGV] = self.gear.drag_at_input\n"
     "        params[A_SEAL] = fr.coulomb_force_n / 2  # (the seal's share, say)\n"),
]  # fmt: skip

CHECK_ARRAY = """
import numba, numpy as np
from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES
from regen_suspension.engine import state, view1
from regen_suspension.models.road import RoadProfile
from regen_suspension.simulation.simulator import QuarterCarSimulator

preset = RSA_PRESETS["vehicle_v1"]()
sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                          installation=preset.installation, battery=preset.battery)
sim._kernel = lambda command, n_sub, trace: 0  # (the kernel's compilation is not the point)
sim.reset([RoadProfile(0.05, np.zeros(400), "flat")] * 3, 10.0)

@numba.njit
def read(f, i):  # a compiled reader: the slot's view of the pack
    return view1(i, i, state.STOP_HITS).copy()

sim.stop_hits[:] = [3, 1, 4]
f, i = sim.packed()
assert list(read(f, i)) == [3, 1, 4], read(f, i)
assert sim._pack.views["stop_hits"] is sim.stop_hits
# the existing slots keep their numbers: an int slot added last moves none
assert (state.STATUS, state.IWORK, state.SETUP, state.STOP_HITS) == (22, 23, 24, 25)
print("ok")
"""
CHECK_PARAMETER = """
import numba, numpy as np
from regen_suspension.designs.presets import RSA_PRESETS
from regen_suspension.engine.chunk import parameter_tuple
from regen_suspension.models import absorber as A

kind, params = RSA_PRESETS["vehicle_v1"]().absorber.kernel_parameters()
assert A.N_RSA_PARAMETERS == A.A_SEAL + 1 == params.size == 30, (A.N_RSA_PARAMETERS, params.size)
assert params[A.A_SEAL] == RSA_PRESETS["vehicle_v1"]().absorber.friction.coulomb_force_n / 2

@numba.njit
def values(ap):  # the passes' parameter tuple follows the count
    return parameter_tuple(ap)

assert len(values(params)) == 30 and values(params)[A.A_SEAL] == params[A.A_SEAL]
print("ok")
"""


def _apply_to_copy(tmp_path: Path, edits) -> Path:
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "regen_suspension", src / "regen_suspension",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for name, old, new in edits:
        path = src / "regen_suspension" / name
        text = path.read_text()
        assert text.count(old) == 1, f"{name}: the text the example replaces is not there once"
        path.write_text(text.replace(old, new))
    return src


def _run(src: Path, code: str, tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)  # fmt: skip
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


@pytest.mark.parametrize(("edits", "check"), [(PER_CAR_ARRAY, CHECK_ARRAY),
                                              (ABSORBER_PARAMETER, CHECK_PARAMETER)],
                         ids=["per-car array", "absorber parameter"])  # fmt: skip
def test_the_worked_example_is_the_docs_and_works(tmp_path, edits, check):
    for _, _, new in edits:
        added = "".join(line.strip() for line in new.splitlines()[1:]) or new.strip()
        assert added.replace(" ", "") in DOCS.replace(" ", "").replace("\n", ""), added
    _run(_apply_to_copy(tmp_path, edits), check, tmp_path)
