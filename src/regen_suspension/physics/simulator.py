"""Batched, fixed-step simulator of N quarter cars, each on its own road.

One compiled kernel (numba) advances every car by one control interval: an integer number of
physics sub-steps of an explicit Runge-Kutta method, the command held (zero-order hold). The
equations are the pure formulas of the physics modules (mechanism, generator, absorber,
dampers, quarter car), compiled here, not written again. Alongside the state the kernel
integrates, with the same Runge-Kutta stages, every energy flow (road input, tyre and stop
damping, damper dissipation, harvested, copper, threshold, friction), so the energy ledger
closes to the integrator's accuracy; it also streams the ISO 2631-1 W_k filter and the ride
statistics sample by sample. Why numba: a single car must run a physics step in a few
microseconds (``docs/performance.md``), far below numpy's per-call overhead.

Deterministic: no randomness inside; roads and initial states come from the caller's seeds.
"""

from __future__ import annotations

import math
import types
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, model_validator

from ..config import FrozenModel
from ..metrics.iso2631 import filter_step, wk_discrete
from .absorber import PaperForceModel, RegenerativeAbsorber, absorber_force_terms
from .battery import Battery
from .damper import (
    HydraulicDamper,
    LinearDamper,
    digressive_damper_force,
    linear_damper_force,
)
from .generator import (
    ResistiveGenerator,
    inductive_current_rate,
    machine_power_split,
    quasi_static_current,
)
from .mechanism import arm_transmission
from .quarter_car import Installation, QuarterCar, stop_elastic, stop_force, tyre_force
from .road import RoadProfile, road_elevations, road_sample

# The pure formulas (marked @formula in their modules) are compiled into the kernel.
_arm = arm_transmission
_absorber_terms = absorber_force_terms
_quasi_static_current = quasi_static_current
_current_rate = inductive_current_rate
_power_split = machine_power_split
_digressive = digressive_damper_force
_tyre = tyre_force
_stop = stop_force
_stop_elastic = stop_elastic

# -- layouts ----------------------------------------------------------------------------------
# per-car state: positions and velocities (m, m/s), armature current (A), energies (J)
ZS, ZU, VS, VU, CURRENT = 0, 1, 2, 3, 4
E_ROAD, E_TYRE, E_STOP, E_DAMPER, E_HARVESTED, E_COPPER, E_THRESHOLD, E_FRICTION = range(5, 13)
E_ROAD_ABS = 13  # ∫ |road power| dt: the energy throughput that scales the ledger error
N_STATE = 14
ENERGY_NAMES = (
    "road_input", "tire_damping", "end_stop_damping", "damper", "harvested", "copper",
    "threshold", "friction",
)  # fmt: skip
# per-car vehicle parameters
(V_MS, V_MU, V_KS, V_KT, V_CT, V_G, V_BUMP, V_REBOUND, V_K1, V_K3, V_CSTOP, V_MR, V_X0,
 V_DELTA0, V_SOLID, V_KSOLID) = range(16)  # fmt: skip
N_VEHICLE = 16
# absorber kinds and parameters
LINEAR, HYDRAULIC, RSA = 0, 1, 2
(A_REST, A_TOGGLE, A_FOLD, A_HALFP, A_XMIN, A_XMAX, A_RATIO, A_JTOT, A_MESH, A_FC, A_CV, A_VS,
 A_K, A_RA, A_IND, A_VD, A_IRATED, A_PRATED) = range(18)  # fmt: skip
N_ABSORBER = 18
# per-sample auxiliary outputs of the right-hand side
X_AS, X_AU, X_S, X_SD, X_FT, X_PHARV, X_STROKE, X_CURRENT, X_ROTOR = range(9)
N_AUX = 9
#: channels of ``QuarterCarSimulator.sensors``: the auxiliary outputs at the end of the last
#: control interval, then the road elevation under the tyre
SENSOR_NAMES = (
    "body_accel_m_s2", "wheel_accel_m_s2", "deflection_m", "deflection_rate_m_s",
    "tire_force_n", "harvested_power_w", "stroke_m", "current_a", "rotor_speed_rad_s", "road_m",
)  # fmt: skip
N_SENSOR = N_AUX + 1
# per-car running statistics (rectangle rule over the sub-step samples)
(S_TIME, S_AW2, S_AW4, S_AWMAX, S_AS2, S_S2, S_SMAX, S_DF2, S_LIFTOFF, S_BUMP_HITS,
 S_REBOUND_HITS, S_IN_BUMP, S_IN_REBOUND) = range(13)  # fmt: skip
N_STATS = 13
# recorded trace channels
TRACE_NAMES = (
    "time_s", "road_m", "body_m", "wheel_m", "deflection_m", "body_accel_m_s2",
    "weighted_accel_m_s2", "tire_force_n", "harvested_power_w", "stroke_m",
)  # fmt: skip
N_TRACE = len(TRACE_NAMES)
# per-car battery state: state of charge, energy stored (J), energy curtailed (J)
B_SOC, B_STORED, B_CURTAILED = range(3)
#: per-car status codes (``QuarterCarSimulator.status``): a failed car is frozen
FAILURE_NONE, FAILURE_STROKE, FAILURE_NONFINITE = 0, 1, 2
#: cars interleaved by one thread of the kernel
CHUNK = 16

#: Explicit Runge-Kutta methods whose stage k depends on stage k-1 only (so a tableau is
#: its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c).
RK_METHODS = {
    "rk4": ([0.0, 0.5, 0.5, 1.0], [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0.0, 0.5, 0.5, 1.0]),
    "heun": ([0.0, 1.0], [0.5, 0.5], [0.0, 1.0]),
    "euler": ([0.0], [1.0], [0.0]),
}


# -- kernel -----------------------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy", inline="always")
def _absorber(kind, ap, command, x, xd, current):
    """(inertance kg, force N, damper loss, harvested, copper, threshold, friction W,
    current A, di/dt A/s, rotor speed rad/s) at absorber stroke x (m), stroke rate xd (m/s)."""
    if kind == LINEAR:
        force = linear_damper_force(xd, command)
        return 0.0, force, -force * xd, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if kind == HYDRAULIC:
        force = _digressive(xd, ap[0], ap[1], ap[2], ap[3], ap[4], ap[5])
        return 0.0, force, -force * xd, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    _, g, g_slope = _arm(x, ap[A_REST], ap[A_TOGGLE], ap[A_FOLD], ap[A_HALFP])
    rotor_speed = ap[A_RATIO] * g * xd
    k, r_a, v_d = ap[A_K], ap[A_RA], ap[A_VD]
    if ap[A_IND] > 0.0:
        i = current
        rate = _current_rate(rotor_speed, i, command, k, r_a, ap[A_IND], v_d, ap[A_IRATED])
    else:
        i = _quasi_static_current(rotor_speed, command, k, r_a, v_d, ap[A_IRATED], ap[A_PRATED])
        rate = 0.0
    torque, harvested, copper, threshold, _ = _power_split(
        rotor_speed, i, rate, k, r_a, ap[A_IND], v_d
    )
    inertance, v2, gen_force, fric_force, fric_loss = _absorber_terms(
        g,
        g_slope,
        g,
        ap[A_JTOT],
        xd,
        ap[A_RATIO],
        torque,
        ap[A_MESH],
        ap[A_FC],
        ap[A_CV],
        ap[A_VS],
    )
    return (
        inertance,
        v2 + gen_force + fric_force,
        0.0,
        harvested,
        copper,
        threshold,
        fric_loss,
        i,
        rate,
        rotor_speed,
    )


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs(y, veh, kind, ap, command, z_road, zd_road, dy, aux):
    """Time derivative of one car's state; fills ``aux``; returns a status code
    (0 ok, 1 the absorber stroke left the mechanism's stroke and was held inside it)."""
    status = 0
    s = y[ZS] - y[ZU]
    sd = y[VS] - y[VU]
    mr = veh[V_MR]
    x = veh[V_X0] + mr * s
    if kind == RSA:
        margin = 1e-6 * (ap[A_XMAX] - ap[A_XMIN])
        if x <= ap[A_XMIN] + margin or x >= ap[A_XMAX] - margin:
            status = 1
            x = min(max(x, ap[A_XMIN] + margin), ap[A_XMAX] - margin)
    (
        inertance,
        f_abs,
        p_damper,
        p_harv,
        p_copper,
        p_threshold,
        p_friction,
        current,
        current_rate,
        rotor_speed,
    ) = _absorber(kind, ap, command, x, mr * sd, y[CURRENT])
    b = mr * mr * inertance
    f_wheel = mr * f_abs

    m_s, m_u, g = veh[V_MS], veh[V_MU], veh[V_G]
    f_spring = m_s * g - veh[V_KS] * s
    f_stop = _stop(
        s,
        sd,
        veh[V_BUMP],
        veh[V_REBOUND],
        veh[V_K1],
        veh[V_K3],
        veh[V_SOLID],
        veh[V_KSOLID],
        veh[V_CSTOP],
    )
    compression = veh[V_DELTA0] + z_road - y[ZU]
    compression_rate = zd_road - y[VU]
    f_tyre = _tyre(compression, compression_rate, veh[V_KT], veh[V_CT])

    q_s = -m_s * g + f_spring + f_wheel + f_stop
    q_u = -m_u * g - f_spring - f_wheel - f_stop + f_tyre
    inv_det = 1.0 / (m_s * m_u + b * (m_s + m_u))
    a_s = ((m_u + b) * q_s + b * q_u) * inv_det
    a_u = (b * q_s + (m_s + b) * q_u) * inv_det

    # d/dt of the stops' elastic energy, to separate their damping loss
    elastic_rate = 0.0
    if s < -veh[V_BUMP]:
        f_el, _ = _stop_elastic(-veh[V_BUMP] - s, veh[V_K1], veh[V_K3], veh[V_SOLID], veh[V_KSOLID])
        elastic_rate = -f_el * sd
    elif s > veh[V_REBOUND]:
        f_el, _ = _stop_elastic(
            s - veh[V_REBOUND], veh[V_K1], veh[V_K3], veh[V_SOLID], veh[V_KSOLID]
        )
        elastic_rate = f_el * sd
    tyre_elastic_rate = veh[V_KT] * max(compression, 0.0) * compression_rate

    dy[ZS] = y[VS]
    dy[ZU] = y[VU]
    dy[VS] = a_s
    dy[VU] = a_u
    dy[CURRENT] = current_rate
    dy[E_ROAD] = f_tyre * zd_road
    dy[E_ROAD_ABS] = abs(f_tyre * zd_road)
    dy[E_TYRE] = f_tyre * compression_rate - tyre_elastic_rate
    dy[E_STOP] = -f_stop * sd - elastic_rate
    dy[E_DAMPER] = p_damper
    dy[E_HARVESTED] = p_harv
    dy[E_COPPER] = p_copper
    dy[E_THRESHOLD] = p_threshold
    dy[E_FRICTION] = p_friction

    aux[X_AS] = a_s
    aux[X_AU] = a_u
    aux[X_S] = s
    aux[X_SD] = sd
    aux[X_ROTOR] = rotor_speed
    aux[X_FT] = f_tyre
    aux[X_PHARV] = p_harv
    aux[X_STROKE] = x
    aux[X_CURRENT] = current
    return status


@numba.njit(cache=True, error_model="numpy")
def _mechanical_energy(y, veh, kind, ap, z_road):
    """Kinetic + potential energy (J) of one car: masses, absorber rotor train, spring,
    gravity, tyre, stops and the armature's magnetic energy."""
    s = y[ZS] - y[ZU]
    sd = y[VS] - y[VU]
    m_s, m_u, g = veh[V_MS], veh[V_MU], veh[V_G]
    energy = 0.5 * m_s * y[VS] ** 2 + 0.5 * m_u * y[VU] ** 2
    energy += -m_s * g * s + 0.5 * veh[V_KS] * s * s
    energy += m_s * g * y[ZS] + m_u * g * y[ZU]
    compression = veh[V_DELTA0] + z_road - y[ZU]
    energy += 0.5 * veh[V_KT] * max(compression, 0.0) ** 2
    _, bump_energy = _stop_elastic(
        -veh[V_BUMP] - s, veh[V_K1], veh[V_K3], veh[V_SOLID], veh[V_KSOLID]
    )
    _, rebound_energy = _stop_elastic(
        s - veh[V_REBOUND], veh[V_K1], veh[V_K3], veh[V_SOLID], veh[V_KSOLID]
    )
    stop_energy = bump_energy + rebound_energy
    energy += stop_energy
    if kind == RSA:
        x = veh[V_X0] + veh[V_MR] * s
        margin = 1e-6 * (ap[A_XMAX] - ap[A_XMIN])
        x = min(max(x, ap[A_XMIN] + margin), ap[A_XMAX] - margin)
        _, gx, _ = _arm(x, ap[A_REST], ap[A_TOGGLE], ap[A_FOLD], ap[A_HALFP])
        omega = gx * veh[V_MR] * sd
        energy += 0.5 * ap[A_JTOT] * omega * omega + 0.5 * ap[A_IND] * y[CURRENT] ** 2
    return energy


def _advance_cars(
    y,
    veh,
    kind,
    ap,
    road,
    spacing,
    distance0,
    speed,
    t0,
    h,
    rk_a,
    rk_b,
    rk_c,
    wk_blocks,
    wk_b,
    wk_c,
    wk_d,
    wk_state,
    stats,
    battery,
    battery_params,
    status,
    sensors,
    command,
    n_sub,
    trace,
    record,
):
    """Advance every car by ``n_sub`` physics steps. Cars are taken in chunks, the chunks in
    parallel in the batched variant; inside a chunk the cars are interleaved stage by stage
    so that the processor overlaps their independent arithmetic. Cars never interact, so the
    results do not depend on chunking or threads."""
    n_cars, n_state = y.shape
    stages = rk_b.shape[0]
    n_chunks = (n_cars + CHUNK - 1) // CHUNK
    for chunk in numba.prange(n_chunks):
        first = chunk * CHUNK
        last = min(first + CHUNK, n_cars)
        k = np.empty((CHUNK, stages, n_state))
        y_stage = np.empty((CHUNK, n_state))  # one per car: no false sharing between cars
        aux = np.empty((CHUNK, N_AUX))
        aux_dummy = np.empty((CHUNK, N_AUX))
        harvested_before = np.empty(CHUNK)
        road_z = np.empty(CHUNK)
        road_slope = np.empty(CHUNK)
        y_start = np.empty((CHUNK, n_state))  # state before the step: restored on failure
        code_now = np.zeros(CHUNK, dtype=np.int64)
        done = np.zeros(CHUNK, dtype=np.int64)  # physics steps completed by each car
        for c in range(last - first):
            harvested_before[c] = y[first + c, E_HARVESTED]
        for step in range(n_sub):
            for st in range(stages):
                for c in range(last - first):
                    i = first + c
                    if status[i] != 0:
                        continue  # a failed car stays frozen until it is restarted
                    if st == 0:
                        code_now[c] = 0
                        for j in range(n_state):
                            y_start[c, j] = y[i, j]
                        for j in range(n_state):
                            y_stage[c, j] = y[i, j]
                    else:
                        step_a = h * rk_a[st]
                        for j in range(n_state):
                            y_stage[c, j] = y[i, j] + step_a * k[c, st - 1, j]
                    if st == 0 or rk_c[st] != rk_c[st - 1]:  # RK4's middle stages share a time
                        t = t0[i] + step * h
                        distance = distance0[i] + speed[i] * (t + rk_c[st] * h)
                        road_z[c], road_slope[c] = road_sample(road[i], spacing, distance)
                    z_r, slope = road_z[c], road_slope[c]
                    out = aux[c] if st == 0 else aux_dummy[c]
                    code = _rhs(
                        y_stage[c],
                        veh[i],
                        kind,
                        ap,
                        command[i],
                        z_r,
                        speed[i] * slope,
                        k[c, st],
                        out,
                    )
                    if code != 0:
                        code_now[c] = code
                    if st == 0:
                        a_w = filter_step(wk_blocks, wk_b, wk_c, wk_d, wk_state[i], aux[c, X_AS])
                        static_load = (veh[i, V_MS] + veh[i, V_MU]) * veh[i, V_G]
                        _accumulate(
                            stats[i], aux[c], a_w, h, static_load, veh[i, V_BUMP], veh[i, V_REBOUND]
                        )
                        if record:
                            _record(trace[i, step], t0[i] + step * h, z_r, y[i], aux[c], a_w)
            for c in range(last - first):
                i = first + c
                if status[i] != 0:
                    continue
                finite = True
                for j in range(n_state):
                    acc = 0.0
                    for st in range(stages):
                        acc += rk_b[st] * k[c, st, j]
                    y[i, j] += h * acc
                    finite = finite and np.isfinite(y[i, j])
                if not finite:
                    code_now[c] = 2
                if code_now[c] != 0:  # keep the last valid state; stop this car here
                    status[i] = code_now[c]
                    for j in range(n_state):
                        y[i, j] = y_start[c, j]
                else:
                    done[c] += 1
        for c in range(last - first):
            i = first + c
            t_end = t0[i] + done[c] * h
            z_r, slope = road_sample(road[i], spacing, distance0[i] + speed[i] * t_end)
            _rhs(y[i], veh[i], kind, ap, command[i], z_r, speed[i] * slope, k[c, 0], aux[c])
            for j in range(N_AUX):
                sensors[i, j] = aux[c, j]
            sensors[i, N_AUX] = z_r
            # battery (B_SOC, B_STORED, B_CURTAILED); parameters (efficiency, capacity J)
            delivered = battery_params[0] * (y[i, E_HARVESTED] - harvested_before[c])
            stored = min(delivered, (1.0 - battery[i, B_SOC]) * battery_params[1])
            battery[i, B_SOC] += stored / battery_params[1]
            battery[i, B_STORED] += stored
            battery[i, B_CURTAILED] += delivered - stored
            t0[i] = t_end  # the car's clock: a failed car's stops at its last valid state
    worst = 0
    for i in range(n_cars):
        worst = max(worst, status[i])
    return worst


@numba.njit(cache=True, error_model="numpy", inline="always")
def _accumulate(stats, aux, a_w, h, static_load, bump_travel, rebound_travel):
    """Ride statistics of one sample (rectangle rule over the physics samples)."""
    s = aux[X_S]
    stats[S_TIME] += h
    stats[S_AW2] += a_w * a_w * h
    stats[S_AW4] += a_w * a_w * a_w * a_w * h
    stats[S_AWMAX] = max(stats[S_AWMAX], abs(a_w))
    stats[S_AS2] += aux[X_AS] * aux[X_AS] * h
    stats[S_S2] += s * s * h
    stats[S_SMAX] = max(stats[S_SMAX], abs(s))
    dynamic = aux[X_FT] - static_load
    stats[S_DF2] += dynamic * dynamic * h
    if aux[X_FT] <= 0.0:
        stats[S_LIFTOFF] += h
    in_bump = 1.0 if s < -bump_travel else 0.0
    in_rebound = 1.0 if s > rebound_travel else 0.0
    stats[S_BUMP_HITS] += max(in_bump - stats[S_IN_BUMP], 0.0)
    stats[S_REBOUND_HITS] += max(in_rebound - stats[S_IN_REBOUND], 0.0)
    stats[S_IN_BUMP] = in_bump
    stats[S_IN_REBOUND] = in_rebound


@numba.njit(cache=True, error_model="numpy", inline="always")
def _record(row, t, z_r, y, aux, a_w):
    row[0] = t
    row[1] = z_r
    row[2] = y[ZS]
    row[3] = y[ZU]
    row[4] = aux[X_S]
    row[5] = aux[X_AS]
    row[6] = a_w
    row[7] = aux[X_FT]
    row[8] = aux[X_PHARV]
    row[9] = aux[X_STROKE]


def _renamed(function, name):
    """A copy of ``function`` under another name: numba's on-disk cache is keyed by the
    function's name, so the serial and parallel compilations need distinct names."""
    copy = types.FunctionType(function.__code__, function.__globals__, name)
    copy.__qualname__ = name
    return copy


_advance_serial = numba.njit(cache=True, error_model="numpy")(_advance_cars)
_advance_parallel = numba.njit(cache=True, error_model="numpy", parallel=True)(
    _renamed(_advance_cars, "_advance_cars_parallel")
)
#: From this many cars on, the batch is advanced on all cores.
PARALLEL_MIN_CARS = 32


@numba.njit(cache=True, error_model="numpy")
def _energies(y, veh, kind, ap, road, spacing, distance):
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        z_r, _ = road_sample(road[i], spacing, distance[i])
        out[i] = _mechanical_energy(y[i], veh[i], kind, ap, z_r)
    return out


# -- configuration ----------------------------------------------------------------------------
class SimulationConfig(FrozenModel):
    """Time stepping: physics sub-steps of ``physics_step_s`` inside each control interval."""

    physics_step_s: float = Field(1e-3, gt=0, le=0.01, description="integrator step (s)")
    control_interval_s: float = Field(1e-2, gt=0, description="command hold time (s)")
    integrator: Literal["rk4", "heun", "euler"] = "rk4"

    @model_validator(mode="after")
    def _whole_substeps(self) -> SimulationConfig:
        ratio = self.control_interval_s / self.physics_step_s
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"control_interval_s={self.control_interval_s} is not a whole number of "
                f"physics steps of physics_step_s={self.physics_step_s} (ratio {ratio:.6g})"
            )
        return self

    @property
    def substeps(self) -> int:
        return round(self.control_interval_s / self.physics_step_s)


Absorber = LinearDamper | HydraulicDamper | RegenerativeAbsorber


def absorber_kernel_parameters(absorber: Absorber) -> tuple[int, np.ndarray]:
    """(kind code, parameter vector) for the kernel; rejects what the simulator cannot run."""
    if isinstance(absorber, LinearDamper):
        return LINEAR, np.zeros(N_ABSORBER)
    if isinstance(absorber, HydraulicDamper):
        params = np.zeros(N_ABSORBER)
        params[:6] = absorber.coefficients
        return HYDRAULIC, params
    if isinstance(absorber, RegenerativeAbsorber):
        if isinstance(absorber.force_model, PaperForceModel):
            raise ValueError(
                "the paper force model is not energy-consistent and cannot drive a vehicle "
                "model; use the physical force model"
            )
        gen = absorber.generator
        if not isinstance(gen, ResistiveGenerator):
            raise ValueError(
                "the quarter car needs a load-controllable generator (kind 'resistive'); the "
                "test-bench law has no load command (see calibrate_to_test_bench)"
            )
        mech = absorber.mechanism
        params = np.empty(N_ABSORBER)
        params[[A_REST, A_TOGGLE, A_FOLD, A_HALFP]] = mech.closure_coefficients
        params[A_XMIN], params[A_XMAX] = mech.stroke_min_m, mech.stroke_max_m
        params[A_RATIO] = absorber.gear_ratio
        params[A_JTOT] = absorber.total_inertia_kg_m2
        params[A_MESH] = absorber.mesh_loss_factor
        fr = absorber.friction
        params[A_FC] = fr.coulomb_force_n
        params[A_CV] = fr.viscous_coefficient_n_s_per_m
        params[A_VS] = fr.smoothing_velocity_m_s
        params[A_K] = gen.emf_constant_v_s_per_rad
        params[A_RA] = gen.armature_resistance_ohm
        params[A_IND] = gen.inductance_h
        params[A_VD] = gen.threshold_voltage_v
        params[A_IRATED], params[A_PRATED] = gen.kernel_ratings
        return RSA, params
    raise TypeError(f"unknown absorber type {type(absorber).__name__}")


def vehicle_kernel_parameters(vehicle: QuarterCar, installation: Installation) -> np.ndarray:
    stops = vehicle.end_stops
    out = np.empty(N_VEHICLE)
    out[V_MS], out[V_MU] = vehicle.sprung_mass_kg, vehicle.unsprung_mass_kg
    out[V_KS], out[V_KT] = vehicle.spring_stiffness_n_per_m, vehicle.tire_stiffness_n_per_m
    out[V_CT], out[V_G] = vehicle.tire_damping_n_s_per_m, vehicle.gravity_m_s2
    out[V_BUMP], out[V_REBOUND] = stops.bump_travel_m, stops.rebound_travel_m
    out[V_K1], out[V_K3] = stops.stiffness_n_per_m, stops.cubic_stiffness_n_per_m3
    out[V_CSTOP] = stops.damping_n_s_per_m
    out[V_MR], out[V_X0] = installation.motion_ratio, installation.static_stroke_m
    out[V_DELTA0] = vehicle.static_tire_compression_m
    out[V_SOLID], out[V_KSOLID] = stops.solid_penetration_m, stops.solid_stiffness_n_per_m
    return out


@dataclass(frozen=True)
class RunSums:
    """Cumulative per-car quantities since reset (arrays [N]); metrics are computed from it."""

    duration_s: np.ndarray
    energies_j: dict[str, np.ndarray]
    road_energy_throughput_j: np.ndarray  # ∫ |P_road| dt
    mechanical_energy_change_j: np.ndarray
    sum_weighted_accel_sq: np.ndarray  # ∫ a_w^2 dt (m^2/s^3)
    sum_weighted_accel_4: np.ndarray  # ∫ a_w^4 dt
    max_weighted_accel: np.ndarray
    sum_body_accel_sq: np.ndarray
    sum_deflection_sq: np.ndarray
    max_deflection: np.ndarray
    sum_dynamic_tire_load_sq: np.ndarray
    liftoff_time_s: np.ndarray
    bump_stop_hits: np.ndarray
    rebound_stop_hits: np.ndarray
    static_tire_load_n: np.ndarray
    battery_soc: np.ndarray
    battery_energy_j: np.ndarray
    curtailed_energy_j: np.ndarray


def _check_speeds(speeds: np.ndarray) -> None:
    if not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise ValueError(f"speed_m_s must be finite and > 0; got {speeds.tolist()}")


def _check_spacing(roads: Sequence[RoadProfile], spacing: float) -> None:
    if any(r.spacing_m != spacing for r in roads):
        raise ValueError("all roads of a batch need the same spacing_m")


class StrokeLimitError(RuntimeError):
    """The absorber's stroke reached its mechanism's singular end during a simulation."""


class QuarterCarSimulator:
    """N quarter cars carrying one absorber design; vehicles (and commands) may differ.

    ``reset(roads, speeds)`` places each car at static equilibrium on its road; ``step(command)``
    advances one control interval. Commands: load resistance (ohm, 0 to inf) for the RSA,
    damping coefficient (N s/m) for the linear damper, none for the hydraulic damper.
    """

    def __init__(
        self,
        absorber: Absorber,
        vehicle: QuarterCar | Sequence[QuarterCar] | None = None,
        installation: Installation | None = None,
        config: SimulationConfig | None = None,
        battery: Battery | None = None,
    ) -> None:
        self.absorber = absorber
        self.installation = installation or Installation()
        self.config = config = config or SimulationConfig()
        self.battery = battery or Battery()
        vehicle = vehicle or QuarterCar()
        self.vehicles = (vehicle,) if isinstance(vehicle, QuarterCar) else tuple(vehicle)
        if not self.vehicles:
            raise ValueError("vehicle: give a QuarterCar or a non-empty sequence of them")
        self.kind, self.absorber_params = absorber_kernel_parameters(absorber)
        self._check_stroke_fits()
        self._check_electrical_time_constant(config.physics_step_s)
        rk_a, rk_b, rk_c = RK_METHODS[config.integrator]
        self._rk = (np.array(rk_a, float), np.array(rk_b, float), np.array(rk_c, float))
        self.wk = wk_discrete(1.0 / config.physics_step_s)
        self._substeps = config.substeps
        self._interval = config.substeps * config.physics_step_s
        self.n_cars = 0
        self._zero_command = np.zeros(0)
        self._last_command = (None, None)

    # -- set-up ---------------------------------------------------------------------------------
    def _check_electrical_time_constant(self, step: float) -> None:
        """An armature inductance is a state with time constant down to L/R_a (short
        circuit); explicit Runge-Kutta needs the step below about twice that."""
        if self.kind != RSA or self.absorber_params[A_IND] == 0.0:
            return
        tau = self.absorber_params[A_IND] / self.absorber_params[A_RA]
        if step > 2.0 * tau:
            raise ValueError(
                f"inductance_h={self.absorber_params[A_IND]:.3g} H gives an electrical time "
                f"constant L/R_a = {tau:.3g} s, too short for physics_step_s={step}: use a step "
                f"<= {2 * tau:.3g} s, or inductance_h = 0 (quasi-static current)"
            )

    def _check_stroke_fits(self) -> None:
        if self.kind != RSA:
            return
        mech = self.absorber.mechanism
        for vehicle in self.vehicles:
            stops = vehicle.end_stops
            mr, x0 = self.installation.motion_ratio, self.installation.static_stroke_m
            lo, hi = x0 - mr * stops.bump_travel_m, x0 + mr * stops.rebound_travel_m
            if not (mech.stroke_min_m < lo and hi < mech.stroke_max_m):
                raise ValueError(
                    f"the end stops map to absorber strokes [{lo:.4g}, {hi:.4g}] m, outside "
                    f"the mechanism's stroke ({mech.stroke_min_m:.4g}, {mech.stroke_max_m:.4g})"
                    " m: reduce the motion ratio or the travel"
                )

    def reset(
        self,
        roads: RoadProfile | Sequence[RoadProfile],
        speed_m_s: float | ArrayLike,
        start_m: float | ArrayLike = 0.0,
    ) -> None:
        """Place each car at rest vertically, in static equilibrium at its road's elevation."""
        roads = [roads] if isinstance(roads, RoadProfile) else list(roads)
        speeds = np.atleast_1d(np.asarray(speed_m_s, dtype=np.float64))
        n = max(len(roads), speeds.size, len(self.vehicles))
        for name, count in (
            ("roads", len(roads)),
            ("speed_m_s", speeds.size),
            ("vehicle", len(self.vehicles)),
        ):
            if count not in (1, n):
                raise ValueError(f"{name}: {count} values for {n} cars (give 1 or {n})")
        _check_speeds(speeds)
        self.spacing = roads[0].spacing_m
        _check_spacing(roads, self.spacing)
        self.road = np.empty((n, max(r.elevation_m.size for r in roads)))
        self.road_length = np.empty(n)
        for i in range(n):
            self._write_road(i, roads[i if len(roads) > 1 else 0])
        self.speed = np.broadcast_to(speeds, (n,)).copy()
        self.distance0 = np.broadcast_to(np.asarray(start_m, dtype=np.float64), (n,)).copy()
        if np.any(self.distance0 < 0) or np.any(self.distance0 > self.road_length):
            raise ValueError("start_m must lie on the road")
        vehicles = self.vehicles if len(self.vehicles) == n else self.vehicles * n
        self.veh = np.stack([vehicle_kernel_parameters(v, self.installation) for v in vehicles])
        self.n_cars = n
        self._zero_command = np.zeros(n)
        self._last_command = (None, None)
        self.time = 0.0
        self.car_time = np.zeros(n)  # time since each car's (re)start (s)
        self.y = np.zeros((n, N_STATE))
        z0 = road_elevations(self.road, self.spacing, self.distance0)
        self.y[:, ZS] = z0
        self.y[:, ZU] = z0
        self.wk_state = np.zeros((n, self.wk.order))
        self.stats = np.zeros((n, N_STATS))
        self.status = np.zeros(n, dtype=np.int64)
        #: sensor values at the end of the last interval (channels SENSOR_NAMES)
        self.sensors = np.zeros((n, N_SENSOR))
        self.initial_energy = self._mechanical_energy()
        self.battery_state = np.zeros((n, 3))
        self.battery_state[:, B_SOC] = self.battery.initial_state_of_charge
        self._battery_params = np.array(
            [self.battery.converter_efficiency, self.battery.capacity_j]
        )
        self._static_load = np.array([v.static_tire_load_n for v in vehicles])
        # the first time any car would run off its road
        self._road_time_limit = float(np.min((self.road_length - self.distance0) / self.speed))
        self._advance = _advance_parallel if n >= PARALLEL_MIN_CARS else _advance_serial
        self._no_trace = np.zeros((1, 1, N_TRACE))
        self._held_command = self._zero_command
        self._bind_kernel_state()
        self._kernel(self._zero_command, 0, None)  # zero steps: fills the sensors at rest

    def reset_cars(
        self,
        cars: ArrayLike,
        roads: Sequence[RoadProfile],
        speed_m_s: float | ArrayLike,
        start_m: float | ArrayLike = 0.0,
    ) -> None:
        """Restart some cars of the batch (new road, speed, static equilibrium, zeroed sums)
        while the others go on; the batch clock keeps running."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before reset_cars()")
        cars = np.atleast_1d(np.asarray(cars, dtype=np.int64))
        roads = list(roads)
        if len(roads) != cars.size:
            raise ValueError(f"roads: {len(roads)} profiles for {cars.size} cars")
        speeds = np.broadcast_to(np.asarray(speed_m_s, dtype=np.float64), cars.shape)
        _check_speeds(speeds)
        _check_spacing(roads, self.spacing)
        points = max(r.elevation_m.size for r in roads)
        if points > self.road.shape[1]:
            grown = np.empty((self.n_cars, points))
            grown[:, : self.road.shape[1]] = self.road
            grown[:, self.road.shape[1] :] = self.road[:, -1:]
            self.road = grown
        starts = np.broadcast_to(np.asarray(start_m, dtype=np.float64), cars.shape)
        for i, road, start in zip(cars, roads, starts, strict=True):
            if not 0 <= start <= road.length_m:
                raise ValueError(f"start_m={start} must lie on the road of car {i}")
            self._write_road(i, road)
        self.speed[cars] = speeds
        self.distance0[cars] = starts
        self.car_time[cars] = 0.0
        z0 = road_elevations(self.road[cars], self.spacing, starts.copy())
        self.y[cars] = 0.0
        self.y[cars, ZS] = z0
        self.y[cars, ZU] = z0
        self.wk_state[cars] = 0.0
        self.stats[cars] = 0.0
        self.status[cars] = 0
        self.battery_state[cars] = 0.0
        self.battery_state[cars, B_SOC] = self.battery.initial_state_of_charge
        self.initial_energy[cars] = self._mechanical_energy()[cars]
        self._road_time_limit = self.time + float(
            np.min((self.road_length - self.distance0) / self.speed - self.car_time)
        )
        self._bind_kernel_state()  # the road array may have grown
        self._kernel(self._held_command, 0, None)  # refresh the sensors

    @property
    def static_tire_load_n(self) -> np.ndarray:
        """(m_s + m_u) g of each car (N)."""
        return self._static_load

    def _write_road(self, car: int, road: RoadProfile) -> None:
        """Car ``car``'s row of the road array, padded with its last elevation."""
        self.road[car, : road.elevation_m.size] = road.elevation_m
        self.road[car, road.elevation_m.size :] = road.elevation_m[-1]
        self.road_length[car] = road.length_m

    def _mechanical_energy(self) -> np.ndarray:
        distance = self.distance0 + self.speed * self.car_time
        return _energies(
            self.y, self.veh, self.kind, self.absorber_params, self.road, self.spacing, distance
        )

    # -- stepping -------------------------------------------------------------------------------
    def _command(self, command: float | ArrayLike | None) -> np.ndarray:
        if self.kind == HYDRAULIC:
            if command is not None:
                raise ValueError("the hydraulic damper is passive: it takes no command")
            return self._zero_command
        if command is None:
            raise ValueError(
                "a command is needed: load_resistance_ohm for the RSA, damping (N s/m) for the "
                "linear damper"
            )
        if command is self._last_command[0]:  # run() holds one command object: checked once
            return self._last_command[1]
        values = np.asarray(command, dtype=np.float64)
        if values.shape != (self.n_cars,):
            values = np.ascontiguousarray(np.broadcast_to(values, (self.n_cars,)))
        if not (values >= 0.0).all() or (self._finite_command and not np.isfinite(values).all()):
            name = "load resistance (ohm)" if self.kind == RSA else "damping (N s/m)"
            limits = ">= 0 (inf: open circuit)"
            if self.kind == LINEAR:
                limits = "finite and >= 0"
            elif self._finite_command:
                limits = "finite and >= 0 (open circuit is undefined with armature inductance)"
            raise ValueError(f"command {name} must be {limits}; got {values.tolist()}")
        if isinstance(command, float):  # immutable: safe to reuse its validated array
            self._last_command = (command, values)
        return values

    @property
    def _finite_command(self) -> bool:
        return self.kind == LINEAR or (self.kind == RSA and self.absorber_params[A_IND] > 0)

    def step(self, command: float | ArrayLike | None = None, trace: np.ndarray | None = None):
        """Advance all cars by one control interval holding ``command``; ``trace`` (cars,
        substeps, channels) receives every physics sample if given."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before step()")
        if self.step_trusted(self._command(command), trace):
            self._raise_status()

    def step_trusted(self, cmd: np.ndarray, trace: np.ndarray | None = None) -> int:
        """:meth:`step` for a command array already known valid (contiguous float64, one per
        car, in the absorber's range): the environments' fast path. It does not raise for a
        car that fails (its stroke leaves the mechanism or its state turns non-finite): that
        car is frozen in its last valid state with ``status[car]`` set (``FAILURE_*``, see
        :meth:`failure_reason`) until :meth:`reset_cars` restarts it, while the others go on.
        Returns the worst status of the batch (0: every car runs)."""
        n_sub = self._substeps
        t_end = self.time + self._interval
        if t_end > self._road_time_limit * (1 + 1e-12):
            left = (self.road_length - self.distance0) / self.speed - self.car_time
            i = int(np.argmin(left))
            raise ValueError(
                f"car {i} runs off its road {left[i]:.6g} s from now: its profile is "
                f"{self.road_length[i]:.6g} m long from the start at {self.distance0[i]:.6g} m"
            )
        code = self._kernel(cmd, n_sub, trace)
        self._held_command = cmd
        self.time = t_end
        return code

    def _kernel(self, command: np.ndarray, n_sub: int, trace: np.ndarray | None) -> int:
        """Advance by ``n_sub`` physics steps (the cars' clocks too); the worst status code."""
        if trace is None:
            return self._advance(*self._kernel_state, command, n_sub, self._no_trace, False)
        return self._advance(*self._kernel_state, command, n_sub, trace, True)

    def _bind_kernel_state(self) -> None:
        """The kernel's arrays (updated in place) and constants, bound once per reset."""
        rk_a, rk_b, rk_c = self._rk
        wk = self.wk
        self._kernel_state = (
            self.y, self.veh, self.kind, self.absorber_params, self.road, self.spacing,
            self.distance0, self.speed, self.car_time, self.config.physics_step_s, rk_a, rk_b,
            rk_c, wk.blocks, wk.b, wk.c, wk.d, self.wk_state, self.stats, self.battery_state,
            self._battery_params, self.status, self.sensors,
        )  # fmt: skip

    def failure_reason(self, car: int) -> str | None:
        """Why car ``car`` stopped (None if it runs), with its own clock: the time since its
        (re)start at which it was frozen in its last valid state."""
        code = int(self.status[car])
        if code == FAILURE_NONE:
            return None
        t = f"t = {self.car_time[car]:.6g} s after its start"
        if code == FAILURE_STROKE:
            return (
                f"car {car}: the absorber stroke reached its mechanism's end at {t}; the end "
                "stops are too soft for this road"
            )
        return f"car {car}: the state became non-finite at {t}"

    def _raise_status(self) -> None:
        i = int(np.flatnonzero(self.status)[0])
        error = StrokeLimitError if self.status[i] == FAILURE_STROKE else FloatingPointError
        raise error(self.failure_reason(i))

    def sums(self) -> RunSums:
        st = self.stats
        return RunSums(
            duration_s=st[:, S_TIME].copy(),
            energies_j={n: self.y[:, E_ROAD + k].copy() for k, n in enumerate(ENERGY_NAMES)},
            road_energy_throughput_j=self.y[:, E_ROAD_ABS].copy(),
            mechanical_energy_change_j=self._mechanical_energy() - self.initial_energy,
            sum_weighted_accel_sq=st[:, S_AW2].copy(),
            sum_weighted_accel_4=st[:, S_AW4].copy(),
            max_weighted_accel=st[:, S_AWMAX].copy(),
            sum_body_accel_sq=st[:, S_AS2].copy(),
            sum_deflection_sq=st[:, S_S2].copy(),
            max_deflection=st[:, S_SMAX].copy(),
            sum_dynamic_tire_load_sq=st[:, S_DF2].copy(),
            liftoff_time_s=st[:, S_LIFTOFF].copy(),
            bump_stop_hits=st[:, S_BUMP_HITS].copy(),
            rebound_stop_hits=st[:, S_REBOUND_HITS].copy(),
            static_tire_load_n=self._static_load.copy(),
            battery_soc=self.battery_state[:, B_SOC].copy(),
            battery_energy_j=self.battery_state[:, B_STORED].copy(),
            curtailed_energy_j=self.battery_state[:, B_CURTAILED].copy(),
        )

    def run(
        self, duration_s: float, command: float | ArrayLike | None = None, record: bool = False
    ) -> tuple[RunSums, dict[str, np.ndarray] | None]:
        """Step a whole number of control intervals covering ``duration_s`` at a fixed
        command; optionally record every physics sample (channels :data:`TRACE_NAMES`)."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s must be finite and > 0; got {duration_s}")
        steps = math.ceil(duration_s / self.config.control_interval_s - 1e-9)
        n_sub = self.config.substeps
        traces = np.empty((self.n_cars, steps * n_sub, N_TRACE)) if record else None
        block = np.empty((self.n_cars, n_sub, N_TRACE)) if record else None
        for k in range(steps):
            self.step(command, block)
            if record:
                traces[:, k * n_sub : (k + 1) * n_sub] = block
        channels = None
        if record:
            channels = {name: traces[:, :, j] for j, name in enumerate(TRACE_NAMES)}
        return self.sums(), channels
