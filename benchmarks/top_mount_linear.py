"""Does a compliant strut top mount change a_w, the absorber's power or the tyre load by > 2 %?

Issue 8, item 4. An independent linear frequency-domain quarter car (numpy/scipy only; it takes
from the package only the passenger corner's parameters, the ISO 8608 constants, the RSA
preset's motion ratio and the analog W_k of ``metrics/iso2631.py``), driven by ISO 8608 class C
at 20 m/s:

    body m_s - m_n --[spring k_s]------------------------------- wheel m_u --[k_t]-- road
         |                                                         |
         +--[mount k_m(1 + i eta) or k_m + c_m s]-- node m_n --[inertance b || damping c]--+

All values are referred to the wheel. The absorber (its RSA linearized as an inertance b in
parallel with a viscous c) sits between the mount node and the wheel; the mount is in series
between the node and the body; the spring acts body-wheel directly. The mount's axial
stiffness is referred to the wheel by the motion ratio: k_wheel = MR^2 k_axial (MR = 0.8).
The node carries the mass m_n taken from the sprung mass (so the corner's total stays
250 kg); m_n = 0 is allowed: the 3x3 dynamic-stiffness matrix stays regular for w > 0 and is
then the series connection of the two impedances, Z = 1 / (1/(b s + c) + 1/(K*/s)), which the
script checks (``--check``).

Mount damping: rubber's loss factor is nearly frequency independent, so the mount is
hysteretic, K* = k_m (1 + i eta) at positive frequency (``--loss-factors``); a viscous c_m is
the alternative (``--mount-viscous``).

Metrics (one-sided PSDs in Hz, trapezoid on a log grid):
    a_w = sqrt(int |W_k(f)|^2 |w^2 H_zs(f)|^2 G_r(f) df),  G_r(f) = G_d(f / V) / V;
    absorber power = c int w^2 |H_zm - H_zu|^2 G_r df  (the harvest proxy: at a fixed load the
    RSA's electrical share of it is a fixed fraction, so its relative change is the same);
    rms dynamic tyre load = sqrt(int |k_t (1 - H_zu)|^2 G_r df) over the static (m_s + m_u) g;
    the mount's loss and the road's input power close the energy balance (checked).

Run:  PYTHONPATH=src python benchmarks/top_mount_linear.py [--band iso|wide] [--json FILE]
      PYTHONPATH=src python benchmarks/top_mount_linear.py --check --simulate-seeds 4
(--simulate-seeds runs the project's simulator with a linear damper, 120 s per seed, and
compares it with the rigid-mount b = 0 model; --validate FILE reads such rows from JSON, a list
of {damping, weighted_rms_accel, mean_damper_loss_w, rms_dynamic_tire_load_ratio}.)
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import trapezoid

from regen_suspension.designs.presets import RSA_PRESETS, VEHICLES
from regen_suspension.metrics.iso2631 import wk_analog
from regen_suspension.models.road import IsoRoad

SPEED_M_S = 20.0
ROAD = IsoRoad(road_class="C")
GRAVITY_M_S2 = 9.81
#: 0.011-2.83 cycles/m (the project's band: 0.22-56.6 Hz at 20 m/s) or the brief's 0.5-80 Hz
BANDS_HZ = {
    "iso": (ROAD.n_min_cycles_per_m * SPEED_M_S, ROAD.n_max_cycles_per_m * SPEED_M_S),
    "wide": (0.5, 80.0),
}
GRID_POINTS = 40_000
RIGID_N_PER_M = math.inf
METRICS = ("a_w_m_s2", "absorber_power_w", "tire_load_ratio")


@dataclass(frozen=True)
class Corner:
    """Wheel-referred linear quarter car with a series top mount (SI)."""

    sprung_mass_kg: float
    unsprung_mass_kg: float
    spring_n_per_m: float
    tire_n_per_m: float
    inertance_kg: float
    damping_n_s_per_m: float
    mount_n_per_m: float = RIGID_N_PER_M  # wheel-referred
    mount_loss_factor: float = 0.0
    mount_viscous_n_s_per_m: float = 0.0  # wheel-referred
    node_mass_kg: float = 0.0


def passenger_corner(inertance_kg: float, damping_n_s_per_m: float) -> Corner:
    car = VEHICLES["passenger"]
    expected = (250.0, 35.0, 16_000.0, 160_000.0, 0.0)
    found = (
        car.sprung_mass_kg, car.unsprung_mass_kg, car.spring_stiffness_n_per_m,
        car.tire_stiffness_n_per_m, car.tire_damping_n_s_per_m,
    )  # fmt: skip
    if found != expected:
        raise ValueError(f"passenger corner is {found}, this study assumes {expected}")
    return Corner(found[0], found[1], found[2], found[3], inertance_kg, damping_n_s_per_m)


def frequency_grid(band_hz: tuple[float, float]) -> np.ndarray:
    return np.geomspace(band_hz[0], band_hz[1], GRID_POINTS)


def road_psd_m2_per_hz(frequency_hz: np.ndarray) -> np.ndarray:
    """One-sided temporal PSD of the road elevation at the wheel, G_d(f / V) / V (m^2/Hz)."""
    n = frequency_hz / SPEED_M_S
    return ROAD.gd_n0_m3 * (n / 0.1) ** (-ROAD.waviness) / SPEED_M_S


def mount_impedance(corner: Corner, s: np.ndarray) -> np.ndarray | None:
    """Dynamic stiffness of the mount (N/m, complex), None for a rigid one."""
    if math.isinf(corner.mount_n_per_m):
        return None
    k = corner.mount_n_per_m * (1.0 + 1j * corner.mount_loss_factor)
    return k + corner.mount_viscous_n_s_per_m * s


def responses(corner: Corner, frequency_hz: np.ndarray) -> dict[str, np.ndarray]:
    """Complex displacement responses (m per m of road) of body, node and wheel."""
    s = 2j * np.pi * frequency_hz
    m_body = corner.sprung_mass_kg - corner.node_mass_kg
    k_abs = corner.inertance_kg * s**2 + corner.damping_n_s_per_m * s  # force per displacement
    k_s, k_t, m_u = corner.spring_n_per_m, corner.tire_n_per_m, corner.unsprung_mass_kg
    k_m = mount_impedance(corner, s)
    if k_m is None:  # rigid mount: 2 DOF, the node is the body
        a = np.zeros((s.size, 2, 2), complex)
        a[:, 0, 0] = corner.sprung_mass_kg * s**2 + k_s + k_abs
        a[:, 0, 1] = a[:, 1, 0] = -(k_s + k_abs)
        a[:, 1, 1] = m_u * s**2 + k_s + k_abs + k_t
        rhs = np.zeros((s.size, 2), complex)
        rhs[:, 1] = k_t
        z = np.linalg.solve(a, rhs[..., None])[..., 0]
        return {"body": z[:, 0], "node": z[:, 0], "wheel": z[:, 1]}
    a = np.zeros((s.size, 3, 3), complex)  # unknowns: body, node, wheel
    a[:, 0, 0] = m_body * s**2 + k_s + k_m
    a[:, 0, 1] = a[:, 1, 0] = -k_m
    a[:, 0, 2] = a[:, 2, 0] = -k_s
    a[:, 1, 1] = corner.node_mass_kg * s**2 + k_m + k_abs
    a[:, 1, 2] = a[:, 2, 1] = -k_abs
    a[:, 2, 2] = m_u * s**2 + k_s + k_abs + k_t
    rhs = np.zeros((s.size, 3), complex)
    rhs[:, 2] = k_t
    z = np.linalg.solve(a, rhs[..., None])[..., 0]
    return {"body": z[:, 0], "node": z[:, 1], "wheel": z[:, 2]}


def metrics(corner: Corner, band_hz: tuple[float, float]) -> dict[str, float]:
    f = frequency_grid(band_hz)
    w = 2 * np.pi * f
    g = road_psd_m2_per_hz(f)
    h = responses(corner, f)
    accel = -(w**2) * h["body"]
    a_w = math.sqrt(trapezoid(np.abs(wk_analog(f) * accel) ** 2 * g, f))
    stroke_velocity = 1j * w * (h["node"] - h["wheel"])
    absorber_w = corner.damping_n_s_per_m * trapezoid(np.abs(stroke_velocity) ** 2 * g, f)
    tire = corner.tire_n_per_m * (1.0 - h["wheel"])
    static_n = (corner.sprung_mass_kg + corner.unsprung_mass_kg) * GRAVITY_M_S2
    tire_ratio = math.sqrt(trapezoid(np.abs(tire) ** 2 * g, f)) / static_n
    input_w = trapezoid(np.real(tire * np.conj(1j * w)) * g, f)
    mount_w = 0.0
    if not math.isinf(corner.mount_n_per_m):
        squeeze = np.abs(h["body"] - h["node"]) ** 2
        dissipation = corner.mount_n_per_m * corner.mount_loss_factor * w
        dissipation = dissipation + corner.mount_viscous_n_s_per_m * w**2
        mount_w = trapezoid(dissipation * squeeze * g, f)
    return {
        "a_w_m_s2": a_w, "absorber_power_w": absorber_w, "tire_load_ratio": tire_ratio,
        "mount_loss_w": mount_w, "input_power_w": input_w,
    }  # fmt: skip


def relative_changes(corner: Corner, band_hz) -> dict[str, float]:
    rigid = metrics(replace(corner, mount_n_per_m=RIGID_N_PER_M), band_hz)
    soft = metrics(corner, band_hz)
    out = {k: soft[k] / rigid[k] - 1.0 for k in METRICS}
    out["mount_loss_share"] = soft["mount_loss_w"] / soft["input_power_w"]
    return out


def crossing_axial_n_per_m(corner: Corner, band_hz, motion_ratio, metric, threshold=0.02):
    """Largest axial mount stiffness (N/m) at which ``metric`` changes by >= threshold,
    scanned from 10 MN/m down to 10 kN/m (log steps, then bisection in log k); None if
    it never does."""
    grid = np.geomspace(1e7, 1e4, 61)

    def change(k_axial: float) -> float:
        c = replace(corner, mount_n_per_m=motion_ratio**2 * k_axial)
        return abs(relative_changes(c, band_hz)[metric])

    previous = grid[0]
    if change(previous) >= threshold:
        return previous
    for k in grid[1:]:
        if change(k) >= threshold:
            lo, hi = math.log(k), math.log(previous)
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if change(math.exp(mid)) >= threshold else (lo, mid)
            return math.exp(hi)
        previous = k
    return None


def check_model(band_hz) -> None:
    """Self-checks: energy balance, series-impedance identity, rigid limit."""
    f = frequency_grid(band_hz)
    base = passenger_corner(7.3, 1200.0)
    soft = replace(base, mount_n_per_m=0.64e6, mount_loss_factor=0.2)
    m = metrics(soft, band_hz)
    balance = (m["absorber_power_w"] + m["mount_loss_w"]) / m["input_power_w"] - 1.0
    s = 2j * np.pi * f
    k_abs = base.inertance_kg * s**2 + base.damping_n_s_per_m * s
    k_m = mount_impedance(soft, s)
    series = 1.0 / (1.0 / k_abs + 1.0 / k_m)
    rigid_form = replace(base, inertance_kg=0.0, damping_n_s_per_m=0.0)
    h_ref = _two_dof_with_element(rigid_form, series, f)
    h = responses(soft, f)
    series_error = np.max(np.abs(h["body"] - h_ref) / np.abs(h_ref))
    stiff = metrics(replace(base, mount_n_per_m=1e12), band_hz)
    rigid = metrics(base, band_hz)
    limit_error = abs(stiff["a_w_m_s2"] / rigid["a_w_m_s2"] - 1.0)
    print(f"energy balance (absorber + mount) / input - 1 = {balance:.2e}")
    print(f"3-DOF (massless node) vs series impedance, max rel. error = {series_error:.2e}")
    print(f"k_m = 1e12 N/m vs rigid, a_w rel. difference = {limit_error:.2e}")


def _two_dof_with_element(corner: Corner, element: np.ndarray, f: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f
    k = corner.spring_n_per_m + element
    a = np.zeros((f.size, 2, 2), complex)
    a[:, 0, 0] = corner.sprung_mass_kg * s**2 + k
    a[:, 0, 1] = a[:, 1, 0] = -k
    a[:, 1, 1] = corner.unsprung_mass_kg * s**2 + k + corner.tire_n_per_m
    rhs = np.zeros((f.size, 2), complex)
    rhs[:, 1] = corner.tire_n_per_m
    return np.linalg.solve(a, rhs[..., None])[..., 0][:, 0]


SIMULATOR_KEYS = ("weighted_rms_accel", "mean_damper_loss_w", "rms_dynamic_tire_load_ratio")


def simulator_rows(seeds: int, duration_s: float = 120.0) -> list[dict]:
    """The project's nonlinear simulator with a linear damper (no inertance) on the same road:
    ``seeds`` realizations of ``duration_s`` for each damping of the study."""
    from regen_suspension.studies.simulate import SimulateSpec, simulate

    rows = []
    for damping in (300.0, 1200.0):
        for seed in range(seeds):
            spec = SimulateSpec(
                absorber="linear", damping_n_s_per_m=damping, road_class=ROAD.road_class,
                speed_m_s=SPEED_M_S, duration_s=duration_s, seed=seed,
            )  # fmt: skip
            m = simulate(spec, record=False).metrics
            rows.append({"damping": damping, "seed": seed, **{k: m[k] for k in SIMULATOR_KEYS}})
    return rows


def validate(rows: list[dict], band_hz) -> None:
    print("| c (N s/m) | | a_w (m/s^2) | damper power (W) | rms tyre load / static |")
    print("|---|---|---|---|---|")
    for damping in sorted({r["damping"] for r in rows}):
        sim = [r for r in rows if r["damping"] == damping]
        mean = {k: float(np.mean([r[k] for r in sim])) for k in SIMULATOR_KEYS}
        lin = metrics(passenger_corner(0.0, damping), band_hz)
        print(
            f"| {damping:.0f} | simulator ({len(sim)} seeds) | {mean['weighted_rms_accel']:.4f}"
            f" | {mean['mean_damper_loss_w']:.2f} | {mean['rms_dynamic_tire_load_ratio']:.4f} |"
        )
        print(
            f"| | linear model | {lin['a_w_m_s2']:.4f} | {lin['absorber_power_w']:.2f}"
            f" | {lin['tire_load_ratio']:.4f} |"
        )
        d = (
            lin["a_w_m_s2"] / mean["weighted_rms_accel"] - 1,
            lin["absorber_power_w"] / mean["mean_damper_loss_w"] - 1,
            lin["tire_load_ratio"] / mean["rms_dynamic_tire_load_ratio"] - 1,
        )
        print(f"| | linear / simulator - 1 | {d[0]:+.2%} | {d[1]:+.2%} | {d[2]:+.2%} |")


def sweep(args) -> list[dict]:
    band = BANDS_HZ[args.band]
    mr = RSA_PRESETS["vehicle"]().installation.motion_ratio
    rows = []
    for inertance in args.inertances:
        for damping in args.dampings:
            base = replace(
                passenger_corner(inertance, damping), node_mass_kg=args.node_mass,
                mount_viscous_n_s_per_m=mr**2 * args.mount_viscous,
            )  # fmt: skip
            for k_axial in args.stiffnesses:
                for eta in args.loss_factors:
                    corner = replace(base, mount_n_per_m=mr**2 * k_axial, mount_loss_factor=eta)
                    rows.append({
                        "inertance_kg": inertance, "damping_n_s_per_m": damping,
                        "mount_axial_n_per_m": k_axial, "loss_factor": eta,
                        **relative_changes(corner, band),
                    })  # fmt: skip
            print_block(rows[-len(args.stiffnesses) * len(args.loss_factors) :])
            print_crossings(base, band, mr, args.loss_factors)
    return rows


def print_crossings(base: Corner, band_hz, motion_ratio: float, loss_factors) -> None:
    print("| eta | 2 % in a_w below | in absorber power below | in tyre load below |")
    print("|---|---|---|---|")
    for eta in loss_factors:
        corner = replace(base, mount_loss_factor=eta)
        cells = []
        for metric in METRICS:
            k = crossing_axial_n_per_m(corner, band_hz, motion_ratio, metric)
            cells.append("none >= 10 kN/m" if k is None else f"{k / 1e6:.3g} MN/m")
        print(f"| {eta} | " + " | ".join(cells) + " |")


def print_block(rows: list[dict]) -> None:
    r0 = rows[0]
    print(f"\nb = {r0['inertance_kg']} kg, c = {r0['damping_n_s_per_m']:.0f} N s/m (wheel)")
    print("| k_m axial (MN/m) | eta | d a_w | d absorber power | d tyre load | mount loss share |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['mount_axial_n_per_m'] / 1e6:.3g} | {r['loss_factor']} | "
            f"{r['a_w_m_s2']:+.2%} | {r['absorber_power_w']:+.2%} | "
            f"{r['tire_load_ratio']:+.2%} | {r['mount_loss_share']:.2%} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--band", choices=sorted(BANDS_HZ), default="iso")
    parser.add_argument("--inertances", type=float, nargs="+", default=[7.3, 0.0])
    parser.add_argument("--dampings", type=float, nargs="+", default=[300.0, 1200.0])
    parser.add_argument(
        "--stiffnesses", type=float, nargs="+",
        default=[0.2e6, 0.5e6, 1e6, 2e6, 3e6, 5e6, 10e6], help="axial mount stiffness (N/m)",
    )  # fmt: skip
    parser.add_argument("--loss-factors", type=float, nargs="+", default=[0.0, 0.1, 0.3])
    parser.add_argument("--mount-viscous", type=float, default=0.0, help="axial c_m (N s/m)")
    parser.add_argument("--node-mass", type=float, default=0.0, help="kg at the mount node")
    parser.add_argument("--check", action="store_true", help="run the model's self-checks")
    parser.add_argument("--validate", metavar="FILE", help="compare with simulator rows (JSON)")
    parser.add_argument(
        "--simulate-seeds", type=int, default=0,
        help="run the simulator for this many 120 s seeds per damping and compare",
    )  # fmt: skip
    parser.add_argument("--json", metavar="FILE", help="write the sweep's rows")
    args = parser.parse_args()
    band = BANDS_HZ[args.band]
    print(f"class C at {SPEED_M_S} m/s, band {band[0]:.3g}-{band[1]:.3g} Hz")
    if args.check:
        check_model(band)
    if args.validate or args.simulate_seeds:
        if args.validate:
            with open(args.validate) as fh:
                rows = json.load(fh)
        else:
            rows = simulator_rows(args.simulate_seeds)
        validate(rows, band)
        return
    rows = sweep(args)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
