"""The PPO study's report (``experiments/ppo_vs_baselines``, issue 10): what the benchmark's
own tables do not aggregate. Read from the benchmark's ``runs.parquet`` (one row per entry,
cell and road) and ``summary.parquet``:

* the training seeds: per road the mean a_w over the seeds' policies, its paired change against
  the cell's best fixed load with a 95 % t-interval over the roads, and the 95 % t-interval
  over the training seeds of each seed's mean change;
* the fronts: in each cell the PPO policies' (harvest, a_w) points against the fixed-load
  sweep's and the semi-active laws': a point is dominated when another has no less harvest and
  less a_w, so "the PPO front dominates the fixed-load front" means every fixed load with no
  more harvest than the PPO's best-harvesting policy is dominated by a PPO policy;
* the best semi-active law of a cell (least a_w among the laws with no less harvest than the
  best fixed load) against the PPO policies with no less harvest than it (equal harvest at
  least, no interpolation).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import dumps, write_atomic
from .statistics import confidence, paired_change

SEMI_ACTIVE = ("skyhook-sensors", "skyhook-on-off", "hybrid", "mixed-sh-add", "lqr-sensors",
               "skyhook", "groundhook", "lqr")  # fmt: skip
SEED_PREFIX = "ppo-v1-seed"


def _tables(folder: Path):
    import pandas as pd

    return pd.read_parquet(folder / "runs.parquet"), pd.read_parquet(folder / "summary.parquet")


def cell_report(runs, summary, road_class: str, speed: float) -> dict[str, Any]:
    """One cell's comparisons (see the module docstring)."""
    cell = summary[(summary.road_class == road_class) & (summary.speed_m_s == speed)]
    rows = runs[(runs.road_class == road_class) & (runs.speed_m_s == speed)]
    best_label = cell.best_fixed.iloc[0]
    best = cell[cell.label == best_label].iloc[0]

    def per_road(label: str, metric: str = "weighted_rms_accel") -> np.ndarray:
        return rows[rows.label == label].sort_values("seed")[metric].to_numpy()

    ppo = cell[cell.controller.str.startswith("ppo:")]
    fixed = cell[cell.controller == "fixed-load"]
    fixed = fixed[fixed.label != "nominal"]
    laws = cell[cell.label.isin(SEMI_ACTIVE)]
    seeds = sorted(label for label in ppo.label if label.startswith(SEED_PREFIX))
    out: dict[str, Any] = {
        "road_class": road_class, "speed_m_s": speed, "best_fixed": best_label,
        "best_fixed_aw": float(best.weighted_rms_accel),
        "best_fixed_harvest_w": float(best.mean_harvested_power_w),
    }  # fmt: skip
    base = per_road(best_label)
    if seeds:
        mean_over_seeds = np.mean([per_road(label) for label in seeds], axis=0)
        change = paired_change(base, mean_over_seeds)
        seed_means = [float(ppo[ppo.label == label].d_aw_pct.iloc[0]) for label in seeds]
        harvest = np.mean([per_road(label, "mean_harvested_power_w") for label in seeds], axis=0)
        out["seeds"] = {
            "labels": seeds,
            "d_aw_pct": change["mean_pct"], "d_aw_pct_ci_roads": change["ci95_pct"],
            "d_aw_pct_per_seed": seed_means,
            "d_aw_pct_ci_seeds": confidence(np.array(seed_means))["ci95"],
            "d_harvest_w": float(np.mean(harvest - per_road(best_label,
                                                            "mean_harvested_power_w"))),
        }  # fmt: skip
    points = [(float(r.mean_harvested_power_w), float(r.weighted_rms_accel), r.label)
              for r in ppo.itertuples()]  # fmt: skip
    top = max((p for p, _, _ in points), default=-np.inf)
    in_range = fixed[fixed.mean_harvested_power_w <= top]
    undominated = [r.label for r in in_range.itertuples()
                   if not any(p >= r.mean_harvested_power_w and a < r.weighted_rms_accel
                              for p, a, _ in points)]  # fmt: skip
    out["front"] = {
        "ppo_points": [{"label": lab, "harvest_w": p, "aw": a} for p, a, lab in points],
        "fixed_in_range": len(in_range), "fixed_above_range": int(len(fixed) - len(in_range)),
        "fixed_not_dominated": undominated, "dominates": not undominated and len(in_range) > 0,
    }  # fmt: skip
    feasible = laws[laws.mean_harvested_power_w >= best.mean_harvested_power_w]
    if len(feasible):
        law = feasible.sort_values("weighted_rms_accel").iloc[0]
        rivals = [(a, lab) for p, a, lab in points if p >= law.mean_harvested_power_w]
        winner = min(rivals) if rivals else None
        out["best_law"] = {
            "label": law.label, "aw": float(law.weighted_rms_accel),
            "harvest_w": float(law.mean_harvested_power_w), "d_aw_pct": float(law.d_aw_pct),
            "ppo_at_no_less_harvest": None if winner is None else winner[1],
            "ppo_aw": None if winner is None else float(winner[0]),
            "ppo_beats": winner is not None and winner[0] < law.weighted_rms_accel,
        }  # fmt: skip
    return out


def study_report(folder: Path) -> list[dict[str, Any]]:
    runs, summary = _tables(Path(folder))
    cells = summary[["road_class", "speed_m_s"]].drop_duplicates().itertuples(index=False)
    return [cell_report(runs, summary, c, float(v)) for c, v in cells]


def _pct(x: float) -> str:
    return f"{x:+.1f} %"


def markdown(name: str, cells: list[dict[str, Any]], summary) -> str:
    """The report's tables."""
    lines = [f"# {name}: PPO report\n",
             "Generated by `regen-suspension ppo-report` from the benchmark's tables; the "
             "definitions in `regen_suspension/studies/ppo_report.py`.\n",
             "## The default task's three training seeds against the best fixed load\n",
             "| class | m/s | best fixed | a_w change (seed-mean per road) [95 % CI roads] | "
             "per seed | 95 % CI seeds | harvest change |",
             "|---|---:|---|---:|---|---:|---:|"]  # fmt: skip
    for c in cells:
        s = c.get("seeds")
        if not s:
            continue
        lo, hi = s["d_aw_pct_ci_seeds"]
        lines.append(
            f"| {c['road_class']} | {c['speed_m_s']:g} | {c['best_fixed']} | "
            f"{_pct(s['d_aw_pct'])} ± {s['d_aw_pct_ci_roads']:.1f} | "
            f"{', '.join(f'{x:+.1f}' for x in s['d_aw_pct_per_seed'])} | "
            f"[{lo:+.1f}, {hi:+.1f}] | {s['d_harvest_w']:+.2f} W |"
        )
    lines += ["", "## Each policy against the best fixed load (paired on the roads)\n",
              "| class | m/s | policy | a_w | harvest (W) | a_w change [95 % CI] | harvest "
              "change (W) | tyre load change | end-stop hits |",
              "|---|---:|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    ppo = summary[summary.controller.str.startswith("ppo:")]
    for r in ppo.itertuples():
        lines.append(
            f"| {r.road_class} | {r.speed_m_s:g} | {r.label} | {r.weighted_rms_accel:.4f} | "
            f"{r.mean_harvested_power_w:.2f} | {_pct(r.d_aw_pct)} ± {r.d_aw_pct_ci:.1f} | "
            f"{r.d_harvest_w:+.2f} ± {r.d_harvest_w_ci:.2f} | {_pct(r.d_tyre_pct)} | "
            f"{r.bump_stop_hits:.2f} |"
        )
    lines += ["", "## Fronts: PPO against the fixed loads and the best semi-active law\n",
              "| class | m/s | fixed loads dominated (of those within the PPO harvest range) "
              "| not dominated | above the range | best semi-active law (a_w, W) | best PPO "
              "with no less harvest (a_w) | PPO beats it |",
              "|---|---:|---:|---|---:|---|---|---|"]  # fmt: skip
    for c in cells:
        f, law = c["front"], c.get("best_law")
        dominated = f["fixed_in_range"] - len(f["fixed_not_dominated"])
        law_text = "none with the best fixed load's harvest" if law is None else (
            f"{law['label']} ({law['aw']:.4f}, {law['harvest_w']:.1f})")  # fmt: skip
        ppo_text = "-" if law is None or law["ppo_aw"] is None else (
            f"{law['ppo_at_no_less_harvest']} ({law['ppo_aw']:.4f})")  # fmt: skip
        beats = "-" if law is None else ("yes" if law["ppo_beats"] else "no")
        lines.append(
            f"| {c['road_class']} | {c['speed_m_s']:g} | {dominated} of {f['fixed_in_range']} "
            f"| {', '.join(f['fixed_not_dominated']) or '-'} | {f['fixed_above_range']} | "
            f"{law_text} | {ppo_text} | {beats} |"
        )
    return "\n".join(lines) + "\n"


def write_report(folder: Path, spec=None) -> Path:
    """``report.md`` and ``report.json`` beside the benchmark's tables (the study's name
    from ``spec``, or from the folder's ``experiment.yaml``)."""
    from .benchmark import load_spec

    folder = Path(folder)
    cells = study_report(folder)
    _, summary = _tables(folder)
    name = (spec or load_spec(folder / "experiment.yaml")).name
    write_atomic(folder / "report.md", markdown(name, cells, summary).encode())
    write_atomic(folder / "report.json", dumps(_finite(cells)).encode())
    return folder / "report.md"


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.bool_):
        return bool(value)
    return value
