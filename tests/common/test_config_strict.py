"""Strict config types across every frozen model, the YAML reader, and how a spec is named."""

from __future__ import annotations

import contextlib
import importlib
import json
import pkgutil
import typing
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import regen_suspension
from regen_suspension.common.config import ConfigFileError, FrozenModel, load_model_file, read_yaml
from regen_suspension.control.controllers import FixedDamping, FixedLoad, SensorLaw, Skyhook
from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES, passive_absorber
from regen_suspension.envs.spec import InlineRsa, QuarterCarEnvConfig, load_env_config, spec_path
from regen_suspension.models.machine import SIEMENS_1FT7044
from regen_suspension.models.road import MeasuredRoad
from regen_suspension.rl.export import ExportedController
from regen_suspension.rl.policy import PolicyController
from regen_suspension.rl.ppo_config import PpoHyperparameters
from regen_suspension.rl.training import TrainArgs
from regen_suspension.studies.benchmark import (
    BenchmarkSpec,
    ControllerEntry,
    PerturbationSpec,
    TraceSpec,
)
from regen_suspension.studies.evaluate import EvaluateSpec
from regen_suspension.studies.simulate import SimulateSpec
from regen_suspension.studies.sweep import SearchSpec, SweepSpec


def all_models() -> set[type[FrozenModel]]:
    for module in pkgutil.walk_packages(regen_suspension.__path__, "regen_suspension."):
        if not module.name.endswith("__main__"):
            importlib.import_module(module.name)
    found, todo = set(), [FrozenModel]
    while todo:
        for sub in todo.pop().__subclasses__():
            if sub.__module__.startswith("regen_suspension.") and sub not in found:
                found.add(sub)
                todo.append(sub)
    return found


def instances() -> list[FrozenModel]:
    """One valid instance of every model of the package: the defaults, the presets and what
    they hold."""
    roots: list[FrozenModel] = [passive_absorber("linear", 1500.0), passive_absorber("hydraulic")]
    roots += [MeasuredRoad(path=Path("profile.csv")), *VEHICLES.values()]
    for make in RSA_PRESETS.values():
        preset = make()
        roots += [preset.absorber, preset.installation, preset.battery]
    roots.append(SIEMENS_1FT7044)  # the datasheet the v1 preset rewinds
    roots += [FixedLoad(load_resistance_ohm=0.3), FixedDamping(damping_n_s_per_m=300.0),
              SensorLaw(law=Skyhook()), EvaluateSpec(controller="skyhook")]  # fmt: skip
    roots.append(BenchmarkSpec(
        name="s", question="q", road_classes=("C",), speeds_m_s=(20.0,), seeds=(0, 1),
        duration_s=5.0, fixed_loads_n_s_per_m=(100.0, 200.0, 400.0),
        controllers=(ControllerEntry(controller="skyhook", sensors=True),),
        trace=TraceSpec(labels=("skyhook-sensors",), start_s=1.0, seconds=2.0),
        perturbation=PerturbationSpec(labels=("fixed 100",)),
    ))  # fmt: skip
    for model in all_models():
        with contextlib.suppress(ValidationError):  # needs arguments: reached via the presets
            roots.append(model())
    # popped first, so these stand for their models (their defaults leave an int field None)
    roots += [InlineRsa.of(RSA_PRESETS["vehicle_v1"]()), PolicyController(source="v1-seed0"),
              ExportedController(source="v1-seed0", file="policy.onnx"),
              SweepSpec(name="s", question="q", seeds=(0,),
                        grid={"override.reward.weights.energy": [0.01]}),
              SearchSpec(num_samples=2, space={"override.episode_duration_s": [5.0, 10.0]}),
              PpoHyperparameters(n_timesteps=1000, frame_stack=4),
              TrainArgs(timesteps=1000)]  # fmt: skip
    seen: dict[type, FrozenModel] = {}
    while roots:
        item = roots.pop()
        seen.setdefault(type(item), item)
        for name in type(item).model_fields:
            value = getattr(item, name)
            values = value if isinstance(value, tuple) else (value,)
            roots += [v for v in values if isinstance(v, FrozenModel)]
    return sorted(seen.values(), key=lambda item: type(item).__name__)


INSTANCES = instances()
#: integer fields that take a whole float, as rl-baselines3-zoo's files write them
ZOO_WHOLE_FLOATS = {(PpoHyperparameters, "n_timesteps")}


def scalar_fields(model: type[FrozenModel], kind: type) -> list[str]:
    def accepts(annotation) -> bool:
        if typing.get_origin(annotation) is typing.Annotated:
            return accepts(typing.get_args(annotation)[0])
        if typing.get_origin(annotation) in (typing.Union, type(int | None)):
            return any(accepts(arg) for arg in typing.get_args(annotation))
        return annotation is kind

    return [name for name, field in model.model_fields.items() if accepts(field.annotation)]


def test_every_model_has_an_instance_and_round_trips():
    assert {type(item) for item in INSTANCES} == all_models()
    for item in INSTANCES:
        model = type(item)
        assert model.model_validate(item.model_dump()) == item
        # the JSON form has lists for tuples and strings for paths (as YAML has)
        assert model.model_validate(json.loads(item.model_dump_json())) == item


@pytest.mark.parametrize("item", INSTANCES, ids=lambda item: type(item).__name__)
def test_strings_and_bools_are_not_numbers(item):
    model, data = type(item), item.model_dump()
    floats, ints = scalar_fields(model, float), scalar_fields(model, int)
    for name in floats + ints:
        for wrong in ("30", True, b"1"):
            with pytest.raises(ValidationError, match=name):
                model.model_validate({**data, name: wrong})
    for name in ints:
        if (model, name) in ZOO_WHOLE_FLOATS:  # the zoo writes `n_timesteps: !!float 1e6`
            assert model.model_validate({**data, name: float(data[name])}) == item
            continue
        with pytest.raises(ValidationError, match=name):
            model.model_validate({**data, name: float(data[name])})  # 20000.0 is no int
        assert model.model_validate({**data, name: np.int64(data[name])}) == item
    for name in floats:
        if data[name] is not None and float(data[name]).is_integer():
            assert model.model_validate({**data, name: int(data[name])}) == item
        if data[name] is not None:
            assert model.model_validate({**data, name: np.float64(data[name])}) == item
    for name in scalar_fields(model, bool):
        with pytest.raises(ValidationError, match=name):
            model.model_validate({**data, name: 1})
        assert model.model_validate({**data, name: np.bool_(data[name])}) == item


def test_numpy_scalars_are_accepted_where_python_numbers_are():
    config = QuarterCarEnvConfig(
        speed_range_m_s=(np.float32(12.5), np.int64(20)),
        episode_duration_s=np.float64(5.0),
        reward={"weights": {"comfort": np.float32(0.5)}, "preference": np.bool_(True)},
        observation={"noise_std": {"deflection_m": np.float32(0.125)}},
    )
    assert config.speed_range_m_s == (12.5, 20.0)
    assert type(config.speed_range_m_s[1]) is float
    assert config.reward.weights["comfort"] == 0.5 and config.reward.preference is True
    assert config.observation.noise_std["deflection_m"] == 0.125
    spec = SimulateSpec(seed=np.uint32(7), speed_m_s=np.int32(30))
    assert spec.seed == 7 and type(spec.seed) is int and spec.speed_m_s == 30.0
    with pytest.raises(ValidationError, match="speed_m_s"):
        SimulateSpec(speed_m_s=np.bool_(True))  # a numpy bool is no number either
    with pytest.raises(ValidationError, match="seed"):
        SimulateSpec(seed=np.float64(7.0))


# -- YAML ---------------------------------------------------------------------------------------


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_yaml_reads_yaml_1_2_numbers(tmp_path):
    text = """
        simulation: {physics_step_s: 1e-3, control_interval_s: 1E-2}
        speed_range_m_s: [1e1, +2.5e1]
        observation: {noise_std: {deflection_m: .5e-3}}
        reward: {preference: false, weights: {comfort: 1}}
    """
    config = load_env_config(write(tmp_path, text))
    assert config.simulation.physics_step_s == 1e-3 and config.speed_range_m_s == (10.0, 25.0)
    assert config.observation.noise_std == {"deflection_m": 5e-4}
    data, _ = read_yaml(write(tmp_path, "a: 0755\nb: yes\nc: 1:30\nd: ~\ne: 0x1F\nf: -.inf\n"))
    assert data == {"a": 755, "b": "yes", "c": "1:30", "d": None, "e": 31, "f": -np.inf}


def test_yaml_errors_name_the_file_and_line(tmp_path):
    dup = write(tmp_path, "episode_duration_s: 30\nreward:\n  preference: true\n"
                "episode_duration_s: 20\n")  # fmt: skip
    with pytest.raises(ConfigFileError, match=rf"^{dup}:4: duplicate key 'episode_duration_s'"):
        load_env_config(dup)
    nested = write(tmp_path, "reward:\n  weights: {comfort: 1, comfort: 2}\n", "nested.yaml")
    with pytest.raises(ConfigFileError, match=r"nested\.yaml:2: duplicate key 'comfort'"):
        load_env_config(nested)
    broken = write(tmp_path, "reward: [1, 2\n", "broken.yaml")
    with pytest.raises(ConfigFileError, match=r"broken\.yaml:2: expected ',' or ']'"):
        load_env_config(broken)
    listed = write(tmp_path, "- 1\n", "list.yaml")
    with pytest.raises(ConfigFileError, match=r"list\.yaml:1: expected a mapping.*got a list"):
        load_env_config(listed)
    with pytest.raises(ConfigFileError, match=r"missing\.yaml: cannot read: No such file"):
        load_env_config(tmp_path / "missing.yaml")


def test_validation_errors_name_file_line_and_field(tmp_path):
    path = write(tmp_path, "# comment\nspeed_range_m_s: [20, 20]\nreward:\n"
                 "  travel_scale_m: '0.1'\nepisode_duraton_s: 10\n")  # fmt: skip
    with pytest.raises(ConfigFileError) as caught:
        load_env_config(path)
    lines = str(caught.value).splitlines()
    assert lines[0] == f"{path}: 2 invalid settings"
    assert lines[1].startswith(f"{path}:4: reward.travel_scale_m: Input should be a valid number")
    assert lines[2].startswith(f"{path}:5: episode_duraton_s: Extra inputs are not permitted")
    assert load_model_file(SimulateSpec, write(tmp_path, "seed: 3\n", "s.yaml")).seed == 3


# -- what a spec is -----------------------------------------------------------------------------


def test_a_spec_is_a_shipped_name_or_an_explicit_path(tmp_path, monkeypatch):
    assert load_env_config("quarter_car_rsa_v0") == QuarterCarEnvConfig() == load_env_config()
    monkeypatch.chdir(tmp_path)
    # a file in the working directory is never taken for a name, not even a shipped one's
    write(tmp_path, "episode_duration_s: 5\n", "quarter_car_rsa_v0.yaml")
    write(tmp_path, "episode_duration_s: 5\n", "mine.yaml")
    assert load_env_config("quarter_car_rsa_v0") == QuarterCarEnvConfig()
    with pytest.raises(ValueError, match=r"unknown environment spec 'mine'; available: quarter"):
        load_env_config("mine")
    for explicit in ("mine.yaml", "./mine.yaml", Path("mine.yaml"), str(tmp_path / "mine.yaml")):
        assert load_env_config(explicit).episode_duration_s == 5.0
    (tmp_path / "sub").mkdir()
    write(tmp_path / "sub", "episode_duration_s: 2\n", "noext")
    assert load_env_config("sub/noext").episode_duration_s == 2.0  # a separator makes a path
    assert spec_path("quarter_car_rsa_v0").name == "quarter_car_rsa_v0.yaml"
    for bad in ("", "quarter_car", "QUARTER_CAR_RSA_V0"):
        with pytest.raises(ValueError, match="unknown environment spec"):
            load_env_config(bad)
    with pytest.raises(TypeError, match="spec must be"):
        load_env_config(3)
