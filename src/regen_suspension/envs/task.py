"""The batched task behind every environment: N quarter cars with RSAs, the action map, the
observations, the reward terms and the episode bookkeeping. The single environment is a batch
of one; no physics is written here (it is all in :mod:`regen_suspension.simulation` and below)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields
from numbers import Real
from typing import Any

import numpy as np

from ..designs.load_map import LoadMap
from ..engine import IncompatibleStateError
from ..engine.layout import FAILURE_NONE, SENSOR_NAMES
from ..metrics.energy import energy_metrics_from_sums
from ..metrics.ride import ride_metrics_from_sums
from ..models.limits import check_speed
from ..models.quarter_car import QuarterCar
from ..models.road import IsoRoad
from ..numerics import portable_math as pm
from ..simulation.simulator import QuarterCarSimulator, RunSums
from ._kernels import (
    BAD_ACTION,
    F_CLIPPED,
    F_TERMINATED,
    F_TRUNCATED,
    K_DAMPING_HI,
    K_DAMPING_LO,
    K_DT,
    K_END_STOP_ENDS,
    K_EPISODE_STEPS,
    K_ESTIMATE_DECAY,
    K_ESTIMATE_GAIN,
    K_FULL_STATE,
    K_GAIN,
    K_LOG_SCALE,
    K_MAX_CHANGE,
    K_R_A,
    K_TRAVEL_SCALE,
    K_USE_ESTIMATE,
    K_USE_PREFERENCE,
    N_CONSTANTS,
    N_REPORT,
    N_SETUP,
    N_TERMS,
    REPORT_FLAGS,
    REPORT_LOAD,
    REPORT_REWARD,
    REPORT_TERMS,
    REPORT_TIME,
    TASK,
    after_interval,
    apply_actions,
    map_actions,
    observe_packed,
    step_one_env,
)
from .spec import REWARD_TERMS, QuarterCarEnvConfig

RESET_OPTIONS = ("road_class", "speed", "road_seed", "preference")
_BODY_ACCEL = SENSOR_NAMES.index("body_accel_m_s2")


#: the task's attributes that are views of its pack, and their names there
class QuarterCarTask:
    """``n_envs`` independent episodes advanced together by one batched simulator."""

    def __init__(self, config: QuarterCarEnvConfig, n_envs: int) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1; got {n_envs}")
        self.config = config
        self.n_envs = n_envs
        preset = config.rsa
        self.vehicle = config.corner
        #: each env's corner this episode (the spec's, or drawn: ``randomize``)
        self.vehicles = [self.vehicle] * n_envs
        self.sim = QuarterCarSimulator(
            preset.absorber, vehicle=self.vehicle, installation=preset.installation,
            config=config.simulation, battery=preset.battery,
        )  # fmt: skip
        self._view: QuarterCarSimulator.KernelView | None = None  # bound at every reset
        self.dt = config.simulation.control_interval_s
        self._setup_action_map(preset)
        self.channels = config.observation.channels
        self.observation_size = len(self.channels) + int(config.reward.preference)
        self._noise = np.array([config.observation.noise_std.get(c, 0.0) for c in self.channels])
        self._has_noise = bool(self._noise.any())
        self._full_state = config.observation.mode == "full_state"
        self._setup_estimator(config.observation.body_velocity_estimate_hz)
        self._streams: list[tuple[np.random.Generator, ...] | None] = [None] * n_envs
        self.road_class = ["C"] * n_envs
        self._started = False
        self._pack_step_state()
        self._obs = np.zeros((n_envs, self.observation_size), dtype=np.float32)
        self._obs_fresh = False  # _obs holds the observations of the present state
        self._fused = n_envs == 1

    def _pack_step_state(self) -> None:
        """The per-env state and constants of the fused step (:func:`._kernels.step_one_env`) in
        one pack, the attributes its views; episode ends and clipping in ``_flags``."""
        cfg, n = self.config, self.n_envs
        rate = cfg.action.rate_limit_per_s
        constants = np.zeros(N_CONSTANTS)
        constants[K_MAX_CHANGE] = np.inf if rate is None else rate * self.dt
        constants[K_DAMPING_LO], constants[K_DAMPING_HI] = self.damping_range
        constants[K_GAIN], constants[K_R_A] = self._gain, self._r_a
        constants[K_DT], constants[K_TRAVEL_SCALE] = self.dt, cfg.reward.travel_scale_m
        if self._use_estimate:
            constants[K_ESTIMATE_DECAY] = self._estimate_decay
            constants[K_ESTIMATE_GAIN] = self._estimate_gain
        setup = np.zeros(N_SETUP, dtype=np.int64)
        setup[K_LOG_SCALE], setup[K_USE_PREFERENCE] = self._log_scale, cfg.reward.preference
        setup[K_FULL_STATE], setup[K_USE_ESTIMATE] = self._full_state, self._use_estimate
        setup[K_EPISODE_STEPS] = cfg.episode_steps
        setup[K_END_STOP_ENDS] = cfg.termination.on_end_stop_hit
        arrays = dict(
            prev_action=np.zeros(n), applied=np.zeros(n), load=np.zeros(n),
            # the simulator's running sums at the last step: ∫a_w², harvested, ∫s², hits, ∫ΔF²
            snapshot=np.zeros((n, 5)), terms=np.zeros((n, N_TERMS)), reward=np.zeros(n),
            hits=np.zeros(n), preference=np.zeros(n), estimate=np.zeros(n),
            weights=np.array([cfg.reward.weights[t] for t in REWARD_TERMS]),
            preview=np.array(cfg.observation.preview_distances_m, dtype=np.float64),
            constants=constants, report=np.zeros(N_REPORT), steps=np.zeros(n, dtype=np.int64),
            setup=setup,
        )  # fmt: skip
        self._pack = TASK.pack(arrays)
        self._flags = np.zeros((3, n), dtype=np.uint8)
        self._raw = np.zeros(1)  # a single env's action
        self._take_views()

    def _take_views(self) -> None:
        """The attributes that are views of the pack, of the flags and of the simulator's."""
        for attribute, name in TASK.attributes.items():
            setattr(self, attribute, self._pack.views[name])
        flags = self._flags.view(np.bool_)
        self._terminated, self._truncated = flags[F_TERMINATED], flags[F_TRUNCATED]
        self._clipped = flags[F_CLIPPED]
        if self._started:  # bound at every reset
            self._bind_step_arguments()

    def _bind_step_arguments(self) -> None:
        """The simulator's arrays and the compiled step's arguments, at every reset (a reset
        may replace the arrays: a longer road)."""
        self._view = self.sim.kernel_view()
        self._sim_args = (*self.sim.packed(), self._view.road_m)
        self._step_args = (*self._sim_args, self._pack.float_buffer, self._pack.int_buffer,
                           self._flags, self._raw, self._obs)  # fmt: skip

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()  # the views travel in the packs (engine.packing.Pack)
        for attribute in (*TASK.attributes, "_terminated", "_truncated", "_clipped",
                          "_view", "_sim_args", "_step_args"):  # fmt: skip
            state.pop(attribute, None)
        return state

    def __setstate__(self, state: dict) -> None:
        if "_pack" not in state:
            raise IncompatibleStateError(
                "a QuarterCarTask pickled by an earlier regen-suspension (before its per-env "
                "state was packed): restore it with that version, or start anew"
            )
        self.__dict__.update(state)
        self._take_views()

    def _setup_estimator(self, cutoff_hz: float | None) -> None:
        """The body-velocity estimate channel: the leaky integrator ``v' = a - ω_c v`` of the
        sensor laws (:class:`~regen_suspension.control.controllers.BodyVelocityEstimator`),
        updated exactly for the accelerometer's sample held over each interval, starting from
        rest at every reset. It integrates the accelerometer before the observation noise."""
        self._use_estimate = cutoff_hz is not None
        if self._use_estimate:
            w = 2 * np.pi * cutoff_hz
            self._estimate_decay = pm.exp(-w * self.dt)
            self._estimate_gain = (1.0 - self._estimate_decay) / w

    def _start_estimate(self, envs: Sequence[int]) -> None:
        """Start ``envs``' estimates from rest: one interval's update from zero (the fused
        step advances every env's: ``v <- decay v + gain a``)."""
        accel = self._view.sensors[:, _BODY_ACCEL]
        self.velocity_estimate_m_s[envs] = self._estimate_gain * accel[envs]

    # -- action map ----------------------------------------------------------------------------
    def _setup_action_map(self, preset) -> None:
        """The action's damping range, and the constants of the compiled map: the physics'
        load map (:class:`LoadMap`) at the static stroke, ``R_L = K / c - R_a``."""
        #: the damping each load sets at the wheel, at any stroke (designs.load_map)
        self.load_map = LoadMap.of(preset)
        self._gain = float(self.load_map.gain_n_s_ohm_per_m())
        self._r_a = self.load_map.armature_resistance_ohm
        self.short_circuit_damping = float(self.load_map.short_circuit_damping_n_s_per_m())
        act = self.config.action
        self.damping_range = (
            act.min_damping_n_s_per_m,
            act.max_damping_n_s_per_m or self.short_circuit_damping,
        )
        self._log_scale = act.scale == "log"
        if not self.damping_range[0] < self.damping_range[1] <= self.short_circuit_damping:
            raise ValueError(
                f"action damping range {self.damping_range} N s/m must rise within the "
                f"achievable 0..{self.short_circuit_damping:.1f} N s/m"
            )

    def load_resistance(self, action: np.ndarray) -> np.ndarray:
        """Load (ohm) for actions in [-1, 1]: linear (or logarithmic, ``action.scale``) in
        the damping ``K / (R_a + R_L)`` at the static stroke (``load_map``)."""
        action = np.ascontiguousarray(action, dtype=np.float64)
        applied, load = np.empty_like(action), np.empty_like(action)
        clipped = np.empty(action.shape, dtype=np.bool_)
        apply_actions(action, action.copy(), np.inf, *self.damping_range, self._log_scale,
                      self._gain, self._r_a, applied, load, clipped)  # fmt: skip
        return load

    # -- episodes ------------------------------------------------------------------------------
    def reset(
        self,
        envs: Sequence[int],
        seeds: Sequence[int | None],
        options: Sequence[Mapping[str, Any] | None],
    ) -> None:
        """Start new episodes in ``envs``; a seed re-seeds that env's three streams (road,
        episode draws, sensor noise), ``None`` continues them. Every env's options are checked
        before any env changes, so an invalid option leaves the batch as it was."""
        cfg = self.config
        checked = [self._check_options(opts) for opts in options]
        if len(checked) != len(envs) or len(seeds) != len(envs):
            raise ValueError(f"{len(envs)} envs, {len(seeds)} seeds, {len(checked)} options")
        roads, speeds, vehicles = [], [], []
        for env, seed, opts in zip(envs, seeds, checked, strict=True):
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
            beta = opts.get("preference")
            if beta is None:
                beta = float(draw_rng.uniform()) if cfg.reward.preference else 0.0
            vehicles.append(self._draw_vehicle(draw_rng))
            road_rng = opts.get("road_rng", road_rng)
            preview = max(cfg.observation.preview_distances_m, default=0.0)
            length = speed * (cfg.episode_duration_s + 2 * self.dt) + preview + 1.0
            roads.append(IsoRoad(road_class=road_class).profile(length, road_rng))
            speeds.append(speed)
            self.preference[env] = beta
            self.road_class[env] = road_class
            self.prev_action[env] = 0.0
            self.steps[env] = 0
            self._snapshot[env] = 0.0
        randomized = cfg.randomize.active
        if not self._started:
            if sorted(envs) != list(range(self.n_envs)):
                raise RuntimeError("the first reset must cover every env")
            order = np.argsort(envs)
            self.sim.reset([roads[k] for k in order], np.asarray(speeds)[order])
            self._started = True
            if randomized:  # the drawn corners, as a restart of every car
                self.sim.reset_cars(list(envs), roads, speeds, vehicles=vehicles)
        else:
            self.sim.reset_cars(list(envs), roads, speeds,
                                vehicles=vehicles if randomized else None)  # fmt: skip
        for env, vehicle in zip(envs, vehicles, strict=True):
            self.vehicles[env] = vehicle
        self._bind_step_arguments()
        self._obs_fresh = False
        if self._use_estimate:
            self._start_estimate(list(envs))

    def _draw_vehicle(self, draw_rng: np.random.Generator) -> QuarterCar:
        """This episode's corner: the spec's, with a payload and a tyre drawn if
        ``randomize`` asks (and only then, so other specs' draws are unchanged)."""
        rand = self.config.randomize
        if not rand.active:
            return self.vehicle
        update = {}
        if rand.payload_kg is not None:
            payload = float(draw_rng.uniform(*rand.payload_kg))
            update["sprung_mass_kg"] = self.vehicle.sprung_mass_kg + payload
        if rand.tire_stiffness_scale is not None:
            update["tire_stiffness_n_per_m"] = self.vehicle.tire_stiffness_n_per_m * float(
                draw_rng.uniform(*rand.tire_stiffness_scale)
            )
        return QuarterCar.model_validate({**self.vehicle.model_dump(), **update})

    def _check_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """Validated reset options (the road seed made a generator), or errors naming them."""
        opts = dict(options or {})
        unknown = set(opts) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; valid: {', '.join(RESET_OPTIONS)}"
            )
        if opts.get("road_class") is not None:
            try:
                IsoRoad(road_class=opts["road_class"])
            except ValueError as error:
                raise ValueError(f"reset option road_class: {error}") from None
        speed = opts.get("speed")
        if speed is not None:
            if not _real(speed):
                raise ValueError(f"reset option speed must be a number (m/s); got {speed!r}")
            check_speed(float(speed), "reset option speed")
            opts["speed"] = float(speed)
        if opts.get("preference") is not None:
            if not self.config.reward.preference:
                raise ValueError("reset option preference needs reward.preference: true")
            beta = opts["preference"]
            if not (_real(beta) and 0 <= beta <= 1):
                raise ValueError(f"reset option preference must lie in [0, 1]; got {beta}")
            opts["preference"] = float(beta)
        if opts.get("road_seed") is not None:
            try:
                opts["road_rng"] = np.random.default_rng(opts["road_seed"])
            except (TypeError, ValueError) as error:
                raise ValueError(f"reset option road_seed: {error}") from None
        return opts

    # -- observations --------------------------------------------------------------------------
    def observe(self, envs: Sequence[int] | None = None) -> np.ndarray:
        """Observations (float32, channels :attr:`channels`, then β if used) of every env, or
        of ``envs`` only: sensor noise is drawn for the envs observed, once per call. They are
        those of the state the last step or reset left (the step computes them): a write
        into the live arrays in between is not seen (change an episode through reset)."""
        self._observe_into()
        rows = range(self.n_envs) if envs is None else list(envs)
        obs = self._obs.copy() if envs is None else self._obs[rows]
        if self._has_noise:
            for row, env in enumerate(rows):
                obs[row, : self._noise.size] += self._sensor_noise(env)
        return obs

    def observe_row(self, env: int) -> np.ndarray:
        """:meth:`observe` of env ``env`` alone (its row)."""
        self._observe_into()
        obs = self._obs[env].copy()
        if self._has_noise:
            obs[: self._noise.size] += self._sensor_noise(env)
        return obs

    def _observe_into(self) -> None:
        """The observations of the present state into ``_obs``, unless the last step left
        them there (every step does; a reset does not)."""
        if not self._obs_fresh:
            observe_packed(*self._sim_args, self._pack.float_buffer, self._pack.int_buffer,
                           self._obs)  # fmt: skip
            self._obs_fresh = True

    def _sensor_noise(self, env: int) -> np.ndarray:
        return self._streams[env][2].normal(0.0, 1.0, self._noise.size) * self._noise

    # -- stepping ------------------------------------------------------------------------------
    def step(self, actions: np.ndarray, copy: bool = True) -> tuple:
        """Apply actions (n_envs values) for one control interval. Returns (reward, terms
        (n_envs, 5) in the order of REWARD_TERMS, terminated, truncated, clipped, load ohm);
        with ``copy=False`` they are work buffers overwritten by the next step. The step
        leaves the observations for :meth:`observe`. An env whose car failed in the step (see
        :meth:`failed`) is terminated."""
        self._advance(actions)
        flags = self._terminated, self._truncated
        if copy:
            return (self._reward.copy(), self._terms.copy(), flags[0].copy(), flags[1].copy(),
                    self._clipped.copy(), self._load.copy())  # fmt: skip
        return self._reward, self._terms, *flags, self._clipped, self._load

    def step_single(self, action) -> tuple:
        """:meth:`step` of a task of one env, in Python values: (reward, the terms (a list
        in the order of REWARD_TERMS), terminated, truncated, clipped, load (ohm), episode
        time (s)); read from one row that the step leaves (``_kernels.REPORT_*``)."""
        self._advance(action)
        v = self._report.tolist()
        flag = REPORT_FLAGS
        return (v[REPORT_REWARD], v[REPORT_TERMS : REPORT_TERMS + N_TERMS], v[flag] != 0,
                v[flag + 1] != 0, v[flag + 2] != 0, v[REPORT_LOAD], v[REPORT_TIME])  # fmt: skip

    def _advance(self, actions) -> None:
        """The step's work: one compiled call (``_kernels.step_one_env``) if fused, else three
        around the simulator's step; an error for a non-finite action or a car that would run
        off its road, with nothing advanced."""
        if self._fused:
            if type(actions) is np.ndarray and actions.size == 1 and actions.dtype.kind == "f":
                self._raw[0] = actions.item()  # (numpy's conversion costs more than the step)
            else:
                self._raw[:] = np.asarray(actions, dtype=np.float64).reshape(1)
            raw = self._raw
            code = step_one_env(*self._step_args)
        else:
            raw = np.asarray(actions, dtype=np.float64).reshape(self.n_envs)
            floats, ints = self._pack.float_buffer, self._pack.int_buffer
            code = BAD_ACTION if not map_actions(floats, ints, self._flags, raw) else 0
            if code == 0:
                code = self.sim.step_trusted(self._load)
                after_interval(*self._sim_args, floats, ints, self._flags, self._obs)
        self._obs_fresh = code >= 0
        if code < 0:
            if code == BAD_ACTION:
                raise ValueError(f"action must be finite; got {raw.tolist()}")
            self.sim.raise_off_road()

    @property
    def fused_step(self) -> bool:
        """Whether a step is one compiled call (:func:`._kernels.step_one_env`: a single env's
        default, as dispatch dominates there); else three around ``sim.step_trusted``
        (bit-identical; hooks on the simulator's step see it)."""
        return self._fused

    @fused_step.setter
    def fused_step(self, value: bool) -> None:
        if value and self.n_envs != 1:
            raise ValueError(f"the fused step is for a single env; this task has {self.n_envs}")
        self._fused = bool(value)

    def failed(self) -> np.ndarray:
        """Which envs' cars failed (frozen in their last valid state until their reset)."""
        return self._view.status != FAILURE_NONE

    def failure_reason(self, env: int) -> str | None:
        """Why env ``env``'s car failed, at its episode time (None if it runs), without the
        simulator's "car i: " prefix: where the message appears says which env it is."""
        reason = self.sim.failure_reason(env)
        return None if reason is None else reason.removeprefix(f"car {env}: ")

    @property
    def episode_time_s(self) -> np.ndarray:
        """Simulated time of each env's episode (s, the live array: copy to keep it); a
        failed car's clock stopped with it."""
        return self._view.car_time_s

    @property
    def speed_m_s(self) -> np.ndarray:
        """Each env's vehicle speed in its episode (m/s, the live array)."""
        return self._view.speed_m_s

    def episode_metrics(self, env: int) -> dict[str, float]:
        """The benchmark metrics of env ``env``'s episode so far (offline definitions); the
        means are NaN before its first step."""
        return {key: float(value[0]) for key, value in self.episode_metrics_of([env]).items()}

    def episode_metrics_of(self, envs: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        """The same for several envs: each metric an array over ``envs`` (indices or mask)."""
        sums = _rows(self.sim.sums(), envs)
        with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 before the first step
            metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
        return {key: np.asarray(value, dtype=np.float64) for key, value in metrics.items()}


def _real(value: Any) -> bool:
    """A real number (numpy scalars included), not a bool."""
    return isinstance(value, Real) and not isinstance(value, bool | np.bool_)


def _rows(sums: RunSums, envs) -> RunSums:
    """The running sums of some cars only (every field is per car, or a dict of per-car)."""
    picked = {}
    for field in fields(sums):
        value = getattr(sums, field.name)
        if isinstance(value, dict):
            picked[field.name] = {key: array[envs] for key, array in value.items()}
        else:
            picked[field.name] = value[envs]
    return RunSums(**picked)
