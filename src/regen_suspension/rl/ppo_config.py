"""PPO hyperparameters in rl-baselines3-zoo's format (``agents/ppo.yaml``): one entry per env
id, with the zoo's keys (``n_envs``, ``n_timesteps``, ``policy``, ``normalize``,
``frame_stack``, ``policy_kwargs`` and PPO's own arguments). Every key is validated; an unknown
one is an error.

The zoo writes ``policy_kwargs`` and ``normalize`` as Python expressions and ``eval``s them;
here they are a YAML mapping, or the same expression read without ``eval``: a ``dict(...)``
call or a ``{...}`` literal of literals, where an activation is ``nn.Tanh``/``nn.ReLU``/...
(:func:`parse_expression`). Schedules are the zoo's ``lin_<value>`` strings.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from ..common.config import ConfigFileError, FrozenModel, _located_errors, read_yaml, shipped_folder

#: the activations a policy_kwargs expression may name (torch.nn classes)
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU")
POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init")
NORMALIZE_KWARGS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
#: the network's bounds: a deeper or wider MLP is no load controller, and fills the memory
MAX_LAYERS, MAX_WIDTH = 8, 4096
#: the largest rollout (n_steps x n_envs transitions): SB3 allocates its buffer up front
MAX_ROLLOUT = 2**22


def parse_expression(text: str, what: str) -> dict[str, Any]:
    """A zoo-style ``dict(key=value, ...)`` or ``{'key': value}`` expression as a mapping, its
    values literals or ``nn.<Activation>`` names (kept as strings), without ``eval``."""
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as error:
        raise ValueError(f"{what}: {text!r} is not an expression: {error.msg}") from None
    if isinstance(tree, ast.Call) and isinstance(tree.func, ast.Name) and tree.func.id == "dict":
        if tree.args or any(kw.arg is None for kw in tree.keywords):
            raise ValueError(f"{what}: dict(...) takes key=value arguments only; got {text!r}")
        items = [(kw.arg, kw.value) for kw in tree.keywords]
    elif isinstance(tree, ast.Dict) and all(isinstance(k, ast.Constant) for k in tree.keys):
        items = [(k.value, v) for k, v in zip(tree.keys, tree.values, strict=True)]
    else:
        raise ValueError(f"{what}: expected dict(...) or a {{...}} literal; got {text!r}")
    keys = [key for key, _ in items]
    repeated = sorted({str(key) for key in keys if keys.count(key) > 1})
    if repeated:  # Python refuses dict(a=1, a=2) and keeps the last of {'a': 1, 'a': 2}
        raise ValueError(f"{what}: {', '.join(repeated)} given twice in {text!r}")
    return {key: _value(node, what, key) for key, node in items}


def _value(node: ast.expr, what: str, key: Any) -> Any:
    if isinstance(node, ast.Attribute) and ast.unparse(node) in _ACTIVATION_NAMES:
        return ast.unparse(node).rsplit(".", 1)[1]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        return parse_expression(ast.unparse(node), f"{what}[{key!r}]")
    try:
        return ast.literal_eval(node)
    except ValueError:
        raise ValueError(
            f"{what}[{key!r}]: {ast.unparse(node)!r} is neither a literal nor one of "
            f"{', '.join(sorted(_ACTIVATION_NAMES))}"
        ) from None


_ACTIVATION_NAMES = {f"{m}.{a}" for m in ("nn", "th.nn", "torch.nn") for a in ACTIVATIONS}


class PolicyKwargs(FrozenModel):
    """The policy network (SB3's ``policy_kwargs`` for ``MlpPolicy``)."""

    net_arch: tuple[int, ...] | dict[Literal["pi", "vf"], tuple[int, ...]] = (64, 64)
    activation_fn: Literal[ACTIVATIONS] = "Tanh"  # type: ignore[valid-type]
    log_std_init: float = Field(0.0, ge=-5, le=2, description="initial log std of the action")
    ortho_init: bool = True

    @field_validator("net_arch")
    @classmethod
    def _positive_layers(cls, value):
        layers = value.values() if isinstance(value, dict) else [value]
        for sizes in layers:
            if not 1 <= len(sizes) <= MAX_LAYERS or any(not 1 <= n <= MAX_WIDTH for n in sizes):
                raise ValueError(f"net_arch: 1..{MAX_LAYERS} layers of 1..{MAX_WIDTH} units; "
                                 f"got {value}")  # fmt: skip
        return value

    def sb3(self) -> dict[str, Any]:
        """The keyword arguments SB3's policy takes (the activation as its torch class)."""
        from torch import nn

        arch = self.net_arch
        arch = {k: list(v) for k, v in arch.items()} if isinstance(arch, dict) else list(arch)
        return {
            "net_arch": arch,
            "activation_fn": getattr(nn, self.activation_fn),
            "log_std_init": self.log_std_init,
            "ortho_init": self.ortho_init,
        }


class NormalizeKwargs(FrozenModel):
    """``VecNormalize``'s arguments; its ``gamma`` defaults to PPO's (as the zoo sets it)."""

    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: float = Field(10.0, gt=0)
    clip_reward: float = Field(10.0, gt=0)
    gamma: float | None = Field(None, gt=0, le=1)
    epsilon: float = Field(1e-8, gt=0)


Schedule = float | str


class PpoHyperparameters(FrozenModel):
    """One env id's entry of ``agents/ppo.yaml``."""

    n_envs: int = Field(64, ge=1, le=4096)
    n_timesteps: int = Field(ge=1, le=10**10)
    policy: Literal["MlpPolicy"] = "MlpPolicy"
    normalize: bool | NormalizeKwargs = True
    frame_stack: int | None = Field(None, ge=1, le=64)
    n_steps: int = Field(256, ge=1, le=MAX_ROLLOUT)
    batch_size: int = Field(2048, ge=2)
    n_epochs: int = Field(5, ge=1, le=100)
    learning_rate: Schedule = 3e-4
    gamma: float = Field(0.99, gt=0, le=1)
    gae_lambda: float = Field(0.95, ge=0, le=1)
    clip_range: Schedule = 0.2
    ent_coef: float = Field(0.0, ge=0)
    vf_coef: float = Field(0.5, gt=0)
    max_grad_norm: float = Field(0.5, gt=0)
    target_kl: float | None = Field(None, gt=0)
    normalize_advantage: bool = True
    policy_kwargs: PolicyKwargs = Field(default_factory=PolicyKwargs)

    @field_validator("n_timesteps", mode="before")
    @classmethod
    def _whole_float(cls, value: Any) -> Any:
        """The zoo's ``n_timesteps: !!float 2e7``: a float, if whole."""
        if isinstance(value, float) and math.isfinite(value):
            if not value.is_integer():
                raise ValueError(f"{value!r} is not a whole number of timesteps")
            return int(value)
        return value

    @field_validator("policy_kwargs", "normalize", mode="before")
    @classmethod
    def _expression(cls, value: Any, info) -> Any:
        """The zoo's ``policy_kwargs``/``normalize`` as expression strings."""
        return parse_expression(value, info.field_name) if isinstance(value, str) else value

    @field_validator("learning_rate", "clip_range")
    @classmethod
    def _schedule(cls, value: Schedule, info) -> Schedule:
        start = _schedule_start(value, info.field_name)
        if not 0 < start <= 1:
            raise ValueError(f"{info.field_name}: {value!r} must lie in (0, 1]")
        return value

    @model_validator(mode="after")
    def _whole_minibatches(self) -> PpoHyperparameters:
        rollout = self.n_steps * self.n_envs
        if rollout > MAX_ROLLOUT:
            raise ValueError(f"n_steps x n_envs = {rollout} transitions per rollout exceeds "
                             f"{MAX_ROLLOUT} (SB3 holds the whole rollout in memory)")  # fmt: skip
        if rollout % self.batch_size:
            raise ValueError(
                f"batch_size {self.batch_size} must divide n_steps x n_envs = {rollout} (SB3 "
                "would train on a truncated last minibatch)"
            )
        return self

    @property
    def normalize_kwargs(self) -> NormalizeKwargs | None:
        """VecNormalize's arguments (gamma PPO's unless given), or None without it."""
        if self.normalize is False:
            return None
        kwargs = NormalizeKwargs() if self.normalize is True else self.normalize
        if kwargs.gamma is None:
            kwargs = kwargs.model_copy(update={"gamma": self.gamma})
        return kwargs

    def ppo_kwargs(self) -> dict[str, Any]:
        """PPO's constructor arguments (schedules as SB3 callables)."""
        names = ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "ent_coef",
                 "vf_coef", "max_grad_norm", "target_kl", "normalize_advantage")  # fmt: skip
        kwargs = {name: getattr(self, name) for name in names}
        kwargs["learning_rate"] = _schedule_callable(self.learning_rate, "learning_rate")
        kwargs["clip_range"] = _schedule_callable(self.clip_range, "clip_range")
        kwargs["policy_kwargs"] = self.policy_kwargs.sb3()
        return kwargs


_LINEAR = re.compile(r"lin_[0-9.eE+-]+")


def _schedule_start(value: Schedule, what: str) -> float:
    if isinstance(value, str):
        try:  # float() alone would take "lin_ 1e-3", "lin_1_0" and "lin_nan"
            if _LINEAR.fullmatch(value):
                return float(value[4:])
        except ValueError:
            pass
        raise ValueError(f"{what}: {value!r} is neither a number nor lin_<start>, e.g. lin_3e-4")
    return float(value)


def _schedule_callable(value: Schedule, what: str) -> float | LinearToZero:
    """SB3's schedule: a constant, or (``lin_x``) falling linearly from x to 0 over training."""
    start = _schedule_start(value, what)
    return LinearToZero(start) if isinstance(value, str) else start


class LinearToZero:
    """The zoo's ``lin_<start>``: SB3 calls it with the progress remaining (1 -> 0). A class,
    not a closure, so that a saved model's schedule unpickles by name."""

    def __init__(self, start: float) -> None:
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining

    def __repr__(self) -> str:
        return f"lin_{self.start}"


def default_hyperparameters_file() -> Path:
    return shipped_folder("agents") / "ppo.yaml"


def load_hyperparameters(env_id: str, path: str | Path | None = None) -> PpoHyperparameters:
    """``env_id``'s entry of the zoo-format file (default: the shipped ``agents/ppo.yaml``);
    errors name the file, the line and the key."""
    path = Path(path) if path is not None else default_hyperparameters_file()
    data, lines = read_yaml(path)
    if not isinstance(data, Mapping) or not data:
        raise ConfigFileError(f"{path}:1: expected a mapping of env ids to hyperparameters")
    if env_id not in data:
        raise ConfigFileError(
            f"{path}: no entry for env {env_id!r}; it has {', '.join(map(str, data))}"
        )
    entry = data[env_id]
    if entry is not None and not isinstance(entry, Mapping):
        raise ConfigFileError(f"{path}:{lines.get((env_id,), 1)}: {env_id}: expected a mapping "
                              f"of hyperparameters, got {type(entry).__name__}")  # fmt: skip
    try:
        return PpoHyperparameters.model_validate(entry or {})
    except ValidationError as error:
        # the entry's lines by the key path inside it, so that each error names its line
        inside = {key[1:]: line for key, line in lines.items() if key[:1] == (env_id,)}
        raise ConfigFileError(f"{env_id}: " + _located_errors(path, error, inside)) from None
