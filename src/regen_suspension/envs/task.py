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
from ..physics.road import IsoRoad
from ..physics.simulator import QuarterCarSimulator
from ._kernels import N_TERMS, apply_actions, interval_terms, observe_into
from .spec import REWARD_TERMS, QuarterCarEnvConfig

RESET_OPTIONS = ("road_class", "speed", "road_seed", "preference")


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
        self._has_noise = bool(self._noise.any())
        self._full_state = config.observation.mode == "full_state"
        self._streams: list[tuple[np.random.Generator, ...] | None] = [None] * n_envs
        self.prev_action = np.zeros(n_envs)
        self.preference = np.zeros(n_envs)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self.road_class = ["C"] * n_envs
        self._started = False
        # the simulator's running sums at the last step: ∫a_w², harvested, ∫s², hits, ∫ΔF²
        self._snapshot = np.zeros((n_envs, 5))
        # work arrays of the compiled per-step bookkeeping
        rate = config.action.rate_limit_per_s
        self._max_change = np.inf if rate is None else rate * self.dt
        self._weights = np.array([config.reward.weights[t] for t in REWARD_TERMS])
        self._preview = np.array(config.observation.preview_distances_m, dtype=np.float64)
        self._obs = np.zeros((n_envs, self.observation_size), dtype=np.float32)
        self._applied, self._load = np.zeros(n_envs), np.zeros(n_envs)
        self._clipped = np.zeros(n_envs, dtype=np.bool_)
        self._terms, self._reward = np.zeros((n_envs, N_TERMS)), np.zeros(n_envs)
        self._hits = np.zeros(n_envs)
        self._no_flags = np.zeros(n_envs, dtype=bool)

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
        if gen.inductance_h > 0 and self.damping_range[0] == 0.0:
            raise ValueError(
                "the RSA generator has armature inductance, so open circuit is undefined: set "
                "action.min_damping_n_s_per_m > 0"
            )
        if not self.damping_range[0] < self.damping_range[1] <= self.short_circuit_damping:
            raise ValueError(
                f"action damping range {self.damping_range} N s/m must rise within the "
                f"achievable 0..{self.short_circuit_damping:.1f} N s/m"
            )

    def load_resistance(self, action: np.ndarray) -> np.ndarray:
        """Load (ohm) for actions in [-1, 1]: linear in the damping ``K / (R_a + R_L)``."""
        action = np.ascontiguousarray(action, dtype=np.float64)
        applied, load = np.empty_like(action), np.empty_like(action)
        clipped = np.empty(action.shape, dtype=np.bool_)
        apply_actions(action, action.copy(), np.inf, *self.damping_range, self._gain, self._r_a,
                      applied, load, clipped)  # fmt: skip
        return load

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
        sim, cfg = self.sim, self.config
        observe_into(
            self._full_state, sim.sensors, sim.y, sim.speed, self.prev_action, sim.road,
            sim.spacing, sim.distance0, sim.car_time, self._preview, self.preference,
            cfg.reward.preference, self._obs,
        )  # fmt: skip
        obs = self._obs.copy()
        if self._has_noise:
            for env in range(self.n_envs):
                noise = self._streams[env][2].normal(0.0, 1.0, self._noise.size) * self._noise
                obs[env, : self._noise.size] += noise
        return obs

    # -- stepping ------------------------------------------------------------------------------
    def step(self, actions: np.ndarray, copy: bool = True) -> tuple:
        """Apply actions (n_envs values) for one control interval. Returns (reward, terms
        (n_envs, 5) in the order of REWARD_TERMS, terminated, truncated, clipped, load ohm);
        with ``copy=False`` the float arrays are work buffers overwritten by the next step."""
        raw = np.asarray(actions, dtype=np.float64).reshape(self.n_envs)
        applied, load, clipped = self._applied, self._load, self._clipped
        if not apply_actions(raw, self.prev_action, self._max_change, *self.damping_range,
                             self._gain, self._r_a, applied, load, clipped):  # fmt: skip
            raise ValueError(f"action must be finite; got {raw.tolist()}")
        self.sim.step_trusted(load)
        self.prev_action[:] = applied
        self.steps += 1
        cfg = self.config
        interval_terms(
            self.sim.stats, self.sim.y, self._snapshot, self.dt, cfg.reward.travel_scale_m,
            self.sim.static_tire_load_n, self._weights, self.preference, cfg.reward.preference,
            self._terms, self._reward, self._hits,
        )  # fmt: skip
        truncated = self.steps >= cfg.episode_steps
        if cfg.termination.on_end_stop_hit:
            terminated = self._hits > 0
            truncated &= ~terminated
        else:
            terminated = self._no_flags.copy()
        if copy:
            return (self._reward.copy(), self._terms.copy(), terminated, truncated,
                    clipped.copy(), load.copy())  # fmt: skip
        return self._reward, self._terms, terminated, truncated, clipped, load

    def episode_metrics(self, env: int) -> dict[str, float]:
        """The benchmark metrics of env ``env``'s episode so far (offline definitions)."""
        sums = self.sim.sums()
        metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
        return {key: float(np.asarray(value)[env]) for key, value in metrics.items()}
