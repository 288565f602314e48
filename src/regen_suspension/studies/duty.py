"""The duty an RSA's machine and gears see on ISO roads: ``regen-suspension duty``.

Issue 8 sizes the vehicle-scale machine and gear stages "for the torques and speeds the
quarter car actually produces". This experiment measures them for a preset: quarter cars on
ISO 8608 classes A-E at fixed loads, the absorber stroke recorded at every physics step, and
the absorber model (:meth:`RegenerativeAbsorber.evaluate`) applied to the stroke, its rate and
acceleration (central differences) to give at each sample

* the generator's speed (rad/s, reported in rpm) and electromagnetic torque (N m),
* the torque at the first gear stage's input, the arm shaft (N m): the whole absorber force
  over the arm's transmission, ``F / (dθ/dx)``, inertial torque of gears and rotor included,
* the electrical power out of the armature (W).

Reported per class and load: rms (the thermal duty of a machine), the 99th and 99.9th
percentiles and the maximum of each magnitude. The differences are checked against the
simulator's own rotor-speed sensor (0.1-0.15 % rms on classes C and E at 1 ms). The
percentiles converge with the sampling (classes D-E: within 0.2 % from 1 to 0.25 ms); the
maxima on classes with end-stop hits do not: they are the inertial torque's impact peaks,
which grow as the sampling resolves the impact (class E at 0.3 ohm: 5.5 kN m at 1 ms, 13 kN m
at 0.25 ms), a load a real train meets only through a torque limiter.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import write_report
from ..designs.presets import RsaPreset, vehicle_scale_rsa
from ..engine.layout import N_TRACE, TRACE_NAMES
from ..models.quarter_car import QuarterCar
from ..models.road import IsoRoad
from ..simulation.simulator import QuarterCarSimulator, SimulationConfig

DUTY_CLASSES = ("A", "B", "C", "D", "E")
OUTPUT_FILES = ("README.md", "results.json")
RPM_PER_RAD_S = 60.0 / (2.0 * np.pi)
QUANTITIES = {  # name: (unit, what)
    "generator_speed_rpm": ("rpm", "generator speed"),
    "generator_torque_nm": ("N m", "generator electromagnetic torque"),
    "input_torque_nm": ("N m", "first-stage input (arm shaft) torque"),
    "electrical_power_w": ("W", "electrical power out of the armature"),
}


def stroke_derivatives(stroke_m: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Rate (m/s) and acceleration (m/s^2) of a stroke sampled every ``step_s`` (s), by
    second-order central differences; the first and last samples are dropped (so the
    arrays are two shorter than ``stroke_m``, aligned with ``stroke_m[1:-1]``)."""
    rate = (stroke_m[2:] - stroke_m[:-2]) / (2.0 * step_s)
    acceleration = (stroke_m[2:] - 2.0 * stroke_m[1:-1] + stroke_m[:-2]) / (step_s * step_s)
    return rate, acceleration


def duty_samples(preset: RsaPreset, stroke_m: np.ndarray, step_s: float, load_ohm: float):
    """The duty quantities (:data:`QUANTITIES`, arrays aligned with ``stroke_m[1:-1]``) of a
    stroke record of one car at a fixed load resistance (ohm)."""
    rate, acceleration = stroke_derivatives(stroke_m, step_s)
    out = preset.absorber.evaluate(stroke_m[1:-1], rate, acceleration, load_ohm)
    gen = out.generator
    return {
        "generator_speed_rpm": out.rotor_speed_rad_s * RPM_PER_RAD_S,
        "generator_torque_nm": gen.torque_nm,
        "input_torque_nm": out.force_n / out.transmission_rad_per_m,
        "electrical_power_w": gen.harvested_power_w + gen.copper_loss_w + gen.threshold_loss_w,
    }


def _summary(values: np.ndarray) -> dict[str, float]:
    magnitude = np.abs(values)
    return {
        "rms": float(np.sqrt(np.mean(values * values))),
        "p99": float(np.percentile(magnitude, 99.0)),
        "p99_9": float(np.percentile(magnitude, 99.9)),
        "max": float(np.max(magnitude)),
    }


def run_duty(
    preset: RsaPreset | None = None,
    vehicle: QuarterCar | None = None,
    classes: tuple[str, ...] = DUTY_CLASSES,
    loads_ohm: tuple[float, ...] | None = None,
    speed_m_s: float = 20.0,
    duration_s: float = 60.0,
    seeds: int = 4,
    physics_step_s: float = 1e-3,
) -> dict[str, Any]:
    """Duty statistics per (class, load) over ``seeds`` roads each (cars of one batch)."""
    preset = preset or vehicle_scale_rsa()
    if loads_ohm is None:
        loads_ohm = (
            0.0,
            preset.nominal_load_resistance_ohm,
            10 * preset.nominal_load_resistance_ohm,
        )
    cases = [(c, load, seed) for c in classes for load in loads_ohm for seed in range(seeds)]
    config = SimulationConfig(physics_step_s=physics_step_s, control_interval_s=10 * physics_step_s)
    sim = QuarterCarSimulator(
        preset.absorber, vehicle=vehicle, installation=preset.installation, config=config,
        battery=preset.battery,
    )  # fmt: skip
    roads = [
        IsoRoad(road_class=c).profile(speed_m_s * (duration_s + 1.0), np.random.default_rng([k, s]))
        for k, (c, _, s) in enumerate(cases)
    ]
    sim.reset(roads, speed_m_s)
    command = np.array([load for _, load, _ in cases])
    steps = round(duration_s / config.control_interval_s)
    trace = np.zeros((len(cases), config.substeps, N_TRACE))
    stroke = np.empty((len(cases), steps * config.substeps))
    column = TRACE_NAMES.index("stroke_m")
    for step in range(steps):
        sim.step(command, trace=trace)
        stroke[:, step * config.substeps : (step + 1) * config.substeps] = trace[:, :, column]
    results = []
    for c in classes:
        for load in loads_ohm:
            rows = [k for k, case in enumerate(cases) if case[:2] == (c, load)]
            samples = [duty_samples(preset, stroke[k], physics_step_s, load) for k in rows]
            results.append({
                "road_class": c, "load_resistance_ohm": load,
                **{q: _summary(np.concatenate([s[q] for s in samples])) for q in QUANTITIES},
            })  # fmt: skip
    return {
        "preset": preset.description,
        "speed_m_s": speed_m_s,
        "duration_s": duration_s,
        "roads_per_case": seeds,
        "physics_step_s": physics_step_s,
        "cases": results,
    }


def duty_markdown(duty: dict[str, Any]) -> str:
    lines = [
        "# Duty of the RSA's machine and gears on ISO roads",
        "",
        f"Preset: {duty['preset']}. {duty['roads_per_case']} roads of {duty['duration_s']:g} s "
        f"per case at {duty['speed_m_s']:g} m/s, every physics step ({duty['physics_step_s']:g} "
        "s) sampled (`regen-suspension duty`; `src/regen_suspension/studies/duty.py`).",
        "Magnitudes: rms, 99th and 99.9th percentile, maximum. Input torque: the first gear "
        "stage's (arm shaft), inertial torque included. Size on the percentiles: the maxima "
        "on classes with end-stop hits are impact peaks of the inertial torque that grow as the "
        "sampling resolves the impact (the module's docstring).",
        "",
        "| class | load (ohm) | "
        + " | ".join(
            f"{QUANTITIES[q][1]} ({QUANTITIES[q][0]}) rms / p99 / p99.9 / max" for q in QUANTITIES
        )
        + " |",
        "|---|---:|" + "---:|" * len(QUANTITIES),
    ]
    for case in duty["cases"]:
        cells = [
            " / ".join(f"{case[q][k]:.4g}" for k in ("rms", "p99", "p99_9", "max"))
            for q in QUANTITIES
        ]
        head = f"| {case['road_class']} | {case['load_resistance_ohm']:g} | "
        lines.append(head + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_outputs(duty: dict[str, Any], out_dir: Path) -> list[Path]:
    """Replace README.md and results.json in ``out_dir`` as a set, with provenance."""
    config = {k: v for k, v in duty.items() if k != "cases"}
    return write_report(out_dir, config, OUTPUT_FILES[0], duty_markdown(duty), {"duty": duty})
