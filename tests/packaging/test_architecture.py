"""The package's arrangement (docs/architecture.md): the engine's API is its package and its two
declared layouts, and a batch's arrays are declared once (engine.state.SIMULATOR), the pack,
its slot numbers, the simulator's attributes and the kernel's arguments all following."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from regen_suspension.common import sources
from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES
from regen_suspension.engine import Pack, PackLayout, Slot, state
from regen_suspension.envs._kernels import TASK
from regen_suspension.models.road import RoadProfile
from regen_suspension.simulation.simulator import QuarterCarSimulator

ROOT = Path(__file__).resolve().parents[2]
PUBLIC = {"regen_suspension.engine", "regen_suspension.engine.layout",
          "regen_suspension.engine.state"}  # fmt: skip


def test_the_import_contract_forbids_every_private_module_of_the_engine():
    """A new module in engine/ is private unless named public here and in the docs."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    forbidden = next(c for c in contracts["contracts"] if c["name"].startswith("Outside the"))
    engine = {m for m in sources.package_modules() if m.startswith("regen_suspension.engine")}
    assert set(forbidden["forbidden_modules"]) == engine - PUBLIC
    top = {m.split(".")[1] for m in sources.package_modules() if m.count(".") >= 1}
    outside = {f"regen_suspension.{p}" for p in top - {"engine", "__main__"}}
    assert set(forbidden["source_modules"]) == outside


def _simulator(n_cars=3):
    preset = RSA_PRESETS["vehicle_v1"]()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    sim.reset([RoadProfile(0.05, np.zeros(400), "flat")] * n_cars, 10.0)
    return sim


@pytest.mark.parametrize("layout", [state.SIMULATOR, TASK], ids=["simulator", "task"])
def test_slot_numbers_follow_the_declaration_floats_first(layout):
    floats = [s.name for s in layout.slots if s.dtype is np.float64]
    ints = [s.name for s in layout.slots if s.dtype is np.int64]
    assert list(layout.names) == floats + ints
    assert [layout.slot(n) for n in layout.names] == list(range(len(layout.names)))


def test_the_simulators_attributes_are_the_views_of_its_pack_by_the_declaration():
    sim = _simulator()
    f, ints = sim.packed()
    for s in state.SIMULATOR.slots:
        view = sim._pack.views[s.name]
        buffer = f if s.dtype is np.float64 else ints
        assert np.shares_memory(view, buffer), s.name
        if s.attribute:
            assert getattr(sim, s.attribute) is view, s.name
    # the constants the compiled readers use are the declaration's numbers
    numbers = tuple(state.SIMULATOR.slot(n) for n in ("y", "status", "setup"))
    assert numbers == (state.Y, state.STATUS, state.SETUP)
    # a write through the attribute is what the kernel reads: the step changes it
    y0 = sim.y.copy()
    sim.step(10.0)
    assert not np.array_equal(sim.y, y0)


def test_a_pack_takes_exactly_the_declared_arrays():
    layout = PackLayout([Slot("a", np.float64, "a", ""), Slot("n", np.int64, None, ""),
                         Slot("b", np.float64, None, "")])  # fmt: skip
    assert layout.names == ("a", "b", "n") and layout.attributes == {"a": "a"}
    pack = layout.pack({"a": np.ones(3), "b": np.zeros((2, 2)), "n": np.arange(4)})
    assert isinstance(pack, Pack) and pack.views["n"].dtype == np.int64
    with pytest.raises(ValueError, match=r"missing arrays \['n'\], unknown arrays \['c'\]"):
        layout.pack({"a": np.ones(3), "b": np.zeros(2), "c": np.zeros(1)})
    with pytest.raises(ValueError, match="dtype"):
        PackLayout([Slot("x", np.float32, None, "")])
    with pytest.raises(ValueError, match="repeated"):
        PackLayout([Slot("x", np.float64, None, ""), Slot("x", np.int64, None, "")])
