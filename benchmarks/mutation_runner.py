"""Mutation testing of the compiled physics path (issue #7, item 1).

Each mutation is one textual replacement inside one named function, method or module-level
assignment of the package (its *scope*, e.g. ``"_physics_step"`` or
``"RegenerativeAbsorber.kernel_parameters"``), found by its syntax tree wherever it lives, and
matched token by token, whatever the spacing and line breaks: so a file can move, and code
around the scope can change, without breaking the catalogue. The runner applies it, runs a
pytest selection with ``-x -q -p no:cacheprovider`` against the worktree's sources
(``PYTHONPATH=<repo>/src``), records whether a test failed (caught) or none did (survived) and
the first failing test, and ALWAYS restores the file: in a ``finally``, on Ctrl-C and SIGTERM,
and, should the runner itself be killed, at its next start from the backup it keeps outside
the repository. Each mutant compiles into its own temporary numba cache, deleted afterwards.

    python benchmarks/mutation_runner.py --list
    python benchmarks/mutation_runner.py inertia_x1.5 ratio_x1.01        # fast selection,
    python benchmarks/mutation_runner.py --all --full-for-survivors      # then the suite
    python benchmarks/mutation_runner.py --tests tests/engine/test_kernel_substeps.py \\
        --record AFTER stroke_limits_x0.99 ...                           # survivors, new tests
    python benchmarks/mutation_runner.py --table OUT.md --after AFTER

Results accumulate in a JSON record (``--record``, default in the system's temp folder),
one entry per mutation and stage; ``--table`` renders it as markdown.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import hashlib
import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, unquote

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "regen_suspension"
FAST_TESTS = ("tests/engine/test_kernel_independent.py", "tests/simulation/test_simulator.py",
              "tests/simulation/test_failures.py")  # fmt: skip
BACKUP_DIR = Path(tempfile.gettempdir()) / "regen_suspension_mutation_backup"
DEFAULT_RECORD = Path(tempfile.gettempdir()) / "regen_suspension_mutations.json"


@dataclass(frozen=True)
class Mutation:
    name: str
    scope: str  # a function's or method's qualified name, or a module-level assignment's target
    old: str
    new: str
    what: str


_RESTORE = """                    status[i] = iw[I_CODE, c]
                    for j in range(N_STATE):
                        w[R_Y + j, c] = w[R_YSTART + j, c]"""
_FV_STAGE = "\n            _wheel_add(w, c, rk_b[st], w[R_AUXD + X_FT, c], w[R_YST + VU, c])\n"
#: the scopes of the parameter packing
RSA_PACK, CAR_PACK = "RegenerativeAbsorber.kernel_parameters", "car_kernel_parameters"


def _m(name, scope, old, new, what):
    return Mutation(name, scope, old, new, what)


_JTOT = "params[A_JTOT] = self.total_inertia_kg_m2"
_RATINGS = "params[A_IRATED], params[A_PRATED] = gen.kernel_ratings"
_VD = "params[A_VD] = gen.threshold_voltage_v"
_MASSES = "out[V_MS], out[V_MU] = vehicle.sprung_mass_kg, vehicle.unsprung_mass_kg"
_STIFF = "out[V_KS], out[V_KT] = vehicle.spring_stiffness_n_per_m, vehicle.tire_stiffness_n_per_m"
_CTG = "out[V_CT], out[V_G] = vehicle.tire_damping_n_s_per_m, vehicle.gravity_m_s2"
_K1K3 = "out[V_K1], out[V_K3] = stops.stiffness_n_per_m, stops.cubic_stiffness_n_per_m3"
_SOLID = "out[V_SOLID], out[V_KSOLID] = stops.solid_penetration_m, stops.solid_stiffness_n_per_m"
_RAMP = "out[V_CRAMP], out[V_ONSET] = stops.damping_ramp_m, stops.solid_onset_m"
_MR = "out[V_MR], out[V_X0] = installation.motion_ratio, installation.static_stroke_m"
_TRAVEL = "out[V_BUMP], out[V_REBOUND] = stops.bump_travel_m, stops.rebound_travel_m"
_PORT_SUM = "inertance, v2 + gen_force + fric_force, electrical,"
_SLOPE = "w[R_ROAD + 1, c] = speed * slope"
_SUBSTEPS = "return max(n, KINK_SUBSTEPS) if kink else n"
_OMEGA2 = "omega2 = ((veh[i, V_KS] + k_stop) * (m_s + m_u)"
_DELIVERED = "delivered = battery_params[0] * (w[R_Y + E_HARVESTED, c] - w[R_HARV0, c])"

# fmt: off
MUTATIONS = [
    # -- packing: RegenerativeAbsorber.kernel_parameters ------------------------------------
    _m("inertia_x1.5", RSA_PACK, _JTOT, _JTOT + " * 1.5", "total inertia x1.5"),
    _m("inertia_x1.01", RSA_PACK, _JTOT, _JTOT + " * 1.01", "total inertia x1.01"),
    _m("ratio_x1.01", RSA_PACK, "params[A_RATIO] = self.gear_ratio",
       "params[A_RATIO] = self.gear_ratio * 1.01", "gear ratio x1.01"),
    _m("ratings_inf", RSA_PACK, _RATINGS, "params[A_IRATED], params[A_PRATED] = np.inf, np.inf",
       "ratings ignored (rated current and power inf)"),
    _m("rated_current_inf", RSA_PACK, _RATINGS,
       "params[A_IRATED], params[A_PRATED] = np.inf, gen.kernel_ratings[1]",
       "rated current ignored (inf)"),
    _m("rated_power_inf", RSA_PACK, _RATINGS,
       "params[A_IRATED], params[A_PRATED] = gen.kernel_ratings[0], np.inf",
       "rated power ignored (inf)"),
    _m("threshold_x0.9", RSA_PACK, _VD, _VD + " * 0.9", "threshold voltage x0.9"),
    _m("threshold_0", RSA_PACK, _VD, "params[A_VD] = 0.0", "threshold voltage 0"),
    _m("coulomb_x1.1", RSA_PACK, "params[A_FC] = fr.coulomb_force_n",
       "params[A_FC] = fr.coulomb_force_n * 1.1", "Coulomb friction x1.1"),
    _m("smoothing_x2", RSA_PACK, "params[A_VS] = fr.smoothing_velocity_m_s",
       "params[A_VS] = fr.smoothing_velocity_m_s * 2.0", "friction smoothing velocity x2"),
    _m("viscous_added", RSA_PACK, "params[A_CV] = fr.viscous_coefficient_n_s_per_m",
       "params[A_CV] = fr.viscous_coefficient_n_s_per_m + 50.0",
       "viscous friction +50 N s/m added"),
    _m("mesh_x0.5", RSA_PACK, "params[A_MESH] = self.mesh_loss_factor",
       "params[A_MESH] = self.mesh_loss_factor * 0.5", "mesh-loss factor x0.5"),
    _m("emf_x1.01", RSA_PACK, "params[A_K] = gen.emf_constant_v_s_per_rad",
       "params[A_K] = gen.emf_constant_v_s_per_rad * 1.01", "emf constant x1.01"),
    _m("ra_x1.01", RSA_PACK, "params[A_RA] = gen.armature_resistance_ohm",
       "params[A_RA] = gen.armature_resistance_ohm * 1.01", "armature resistance x1.01"),
    _m("inductance_x2", RSA_PACK, "params[A_IND] = gen.inductance_h",
       "params[A_IND] = gen.inductance_h * 2.0", "inductance x2 (when > 0)"),
    _m("stroke_limits_x0.99", RSA_PACK,
       "params[A_XMIN], params[A_XMAX] = mech.stroke_min_m, mech.stroke_max_m",
       "params[A_XMIN], params[A_XMAX] = 0.99 * mech.stroke_min_m, 0.99 * mech.stroke_max_m",
       "mechanism's stroke limits x0.99 (extra)"),
    # -- packing: car_kernel_parameters -----------------------------------------------------
    _m("motion_ratio_x1.01", CAR_PACK, _MR,
       "out[V_MR], out[V_X0] = installation.motion_ratio * 1.01, installation.static_stroke_m",
       "motion ratio x1.01"),
    _m("static_stroke_+1mm", CAR_PACK, _MR,
       "out[V_MR], out[V_X0] = installation.motion_ratio, installation.static_stroke_m + 1e-3",
       "static stroke offset +1 mm"),
    _m("tyre_stiffness_x1.01", CAR_PACK, _STIFF,
       "out[V_KS], out[V_KT] = vehicle.spring_stiffness_n_per_m, "
       "vehicle.tire_stiffness_n_per_m * 1.01", "tyre stiffness x1.01"),
    _m("spring_stiffness_x1.01", CAR_PACK, _STIFF,
       "out[V_KS], out[V_KT] = vehicle.spring_stiffness_n_per_m * 1.01, "
       "vehicle.tire_stiffness_n_per_m", "spring stiffness x1.01 (extra)"),
    _m("tyre_damping_dropped", CAR_PACK, _CTG, "out[V_CT], out[V_G] = 0.0, vehicle.gravity_m_s2",
       "tyre damping dropped"),
    _m("gravity_x1.01", CAR_PACK, _CTG,
       "out[V_CT], out[V_G] = vehicle.tire_damping_n_s_per_m, vehicle.gravity_m_s2 * 1.01",
       "gravity x1.01"),
    _m("static_tyre_compression_x1.01", CAR_PACK,
       "out[V_DELTA0] = vehicle.static_tire_compression_m",
       "out[V_DELTA0] = vehicle.static_tire_compression_m * 1.01",
       "static tyre compression x1.01 (extra)"),
    _m("stop_k1_x1.1", CAR_PACK, _K1K3,
       "out[V_K1], out[V_K3] = stops.stiffness_n_per_m * 1.1, stops.cubic_stiffness_n_per_m3",
       "stop k1 x1.1"),
    _m("stop_k3_x1.1", CAR_PACK, _K1K3,
       "out[V_K1], out[V_K3] = stops.stiffness_n_per_m, stops.cubic_stiffness_n_per_m3 * 1.1",
       "stop k3 x1.1"),
    _m("stop_solid_stiffness_x1.1", CAR_PACK, _SOLID,
       "out[V_SOLID], out[V_KSOLID] = stops.solid_penetration_m, "
       "stops.solid_stiffness_n_per_m * 1.1", "stop solid stiffness x1.1"),
    _m("stop_solid_penetration_x1.1", CAR_PACK, _SOLID,
       "out[V_SOLID], out[V_KSOLID] = stops.solid_penetration_m * 1.1, "
       "stops.solid_stiffness_n_per_m", "stop solid penetration x1.1 (extra)"),
    _m("stop_onset_x1.1", CAR_PACK, _RAMP,
       "out[V_CRAMP], out[V_ONSET] = stops.damping_ramp_m, stops.solid_onset_m * 1.1",
       "stop solid onset x1.1"),
    _m("stop_damping_x1.1", CAR_PACK, "out[V_CSTOP] = stops.damping_n_s_per_m",
       "out[V_CSTOP] = stops.damping_n_s_per_m * 1.1", "stop damping x1.1"),
    _m("stop_damping_ramp_x1.1", CAR_PACK, _RAMP,
       "out[V_CRAMP], out[V_ONSET] = stops.damping_ramp_m * 1.1, stops.solid_onset_m",
       "stop damping ramp x1.1"),
    _m("stop_bump_travel_x1.01", CAR_PACK, _TRAVEL,
       "out[V_BUMP], out[V_REBOUND] = stops.bump_travel_m * 1.01, stops.rebound_travel_m",
       "bump-stop travel x1.01 (extra)"),
    _m("masses_swapped", CAR_PACK, _MASSES,
       "out[V_MS], out[V_MU] = vehicle.unsprung_mass_kg, vehicle.sprung_mass_kg",
       "sprung and unsprung mass swapped"),
    _m("sprung_mass_x1.01", CAR_PACK, _MASSES,
       "out[V_MS], out[V_MU] = vehicle.sprung_mass_kg * 1.01, vehicle.unsprung_mass_kg",
       "sprung mass x1.01"),
    _m("unsprung_mass_x1.01", CAR_PACK, _MASSES,
       "out[V_MS], out[V_MU] = vehicle.sprung_mass_kg, vehicle.unsprung_mass_kg * 1.01",
       "unsprung mass x1.01"),
    # -- packing: dampers --------------------------------------------------------------------
    _m("hydraulic_params_x1.01", "HydraulicDamper.kernel_parameters",
       "return HYDRAULIC_KIND, np.array(self.coefficients)",
       "return HYDRAULIC_KIND, np.array(self.coefficients) * 1.01",
       "hydraulic damper parameters x1.01 (extra)"),
    # -- formulas: the port and the right-hand side -----------------------------------------
    _m("port_no_velocity_squared", "rsa_port",
       _PORT_SUM, "inertance, gen_force + fric_force, electrical,",
       "rsa_port: velocity-squared term dropped"),
    _m("port_friction_sign", "rsa_port",
       _PORT_SUM, "inertance, v2 + gen_force - fric_force, electrical,",
       "rsa_port: sign of the friction force"),
    _m("linkage_friction_sign", "absorber_force_terms", "linkage = -(fc * smooth + cv * v)",
       "linkage = +(fc * smooth + cv * v)",
       "absorber_force_terms (shared with the numpy model): linkage friction sign (extra)"),
    _m("port_damping_estimate_x0.1", "rsa_port",
       "damping = lever * lever * k * k / (r_a + seen) * (1.0 + ap[A_MESH])",
       "damping = 0.1 * lever * lever * k * k / (r_a + seen) * (1.0 + ap[A_MESH])",
       "rsa_port: incremental damping (step-size input) x0.1 (extra)"),
    _m("inertance_without_mr2", "rhs_slots", "b = mr * mr * inertance", "b = inertance",
       "car_rhs: inertance b not multiplied by MR^2"),
    _m("mass_matrix_coupling_sign", "_accelerations",
       "return ((m_u + b) * q_s + b * q_u) * inv_det,",
       "return ((m_u + b) * q_s - b * q_u) * inv_det,", "car_rhs: mass-matrix coupling sign"),
    _m("stop_elastic_rate_sign", "rhs_slots",
       "elastic_rate = f_el * sd", "elastic_rate = -f_el * sd",
       "car_rhs: rebound stop's elastic energy rate sign"),
    _m("road_abs_no_abs", "rhs_slots", "w[R_DY + E_ROAD_ABS, c] = abs(f_tyre * zd_road)",
       "w[R_DY + E_ROAD_ABS, c] = f_tyre * zd_road", "car_rhs: E_ROAD_ABS without abs"),
    _m("tyre_elastic_rate_no_max", "rhs_slots",
       "tyre_elastic_rate = k_t * max(compression, 0.0) * compression_rate",
       "tyre_elastic_rate = k_t * compression * compression_rate",
       "car_rhs: tyre elastic rate without the contact condition (extra)"),
    _m("rotor_energy_x1.01", "mechanical_energy", "energy += 0.5 * ap[A_JTOT] * omega * omega",
       "energy += 0.505 * ap[A_JTOT] * omega * omega",
       "mechanical_energy: rotor kinetic energy x1.01 (extra)"),
    _m("load_magnetic_dropped", "load_magnetic",
       "return ap[A_IND] * current * (forcing - decay * current)",
       "return 0.0", "load_magnetic: sensor's magnetic power dropped (extra)"),
    # -- formulas: the integrator -----------------------------------------------------------
    _m("road_slope_not_times_speed", "_road_into", _SLOPE, "w[R_ROAD + 1, c] = slope",
       "_stage: road slope not multiplied by speed"),
    _m("rk4_weight_0.3333", "RK_METHODS",
       "[1 / 6, 1 / 3, 1 / 3, 1 / 6]", "[1 / 6, 0.3333, 1 / 3, 1 / 6]",
       "RK4 weight 1/3 -> 0.3333"),
    _m("etd_final_2.1", "_etd_final",
       "2.0 * w[R_ETD + 5, c] * n2n3", "2.1 * w[R_ETD + 5, c] * n2n3",
       "ETDRK4 final coefficient 2.0 co[5] -> 2.1 co[5]"),
    _m("magnetic_correction_dropped", "_combine_finish",
       "w[R_Y + E_HARVESTED, c] -= 0.5 * ap[A_IND] * (i_new * i_new - i_old * i_old)",
       "w[R_Y + E_HARVESTED, c] -= 0.0", "_combine: magnetic-energy correction dropped"),
    _m("substeps_1", "_substeps", _SUBSTEPS, "return 1", "_substeps: sub-step count forced to 1"),
    _m("kink_substeps_disabled", "_substeps",
       _SUBSTEPS, "return n", "_substeps: kink sub-steps disabled"),
    _m("road_sample_criterion_disabled", "substeps_for",
       "road_rate / ROAD_SAMPLES_PER_STEP)", "0.0)",
       "substeps_for: road-sample criterion disabled"),
    _m("stiffest_rate_no_stops", "mode_traces", _OMEGA2,
       "omega2 = ((veh[i, V_KS] + 0.0 * k_stop) * (m_s + m_u)",
       "stiffest_rate: stop stiffness ignored"),
    _m("fine_solid_depth_not_updated", "_substep_slots",
       "w[R_STATS + S_SOLID_MAX, c] = max(w[R_STATS + S_SOLID_MAX, c], depth)",
       "w[R_STATS + S_SOLID_MAX, c] = w[R_STATS + S_SOLID_MAX, c]",
       "sub-step path: solid-depth statistic not updated"),
    _m("failure_restore_skipped", "_advance_chunks", _RESTORE,
       _RESTORE.replace("w[R_YSTART + j, c]", "w[R_Y + j, c]"),
       "failed car not restored to its last valid state"),
    _m("battery_efficiency_twice", "_advance_chunks", _DELIVERED,
       "delivered = battery_params[0] * battery_params[0] * "
       "(w[R_Y + E_HARVESTED, c] - w[R_HARV0, c])", "battery efficiency applied twice"),
    _m("wk_input_wheel", "_weight_rows",
       "state, c, w[R_AUX + X_AS, c])", "state, c, w[R_AUX + X_AU, c])",
       "W_k filter input from the wheel instead of the body"),
    _m("road_not_resampled_at_nodes", "_stage_road", "    if rk_c[st] != rk_c[st - 1]:",
       "    if False:", "_stage_road: road sampled at the step's start only (extra)"),
    _m("substep_time_no_elapsed", "_substep_slots",
       "w[R_TSUB, c] = t0[first + c] + step * h + elapsed",
       "w[R_TSUB, c] = t0[first + c] + step * h",
       "sub-step path: stage times ignore the elapsed part (extra)"),
    _m("substep_etd_not_resized", "_substep_slots",
       "if inductive and (iw[I_REDO, c] != 0 or iw[I_FIRST_SUB, c] == 0):",
       "if inductive and iw[I_REDO, c] != 0:",
       "sub-step path: ETD coefficients not recomputed for later sub-steps (extra)"),
    _m("fine_steps_count_off", "_substep_slots", "w[R_STATS + S_FINE_STEPS, c] -= 1  # count",
       "w[R_STATS + S_FINE_STEPS, c] -= 0  # count", "sub-step counter off by one (extra)"),
    _m("dynamic_tyre_load_no_mu", "_accumulate_rows",
       "static = (w[R_VEH + V_MS, c] + w[R_VEH + V_MU, c]) * w[R_VEH + V_G, c]",
       "static = w[R_VEH + V_MS, c] * w[R_VEH + V_G, c]",
       "_accumulate: dynamic tyre load about the sprung weight only (extra)"),
    _m("liftoff_threshold", "_accumulate_rows",
       "if run and f_t <= 0.0 else", "if run and f_t < -1.0 else",
       "_accumulate: lift-off never counted (extra)"),
    _m("solid_depth_ignores_rebound", "_solid_depth",
       "return max(-bump - s, s - rebound) - solid",
       "return -bump - s - solid",
       "_solid_depth: rebound side ignored (extra)"),
    _m("etd_stage3_history", "_etd_stage",
       "return w[R_ETD + 2, c] * w[R_HIST + 1, c] + w[R_ETD + 3, c] * n3",
       "return w[R_ETD + 2, c] * w[R_HIST, c] + w[R_ETD + 3, c] * n3",
       "ETDRK4 stage 3 from the wrong stage's current (extra)"),
    _m("phi_series_truncated", "phi_functions", "for j in range(18):", "for j in range(3):",
       "phi_functions: series cut to 3 terms (extra)"),
    # the road's work from its identity, the redo of unforeseen kinks, the road's lead-in
    _m("road_work_no_elastic_change", "_book_road_work",
       "w[R_Y + E_ROAD, c] = w[r_from + E_ROAD, c] + (elastic + h * (tyre_loss + w[R_WHEEL, c]))",
       "w[R_Y + E_ROAD, c] = w[r_from + E_ROAD, c] + h * (tyre_loss + w[R_WHEEL, c])",
       "_book_road_work: the tyre's elastic energy change dropped (extra)"),
    _m("road_work_body_velocity", "_physics_step", _FV_STAGE,
       _FV_STAGE.replace("w[R_YST + VU, c]", "w[R_YST + VS, c]"),
       "_book_road_work: the wheel's power from the body's velocity (extra)"),
    _m("kink_redo_disabled", "_physics_step", "if finite and iw[I_BRANCHES, c] != _branches(",
       "if False and iw[I_BRANCHES, c] != _branches(",
       "unforeseen kinks in one-step physics steps not redone (extra)"),
    _m("kink_redo_disabled_in_substeps", "_substep_slots",
       "and h_fine * KINK_SUBSTEPS > h * (1.0 + 1e-9)",
       "and False",
       "unforeseen kinks in sub-steps not redone (extra)"),
    _m("branches_ignore_the_bump_stop", "_branches", "        bits += 2\n", "        bits += 0\n",
       "_branches: the bump stop's engagement not a branch (extra)"),
    _m("no_press_branch_disabled", "_book_road_work",
       "    if w[R_WHEEL + 1, c] > 0.0:\n", "    if True:\n",
       "_book_road_work: a step without tyre force books the identity anyway (extra)"),
    _m("redo_keeps_failed_code", "_substep_cars", "    iw[I_CODE, c] = iw[I_CODE_START, c]\n",
       "", "sub-steps keep the status code of the discarded or full-step stages (extra)"),
    _m("ledger_scale_no_fallback", "_relative",
       "scale = np.where(throughput > 0.0, throughput, fallback_scale)", "scale = throughput",
       "energy_balance_error: no scale where the road did no work (extra)"),
    _m("lead_in_linear_ramp", "blend_in",
       "w = u * u * u * (10.0 + u * (6.0 * u - 15.0))", "w = u",
       "blend_in: a linear ramp (a slope jump at both ends) (extra)"),
    _m("vdv_sum_without_h", "_accumulate_rows", "aw4 + a_w * a_w * a_w * a_w * h if run",
       "aw4 + a_w * a_w * a_w * a_w if run", "_accumulate: ∫ a_w^4 dt without dt (extra)"),
    _m("max_deflection_no_abs", "_accumulate_rows", "max(smax, abs(s)) if run else smax",
       "max(smax, s) if run else smax", "_accumulate: max deflection signed (extra)"),
    _m("rebound_hits_count_samples", "_accumulate_rows",
       "rebound_hits_new = rebound_hits + max(in_rebound - was_rebound, 0.0)",
       "rebound_hits_new = rebound_hits + in_rebound",
       "_accumulate: rebound hits count samples in contact (extra)"),
    _m("battery_capacity_ignored", "_advance_chunks",
       "stored = min(delivered, (1.0 - battery[i, B_SOC]) * battery_params[1])",
       "stored = delivered", "battery: a full battery still stores (extra)"),
    _m("sensor_road_at_step_start", "_advance_chunks",
       "spacing, distance0[i] + speed[i] * t_end, speed[i])",
       "spacing, distance0[i] + speed[i] * t0[i], speed[i])",
       "sensors: road elevation from the interval's start (extra)"),
]
# fmt: on
BY_NAME = {m.name: m for m in MUTATIONS}


# -- locating -----------------------------------------------------------------------------------
def _scopes(tree: ast.Module):
    """(qualified name, node) of every function, method and module-level assignment target."""
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name):
                    yield target.id, node
    stack = [("", node) for node in tree.body]
    while stack:
        prefix, node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield name, node
            stack.extend((name + ".", child) for child in node.body)


def scope_index(package: Path = PACKAGE) -> dict[str, list[tuple[Path, int, int]]]:
    """Every scope of the package: qualified name -> [(file, start offset, end offset)]."""
    index: dict[str, list[tuple[Path, int, int]]] = {}
    for path in sorted(package.rglob("*.py")):
        text = path.read_text()
        starts = [0]
        for line in text.splitlines(keepends=True):
            starts.append(starts[-1] + len(line))
        for name, node in _scopes(ast.parse(text)):
            span = (starts[node.lineno - 1] + node.col_offset,
                    starts[node.end_lineno - 1] + node.end_col_offset)  # fmt: skip
            index.setdefault(name, []).append((path, *span))
    return index


_TOKEN = re.compile(r"\w+|\S")


def _pattern(old: str) -> re.Pattern:
    """``old`` as a regular expression that ignores spacing and line breaks between tokens
    (two words still need some space between them)."""
    tokens = _TOKEN.findall(old)
    if not tokens:
        raise ValueError("a mutation's old text has no tokens")
    parts = [re.escape(tokens[0])]
    for before, token in itertools.pairwise(tokens):
        words = re.fullmatch(r"\w", before[-1]) and re.fullmatch(r"\w", token[0])
        parts.append((r"\s+" if words else r"\s*") + re.escape(token))
    if re.fullmatch(r"\w", tokens[0][0]):  # whole words only: "return n" is not "return nu"
        parts.insert(0, r"(?<!\w)")
    if re.fullmatch(r"\w", tokens[-1][-1]):
        parts.append(r"(?!\w)")
    return re.compile("".join(parts))


def locate(mutation: Mutation, index: dict | None = None) -> tuple[Path, int, int]:
    """The file of ``mutation``'s scope and the span of its one match of ``old`` there."""
    places = (index if index is not None else scope_index()).get(mutation.scope, [])
    if len(places) != 1:
        raise ValueError(f"{mutation.name}: the scope {mutation.scope!r} is defined "
                         f"{len(places)} times in the package, need exactly 1")  # fmt: skip
    path, start, end = places[0]
    text = path.read_text()
    matches = list(_pattern(mutation.old).finditer(text, start, end))
    if len(matches) != 1:
        raise ValueError(
            f"{mutation.name}: {mutation.old!r} occurs {len(matches)} times in "
            f"{mutation.scope} ({path.relative_to(PACKAGE)}), need exactly 1"
        )
    return path, matches[0].start(), matches[0].end()


def mutated_text(mutation: Mutation, index: dict | None = None) -> tuple[Path, str]:
    """The file of ``mutation`` and its text with the mutation applied."""
    path, start, end = locate(mutation, index)
    text = path.read_text()
    text = text[:start] + mutation.new.strip() + text[end:]
    try:  # a mutant that does not parse would fail every test: caught, but proving nothing
        ast.parse(text)
    except SyntaxError as error:
        raise ValueError(
            f"{mutation.name}: the mutated {path.name} does not parse: {error}"
        ) from None
    return path, text


# -- applying and restoring ---------------------------------------------------------------------
def _backup_path(target: Path) -> Path:
    return BACKUP_DIR / (quote(target.relative_to(REPO).as_posix(), safe="") + ".orig")


def recover_leftovers() -> list[Path]:
    """Restore any file a killed runner left mutated (its backup outlives the runner)."""
    restored = []
    if BACKUP_DIR.is_dir():
        for backup in sorted(BACKUP_DIR.glob("*.orig")):
            target = REPO / unquote(backup.name[: -len(".orig")])
            shutil.copyfile(backup, target)
            backup.unlink()
            restored.append(target)
    return restored


class _Terminated(Exception):
    pass


def _raise_terminated(signum, frame):
    raise _Terminated(f"signal {signum}")


@contextlib.contextmanager
def applied(mutation: Mutation):
    """The source file with the mutation in place; restored on every way out."""
    target, text = mutated_text(mutation)
    original = target.read_bytes()
    BACKUP_DIR.mkdir(parents=True, exist_ok=True)
    backup = _backup_path(target)
    backup.write_bytes(original)
    previous = {s: signal.signal(s, _raise_terminated) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        target.write_text(text)
        yield target
    finally:
        target.write_bytes(original)
        backup.unlink(missing_ok=True)
        for s, handler in previous.items():
            signal.signal(s, handler)
        digest = hashlib.sha256(target.read_bytes()).hexdigest()
        assert digest == hashlib.sha256(original).hexdigest(), f"{target} not restored"


# -- running ----------------------------------------------------------------------------------
_FAILED = re.compile(r"^(FAILED|ERROR) (\S+)", re.MULTILINE)
_ERROR_LINE = re.compile(r"^E +(\S.*)$", re.MULTILINE)  # pytest's first line of the reason


def run_pytest(tests: list[str], cache_dir: Path, timeout_s: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"), NUMBA_CACHE_DIR=str(cache_dir))
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    start = time.monotonic()
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        output, _ = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
        return {"outcome": "timeout", "first_failure": None, "message": None,
                "seconds": time.monotonic() - start, "returncode": None}  # fmt: skip
    except BaseException:
        process.terminate()
        process.wait()
        raise
    failure = _FAILED.search(output)
    if process.returncode == 0:
        outcome = "survived"
    elif failure:
        outcome = "caught"
    else:  # pytest itself failed (collection, usage): not a verdict
        outcome = "error"
    reason = _ERROR_LINE.search(output)
    tail = output.strip().splitlines()[-1] if output.strip() else ""
    return {
        "outcome": outcome,
        "first_failure": failure.group(2) if failure else None,
        "message": (reason.group(1) if reason else tail)[:160],
        "seconds": round(time.monotonic() - start, 1),
        "returncode": process.returncode,
    }


def run_mutation(mutation: Mutation, stages: list[tuple[str, list[str]]], timeout_s: float):
    results = []
    cache_dir = Path(tempfile.mkdtemp(prefix="mutant_numba_"))
    try:
        with applied(mutation):
            for stage, tests in stages:
                result = run_pytest(tests, cache_dir, timeout_s)
                result["stage"] = stage
                results.append(result)
                print(f"  [{stage}] {result['outcome']} {result['first_failure'] or ''} "
                      f"({result['seconds']} s)", flush=True)  # fmt: skip
                if result["outcome"] != "survived":
                    break
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    return results


def load_record(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def save_record(path: Path, record: dict) -> None:
    path.write_text(json.dumps(record, indent=1, sort_keys=True))


# -- the table --------------------------------------------------------------------------------
def _verdict(runs: list[dict] | None) -> str:
    if not runs:
        return "not run"
    last = runs[-1]
    if last["outcome"] == "caught":
        return f"`{last['first_failure'].split('::')[-1]}` ({last['stage']})"
    return f"{last['outcome']} ({', '.join(r['stage'] for r in runs)})"


def render_table(record: dict, after: dict, notes: dict[str, str]) -> str:
    """One row per mutation: the first failing test of the suite as it was (fast selection,
    then the rest), and for what it missed, the first failing test of ``after``."""
    lines = ["| # | mutation | scope | suite before: first failing test (stage) | "
             "after: new test that fails | note |",
             "|---:|---|---|---|---|---|"]  # fmt: skip
    for number, mutation in enumerate(MUTATIONS, 1):
        runs = record.get(mutation.name)
        if not runs:
            continue
        survived = runs[-1]["outcome"] == "survived"
        then = _verdict(after.get(mutation.name)) if survived else ""
        lines.append(f"| {number} | {mutation.what} | `{mutation.scope}` | "
                     f"{_verdict(runs)} | {then} | {notes.get(mutation.name, '')} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="mutations to run (see --list)")
    parser.add_argument("--all", action="store_true", help="run every mutation")
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--check", action="store_true",
                        help="check that each mutation matches exactly once")  # fmt: skip
    parser.add_argument("--tests", nargs="+", default=list(FAST_TESTS),
                        help="the first stage's pytest selection")  # fmt: skip
    parser.add_argument("--full-for-survivors", action="store_true",
                        help="run the whole suite on what the first stage misses")  # fmt: skip
    parser.add_argument("--skip-done", action="store_true",
                        help="skip mutations the record already has a verdict for")  # fmt: skip
    parser.add_argument("--timeout", type=float, default=3600.0, help="per stage (s)")
    parser.add_argument("--record", type=Path, default=DEFAULT_RECORD)
    parser.add_argument("--table", type=Path, help="write the record as a markdown table")
    parser.add_argument("--after", type=Path, help="a second record: the survivors re-run")
    parser.add_argument("--notes", type=Path, help="JSON {mutation: note} for the table")
    args = parser.parse_args(argv)

    for path in recover_leftovers():
        print(f"restored {path} left mutated by an interrupted run", file=sys.stderr)
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:34s} {m.scope:40s} {m.what}")
        return 0
    if args.check:
        index, bad = scope_index(), []
        for m in MUTATIONS:
            try:
                locate(m, index)
            except ValueError as error:
                bad.append(str(error))
        print("\n".join(bad) if bad else f"{len(MUTATIONS)} apply")
        return 1 if bad else 0
    record = load_record(args.record)
    if args.table:
        notes = json.loads(args.notes.read_text()) if args.notes else {}
        after = load_record(args.after) if args.after else {}
        args.table.write_text(render_table(record, after, notes))
        return 0
    names = [m.name for m in MUTATIONS] if args.all else args.names
    unknown = [n for n in names if n not in BY_NAME]
    if unknown:
        parser.error(f"unknown mutations {unknown}; see --list")
    stages = [("fast" if args.tests == list(FAST_TESTS) else "selection", args.tests)]
    if args.full_for_survivors:  # the rest of the suite (the first stage passed already)
        stages.append(("rest", ["tests", *(f"--ignore={t}" for t in args.tests)]))
    for name in names:
        if args.skip_done and record.get(name, [{}])[-1].get("outcome") in ("caught", "survived"):
            continue
        print(f"{name}: {BY_NAME[name].what}", flush=True)
        try:
            record[name] = run_mutation(BY_NAME[name], stages, args.timeout)
        except (KeyboardInterrupt, _Terminated):
            print("interrupted; the source is restored", file=sys.stderr)
            return 130
        save_record(args.record, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
