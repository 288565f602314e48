"""The environment's validated, frozen configuration, and where named specs are found.

A spec is a mapping, a :class:`QuarterCarEnvConfig`, the name of a shipped spec (a YAML file
of the repository's top-level ``envs/`` folder, installed with the package) or an explicit path
to a YAML file; it is validated into :class:`QuarterCarEnvConfig` and unknown keys are errors
naming the key. Every field that could make an observation, a reward or a metric non-finite
(or the run absurdly large) is bounded, and the error says why.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ..common.config import FrozenModel, load_model_file, shipped_folder
from ..designs.presets import RSA_PRESETS, RsaPreset, RsaPresetName, VehicleName
from ..models import limits
from ..models.absorber import RegenerativeAbsorber
from ..models.battery import Battery
from ..models.quarter_car import Installation, QuarterCar
from ..models.road import RoadClass
from ..simulation.simulator import SimulationConfig

DEFAULT_SPEC = "quarter_car_rsa_v0"
SPEC_SUFFIXES = (".yaml", ".yml")

REWARD_TERMS = ("comfort", "energy", "travel", "end_stop", "road_holding")
SENSOR_CHANNELS = (
    "body_accel_m_s2", "wheel_accel_m_s2", "deflection_m", "generator_speed_rad_s",
    "generator_current_a", "vehicle_speed_m_s", "previous_action",
)  # fmt: skip
FULL_STATE_CHANNELS = (
    "deflection_m", "tire_deflection_m", "body_velocity_m_s", "wheel_velocity_m_s",
    "generator_current_a", "vehicle_speed_m_s", "previous_action",
)  # fmt: skip

#: Largest noise standard deviation per observation channel (channel units), about a sensor's
#: full scale: noisier, the channel carries no information, and unbounded noise overflows the
#: float32 observation (noise_std 1e39 is inf).
NOISE_STD_MAX = {
    "body_accel_m_s2": 100.0,  # 10 g, a body accelerometer's full scale
    "wheel_accel_m_s2": 1000.0,  # 100 g, a wheel accelerometer's full scale
    "deflection_m": 0.2,  # more than the travel the end stops allow
    "tire_deflection_m": 0.2,
    "body_velocity_m_s": 10.0,
    "body_velocity_estimate_m_s": 10.0,
    "wheel_velocity_m_s": 10.0,
    "generator_speed_rad_s": 1e4,  # the rotor's range (9 300 rad/s on class H at 70 m/s)
    "generator_current_a": 1000.0,
    "vehicle_speed_m_s": limits.MAX_SPEED_M_S,
    "previous_action": 2.0,  # the width of the action range
    "road_preview": 1.0,  # m, for every road_preview_* channel
}
#: Farthest road preview (m): a road-preview camera or lidar sees 5-30 m ahead; the episode's
#: road is generated this much longer.
MAX_PREVIEW_DISTANCE_M = 50.0
#: Most preview channels (each is one observation entry).
MAX_PREVIEWS = 64
#: Largest |weight| of a reward term. The reward's meaning is set by the weights' ratios; the
#: terms reach 5e5 (comfort: a_w^2 in end-stop impacts on class H at 70 m/s), so |w| <= 1e6
#: keeps the reward below ~1e12, far inside the float32 in which learners store it
#: (``weights.comfort: 1e308`` gives an infinite reward).
MAX_REWARD_WEIGHT = 1e6
#: Range of the travel normalisation (m): below 1 mm the travel term (travel / scale)^2
#: divides by less than a stroke sensor resolves (1e-300 overflows it); above 1 m, longer than
#: any suspension's travel, the term vanishes (set its weight to 0 instead).
TRAVEL_SCALE_RANGE_M = (1e-3, 1.0)
#: Largest damping of the action map (N s/m): ten times the critical damping of the shipped
#: vehicle's wheel hop, 2 sqrt((k_s + k_t) m_u) = 5.0 kN s/m. The RSA preset's short-circuit
#: damping bounds it further when the environment is built.
MAX_ACTION_DAMPING_N_S_PER_M = 5e4
#: Range of the action rate limit (1/s): at 0.01/s a full-range change takes 200 s (the
#: action is frozen within an episode); above 1e4/s it takes less than 0.2 ms and limits
#: nothing at any control interval.
RATE_LIMIT_RANGE_PER_S = (1e-2, 1e4)


class ActionConfig(FrozenModel):
    """Map of the action a in [-1, 1] to the load through the damping the load gives at the
    wheel at the static stroke: ``linear``, ``c(a) = c_min + (a + 1)/2 (c_max - c_min)``, or
    ``log``, ``c(a) = c_min (c_max / c_min)^((a + 1)/2)`` (equal steps of a are equal ratios
    of damping, and a = 0 is the geometric mean ``sqrt(c_min c_max)``: the useful band of a
    load controller spans a decade or two, which the linear map crowds near a = -1); then
    ``R_L = K / c - R_a`` with ``K = (1 + μ) (MR r g(x0) k)^2``, μ the gears' mesh loss
    (``c = 0``: open circuit; :class:`regen_suspension.designs.load_map.LoadMap`)."""

    scale: Literal["linear", "log"] = Field("linear", description="how a maps to the damping")
    min_damping_n_s_per_m: float = Field(0.0, ge=0, description="c at a = -1 (0: open)")
    max_damping_n_s_per_m: float | None = Field(
        None, gt=0, description="c at a = +1; None: the short-circuit damping"
    )
    rate_limit_per_s: float | None = Field(
        None, gt=0, description="largest change of the applied action per second"
    )

    @model_validator(mode="after")
    def _check(self) -> ActionConfig:
        low, high = self.min_damping_n_s_per_m, self.max_damping_n_s_per_m
        for name, value in (("min_damping_n_s_per_m", low), ("max_damping_n_s_per_m", high)):
            if value is not None:
                limits.check_range(
                    value, name, 0.0, MAX_ACTION_DAMPING_N_S_PER_M, "N s/m",
                    "ten times the critical damping of the wheel hop",
                )  # fmt: skip
        if self.rate_limit_per_s is not None:
            limits.check_range(
                self.rate_limit_per_s, "rate_limit_per_s", *RATE_LIMIT_RANGE_PER_S, "1/s",
                "slower freezes the action for 200 s; faster limits nothing: use null",
            )  # fmt: skip
        if high is not None and not low < high:
            raise ValueError(
                f"max_damping_n_s_per_m={high} must exceed min_damping_n_s_per_m={low} "
                f"(the action must change the damping)"
            )
        if self.scale == "log" and low <= 0:
            raise ValueError(
                f"scale 'log' needs min_damping_n_s_per_m > 0 (got {low}): a logarithmic map "
                "cannot reach the open circuit"
            )
        return self


class ObservationConfig(FrozenModel):
    """What the agent sees (float32). ``sensors``: on-board sensors; ``full_state``: the
    simulator state. Noise: Gaussian standard deviation per channel name (channel units)."""

    mode: Literal["sensors", "full_state"] = "sensors"
    noise_std: dict[str, float] = Field(default_factory=dict)
    preview_distances_m: tuple[float, ...] = Field(
        (), max_length=MAX_PREVIEWS,
        description="road elevation ahead of the tyre (m), relative to the road under it",
    )  # fmt: skip
    body_velocity_estimate_hz: float | None = Field(
        None, gt=0, le=5,
        description="adds body_velocity_estimate_m_s (sensors only): the body accelerometer "
        "through a leaky integrator with this cutoff (Hz), as the sensor laws estimate it",
    )  # fmt: skip

    @model_validator(mode="after")
    def _check(self) -> ObservationConfig:
        if self.body_velocity_estimate_hz is not None and self.mode != "sensors":
            raise ValueError(
                "body_velocity_estimate_hz needs mode: sensors (full_state has the true body "
                "velocity)"
            )
        for d in self.preview_distances_m:
            if not 0 < d <= MAX_PREVIEW_DISTANCE_M:
                raise ValueError(
                    f"preview_distances_m: {d} m must lie in (0, {MAX_PREVIEW_DISTANCE_M:g}] m "
                    f"(a road-preview sensor's range; the episode's road is made that longer)"
                )
        channels = self.channels
        if len(set(channels)) < len(channels):
            raise ValueError(
                f"preview_distances_m {list(self.preview_distances_m)} give the same channel "
                f"name twice ({', '.join(c for c in channels if c.startswith('road_preview_'))})"
            )
        for name, std in self.noise_std.items():
            if name not in channels:
                raise ValueError(
                    f"noise_std: unknown channel {name!r}; valid: {', '.join(channels)}"
                )
            top = NOISE_STD_MAX["road_preview" if name.startswith("road_preview_") else name]
            if not 0 <= std <= top:
                raise ValueError(
                    f"noise_std[{name!r}]={std} must lie in [0, {top:g}] (the channel's "
                    f"physical range: a noisier channel carries no information)"
                )
        return self

    @property
    def channels(self) -> tuple[str, ...]:
        base = SENSOR_CHANNELS if self.mode == "sensors" else FULL_STATE_CHANNELS
        if self.body_velocity_estimate_hz is not None:
            base = (*base, "body_velocity_estimate_m_s")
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

    @field_validator("travel_scale_m")
    @classmethod
    def _sane_scale(cls, value: float) -> float:
        limits.check_range(
            value, "travel_scale_m", *TRAVEL_SCALE_RANGE_M, "m",
            "below a stroke sensor's resolution the travel term overflows; above any travel it "
            "vanishes",
        )  # fmt: skip
        return value

    @field_validator("weights")
    @classmethod
    def _known_terms(cls, weights: dict[str, float]) -> dict[str, float]:
        unknown = set(weights) - set(REWARD_TERMS)
        if unknown:
            raise ValueError(
                f"unknown reward terms {sorted(unknown)}; valid: {', '.join(REWARD_TERMS)}"
            )
        for term, weight in weights.items():
            if not abs(weight) <= MAX_REWARD_WEIGHT:
                raise ValueError(
                    f"weights[{term!r}]={weight}: |weight| must be <= {MAX_REWARD_WEIGHT:g} "
                    f"(the weights' ratios set the reward; larger ones push it toward the "
                    f"float32 overflow of learners' buffers)"
                )
        return {term: float(weights.get(term, 0.0)) for term in REWARD_TERMS}


#: Sane ranges of the per-episode draws: a payload from half the body's mass removed to its
#: mass added, a tyre from half to twice its stiffness (wear, pressure, another tyre).
TIRE_SCALE_RANGE = (0.5, 2.0)


class RandomizationConfig(FrozenModel):
    """Per-episode draws of the corner's parameters, uniform, from each env's episode stream
    (none by default, so a spec without them draws exactly as before)."""

    payload_kg: tuple[float, float] | None = Field(
        None, description="added to the sprung mass (kg): [low, high]"
    )
    tire_stiffness_scale: tuple[float, float] | None = Field(
        None, description="factor on the tyre's stiffness: [low, high]"
    )

    @model_validator(mode="after")
    def _check(self) -> RandomizationConfig:
        for name in ("payload_kg", "tire_stiffness_scale"):
            value = getattr(self, name)
            if value is not None and not value[0] <= value[1]:
                raise ValueError(f"{name} must be [low, high] with low <= high; got {list(value)}")
        scale = self.tire_stiffness_scale
        if scale is not None and not (
            TIRE_SCALE_RANGE[0] <= scale[0] and scale[1] <= TIRE_SCALE_RANGE[1]
        ):
            raise ValueError(
                f"tire_stiffness_scale {list(scale)} must lie within {list(TIRE_SCALE_RANGE)} "
                "(half to twice the tyre's stiffness)"
            )
        return self

    @property
    def active(self) -> bool:
        return self.payload_kg is not None or self.tire_stiffness_scale is not None


class TerminationConfig(FrozenModel):
    """Opt-in failures that end an episode early (terminated, not truncated)."""

    on_end_stop_hit: bool = False


class InlineRsa(FrozenModel):
    """An RSA given by its parameters instead of a preset's name: what a preset holds (the
    absorber, how it is installed, the battery its converter charges) and the load the
    action's reference is (``RsaPreset``). ``InlineRsa.of(RSA_PRESETS[name]())`` is a
    preset's, to edit."""

    absorber: RegenerativeAbsorber
    installation: Installation = Field(default_factory=Installation)
    battery: Battery = Field(default_factory=Battery)
    nominal_load_resistance_ohm: float = Field(gt=0, description="R_L at the nominal (ohm)")

    @classmethod
    def of(cls, preset: RsaPreset) -> InlineRsa:
        return cls(absorber=preset.absorber, installation=preset.installation,
                   battery=preset.battery,
                   nominal_load_resistance_ohm=preset.nominal_load_resistance_ohm)  # fmt: skip

    def preset(self) -> RsaPreset:
        return RsaPreset(absorber=self.absorber, installation=self.installation,
                         nominal_load_resistance_ohm=self.nominal_load_resistance_ohm,
                         description="given inline", battery=self.battery)  # fmt: skip


class QuarterCarEnvConfig(FrozenModel):
    """Everything the environment depends on (SI units)."""

    vehicle: VehicleName | QuarterCar = Field(
        "passenger", description="a corner by preset name, or its parameters (QuarterCar)"
    )
    rsa_preset: RsaPresetName | InlineRsa = Field(
        "vehicle", description="an RSA preset's name, or its parameters (InlineRsa)"
    )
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
    randomize: RandomizationConfig = Field(default_factory=RandomizationConfig)

    @field_validator("speed_range_m_s")
    @classmethod
    def _speeds_in_envelope(cls, value: tuple[float, float]) -> tuple[float, float]:
        lo, hi = value
        limits.check_speed(lo, "speed_range_m_s[0]")
        limits.check_speed(hi, "speed_range_m_s[1]")
        if not lo <= hi:
            raise ValueError(f"speed_range_m_s must satisfy min <= max; got {lo}, {hi}")
        return value

    @field_validator("episode_duration_s")
    @classmethod
    def _duration_in_envelope(cls, value: float) -> float:
        if value < limits.MIN_EPISODE_DURATION_S:
            raise ValueError(
                f"episode_duration_s={value!r} s is shorter than "
                f"{limits.MIN_EPISODE_DURATION_S:g} s (ISO 2631-1's W_k needs seconds to "
                "settle: a shorter episode's comfort and energy metrics measure the start)"
            )
        if value > limits.MAX_EPISODE_DURATION_S:
            raise ValueError(
                f"episode_duration_s={value!r} s exceeds {limits.MAX_EPISODE_DURATION_S:g} s "
                f"(ten minutes: learning needs many episodes, and longer ones' roads make too "
                f"large a batch)"
            )
        return value

    @model_validator(mode="after")
    def _whole_steps(self) -> QuarterCarEnvConfig:
        limits.check_lead_in(
            self.simulation.lead_in_s, self.episode_duration_s, "episode_duration_s"
        )
        interval = self.simulation.control_interval_s
        steps = self.episode_duration_s / interval
        if steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-9 * steps:
            raise ValueError(
                f"episode_duration_s={self.episode_duration_s} is not a whole number of control "
                f"intervals of {interval} s"
            )
        return self

    @model_validator(mode="after")
    def _payload_fits(self) -> QuarterCarEnvConfig:
        payload = self.randomize.payload_kg
        if payload is not None:
            m_s = self.corner.sprung_mass_kg
            if not (-0.5 * m_s <= payload[0] and payload[1] <= m_s):
                raise ValueError(
                    f"randomize.payload_kg {list(payload)} must lie within "
                    f"[{-0.5 * m_s:g}, {m_s:g}] kg: from half the body's {m_s:g} kg removed to "
                    "as much added"
                )
        return self

    @property
    def observation_layout(self) -> tuple[str, ...]:
        """The observation's entries in order: the channels, then ``preference`` if used."""
        return self.observation.channels + (("preference",) if self.reward.preference else ())

    @property
    def rsa(self) -> RsaPreset:
        """The RSA (the preset's, or as given)."""
        if isinstance(self.rsa_preset, InlineRsa):
            return self.rsa_preset.preset()
        return RSA_PRESETS[self.rsa_preset]()

    def rsa_is(self, name: str) -> bool:
        """Whether this spec's RSA is the preset ``name`` (by name, or parameter for
        parameter)."""
        if isinstance(self.rsa_preset, InlineRsa):
            return self.rsa_preset == InlineRsa.of(RSA_PRESETS[name]())
        return self.rsa_preset == name

    @property
    def corner(self) -> QuarterCar:
        """The vehicle's parameters (the preset's, or as given)."""
        from ..designs.presets import VEHICLES

        return VEHICLES[self.vehicle] if isinstance(self.vehicle, str) else self.vehicle

    @property
    def episode_steps(self) -> int:
        return round(self.episode_duration_s / self.simulation.control_interval_s)


def spec_folder() -> Path:
    """The folder of the shipped specs (the repository's ``envs/``, or its installed copy)."""
    return shipped_folder("envs")


def available_specs() -> list[str]:
    """Names of the shipped specs."""
    folder = spec_folder()
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def is_spec_path(spec: str | os.PathLike) -> bool:
    """Whether ``spec`` names a file rather than a shipped spec: a path object, or a string
    ending in .yaml/.yml or containing a path separator."""
    if isinstance(spec, os.PathLike):
        return True
    separators = {"/", os.sep, os.altsep} - {None}
    return spec.lower().endswith(SPEC_SUFFIXES) or any(sep in spec for sep in separators)


def spec_path(spec: str | os.PathLike) -> Path:
    """The YAML file of a spec: an explicit path as given, or a shipped spec by name (no other
    lookup: a bare name is never read from the working directory)."""
    if is_spec_path(spec):
        return Path(spec)
    names = available_specs()
    if spec not in names:
        raise ValueError(
            f"unknown environment spec {spec!r}; available: {', '.join(names) or 'none'} "
            f"(the shipped specs; or give a path to a .yaml file)"
        )
    return spec_folder() / f"{spec}.yaml"


def load_env_config(
    spec: str | os.PathLike | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> QuarterCarEnvConfig:
    """A config from a shipped spec name, a path to a YAML spec, a mapping, or a config
    (``None``: the default spec), with ``overrides`` merged onto it key by key (nested
    mappings merged, everything else replaced) and the result validated again. File errors
    name the file and line (``ConfigFileError``)."""
    config = _load(DEFAULT_SPEC if spec is None else spec)
    if overrides:
        if not isinstance(overrides, Mapping):
            raise TypeError(f"overrides must be a mapping of spec keys, not {type(overrides)}")
        merged = _merge(config.model_dump(mode="python"), overrides)
        config = QuarterCarEnvConfig.model_validate(merged)
    return config


def _load(spec) -> QuarterCarEnvConfig:
    if isinstance(spec, QuarterCarEnvConfig):
        return spec
    if isinstance(spec, Mapping):
        return QuarterCarEnvConfig.model_validate(dict(spec))
    if isinstance(spec, str | os.PathLike):
        return load_model_file(QuarterCarEnvConfig, spec_path(spec))
    raise TypeError(
        f"spec must be a spec name, a path, a mapping or a QuarterCarEnvConfig, not {type(spec)}"
    )


def _merge(base: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)  # e.g. one reward weight, the others kept
        else:
            out[key] = value
    return out
