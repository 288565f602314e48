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

from .absorber import (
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
    RSA_KIND,
    rsa_port,
    smoothed_sign,
)
from .converter import converter_power_split
from .damper import HYDRAULIC_KIND, LINEAR_KIND, digressive_damper_force, linear_damper_force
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
from .mechanism import arm_transmission
from .quarter_car import (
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

_JIT = {"cache": True, "error_model": "numpy"}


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
    """:func:`port` over arrays, compiled as in the kernel: (N, 17) rows in its order, the
    mesh terms last. For checking the compiled path against the numpy models."""
    out = np.empty((x.shape[0], 17))
    for n in range(x.shape[0]):
        smooth = smoothed_sign(xd[n], ap[A_VS]) if kind == RSA_KIND else 0.0
        (t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11,
         mesh) = port(kind, ap, command[n], x[n], xd[n], current[n], smooth)  # fmt: skip
        row = (t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11, *mesh)
        for j in range(17):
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


#: rows of the right-hand side's temporaries in a chunk's work array (:func:`rhs_slots`): the
#: stroke, the status code, and the port's outputs in :func:`port`'s order (the mesh's last)
(T_X, T_STATUS, T_INERTANCE, T_FORCE, T_DAMPER, T_ELECTRICAL, T_COPPER, T_THRESHOLD,
 T_FRICTION, T_CURRENT, T_FORCING, T_DECAY, T_ROTOR, T_DAMPING, T_D_INERTANCE, T_D_FORCE,
 T_TT_ACCEL, T_TT_REST, T_PER_TORQUE, T_XD, T_SMOOTH) = range(21)  # fmt: skip
N_RHS_TEMPORARIES = 21


@numba.njit(**_JIT)
def rhs_slots(w, lo, hi, mask, mask_row, r_y, r_dy, r_aux, r_road, r_tmp, veh, first, kind, ap,
              command):  # fmt: skip
    """Time derivative of the cars in slots lo..hi-1 of a chunk (car ``first + slot``; with
    ``mask_row`` >= 0 only the slots where ``mask[mask_row, slot]`` is set): a work array
    ``w`` holds each quantity as a row over the chunk's cars (struct of arrays) with the
    states from row ``r_y`` (layout ``ZS``..), the derivatives written from ``r_dy``, the
    auxiliary outputs (``X_*``) from ``r_aux``, the road's elevation (m) and rate (m/s) in
    rows ``r_road`` and ``r_road + 1``, and the temporaries (``T_*``) from ``r_tmp``; the
    status code (0 ok, 1 the absorber stroke left the mechanism's stroke and was held inside
    it) in row ``r_tmp + T_STATUS``. Passes over the cars (the absorber's stroke, the
    smoothed sign's tanh, the absorber port, then the car), each short enough for the
    processor to overlap several cars' arithmetic, which one long pass per car does not
    allow (their chains of divisions, roots and the libm call)."""
    for c in range(lo, hi):
        if mask_row >= 0 and mask[mask_row, c] == 0:
            continue
        i = first + c
        mr = veh[i, V_MR]
        if veh[i, V_KM] > 0.0:  # the absorber between the mount's node and the wheel
            s_abs = w[r_y + ZN, c] - w[r_y + ZU, c]
            sd_abs = w[r_y + VN, c] - w[r_y + VU, c]
        else:
            s_abs = w[r_y + ZS, c] - w[r_y + ZU, c]
            sd_abs = w[r_y + VS, c] - w[r_y + VU, c]
        x, status = clamp_stroke(kind, ap, veh[i, V_X0] + mr * s_abs)
        w[r_tmp + T_X, c] = x
        w[r_tmp + T_STATUS, c] = status
        w[r_tmp + T_XD, c] = mr * sd_abs
    if kind == RSA_KIND:
        vs = ap[A_VS]
        for c in range(lo, hi):
            if mask_row < 0 or mask[mask_row, c] != 0:
                w[r_tmp + T_SMOOTH, c] = smoothed_sign(w[r_tmp + T_XD, c], vs)
    else:
        for c in range(lo, hi):
            w[r_tmp + T_SMOOTH, c] = 0.0
    for c in range(lo, hi):
        if mask_row >= 0 and mask[mask_row, c] == 0:
            continue
        (inertance, f_abs, p_damper, p_electrical, p_copper, p_threshold, p_friction, current,
         forcing, decay, rotor_speed, damping,
         mesh) = port(kind, ap, command[first + c], w[r_tmp + T_X, c], w[r_tmp + T_XD, c],
                      w[r_y + CURRENT, c], w[r_tmp + T_SMOOTH, c])  # fmt: skip
        w[r_tmp + T_INERTANCE, c] = inertance
        w[r_tmp + T_FORCE, c] = f_abs
        w[r_tmp + T_DAMPER, c] = p_damper
        w[r_tmp + T_ELECTRICAL, c] = p_electrical
        w[r_tmp + T_COPPER, c] = p_copper
        w[r_tmp + T_THRESHOLD, c] = p_threshold
        w[r_tmp + T_FRICTION, c] = p_friction
        w[r_tmp + T_CURRENT, c] = current
        w[r_tmp + T_FORCING, c] = forcing
        w[r_tmp + T_DECAY, c] = decay
        w[r_tmp + T_ROTOR, c] = rotor_speed
        w[r_tmp + T_DAMPING, c] = damping
        for m in range(5):
            w[r_tmp + T_D_INERTANCE + m, c] = mesh[m]
    for c in range(lo, hi):
        if mask_row >= 0 and mask[mask_row, c] == 0:
            continue
        _car_slot(w, c, r_y, r_dy, r_aux, r_road, r_tmp, veh, first + c, kind, ap)


@numba.njit(inline="always", **_JIT)
def _car_slot(w, c, r_y, r_dy, r_aux, r_road, r_tmp, veh, i, kind, ap):
    """The car's part of :func:`rhs_slots` for slot c (car i), from the port's outputs."""
    zs, zu, vs, vu = w[r_y + ZS, c], w[r_y + ZU, c], w[r_y + VS, c], w[r_y + VU, c]
    zn, vn = w[r_y + ZN, c], w[r_y + VN, c]
    s = zs - zu
    sd = vs - vu
    mr = veh[i, V_MR]
    mounted = veh[i, V_KM] > 0.0
    x = w[r_tmp + T_X, c]
    inertance, f_abs = w[r_tmp + T_INERTANCE, c], w[r_tmp + T_FORCE, c]
    p_electrical, p_friction = w[r_tmp + T_ELECTRICAL, c], w[r_tmp + T_FRICTION, c]
    i_port, forcing, decay = w[r_tmp + T_CURRENT, c], w[r_tmp + T_FORCING, c], w[r_tmp + T_DECAY, c]
    d_inertance, d_force = w[r_tmp + T_D_INERTANCE, c], w[r_tmp + T_D_FORCE, c]
    tt_accel, tt_rest = w[r_tmp + T_TT_ACCEL, c], w[r_tmp + T_TT_REST, c]
    per_torque = w[r_tmp + T_PER_TORQUE, c]
    z_road, zd_road = w[r_road, c], w[r_road + 1, c]
    b = mr * mr * inertance
    f_wheel = mr * f_abs

    m_s, m_u, g = veh[i, V_MS], veh[i, V_MU], veh[i, V_G]
    bump, rebound, k1, k3 = veh[i, V_BUMP], veh[i, V_REBOUND], veh[i, V_K1], veh[i, V_K3]
    solid, k_solid, onset = veh[i, V_SOLID], veh[i, V_KSOLID], veh[i, V_ONSET]
    f_spring = m_s * g - veh[i, V_KS] * s
    f_stop = stop_force(
        s, sd, bump, rebound, k1, k3, solid, k_solid, onset, veh[i, V_CSTOP], veh[i, V_CRAMP]
    )
    compression = veh[i, V_DELTA0] + z_road - zu
    compression_rate = zd_road - vu
    f_tyre = tyre_force(compression, compression_rate, veh[i, V_KT], veh[i, V_CT])

    # the absorber's body-side end: the body, or the mount's node (whose weight its preloaded
    # mount carries: f_mount is the rest of the mount's force on the node)
    m_up = veh[i, V_MN] if mounted else m_s
    e_mount = zn - zs if mounted else 0.0
    ed_mount = vn - vs if mounted else 0.0
    f_mount = -veh[i, V_KM] * e_mount - veh[i, V_CM] * ed_mount
    if d_inertance != 0.0 or d_force != 0.0:
        # mesh friction on the transmitted torque T_t, which depends on the acceleration: try
        # its branch σ = +1, else -1 (the force is monotone in x'': one branch is consistent)
        sigma = 1.0
        for _ in range(2):
            b = mr * mr * (inertance + sigma * d_inertance)
            f_wheel = mr * (f_abs + sigma * d_force)
            q_up, q_u = _generalized(mounted, m_s, m_u, g, f_spring, f_stop, f_tyre, f_mount,
                                     f_wheel)  # fmt: skip
            a_up, a_u = _accelerations(m_up, m_u, b, q_up, q_u)
            transmitted = tt_accel * mr * (a_up - a_u) + tt_rest
            if sigma * transmitted >= 0.0:
                break
            sigma = -1.0
        p_friction += sigma * per_torque * transmitted
    else:
        q_up, q_u = _generalized(mounted, m_s, m_u, g, f_spring, f_stop, f_tyre, f_mount, f_wheel)
        a_up, a_u = _accelerations(m_up, m_u, b, q_up, q_u)
    if mounted:
        a_s = (-m_s * g + f_spring + f_stop - f_mount) / (m_s - m_up)
        w[r_dy + ZN, c] = vn
        w[r_dy + VN, c] = a_up
        w[r_dy + E_MOUNT, c] = veh[i, V_CM] * ed_mount * ed_mount
    else:
        a_s = a_up
        w[r_dy + ZN, c] = 0.0
        w[r_dy + VN, c] = 0.0
        w[r_dy + E_MOUNT, c] = 0.0

    # d/dt of the stops' elastic energy, to separate their damping loss
    elastic_rate = 0.0
    if s < -bump:
        f_el, _ = stop_elastic(-bump - s, k1, k3, solid, k_solid, onset)
        elastic_rate = -f_el * sd
    elif s > rebound:
        f_el, _ = stop_elastic(s - rebound, k1, k3, solid, k_solid, onset)
        elastic_rate = f_el * sd
    tyre_elastic_rate = veh[i, V_KT] * max(compression, 0.0) * compression_rate
    # the converter's share of the load's power: its losses and brake (zero without one)
    p_load = p_electrical - load_magnetic(ap, i_port, forcing, decay)
    p_converter = p_brake = 0.0
    if kind == RSA_KIND:
        p_converter, p_brake, _ = converter_power_split(
            p_load, i_port, ap[A_STANDBY], ap[A_RCONV], ap[A_VSWITCH], ap[A_CHARGE]
        )

    w[r_dy + ZS, c] = vs
    w[r_dy + ZU, c] = vu
    w[r_dy + VS, c] = a_s
    w[r_dy + VU, c] = a_u
    w[r_dy + CURRENT, c] = forcing  # the integrator adds the decay -λ i exactly
    w[r_dy + E_ROAD, c] = f_tyre * zd_road  # the integrator uses an exact identity
    w[r_dy + E_ROAD_ABS, c] = abs(f_tyre * zd_road)
    w[r_dy + E_TYRE, c] = f_tyre * compression_rate - tyre_elastic_rate
    w[r_dy + E_STOP, c] = -f_stop * sd - elastic_rate
    w[r_dy + E_DAMPER, c] = w[r_tmp + T_DAMPER, c]
    # into the battery (or the load); the integrator subtracts the magnetic energy's change
    w[r_dy + E_HARVESTED, c] = p_electrical - p_converter - p_brake
    w[r_dy + E_COPPER, c] = w[r_tmp + T_COPPER, c]
    w[r_dy + E_THRESHOLD, c] = w[r_tmp + T_THRESHOLD, c]
    w[r_dy + E_FRICTION, c] = p_friction
    w[r_dy + E_CONVERTER, c] = p_converter
    w[r_dy + E_BRAKE, c] = p_brake

    w[r_aux + X_AS, c] = a_s
    w[r_aux + X_AU, c] = a_u
    w[r_aux + X_S, c] = s
    w[r_aux + X_SD, c] = sd
    w[r_aux + X_ROTOR, c] = w[r_tmp + T_ROTOR, c]
    w[r_aux + X_FT, c] = f_tyre
    w[r_aux + X_PHARV, c] = p_load - p_converter - p_brake
    w[r_aux + X_STROKE, c] = x
    w[r_aux + X_CURRENT, c] = i_port
    w[r_aux + X_INERTANCE, c] = b
    w[r_aux + X_DAMPING, c] = mr * mr * w[r_tmp + T_DAMPING, c]
    w[r_aux + X_DECAY, c] = decay


@numba.njit(inline="always", **_JIT)
def load_magnetic(ap, current, forcing, decay):
    """Magnetic power L i di/dt (W) for the sensor's harvested power (0 without inductance);
    at open circuit (the current decays within the step) the release is not a load power: 0."""
    if decay == 0.0 or np.isinf(decay):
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
    r_dy = n_state
    r_aux = r_dy + n_state
    r_road = r_aux + N_AUX_ALL
    r_tmp = r_road + 2
    w = np.empty((r_tmp + N_RHS_TEMPORARIES, n))
    for c in range(n):
        for j in range(n_state):
            w[j, c] = y[c, j]
        w[r_road, c] = z_road[c]
        w[r_road + 1, c] = zd_road[c]
    no_mask = np.zeros((1, 1), dtype=np.int64)
    rhs_slots(w, 0, n, no_mask, -1, 0, r_dy, r_aux, r_road, r_tmp, veh, 0, kind, ap, command)
    dy = np.empty_like(y)
    aux = np.empty((n, N_AUX_ALL))
    status = np.empty(n, dtype=np.int64)
    for c in range(n):
        for j in range(n_state):
            dy[c, j] = w[r_dy + j, c]
        for j in range(N_AUX_ALL):
            aux[c, j] = w[r_aux + j, c]
        status[c] = int(w[r_tmp + T_STATUS, c])
    return dy, aux, status
