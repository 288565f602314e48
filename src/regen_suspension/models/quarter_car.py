"""Two-degree-of-freedom quarter car with an inertance-carrying absorber (three with a
compliant top mount: the absorber's body-side end as a node, ``TopMount``).

Coordinates (z up, metres, from the static equilibrium on a level road at zero elevation):
``z_s`` body, ``z_u`` wheel; deflection ``s = z_s - z_u`` (positive in rebound/extension);
tyre compression ``δ = δ0 + z_r - z_u`` with the static compression ``δ0 = (m_s + m_u) g / k_t``.
The absorber stroke is ``x = x0 + MR s`` (installation offset and motion ratio).

Equations of motion (``docs/physics.md`` §5), with the absorber's reflected inertance
``b = MR^2 B(x)``:

    [m_s + b   -b     ] [z_s'']   [-m_s g + F_spring + MR F_abs + F_stop        ]
    [  -b    m_u + b  ] [z_u''] = [-m_u g - F_spring - MR F_abs - F_stop + F_tyre]

``F_spring = m_s g - k s`` (statically preloaded), ``F_abs`` the absorber's force without its
inertial term, ``F_stop`` the progressive bump/rebound stops, ``F_tyre >= 0`` unilateral.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from ..common.columns import COLUMNS
from ..common.config import FrozenModel
from ..numerics.formula import formula

STANDARD_GRAVITY = 9.80665  # m/s^2


@formula
def tyre_force(compression, compression_rate, k_t, c_t):
    """Unilateral tyre force (N), >= 0: ``k_t δ + c_t δ'`` in contact (δ > 0), else 0."""
    force = k_t * compression + c_t * compression_rate
    return (compression > 0.0) * (force > 0.0) * force


@formula
def stop_elastic(penetration, k1, k3, solid, k_solid, onset):
    """(force N, energy J) of one stop at a penetration p (m, > 0 engaged): a progressive
    elastomer ``k1 p + k3 p^3``, and past its solid height ``solid`` a stiff contact (the stop
    bottomed out on its seat) whose stiffness rises smoothly to ``k_solid`` over ``onset`` (m),
    as ``3t^2 - 2t^3``: a force with two continuous derivatives, which an explicit integrator
    crosses without the error of a stiffness jump."""
    p = np.maximum(penetration, 0.0)
    q = np.maximum(p - solid, 0.0)  # into the solid contact
    t = np.minimum(q / onset, 1.0)
    beyond = q - onset * t  # past the onset
    t3 = t * t * t
    onset_force = k_solid * onset * t3 * (1.0 - 0.5 * t)
    force = (k1 + k3 * p * p) * p + onset_force + k_solid * beyond
    energy = (0.5 * k1 + 0.25 * k3 * p * p) * p * p
    energy = energy + k_solid * onset * onset * t3 * t * (0.25 - 0.1 * t)
    energy = energy + (onset_force + 0.5 * k_solid * beyond) * beyond
    return force, energy


@formula
def stop_tangent_stiffness(penetration, k1, k3, solid, k_solid, onset):
    """d(force)/d(penetration) of one stop (N/m) at a penetration (m); 0 when disengaged."""
    p = np.maximum(penetration, 0.0)
    t = np.minimum(np.maximum(p - solid, 0.0) / onset, 1.0)
    return (penetration > 0.0) * (k1 + 3.0 * k3 * p * p + k_solid * t * t * (3.0 - 2.0 * t))


@formula
def stop_force(
    deflection,
    deflection_rate,
    bump_travel,
    rebound_travel,
    k1,
    k3,
    solid,
    k_solid,
    onset,
    c,
    ramp,
):
    """End-stop force on the deflection coordinate (N): the elastic force of
    :func:`stop_elastic` plus a damping ``c S(p/ramp) p'`` for a penetration p past the bump
    stop (pushes s up) or the rebound stop (pulls it down); a stop never pulls. The damping
    grows with the penetration over ``ramp`` (m) as the smooth step S(t) = 3t^2 - 2t^3, as a
    contact's does with its area (Hunt & Crossley 1975), so the force is continuous when a
    stop engages at speed."""
    p_bump = -bump_travel - deflection
    p_rebound = deflection - rebound_travel
    f_bump, _ = stop_elastic(p_bump, k1, k3, solid, k_solid, onset)
    f_rebound, _ = stop_elastic(p_rebound, k1, k3, solid, k_solid, onset)
    t_bump = np.minimum(np.maximum(p_bump / ramp, 0.0), 1.0)
    t_rebound = np.minimum(np.maximum(p_rebound / ramp, 0.0), 1.0)
    f_bump = f_bump - c * t_bump * t_bump * (3.0 - 2.0 * t_bump) * deflection_rate
    f_rebound = f_rebound + c * t_rebound * t_rebound * (3.0 - 2.0 * t_rebound) * deflection_rate
    bump = (p_bump > 0.0) * (f_bump > 0.0) * f_bump
    rebound = (p_rebound > 0.0) * (f_rebound > 0.0) * f_rebound
    return bump - rebound


class EndStops(FrozenModel):
    """Bump (compression) and rebound stops on the wheel deflection: a progressive elastomer
    (``k1 p + k3 p^3``), and past its solid height ``solid_penetration_m`` a stiff contact
    (the stop bottomed out on its seat) that holds even a class-H hit at 40 m/s within a few
    millimetres; the simulator sub-steps while it is engaged (``docs/physics.md`` §5, §10)."""

    bump_travel_m: float = Field(0.075, gt=0, description="compression travel to the bump stop")
    rebound_travel_m: float = Field(0.075, gt=0, description="extension travel to the stop")
    stiffness_n_per_m: float = Field(2.0e5, ge=0, description="k1, initial stiffness")
    cubic_stiffness_n_per_m3: float = Field(5.0e9, ge=0, description="k3, progression")
    solid_penetration_m: float = Field(0.02, gt=0, description="elastomer travel to solid")
    solid_stiffness_n_per_m: float = Field(5.0e9, ge=0, description="contact once solid")
    solid_onset_m: float = Field(
        0.001, gt=0, description="penetration over which the solid contact stiffens (m)"
    )
    damping_n_s_per_m: float = Field(1000.0, ge=0, description="c once fully engaged")
    damping_ramp_m: float = Field(
        0.002, gt=0, description="penetration over which the damping grows to c (m)"
    )


class TopMount(FrozenModel):
    """A compliant mount between the body and the absorber's body-side end (its housing, the
    node): a spring and a damper in series with the absorber (``docs/physics.md`` §5.2). All
    figures referred to the wheel's vertical coordinate (an axial mount of stiffness k under
    motion ratio MR refers as MR² k). The node's mass is part of the sprung mass."""

    stiffness_n_per_m: float = Field(gt=0, description="k_m (N/m), wheel-referred")
    damping_n_s_per_m: float = Field(0.0, ge=0, description="c_m (N s/m), wheel-referred")
    node_mass_kg: float = Field(gt=0, description="mass moving with the node (kg), sprung")


class QuarterCar(FrozenModel):
    """Quarter-car parameters (SI). Defaults: the Hrovat-style passenger-car corner."""

    sprung_mass_kg: float = Field(250.0, gt=0)
    unsprung_mass_kg: float = Field(35.0, gt=0)
    spring_stiffness_n_per_m: float = Field(16_000.0, gt=0)
    tire_stiffness_n_per_m: float = Field(160_000.0, gt=0)
    tire_damping_n_s_per_m: float = Field(0.0, ge=0)
    gravity_m_s2: float = Field(STANDARD_GRAVITY, gt=0)
    end_stops: EndStops = Field(default_factory=EndStops)
    top_mount: TopMount | None = None

    @model_validator(mode="after")
    def _check(self) -> QuarterCar:
        if self.top_mount is not None and self.top_mount.node_mass_kg >= self.sprung_mass_kg:
            raise ValueError(
                f"top_mount.node_mass_kg={self.top_mount.node_mass_kg} is part of the sprung "
                f"mass and must be below sprung_mass_kg={self.sprung_mass_kg}"
            )
        if self.static_tire_compression_m >= 0.2:
            raise ValueError(
                f"tire_stiffness_n_per_m={self.tire_stiffness_n_per_m} gives a static tyre "
                f"compression of {self.static_tire_compression_m:.3g} m: not a tyre"
            )
        return self

    @property
    def static_tire_load_n(self) -> float:
        """(m_s + m_u) g (N)."""
        return (self.sprung_mass_kg + self.unsprung_mass_kg) * self.gravity_m_s2

    @property
    def static_tire_compression_m(self) -> float:
        return self.static_tire_load_n / self.tire_stiffness_n_per_m

    @property
    def body_frequency_hz(self) -> float:
        """Undamped body mode, sqrt(k k_t/(k + k_t) / m_s) / 2π (Hz)."""
        k, k_t = self.spring_stiffness_n_per_m, self.tire_stiffness_n_per_m
        return math.sqrt(k * k_t / (k + k_t) / self.sprung_mass_kg) / (2 * 3.141592653589793)

    @property
    def wheel_hop_frequency_hz(self) -> float:
        """Wheel-hop mode, sqrt((k + k_t) / m_u) / 2π (Hz)."""
        k, k_t = self.spring_stiffness_n_per_m, self.tire_stiffness_n_per_m
        return math.sqrt((k + k_t) / self.unsprung_mass_kg) / (2 * 3.141592653589793)


class Installation(FrozenModel):
    """How the absorber sits in the corner: stroke ``x = static_stroke_m + MR s``."""

    motion_ratio: float = Field(1.0, gt=0, description="absorber stroke per wheel deflection")
    static_stroke_m: float = Field(0.0, description="absorber stroke at static equilibrium (m)")


# -- kernel parameters: one vector per car (vehicle and installation), read by the kernel -------
# (V_KM = 0: no mount, rigid)
(V_MS, V_MU, V_KS, V_KT, V_CT, V_G, V_BUMP, V_REBOUND, V_K1, V_K3, V_CSTOP, V_MR, V_X0,
 V_DELTA0, V_SOLID, V_KSOLID, V_CRAMP, V_ONSET, V_KM, V_CM, V_MN,
 N_VEHICLE, *_) = COLUMNS  # fmt: skip


def car_kernel_parameters(vehicle: QuarterCar, installation: Installation) -> np.ndarray:
    """The kernel's parameter vector (layout ``V_*``) of one car and its installation."""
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
    out[V_CRAMP], out[V_ONSET] = stops.damping_ramp_m, stops.solid_onset_m
    mount = vehicle.top_mount
    out[V_KM] = 0.0 if mount is None else mount.stiffness_n_per_m
    out[V_CM] = 0.0 if mount is None else mount.damping_n_s_per_m
    out[V_MN] = 0.0 if mount is None else mount.node_mass_kg
    return out
