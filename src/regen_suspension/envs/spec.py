"""The environment's validated, frozen configuration, and where named specs are found.

A spec is a mapping (or a YAML file in the repository's top-level ``envs/`` folder, by name)
validated into :class:`QuarterCarEnvConfig`; unknown keys are errors naming the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ..config import FrozenModel
from ..physics.presets import RsaPresetName, VehicleName
from ..physics.road import RoadClass
from ..physics.simulator import SimulationConfig

#: The repository's folder of named specs (present in a source checkout).
SPEC_FOLDER = Path(__file__).resolve().parents[3] / "envs"
DEFAULT_SPEC = "quarter_car_rsa_v0"

REWARD_TERMS = ("comfort", "energy", "travel", "end_stop", "road_holding")
SENSOR_CHANNELS = (
    "body_accel_m_s2", "wheel_accel_m_s2", "deflection_m", "generator_speed_rad_s",
    "generator_current_a", "vehicle_speed_m_s", "previous_action",
)  # fmt: skip
FULL_STATE_CHANNELS = (
    "deflection_m", "tire_deflection_m", "body_velocity_m_s", "wheel_velocity_m_s",
    "generator_current_a", "vehicle_speed_m_s", "previous_action",
)  # fmt: skip


class ActionConfig(FrozenModel):
    """Map of the action a in [-1, 1] to the load: linear in the electrical damping at the
    wheel at mid-stroke, ``c(a) = c_min + (a + 1)/2 (c_max - c_min)``, then
    ``R_L = K / c - R_a`` with ``K = (MR r g(0) k)^2`` (``c = 0``: open circuit)."""

    min_damping_n_s_per_m: float = Field(0.0, ge=0, description="c at a = -1 (0: open)")
    max_damping_n_s_per_m: float | None = Field(
        None, gt=0, description="c at a = +1; None: the short-circuit damping"
    )
    rate_limit_per_s: float | None = Field(
        None, gt=0, description="largest change of the applied action per second"
    )


class ObservationConfig(FrozenModel):
    """What the agent sees (float32). ``sensors``: on-board sensors; ``full_state``: the
    simulator state. Noise: Gaussian standard deviation per channel name (channel units)."""

    mode: Literal["sensors", "full_state"] = "sensors"
    noise_std: dict[str, float] = Field(default_factory=dict)
    preview_distances_m: tuple[float, ...] = Field(
        (), description="road elevation ahead of the tyre (m), relative to the road under it"
    )

    @model_validator(mode="after")
    def _check(self) -> ObservationConfig:
        channels = self.channels
        for name, std in self.noise_std.items():
            if name not in channels:
                raise ValueError(
                    f"noise_std: unknown channel {name!r}; valid: {', '.join(channels)}"
                )
            if not std >= 0:
                raise ValueError(f"noise_std[{name!r}] must be >= 0; got {std}")
        if any(d <= 0 for d in self.preview_distances_m):
            raise ValueError("preview_distances_m must be > 0")
        return self

    @property
    def channels(self) -> tuple[str, ...]:
        base = SENSOR_CHANNELS if self.mode == "sensors" else FULL_STATE_CHANNELS
        preview = tuple(f"road_preview_{d:g}_m" for d in self.preview_distances_m)
        return base + preview


class RewardConfig(FrozenModel):
    """``reward = Σ weight[term] * term`` (terms documented in the env). With
    ``preference`` a β in [0, 1] is drawn per episode and appended to the observation; the
    comfort and energy weights become ``2 (1 - β) w_comfort`` and ``2 β w_energy``."""

    weights: dict[str, float] = Field(
        default_factory=lambda: {
            "comfort": 1.0, "energy": 0.01, "travel": 0.1, "end_stop": 1.0,
            "road_holding": 0.0,
        }
    )  # fmt: skip
    preference: bool = False
    travel_scale_m: float = Field(0.075, gt=0, description="travel normalisation (m)")

    @field_validator("weights")
    @classmethod
    def _known_terms(cls, weights: dict[str, float]) -> dict[str, float]:
        unknown = set(weights) - set(REWARD_TERMS)
        if unknown:
            raise ValueError(
                f"unknown reward terms {sorted(unknown)}; valid: {', '.join(REWARD_TERMS)}"
            )
        return {term: float(weights.get(term, 0.0)) for term in REWARD_TERMS}


class TerminationConfig(FrozenModel):
    """Opt-in failures that end an episode early (terminated, not truncated)."""

    on_end_stop_hit: bool = False


class QuarterCarEnvConfig(FrozenModel):
    """Everything the environment depends on (SI units)."""

    vehicle: VehicleName = "passenger"
    rsa_preset: RsaPresetName = "vehicle"
    road_classes: tuple[RoadClass, ...] = Field(
        ("C",), min_length=1, description="drawn per episode"
    )
    speed_range_m_s: tuple[float, float] = Field((20.0, 20.0), description="uniform per episode")
    episode_duration_s: float = Field(30.0, gt=0)
    simulation: SimulationConfig = Field(default_factory=SimulationConfig)
    action: ActionConfig = Field(default_factory=ActionConfig)
    observation: ObservationConfig = Field(default_factory=ObservationConfig)
    reward: RewardConfig = Field(default_factory=RewardConfig)
    termination: TerminationConfig = Field(default_factory=TerminationConfig)

    @model_validator(mode="after")
    def _check(self) -> QuarterCarEnvConfig:
        lo, hi = self.speed_range_m_s
        if not 0 < lo <= hi:
            raise ValueError(f"speed_range_m_s must satisfy 0 < min <= max; got {lo}, {hi}")
        steps = self.episode_duration_s / self.simulation.control_interval_s
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise ValueError(
                f"episode_duration_s={self.episode_duration_s} is not a whole number of control "
                f"intervals of {self.simulation.control_interval_s} s"
            )
        return self

    @property
    def episode_steps(self) -> int:
        return round(self.episode_duration_s / self.simulation.control_interval_s)


def available_specs() -> list[str]:
    return sorted(p.stem for p in SPEC_FOLDER.glob("*.yaml")) if SPEC_FOLDER.is_dir() else []


def load_env_config(spec: str | Mapping[str, Any] | QuarterCarEnvConfig | None = None):
    """A config from a spec name (``envs/<name>.yaml``), a mapping, or a config."""
    if spec is None:
        spec = DEFAULT_SPEC
    if isinstance(spec, QuarterCarEnvConfig):
        return spec
    if isinstance(spec, Mapping):
        return QuarterCarEnvConfig.model_validate(dict(spec))
    if isinstance(spec, str):
        path = SPEC_FOLDER / f"{spec}.yaml"
        if not path.is_file():
            if spec == DEFAULT_SPEC:  # an installed package without the repository's folder
                return QuarterCarEnvConfig()
            raise ValueError(
                f"unknown environment spec {spec!r}; available: {', '.join(available_specs())}"
            )
        import yaml

        data = yaml.safe_load(path.read_text()) or {}
        if not isinstance(data, Mapping):
            raise ValueError(f"{path}: a spec must be a mapping of settings")
        return QuarterCarEnvConfig.model_validate(data)
    raise TypeError(f"spec must be a name, a mapping or a QuarterCarEnvConfig, not {type(spec)}")
