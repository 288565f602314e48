"""Validation of the quarter-car engine against independent results (``regen-suspension
validate``): exact linear response, the π² power law, road spectra and classes, the ISO W_k
table, and the energy ledger. Each check returns rows of (quantity, simulated, reference) and
declares how a row passes (``Check``); ``validate`` fails when any row does not."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import write_report
from ..designs.presets import REFERENCE_DAMPING_N_S_PER_M, vehicle_scale_rsa
from ..metrics.energy import energy_metrics_from_sums
from ..metrics.iso2631 import WK_TABLE, rms, weighted_acceleration, wk_analog
from ..metrics.ride import ride_metrics_from_sums
from ..models.damper import HydraulicDamper, LinearDamper
from ..models.quarter_car import QuarterCar
from ..models.road import ISO_CLASSES, IsoRoad, class_gd_n0, estimate_class
from ..numerics import portable_math as pm
from ..simulation.simulator import QuarterCarSimulator


def exact_linear_response(
    car: QuarterCar, road: IsoRoad, speed: float, damping: float
) -> dict[str, float]:
    """Stationary RMS responses of the linear quarter car (tyre damping, stops and lift-off
    neglected) by the frequency integral ``∫ |H(f)|^2 S_zr(f) df`` over the road's band, with
    ``S_zr(f) = G_d(f/V)/V``."""
    f = np.geomspace(road.n_min_cycles_per_m * speed, road.n_max_cycles_per_m * speed, 200001)
    w = 2 * np.pi * f
    m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
    k, k_t, c = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m, damping
    a11 = -(w**2) * m_s + 1j * w * c + k
    a12 = -(1j * w * c + k)
    a22 = -(w**2) * m_u + 1j * w * c + k + k_t
    det = a11 * a22 - a12 * a12
    z_s = -a12 * k_t / det  # per unit road displacement
    z_u = a11 * k_t / det
    s_road = road.psd(f / speed) / speed

    def band_rms(h):
        return float(np.sqrt(np.trapezoid(np.abs(h) ** 2 * s_road, f)))

    accel = -(w**2) * z_s
    return {
        "rms_body_accel": band_rms(accel),
        "weighted_rms_accel": band_rms(accel * wk_analog(f)),
        "rms_suspension_travel": band_rms(z_s - z_u),
        "rms_dynamic_tire_load_ratio": band_rms(k_t * (1 - z_u)) / car.static_tire_load_n,
    }


def _roads(road: IsoRoad, length: float, seeds) -> list:
    return [road.profile(length, np.random.default_rng(s)) for s in seeds]


def linear_car_check(duration_s: float = 200.0, cars: int = 4) -> list[dict[str, Any]]:
    car, road, speed, c = QuarterCar(), IsoRoad(road_class="C"), 20.0, REFERENCE_DAMPING_N_S_PER_M
    sim = QuarterCarSimulator(LinearDamper(coefficient_n_s_per_m=c), vehicle=car)
    sim.reset(_roads(road, speed * (duration_s + 1), range(cars)), speed)
    sums, _ = sim.run(duration_s, c)
    simulated = ride_metrics_from_sums(sums)
    exact = exact_linear_response(car, road, speed, c)
    return [
        {"quantity": name, "simulated": float(np.mean(simulated[name])), "reference": value}
        for name, value in exact.items()
    ]


def power_law_check(duration_s: float = 100.0) -> list[dict[str, Any]]:
    """Mean suspension dissipation against π² k_t G_d(n0) n0² V (unbounded band, so the
    road spans 0.005-8 cycles/m), with the hydraulic damper."""
    car, speeds = QuarterCar(), np.array([10.0, 20.0, 30.0])
    road = IsoRoad(road_class="C", n_min_cycles_per_m=0.005, n_max_cycles_per_m=8.0)
    sim = QuarterCarSimulator(HydraulicDamper(), vehicle=car)
    sim.reset(_roads(road, 30.0 * (duration_s + 1), (11, 12, 13)), speeds)
    sums, _ = sim.run(duration_s)
    dissipated = energy_metrics_from_sums(sums)["mean_absorber_power_w"]
    expected = np.pi**2 * car.tire_stiffness_n_per_m * road.gd_n0_m3 * 0.1**2 * speeds
    return [
        {"quantity": f"mean dissipated power at {v:.0f} m/s (W)", "simulated": float(p),
         "reference": float(e)}
        for v, p, e in zip(speeds, dissipated, expected, strict=True)
    ]  # fmt: skip


def road_spectrum_check(
    road_class: str = "D",
    realizations: int = 8,
    length_m: float = 8000.0,
    segment_m: float = 2000.0,
) -> list[dict[str, Any]]:
    """Elevation power per octave band of the ISO range against the integral of the target
    G_d over the band.

    The generator gives every line a fixed amplitude ``sqrt(2 G_d Δn)`` and a random phase,
    so the power per frequency line of one whole realization is exact and seed-independent;
    what a user sees is an estimate. Here each of ``realizations`` independent realizations
    (their own seeds, ``(class index, realization)``) gets a Welch estimate (Hann segments of
    ``segment_m``, half overlap); the estimates are averaged and integrated over each octave
    (trapezoid on the linearly interpolated PSD). The road has no power below the band's
    lower edge, so the lowest octave is integrated from zero: it keeps the power that the
    window's main lobe smears below that sharp edge.
    """
    from scipy.signal import welch

    road = IsoRoad(road_class=road_class)
    class_index = ISO_CLASSES.index(road_class)
    ds = road.default_spacing_m
    estimates = []
    for realization in range(realizations):
        rng = np.random.default_rng([class_index, realization])
        z = road.profile(length_m, rng, ds).elevation_m
        n, g = welch(z, fs=1.0 / ds, nperseg=round(segment_m / ds), detrend="constant")
        estimates.append(g)
    psd = np.mean(estimates, axis=0)

    def band_power(lo: float, hi: float) -> float:
        inside = (n > lo) & (n < hi)
        grid = np.concatenate(([lo], n[inside], [hi]))
        return float(np.trapezoid(np.interp(grid, n, psd), grid))

    rows = []
    edges = road.n_min_cycles_per_m * 2.0 ** np.arange(0, 9)
    for lo, hi in itertools.pairwise(edges):
        reference = np.linspace(lo, min(hi, road.n_max_cycles_per_m), 4001)
        rows.append({
            "quantity": f"class {road_class}, octave {lo:.3g}-{hi:.3g} cycles/m (m^2)",
            "simulated": band_power(0.0 if lo == edges[0] else lo, hi),
            "reference": float(np.trapezoid(road.psd(reference), reference)),
        })  # fmt: skip
    return rows


def road_class_check(length_m: float = 3000.0) -> list[dict[str, Any]]:
    """The class estimated from one realization of each class, each with its own seed (one
    seed shared by all classes would make the realizations scaled copies of one another)."""
    rows = []
    for class_index, road_class in enumerate(ISO_CLASSES):
        rng = np.random.default_rng([class_index, 0])
        profile = IsoRoad(road_class=road_class).profile(length_m, rng)
        estimated, gd = estimate_class(profile)
        rows.append(
            {
                "quantity": f"class {road_class}: estimated {estimated}, G_d(n0) (m^3)",
                "simulated": gd,
                "reference": class_gd_n0(road_class),
                "match": estimated == road_class,
            }
        )
    return rows


def wk_check(sample_rate_hz: float = 1000.0) -> list[dict[str, Any]]:
    rows = []
    for f, table in sorted(WK_TABLE.items()):
        cycles = max(40, int(20 * f))
        t = np.arange(int((cycles + 20 / f + 10) * sample_rate_hz / f)) / sample_rate_hz
        y = weighted_acceleration(pm.sin(2 * np.pi * f * t), sample_rate_hz)
        gain = np.sqrt(2) * rms(y[-int(cycles * sample_rate_hz / f) :])
        rows.append(
            {"quantity": f"W_k at {f:g} Hz", "simulated": float(gain), "reference": table / 1000}
        )
    return rows


def ledger_check(duration_s: float = 30.0) -> list[dict[str, Any]]:
    """Energy ledger of the vehicle RSA on class D at 20 m/s, end stops hit on their
    elastomer (loads 3 and 5 ohm) and bottoming on their solid contact (open circuit)."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    road = IsoRoad(road_class="D")
    sim.reset(_roads(road, 20.0 * (duration_s + 1), (1, 2, 3)), 20.0)
    loads = np.array([3.0, 5.0, np.inf])
    sums, _ = sim.run(duration_s, loads)
    error = energy_metrics_from_sums(sums)["energy_balance_error"]
    rows = []
    for load, e, hits, deflection in zip(
        loads, error, sums.bump_stop_hits + sums.rebound_stop_hits, sums.max_deflection, strict=True
    ):
        rows.append(
            {
                "quantity": f"RSA {load:g} ohm: {hits:.0f} stop hits, max travel "
                f"{1e3 * deflection:.1f} mm (relative ledger error)",
                "simulated": float(e),
                "reference": 0.0,
            }
        )
    return rows


#: ledger error and solid-stop penetration limits over the ISO classes (issue 7)
LEDGER_LIMIT = 1e-4
SOLID_PENETRATION_LIMIT_M = 0.005


def end_stop_check(duration_s: float = 20.0, speeds=(5.0, 20.0, 40.0)) -> list[dict[str, Any]]:
    """Per ISO class A-H: the worst relative ledger error and the deepest penetration into
    a stop's solid contact of the vehicle RSA at 5, 20 and 40 m/s, at short circuit, the
    nominal 0.3 ohm, 3 ohm and open circuit, and switching bang-bang between short and open
    circuit every 70 ms (one car each, its own road)."""
    rsa = vehicle_scale_rsa()
    loads = np.array([0.0, rsa.nominal_load_resistance_ohm, 3.0, np.inf])
    rows = []
    for index, road_class in enumerate(ISO_CLASSES):
        road = IsoRoad(road_class=road_class)
        cars = [(speed, car) for speed in speeds for car in range(loads.size + 1)]
        sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
        profiles = [
            road.profile(speed * (duration_s + 1), np.random.default_rng([index, k]))
            for k, (speed, _) in enumerate(cars)
        ]
        sim.reset(profiles, np.array([speed for speed, _ in cars]))
        fixed = np.tile(np.append(loads, 0.0), len(speeds))
        switching = np.arange(len(cars)) % (loads.size + 1) == loads.size
        for step in range(round(duration_s / sim.config.control_interval_s)):
            command = fixed.copy()
            command[switching] = np.inf if (step // 7) % 2 else 0.0
            sim.step(command)
        sums = sim.sums()
        ledger = energy_metrics_from_sums(sums)["energy_balance_error"]
        worst = int(np.argmax(ledger))
        hits = int(np.sum(sums.bump_stop_hits + sums.rebound_stop_hits))
        rows.append({
            "quantity": f"class {road_class}: worst relative ledger error of {len(cars)} cars "
                        f"({hits} stop hits; worst at {cars[worst][0]:g} m/s)",
            "simulated": float(ledger[worst]), "reference": 0.0,
            "criterion": AtMost(LEDGER_LIMIT),
        })  # fmt: skip
        rows.append({
            "quantity": f"class {road_class}: deepest penetration into a solid stop (m)",
            "simulated": float(np.max(sums.max_solid_penetration_m)), "reference": 0.0,
            "criterion": AtMost(SOLID_PENETRATION_LIMIT_M),
        })  # fmt: skip
    return rows


# -- pass criteria ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Relative:
    """Passes when ``|simulated / reference - 1| <= tolerance``."""

    tolerance: float

    def passes(self, row: dict[str, Any]) -> bool:
        return row["reference"] != 0 and abs(row["simulated"] / row["reference"] - 1) <= (
            self.tolerance
        )

    def label(self) -> str:
        return f"±{100 * self.tolerance:g} %"


@dataclass(frozen=True)
class AtMost:
    """Passes when ``simulated <= limit`` (a relative ledger error, a penetration in m)."""

    limit: float

    def passes(self, row: dict[str, Any]) -> bool:
        return row["simulated"] <= self.limit

    def label(self) -> str:
        return f"≤ {self.limit:g}"


@dataclass(frozen=True)
class Predicate:
    """Passes when ``test(row)`` is true; ``description`` says what it requires."""

    test: Callable[[dict[str, Any]], bool]
    description: str

    def passes(self, row: dict[str, Any]) -> bool:
        return bool(self.test(row))

    def label(self) -> str:
        return self.description


Criterion = Relative | AtMost | Predicate


@dataclass(frozen=True)
class Check:
    """A validation check: ``run()`` returns rows of (quantity, simulated, reference); each
    row passes by ``criterion``, unless it carries its own under the key ``"criterion"``."""

    run: Callable[[], list[dict[str, Any]]]
    criterion: Criterion


CHECKS = {
    "linear quarter car vs exact stationary response (class C, 20 m/s, 1200 N s/m)":
        Check(linear_car_check, Relative(0.03)),
    "mean dissipated power vs pi^2 k_t G_d(n0) n0^2 V (class C)":
        Check(power_law_check, Relative(0.03)),
    "road elevation power per octave band (class D, 8 realizations)":
        Check(road_spectrum_check, Relative(0.15)),
    "ISO 8608 class estimated from generated roads":
        Check(road_class_check, Predicate(lambda row: row["match"], "estimated class matches")),
    "W_k gain of the streaming filter at 1 kHz vs ISO 2631-1 Table 3":
        Check(wk_check, Relative(0.02)),
    "energy ledger with the RSA hitting its end stops (30 s)":
        Check(ledger_check, AtMost(LEDGER_LIMIT)),
    "ledger and solid-stop penetration on ISO classes A-H (5-40 m/s, fixed and bang-bang "
    "loads, 20 s)": Check(end_stop_check, AtMost(LEDGER_LIMIT)),
}  # fmt: skip


def run_validation(checks: dict[str, Check] | None = None) -> dict[str, dict[str, Any]]:
    """Run the checks (default ``CHECKS``) and judge every row: per check its rows, each with
    its ``deviation`` (when the reference is not 0), ``criterion`` and ``passed``, and
    ``passed`` for the whole check. A non-finite value fails and is stored as ``None`` with
    the reason, so that the results are strict JSON."""
    out = {}
    for title, check in (CHECKS if checks is None else checks).items():
        rows = [_judged(row, check.criterion) for row in check.run()]
        out[title] = {
            "criterion": check.criterion.label(),
            "passed": all(row["passed"] for row in rows),
            "rows": rows,
        }
    return out


def _judged(row: dict[str, Any], default: Criterion) -> dict[str, Any]:
    row = dict(row)
    criterion = row.pop("criterion", default)
    if row["reference"]:
        row["deviation"] = row["simulated"] / row["reference"] - 1
    finite = all(math.isfinite(row[key]) for key in ("simulated", "reference"))
    row["passed"] = finite and criterion.passes(row)
    row["criterion"] = criterion.label()
    reasons = []
    for key in ("simulated", "reference", "deviation"):
        if key in row and not math.isfinite(row[key]):
            reasons.append(f"{key} is {row[key]}")
            row[key] = None
    if reasons:
        row["reason"] = "; ".join(reasons)
    return row


def validation_failures(results: dict[str, dict[str, Any]]) -> dict[str, list[str]]:
    """The quantities of the rows that fail their criterion, by check (failing checks only)."""
    failures = {
        title: [row["quantity"] for row in block["rows"] if not row["passed"]]
        for title, block in results.items()
    }
    return {title: rows for title, rows in failures.items() if rows}


def _number(value: float | None) -> str:
    return "non-finite" if value is None else f"{value:.5g}"


def validation_markdown(results: dict[str, dict[str, Any]]) -> str:
    rows = sum(len(block["rows"]) for block in results.values())
    failed = sum(len(quantities) for quantities in validation_failures(results).values())
    if failed:
        overall = f"**Overall: FAIL**: {failed} of {rows} rows fail their criterion."
    else:
        overall = f"**Overall: PASS**: all {rows} rows of {len(results)} checks pass."
    lines = [overall, ""]
    for title, block in results.items():
        lines += [
            f"### {title}",
            "",
            f"Criterion: {block['criterion']}. Result: {'PASS' if block['passed'] else 'FAIL'}.",
            "",
            "| quantity | simulated | reference | deviation | criterion | result |",
            "|---|---:|---:|---:|---|---|",
        ]
        for row in block["rows"]:
            dev = "-" if row.get("deviation") is None else f"{100 * row['deviation']:+.2f} %"
            lines.append(
                f"| {row['quantity']} | {_number(row['simulated'])} | "
                f"{_number(row['reference'])} | {dev} | {row['criterion']} | "
                f"{'pass' if row['passed'] else '**FAIL**'} |"
            )
        lines.append("")
    return "\n".join(lines)


#: Everything ``write_outputs`` writes; other files in the folder (its README) are kept.
OUTPUT_FILES = ("validation.md", "results.json")


def write_outputs(results: dict[str, dict[str, Any]], out_dir: Path) -> list[Path]:
    """Replace ``validation.md`` and ``results.json`` in ``out_dir`` as a set, with the
    package version, commit and the criterion of every check."""
    config = {"checks": {title: block["criterion"] for title, block in results.items()}}
    markdown = validation_markdown(results)
    return write_report(out_dir, config, OUTPUT_FILES[0], markdown, {"checks": results})
