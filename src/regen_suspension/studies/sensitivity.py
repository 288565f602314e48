"""How the v1 RSA's conclusions move with its uncertain parameters (issue 8, item 6).

On classes B-D at 20 m/s, the v1 preset on its corner (``vehicle_v1`` on ``passenger_v1``) and
one variant per uncertain parameter: each variant changes one parameter and runs on the same
roads (paired), at a fixed-load sweep of wheel dampings (N s/m at mid-stroke, mapped to loads
by each variant's own LoadMap) that includes the nominal 400 N s/m. Reported per class: a_w,
net harvest (battery power) and the rms dynamic tyre load at the nominal load, as relative
changes against the baseline with 95 % confidence intervals over the roads (t, paired), and the
best fixed load (the damping of least a_w, by a parabola in log damping through the best sweep
point and its neighbours) with its harvest.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import dumps, provenance, replaced_folder, write_atomic
from ..designs.load_map import LoadMap
from ..designs.presets import (
    DRAG_FRACTION_OF_RATED,
    DRAG_VISCOUS_SHARE,
    MOUNT_STIFFNESS_N_PER_M,
    TYRE_DAMPING_N_S_PER_M,
    V1_NOMINAL_DAMPING_N_S_PER_M,
    VEHICLES,
    RsaPreset,
    vehicle_rsa_v1,
)
from ..metrics.energy import energy_metrics_from_sums
from ..metrics.ride import ride_metrics_from_sums
from ..models.gears import EpicyclicGear
from ..models.quarter_car import QuarterCar
from ..models.road import IsoRoad
from ..simulation.simulator import QuarterCarSimulator
from .statistics import best_damping, paired_change

CLASSES = ("B", "C", "D")
SPEED_M_S = 20.0
#: the fixed-load sweep (N s/m at the wheel, mid-stroke); it includes the preset's nominal load
DAMPINGS_N_S_PER_M = (50.0, 100.0, 170.0, 250.0, 400.0, 700.0, 1200.0, 2000.0, 3000.0)
NOMINAL_DAMPING_N_S_PER_M = V1_NOMINAL_DAMPING_N_S_PER_M
#: road seeds: numpy SeedSequence entropy [ROAD_STREAM, class index, road index]
ROAD_STREAM = 80
OUTPUT_FILES = ("README.md", "results.json", "tornado.png")
METRICS = ("weighted_rms_accel", "mean_harvested_power_w", "rms_dynamic_tire_load_ratio")


@dataclass(frozen=True)
class Parameter:
    """One uncertain parameter: its name, unit, baseline value and the values swept."""

    name: str
    unit: str
    baseline: float
    values: tuple[float, ...]
    apply: Callable[[RsaPreset, QuarterCar, float], tuple[RsaPreset, QuarterCar]]


def _absorber(preset: RsaPreset, **update) -> RsaPreset:
    return replace(preset, absorber=preset.absorber.model_copy(update=update))


def _generator(preset: RsaPreset, **update) -> RsaPreset:
    return _absorber(preset, generator=preset.absorber.generator.model_copy(update=update))


def _converter(preset: RsaPreset, **update) -> RsaPreset:
    converter = preset.absorber.generator.converter.model_copy(update=update)
    return _generator(preset, converter=converter)


def _stages(preset: RsaPreset, update: Callable) -> RsaPreset:
    gear = preset.absorber.gear
    stages = tuple(stage.model_copy(update=update(stage)) for stage in gear.stages)
    return _absorber(preset, gear=EpicyclicGear(stages=stages, loss_model=gear.loss_model))


def _rotor(preset, vehicle, factor):
    return _absorber(
        preset, rotor_inertia_kg_m2=factor * preset.absorber.rotor_inertia_kg_m2
    ), vehicle


def _stage_efficiency(preset, vehicle, catalogue):
    """The catalogue efficiency at rating: 1/η_m = 1/η_cat - T_0/T_N (the drag kept)."""
    mesh = 1.0 / (1.0 / catalogue - DRAG_FRACTION_OF_RATED)
    return _stages(preset, lambda stage: {"efficiency": mesh}), vehicle


def _drag(preset, vehicle, fraction):
    """The drag scaled to ``fraction`` of the fast-shaft rated torque (the mesh kept)."""
    k = fraction / DRAG_FRACTION_OF_RATED

    def update(stage):
        return {"drag_torque_nm": k * stage.drag_torque_nm,
                "drag_viscous_n_m_s": k * stage.drag_viscous_n_m_s}  # fmt: skip

    return _stages(preset, update), vehicle


def _viscous_share(preset, vehicle, share):
    def update(stage):
        total = stage.drag_torque_nm / (1.0 - DRAG_VISCOUS_SHARE)  # at the reference speed
        viscous_per_share = stage.drag_viscous_n_m_s / DRAG_VISCOUS_SHARE
        return {"drag_torque_nm": (1.0 - share) * total,
                "drag_viscous_n_m_s": share * viscous_per_share}  # fmt: skip

    return _stages(preset, update), vehicle


def _converter_losses(preset, vehicle, factor):
    conv = preset.absorber.generator.converter
    return _converter(preset, standby_power_w=factor * conv.standby_power_w,
                      conduction_resistance_ohm=factor * conv.conduction_resistance_ohm,
                      switching_loss_v=factor * conv.switching_loss_v), vehicle  # fmt: skip


def _threshold(preset, vehicle, volts):
    return _converter(preset, minimum_input_voltage_v=volts), vehicle


def _tyre_damping(preset, vehicle, damping):
    return preset, vehicle.model_copy(update={"tire_damping_n_s_per_m": damping})


def _mount_stiffness(preset, vehicle, stiffness):
    """The mount's stiffness (inf: rigid, no mount), its damping at the same loss factor."""
    if math.isinf(stiffness):
        return preset, vehicle.model_copy(update={"top_mount": None})
    mount = vehicle.top_mount
    damping = mount.damping_n_s_per_m * math.sqrt(stiffness / mount.stiffness_n_per_m)
    update = {"stiffness_n_per_m": stiffness, "damping_n_s_per_m": damping}
    return preset, vehicle.model_copy(update={"top_mount": mount.model_copy(update=update)})


def _winding(preset, vehicle, factor):
    r_a = preset.absorber.generator.armature_resistance_ohm
    return _generator(preset, armature_resistance_ohm=factor * r_a), vehicle


PARAMETERS = (
    Parameter("rotor inertia", "x datasheet", 1.0, (0.5, 2.0, 5.0), _rotor),
    Parameter("stage efficiency at rating", "", 0.97, (0.80, 0.90), _stage_efficiency),
    Parameter("gear drag", "of rated torque", DRAG_FRACTION_OF_RATED, (0.0, 0.066), _drag),
    Parameter("drag viscous share", "", DRAG_VISCOUS_SHARE, (0.0, 1.0), _viscous_share),
    Parameter("converter losses", "x design", 1.0, (0.0, 2.0), _converter_losses),
    Parameter("minimum input voltage", "V", 0.5, (0.0, 2.0, 5.0), _threshold),
    Parameter("tyre damping", "N s/m", TYRE_DAMPING_N_S_PER_M, (0.0, 150.0, 250.0), _tyre_damping),
    Parameter("winding resistance", "x 20 °C", 1.0, (1.24,), _winding),
    # inf: rigid (written "rigid", value null, in the outputs: JSON has no infinity)
    Parameter(
        "mount stiffness",
        "N/m",
        MOUNT_STIFFNESS_N_PER_M,
        (0.5e6, 1e6, 5e6, math.inf),
        _mount_stiffness,
    ),
)


def _roads(duration_s: float, seeds: int) -> list:
    length = SPEED_M_S * (duration_s + 1.0)
    return [
        IsoRoad(road_class=c).profile(length, np.random.default_rng([ROAD_STREAM, k, s]))
        for k, c in enumerate(CLASSES)
        for s in range(seeds)
    ]


def run_case(preset: RsaPreset, vehicle: QuarterCar, roads: list, duration_s: float) -> dict:
    """Metrics (road x damping) for one variant: arrays of shape (classes, seeds, dampings)."""
    loads = LoadMap.of(preset).load_resistance_ohm(np.array(DAMPINGS_N_S_PER_M))
    n_d = len(DAMPINGS_N_S_PER_M)
    sim = QuarterCarSimulator(preset.absorber, vehicle=vehicle, installation=preset.installation,
                              battery=preset.battery)  # fmt: skip
    sim.reset([road for road in roads for _ in range(n_d)], SPEED_M_S)
    sums, _ = sim.run(duration_s, np.tile(loads, len(roads)))
    metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
    shape = (len(CLASSES), len(roads) // len(CLASSES), n_d)
    out = {name: np.asarray(metrics[name]).reshape(shape) for name in METRICS}
    out["energy_balance_error"] = np.asarray(metrics["energy_balance_error"]).reshape(shape)
    out["loads_ohm"] = loads
    return out


def summarize(base: dict, case: dict) -> list[dict[str, Any]]:
    nominal = DAMPINGS_N_S_PER_M.index(NOMINAL_DAMPING_N_S_PER_M)
    damping = np.array(DAMPINGS_N_S_PER_M)
    rows = []
    for k, road_class in enumerate(CLASSES):
        row: dict[str, Any] = {"road_class": road_class}
        for name in METRICS:
            value = case[name][k, :, nominal]
            row[name] = float(value.mean())
            row[f"{name}_change"] = paired_change(base[name][k, :, nominal], value)
        mean_aw = case["weighted_rms_accel"][k].mean(axis=0)
        row["best_damping_n_s_per_m"] = best_damping(damping, mean_aw)
        j = int(np.argmin(mean_aw))
        # at an end of the sweep the best load lies at or beyond it, not at a found optimum
        row["best_at_sweep_end"] = j in (0, len(damping) - 1)
        row["harvest_at_best_sweep_point_w"] = float(case["mean_harvested_power_w"][k, :, j].mean())
        row["worst_ledger_error"] = float(case["energy_balance_error"][k].max())
        rows.append(row)
    return rows


def run_sensitivity(duration_s: float = 60.0, seeds: int = 4, progress=None) -> dict[str, Any]:
    """The baseline and every variant on the same roads; ``progress(label)`` per case."""
    roads = _roads(duration_s, seeds)
    preset, vehicle = vehicle_rsa_v1(), VEHICLES["passenger_v1"]
    base = run_case(preset, vehicle, roads, duration_s)
    cases = [{"parameter": "baseline", "value": None, "rows": summarize(base, base)}]
    for parameter in PARAMETERS:
        for value in parameter.values:
            if progress:
                progress(f"{parameter.name} = {value:g}")
            variant = parameter.apply(preset, vehicle, value)
            result = run_case(*variant, roads, duration_s)
            stored = None if math.isinf(value) else value
            cases.append({"parameter": parameter.name, "value": stored,
                          "rows": summarize(base, result)})  # fmt: skip
    return {
        "classes": CLASSES,
        "speed_m_s": SPEED_M_S,
        "duration_s": duration_s,
        "roads_per_class": seeds,
        "road_seeds": f"numpy default_rng([{ROAD_STREAM}, class index, road index])",
        "dampings_n_s_per_m": DAMPINGS_N_S_PER_M,
        "parameters": [
            {
                "name": p.name,
                "unit": p.unit,
                "baseline": p.baseline,
                "values": [None if math.isinf(v) else v for v in p.values],
            }
            for p in PARAMETERS
        ],
        "cases": cases,
    }


# -- the report ----------------------------------------------------------------------------------
def spans(result: dict[str, Any], road_class: str, metric: str) -> list[tuple[str, float, float]]:
    """Per parameter, the (lowest, highest) mean relative change (%) of ``metric`` over its
    values on ``road_class``, largest span first: the tornado's bars."""
    out: dict[str, list[float]] = {}
    for case in result["cases"][1:]:
        row = next(r for r in case["rows"] if r["road_class"] == road_class)
        out.setdefault(case["parameter"], [0.0]).append(row[f"{metric}_change"]["mean_pct"])
    bars = [(name, min(v), max(v)) for name, v in out.items()]
    return sorted(bars, key=lambda bar: bar[2] - bar[1], reverse=True)


def _label(case: dict[str, Any], units: dict[str, str]) -> str:
    if case["parameter"] == "baseline":
        return "baseline (v1)"
    if case["value"] is None:
        return f"{case['parameter']} rigid"
    unit = units[case["parameter"]]
    return f"{case['parameter']} {case['value']:g}" + (f" {unit}" if unit else "")


def sensitivity_markdown(result: dict[str, Any]) -> str:
    units = {p["name"]: p["unit"] for p in result["parameters"]}
    base = {p["name"]: p["baseline"] for p in result["parameters"]}
    lines = [
        "# Sensitivity of the v1 RSA to its uncertain parameters",
        "",
        f"`regen-suspension sensitivity` (`src/regen_suspension/studies/sensitivity.py`): "
        f"preset `vehicle_v1` on `passenger_v1`, classes {', '.join(result['classes'])} at "
        f"{result['speed_m_s']:g} m/s, {result['roads_per_class']} roads x "
        f"{result['duration_s']:g} s per class (seeds {result['road_seeds']}), each variant "
        "changing one parameter on the same roads. Changes are paired on the roads against the "
        "baseline, mean and 95 % t-interval over the roads, at the nominal "
        f"{NOMINAL_DAMPING_N_S_PER_M:g} N s/m. Best "
        "fixed load: the wheel damping of least a_w over the sweep (<= or >= where it is the "
        "sweep's end) "
        f"{', '.join(f'{d:g}' for d in result['dampings_n_s_per_m'])} N s/m (mid-stroke), "
        "parabola in log damping. Harvest: net battery power. Baselines: "
        + ", ".join(
            f"{name} {value:g}" + (f" {units[name]}" if units[name] else "")
            for name, value in base.items()
        )
        + ".",
        "",
        "## What decides the conclusions",
        "",
    ]
    for metric, title in (("weighted_rms_accel", "a_w"), ("mean_harvested_power_w", "harvest")):
        for road_class in result["classes"]:
            bars = spans(result, road_class, metric)
            top = "; ".join(f"{n} {lo:+.1f} to {hi:+.1f} %" for n, lo, hi in bars[:3])
            lines.append(f"- {title}, class {road_class}: {top}")
    lines += ["", "## All cases", ""]
    damping_min = min(result["dampings_n_s_per_m"])
    lines.append(
        "| case | class | a_w (m/s²) | change (%) | harvest (W) | change (%) "
        "| tyre load (rms/static) | change (%) | best damping (N s/m) | harvest there (W) |"
    )
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for case in result["cases"]:
        for row in case["rows"]:
            cells = []
            for name in METRICS:
                c = row[f"{name}_change"]
                cells += [f"{row[name]:.4g}", f"{c['mean_pct']:+.2f} ± {c['ci95_pct']:.2f}"]
            best = f"{row['best_damping_n_s_per_m']:.0f}"
            if row["best_at_sweep_end"]:
                best = ("<= " if row["best_damping_n_s_per_m"] == damping_min else ">= ") + best
            lines.append(
                f"| {_label(case, units)} | {row['road_class']} | "
                + " | ".join(cells)
                + f" | {best} | {row['harvest_at_best_sweep_point_w']:.3g} |"
            )
    worst = max(r["worst_ledger_error"] for case in result["cases"] for r in case["rows"])
    lines += ["", f"Worst energy-ledger error of any run: {worst:.2g}.", ""]
    return "\n".join(lines)


def tornado_png(result: dict[str, Any], road_class: str = "C") -> bytes:
    """Two panels (a_w, harvest) of bars from each parameter's lowest to highest change."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 5))
    FigureCanvasAgg(fig)
    for ax, (metric, title) in zip(
        fig.subplots(1, 2, sharey=False),
        (("weighted_rms_accel", "a_w"), ("mean_harvested_power_w", "net harvest")),
        strict=True,
    ):
        bars = spans(result, road_class, metric)[::-1]
        y = np.arange(len(bars))
        ax.barh(y, [hi - lo for _, lo, hi in bars], left=[lo for _, lo, _ in bars])
        ax.set_yticks(y, [name for name, _, _ in bars])
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel(f"change of {title} against v1 (%)")
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(f"v1 RSA, class {road_class} at {result['speed_m_s']:g} m/s, nominal load")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def write_outputs(result: dict[str, Any], out_dir: Path) -> list[Path]:
    """Replace README.md, results.json and tornado.png in ``out_dir`` as a set."""
    config = {k: v for k, v in result.items() if k != "cases"}
    meta = provenance(config)
    footer = f"\n_regen-suspension {meta['version']}, commit {meta['git_commit']}._\n"
    out_dir = Path(out_dir)
    with replaced_folder(out_dir, OUTPUT_FILES) as staging:
        write_atomic(staging / "README.md", sensitivity_markdown(result) + footer)
        write_atomic(staging / "results.json", dumps({"sensitivity": result, "provenance": meta}))
        write_atomic(staging / "tornado.png", tornado_png(result))
    return [out_dir / name for name in OUTPUT_FILES]
