"""``regen-suspension sweep``: training runs over a grid (or an Optuna search) on Ray Tune
(issue 11; the ``[sweep]`` extra).

A sweep spec (``experiments/<study>/sweep.yaml``, validated; unknown keys are errors) names the
env id, the train arguments every trial shares, the training seeds and the swept keys, dotted:
``override.<env spec field>`` (as ``train --override``) or ``ppo.<agents/ppo.yaml key>``. Each
trial is one ``train`` run in ``<out>/trials/<key>``, its key a hash of the trial's settings:
a finished trial (its ``run.json``) is read back instead of trained again, an interrupted one
resumes exactly from its checkpoint, so re-running an interrupted sweep redoes nothing that
was done. Without ``--address`` Ray starts on this machine (one CPU per trial, each trial's
kernel and torch on one thread: two trainings at once run at the speed of one here); with it,
the trials go to an existing cluster, whose workers must see ``<out>``.

Outputs: ``trials.parquet``/``.csv`` (one row per trial: its settings and its last held-out
evaluation), ``summary.parquet``/``.csv`` (per configuration, across the seeds: mean and 95 %
t-interval of each metric; Tune does not aggregate seeds), ``sweep.png`` and
``provenance.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..common.config import FrozenModel, load_model_file
from ..common.provenance import dumps, provenance, write_atomic
from .statistics import confidence

#: the metrics of a trial, from its last held-out evaluation (means over the episodes)
METRICS = ("mean_reward", "weighted_rms_accel", "mean_harvested_power_w",
           "rms_dynamic_tire_load_ratio", "end_stop_hits")  # fmt: skip
PREFIXES = ("override.", "ppo.")


class SearchSpec(FrozenModel):
    """An Optuna search through Tune instead of the grid: ``space`` maps a swept key to its
    [low, high] (uniform)."""

    sampler: Literal["optuna"] = "optuna"
    num_samples: int = Field(ge=1, le=1000)
    metric: Literal[METRICS] = "mean_reward"  # type: ignore[valid-type]
    mode: Literal["min", "max"] = "max"
    space: dict[str, list[float]] = Field(min_length=1)

    @field_validator("space")
    @classmethod
    def _bounds(cls, space):
        for key, bounds in space.items():
            if len(bounds) != 2 or not bounds[0] < bounds[1]:
                raise ValueError(f"search.space[{key!r}]: give [low, high] with low < high")
        return space


class SweepSpec(FrozenModel):
    name: str = Field(min_length=1)
    question: str = Field(min_length=1)
    env: str = "regen_suspension/QuarterCarRSA-v1"
    train: dict[str, Any] = Field(default_factory=dict, description="TrainArgs shared by all")
    seeds: tuple[int, ...] = Field(min_length=1)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    search: SearchSpec | None = None
    max_concurrent: int = Field(2, ge=1, le=1024)

    @field_validator("grid")
    @classmethod
    def _keys(cls, grid):
        for key, values in grid.items():
            _check_key(key)
            if not values:
                raise ValueError(f"grid[{key!r}]: give at least one value")
        return grid

    @model_validator(mode="after")
    def _consistent(self):
        from ..rl.training import TrainArgs

        shared = set(self.train) & {"env", "seed", "overrides"}
        if shared:
            raise ValueError(f"train: {sorted(shared)} are set by the sweep (env, seeds, grid)")
        TrainArgs.model_validate({**self.train, "env": self.env})
        if self.search is not None:
            for key in self.search.space:
                _check_key(key)
            if set(self.search.space) & set(self.grid):
                raise ValueError("a key is either in the grid or in search.space, not both")
            if len(self.seeds) > 1 or any(len(v) > 1 for v in self.grid.values()):
                raise ValueError(
                    "a search runs one seed with fixed grid values (Optuna cannot sample a "
                    "grid): give one seed and single-valued grid keys, then sweep the best "
                    "configurations over seeds with a grid"
                )
        for point in self.points():  # every trial's settings validate before any trains
            trial_settings(self, point)
        return self

    def points(self) -> list[dict[str, Any]]:
        """The grid's settings (without the seed), in order."""
        points: list[dict[str, Any]] = [{}]
        for key, values in self.grid.items():
            points = [{**p, key: v} for p in points for v in values]
        return points


def _check_key(key: str) -> None:
    if not key.startswith(PREFIXES) or key in PREFIXES:
        raise ValueError(f"swept key {key!r}: write override.<env spec field> or "
                         "ppo.<agents/ppo.yaml key>")  # fmt: skip


def trial_settings(spec: SweepSpec, point: dict[str, Any], seed: int = 0):
    """The train arguments and the hyperparameters of one trial (validated)."""
    from ..envs.spec import load_env_config
    from ..rl.ppo_config import PpoHyperparameters, load_hyperparameters
    from ..rl.training import TrainArgs, env_spec_name, parse_overrides

    overrides = parse_overrides(
        [
            f"{k.removeprefix('override.')}={json.dumps(v)}"
            for k, v in point.items()
            if k.startswith("override.")
        ]
    )
    args = TrainArgs.model_validate({**spec.train, "env": spec.env, "seed": seed,
                                     "overrides": overrides})  # fmt: skip
    load_env_config(env_spec_name(spec.env), overrides or None)  # the env spec validates
    entry = load_hyperparameters(spec.env).model_dump(mode="json")
    for key, value in point.items():
        if key.startswith("ppo."):
            entry[key.removeprefix("ppo.")] = value
    return args, PpoHyperparameters.model_validate(entry)


def trial_key(spec: SweepSpec, point: dict[str, Any], seed: int) -> str:
    args, hp = trial_settings(spec, point, seed)
    text = json.dumps({"args": args.model_dump(mode="json"), "hp": hp.model_dump(mode="json")},
                      sort_keys=True)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_sweep(path: Path) -> SweepSpec:
    return load_model_file(SweepSpec, path)


# -- one trial (runs in a Ray worker) ---------------------------------------------------------
def run_trial(spec_json: str, out_dir: str, config: dict[str, Any]) -> dict[str, Any]:
    """Train (or resume, or read back) one trial and return its metrics."""
    import yaml

    from ..rl.training import RunPaths, env_name, train

    spec = SweepSpec.model_validate_json(spec_json)
    seed, point = int(config["seed"]), {k: v for k, v in config.items() if k != "seed"}
    args, hp = trial_settings(spec, point, seed)
    run = Path(out_dir) / "trials" / trial_key(spec, point, seed)
    paths = RunPaths(run, spec.env)
    if not (paths.params / "run.json").is_file():
        started = run.is_dir() and paths.latest_checkpoint(hp.normalize_kwargs is not None)
        if started:
            train({}, run, resume=True, progress=False)
        else:
            if run.exists():  # a start that never reached its first checkpoint
                import shutil

                shutil.rmtree(run)
            run.parent.mkdir(parents=True, exist_ok=True)
            entry = run.parent / f"{run.name}.ppo.yaml"
            write_atomic(entry, yaml.safe_dump({spec.env: hp.model_dump(mode="json")}).encode())
            train(args.model_dump(), run, entry, progress=False)
    record = json.loads((paths.params / "run.json").read_text())
    metrics = last_evaluation(run / "evaluations.npz")
    return {"trial": run.name, "seed": seed, **point, **metrics,
            "timesteps": record["timesteps"], "wall_time_s": record["wall_time_s"],
            "run_dir": str(run), "env_name": env_name(spec.env)}  # fmt: skip


def last_evaluation(path: Path) -> dict[str, float]:
    with np.load(path) as ev:
        return {
            "mean_reward": float(ev["results"][-1].mean()),
            "weighted_rms_accel": float(ev["weighted_rms_accel"][-1].mean()),
            "mean_harvested_power_w": float(ev["mean_harvested_power_w"][-1].mean()),
            "rms_dynamic_tire_load_ratio": float(ev["rms_dynamic_tire_load_ratio"][-1].mean()),
            "end_stop_hits": float(ev["end_stop_hits"][-1].mean()),
        }


# -- the sweep ----------------------------------------------------------------------------------
def start_ray(address: str | None = None) -> None:
    """Ray on this machine (every core), or the cluster at ``address``, unless already up;
    its workers run numba and torch on one thread each (one task per CPU: threads of several
    tasks spinning against each other slow them all, docs/performance.md)."""
    import ray

    if ray.is_initialized():
        return
    init = {"address": address} if address else {"num_cpus": os.cpu_count()}
    threads = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    ray.init(**init, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": threads})  # fmt: skip


def run_sweep(spec: SweepSpec, out_dir: Path, address: str | None = None,
              max_concurrent: int | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Every trial through Ray Tune; the trials' rows."""
    from ray import tune

    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    start_ray(address)
    spec_json = spec.model_dump_json()

    def trainable(config):
        return run_trial(spec_json, str(out_dir), config)

    if spec.search is None:
        space: dict[str, Any] = {"seed": tune.grid_search(list(spec.seeds))}
        space.update({k: tune.grid_search(list(v)) for k, v in spec.grid.items()})
    else:  # one seed and fixed values (checked): constants beside the sampled keys
        space = {"seed": spec.seeds[0], **{k: v[0] for k, v in spec.grid.items()}}
    tune_config = tune.TuneConfig(max_concurrent_trials=max_concurrent or spec.max_concurrent)
    if spec.search is not None:
        from ray.tune.search.optuna import OptunaSearch

        search = spec.search
        space.update({k: tune.uniform(*bounds) for k, bounds in search.space.items()})
        tune_config = tune.TuneConfig(
            max_concurrent_trials=max_concurrent or spec.max_concurrent,
            num_samples=search.num_samples, metric=search.metric, mode=search.mode,
            search_alg=OptunaSearch(seed=0),
        )  # fmt: skip
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}), param_space=space, tune_config=tune_config,
        run_config=tune.RunConfig(storage_path=str(out_dir / "ray"), name=spec.name,
                                  verbose=0),
    )  # fmt: skip
    results = tuner.fit()
    errors = [str(r.error) for r in results if r.error is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} trial(s) failed; the first: {errors[0]}")
    return sorted((dict(r.metrics) for r in results), key=lambda m: m["trial"])


def write_outputs(rows: list[dict[str, Any]], spec: SweepSpec, out_dir: Path) -> None:
    """The tidy trials table, the summary across seeds, the figure and the provenance."""
    import pandas as pd

    keys = [k for k in spec.grid] + (list(spec.search.space) if spec.search else [])
    columns = ["trial", "seed", *keys, *METRICS, "timesteps", "wall_time_s", "run_dir"]
    trials = pd.DataFrame([{c: row.get(c) for c in columns} for row in rows])
    trials = trials.sort_values([*keys, "seed"]).reset_index(drop=True)
    summary = []
    for values, group in trials.groupby(keys, sort=True) if keys else [((), trials)]:
        values = values if isinstance(values, tuple) else (values,)
        row = {k: v for k, v in zip(keys, values, strict=True)}
        row["n_seeds"] = len(group)
        for metric in METRICS:
            c = confidence(group[metric].to_numpy())
            row.update({metric: c["mean"], f"{metric}_lo": c["ci95"][0],
                        f"{metric}_hi": c["ci95"][1]})  # fmt: skip
        summary.append(row)
    summary = pd.DataFrame(summary)
    out_dir = Path(out_dir)
    for name, table in (("trials", trials), ("summary", summary)):
        buffer = table.to_parquet(index=False)
        write_atomic(out_dir / f"{name}.parquet", buffer)
        write_atomic(out_dir / f"{name}.csv", table.to_csv(index=False).encode())
    _figure(summary, keys, out_dir / "sweep.png", spec)
    write_atomic(out_dir / "provenance.json", dumps(provenance(spec.model_dump(mode="json")))
                 .encode())  # fmt: skip


def _figure(summary, keys, path: Path, spec: SweepSpec) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    x, y = summary["mean_harvested_power_w"], summary["weighted_rms_accel"]
    ax.errorbar(x, y, xerr=[x - summary["mean_harvested_power_w_lo"],
                            summary["mean_harvested_power_w_hi"] - x],
                yerr=[y - summary["weighted_rms_accel_lo"], summary["weighted_rms_accel_hi"] - y],
                fmt="o", capsize=3)  # fmt: skip
    for _, row in summary.iterrows():
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={row[k]:g}" for k in keys)
        ax.annotate(label, (row["mean_harvested_power_w"], row["weighted_rms_accel"]),
                    textcoords="offset points", xytext=(4, 4), fontsize=7)  # fmt: skip
    ax.set_xlabel("mean harvested power on the held-out roads (W)")
    ax.set_ylabel("a_w (m/s²)")
    ax.set_title(f"{spec.name}: mean and 95 % CI over {len(spec.seeds)} training seeds",
                 fontsize=9)  # fmt: skip
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)
