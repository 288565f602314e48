"""Two-degree-of-freedom quarter car with an inertance-carrying absorber.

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

import numpy as np
from pydantic import Field, model_validator

from ..config import FrozenModel
from ._formula import formula

STANDARD_GRAVITY = 9.80665  # m/s^2


@formula
def tyre_force(compression, compression_rate, k_t, c_t):
    """Unilateral tyre force (N), >= 0: ``k_t δ + c_t δ'`` in contact (δ > 0), else 0."""
    force = k_t * compression + c_t * compression_rate
    return (compression > 0.0) * (force > 0.0) * force


@formula
def stop_elastic(penetration, k1, k3, solid, k_solid):
    """(force N, energy J) of one stop at a penetration (m, > 0 engaged): a progressive
    elastomer ``k1 p + k3 p^3`` up to its solid height ``solid``, then a stiff linear contact
    ``k_solid`` (the stop bottomed out)."""
    p = np.maximum(penetration, 0.0)
    soft = np.minimum(p, solid)
    hard = p - soft
    soft_force = (k1 + k3 * soft * soft) * soft
    force = soft_force + k_solid * hard
    energy = (0.5 * k1 + 0.25 * k3 * soft * soft) * soft * soft
    energy = energy + (soft_force + 0.5 * k_solid * hard) * hard
    return force, energy


@formula
def stop_force(deflection, deflection_rate, bump_travel, rebound_travel, k1, k3, solid, k_solid, c):
    """End-stop force on the deflection coordinate (N): the elastic force of
    :func:`stop_elastic` plus ``c p'`` for a penetration p past the bump stop (pushes s up) or
    the rebound stop (pulls it down); a stop never pulls."""
    f_bump, _ = stop_elastic(-bump_travel - deflection, k1, k3, solid, k_solid)
    f_rebound, _ = stop_elastic(deflection - rebound_travel, k1, k3, solid, k_solid)
    f_bump = f_bump - c * deflection_rate
    f_rebound = f_rebound + c * deflection_rate
    engaged_bump = deflection < -bump_travel
    engaged_rebound = deflection > rebound_travel
    bump = engaged_bump * (f_bump > 0.0) * f_bump
    rebound = engaged_rebound * (f_rebound > 0.0) * f_rebound
    return bump - rebound


class EndStops(FrozenModel):
    """Bump (compression) and rebound stops on the wheel deflection: a progressive elastomer
    (``k1 p + k3 p^3``) over ``solid_penetration_m``, then a stiff contact (the stop is solid)
    that holds even violent hits within millimetres. ``k_solid`` is chosen so that the contact
    mode, about ``sqrt(k_solid / 30 kg)``, stays inside RK4's stability limit at 1 ms."""

    bump_travel_m: float = Field(0.075, gt=0, description="compression travel to the bump stop")
    rebound_travel_m: float = Field(0.075, gt=0, description="extension travel to the stop")
    stiffness_n_per_m: float = Field(2.0e5, ge=0, description="k1, initial stiffness")
    cubic_stiffness_n_per_m3: float = Field(5.0e9, ge=0, description="k3, progression")
    solid_penetration_m: float = Field(0.02, gt=0, description="elastomer travel to solid")
    solid_stiffness_n_per_m: float = Field(2.0e7, ge=0, description="contact once solid")
    damping_n_s_per_m: float = Field(1000.0, ge=0, description="c while engaged")


class QuarterCar(FrozenModel):
    """Quarter-car parameters (SI). Defaults: the Hrovat-style passenger-car corner."""

    sprung_mass_kg: float = Field(250.0, gt=0)
    unsprung_mass_kg: float = Field(35.0, gt=0)
    spring_stiffness_n_per_m: float = Field(16_000.0, gt=0)
    tire_stiffness_n_per_m: float = Field(160_000.0, gt=0)
    tire_damping_n_s_per_m: float = Field(0.0, ge=0)
    gravity_m_s2: float = Field(STANDARD_GRAVITY, gt=0)
    end_stops: EndStops = Field(default_factory=EndStops)

    @model_validator(mode="after")
    def _check(self) -> QuarterCar:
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
        return (k * k_t / (k + k_t) / self.sprung_mass_kg) ** 0.5 / (2 * 3.141592653589793)

    @property
    def wheel_hop_frequency_hz(self) -> float:
        """Wheel-hop mode, sqrt((k + k_t) / m_u) / 2π (Hz)."""
        k, k_t = self.spring_stiffness_n_per_m, self.tire_stiffness_n_per_m
        return ((k + k_t) / self.unsprung_mass_kg) ** 0.5 / (2 * 3.141592653589793)


class Installation(FrozenModel):
    """How the absorber sits in the corner: stroke ``x = static_stroke_m + MR s``."""

    motion_ratio: float = Field(1.0, gt=0, description="absorber stroke per wheel deflection")
    static_stroke_m: float = Field(0.0, description="absorber stroke at static equilibrium (m)")
