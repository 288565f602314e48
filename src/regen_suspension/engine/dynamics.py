"""The right-hand side of one quarter car, compiled (numba): absorber port dispatch, equations
of motion (``docs/physics.md`` §5), the power flows of the energy ledger, and the stored
energy that closes it. The formulas come from the physics modules (marked ``@formula``);
nothing here is written twice.

Adding an absorber: give its model a ``kernel_parameters()`` (kind code, parameter vector) and
a formula for its force, then add one branch to :func:`port`.
"""

from __future__ import annotations

import numba
import numpy as np

from ..common.columns import COLUMNS
from ..models.absorber import (
    A_CHARGE,
    A_FOLD,
    A_HALFP,
    A_IND,
    A_JTOT,
    A_RCONV,
    A_REST,
    A_STANDBY,
    A_TOGGLE,
    A_VS,
    A_VSWITCH,
    A_XMAX,
    A_XMIN,
    N_RSA_PARAMETERS,
    RSA_KIND,
    rsa_port,
    smoothed_sign,
)
from ..models.converter import converter_power_split
from ..models.damper import (
    HYDRAULIC_KIND,
    LINEAR_KIND,
    digressive_damper_force,
    linear_damper_force,
)
from ..models.mechanism import arm_transmission
from ..models.quarter_car import (
    N_VEHICLE,
    V_BUMP,
    V_CM,
    V_CRAMP,
    V_CSTOP,
    V_CT,
    V_DELTA0,
    V_G,
    V_K1,
    V_K3,
    V_KM,
    V_KS,
    V_KSOLID,
    V_KT,
    V_MN,
    V_MR,
    V_MS,
    V_MU,
    V_ONSET,
    V_REBOUND,
    V_SOLID,
    V_X0,
    stop_elastic,
    stop_force,
    tyre_force,
)
from .chunk import (
    N_ROWS,
    R_AUXD,
    R_CMD,
    R_DY,
    R_ROAD,
    R_TMP,
    R_VEH,
    R_YST,
    STRIDE,
    T_COPPER,
    T_CURRENT,
    T_D_FORCE,
    T_D_INERTANCE,
    T_DAMPER,
    T_DAMPING,
    T_DECAY,
    T_ELECTRICAL,
    T_FORCE,
    T_FORCING,
    T_FRICTION,
    T_INERTANCE,
    T_PER_TORQUE,
    T_ROTOR,
    T_SMOOTH,
    T_STATUS,
    T_THRESHOLD,
    T_TT_ACCEL,
    T_TT_REST,
    T_X,
    T_XD,
    parameter_tuple,
    rows,
)
from .layout import (
    CURRENT,
    E_BRAKE,
    E_CONVERTER,
    E_COPPER,
    E_DAMPER,
    E_FRICTION,
    E_HARVESTED,
    E_MOUNT,
    E_ROAD,
    E_ROAD_ABS,
    E_STOP,
    E_THRESHOLD,
    E_TYRE,
    N_AUX_ALL,
    VN,
    VS,
    VU,
    X_AS,
    X_AU,
    X_CURRENT,
    X_DAMPING,
    X_DECAY,
    X_FT,
    X_INERTANCE,
    X_PHARV,
    X_ROTOR,
    X_S,
    X_SD,
    X_STROKE,
    ZN,
    ZS,
    ZU,
)

_JIT = {"cache": True, "error_model": "numpy"}
#: the columns of :func:`port_batch`'s rows, :func:`port`'s terms in its order: inertance (kg),
#: force (N), damper loss, electrical power, copper, threshold and friction losses (W),
#: current (A), its forcing (A/s) and decay (1/s), rotor speed (rad/s), the largest
#: incremental damping (N s/m), then the mesh friction's terms (N_MESH of them)
(P_INERTANCE, P_FORCE, P_DAMPER, P_ELECTRICAL, P_COPPER, P_THRESHOLD, P_FRICTION, P_CURRENT,
 P_FORCING, P_DECAY, P_ROTOR, P_DAMPING, P_MESH, *_) = COLUMNS  # fmt: skip
N_MESH = 5  # absorber.transmitted_mesh_terms' terms
N_PORT = P_MESH + N_MESH


@numba.njit(inline="always", **_JIT)
def port(kind, ap, command, x, xd, current, smooth):
    """The absorber at stroke x (m), stroke rate xd (m/s): (inertance kg, force without the
    inertial term N, damper loss W, electrical power out of the armature W, copper W,
    threshold W, friction W, current A, current forcing A/s, current decay 1/s, rotor speed
    rad/s, largest incremental damping N s/m, the mesh friction's acceleration-dependent
    terms of :func:`absorber.transmitted_mesh_terms`, zeros where there are none)."""
    none = (0.0, 0.0, 0.0, 0.0, 0.0)
    if kind == LINEAR_KIND:
        force = linear_damper_force(xd, command)
        return 0.0, force, -force * xd, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, command, none
    if kind == HYDRAULIC_KIND:
        force = digressive_damper_force(xd, ap[0], ap[1], ap[2], ap[3], ap[4], ap[5])
        slope = max(max(ap[0], ap[1]), max(ap[3], ap[4]))
        return 0.0, force, -force * xd, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, slope, none
    (inertance, force, electrical, copper, threshold, friction, i, forcing, decay, rotor,
     damping, mesh) = rsa_port(ap, command, x, xd, current, smooth)  # fmt: skip
    return (inertance, force, 0.0, electrical, copper, threshold, friction, i, forcing, decay,
            rotor, damping, mesh)  # fmt: skip


@numba.njit(inline="always", **_JIT)
def reverses_with_kink(kind):
    """Whether the absorber's force has a kink at zero stroke velocity, which the integrator
    sub-steps through: the hydraulic damper's, between its rebound and compression slopes.
    The RSA's Coulomb friction is smoothed over 10 mm/s and needs none: sub-stepping through
    it cost 45 % of the RSA's time and changed no ledger error measurably (classes A-H,
    5-40 m/s)."""
    return kind == HYDRAULIC_KIND


@numba.njit(**_JIT)
def port_batch(kind, ap, command, x, xd, current):
    """:func:`port` over arrays, compiled as in the kernel: (N, N_PORT) rows, columns
    ``P_*``. For checking the compiled path against the numpy models."""
    out = np.empty((x.shape[0], N_PORT))
    for n in range(x.shape[0]):
        smooth = smoothed_sign(xd[n], ap[A_VS]) if kind == RSA_KIND else 0.0
        (t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11,
         mesh) = port(kind, ap, command[n], x[n], xd[n], current[n], smooth)  # fmt: skip
        row = (t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11, *mesh)
        for j in range(N_PORT):
            out[n, j] = row[j]
    return out


@numba.njit(inline="always", **_JIT)
def clamp_stroke(kind, ap, x):
    """(stroke held inside the mechanism's open stroke, 1 if it had to be held, else 0)."""
    if kind != RSA_KIND:
        return x, 0
    margin = 1e-6 * (ap[A_XMAX] - ap[A_XMIN])
    if x <= ap[A_XMIN] + margin or x >= ap[A_XMAX] - margin:
        return min(max(x, ap[A_XMIN] + margin), ap[A_XMAX] - margin), 1
    return x, 0


@numba.njit(inline="always", **_JIT)
def _accelerations(m_s, m_u, b, q_s, q_u):
    """Body and wheel accelerations (m/s²) from the generalized forces q (N) with an
    inertance b (kg) between them."""
    inv_det = 1.0 / (m_s * m_u + b * (m_s + m_u))
    return ((m_u + b) * q_s + b * q_u) * inv_det, (b * q_s + (m_s + b) * q_u) * inv_det


@numba.njit(inline="always", **_JIT)
def _generalized(mounted, m_s, m_u, g, f_spring, f_stop, f_tyre, f_mount, f_wheel):
    """Generalized forces (N) on the absorber's body-side end and the wheel, without the
    inertance's: the body (spring, stops and the absorber), or with a mount the node (the
    mount and the absorber)."""
    q_u = -m_u * g - f_spring - f_wheel - f_stop + f_tyre
    if mounted:
        return f_mount + f_wheel, q_u
    return -m_s * g + f_spring + f_wheel + f_stop, q_u


@numba.njit(**_JIT)
def rhs_slots(w, lo, hi, kind, ap):
    """Time derivative of the cars in slots lo..hi-1 of a chunk's work array ``w``
    (:mod:`.chunk`): from their stage states (rows ``R_YST``, layout ``ZS``..), road
    (``R_ROAD``), vehicles (``R_VEH``) and commands (``R_CMD``), the derivatives into
    ``R_DY``, the auxiliary outputs (``X_*``) into ``R_AUXD`` and the status code (0 ok, 1
    the absorber stroke left the mechanism's stroke and was held inside it) into
    ``R_TMP + T_STATUS``. Passes over the cars (the absorber's stroke, the smoothed sign's
    tanh, the absorber port, then the car), each free of calls, so that the compiler
    vectorizes it across the cars; every car's arithmetic is the one of a car alone."""
    w = rows(w)
    p = parameter_tuple(ap)
    first, last = np.uint64(lo), np.uint64(hi)
    for c in range(first, last):
        mr = w[R_VEH + V_MR, c]
        mounted = w[R_VEH + V_KM, c] > 0.0  # the absorber between the mount's node and wheel
        # loads outside the conditionals: a conditional load keeps the pass from vectorizing
        zn, zs, vn, vs = w[R_YST + ZN, c], w[R_YST + ZS, c], w[R_YST + VN, c], w[R_YST + VS, c]
        upper_z = zn if mounted else zs
        upper_v = vn if mounted else vs
        s_abs = upper_z - w[R_YST + ZU, c]
        sd_abs = upper_v - w[R_YST + VU, c]
        x, status = clamp_stroke(kind, p, w[R_VEH + V_X0, c] + mr * s_abs)
        w[R_TMP + T_X, c] = x
        w[R_TMP + T_STATUS, c] = status
        w[R_TMP + T_XD, c] = mr * sd_abs
    if kind == RSA_KIND:
        vs = p[A_VS]
        for c in range(first, last):
            w[R_TMP + T_SMOOTH, c] = smoothed_sign(w[R_TMP + T_XD, c], vs)
    else:
        for c in range(first, last):
            w[R_TMP + T_SMOOTH, c] = 0.0
    for c in range(first, last):
        (inertance, f_abs, p_damper, p_electrical, p_copper, p_threshold, p_friction, current,
         forcing, decay, rotor_speed, damping,
         mesh) = port(kind, p, w[R_CMD, c], w[R_TMP + T_X, c], w[R_TMP + T_XD, c],
                      w[R_YST + CURRENT, c], w[R_TMP + T_SMOOTH, c])  # fmt: skip
        w[R_TMP + T_INERTANCE, c] = inertance
        w[R_TMP + T_FORCE, c] = f_abs
        w[R_TMP + T_DAMPER, c] = p_damper
        w[R_TMP + T_ELECTRICAL, c] = p_electrical
        w[R_TMP + T_COPPER, c] = p_copper
        w[R_TMP + T_THRESHOLD, c] = p_threshold
        w[R_TMP + T_FRICTION, c] = p_friction
        w[R_TMP + T_CURRENT, c] = current
        w[R_TMP + T_FORCING, c] = forcing
        w[R_TMP + T_DECAY, c] = decay
        w[R_TMP + T_ROTOR, c] = rotor_speed
        w[R_TMP + T_DAMPING, c] = damping
        w[R_TMP + T_D_INERTANCE, c] = mesh[0]
        w[R_TMP + T_D_FORCE, c] = mesh[1]
        w[R_TMP + T_TT_ACCEL, c] = mesh[2]
        w[R_TMP + T_TT_REST, c] = mesh[3]
        w[R_TMP + T_PER_TORQUE, c] = mesh[4]
    # the car (written out here: an inlined function taking the array would count references
    # in the loop, whose atomic updates keep it from vectorizing)
    for c in range(first, last):
        zs, zu, vs, vu = w[R_YST + ZS, c], w[R_YST + ZU, c], w[R_YST + VS, c], w[R_YST + VU, c]
        zn, vn = w[R_YST + ZN, c], w[R_YST + VN, c]
        s = zs - zu
        sd = vs - vu
        mr = w[R_VEH + V_MR, c]
        mounted = w[R_VEH + V_KM, c] > 0.0
        x = w[R_TMP + T_X, c]
        inertance, f_abs = w[R_TMP + T_INERTANCE, c], w[R_TMP + T_FORCE, c]
        p_electrical, p_friction = w[R_TMP + T_ELECTRICAL, c], w[R_TMP + T_FRICTION, c]
        i_port, forcing, decay = (
            w[R_TMP + T_CURRENT, c],
            w[R_TMP + T_FORCING, c],
            w[R_TMP + T_DECAY, c],
        )
        d_inertance, d_force = w[R_TMP + T_D_INERTANCE, c], w[R_TMP + T_D_FORCE, c]
        tt_accel, tt_rest = w[R_TMP + T_TT_ACCEL, c], w[R_TMP + T_TT_REST, c]
        per_torque = w[R_TMP + T_PER_TORQUE, c]
        z_road, zd_road = w[R_ROAD, c], w[R_ROAD + 1, c]

        m_s, m_u, g = w[R_VEH + V_MS, c], w[R_VEH + V_MU, c], w[R_VEH + V_G, c]
        bump, rebound = w[R_VEH + V_BUMP, c], w[R_VEH + V_REBOUND, c]
        k1, k3 = w[R_VEH + V_K1, c], w[R_VEH + V_K3, c]
        solid, k_solid, onset = w[R_VEH + V_SOLID, c], w[R_VEH + V_KSOLID, c], w[R_VEH + V_ONSET, c]
        k_t, c_m = w[R_VEH + V_KT, c], w[R_VEH + V_CM, c]
        f_spring = m_s * g - w[R_VEH + V_KS, c] * s
        f_stop = stop_force(
            s, sd, bump, rebound, k1, k3, solid, k_solid, onset, w[R_VEH + V_CSTOP, c],
            w[R_VEH + V_CRAMP, c],
        )  # fmt: skip
        compression = w[R_VEH + V_DELTA0, c] + z_road - zu
        compression_rate = zd_road - vu
        f_tyre = tyre_force(compression, compression_rate, k_t, w[R_VEH + V_CT, c])

        # the absorber's body-side end: the body, or the mount's node (whose weight its preloaded
        # mount carries: f_mount is the rest of the mount's force on the node)
        m_n = w[R_VEH + V_MN, c]
        m_up = m_n if mounted else m_s
        e_mount = zn - zs if mounted else 0.0
        ed_mount = vn - vs if mounted else 0.0
        f_mount = -w[R_VEH + V_KM, c] * e_mount - c_m * ed_mount
        if d_inertance != 0.0 or d_force != 0.0:
            # mesh friction on the transmitted torque T_t, which depends on the acceleration: its
            # branch σ = +1 if consistent, else -1 (the force is monotone in x'': one branch is)
            b, a_up, a_u, transmitted = _mesh_branch(
                1.0, mounted, mr, inertance, d_inertance, f_abs, d_force, m_up, m_s, m_u, g,
                f_spring, f_stop, f_tyre, f_mount, tt_accel, tt_rest,
            )  # fmt: skip
            sigma = 1.0
            if not 1.0 * transmitted >= 0.0:
                sigma = -1.0
                b, a_up, a_u, transmitted = _mesh_branch(
                    -1.0, mounted, mr, inertance, d_inertance, f_abs, d_force, m_up, m_s, m_u, g,
                    f_spring, f_stop, f_tyre, f_mount, tt_accel, tt_rest,
                )  # fmt: skip
            p_friction += sigma * per_torque * transmitted
        else:
            b = mr * mr * inertance
            q_up, q_u = _generalized(mounted, m_s, m_u, g, f_spring, f_stop, f_tyre, f_mount,
                                     mr * f_abs)  # fmt: skip
            a_up, a_u = _accelerations(m_up, m_u, b, q_up, q_u)
        if mounted:
            a_s = (-m_s * g + f_spring + f_stop - f_mount) / (m_s - m_up)
            w[R_DY + ZN, c] = vn
            w[R_DY + VN, c] = a_up
            w[R_DY + E_MOUNT, c] = c_m * ed_mount * ed_mount
        else:
            a_s = a_up
            w[R_DY + ZN, c] = 0.0
            w[R_DY + VN, c] = 0.0
            w[R_DY + E_MOUNT, c] = 0.0

        # d/dt of the stops' elastic energy, to separate their damping loss
        elastic_rate = 0.0
        if s < -bump:
            f_el, _ = stop_elastic(-bump - s, k1, k3, solid, k_solid, onset)
            elastic_rate = -f_el * sd
        elif s > rebound:
            f_el, _ = stop_elastic(s - rebound, k1, k3, solid, k_solid, onset)
            elastic_rate = f_el * sd
        tyre_elastic_rate = k_t * max(compression, 0.0) * compression_rate
        # the converter's share of the load's power: its losses and brake (zero without one)
        p_load = p_electrical - load_magnetic(p, i_port, forcing, decay)
        p_converter = p_brake = 0.0
        if kind == RSA_KIND:
            p_converter, p_brake, _ = converter_power_split(
                p_load, i_port, p[A_STANDBY], p[A_RCONV], p[A_VSWITCH], p[A_CHARGE]
            )

        w[R_DY + ZS, c] = vs
        w[R_DY + ZU, c] = vu
        w[R_DY + VS, c] = a_s
        w[R_DY + VU, c] = a_u
        w[R_DY + CURRENT, c] = forcing  # the integrator adds the decay -λ i exactly
        w[R_DY + E_ROAD, c] = f_tyre * zd_road  # the integrator uses an exact identity
        w[R_DY + E_ROAD_ABS, c] = abs(f_tyre * zd_road)
        w[R_DY + E_TYRE, c] = f_tyre * compression_rate - tyre_elastic_rate
        w[R_DY + E_STOP, c] = -f_stop * sd - elastic_rate
        w[R_DY + E_DAMPER, c] = w[R_TMP + T_DAMPER, c]
        # into the battery (or the load); the integrator subtracts the magnetic energy's change
        w[R_DY + E_HARVESTED, c] = p_electrical - p_converter - p_brake
        w[R_DY + E_COPPER, c] = w[R_TMP + T_COPPER, c]
        w[R_DY + E_THRESHOLD, c] = w[R_TMP + T_THRESHOLD, c]
        w[R_DY + E_FRICTION, c] = p_friction
        w[R_DY + E_CONVERTER, c] = p_converter
        w[R_DY + E_BRAKE, c] = p_brake

        w[R_AUXD + X_AS, c] = a_s
        w[R_AUXD + X_AU, c] = a_u
        w[R_AUXD + X_S, c] = s
        w[R_AUXD + X_SD, c] = sd
        w[R_AUXD + X_ROTOR, c] = w[R_TMP + T_ROTOR, c]
        w[R_AUXD + X_FT, c] = f_tyre
        w[R_AUXD + X_PHARV, c] = p_load - p_converter - p_brake
        w[R_AUXD + X_STROKE, c] = x
        w[R_AUXD + X_CURRENT, c] = i_port
        w[R_AUXD + X_INERTANCE, c] = b
        w[R_AUXD + X_DAMPING, c] = mr * mr * w[R_TMP + T_DAMPING, c]
        w[R_AUXD + X_DECAY, c] = decay


@numba.njit(inline="always", **_JIT)
def _mesh_branch(sigma, mounted, mr, inertance, d_inertance, f_abs, d_force, m_up, m_s, m_u, g,
                 f_spring, f_stop, f_tyre, f_mount, tt_accel, tt_rest):  # fmt: skip
    """Accelerations and transmitted torque on the mesh friction's branch σ (±1)."""
    b = mr * mr * (inertance + sigma * d_inertance)
    f_wheel = mr * (f_abs + sigma * d_force)
    q_up, q_u = _generalized(mounted, m_s, m_u, g, f_spring, f_stop, f_tyre, f_mount, f_wheel)
    a_up, a_u = _accelerations(m_up, m_u, b, q_up, q_u)
    return b, a_up, a_u, tt_accel * mr * (a_up - a_u) + tt_rest


@numba.njit(inline="always", **_JIT)
def load_magnetic(ap, current, forcing, decay):
    """Magnetic power L i di/dt (W) for the sensor's harvested power (0 without inductance);
    at open circuit (the current decays within the step) the release is not a load power: 0."""
    if decay == 0.0 or abs(decay) == np.inf:  # np.isinf's intrinsic keeps LLVM from vectorizing
        return 0.0
    return ap[A_IND] * current * (forcing - decay * current)


@numba.njit(**_JIT)
def mechanical_energy(y, veh, kind, ap, z_road):
    """Kinetic + potential energy (J) of one car: masses, absorber rotor train, spring,
    gravity, tyre, stops, the top mount and the armature's magnetic energy."""
    s = y[ZS] - y[ZU]
    sd = y[VS] - y[VU]
    m_s, m_u, g = veh[V_MS], veh[V_MU], veh[V_G]
    energy = 0.5 * m_s * y[VS] ** 2 + 0.5 * m_u * y[VU] ** 2
    energy += -m_s * g * s + 0.5 * veh[V_KS] * s * s
    energy += m_s * g * y[ZS] + m_u * g * y[ZU]
    compression = veh[V_DELTA0] + z_road - y[ZU]
    energy += 0.5 * veh[V_KT] * max(compression, 0.0) ** 2
    solid, k_solid, k1, k3 = veh[V_SOLID], veh[V_KSOLID], veh[V_K1], veh[V_K3]
    onset = veh[V_ONSET]
    _, bump_energy = stop_elastic(-veh[V_BUMP] - s, k1, k3, solid, k_solid, onset)
    _, rebound_energy = stop_elastic(s - veh[V_REBOUND], k1, k3, solid, k_solid, onset)
    energy += bump_energy + rebound_energy
    if veh[V_KM] > 0.0:  # the node moves instead of part of the body; its extra height's
        # potential m_n g e (e = z_n - z_s) cancels the preload's -m_n g e in the mount's
        m_n, e = veh[V_MN], y[ZN] - y[ZS]
        energy += 0.5 * m_n * (y[VN] ** 2 - y[VS] ** 2) + 0.5 * veh[V_KM] * e * e
        s, sd = y[ZN] - y[ZU], y[VN] - y[VU]  # the absorber's deflection and rate
    if kind == RSA_KIND:
        x, _ = clamp_stroke(kind, ap, veh[V_X0] + veh[V_MR] * s)
        _, gx, _ = arm_transmission(x, ap[A_REST], ap[A_TOGGLE], ap[A_FOLD], ap[A_HALFP])
        omega = gx * veh[V_MR] * sd
        energy += 0.5 * ap[A_JTOT] * omega * omega + 0.5 * ap[A_IND] * y[CURRENT] ** 2
    return energy


@numba.njit(**_JIT)
def rhs_batch(y, veh, kind, ap, command, z_road, zd_road):
    """:func:`rhs_slots` over rows of states, compiled as in the kernel: (derivatives, aux,
    status). For checking the compiled path against independent models."""
    n, n_state = y.shape
    dy = np.empty_like(y)
    aux = np.empty((n, N_AUX_ALL))
    status = np.empty(n, dtype=np.int64)
    w = np.empty((N_ROWS, STRIDE))
    params = np.zeros(max(ap.shape[0], N_RSA_PARAMETERS))  # the kernel reads a fixed length
    params[: ap.shape[0]] = ap
    for first in range(0, n, STRIDE):
        count = min(STRIDE, n - first)
        for c in range(count):
            i = first + c
            for j in range(n_state):
                w[R_YST + j, c] = y[i, j]
            for j in range(N_VEHICLE):
                w[R_VEH + j, c] = veh[i, j]
            w[R_CMD, c] = command[i]
            w[R_ROAD, c] = z_road[i]
            w[R_ROAD + 1, c] = zd_road[i]
        rhs_slots(w, 0, count, kind, params)
        for c in range(count):
            i = first + c
            for j in range(n_state):
                dy[i, j] = w[R_DY + j, c]
            for j in range(N_AUX_ALL):
                aux[i, j] = w[R_AUXD + j, c]
            status[i] = int(w[R_TMP + T_STATUS, c])
    return dy, aux, status
