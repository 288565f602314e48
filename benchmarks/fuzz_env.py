"""Fuzz the native vector env: random valid configs, random/bang-bang/extreme/sine actions.

    python benchmarks/fuzz_env.py --steps 10000000 --seed 0 \\
        --out benchmarks/results/fuzz/summary.json          # resumable: rerun to continue
    python benchmarks/fuzz_env.py --seed 0 --replay 17         # one case again, its findings

The campaign is a sequence of *cases*. Case k of seed s is fully determined by (s, k): a random
valid ``QuarterCarRSA-v0`` config (presets, observation modes, noise, previews, reward weights
and preference, action damping range and rate limit, termination, episode length, integrator
and physics step, ISO classes A-H, speeds 1-50 m/s), the number of columns (32-256), the
autoreset mode, the env seed, one action policy per column (uniform, out-of-range uniform,
bang-bang with a random period, constant -1 = open circuit or +1 = short circuit, a slow sine
sweep) and the number of steps. Every step is checked: no exception, finite observations,
rewards and infos (``load_resistance_ohm`` may be +inf, the documented open circuit, never NaN
or negative); at every episode end every metric is finite and ``energy_balance_error <= tol``.
A violation is a *finding* (with the case, column, step and config); the case stops at an
exception or a non-finite value and the campaign goes on with the next case.

The campaign works in chunks of cases and writes a checkpoint after each (the whole state, as
JSON); a killed run continues from the last checkpoint. The summary records the config
distribution, the counts, the worst ledger and end-stop solid penetration per road class and
speed band with the case that reproduces them, failures (cars terminated with ``failure``),
clipped actions, throughput, the package version and the git commit. Single process: set
``NUMBA_NUM_THREADS=1`` to keep it on one core.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from pydantic import ValidationError

from regen_suspension.common.provenance import dumps, provenance, write_atomic
from regen_suspension.envs import spec
from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv
from regen_suspension.models import limits
from regen_suspension.models.road import ISO_CLASSES

FORMAT = 3
FUZZER_SHA256 = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()  # of this script
LEDGER_TOLERANCE = 1e-4
SPEED_RANGE_M_S = (1.0, 50.0)
SPEED_BANDS_M_S = (1.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0)
POLICIES = ("uniform", "overdrive", "bang_bang", "open_circuit", "short_circuit", "sine_sweep")
COLUMN_COUNTS = (32, 64, 128, 256)
#: issue 7's bound on the travel into an end stop's solid contact (reported, not a finding)
PENETRATION_LIMIT_M = 0.005
TOP = 10  # worst cases kept per list
FINDINGS_KEPT = 5  # findings of each kind a case keeps (ledger: its worst)
STEP_BANDS = ((1e-4, "<= 1e-4 s"), (1e-3, "1e-4..1e-3 s"), (math.inf, "> 1e-3 s"))
EPISODE_BANDS_S = (0.1, 1.0, 10.0, math.inf)
FINDINGS_LISTED = 100  # findings of each kind the campaign lists (ledger: its worst)

#: cost bounds of one case: env steps, and physics sub-steps summed over columns
CASE_BUDGET = {"env_steps": 40_000, "physics_steps": 6e5}
LONG_CASE_BUDGET = {"env_steps": 150_000, "physics_steps": 1.5e6}
#: road length summed over a case's columns (m): 2000 km is ~460 MB of stored road
MAX_ROAD_KM = 2000.0


# -- random valid configs -------------------------------------------------------------------
def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def edge_or(rng: np.random.Generator, low: float, high: float, p_edge: float, log: bool) -> float:
    """``low`` or ``high`` with probability ``p_edge``, else a uniform (or log-uniform) draw."""
    if rng.uniform() < p_edge:
        return float(low if rng.uniform() < 0.5 else high)
    return log_uniform(rng, low, high) if log else float(rng.uniform(low, high))


def draw_simulation(rng: np.random.Generator) -> dict[str, Any]:
    """Integrator, physics step (s) and control interval (a whole number of steps)."""
    # only RK4 is offered; Euler and Heun are drawn rarely, to keep probing their refusal
    integrator = str(rng.choice(["rk4", "heun", "euler"], p=[0.94, 0.03, 0.03]))
    u = rng.uniform()
    if u < 0.85:
        # steps above ~1.2 ms are refused by the simulator's stiffness guard (the solid end
        # stops): drawn rarely, to keep probing the refusal
        steps = (1e-3, 5e-4, 2.5e-3, 2e-3, 2.5e-4, 1e-4)
        step = float(rng.choice(steps, p=[0.45, 0.2, 0.03, 0.02, 0.15, 0.15]))
    elif u < 0.9:
        step = 1e-5
    else:
        step = float(f"{log_uniform(rng, 1e-5, 2.5e-3):.3g}")
    most = 10 if step < 1e-4 else min(400, int(1.0 / step + 1e-9))
    choices = [k for k in (1, 2, 4, 5, 10, 20, 50, 100, 400) if k <= most]
    weights = np.array([1, 1, 1, 1, 4, 2, 1, 0.5, 0.25][: len(choices)])
    substeps = int(rng.choice(choices, p=weights / weights.sum()))
    return {
        "physics_step_s": step,
        "control_interval_s": step * substeps,
        "integrator": integrator,
    }


def draw_observation(rng: np.random.Generator) -> dict[str, Any]:
    mode = "sensors" if rng.uniform() < 0.5 else "full_state"
    previews: list[float] = []
    if rng.uniform() < 0.5:
        count = spec.MAX_PREVIEWS if rng.uniform() < 0.05 else int(rng.integers(1, 9))
        grid = np.round(np.linspace(0.01, spec.MAX_PREVIEW_DISTANCE_M, 5000), 2)
        previews = sorted(float(d) for d in rng.choice(grid, count, replace=False))
        if rng.uniform() < 0.3:
            previews[-1] = spec.MAX_PREVIEW_DISTANCE_M
    channels = QuarterCarEnvConfig(
        observation={"mode": mode, "preview_distances_m": previews}
    ).observation.channels
    noise: dict[str, float] = {}
    if rng.uniform() < 0.5:
        for name in rng.choice(channels, min(len(channels), int(rng.integers(1, 5))), False):
            top = spec.NOISE_STD_MAX["road_preview" if name.startswith("road_") else name]
            noise[str(name)] = (
                0.0 if rng.uniform() < 0.1 else edge_or(rng, top * 1e-6, top, 0.2, True)
            )
    return {"mode": mode, "preview_distances_m": previews, "noise_std": noise}


def draw_reward(rng: np.random.Generator) -> dict[str, Any]:
    reward: dict[str, Any] = {"preference": bool(rng.uniform() < 0.3)}
    if rng.uniform() < 0.7:
        weights = {}
        for term in spec.REWARD_TERMS:
            u, top = rng.uniform(), spec.MAX_REWARD_WEIGHT
            if u < 0.2:
                weights[term] = 0.0
            elif u < 0.3:
                weights[term] = float(top * rng.choice([-1.0, 1.0]))
            else:
                weights[term] = float(rng.choice([-1.0, 1.0]) * log_uniform(rng, 1e-6, top))
        reward["weights"] = weights
    if rng.uniform() < 0.4:
        reward["travel_scale_m"] = edge_or(rng, *spec.TRAVEL_SCALE_RANGE_M, 0.5, True)
    return reward


def draw_action(rng: np.random.Generator, short_circuit_n_s_per_m: float) -> dict[str, Any]:
    action: dict[str, Any] = {}
    low = 0.0 if rng.uniform() < 0.5 else float(rng.uniform(0.0, short_circuit_n_s_per_m / 2))
    action["min_damping_n_s_per_m"] = low
    u = rng.uniform()
    if u < 0.4:
        action["max_damping_n_s_per_m"] = float(rng.uniform(low + 1.0, short_circuit_n_s_per_m))
    elif u < 0.5:
        action["max_damping_n_s_per_m"] = short_circuit_n_s_per_m
    if rng.uniform() < 0.4:
        action["rate_limit_per_s"] = edge_or(rng, *spec.RATE_LIMIT_RANGE_PER_S, 0.2, True)
    return action


def draw_speeds(rng: np.random.Generator) -> list[float]:
    low_end, high_end = SPEED_RANGE_M_S
    low = edge_or(rng, low_end, high_end, 0.1, False)
    high = low if rng.uniform() < 0.4 else float(rng.uniform(low, high_end))
    return [low, high]


#: the RSA presets drawn, each on its corner, and how often (the v1 design since issue 8)
PRESET_VEHICLES = {"vehicle": "passenger", "vehicle_v1": "passenger_v1", "prototype": "passenger"}
PRESET_WEIGHTS = (0.45, 0.35, 0.2)


def draw_config(
    rng: np.random.Generator, short_circuit: dict[str, float]
) -> tuple[dict[str, Any], str]:
    """A random valid config (JSON-able) and the case's length class (short/medium/long)."""
    preset = str(rng.choice(list(PRESET_VEHICLES), p=PRESET_WEIGHTS))
    simulation = draw_simulation(rng)
    interval = simulation["control_interval_s"]
    length = str(rng.choice(["short", "medium", "long"], p=[0.45, 0.4, 0.15]))
    low, high = {"short": (1, 100), "medium": (100, 1000), "long": (1000, 6000)}[length]
    steps = round(log_uniform(rng, low, high))
    # episodes of 1 s to 10 min (limits.MIN/MAX_EPISODE_DURATION_S); a shorter one is drawn
    # rarely, to keep probing its refusal
    shortest = (
        1 if rng.uniform() < 0.03 else math.ceil(limits.MIN_EPISODE_DURATION_S / interval - 1e-9)
    )
    steps = max(shortest, min(steps, int(limits.MAX_EPISODE_DURATION_S / interval + 1e-9)))
    # the road's lead-in: the default (0.1 s), none (a start at rest on the rough road), or up
    # to half the episode (a longer one is refused)
    u = rng.uniform()
    if u < 0.25:
        simulation["lead_in_s"] = 0.0
    elif u < 0.5:
        simulation["lead_in_s"] = float(f"{rng.uniform(0.0, 0.5 * steps * interval):.3g}")
    classes = sorted(set(rng.choice(list(ISO_CLASSES), int(rng.integers(1, 4)))))
    config = {
        "rsa_preset": preset,
        "vehicle": PRESET_VEHICLES[preset],
        "road_classes": [str(c) for c in classes],
        "speed_range_m_s": draw_speeds(rng),
        "episode_duration_s": steps * interval,
        "simulation": simulation,
        "action": draw_action(rng, short_circuit[preset]),
        "observation": draw_observation(rng),
        "reward": draw_reward(rng),
        "termination": {"on_end_stop_hit": bool(rng.uniform() < 0.25)},
    }
    return config, length


def short_circuit_dampings() -> dict[str, float]:
    """Each RSA preset's short-circuit damping at the wheel (N s/m), the top of the action
    map's range (read from a built env, so that the fuzzer never draws past it)."""
    return {
        preset: QuarterCarRSAVectorEnv(
            1, {"rsa_preset": preset, "vehicle": vehicle}
        ).task.short_circuit_damping
        for preset, vehicle in PRESET_VEHICLES.items()
    }


# -- the case plan --------------------------------------------------------------------------
def plan_case(
    rng: np.random.Generator, config: QuarterCarEnvConfig, length: str
) -> tuple[int, int]:
    """(columns, vector steps) of a case: episodes end 1-3 times per column within the
    case's budget (a short episode many times), plus part of one more."""
    budget = LONG_CASE_BUDGET if length == "long" else CASE_BUDGET
    episode = config.episode_steps
    substeps = config.simulation.substeps
    ends = int(rng.integers(1, 4))
    if episode < 100:
        ends = max(ends, int(rng.integers(50, 400)) // (episode + 1))
    steps = ends * (episode + 1) + int(rng.integers(0, episode + 1))
    columns = int(rng.choice(COLUMN_COUNTS))
    road_km = config.speed_range_m_s[1] * (config.episode_duration_s + 1.0) / 1000.0
    while columns > 16 and (
        columns * steps > budget["env_steps"]
        or columns * steps * substeps > budget["physics_steps"]
        or columns * road_km > MAX_ROAD_KM
    ):
        columns //= 2
    most = max(
        episode + 1, int(min(budget["env_steps"], budget["physics_steps"] / substeps) / columns)
    )
    return columns, min(steps, most)


class Policies:
    """One action policy per column, evaluated for all columns at once."""

    def __init__(self, rng: np.random.Generator, columns: int, interval_s: float, steps: int):
        self.rng = rng
        self.kind = rng.choice(len(POLICIES), columns, p=[0.25, 0.1, 0.3, 0.1, 0.1, 0.15])
        self.period = np.exp(rng.uniform(0.0, math.log(500.0), columns)).astype(np.int64)
        self.offset = rng.integers(0, 1000, columns)
        self.sign = rng.choice([-1.0, 1.0], columns)
        f0 = np.exp(rng.uniform(math.log(0.02), math.log(5.0), columns))
        f1 = np.exp(rng.uniform(math.log(0.02), math.log(5.0), columns))
        self.f0, self.df = f0, (f1 - f0) / max(steps * interval_s, interval_s)
        self.amplitude = rng.uniform(0.5, 1.0, columns)
        self.phase = rng.uniform(0.0, 2 * np.pi, columns)
        self.interval = interval_s
        self.columns = columns

    def names(self) -> list[str]:
        return [POLICIES[k] for k in self.kind]

    def actions(self, step: int) -> np.ndarray:
        k = self.kind
        t = step * self.interval
        uniform = self.rng.uniform(-1.0, 1.0, self.columns)
        bang = np.where(((step + self.offset) // self.period) % 2 == 0, self.sign, -self.sign)
        sweep = self.amplitude * np.sin(
            self.phase + 2 * np.pi * (self.f0 * t + self.df * t * t / 2)
        )
        a = np.select(
            [k == 0, k == 1, k == 2, k == 3, k == 4],
            [uniform, 3.0 * uniform, bang, -1.0, 1.0],
            sweep,
        )
        return a.astype(np.float32).reshape(self.columns, 1)


# -- checks ---------------------------------------------------------------------------------
def bad_info_columns(infos: dict[str, Any], prefix: str = "") -> list[tuple[str, list[int]]]:
    """(key, columns) of every info entry that is not finite (NaN, or inf where inf is not a
    documented value: ``load_resistance_ohm`` is +inf at open circuit)."""
    bad: list[tuple[str, list[int]]] = []
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        name = prefix + key
        if isinstance(value, dict):
            bad += bad_info_columns(value, name + ".")
            continue
        array = np.asarray(value)
        if array.dtype == object:  # final_obs (arrays), road_class and failure (strings)
            cols = [
                i
                for i, item in enumerate(array)
                if isinstance(item, np.ndarray) and not np.isfinite(item).all()
            ]
        elif key == "load_resistance_ohm":
            cols = np.flatnonzero(np.isnan(array) | (array < 0)).tolist()
        else:
            ok = np.isfinite(array)
            cols = [] if ok.all() else np.flatnonzero(~ok.reshape(len(ok), -1).all(1)).tolist()
        if cols:
            bad.append((name, cols))
    return bad


def speed_band(speed_m_s: float) -> str:
    edges = SPEED_BANDS_M_S
    k = min(max(int(np.searchsorted(edges, speed_m_s, side="right")) - 1, 0), len(edges) - 2)
    return f"{edges[k]:g}-{edges[k + 1]:g}"


# -- one case -------------------------------------------------------------------------------
class CaseRun:
    """Runs case ``case`` of ``seed`` and collects what the campaign merges."""

    def __init__(self, seed: int, case: int, short_circuit: dict[str, float], tol: float):
        self.seed, self.case, self.tol = seed, case, tol
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, case]))
        self.config_dict, self.length = draw_config(self.rng, short_circuit)
        self.result: dict[str, Any] = {
            "case": case,
            "env_steps": 0,
            "vector_steps": 0,
            "episodes": [],  # (class, band, ledger, penetration, column, episode, step, policy)
            "partial": [],
            "findings": [],
            "finding_counts": {},
            "failures": [],
            "clipped": {},
            "open_circuit_steps": 0,
            "substeps_added": 0.0,
            "refused": None,
            "stepping_s": 0.0,
            "setup_s": 0.0,
        }

    # the identification of an event in this case
    def where(self, column: int | None, step: int | None, **extra) -> dict[str, Any]:
        out = {"seed": self.seed, "case": self.case, "column": column, "vector_step": step}
        out.update(extra)
        return out

    def finding(self, kind: str, message: str, column=None, step=None, **extra) -> None:
        """Record a violation; a case keeps its first few of each kind (ledger: its worst)."""
        counts = self.result["finding_counts"]
        counts[kind] = counts.get(kind, 0) + 1
        record = {"kind": kind, "message": message, **self.where(column, step, **extra)}
        kept = [f for f in self.result["findings"] if f["kind"] == kind]
        if len(kept) < FINDINGS_KEPT:
            self.result["findings"].append(record)
        elif kind == "ledger":
            least = min(kept, key=lambda f: f["value"])
            if record["value"] > least["value"]:
                self.result["findings"].remove(least)
                self.result["findings"].append(record)

    def run(
        self,
        max_env_steps: int | None = None,
        max_vector_steps: int | None = None,
        autoreset: str | None = None,
    ) -> dict[str, Any]:
        """Run the case (``max_env_steps``: at most as many vector steps as reach it, for the
        campaign's last case; ``max_vector_steps``: a replay of a shortened case;
        ``autoreset``: this mode instead of the drawn one)."""
        start = time.perf_counter()
        try:
            config = QuarterCarEnvConfig.model_validate(self.config_dict)
        except ValidationError as error:  # the fuzzer drew an invalid config: its own bug
            self.result["refused"] = "spec: " + _reason(str(error).splitlines()[2])
            return self.result
        columns, steps = plan_case(self.rng, config, self.length)
        if max_env_steps is not None:
            steps = min(steps, -(-max_env_steps // columns))
        if max_vector_steps is not None:
            steps = min(steps, max_vector_steps)
        mode = AutoresetMode.NEXT_STEP if self.rng.uniform() < 0.8 else AutoresetMode.SAME_STEP
        mode = mode if autoreset is None else AutoresetMode(autoreset)
        env_seed = int(self.rng.integers(0, 2**31 - 1))
        policies = Policies(self.rng, columns, config.simulation.control_interval_s, steps)
        self.result.update(
            columns=columns,
            planned_vector_steps=steps,
            autoreset=mode.value,
            env_seed=env_seed,
            length=self.length,
            policies=dict(zip(*np.unique(policies.names(), return_counts=True), strict=True)),
        )
        self.result["policies"] = {k: int(v) for k, v in self.result["policies"].items()}
        try:
            venv = QuarterCarRSAVectorEnv(columns, config, autoreset_mode=mode)
        except ValueError as error:  # refused by the simulator's stability guard
            self.result["refused"] = "simulator: " + _reason(str(error))
            return self.result
        except Exception as error:
            self.finding("exception", _exception(error), step=-1)
            return self.result
        try:
            obs, infos = venv.reset(seed=env_seed)
        except Exception as error:
            self.finding("exception", _exception(error), step=-1)
            return self.result
        if not np.isfinite(obs).all():
            self.finding("non-finite", "reset observation", step=-1)
            return self.result
        self.result["setup_s"] = time.perf_counter() - start
        start = time.perf_counter()
        try:
            self._steps(venv, policies, steps, infos)
        finally:
            self.result["stepping_s"] = time.perf_counter() - start
        return self.result

    def _steps(self, venv: QuarterCarRSAVectorEnv, policies: Policies, steps: int, infos):
        n = venv.num_envs
        names = np.array(policies.names())
        episode_of = np.zeros(n, dtype=np.int64)
        # each column's episode (road class, speed), from the reset infos: with SAME_STEP the
        # task holds the next episode's by the time the ending step returns
        self._class = np.array(infos["road_class"], dtype=object)
        self._speed = np.array(infos["speed_m_s"], dtype=np.float64)
        same_step = venv.autoreset_mode == AutoresetMode.SAME_STEP
        sim = venv.task.sim
        for step in range(steps):
            actions = policies.actions(step)
            try:
                obs, reward, terminated, truncated, infos = venv.step(actions)
            except Exception as error:
                self.finding("exception", _exception(error), step=step)
                return
            self.result["env_steps"] += n
            self.result["vector_steps"] += 1
            if not self._finite(obs, reward, infos, step):
                return
            if "action_clipped" in infos:
                clipped = infos["action_clipped"] & infos["_action_clipped"]
                for name in names[clipped]:
                    self.result["clipped"][name] = self.result["clipped"].get(name, 0) + 1
                load = infos["load_resistance_ohm"][infos["_load_resistance_ohm"]]
                self.result["open_circuit_steps"] += int(np.isinf(load).sum())
            done = terminated | truncated
            if done.any():
                end = infos["final_info"] if same_step else infos
                # NEXT_STEP: the ended columns restart at the next step, their sums intact now
                sums = None if same_step else sim.sums()
                self._episode_ends(end, done, sums, episode_of, names, step)
                episode_of[done] += 1
            if "road_class" in infos:  # columns that restarted in this step
                started = infos["_road_class"]
                self._class[started] = infos["road_class"][started]
                self._speed[started] = infos["speed_m_s"][started]
        self._partial_episodes(venv, names, steps)

    def _finite(self, obs, reward, infos, step) -> bool:
        problems = []
        for label, array in (("observation", obs), ("reward", reward)):
            ok = np.isfinite(array).reshape(len(array), -1).all(1)
            if not ok.all():
                problems.append((label, np.flatnonzero(~ok).tolist()))
        problems += bad_info_columns(infos)
        for label, cols in problems:
            self.finding("non-finite", label, column=cols[0], step=step, columns=cols[:20])
        return not problems

    def _episode_ends(self, end, done, sums, episode_of, names, step) -> None:
        metrics = end["episode_metrics"]
        cols = np.flatnonzero(done)
        ledger = metrics["energy_balance_error"][cols]
        for key, value in metrics.items():
            if key.startswith("_"):
                continue
            bad = cols[~np.isfinite(value[cols])]
            for col in bad[:5]:
                self.finding(
                    "non-finite", f"episode metric {key} = {value[col]}", column=int(col),
                    step=step, episode=int(episode_of[col]),
                )  # fmt: skip
        penetration = (
            np.full(cols.size, np.nan) if sums is None else sums.max_solid_penetration_m[cols]
        )
        if sums is not None:
            self.result["substeps_added"] += float(sums.substeps_added[cols].sum())
        failed = end.get("_failure", np.zeros(len(done), bool))
        for k, col in enumerate(cols.tolist()):
            speed = float(self._speed[col])
            record = (
                self._class[col],
                speed_band(speed),
                float(ledger[k]),
                float(penetration[k]),
                col,
                int(episode_of[col]),
                step,
                str(names[col]),
                speed,
                float(end["episode_time_s"][col]),  # a failed car's clock stopped with it
                bool(failed[col]),
            )
            self.result["episodes"].append(record)
            if failed[col]:
                reason = end["failure"][col]
                self.result["failures"].append({"reason": reason, **self._at(record)})
                if "non-finite" in reason:  # caught by the simulator, but a non-finite state
                    self.finding("non-finite state", reason, **self._at(record))
            if not ledger[k] <= self.tol:
                self.finding(
                    "ledger", f"energy_balance_error = {ledger[k]:.6g} > {self.tol:g}",
                    value=float(ledger[k]), **self._at(record),
                )  # fmt: skip

    def _at(self, record) -> dict[str, Any]:
        road_class, _, _, _, col, episode, step, policy, speed, time_s, _ = record
        return self.where(
            col, step, episode=episode, road_class=road_class, speed_m_s=speed, policy=policy,
            episode_time_s=time_s,
        )  # fmt: skip

    def _partial_episodes(self, venv, names, steps) -> None:
        """The running episodes at the end of the case: their metrics so far (informative;
        only completed episodes are held to the tolerance)."""
        task = venv.task
        running = ~(task.steps == 0) & ~task.failed()
        if not running.any():
            return
        metrics = task.episode_metrics_of(running)
        for key, value in metrics.items():
            if not np.isfinite(value).all():
                col = int(np.flatnonzero(running)[np.flatnonzero(~np.isfinite(value))[0]])
                self.finding("non-finite", f"running-episode metric {key}", col, steps)
        ledger = metrics["energy_balance_error"]
        k = int(np.nanargmax(ledger)) if np.isfinite(ledger).any() else 0
        col = int(np.flatnonzero(running)[k])
        self.result["partial"] = [float(ledger[k]), col, int(task.steps[col])]


def _reason(message: str) -> str:
    """A refusal message without its numbers, to count refusals by kind."""
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", message.split("; use")[0])[:160]


def _exception(error: BaseException) -> str:
    frame = traceback.extract_tb(error.__traceback__)[-1]
    return f"{type(error).__name__}: {error} (at {Path(frame.filename).name}:{frame.lineno})"


# -- the campaign state ---------------------------------------------------------------------
def new_state(seed: int, target: int, tol: float) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "seed": seed,
        "target_env_steps": target,
        "ledger_tolerance": tol,
        "next_case": 0,
        "complete": False,
        "env_steps": 0,
        "vector_steps": 0,
        "cases_run": 0,
        "cases_refused": 0,
        "refusals": {},
        "episodes_checked": 0,
        "episodes_by_class": {},
        "episodes_by_policy": {},
        "bands": {},
        "ledger_by_numerics": {},
        "worst_ledger": [],
        "worst_penetration": [],
        "worst_partial_ledger": None,
        "failures": {"count": 0, "by_reason": {}, "examples": []},
        "clipped_actions": 0,
        "clipped_by_policy": {},
        "open_circuit_steps": 0,
        "substeps_added": 0.0,
        "distribution": {},
        "findings": [],
        "finding_counts": {},
        "finding_groups": {},
        "case_configs": {},
        "time_s": {"stepping": 0.0, "setup": 0.0, "wall": 0.0},
    }


def _count(table: dict, key: Any, by: int | float = 1) -> None:
    table[str(key)] = table.get(str(key), 0) + by


def _keep_top(records: list[dict], record: dict, key: str) -> None:
    records.append(record)
    records.sort(key=lambda r: -r[key])
    del records[TOP:]


def record_distribution(state: dict, config: dict, result: dict) -> None:
    dist = state["distribution"]
    sim, obs, act, rew = (config[k] for k in ("simulation", "observation", "action", "reward"))
    values = {
        "rsa_preset": config["rsa_preset"],
        "integrator": sim["integrator"],
        "physics_step_s": f"{sim['physics_step_s']:.3g}",
        "substeps": round(sim["control_interval_s"] / sim["physics_step_s"]),
        "lead_in": "default"
        if "lead_in_s" not in sim
        else "none"
        if sim["lead_in_s"] == 0
        else "drawn",
        "episode_length": result.get("length"),
        "observation_mode": obs["mode"],
        "preview_channels": len(obs["preview_distances_m"]),
        "noisy_channels": len(obs["noise_std"]),
        "preference": rew["preference"],
        "custom_weights": "weights" in rew,
        "travel_scale": "travel_scale_m" in rew,
        "min_damping_open": act["min_damping_n_s_per_m"] == 0.0,
        "max_damping": "short circuit" if "max_damping_n_s_per_m" not in act else "set",
        "rate_limit": "rate_limit_per_s" in act,
        "terminate_on_end_stop": config["termination"]["on_end_stop_hit"],
        "columns": result.get("columns"),
        "autoreset": result.get("autoreset"),
        "refused": result["refused"] is not None,
    }
    for name, value in values.items():
        _count(dist.setdefault(name, {}), value)
    if result["refused"] is not None:
        _count(dist.setdefault("refused_integrator_step", {}), f"{sim['integrator']} "
               f"{sim['physics_step_s']:.3g}")  # fmt: skip
    for road_class in config["road_classes"]:
        _count(dist.setdefault("road_class_in_config", {}), road_class)
    _count(dist.setdefault("speed_range_low", {}), speed_band(config["speed_range_m_s"][0]))


def merge(state: dict, case: CaseRun) -> None:
    """Fold one case's result into the campaign state."""
    result, config = case.result, case.config_dict
    record_distribution(state, config, result)
    referenced = False
    if result["refused"] is not None:
        state["cases_refused"] += 1
        _count(state["refusals"], result["refused"])
        state["next_case"] = case.case + 1
        return
    state["cases_run"] += 1
    state["env_steps"] += result["env_steps"]
    state["vector_steps"] += result["vector_steps"]
    state["episodes_checked"] += len(result["episodes"])
    state["clipped_actions"] += sum(result["clipped"].values())
    for name, count in result["clipped"].items():
        _count(state["clipped_by_policy"], name, count)
    state["open_circuit_steps"] += result["open_circuit_steps"]
    state["substeps_added"] += result["substeps_added"]
    for name, count in result.get("policies", {}).items():
        _count(state["distribution"].setdefault("column_policy", {}), name, count)
    for key in ("stepping", "setup"):
        state["time_s"][key] += result[f"{key}_s"]
    for record in result["episodes"]:
        referenced |= _merge_episode(state, case, record)
    _merge_numerics(state, config, result["episodes"], case.tol)
    for failure in result["failures"]:
        failures = state["failures"]
        failures["count"] += 1
        _count(failures["by_reason"], _reason(failure["reason"]))
        reason = _reason(failure["reason"])
        if sum(_reason(f["reason"]) == reason for f in failures["examples"]) < 5:
            failures["examples"].append(failure)  # the first five of each reason
            referenced = True
    if result["partial"]:
        ledger, col, steps = result["partial"]
        worst = state["worst_partial_ledger"]
        if worst is None or ledger > worst["energy_balance_error"]:
            state["worst_partial_ledger"] = {
                "energy_balance_error": ledger,
                **case.where(col, None),
                "episode_steps": steps,
            }
            referenced = True
    if result["findings"]:
        merge_findings(state, config, result)
        referenced = True
    if referenced:
        state["case_configs"][str(case.case)] = {
            "config": config,
            **{k: result[k] for k in ("columns", "autoreset", "env_seed", "vector_steps")},
        }
    state["next_case"] = case.case + 1


def length_band(duration_s: float) -> str:
    return next(f"< {t:g} s" for t in EPISODE_BANDS_S if duration_s < t)


def numerics_group(config: dict, duration_s: float) -> str:
    """Integrator, physics-step band and the band of an episode's actual length (an early
    termination makes it shorter than the config's)."""
    sim = config["simulation"]
    step = next(b for t, b in STEP_BANDS if sim["physics_step_s"] <= t)
    return f"{sim['integrator']} | step {step} | episode {length_band(duration_s)}"


def length_bands(episodes: list) -> np.ndarray:
    """Each episode's length band as an index into EPISODE_BANDS_S."""
    return np.searchsorted(EPISODE_BANDS_S, [e[9] for e in episodes], side="right")


def _merge_numerics(state: dict, config: dict, episodes: list, tol: float) -> None:
    """Per numerics group: episodes, ledger violations, the worst ledger and penetration,
    penetrations beyond issue #7's 5 mm, and failed cars."""
    if not episodes:
        return
    ledger = np.array([e[2] for e in episodes])
    penetration = np.array([e[3] for e in episodes])  # NaN in SAME_STEP cases
    bands = length_bands(episodes)
    for band in np.unique(bands):
        rows = bands == band
        duration = episodes[int(np.flatnonzero(rows)[0])][9]
        cell = state["ledger_by_numerics"].setdefault(
            numerics_group(config, duration),
            {"episodes": 0, "violations": 0, "worst_ledger": 0.0, "worst_penetration_m": 0.0,
             "penetrations_over_5_mm": 0, "failures": 0},
        )  # fmt: skip
        cell["episodes"] += int(rows.sum())
        cell["violations"] += int(np.sum(~(ledger[rows] <= tol)))
        cell["penetrations_over_5_mm"] += int(np.sum(penetration[rows] > PENETRATION_LIMIT_M))
        cell["failures"] += sum(episodes[i][10] for i in np.flatnonzero(rows))
        cell["worst_ledger"] = max(cell["worst_ledger"], float(np.nanmax(ledger[rows])))
        if np.isfinite(penetration[rows]).any():
            worst = float(np.nanmax(penetration[rows]))
            cell["worst_penetration_m"] = max(cell["worst_penetration_m"], worst)


def finding_group(config: dict, finding: dict) -> str:
    """What a finding's config has in common with similar ones: integrator, physics step,
    episode length, RSA preset and road class (exceptions: the error type)."""
    if finding["kind"] == "exception":
        return "exception " + finding["message"].split(":")[0]
    return (
        f"{finding['kind']} | {numerics_group(config, finding.get('episode_time_s', 0.0))} | "
        f"{config['rsa_preset']} | class "
        f"{finding.get('road_class', '?')}"
    )


def merge_findings(state: dict, config: dict, result: dict) -> None:
    """Counts by kind, a table by group (count and worst), and a bounded list of findings."""
    for kind, count in result["finding_counts"].items():
        _count(state["finding_counts"], kind, count)
    groups = state["finding_groups"]
    for finding in result["findings"]:
        group = groups.setdefault(finding_group(config, finding), {"findings": 0, "worst": None})
        group["findings"] += 1
        if group["worst"] is None or finding.get("value", 0) > group["worst"].get("value", 0):
            group["worst"] = finding
        listed = [f for f in state["findings"] if f["kind"] == finding["kind"]]
        if len(listed) < FINDINGS_LISTED:
            state["findings"].append(finding)
        elif finding["kind"] == "ledger":
            least = min(listed, key=lambda f: f["value"])
            if finding["value"] > least["value"]:
                state["findings"].remove(least)
                state["findings"].append(finding)


def _merge_episode(state: dict, case: CaseRun, record: tuple) -> bool:
    """One finished episode into the per-class/band tables; whether it became a worst case."""
    road_class, band, ledger, penetration, *_ = record
    _count(state["episodes_by_class"], road_class)
    _count(state["episodes_by_policy"], record[7])
    cell = state["bands"].setdefault(
        f"{road_class} {band}",
        {"episodes": 0, "ledger_violations": 0, "worst_ledger": -1.0, "ledger_at": None,
         "worst_penetration_m": -1.0, "penetration_at": None, "penetrations_over_5_mm": 0},
    )  # fmt: skip
    cell["episodes"] += 1
    cell["ledger_violations"] += not ledger <= case.tol
    cell["penetrations_over_5_mm"] += penetration > PENETRATION_LIMIT_M
    worst = False
    if ledger > cell["worst_ledger"]:
        cell["worst_ledger"], cell["ledger_at"], worst = ledger, case._at(record), True
    if penetration > cell["worst_penetration_m"]:  # NaN (SAME_STEP cases) never is
        cell["worst_penetration_m"], cell["penetration_at"] = penetration, case._at(record)
        worst = True
    lists = (("worst_ledger", ledger, "energy_balance_error"),
             ("worst_penetration", penetration, "max_solid_penetration_m"))  # fmt: skip
    for name, value, key in lists:
        records = state[name]
        if math.isfinite(value) and (len(records) < TOP or value > records[-1][key]):
            _keep_top(records, {key: value, **case._at(record)}, key)
            worst = True
    return worst


def prune_configs(state: dict) -> None:
    """Keep the configs of the cases that some record refers to."""
    used = set()
    groups = [g["worst"] for g in state["finding_groups"].values()]
    for records in (state["worst_ledger"], state["worst_penetration"], state["findings"],
                    state["failures"]["examples"], [state["worst_partial_ledger"] or {}],
                    groups):  # fmt: skip
        used |= {str(r["case"]) for r in records if "case" in r}
    for cell in state["bands"].values():
        used |= {str(cell[k]["case"]) for k in ("ledger_at", "penetration_at") if cell[k]}
    state["case_configs"] = {k: v for k, v in state["case_configs"].items() if k in used}


# -- driver ---------------------------------------------------------------------------------
def load_checkpoint(path: Path, seed: int, target: int, tol: float) -> dict[str, Any]:
    if not path.exists():
        return new_state(seed, target, tol)
    state = json.loads(path.read_text())
    if state.get("format") != FORMAT or state["seed"] != seed or state["ledger_tolerance"] != tol:
        raise SystemExit(
            f"{path} is the checkpoint of another campaign (seed {state.get('seed')}, "
            f"tolerance {state.get('ledger_tolerance')}); remove it or give another --checkpoint"
        )
    state["target_env_steps"] = max(target, state["target_env_steps"])
    state["complete"] = state["env_steps"] >= state["target_env_steps"]
    return state


def summary(state: dict, args: dict) -> dict[str, Any]:
    prune_configs(state)
    t = state["time_s"]
    out = {
        "provenance": provenance(args),
        "fuzzer_sha256": FUZZER_SHA256,
        **state,
        "findings_count": sum(state["finding_counts"].values()),
        "throughput_env_steps_per_s": {
            "stepping": state["env_steps"] / t["stepping"] if t["stepping"] else 0.0,
            "wall": state["env_steps"] / t["wall"] if t["wall"] else 0.0,
        },
    }
    return out


def campaign(
    steps: int,
    seed: int,
    out: Path,
    checkpoint: Path | None = None,
    chunk_steps: int = 500_000,
    tol: float = LEDGER_TOLERANCE,
    stop_on_finding: bool = False,
    log=print,
) -> dict[str, Any]:
    """Run (or continue) the campaign until ``steps`` env steps; returns the summary."""
    checkpoint = checkpoint or out.with_name(out.stem + ".checkpoint.json")
    state = load_checkpoint(checkpoint, seed, steps, tol)
    args = {"steps": steps, "seed": seed, "chunk_steps": chunk_steps, "ledger_tolerance": tol,
            "case_budget": CASE_BUDGET, "long_case_budget": LONG_CASE_BUDGET}  # fmt: skip
    short_circuit = short_circuit_dampings()
    case_log = checkpoint.with_name(out.stem + ".cases.jsonl")
    while state["env_steps"] < state["target_env_steps"]:
        began, chunk_end = time.perf_counter(), state["env_steps"] + chunk_steps
        found = sum(state["finding_counts"].values())
        while state["env_steps"] < min(chunk_end, state["target_env_steps"]):
            case = CaseRun(seed, state["next_case"], short_circuit, tol)
            case.run(max_env_steps=state["target_env_steps"] - state["env_steps"])
            merge(state, case)
            with case_log.open("a") as handle:  # one line per case, to watch a campaign
                handle.write(json.dumps(case_line(case)) + "\n")
        state["time_s"]["wall"] += time.perf_counter() - began
        state["complete"] = state["env_steps"] >= state["target_env_steps"]
        write_atomic(checkpoint, dumps(state))
        rate = state["env_steps"] / max(state["time_s"]["wall"], 1e-9)
        worst = state["worst_ledger"][0]["energy_balance_error"] if state["worst_ledger"] else 0
        log(
            f"{state['env_steps']:,} env steps, {state['next_case']} cases, "
            f"{state['episodes_checked']:,} episodes, worst ledger {worst:.3g}, "
            f"{state['finding_counts']} findings, {rate:,.0f} steps/s"
        )
        if stop_on_finding and sum(state["finding_counts"].values()) > found:
            break
    result = summary(state, args)
    write_atomic(out, dumps(result))
    return result


def case_line(case: CaseRun) -> dict[str, Any]:
    r = case.result
    keys = ("case", "columns", "vector_steps", "env_steps", "autoreset", "refused",
            "finding_counts", "stepping_s", "setup_s")  # fmt: skip
    line = {k: r.get(k) for k in keys}
    line["episodes"] = len(r["episodes"])
    line["worst_ledger"] = max((e[2] for e in r["episodes"]), default=None)
    sim = case.config_dict["simulation"]
    line["sim"] = f"{sim['integrator']} {sim['physics_step_s']:.3g}x{sim['control_interval_s']:.3g}"
    line["episode_s"] = case.config_dict["episode_duration_s"]
    line["classes"] = "".join(case.config_dict["road_classes"])
    return line


def replay(seed: int, case: int, vector_steps: int | None, tol: float) -> dict[str, Any]:
    """Run one case again and return what it found (its config, counts, worst, findings)."""
    run = CaseRun(seed, case, short_circuit_dampings(), tol)
    result = run.run(max_vector_steps=vector_steps)
    episodes = result.pop("episodes")
    worst = max(episodes, key=lambda r: r[2], default=None)
    result["episodes_checked"] = len(episodes)
    result["worst_ledger"] = None if worst is None else {"energy_balance_error": worst[2],
                                                          **run._at(worst)}  # fmt: skip
    result["config"] = run.config_dict
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000_000, help="env steps in all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/fuzz/summary.json"))
    parser.add_argument("--checkpoint", type=Path, help="default: <out stem>.checkpoint.json")
    parser.add_argument("--chunk-steps", type=int, default=500_000, help="env steps per chunk")
    parser.add_argument("--ledger-tol", type=float, default=LEDGER_TOLERANCE)
    parser.add_argument("--stop-on-finding", action="store_true")
    parser.add_argument("--replay", type=int, metavar="CASE", help="run one case, print JSON")
    parser.add_argument("--vector-steps", type=int, help="with --replay: steps to run")
    args = parser.parse_args(argv)
    if args.replay is not None:
        result = replay(args.seed, args.replay, args.vector_steps, args.ledger_tol)
        sys.stdout.write(dumps(result))
        return 1 if result["findings"] else 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result = campaign(
        args.steps, args.seed, args.out, args.checkpoint, args.chunk_steps, args.ledger_tol,
        args.stop_on_finding,
    )  # fmt: skip
    return 1 if result["findings"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
