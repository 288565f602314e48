"""Tuning the baseline laws' gains on tuning roads, disjoint from the evaluation roads, and
writing them to ``agents/baselines.yaml`` (``regen-suspension tune``).

Per law, a grid of its gains on one cell (class C at 20 m/s by default) over the tuning seeds
``default_rng(TUNING_SEED_BASE + s)`` (evaluation uses ``simulate``'s seeds 0, 1, ...: a
different stream). The objective is the issue's: the least a_w at no less mean harvest than the
comfort-best fixed load of the same roads (found first by a sweep of constant loads, each named
by its damping at the static stroke); a law
with no feasible point keeps its least-a_w point, marked infeasible.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import provenance, write_atomic
from ..control.closed_loop import rollout
from ..control.controllers import CONTROLLERS, FixedLoad
from ..designs.load_map import LoadMap
from ..designs.presets import RSA_PRESETS, VEHICLES
from ..models.road import IsoRoad

TUNING_SEED_BASE = 1000
#: The fixed-load reference: constant loads named by their damping at the static stroke (N s/m).
FIXED_SWEEP_N_S_PER_M = (100.0, 140.0, 170.0, 200.0, 240.0, 280.0, 340.0, 400.0, 560.0, 800.0)
#: The grids (gain name -> values) per law; round 2 widened round 1's at every optimum that
#: sat at a grid edge (docs/control.md).
GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "skyhook": {"sky_damping_n_s_per_m": (1200.0, 1800.0, 2500.0, 3500.0),
                "min_damping_n_s_per_m": (140.0, 170.0, 200.0),
                "max_damping_n_s_per_m": (500.0, 650.0, 800.0, 1100.0)},
    "skyhook-on-off": {"min_damping_n_s_per_m": (50.0, 75.0, 100.0, 140.0),
                       "max_damping_n_s_per_m": (250.0, 320.0, 400.0, 500.0)},
    "groundhook": {"ground_damping_n_s_per_m": (250.0, 500.0, 1000.0),
                   "min_damping_n_s_per_m": (250.0, 300.0, 400.0)},
    "hybrid": {"sky_share": (0.85, 0.95), "sky_damping_n_s_per_m": (1800.0, 2500.0),
               "ground_damping_n_s_per_m": (1200.0,), "min_damping_n_s_per_m": (170.0, 200.0),
               "max_damping_n_s_per_m": (800.0, 1500.0)},
    "mixed-sh-add": {"min_damping_n_s_per_m": (150.0, 170.0, 190.0),
                     "max_damping_n_s_per_m": (400.0, 500.0, 600.0),
                     "crossover_rad_s": (7.0, 9.0, 11.0)},
    "lqr": {"travel_weight_1_per_s4": (1.0, 3.0, 10.0),
            "tyre_weight_1_per_s4": (1.0, 10.0, 100.0),
            "force_weight_1_per_kg2": (1e-7, 1e-6),
            "min_damping_n_s_per_m": (170.0, 240.0),
            "max_damping_n_s_per_m": (500.0, 800.0, 1500.0)},
}  # fmt: skip


MAX_ROUNDS = 8
#: What each law is tuned to minimize at no less harvest than the comfort-best fixed load: a_w,
#: but the groundhook serves the wheel (tuned for comfort it degenerates to a fixed damping).
OBJECTIVES = {"groundhook": "rms_dynamic_tire_load_ratio"}


def _beyond(edge: float, neighbour: float, name: str) -> float | None:
    """The next value past a grid's edge: a geometric step (the edge's own ratio) for a
    positive gain, an arithmetic one clipped to [0, 1] for a share; None at a bound."""
    if name.endswith("share"):
        value = min(1.0, max(0.0, edge + (edge - neighbour)))
        return None if value == edge else value
    if edge <= 0.0 or neighbour <= 0.0:
        return None
    return edge * edge / neighbour


def search_gains(
    law: type,
    grid: dict[str, tuple[float, ...]],
    evaluate: Callable[[dict[str, float]], dict[str, float]],
    floor_w: float,
    objective: str = "weighted_rms_accel",
) -> dict[str, Any]:
    """The grid, then a local search on its lattice: up to :data:`MAX_ROUNDS` rounds that try,
    from the best point, each gain at its neighbouring values (one gain at a time), a gain at
    an edge one grid step beyond it (so an optimum at an edge is searched past it), until the
    best point stays. The best point has the least ``objective`` of those with no less harvest
    than ``floor_w``; with none, the least shortfall (marked infeasible). Combinations the
    law refuses (a floor above the ceiling) are skipped."""
    from pydantic import ValidationError

    points: dict[tuple[float, ...], dict[str, float]] = {}

    def visit(gains: dict[str, float]) -> None:
        key = tuple(gains[g] for g in grid)
        if key in points:
            return
        try:
            law(**gains)
        except ValidationError:
            return
        points[key] = evaluate(gains)

    def best() -> tuple[dict[str, float], dict[str, float], bool]:
        # feasibility first (Deb's rules): among feasible points the least objective, else
        # the least harvest shortfall, so that the search walks towards the feasible region
        feasible = {k: m for k, m in points.items() if m["mean_harvested_power_w"] >= floor_w}
        if feasible:
            key = min(feasible, key=lambda k: feasible[k][objective])
        else:
            key = max(points, key=lambda k: points[k]["mean_harvested_power_w"])
        return dict(zip(grid, key, strict=True)), points[key], bool(feasible)

    for values in itertools.product(*grid.values()):
        visit(dict(zip(grid, values, strict=True)))
    tried = {g: sorted(values) for g, values in grid.items()}

    def at_edge(gains: dict[str, float]) -> list[str]:
        return [g for g, v in tried.items() if len(v) > 1 and gains[g] in (v[0], v[-1])]

    for _ in range(MAX_ROUNDS):
        start, _, _ = best()
        for g, values in tried.items():
            if len(values) < 2:
                continue  # a fixed gain
            i = values.index(start[g])
            if i == 0 and (new := _beyond(values[0], values[1], g)) is not None:
                values.insert(0, new)
                i = 1
            if i == len(values) - 1 and (new := _beyond(values[-1], values[-2], g)) is not None:
                values.append(new)
            for j in (i - 1, i + 1):
                if 0 <= j < len(values):
                    visit({**start, g: values[j]})
        if best()[0] == start:
            break
    gains, metrics, feasible = best()
    return {"gains": gains, "tuning_metrics": metrics, "feasible": feasible,
            "points": len(points), "at_grid_edge": at_edge(gains)}  # fmt: skip


def _roads(road_class: str, speed_m_s: float, seconds: float, seeds: int) -> list:
    road = IsoRoad(road_class=road_class)
    return [road.profile(speed_m_s * seconds, np.random.default_rng(TUNING_SEED_BASE + s))
            for s in range(seeds)]  # fmt: skip


def tune(
    grids: dict[str, dict[str, tuple[float, ...]]] | None = None,
    rsa_preset: str = "vehicle_v1",
    vehicle: str = "passenger_v1",
    road_class: str = "C",
    speed_m_s: float = 20.0,
    seeds: int = 6,
    duration_s: float = 60.0,
    warmup_s: float = 5.0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The tuned gains of every law in ``grids`` (default :data:`GRIDS`) and the fixed-load
    reference, with the mean metrics over the tuning roads."""
    grids = GRIDS if grids is None else grids
    unknown = sorted(set(grids) - set(CONTROLLERS))
    if unknown:
        raise ValueError(f"unknown laws {unknown}; valid: {', '.join(CONTROLLERS)}")
    preset, car = RSA_PRESETS[rsa_preset](), VEHICLES[vehicle]
    roads = _roads(road_class, speed_m_s, warmup_s + duration_s + 1.0, seeds)

    def score(law) -> dict[str, float]:
        m = rollout(preset, car, law, roads, speed_m_s, duration_s, warmup_s)
        keys = ("weighted_rms_accel", "mean_harvested_power_w", "rms_dynamic_tire_load_ratio")
        return {k: float(np.mean(m[k])) for k in keys}

    loads = LoadMap.of(preset).load_resistance_ohm(np.array(FIXED_SWEEP_N_S_PER_M))
    fixed = {c: score(FixedLoad(load_resistance_ohm=float(r)))
             for c, r in zip(FIXED_SWEEP_N_S_PER_M, loads, strict=True)}  # fmt: skip
    best_c = min(fixed, key=lambda c: fixed[c]["weighted_rms_accel"])
    floor_w = fixed[best_c]["mean_harvested_power_w"]
    laws = {}
    for name, grid in grids.items():

        def evaluate(gains: dict[str, float], name: str = name) -> dict[str, float]:
            metrics = score(CONTROLLERS[name](**gains))
            if progress:
                progress(f"{name} {gains}")
            return metrics

        objective = OBJECTIVES.get(name, "weighted_rms_accel")
        laws[name] = {**search_gains(CONTROLLERS[name], grid, evaluate, floor_w, objective),
                      "objective": objective}  # fmt: skip
    return {
        "cell": {"rsa_preset": rsa_preset, "vehicle": vehicle, "road_class": road_class,
                 "speed_m_s": speed_m_s, "duration_s": duration_s, "warmup_s": warmup_s},
        "tuning_seeds": f"numpy default_rng({TUNING_SEED_BASE} + s), s = 0..{seeds - 1}",
        "objective": "least mean a_w (groundhook: rms dynamic tyre load) at no less mean "
        "harvest than the comfort-best fixed load; if no point meets it, the least shortfall",
        "fixed_load": {"best_damping_n_s_per_m": best_c, **fixed[best_c]},
        "laws": laws,
    }  # fmt: skip


def write_baselines(result: dict[str, Any], path: Path) -> Path:
    """``agents/baselines.yaml``: how the gains were tuned (a comment header and a ``tuning``
    record with the provenance), then the gains per law."""
    import yaml

    meta = provenance({k: v for k, v in result.items() if k != "laws"})
    header = (
        "# Baseline gains, tuned by `regen-suspension tune`\n"
        "# (src/regen_suspension/studies/tuning.py, grids in tuning.GRIDS):\n"
        f"# {result['objective']},\n"
        f"# on the tuning roads {result['tuning_seeds']},\n"
        "# disjoint from the evaluation roads (simulate's seeds 0, 1, ...); one cell.\n"
    )
    document = {
        "tuning": {**{k: v for k, v in result.items() if k != "laws"},
                   "version": meta["version"], "git_commit": meta["git_commit"]},
        "laws": {name: {"gains": law["gains"], "feasible": law["feasible"],
                        "objective": law["objective"], "points": law["points"],
                        "at_grid_edge": law["at_grid_edge"],
                        "tuning_metrics": law["tuning_metrics"]}
                 for name, law in result["laws"].items()},
    }  # fmt: skip
    write_atomic(Path(path), header + yaml.safe_dump(document, sort_keys=False))
    return Path(path)


def load_baselines(path: Path | None = None) -> dict[str, dict[str, float]]:
    """The tuned gains per law from ``agents/baselines.yaml`` (the shipped copy by default)."""
    from ..common.config import read_yaml, shipped_folder

    path = Path(path) if path is not None else shipped_folder("agents") / "baselines.yaml"
    document, _ = read_yaml(path)
    laws = (document or {}).get("laws", {})
    unknown = sorted(set(laws) - set(CONTROLLERS))
    if unknown:
        raise ValueError(f"{path}: unknown laws {unknown}; valid: {', '.join(CONTROLLERS)}")
    return {name: dict(entry["gains"]) for name, entry in laws.items()}
