"""One benchmark cell: a controller (or a passive plant) on one road class and speed over a set
of road seeds, metrics as means with 95 % confidence intervals (``regen-suspension evaluate``).

Road seeds are ``simulate``'s: seed k is ``IsoRoad(...).profile(..., np.random.default_rng(k))``,
so a cell's run on seed k is the road ``simulate --seed k`` drives. The metrics cover a
stationary window after ``warmup_s`` (``control.closed_loop``). A law starts from its tuned
gains (``agents/baselines.yaml``, ``regen-suspension tune``); ``params`` override them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from ..common.config import FrozenModel
from ..common.provenance import provenance
from ..control.closed_loop import passive_rollout, rollout
from ..control.controllers import CONTROLLERS, SensorLaw
from ..designs.presets import RSA_PRESETS, VEHICLES, RsaPresetName, VehicleName, passive_absorber
from ..models import limits
from ..models.road import IsoRoad, RoadClass
from ..rl.policy import PolicyController, policy_digest, resolve_policy
from .statistics import confidence
from .tuning import load_baselines

#: The passive plants by their CLI names (no controller: their own force law).
PASSIVE = ("passive", "hydraulic")
#: The metrics a cell reports first (all of simulate's are reported).
HEADLINE = (
    "weighted_rms_accel", "mean_harvested_power_w", "rms_dynamic_tire_load_ratio",
    "max_suspension_travel", "bump_stop_hits",
)  # fmt: skip


class EvaluateSpec(FrozenModel):
    """A benchmark cell (SI units)."""

    controller: str = Field(description="a law of control.controllers.CONTROLLERS or a plant")
    params: dict[str, float | str] = Field(default_factory=dict, description="the law's gains")
    sensors: bool = Field(False, description="run a full-state law on sensors (estimator)")
    tuned: bool = Field(True, description="start from agents/baselines.yaml's gains")
    rsa_preset: RsaPresetName = "vehicle_v1"
    vehicle: VehicleName = "passenger_v1"
    road_class: RoadClass = "C"
    speed_m_s: float = Field(20.0, gt=0)
    seeds: tuple[int, ...] = Field(tuple(range(10)), min_length=2)
    duration_s: float = Field(60.0, gt=0)
    warmup_s: float = Field(5.0, ge=0)

    _known = field_validator("controller")(lambda cls, name: check_controller_name(name))

    @field_validator("speed_m_s")
    @classmethod
    def _speed(cls, value: float) -> float:
        limits.check_speed(value, "speed_m_s")
        return value

    _distinct = field_validator("seeds")(lambda cls, seeds: check_seeds(seeds))


#: A trained policy's controller name: ``ppo:<shipped name or folder>``.
POLICY_PREFIX = "ppo:"


def check_controller_name(name: str) -> str:
    """A law of :data:`CONTROLLERS`, a passive plant or ``ppo:<policy>``, else an error
    listing them."""
    if name.startswith(POLICY_PREFIX):
        resolve_policy(name.removeprefix(POLICY_PREFIX))  # names the shipped ones if not found
        return name
    if name not in CONTROLLERS and name not in PASSIVE:
        raise ValueError(
            f"unknown controller {name!r}; valid: {', '.join([*PASSIVE, *CONTROLLERS])}, "
            f"or {POLICY_PREFIX}<trained policy: a name in agents/trained or a folder>"
        )
    return name


def check_seeds(seeds: tuple[int, ...]) -> tuple[int, ...]:
    """Road seeds: distinct and >= 0 (each is ``simulate``'s road)."""
    if len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"seeds must be distinct and >= 0; got {list(seeds)}")
    return seeds


def build_law(spec: EvaluateSpec):
    """The controller the spec names with its gains, or the passive plant
    (:func:`resolve_law`)."""
    nominal = RSA_PRESETS[spec.rsa_preset]().nominal_load_resistance_ohm
    return resolve_law(spec.controller, spec.params, spec.sensors, spec.tuned, nominal,
                       spec.rsa_preset)  # fmt: skip


def resolve_law(
    controller: str,
    params: dict,
    sensors: bool = False,
    tuned: bool = True,
    nominal_load_ohm: float | None = None,
    rsa_preset: str | None = None,
):
    """A law by its CLI name with its gains: the tuned ones (``agents/baselines.yaml``) unless
    ``tuned`` is false, then ``params`` over them; validated (an unknown or bad gain is an
    error naming it). ``fixed-load`` without a load is the preset's nominal
    (``nominal_load_ohm``). The plants ``passive`` (``damping_n_s_per_m``) and ``hydraulic``
    (no params) are absorbers, not controllers. ``ppo:<policy>`` is a trained policy
    (:func:`policy_controller`; its env's RSA must be ``rsa_preset``, when given)."""
    if controller.startswith(POLICY_PREFIX):
        if params or sensors or not tuned:
            raise ValueError(f"{controller}: a trained policy takes no params, sensors or "
                             "untuned (it reads the sensors as its env did)")  # fmt: skip
        return policy_controller(controller.removeprefix(POLICY_PREFIX), rsa_preset)
    if controller in PASSIVE and sensors:
        raise ValueError(f"the {controller} absorber is passive: it reads no sensors")
    if controller == "passive":
        unknown = sorted(set(params) - {"damping_n_s_per_m"})
        if unknown:
            raise ValueError(f"the passive damper takes damping_n_s_per_m only; got {unknown}")
        return passive_absorber("linear", params.get("damping_n_s_per_m"))
    if controller == "hydraulic":
        if params:
            raise ValueError(f"the hydraulic absorber takes no params; got {sorted(params)}")
        return passive_absorber("hydraulic")
    if sensors and CONTROLLERS[controller].reads == "sensors":
        full_state = [name for name, law in CONTROLLERS.items() if law.reads == "full_state"]
        raise ValueError(f"{controller} reads no full state (sensors only); running on sensors "
                         f"is for the full-state laws: {', '.join(full_state)}")  # fmt: skip
    gains = dict(params)
    if controller == "fixed-load" and "load_resistance_ohm" not in gains:
        if nominal_load_ohm is None:
            raise ValueError("fixed-load needs load_resistance_ohm (no preset's nominal here)")
        gains["load_resistance_ohm"] = nominal_load_ohm
    if tuned:
        gains = {**load_baselines().get(controller, {}), **gains}
    law = CONTROLLERS[controller](**gains)
    return SensorLaw(law=law) if sensors else law


def policy_controller(source: str, rsa_preset: str | None = None) -> PolicyController:
    """The policy as a controller, with a digest of its files (so that a saved benchmark unit
    is redone when the policy changes); refused on another RSA than its env's."""
    folder = resolve_policy(source)
    controller = PolicyController(source=source, digest=policy_digest(folder))
    config = controller.policy.config
    if rsa_preset is not None and not config.rsa_is(rsa_preset):
        trained = config.rsa_preset if isinstance(config.rsa_preset, str) else "given inline"
        raise ValueError(f"ppo:{source} was trained with the RSA {trained!r}; this cell runs "
                         f"{rsa_preset!r} (its action map would be another's)")  # fmt: skip
    return controller


def describe_law(name: str, law) -> dict[str, Any]:
    """The resolved law as strict JSON: its name, class and every gain (an infinite one, an
    open circuit, as the string "inf")."""
    gains = {k: "inf" if v == math.inf else v for k, v in law.model_dump(mode="json").items()}
    if name in PASSIVE:
        return {"absorber": name, **gains}
    return {"name": name, "class": type(law).__name__, **gains}


def evaluate(spec: EvaluateSpec) -> dict[str, Any]:
    """Run the cell: every seed's road in one batch; per-seed metrics and their summary."""
    law = build_law(spec)
    vehicle = VEHICLES[spec.vehicle]
    length = spec.speed_m_s * (spec.warmup_s + spec.duration_s + 1.0)
    roads = [
        IsoRoad(road_class=spec.road_class).profile(length, np.random.default_rng(seed))
        for seed in spec.seeds
    ]
    window = (roads, spec.speed_m_s, spec.duration_s, spec.warmup_s)
    if spec.controller in PASSIVE:
        metrics = passive_rollout(law, vehicle, *window)
    else:
        metrics = rollout(RSA_PRESETS[spec.rsa_preset](), vehicle, law, *window)
    resolved = describe_law(spec.controller, law)
    names = [*HEADLINE, *(n for n in sorted(metrics) if n not in HEADLINE)]
    per_seed = [
        {"seed": seed, **{n: float(metrics[n][k]) for n in names}}
        for k, seed in enumerate(spec.seeds)
    ]
    return {
        "controller": resolved,
        "metrics": {n: confidence(metrics[n]) for n in names},
        "per_seed": per_seed,
        "provenance": provenance(spec.model_dump(mode="json")),
    }
