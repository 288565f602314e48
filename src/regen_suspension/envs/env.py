"""``regen_suspension/QuarterCarRSA-v0``: load-resistance control of a regenerative quarter car."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .spec import REWARD_TERMS, QuarterCarEnvConfig, load_env_config
from .task import QuarterCarTask

# step() writes the info keys out in this order (faster than formatting them every step)
assert REWARD_TERMS == ("comfort", "energy", "travel", "end_stop", "road_holding")


def observation_space(task: QuarterCarTask) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, (task.observation_size,), np.float32)


ACTION_SPACE = spaces.Box(-1.0, 1.0, (1,), np.float32)


class QuarterCarRSAEnv(gym.Env):
    """
    ## Description

    A quarter car (250 kg body, 35 kg wheel, 16 kN/m spring, 160 kN/m tyre) rides an ISO 8608
    random road on a regenerative shock absorber: an arm linkage, two planetary stages and a
    permanent-magnet generator feeding a 12 V battery through a converter that presents a
    controllable load resistance (the vehicle-scale design of ``docs/physics.md`` §8). Each
    control step (10 ms; 1 kHz RK4 physics inside) the agent sets the load, trading ride comfort
    (ISO 2631-1 weighted body acceleration) against harvested energy. The physics is the
    validated batched simulator of :mod:`regen_suspension.simulation`; this class orchestrates.
    That is v0's default; v1's is the datasheet RSA (``vehicle_v1``: a 48 V PMSM, sized gears,
    a 48 V converter and battery, §8.2) on the ``passenger_v1`` corner (tyre damping, the
    absorber's masses, its top mount). The spec's ``vehicle`` is a corner's preset name or its
    parameters (a mapping of :class:`~regen_suspension.models.quarter_car.QuarterCar`);
    ``randomize`` draws per episode a payload on the body (``payload_kg: [low, high]``, kg) and
    a factor on the tyre's stiffness (``tire_stiffness_scale``), uniform from the episode
    stream, reported in the reset info (``sprung_mass_kg``, ``tire_stiffness_n_per_m``).

    ## Action Space

    ``Box(-1, 1, (1,), float32)``, held for the control step. The action sets the damping the
    load gives at the wheel at the static stroke linearly,
    ``c(a) = c_min + (a + 1)/2 (c_max - c_min)``, with ``c_min = 0`` (open circuit) and
    ``c_max`` = the short-circuit damping ``K / R_a`` (4564 N s/m for the vehicle preset) by
    default (``action.scale: log``: ``c(a) = c_min (c_max / c_min)^((a + 1)/2)``, equal ratios
    for equal steps, a = 0 at ``sqrt(c_min c_max)``; it needs ``c_min > 0``); the load is
    ``R_L = K / c - R_a``, ``K = (1 + μ) (MR r g(x0) k)^2``, with the
    gear train's mesh loss ``μ = 1/η - 1`` (η its efficiency). The map, at any stroke, is
    :class:`regen_suspension.designs.load_map.LoadMap` (``env.task.load_map``). Out-of-range
    actions are clipped and flagged in ``info["action_clipped"]``; NaN or infinite actions are
    errors. An optional rate limit (``action.rate_limit_per_s``) bounds the change per second.

    ## Observation Space

    ``Box(-inf, inf, (7 + previews [+ 1],), float32)``: physical quantities in SI units,
    unbounded (Gymnasium's checker warns about the infinite bounds; normalise, e.g. with SB3's
    ``VecNormalize``). Default (``observation.mode: sensors``), what on-board sensors give at
    the end of the step:

    | index | channel | unit |
    |---|---|---|
    | 0 | body_accel_m_s2: body accelerometer | m/s² |
    | 1 | wheel_accel_m_s2: wheel accelerometer | m/s² |
    | 2 | deflection_m: stroke sensor, wheel travel from static (+ rebound) | m |
    | 3 | generator_speed_rad_s | rad/s |
    | 4 | generator_current_a | A |
    | 5 | vehicle_speed_m_s | m/s |
    | 6 | previous_action (applied) | - |

    ``mode: full_state`` replaces 0-4 by deflection (m), tyre deflection ``z_u - z_r`` (m),
    body and wheel velocities (m/s) and the current (A). ``observation.noise_std`` adds
    Gaussian noise per channel; ``observation.preview_distances_m`` appends the road elevation
    that far ahead relative to the road under the tyre (m); with ``reward.preference`` the
    episode's β is appended last.

    ## Rewards

    ``reward = Σ weight[term] * term`` over the terms, each in ``info["reward_<term>"]``:

    | term | per step | default weight |
    |---|---|---|
    | comfort | -mean a_w² over the step (m²/s⁴), a_w the W_k-weighted body acceleration | 1.0 |
    | energy | mean harvested power over the step (W) | 0.01 |
    | travel | -mean (travel / 0.075 m)² | 0.1 |
    | end_stop | -number of end-stop hits in the step | 1.0 |
    | road_holding | -mean (dynamic tyre load / static load)² | 0.0 |

    The episode means of comfort and energy are exactly ``-a_w²`` and the mean harvested power
    of the episode, the benchmark metrics (``episode_metrics()``). With ``reward.preference``
    a β ~ U[0, 1] is drawn per episode (or set by the ``preference`` reset option); the comfort
    and energy weights become ``2 (1 - β) w_comfort`` and ``2 β w_energy``.

    ## Starting State

    At rest in static equilibrium at the road's elevation, on a new road realization of a class
    drawn from ``road_classes`` at a speed drawn from ``speed_range_m_s``.

    ## Episode End

    Truncation after ``episode_duration_s`` (30 s, 3000 steps). Termination if the car fails
    (the absorber's stroke reaches the end of its mechanism, or the state turns non-finite;
    the car is then frozen in its last valid state), with the reason in ``info["failure"]``,
    and, if opted in, at an end-stop hit (``termination.on_end_stop_hit``).

    Every step's info has the reward terms, ``action_clipped``, ``load_resistance_ohm`` and
    ``episode_time_s`` (simulated time since the reset); the info of the step that ends the
    episode also carries ``episode_metrics`` (the dict of :meth:`episode_metrics`).

    ## Arguments

    ``gym.make("regen_suspension/QuarterCarRSA-v1", config=..., overrides=...,
    render_mode=None)``: ``config`` is the name of a shipped spec (the repository's ``envs/``
    folder, installed with the package; each id's default: ``quarter_car_rsa_v0``,
    ``quarter_car_rsa_v1``), a path to a YAML spec file (a ``Path``, or a string ending in
    ``.yaml``/``.yml`` or containing a path separator), a mapping (a whole spec: omitted keys
    take the class defaults, v0's), or a :class:`QuarterCarEnvConfig`; ``overrides`` is a
    mapping merged onto it key by key (``{"reward": {"weights": {"energy": 0.05}}}`` changes
    one weight of the id's spec). ``reset(seed=..., options=...)`` options: ``road_class``,
    ``speed`` (m/s, within the speed envelope of ``models.limits``), ``road_seed`` (same road
    for every controller), ``preference``. The seed splits into independent streams for the
    road, the episode draws and the sensor noise. ``render_mode="rgb_array"`` draws the car on
    the road.

    ## Version History

    * v0: initial version (the legacy ``vehicle`` RSA on the ``passenger`` corner, the
      action linear in the damping from the open circuit to short circuit).
    * v1: the ``vehicle_v1`` RSA on the ``passenger_v1`` corner; the action logarithmic in
      the damping from 50 to 3200 N s/m, a = 0 at the preset's nominal 400 N s/m; the
      energy weight 0.019 per W, at the semi-active front's exchange rate
      (``benchmarks/reward_exchange_rate.py``, ``docs/control.md``).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        config: str | os.PathLike | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
        render_mode: str | None = None,
        overrides: Mapping[str, Any] | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}; valid: rgb_array or None")
        self.config = load_env_config(config, overrides)
        self.task = QuarterCarTask(self.config, 1)
        self.action_space = ACTION_SPACE
        self.observation_space = observation_space(self.task)
        self.render_mode = render_mode
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.task.reset([0], [seed], [options])
        self._needs_reset = False
        return self.task.observe_row(0), self._reset_info()

    def _reset_info(self) -> dict[str, Any]:
        info = {"road_class": self.task.road_class[0], "speed_m_s": float(self.task.speed_m_s[0]),
                "preference": float(self.task.preference[0])}  # fmt: skip
        if self.config.randomize.active:
            car = self.task.vehicles[0]
            info["sprung_mass_kg"] = car.sprung_mass_kg
            info["tire_stiffness_n_per_m"] = car.tire_stiffness_n_per_m
        return info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("the episode has ended (or never started): call reset()")
        reward, terms, terminated, truncated, clipped, load, time = self.task.step_single(action)
        self._needs_reset = terminated or truncated
        comfort, energy, travel, end_stop, road_holding = terms
        info = {
            "reward_comfort": comfort,
            "reward_energy": energy,
            "reward_travel": travel,
            "reward_end_stop": end_stop,
            "reward_road_holding": road_holding,
            "action_clipped": clipped,
            "load_resistance_ohm": load,
            "episode_time_s": time,
        }
        if self._needs_reset:
            if terminated and self.task.failed()[0]:
                info["failure"] = self.task.failure_reason(0)
            info["episode_metrics"] = self.task.episode_metrics(0)
        return self.task.observe_row(0), reward, terminated, truncated, info

    def episode_metrics(self) -> dict[str, float]:
        """Benchmark metrics of the current episode (ISO 2631-1 a_w, energy, travel, ...)."""
        return self.task.episode_metrics(0)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import draw_quarter_car

        return draw_quarter_car(self.task, 0)
