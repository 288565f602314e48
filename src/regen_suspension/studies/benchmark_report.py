"""The benchmark's summary, Markdown tables and figures, and the result set they form.

The summary has a row per entry and cell (class x speed): each headline metric's mean with
its 95 % t-interval over the seeds, and the paired difference (same roads) to the cell's best
fixed load, the sweep point of least mean a_w: a_w, tyre load and travel as relative changes
(%), harvest in W. The best fixed load is chosen on the evaluation roads themselves, which
favours the reference: a law's gain against it is, if anything, understated. A run that failed
has NaN metrics, so its entry's means in that cell are NaN (and counted in ``failures``); a
sweep point that failed on a road is neither the reference nor on the front.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import dumps, replaced_folder, write_atomic
from .benchmark import BenchmarkSpec, benchmark_provenance, traces
from .statistics import best_damping, confidence, paired_change, paired_difference

HEADLINE = ("weighted_rms_accel", "mean_harvested_power_w", "rms_dynamic_tire_load_ratio",
            "max_suspension_travel", "bump_stop_hits")  # fmt: skip
#: paired differences to the cell's best fixed load: (metric, column, relative)
DIFFERENCES = (("weighted_rms_accel", "d_aw_pct", True),
               ("mean_harvested_power_w", "d_harvest_w", False),
               ("rms_dynamic_tire_load_ratio", "d_tyre_pct", True),
               ("max_suspension_travel", "d_travel_pct", True))  # fmt: skip
FIGURES = ("aw_vs_harvest.png", "aw_vs_tyre_load.png", "bars.png", "traces.png")
#: the best fixed load of a cell where every sweep point failed on some road
NO_BEST = "every fixed load failed on a road"
OUTPUTS = ("runs.parquet", "runs.csv", "summary.parquet", "summary.csv", "summary.md",
           "provenance.json", "perturbation.csv", *FIGURES)  # fmt: skip
#: the probe's per-road changes: (metric, column, relative)
PROBED = (
    ("weighted_rms_accel", "aw", True),
    ("mean_harvested_power_w", "harvest", True),
    ("bump_stop_hits", "bump_hits", False),
    ("rebound_stop_hits", "rebound_hits", False),
)


def _front(aw: np.ndarray, harvest: np.ndarray) -> np.ndarray:
    """Which points no other point beats in both a_w (lower) and harvest (higher)."""
    beaten = (aw[None, :] <= aw[:, None]) & (harvest[None, :] >= harvest[:, None])
    beaten &= (aw[None, :] < aw[:, None]) | (harvest[None, :] > harvest[:, None])
    return ~beaten.any(axis=1)


def _mean_over_all(values) -> float:
    """The mean over every road, NaN if a run failed (pandas' mean would skip it)."""
    return float(np.mean(values.to_numpy()))


def _best_fixed(fixed, road_class: str, speed: float) -> tuple[dict, dict[str, bool]]:
    """The cell's best fixed load (module docstring; label None if every sweep point failed
    on some road) and which sweep points are on its front."""
    by_load = fixed.groupby("label", sort=False)
    fixed_aw = by_load["weighted_rms_accel"].agg(_mean_over_all).dropna()
    if fixed_aw.empty:
        keys = ("label", "damping_n_s_per_m", "refined_damping_n_s_per_m", "at_sweep_end",
                "weighted_rms_accel", "mean_harvested_power_w")  # fmt: skip
        return {"road_class": road_class, "speed_m_s": speed, **dict.fromkeys(keys),
                "front": []}, {}  # fmt: skip
    fixed_harvest = by_load["mean_harvested_power_w"].agg(_mean_over_all)[fixed_aw.index]
    sweep = by_load["fixed_damping_n_s_per_m"].first()[fixed_aw.index]
    on_front = dict(zip(fixed_aw.index, _front(fixed_aw.to_numpy(), fixed_harvest.to_numpy()),
                        strict=True))  # fmt: skip
    ref_label = fixed_aw.idxmin()
    j = int(np.argmin(fixed_aw.to_numpy()))
    return {
        "road_class": road_class, "speed_m_s": speed, "label": ref_label,
        "damping_n_s_per_m": float(sweep[ref_label]),
        "refined_damping_n_s_per_m": best_damping(sweep.to_numpy(), fixed_aw.to_numpy()),
        "at_sweep_end": j in (0, len(fixed_aw) - 1),
        "weighted_rms_accel": float(fixed_aw[ref_label]),
        "mean_harvested_power_w": float(fixed_harvest[ref_label]),
        "front": [float(sweep[k]) for k, v in on_front.items() if v],
    }, on_front  # fmt: skip


def summarize(runs, spec: BenchmarkSpec):
    """The summary table (module docstring) and the best fixed load of every cell."""
    import pandas as pd

    rows, best = [], []
    labels = list(dict.fromkeys(runs["label"]))
    for (road_class, speed), cell in runs.groupby(["road_class", "speed_m_s"], sort=False):
        cell = cell.set_index("seed")
        reference, on_front = _best_fixed(cell[cell["fixed_damping_n_s_per_m"].notna()],
                                          road_class, speed)  # fmt: skip
        best.append(reference)
        ref_label = reference["label"]
        ref = cell[cell["label"] == ref_label]
        for label in labels:
            runs_of = cell[cell["label"] == label]
            if runs_of.empty:
                continue
            row: dict[str, Any] = {
                "label": label, "controller": runs_of["controller"].iloc[0],
                "road_class": road_class, "speed_m_s": speed, "n_seeds": len(runs_of),
                "failures": int((runs_of["failure_code"] != 0).sum()),
                "fixed_damping_n_s_per_m": runs_of["fixed_damping_n_s_per_m"].iloc[0],
                "best_fixed": ref_label, "on_fixed_front": bool(on_front.get(label, False)),
            }  # fmt: skip
            for name in HEADLINE:
                c = confidence(runs_of[name].to_numpy())
                row[name], row[f"{name}_lo"], row[f"{name}_hi"] = c["mean"], *c["ci95"]
            for name, column, relative in DIFFERENCES:
                other = runs_of[name].to_numpy()
                base = ref.loc[runs_of.index, name].to_numpy() if ref_label else other * np.nan
                if relative:
                    d = paired_change(base, other)
                    row[column], row[f"{column}_ci"] = d["mean_pct"], d["ci95_pct"]
                else:
                    d = paired_difference(base, other)
                    row[column], row[f"{column}_ci"] = d["mean"], d["ci95"]
            rows.append(row)
    return pd.DataFrame(rows), best


def perturbation_table(runs, spec: BenchmarkSpec):
    """Per cell, how the probe's one-ulp road change spread: over its entries' roads, the
    median and largest relative change of a_w and harvest, the largest change of the stop
    hits, the share of roads whose a_w moved by more than the threshold, and whether that
    marks the cell chaotic (any road did). None without a probe."""
    import pandas as pd

    probe = spec.perturbation
    if probe is None:
        return None
    keys = ["label", "road_class", "speed_m_s", "seed"]
    base = runs[runs["road_perturbation_ulp"] == 0].set_index(keys)
    moved = runs[runs["road_perturbation_ulp"] == 1].set_index(keys)
    base = base.loc[moved.index]
    rows = []
    for (road_class, speed), cell in moved.groupby(level=["road_class", "speed_m_s"],
                                                   sort=False):  # fmt: skip
        ref = base.loc[cell.index]
        row: dict[str, Any] = {"road_class": road_class, "speed_m_s": speed,
                               "roads": len(cell)}  # fmt: skip
        for name, column, relative in PROBED:
            change = (cell[name] - ref[name]).abs().to_numpy()
            if relative:
                change = change / ref[name].abs().to_numpy()
                row[f"{column}_change_median"] = float(np.median(change))
            row[f"{column}_change_max"] = float(np.max(change))
        aw = ((cell["weighted_rms_accel"] - ref["weighted_rms_accel"]).abs()
              / ref["weighted_rms_accel"]).to_numpy()  # fmt: skip
        row["roads_over_threshold"] = int(np.count_nonzero(aw > probe.threshold))
        row["chaotic"] = bool(row["roads_over_threshold"] > 0)
        rows.append(row)
    return pd.DataFrame(rows)


def mark_chaotic(summary, perturbation, spec: BenchmarkSpec):
    """The summary with each cell's ``chaotic`` mark and every row's a_w half width (% of its
    mean), and the roads that half width would need to reach the target (t-interval width
    falls as 1/sqrt(roads))."""
    summary = summary.copy()
    aw = summary["weighted_rms_accel"]
    summary["aw_half_width_pct"] = 100.0 * (summary["weighted_rms_accel_hi"] - aw) / aw
    if perturbation is None:
        return summary
    chaotic = {(r.road_class, r.speed_m_s): r.chaotic for r in perturbation.itertuples()}
    cells = zip(summary["road_class"], summary["speed_m_s"], strict=True)
    summary["chaotic"] = [chaotic[cell] for cell in cells]
    target = spec.perturbation.target_half_width_pct
    needed = np.ceil(summary["n_seeds"] * (summary["aw_half_width_pct"] / target) ** 2)
    summary["roads_for_target"] = np.where(summary["aw_half_width_pct"] > target, needed,
                                           summary["n_seeds"])  # fmt: skip
    return summary


def perturbation_markdown(perturbation, summary, spec: BenchmarkSpec) -> str:
    """The probe's table and, in the chaotic cells, the entries whose a_w half width misses
    the target."""
    probe = spec.perturbation
    lines = [
        "## Sensitivity to the last bit\n",
        f"{', '.join(probe.labels)} run again on every road with each elevation sample one "
        f"ulp higher (`perturbation` in the spec). A cell where some road's a_w moved by more "
        f"than {probe.threshold:g} (relative) is chaotic: its per-road numbers are not stable "
        "against any change of arithmetic (another version, a different compiler), only its "
        "statistics are. Changes per road: a_w and harvest relative (median / largest), stop "
        "hits in hits.\n",
        "| class | speed | roads | a_w | harvest | bump hits | rebound hits | roads over | "
        "chaotic |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in perturbation.itertuples():
        lines.append(
            f"| {r.road_class} | {r.speed_m_s:g} m/s | {r.roads} | "
            f"{r.aw_change_median:.1e} / {r.aw_change_max:.1e} | "
            f"{r.harvest_change_median:.1e} / {r.harvest_change_max:.1e} | "
            f"{r.bump_hits_change_max:g} | {r.rebound_hits_change_max:g} | "
            f"{r.roads_over_threshold} | {'yes' if r.chaotic else 'no'} |"
        )
    target = probe.target_half_width_pct
    marked = summary[summary["chaotic"] & (summary["aw_half_width_pct"] > target)]
    lines.append("")
    if marked.empty:
        lines.append(f"In the chaotic cells every entry's a_w is known to ±{target:g} % (95 %).")
    else:
        lines += [f"In the chaotic cells, the entries whose a_w 95 % half width exceeds "
                  f"{target:g} % of the mean, and the roads that would bring it there:\n",
                  "| class | speed | entry | a_w half width | roads | roads needed |",
                  "|---|---:|---|---:|---:|---:|"]  # fmt: skip
        for r in marked.itertuples():
            lines.append(f"| {r.road_class} | {r.speed_m_s:g} m/s | {r.label} | "
                         f"{r.aw_half_width_pct:.1f} % | {r.n_seeds} | "
                         f"{int(r.roads_for_target)} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _entries(summary) -> list[str]:
    """The labels that are not fixed-load sweep points, in table order."""
    entries = summary[summary["fixed_damping_n_s_per_m"].isna()]
    return list(dict.fromkeys(entries["label"]))


# -- Markdown -------------------------------------------------------------------------------
def _pm(value: float, half: float, digits: int = 1, unit: str = "") -> str:
    if not np.isfinite(value):
        return "failed"
    return f"{value:+.{digits}f} ± {half:.{digits}f}{unit}"


def best_fixed_table(best: list[dict], spec: BenchmarkSpec) -> str:
    """Class rows, speed columns: the best sweep load (N s/m at the static stroke), its
    parabola-refined optimum, a_w and harvest."""
    by_cell = {(b["road_class"], b["speed_m_s"]): b for b in best}
    head = "| class | " + " | ".join(f"{v:g} m/s" for v in spec.speeds_m_s) + " |"
    lines = [head, "|---|" + "---:|" * len(spec.speeds_m_s)]
    for road_class in spec.road_classes:
        cells = []
        for speed in spec.speeds_m_s:
            b = by_cell[(road_class, speed)]
            if b["label"] is None:
                cells.append(NO_BEST)
                continue
            edge = " (sweep end)" if b["at_sweep_end"] else ""
            point = b["label"] if b["damping_n_s_per_m"] == 0 else f"{b['damping_n_s_per_m']:g}"
            refined = b["refined_damping_n_s_per_m"]
            if refined != b["damping_n_s_per_m"]:
                point += f" (≈{refined:.0f})"
            cells.append(f"{point}{edge}: {b['weighted_rms_accel']:.3f} m/s², "
                         f"{b['mean_harvested_power_w']:.1f} W")  # fmt: skip
        lines.append(f"| {road_class} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def law_table(summary, label: str, spec: BenchmarkSpec) -> str:
    """One entry against the best fixed load, class rows and speed columns: Δa_w (%),
    Δharvest (W), Δtyre load (%), each mean ± 95 % half width."""
    rows = summary[summary["label"] == label].set_index(["road_class", "speed_m_s"])
    head = "| class | " + " | ".join(f"{v:g} m/s" for v in spec.speeds_m_s) + " |"
    lines = [head, "|---|" + "---:|" * len(spec.speeds_m_s)]
    for road_class in spec.road_classes:
        cells = []
        for speed in spec.speeds_m_s:
            r = rows.loc[(road_class, speed)]
            cells.append(f"a_w {_pm(r['d_aw_pct'], r['d_aw_pct_ci'], unit=' %')}; "
                         f"{_pm(r['d_harvest_w'], r['d_harvest_w_ci'], 2, ' W')}; "
                         f"tyre {_pm(r['d_tyre_pct'], r['d_tyre_pct_ci'], unit=' %')}")  # fmt: skip
        lines.append(f"| {road_class} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cell_table(summary, road_class: str, speed: float) -> str:
    """Every entry of one cell: means with 95 % intervals and the paired differences."""
    rows = summary[(summary["road_class"] == road_class) & (summary["speed_m_s"] == speed)]
    lines = ["| entry | a_w (m/s²) | Δa_w | harvest (W) | Δharvest | tyre load | Δtyre | "
             "max travel (mm) | bump hits | failures |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for _, r in rows.iterrows():
        mark = " (best fixed)" if r["label"] == r["best_fixed"] else ""
        cells = [
            f"{r['label']}{mark}",
            f"{r['weighted_rms_accel']:.4f} [{r['weighted_rms_accel_lo']:.4f}, "
            f"{r['weighted_rms_accel_hi']:.4f}]",
            _pm(r["d_aw_pct"], r["d_aw_pct_ci"], unit=" %"),
            f"{r['mean_harvested_power_w']:.2f}",
            _pm(r["d_harvest_w"], r["d_harvest_w_ci"], 2),
            f"{r['rms_dynamic_tire_load_ratio']:.4f}",
            _pm(r["d_tyre_pct"], r["d_tyre_pct_ci"], unit=" %"),
            f"{1e3 * r['max_suspension_travel']:.1f}",
            f"{r['bump_stop_hits']:.1f}",
            f"{r['failures']}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def speed_table(summary, spec: BenchmarkSpec, speed: float) -> str:
    """Every entry against each class's best fixed load at one speed, entry rows and class
    columns: Δa_w (%) / Δharvest (W) / Δtyre load (%), paired means (the intervals are in
    the per-entry tables)."""
    head = "| entry | " + " | ".join(f"class {c}" for c in spec.road_classes) + " |"
    lines = [head, "|---|" + "---:|" * len(spec.road_classes)]
    rows = summary[summary["speed_m_s"] == speed].set_index(["label", "road_class"])
    for label in _entries(summary):
        cells = []
        for road_class in spec.road_classes:
            r = rows.loc[(label, road_class)]
            if not np.isfinite(r["d_aw_pct"]):
                cells.append("failed")
                continue
            cells.append(f"{r['d_aw_pct']:+.1f} / {r['d_harvest_w']:+.1f} / "
                         f"{r['d_tyre_pct']:+.1f}")  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def readme_tables(out_dir: Path) -> str:
    """The tables a study's README quotes, rebuilt from its result set (``summary.csv``,
    ``provenance.json``): the best fixed load per cell and, per speed, every entry against
    it. A test compares them with the README's copy."""
    import json

    import pandas as pd

    out_dir = Path(out_dir)
    summary = pd.read_csv(out_dir / "summary.csv")
    meta = json.loads((out_dir / "provenance.json").read_text())
    spec = BenchmarkSpec.model_validate(
        {k: v for k, v in meta["config"].items() if k in BenchmarkSpec.model_fields}
    )
    parts = ["Best fixed load per cell (N s/m at the static stroke; ≈ its refined optimum where "
             "that differs): a_w, harvest.\n",
             best_fixed_table(meta["best_fixed_load"], spec) + "\n"]  # fmt: skip
    for speed in spec.speeds_m_s:
        parts += [f"At {speed:g} m/s, against each class's best fixed load: Δa_w (%) / "
                  "Δharvest (W) / Δtyre load (%), paired means over the roads.\n",
                  speed_table(summary, spec, speed) + "\n"]  # fmt: skip
    return "\n".join(parts)


def _changes(spec) -> str:
    items = ", ".join(f"{k} {v:g}" for k, v in spec.vehicle_overrides.items())
    return f" with {items}" if items else ""


def summary_markdown(summary, best: list[dict], spec: BenchmarkSpec, meta: dict,
                     perturbation=None) -> str:  # fmt: skip
    laws = _entries(summary)
    seeds = f"{spec.seeds[0]}-{spec.seeds[-1]}" if list(spec.seeds) == list(
        range(spec.seeds[0], spec.seeds[-1] + 1)) else ", ".join(map(str, spec.seeds))  # fmt: skip
    parts = [
        f"# {spec.name}: results\n",
        f"{spec.question}\n",
        f"RSA preset `{spec.rsa_preset}` on corner `{spec.vehicle}`{_changes(spec)}; road seeds "
        f"{seeds} "
        f"(simulate's) of every class; {spec.duration_s:g} s per road after {spec.warmup_s:g} s "
        "of warm-up. Means with 95 % t-intervals over the roads; differences paired on the "
        "same roads against the cell's best fixed load (least mean a_w of the sweep; loads "
        "named by their damping at the static stroke, N s/m). Generated by `regen-suspension "
        "benchmark`; the numbers are in `summary.csv`, the runs in `runs.csv`.\n",
        "## Best fixed load per cell\n",
        "Sweep point (≈ its parabola-refined optimum in log damping where that differs): a_w, "
        "harvest.\n",
        best_fixed_table(best, spec) + "\n",
        "## Each entry against the best fixed load\n",
        "Paired differences, mean ± 95 % half width: a_w (%), harvest (W), dynamic tyre load "
        "(%). Negative a_w and tyre load are better; positive harvest is better.\n",
    ]
    for label in laws:
        parts += [f"### {label}\n", law_table(summary, label, spec) + "\n"]
    parts.append("## Every cell\n")
    for road_class, speed in spec.cells:
        parts += [f"### Class {road_class} at {speed:g} m/s\n",
                  cell_table(summary, road_class, speed) + "\n"]  # fmt: skip
    if perturbation is not None:
        parts.append(perturbation_markdown(perturbation, summary, spec))
    parts.append(f"_regen-suspension {meta['version']}, commit {meta['git_commit']}._\n")
    return "\n".join(parts)


# -- figures --------------------------------------------------------------------------------
def _figure_bytes(fig, meta: dict) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    description = f"regen-suspension {meta['version']}, commit {meta['git_commit']}"
    fig.savefig(buffer, format="png", dpi=110, metadata={"Description": description})
    plt.close(fig)
    return buffer.getvalue()


def _scatter_grid(summary, spec: BenchmarkSpec, x: str, x_label: str, meta: dict) -> bytes:
    """a_w against ``x`` per cell (speed rows, class columns): the fixed-load sweep as a line
    (front points filled), every other entry as a point with its 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_r, n_c = len(spec.speeds_m_s), len(spec.road_classes)
    fig, axes = plt.subplots(n_r, n_c, figsize=(3.4 * n_c, 3.0 * n_r), squeeze=False)
    entries = _entries(summary)
    # a colour and a marker per entry: more entries than a palette has colours stay distinct
    palette, markers = plt.cm.tab10.colors, "os^DvPX*<>"
    style = {label: (palette[k % 10], markers[(k // 10 + k) % len(markers)])
             for k, label in enumerate(entries)}  # fmt: skip
    for i, speed in enumerate(spec.speeds_m_s):
        for j, road_class in enumerate(spec.road_classes):
            ax = axes[i, j]
            cell = summary[(summary["road_class"] == road_class) & (summary["speed_m_s"] == speed)]
            fixed = cell[cell["fixed_damping_n_s_per_m"].notna()]
            ax.plot(fixed[x], fixed["weighted_rms_accel"], "-", color="0.5", lw=1,
                    label="fixed loads")  # fmt: skip
            front = fixed[fixed["on_fixed_front"]]
            ax.plot(front[x], front["weighted_rms_accel"], "o", color="0.3", ms=3)
            for _, r in cell[cell["fixed_damping_n_s_per_m"].isna()].iterrows():
                ax.errorbar(r[x], r["weighted_rms_accel"],
                            xerr=[[r[x] - r[f"{x}_lo"]], [r[f"{x}_hi"] - r[x]]],
                            yerr=[[r["weighted_rms_accel"] - r["weighted_rms_accel_lo"]],
                                  [r["weighted_rms_accel_hi"] - r["weighted_rms_accel"]]],
                            fmt=style[r["label"]][1], ms=4, color=style[r["label"]][0],
                            label=r["label"])  # fmt: skip
            ax.set_title(f"class {road_class}, {speed:g} m/s", fontsize=9)
            ax.tick_params(labelsize=7)
            if i == n_r - 1:
                ax.set_xlabel(x_label, fontsize=8)
            if j == 0:
                ax.set_ylabel("a_w (m/s²)", fontsize=8)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(6, len(names)), fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _figure_bytes(fig, meta)


def bars_png(summary, spec: BenchmarkSpec, meta: dict) -> bytes:
    """Per class: every entry's paired a_w change (%) against the best fixed load, one bar
    per speed, with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    entries = _entries(summary)
    n_c = len(spec.road_classes)
    fig, axes = plt.subplots(1, n_c, figsize=(3.2 * n_c, 3.6), squeeze=False, sharey=True)
    width = 0.8 / len(spec.speeds_m_s)
    for j, road_class in enumerate(spec.road_classes):
        ax = axes[0, j]
        for k, speed in enumerate(spec.speeds_m_s):
            rows = summary[(summary["road_class"] == road_class)
                           & (summary["speed_m_s"] == speed)].set_index("label")  # fmt: skip
            values = rows.loc[entries, "d_aw_pct"].to_numpy()
            errors = rows.loc[entries, "d_aw_pct_ci"].to_numpy()
            ax.bar(np.arange(len(entries)) + (k - (len(spec.speeds_m_s) - 1) / 2) * width, values,
                   width, yerr=errors, label=f"{speed:g} m/s", capsize=2)  # fmt: skip
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(np.arange(len(entries)), entries, rotation=70, fontsize=7)
        ax.set_title(f"class {road_class}", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    axes[0, 0].set_ylabel("a_w vs best fixed load (%)", fontsize=8)
    axes[0, -1].legend(fontsize=7)
    fig.tight_layout()
    return _figure_bytes(fig, meta)


def traces_png(trace_data: dict[str, dict], spec: BenchmarkSpec, meta: dict) -> bytes:
    """Body acceleration, absorber deflection, load resistance and harvested power against
    time for the traced entries on one road."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    channels = (("body_accel_m_s2", "body accel. (m/s²)", 1.0),
                ("deflection_m", "deflection (mm)", 1e3),
                ("load_resistance_ohm", "load (Ω)", 1.0),
                ("harvested_power_w", "harvested (W)", 1.0))  # fmt: skip
    fig, axes = plt.subplots(len(channels), 1, figsize=(8, 8), sharex=True)
    for label, data in trace_data.items():
        for ax, (name, _, scale) in zip(axes, channels, strict=True):
            ax.plot(data["time_s"], scale * data[name], lw=0.8, label=label)
    for ax, (_, title, _) in zip(axes, channels, strict=True):
        ax.set_ylabel(title, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[2].set_yscale("log")
    axes[-1].set_xlabel("time into the window (s)", fontsize=8)
    axes[0].legend(fontsize=7, ncol=3)
    t = spec.trace
    if t is not None:
        axes[0].set_title(f"class {t.road_class}, {t.speed_m_s:g} m/s, road seed {t.seed}",
                          fontsize=9)  # fmt: skip
    fig.tight_layout()
    return _figure_bytes(fig, meta)


# -- the result set -------------------------------------------------------------------------
def _parquet(frame, meta: dict) -> bytes:
    frame = frame.copy()
    frame.attrs = {"provenance": dumps(meta)}
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    return buffer.getvalue()


def write_results(runs, spec: BenchmarkSpec, out_dir: Path) -> dict[str, Any]:
    """Summarize ``runs``, draw the figures and replace the result set in ``out_dir`` as a
    whole (the spec, README and saved units are kept). Returns the summary and best loads."""
    perturbation = perturbation_table(runs, spec)
    runs = runs[runs["road_perturbation_ulp"] == 0].reset_index(drop=True)
    summary, best = summarize(runs, spec)
    summary = mark_chaotic(summary, perturbation, spec)
    meta = benchmark_provenance(spec)
    best_by_cell = {(b["road_class"], b["speed_m_s"]): b["label"] for b in best}
    trace_data = traces(spec, best_by_cell)
    files: dict[str, str | bytes] = {
        "runs.parquet": _parquet(runs, meta),
        "runs.csv": runs.to_csv(index=False),
        "summary.parquet": _parquet(summary, meta),
        "summary.csv": summary.to_csv(index=False),
        "summary.md": summary_markdown(summary, best, spec, meta, perturbation),
        "provenance.json": dumps({**meta, "best_fixed_load": best}),
        "aw_vs_harvest.png": _scatter_grid(summary, spec, "mean_harvested_power_w",
                                           "harvested power (W)", meta),
        "aw_vs_tyre_load.png": _scatter_grid(summary, spec, "rms_dynamic_tire_load_ratio",
                                             "rms dynamic tyre load / static", meta),
        "bars.png": bars_png(summary, spec, meta),
    }  # fmt: skip
    if trace_data:
        files["traces.png"] = traces_png(trace_data, spec, meta)
    if perturbation is not None:
        files["perturbation.csv"] = perturbation.to_csv(index=False)
    with replaced_folder(Path(out_dir), OUTPUTS) as staging:
        for name, data in files.items():
            write_atomic(staging / name, data)
    return {"summary": summary, "best_fixed_load": best}
