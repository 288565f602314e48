"""Files of the paper reproduction: redrawn figures (PNG), the comparison table (CSV, Markdown)
and the full results (JSON). Every file records the config, package version and git commit."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..common.provenance import dumps, provenance, replaced_folder, write_atomic
from .paper import FIGURE_DESCRIPTIONS, PUBLISHED, Reproduction, SinusoidRun, SweepResult

MODEL_STYLE = {"paper": ("tab:red", "paper model"), "physical": ("tab:blue", "physical model")}


def deviation_pct(value: float, published: float) -> float:
    return 100.0 * (value - published) / abs(published)


def json_report(rep: Reproduction) -> dict[str, Any]:
    """The CLI's ``--json`` document."""
    return {"figures": rep.figures_table(), "physical": rep.physical_block}


def full_results(rep: Reproduction) -> dict[str, Any]:
    """Everything, for ``results.json``: the JSON report, the sweeps and provenance."""
    return {
        **json_report(rep),
        "sweep": {
            "paper_mode": rep.paper_sweep.as_dict(),
            "physical": rep.physical_sweep.as_dict(),
        },
        "provenance": provenance(_config(rep)),
    }


def _config(rep: Reproduction) -> dict[str, Any]:
    return {
        "test": rep.config.model_dump(mode="json"),
        "paper_absorber": rep.paper_absorber.model_dump(mode="json"),
        "physical_absorber": rep.physical_absorber.model_dump(mode="json"),
    }


def _table_rows(rep: Reproduction) -> list[dict[str, Any]]:
    rows = []
    for name, entry in rep.figures_table().items():
        rows.append(
            {
                "figure": name,
                "description": FIGURE_DESCRIPTIONS[name],
                "published": entry["published"],
                "paper_mode": entry["paper_mode"],
                "paper_deviation_pct": deviation_pct(entry["paper_mode"], entry["published"]),
                "physical": entry["physical"],
                "physical_deviation_pct": deviation_pct(entry["physical"], entry["published"]),
            }
        )
    return rows


def _provenance_line() -> str:
    meta = provenance(None)
    return f"regen-suspension {meta['version']}, commit {meta['git_commit']}"


def table_csv(rep: Reproduction) -> str:
    buffer = io.StringIO()
    buffer.write(f"# {_provenance_line()}; config in results.json\n")
    rows = _table_rows(rep)
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def table_markdown(rep: Reproduction) -> str:
    lines = [
        "| figure | published | paper mode | deviation | physical | deviation |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in _table_rows(rep):
        lines.append(
            f"| {row['description']} | {row['published']:.4g} | {row['paper_mode']:.4g} | "
            f"{row['paper_deviation_pct']:+.2f} % | {row['physical']:.4g} | "
            f"{row['physical_deviation_pct']:+.1f} % |"
        )
    block = rep.physical_block
    lines += [
        "",
        f"Physical model: gear ratio {block['gear_ratio']:.4f}, J_tot "
        f"{block['total_inertia_kg_m2']:.5g} kg m^2, reflected mass at mid-stroke "
        f"{block['reflected_mass_mid_stroke_kg']:.4g} kg, g(0) "
        f"{block['transmission_mid_stroke_rad_per_m']:.4g} rad/m, max generator speed "
        f"{block['max_generator_speed_rad_s']:.4g} rad/s, energy balance error "
        f"{block['energy_balance_error']:.2e} over one cycle.",
        "",
        f"_{_provenance_line()}; config in results.json._",
        "",
    ]
    return "\n".join(lines)


# -- figures ----------------------------------------------------------------------------------
def _runs(rep: Reproduction) -> dict[str, SinusoidRun]:
    return {"paper": rep.paper_run, "physical": rep.physical_run}


def _figure(**kwargs) -> Figure:
    """A figure on its own Agg canvas: pyplot and the global backend are never touched."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path, rep: Reproduction) -> None:
    buffer = io.BytesIO()
    fig.savefig(
        buffer,
        format="png",
        dpi=110,
        metadata={"Software": _provenance_line(), "Comment": dumps(_config(rep))},
    )
    write_atomic(path, buffer.getvalue())


def fig6_force(rep: Reproduction, path: Path) -> None:
    """Fig. 6: total force against time, velocity and displacement."""
    fig = _figure(figsize=(14, 4.2))
    axes = fig.subplots(1, 3)
    for name, run in _runs(rep).items():
        color, label = MODEL_STYLE[name]
        force = run.output.force_n
        axes[0].plot(run.time_s, force, color=color, label=label)
        axes[1].plot(run.velocity_m_s, force, color=color, label=label)
        axes[2].plot(1e3 * run.stroke_m, force, color=color, label=label)
    axes[0].set_xlabel("time (s)")
    axes[1].set_xlabel("upper-plate velocity x' (m/s)")
    axes[2].set_xlabel("stroke x (mm)")
    for ax, title in zip(axes, ("a  time", "b  velocity", "c  displacement"), strict=True):
        ax.set_ylabel("total force (N)")
        ax.set_title(title, loc="left")
        ax.grid(alpha=0.3)
    axes[0].plot(
        [PUBLISHED["peak_time_s"]], [PUBLISHED["peak_force_n"]], "k*", ms=10, label="published peak"
    )
    axes[0].legend()
    fig.suptitle(
        f"Total damping force, A = {rep.config.amplitude_m} m, "
        f"f = {rep.config.frequency_hz} Hz (paper Fig. 6)"
    )
    fig.tight_layout()
    _save(fig, path, rep)


def _two_models(rep: Reproduction, path: Path, series, ylabel: str, title: str) -> None:
    """One panel per model, time on x; ``series`` is (AbsorberOutput attribute, colour,
    label); an all-zero series (no friction in the paper model) is left out."""
    fig = _figure(figsize=(12, 4.2))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (name, run) in zip(axes, _runs(rep).items(), strict=True):
        for attribute, color, label in series:
            values = getattr(run.output, attribute)
            if np.any(values):
                ax.plot(run.time_s, values, color=color, label=label)
        ax.set_title(MODEL_STYLE[name][1], loc="left")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_ylabel(ylabel)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path, rep)


def fig7_components(rep: Reproduction, path: Path) -> None:
    """Fig. 7: mechanical (inertial), electrical (and friction) force over time."""
    series = [("mechanical_force_n", "tab:red", "mechanical"),
              ("generator_force_n", "tab:blue", "electrical"),
              ("friction_force_n", "0.5", "friction")]  # fmt: skip
    _two_models(rep, path, series, "force (N)", "Mechanical and electrical force (paper Fig. 7)")


def fig8_power(rep: Reproduction, path: Path) -> None:
    """Fig. 8: mechanical (input) and regenerative power over time."""
    series = [("input_power_w", "tab:blue", "mechanical (input)"),
              ("harvested_power_w", "tab:red", "regenerative")]  # fmt: skip
    _two_models(rep, path, series, "power (W)", "Mechanical and regenerative power (paper Fig. 8)")


def _surface(ax: Axes, sweep: SweepResult, values: np.ndarray, label: str) -> None:
    freq, amp = np.meshgrid(sweep.frequencies_hz, 1e3 * sweep.amplitudes_m)
    mesh = ax.pcolormesh(freq, amp, values, shading="gouraud", cmap="viridis")
    if np.ptp(values) > 1e-6 * np.abs(values).max():  # no contours on a flat surface
        contours = ax.contour(freq, amp, values, colors="w", linewidths=0.6)
        ax.clabel(contours, fontsize=7, fmt="%.3g")
    ax.figure.colorbar(mesh, ax=ax, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (mm)")


def _sweep_figure(
    rep: Reproduction, path: Path, quantities: list[tuple[str, str]], title: str
) -> None:
    sweeps = {"paper": rep.paper_sweep, "physical": rep.physical_sweep}
    fig = _figure(figsize=(5 * len(quantities), 8.4))
    axes = fig.subplots(2, len(quantities), squeeze=False)
    for row, (name, sweep) in enumerate(sweeps.items()):
        for col, (field, label) in enumerate(quantities):
            ax = axes[row, col]
            _surface(ax, sweep, getattr(sweep, field), label)
            ax.set_title(f"{MODEL_STYLE[name][1]}: {label}", loc="left", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path, rep)


def fig9_sweep_force(rep: Reproduction, path: Path) -> None:
    _sweep_figure(
        rep,
        path,
        [
            ("peak_force_n", "peak force (N)"),
            ("mech_share_pct", "mechanical share (%)"),
            ("elec_share_pct", "electrical share (%)"),
        ],
        "Peak force and its shares over amplitude and frequency (paper Fig. 9)",
    )


def fig10_sweep_energy(rep: Reproduction, path: Path) -> None:
    _sweep_figure(
        rep,
        path,
        [
            ("max_regen_power_w", "peak regenerative power (W)"),
            ("efficiency_pct", "efficiency, ratio of peaks (%)"),
            ("cycle_efficiency_pct", "cycle energy efficiency (%)"),
        ],
        "Harvested power and efficiency over amplitude and frequency (paper Fig. 10)",
    )


FIGURES = {
    "fig6_force.png": fig6_force,
    "fig7_force_components.png": fig7_components,
    "fig8_power.png": fig8_power,
    "fig9_sweep_force.png": fig9_sweep_force,
    "fig10_sweep_energy.png": fig10_sweep_energy,
}


#: Everything ``write_outputs`` writes; other files in the folder (its README) are kept.
OUTPUT_FILES = ("table.csv", "table.md", "results.json", *FIGURES)


def write_outputs(rep: Reproduction, out_dir: Path) -> list[Path]:
    """Replace the result set in ``out_dir`` as a whole (``provenance.replaced_folder``): the
    table, results and figures; return the paths written."""
    out_dir = Path(out_dir)
    with replaced_folder(out_dir, OUTPUT_FILES) as staging:
        for name, text in (
            ("table.csv", table_csv(rep)),
            ("table.md", table_markdown(rep)),
            ("results.json", dumps(full_results(rep))),
        ):
            write_atomic(staging / name, text)
        for name, draw in FIGURES.items():
            draw(rep, staging / name)
    return [out_dir / name for name in OUTPUT_FILES]
