"""Trained PPO load controllers: the shipped policy folder, loading it (from
``agents/trained/<name>`` or a path, a run folder of ``train`` included), and the policy as a
batched :class:`~regen_suspension.control.controllers.Controller` for the closed loop.

A policy folder holds ``policy.zip`` (the SB3 model), ``vecnormalize.pkl`` (its observation
statistics, if it was trained with normalization) and ``metadata.json`` (the env id, the full
env spec, the observation layout, the frame stack, the training run). Loading a zip or a pickle
runs code from the file: load only policies from sources you trust.

The controller rebuilds the env's observation from the measurements exactly as the env does
(the same channels in float32, the same body-velocity estimator, the previous action), stacks
and normalizes it as ``VecFrameStack`` and ``VecNormalize`` do, and maps the deterministic
action to the load through the env's action map, so that a policy drives the benchmark's
plant as it drove its env (tested).
"""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numba
import numpy as np
from pydantic import Field, PrivateAttr

from ..common.config import shipped_folder
from ..common.provenance import dumps, write_atomic
from ..control.controllers import BodyVelocityEstimator, Controller, ControllerState, Measurements
from ..envs.spec import QuarterCarEnvConfig
from ..numerics import portable_math as pm

POLICY_FORMAT = 1
POLICY_FILES = ("policy.zip", "metadata.json")
#: where each sensors channel of the env comes from in the measurements
_SENSOR_FIELDS = {
    "body_accel_m_s2": "body_accel_m_s2", "wheel_accel_m_s2": "wheel_accel_m_s2",
    "deflection_m": "deflection_m", "generator_speed_rad_s": "rotor_speed_rad_s",
    "generator_current_a": "current_a", "vehicle_speed_m_s": "speed_m_s",
}  # fmt: skip


class PolicyError(ValueError):
    """A policy that cannot be loaded or does not fit the env or plant it is given."""


def trained_folder() -> Path:
    return shipped_folder("agents") / "trained"


def resolve_policy(source: str | Path) -> Path:
    """A shipped policy by name (``agents/trained/<name>``), or a folder: a policy folder or
    a ``train`` run folder (its best model)."""
    if not str(source).strip():  # Path("") is the working directory
        raise PolicyError("policy: empty name; give a shipped policy's name or a folder")
    source = Path(source)
    if len(source.parts) == 1 and (trained_folder() / source).is_dir():
        return trained_folder() / source
    if source.is_dir():
        return source
    shipped = sorted(p.name for p in trained_folder().glob("*") if p.is_dir())
    raise PolicyError(
        f"policy {str(source)!r}: neither a shipped policy ({', '.join(shipped) or 'none'}) "
        "nor a folder"
    )


def policy_digest(folder: Path) -> str:
    """sha256 over a policy folder's (or run's best model's) files."""
    files = _policy_files(Path(folder))
    digest = hashlib.sha256()
    for path in (files.model, files.normalization):
        if path is not None:
            digest.update(path.read_bytes())
    digest.update(json.dumps(files.metadata, sort_keys=True, default=str).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class PolicyFiles:
    model: Path
    normalization: Path | None
    metadata: dict[str, Any]


#: the metadata a policy needs, with its JSON type
_METADATA_KEYS = {"env_id": str, "observation_channels": list, "frame_stack": int,
                  "env_config": dict}  # fmt: skip


def _policy_files(folder: Path) -> PolicyFiles:
    path = folder / "metadata.json"
    if path.is_file():
        try:
            metadata = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise PolicyError(f"{path}: unreadable: {error}") from None
        if not isinstance(metadata, dict):
            raise PolicyError(f"{path}: expected a JSON object, got {type(metadata).__name__}")
        if metadata.get("format") != POLICY_FORMAT:
            raise PolicyError(f"{folder}: policy format {metadata.get('format')!r}, "
                              f"this version reads {POLICY_FORMAT}")  # fmt: skip
        for key, kind in _METADATA_KEYS.items():
            value = metadata.get(key)
            if not isinstance(value, kind) or isinstance(value, bool):
                raise PolicyError(f"{path}: {key} must be a JSON {kind.__name__}; got "
                                  f"{value!r}")  # fmt: skip
        norm = folder / "vecnormalize.pkl"
        return PolicyFiles(folder / "policy.zip", norm if norm.is_file() else None, metadata)
    return _run_files(folder)


def _normalizes(metadata: Mapping[str, Any]) -> bool | None:
    """Whether the policy reads normalized observations: the metadata's ``normalize``, else
    its training run's hyperparameters; None if neither says (an older export)."""
    if isinstance(metadata.get("normalize"), bool):
        return metadata["normalize"]
    hp = (metadata.get("training") or {}).get("hyperparameters") or {}
    return None if "normalize" not in hp else hp["normalize"] is not False


def _run_files(run_dir: Path) -> PolicyFiles:
    """A ``train`` run folder's best model, described as a policy folder would be."""
    from ..common.config import ConfigFileError, load_model_file
    from .ppo_config import PpoHyperparameters
    from .training import TrainArgs

    params = [p for p in run_dir.iterdir() if (p / "args.yml").is_file()]
    if len(params) != 1 or not (run_dir / "best_model.zip").is_file():
        raise PolicyError(
            f"{run_dir}: neither a policy folder (metadata.json) nor a train run with a "
            "best_model.zip"
        )
    try:
        args = load_model_file(TrainArgs, params[0] / "args.yml")
        hp = load_model_file(PpoHyperparameters, params[0] / "config.yml")
        config = load_model_file(QuarterCarEnvConfig, params[0] / "env_config.yml")
    except ConfigFileError as error:
        raise PolicyError(f"{run_dir}: not a readable train run: {error}") from None
    norm = run_dir / "best_model_vecnormalize.pkl"
    metadata = _metadata(args.env, config, hp.frame_stack, hp.normalize_kwargs is not None,
                         run_dir)  # fmt: skip
    return PolicyFiles(run_dir / "best_model.zip", norm if norm.is_file() else None, metadata)


def _metadata(env_id: str, config: QuarterCarEnvConfig, frame_stack: int | None,
              normalize: bool, run_dir: Path | None) -> dict[str, Any]:  # fmt: skip
    return {
        "format": POLICY_FORMAT,
        "env_id": env_id,
        "observation_channels": list(config.observation_layout),
        "frame_stack": frame_stack or 1,
        "normalize": normalize,
        "env_config": config.model_dump(mode="json"),
        "source_run": None if run_dir is None else str(run_dir),
    }


class TrainedPolicy:
    """A loaded policy: the SB3 model, its observation statistics and its metadata."""

    def __init__(self, source: str | Path):
        self.folder = resolve_policy(source)
        files = _policy_files(self.folder)
        self.metadata = files.metadata
        self.env_id: str = files.metadata["env_id"]
        self.config = _env_config(self.folder, files.metadata["env_config"])
        self.channels = tuple(files.metadata["observation_channels"])
        self.frame_stack = files.metadata["frame_stack"]
        where = f"policy {self.folder}"
        layout = self.config.observation_layout
        if self.channels != layout:
            raise PolicyError(f"{where}: observation_channels {list(self.channels)} are not "
                              f"its env_config's {list(layout)}")  # fmt: skip
        if self.frame_stack < 1:
            raise PolicyError(f"{where}: frame_stack must be >= 1; got {self.frame_stack}")
        if not files.model.is_file():
            raise PolicyError(f"{where}: no model file {files.model.name}")
        normalizes = _normalizes(files.metadata)
        if normalizes is not None and normalizes != (files.normalization is not None):
            raise PolicyError(f"{where}: it was trained {'with' if normalizes else 'without'} "
                              "observation normalization, but its statistics file is "
                              f"{'missing' if normalizes else 'there'}")  # fmt: skip
        self._model_path = files.model
        self.normalization = None
        if files.normalization is not None:
            self.normalization = _statistics(files.normalization, self.observation_size)

    @property
    def observation_size(self) -> int:
        """The policy's input: ``frame_stack`` frames of the channels."""
        return len(self.channels) * self.frame_stack

    @cached_property
    def model(self):
        import torch
        from stable_baselines3 import PPO

        # A small MLP gains nothing from intra-op threads, and torch's spinning OpenMP
        # workers slow every call 30-fold when another process holds the other core.
        torch.set_num_threads(1)
        try:
            model = PPO.load(self._model_path, device="cpu")
        except Exception as error:  # a damaged zip raises anything (ValueError, KeyError...)
            raise PolicyError(f"{self._model_path}: not a readable SB3 PPO model "
                              f"({type(error).__name__}: {error})") from None  # fmt: skip
        spaces = (model.observation_space.shape, model.action_space.shape)
        if spaces != ((self.observation_size,), (1,)):
            raise PolicyError(f"{self._model_path}: the model reads {spaces[0]} and acts "
                              f"{spaces[1]}; its metadata says ({self.observation_size},) "
                              "(frame_stack x channels) and (1,)")  # fmt: skip
        return model

    def check_env(self, env_id: str | None, config: QuarterCarEnvConfig) -> None:
        """Refuse an env whose id or observation layout is not the policy's."""
        if env_id is not None and env_id != self.env_id:
            raise PolicyError(f"policy {self.folder.name} was trained on {self.env_id}, "
                              f"not {env_id}")  # fmt: skip
        layout = config.observation_layout
        if layout != self.channels:
            raise PolicyError(
                f"policy {self.folder.name} reads the observation {list(self.channels)}; this "
                f"env gives {list(layout)}"
            )

    def agent(self, env) -> EnvAgent:
        """This policy on a Gymnasium env (:class:`EnvAgent`); another id or observation
        layout is refused."""
        return EnvAgent(self, env)

    @cached_property
    def network(self) -> PortableMlp:
        """The actor's weights for :func:`mlp_forward` (read once from the SB3 model)."""
        import torch

        sb3 = self.model.policy
        layers = [m for m in sb3.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
        activations = {type(m).__name__ for m in sb3.mlp_extractor.policy_net
                       if not isinstance(m, torch.nn.Linear)}  # fmt: skip
        if len(activations) > 1 or not activations <= set(ACTIVATION_CODES):
            raise PolicyError(f"policy {self.folder.name}: activations {sorted(activations)}; "
                              f"the portable forward runs {sorted(ACTIVATION_CODES)}")  # fmt: skip
        layers.append(sb3.action_net)
        arrays = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in layers]
        return PortableMlp.of(arrays, next(iter(activations), "Tanh"))

    def act(self, stacked_obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for raw stacked observations (float32, [n, k * channels]):
        normalized as ``VecNormalize`` does (float32), then the actor in float64 in a fixed
        order (:func:`mlp_forward`), the same bits on every host (torch's float32 kernels
        depend on the CPU; the two agree to about 1e-6), rounded to float32 and clipped to
        [-1, 1]."""
        obs = stacked_obs
        if self.normalization is not None:
            obs = self.normalization.normalize_obs(obs)
        obs = np.ascontiguousarray(obs, dtype=np.float64).reshape(-1, self.observation_size)
        net = self.network
        action = np.empty(obs.shape[0])
        mlp_forward(obs, net.parameters, net.shapes, net.activation, action)
        # in the action space's float32, as SB3's predict gives it to the env
        return np.clip(action.astype(np.float32), -1.0, 1.0).astype(np.float64)


ACTIVATION_CODES = {"Tanh": 0, "ReLU": 1}


@dataclass(frozen=True)
class PortableMlp:
    """An MLP's layers packed for :func:`mlp_forward`: every layer's weights (row-major,
    out x in) then its biases, in float64 (exact from float32), and each layer's shape."""

    parameters: np.ndarray
    shapes: np.ndarray  # (layers, 2): (out, in)
    activation: int

    @classmethod
    def of(cls, layers: list[tuple[np.ndarray, np.ndarray]], activation: str) -> PortableMlp:
        flat = [np.concatenate([np.ravel(w), np.ravel(b)]) for w, b in layers]
        shapes = np.array([np.shape(w) for w, _ in layers], dtype=np.int64)
        return cls(np.concatenate(flat).astype(np.float64), shapes, ACTIVATION_CODES[activation])


@numba.njit(cache=True, error_model="numpy")
def mlp_forward(x, parameters, shapes, activation, out):
    """out[i] = the network's single output for input row x[i]: each layer b + W a, the sum
    in index order (bias first), the activation (0: portable tanh, 1: ReLU) after every layer
    but the last. The rows are computed together, feature-major, so that the innermost loop
    runs over the rows and vectorizes; each row's sum keeps its order (the same bits as one
    row at a time)."""
    n = x.shape[0]
    width = 0
    for layer in range(shapes.shape[0]):
        width = max(width, shapes[layer, 0], shapes[layer, 1])
    a = np.empty((width, n))
    z = np.empty((width, n))
    for c in range(shapes[0, 1]):
        for i in range(n):
            a[c, i] = x[i, c]
    offset = 0
    for layer in range(shapes.shape[0]):
        rows, cols = shapes[layer, 0], shapes[layer, 1]
        for r in range(rows):
            bias = parameters[offset + rows * cols + r]
            for i in range(n):
                z[r, i] = bias
            for c in range(cols):
                w = parameters[offset + r * cols + c]
                for i in range(n):
                    z[r, i] += w * a[c, i]
        offset += rows * cols + rows
        last = layer == shapes.shape[0] - 1
        for r in range(rows):
            for i in range(n):
                if last:
                    a[r, i] = z[r, i]
                elif activation == 0:
                    a[r, i] = pm.tanh(z[r, i])
                else:
                    a[r, i] = max(z[r, i], 0.0)
    for i in range(n):
        out[i] = a[0, i]


def compile_policy_network() -> None:
    """Compile :func:`mlp_forward` for the argument types :meth:`TrainedPolicy.act` gives it
    (a first run's warm-up does it while the kernel compiles in another process)."""
    net = PortableMlp.of([(np.zeros((1, 1)), np.zeros(1))], "Tanh")
    mlp_forward(np.zeros((1, 1)), net.parameters, net.shapes, net.activation, np.empty(1))


def _env_config(folder: Path, data: Mapping[str, Any]) -> QuarterCarEnvConfig:
    from pydantic import ValidationError

    try:
        return QuarterCarEnvConfig.model_validate(data)
    except ValidationError as error:
        problems = "; ".join(
            f"env_config.{'.'.join(str(p) for p in e['loc']) or '(top level)'}: "
            f"{e['msg'].removeprefix('Value error, ')}"
            for e in error.errors(include_url=False)
        )
        raise PolicyError(f"policy {folder}: its env spec does not validate: {problems}") from None


def _statistics(path: Path, size: int):
    """A saved ``VecNormalize`` (without its venv) whose observation statistics fit ``size``."""
    try:
        with open(path, "rb") as f:
            norm = pickle.load(f)
        shape = norm.obs_rms.mean.shape
    except Exception as error:  # unpickling raises anything
        raise PolicyError(f"{path}: not readable observation statistics "
                          f"({type(error).__name__}: {error})") from None  # fmt: skip
    if shape != (size,):
        raise PolicyError(f"{path}: statistics of {shape} observations; the policy reads "
                          f"({size},)")  # fmt: skip
    return norm


def push_frame(stacked: np.ndarray, frame: np.ndarray) -> None:
    """``VecFrameStack``'s update in place: the frames shift one back (the oldest drops) and
    ``frame`` becomes the newest, last."""
    width = np.shape(frame)[-1]
    stacked[:, :-width] = stacked[:, width:].copy()
    stacked[:, -width:] = frame


class EnvAgent:
    """A policy driving a Gymnasium env of its id and layout (checked), the frames stacked as
    in training: ``action = agent.reset(obs)`` with an episode's first observation, then
    ``action = agent.act(obs)`` with each step's (actions float32, shape (1,))."""

    def __init__(self, policy: TrainedPolicy, env) -> None:
        spec = getattr(env, "spec", None)
        policy.check_env(spec.id if spec is not None else None, env.unwrapped.config)
        self.policy = policy
        width = len(policy.channels)
        self._width, self._stacked = width, np.zeros((1, width * policy.frame_stack), np.float32)

    def reset(self, obs: np.ndarray) -> np.ndarray:
        self._stacked[:] = 0.0
        return self.act(obs)

    def act(self, obs: np.ndarray) -> np.ndarray:
        push_frame(self._stacked, obs)
        return self.policy.act(self._stacked).astype(np.float32)


class PolicyState(ControllerState):
    def __init__(self, n_cars: int, width: int, frame_stack: int) -> None:
        super().__init__(n_cars)
        self.previous_action = np.zeros(n_cars)
        self.stacked = np.zeros((n_cars, width * frame_stack), dtype=np.float32)


class PolicyController(Controller):
    """A trained policy as a load controller on sensors (:mod:`regen_suspension.rl.policy`).
    ``source``: a shipped policy's name or a folder."""

    reads: ClassVar = "sensors"
    commands: ClassVar = "load"
    source: str = Field(min_length=1, description="a shipped policy's name or a folder")
    digest: str | None = Field(None, description="sha256 of its files (policy_digest)")
    _policy: TrainedPolicy | None = PrivateAttr(None)

    def __getstate__(self) -> dict:
        """Pickled (to a worker process) without what it loaded: the worker loads it again
        from ``source`` (a loaded VecNormalize, an ONNX session do not pickle)."""
        state = super().__getstate__()
        private = state.get("__pydantic_private__") or {}
        state["__pydantic_private__"] = dict.fromkeys(private)
        state["__dict__"] = {k: v for k, v in state["__dict__"].items()
                             if k not in ("_action_map", "_estimator")}  # fmt: skip
        return state

    @property
    def policy(self) -> TrainedPolicy:
        if self._policy is None:
            self._policy = TrainedPolicy(self.source)
            self._check_policy(self._policy)
        return self._policy

    @staticmethod
    def _check_policy(policy: TrainedPolicy) -> None:
        cfg, name = policy.config, policy.folder.name
        unsupported = {  # the env's features the closed loop does not rebuild
            "observation.mode: full_state": cfg.observation.mode != "sensors",
            "observation.preview_distances_m": bool(cfg.observation.preview_distances_m),
            "observation.noise_std": any(std > 0 for std in cfg.observation.noise_std.values()),
            "reward.preference": cfg.reward.preference,
            "action.rate_limit_per_s": cfg.action.rate_limit_per_s is not None,
        }
        used = [key for key, on in unsupported.items() if on]
        if used:
            raise PolicyError(f"policy {name} was trained with {', '.join(used)}: the closed "
                              "loop gives the sensors only, noiseless, and applies the action "
                              "unlimited")  # fmt: skip

    @cached_property
    def _action_map(self):
        from ..envs.task import QuarterCarTask

        return QuarterCarTask(self.policy.config, 1)

    @cached_property
    def _estimator(self) -> BodyVelocityEstimator | None:
        hz = self.policy.config.observation.body_velocity_estimate_hz
        return None if hz is None else BodyVelocityEstimator(cutoff_hz=hz)

    def start(self, n_cars: int) -> PolicyState:
        p = self.policy
        return PolicyState(n_cars, len(p.channels), p.frame_stack)

    def observation(self, m: Measurements, state: PolicyState) -> np.ndarray:
        """The env's observation of these measurements (float32, one frame)."""
        columns = []
        for name in self.policy.channels:
            if name in _SENSOR_FIELDS:
                columns.append(getattr(m, _SENSOR_FIELDS[name]))
            elif name == "previous_action":
                columns.append(state.previous_action)
            elif name == "body_velocity_estimate_m_s":
                columns.append(self._estimator.update(state, m.body_accel_m_s2, m.dt_s))
            else:  # pragma: no cover - refused by _check_policy
                raise PolicyError(f"channel {name!r} is not rebuilt in the closed loop")
        return np.stack(columns, axis=1).astype(np.float32)

    def command(self, m: Measurements, state: PolicyState) -> np.ndarray:
        dt = self.policy.config.simulation.control_interval_s
        if abs(m.dt_s - dt) > 1e-12:
            raise PolicyError(f"policy {self.policy.folder.name} acts every {dt} s; the loop "
                              f"runs every {m.dt_s} s")  # fmt: skip
        push_frame(state.stacked, self.observation(m, state))  # from zeros, as VecFrameStack
        action, load = self._act(state.stacked)
        state.previous_action = action
        return load

    def _act(self, stacked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The actions and loads (ohm) of stacked raw observations."""
        action = self.policy.act(stacked)
        return action, self._action_map.load_resistance(action)


def export_policy(run_dir: Path, out: Path, which: str = "best") -> Path:
    """Write a run's model (``best`` or ``final``) as a policy folder ``out`` with its
    statistics and metadata (the training run's record included); replaced as a whole."""
    run_dir, out = Path(run_dir), Path(out)
    if which not in ("best", "final"):
        raise PolicyError(f"export_policy: which must be 'best' or 'final'; got {which!r}")
    files = _run_files(run_dir)
    params = next(p for p in run_dir.iterdir() if (p / "args.yml").is_file())
    model = files.model if which == "best" else run_dir / f"{params.name}.zip"
    norm = (
        run_dir / "best_model_vecnormalize.pkl" if which == "best" else params / "vecnormalize.pkl"
    )
    if not model.is_file():
        raise PolicyError(f"{run_dir}: no {which} model ({model.name})")
    if files.metadata["normalize"] and not norm.is_file():
        raise PolicyError(f"{run_dir}: the run normalizes its observations, but the {which} "
                          f"model's statistics ({norm.name}) are missing")  # fmt: skip
    norm = norm if files.metadata["normalize"] else None
    metadata = dict(files.metadata, which=which)
    record = params / "run.json"
    if record.is_file():
        metadata["training"] = json.loads(record.read_text())
    evaluations = run_dir / "evaluations.npz"
    if evaluations.is_file():
        with np.load(evaluations) as ev:
            metadata["evaluations"] = {k: ev[k].tolist() for k in ev.files}
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copyfile(model, tmp / "policy.zip")
    if norm is not None:
        shutil.copyfile(norm, tmp / "vecnormalize.pkl")
    write_atomic(tmp / "metadata.json", dumps(_jsonable(metadata)).encode())
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
