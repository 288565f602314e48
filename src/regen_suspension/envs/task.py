"""The batched task behind every environment: N quarter cars with RSAs, the action map, the
observations, the reward terms and the episode bookkeeping. The single environment is a batch
of one; no physics is written here (it is all in :mod:`regen_suspension.physics`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..metrics.energy import energy_metrics_from_sums
from ..metrics.ride import ride_metrics_from_sums
from ..physics.presets import RSA_PRESETS, VEHICLES
from ..physics.road import IsoRoad, road_elevations
from ..physics.simulator import (
    E_HARVESTED,
    S_AW2,
    S_BUMP_HITS,
    S_DF2,
    S_REBOUND_HITS,
    S_S2,
    SENSOR_NAMES,
    VS,
    VU,
    ZS,
    ZU,
    QuarterCarSimulator,
)
from .spec import REWARD_TERMS, QuarterCarEnvConfig

RESET_OPTIONS = ("road_class", "speed", "road_seed", "preference")
_SENSOR = {name: SENSOR_NAMES.index(name) for name in SENSOR_NAMES}


class QuarterCarTask:
    """``n_envs`` independent episodes advanced together by one batched simulator."""

    def __init__(self, config: QuarterCarEnvConfig, n_envs: int) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1; got {n_envs}")
        self.config = config
        self.n_envs = n_envs
        preset = RSA_PRESETS[config.rsa_preset]()
        self.vehicle = VEHICLES[config.vehicle]
        self.sim = QuarterCarSimulator(
            preset.absorber, vehicle=self.vehicle, installation=preset.installation,
            config=config.simulation,
        )  # fmt: skip
        self.dt = config.simulation.control_interval_s
        self._setup_action_map(preset)
        self.channels = config.observation.channels
        self.observation_size = len(self.channels) + int(config.reward.preference)
        self._noise = np.array([config.observation.noise_std.get(c, 0.0) for c in self.channels])
        self._streams: list[tuple[np.random.Generator, ...] | None] = [None] * n_envs
        self.prev_action = np.zeros(n_envs)
        self.preference = np.zeros(n_envs)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self.road_class = ["C"] * n_envs
        self._started = False
        self._snapshot = np.zeros((n_envs, 5))

    # -- action map ----------------------------------------------------------------------------
    def _setup_action_map(self, preset) -> None:
        absorber, inst = preset.absorber, preset.installation
        gen = absorber.generator
        g0 = float(absorber.mechanism.transmission(inst.static_stroke_m)[0])
        ratio = inst.motion_ratio * absorber.gear_ratio * g0 * gen.emf_constant_v_s_per_rad
        self._gain = ratio * ratio  # K: c = K / (R_a + R_L) at the wheel, N s/m * ohm
        self._r_a = gen.armature_resistance_ohm
        self.short_circuit_damping = self._gain / self._r_a
        act = self.config.action
        self.damping_range = (
            act.min_damping_n_s_per_m,
            act.max_damping_n_s_per_m or self.short_circuit_damping,
        )
        if not self.damping_range[0] < self.damping_range[1] <= self.short_circuit_damping:
            raise ValueError(
                f"action damping range {self.damping_range} N s/m must rise within the "
                f"achievable 0..{self.short_circuit_damping:.1f} N s/m"
            )

    def load_resistance(self, action: np.ndarray) -> np.ndarray:
        """Load (ohm) for actions in [-1, 1]: linear in the damping ``K / (R_a + R_L)``."""
        lo, hi = self.damping_range
        damping = lo + 0.5 * (action + 1.0) * (hi - lo)
        with np.errstate(divide="ignore"):
            resistance = np.where(damping > 0, self._gain / damping - self._r_a, np.inf)
        return np.maximum(resistance, 0.0)

    # -- episodes ------------------------------------------------------------------------------
    def reset(
        self,
        envs: Sequence[int],
        seeds: Sequence[int | None],
        options: Sequence[Mapping[str, Any] | None],
    ) -> None:
        """Start new episodes in ``envs``; a seed re-seeds that env's three streams (road,
        episode draws, sensor noise), ``None`` continues them."""
        cfg = self.config
        roads, speeds = [], []
        for env, seed, opts in zip(envs, seeds, options, strict=True):
            opts = dict(opts or {})
            unknown = set(opts) - set(RESET_OPTIONS)
            if unknown:
                raise ValueError(
                    f"unknown reset options {sorted(unknown)}; valid: {', '.join(RESET_OPTIONS)}"
                )
            if seed is not None or self._streams[env] is None:
                children = np.random.SeedSequence(seed).spawn(3)
                self._streams[env] = tuple(np.random.default_rng(c) for c in children)
            road_rng, draw_rng, _ = self._streams[env]
            road_class = opts.get("road_class")
            if road_class is None:
                road_class = cfg.road_classes[int(draw_rng.integers(len(cfg.road_classes)))]
            speed = opts.get("speed")
            if speed is None:
                speed = float(draw_rng.uniform(*cfg.speed_range_m_s))
            elif not (isinstance(speed, int | float) and np.isfinite(speed) and speed > 0):
                raise ValueError(f"reset option speed must be a positive number (m/s); got {speed}")
            if "preference" in opts:
                if not cfg.reward.preference:
                    raise ValueError("reset option preference needs reward.preference: true")
                beta = opts["preference"]
                if not (isinstance(beta, int | float) and 0 <= beta <= 1):
                    raise ValueError(f"reset option preference must lie in [0, 1]; got {beta}")
            else:
                beta = float(draw_rng.uniform()) if cfg.reward.preference else 0.0
            if opts.get("road_seed") is not None:
                road_rng = np.random.default_rng(opts["road_seed"])
            try:
                road = IsoRoad(road_class=road_class)
            except ValueError as error:
                raise ValueError(f"reset option road_class: {error}") from None
            preview = max(cfg.observation.preview_distances_m, default=0.0)
            length = speed * (cfg.episode_duration_s + 2 * self.dt) + preview + 1.0
            roads.append(road.profile(length, road_rng))
            speeds.append(speed)
            self.preference[env] = beta
            self.road_class[env] = road_class
            self.prev_action[env] = 0.0
            self.steps[env] = 0
            self._snapshot[env] = 0.0
        if not self._started:
            if sorted(envs) != list(range(self.n_envs)):
                raise RuntimeError("the first reset must cover every env")
            order = np.argsort(envs)
            self.sim.reset([roads[k] for k in order], np.asarray(speeds)[order])
            self._started = True
        else:
            self.sim.reset_cars(list(envs), roads, speeds)

    # -- observations --------------------------------------------------------------------------
    def observe(self) -> np.ndarray:
        """Observations of all envs (float32, channels :attr:`channels`, then β if used)."""
        sim, sensors = self.sim, self.sim.sensors
        if self.config.observation.mode == "sensors":
            columns = [
                sensors[:, _SENSOR["body_accel_m_s2"]],
                sensors[:, _SENSOR["wheel_accel_m_s2"]],
                sensors[:, _SENSOR["deflection_m"]],
                sensors[:, _SENSOR["rotor_speed_rad_s"]],
                sensors[:, _SENSOR["current_a"]],
            ]
        else:
            y = sim.y
            columns = [
                y[:, ZS] - y[:, ZU],
                y[:, ZU] - sensors[:, _SENSOR["road_m"]],
                y[:, VS],
                y[:, VU],
                sensors[:, _SENSOR["current_a"]],
            ]
        columns += [sim.speed, self.prev_action]
        if self.config.observation.preview_distances_m:
            here = sim.distance0 + sim.speed * sim.car_time
            road_now = sensors[:, _SENSOR["road_m"]]
            for ahead in self.config.observation.preview_distances_m:
                columns.append(road_elevations(sim.road, sim.spacing, here + ahead) - road_now)
        obs = np.stack(columns, axis=1)
        if self._noise.any():
            for env in range(self.n_envs):
                obs[env] += self._streams[env][2].normal(0.0, 1.0, obs.shape[1]) * self._noise
        if self.config.reward.preference:
            obs = np.concatenate([obs, self.preference[:, None]], axis=1)
        return obs.astype(np.float32)

    # -- stepping ------------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """Apply actions (n_envs, 1) for one control interval; returns rewards, the reward
        terms, termination and truncation flags, clipping flags and the applied load."""
        a = np.asarray(actions, dtype=np.float64).reshape(self.n_envs)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite; got {a.tolist()}")
        clipped = (a < -1.0) | (a > 1.0)
        a = np.clip(a, -1.0, 1.0)
        rate = self.config.action.rate_limit_per_s
        if rate is not None:
            step = rate * self.dt
            a = self.prev_action + np.clip(a - self.prev_action, -step, step)
        load = self.load_resistance(a)
        self.sim.step(load)
        self.prev_action = a
        self.steps += 1
        stats, y = self.sim.stats, self.sim.y
        now = np.stack(
            [stats[:, S_AW2], y[:, E_HARVESTED], stats[:, S_S2],
             stats[:, S_BUMP_HITS] + stats[:, S_REBOUND_HITS], stats[:, S_DF2]],
            axis=1,
        )  # fmt: skip
        delta = now - self._snapshot
        self._snapshot = now
        static = self.sim.static_tire_load_n
        scale = self.config.reward.travel_scale_m
        terms = {
            "comfort": -delta[:, 0] / self.dt,
            "energy": delta[:, 1] / self.dt,
            "travel": -delta[:, 2] / self.dt / scale**2,
            "end_stop": -delta[:, 3],
            "road_holding": -delta[:, 4] / self.dt / static**2,
        }
        weights = self.config.reward.weights
        reward = np.zeros(self.n_envs)
        for term in REWARD_TERMS:
            w = weights[term]
            if self.config.reward.preference and term == "comfort":
                w = 2.0 * (1.0 - self.preference) * w
            elif self.config.reward.preference and term == "energy":
                w = 2.0 * self.preference * w
            reward = reward + w * terms[term]
        terminated = np.zeros(self.n_envs, dtype=bool)
        if self.config.termination.on_end_stop_hit:
            terminated = delta[:, 3] > 0
        truncated = (self.steps >= self.config.episode_steps) & ~terminated
        return {"reward": reward, "terms": terms, "terminated": terminated,
                "truncated": truncated, "clipped": clipped, "load_resistance_ohm": load,
                "applied_action": a}  # fmt: skip

    def episode_metrics(self, env: int) -> dict[str, float]:
        """The benchmark metrics of env ``env``'s episode so far (offline definitions)."""
        sums = self.sim.sums()
        metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
        return {key: float(np.asarray(value)[env]) for key, value in metrics.items()}
