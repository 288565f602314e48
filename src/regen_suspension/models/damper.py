"""Passive dampers: linear viscous and a traditional hydraulic shock absorber (TSA).

Sign convention as the RSA: the force on the upper mount along +stroke (extension positive), so
a damper gives ``F = -c v`` and dissipates ``-F v >= 0``. Coefficients are at the damper; the
quarter car's motion ratio reflects them to the wheel.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..numerics.formula import formula, where


@formula
def linear_damper_force(velocity, coefficient):
    """``-c v`` (N) for stroke velocity v (m/s) and c (N s/m)."""
    return -coefficient * velocity


@formula
def digressive_damper_force(
    velocity,
    c_rebound,
    c_rebound_high,
    v_knee_rebound,
    c_compression,
    c_compression_high,
    v_knee_compression,
):
    """Asymmetric two-slope (digressive) damper force (N); continuous, piecewise linear.

    Rebound (v > 0): slope ``c_rebound`` up to ``v_knee_rebound``, then ``c_rebound_high``
    (the blow-off valve opens). Compression (v < 0) likewise with its own coefficients.
    """
    rebound = where(
        velocity <= v_knee_rebound,
        c_rebound * velocity,
        c_rebound * v_knee_rebound + c_rebound_high * (velocity - v_knee_rebound),
    )
    speed = -velocity
    compression = where(
        speed <= v_knee_compression,
        c_compression * speed,
        c_compression * v_knee_compression + c_compression_high * (speed - v_knee_compression),
    )
    return where(velocity >= 0.0, -rebound, compression)


#: kernel kind codes of the passive dampers (the RSA's is in :mod:`.absorber`)
LINEAR_KIND, HYDRAULIC_KIND = 0, 1


class LinearDamper(FrozenModel):
    """Linear viscous damper ``F = -c v``."""

    kind: Literal["linear"] = "linear"
    coefficient_n_s_per_m: float = Field(1500.0, ge=0, description="c (N s/m)")

    def kernel_parameters(self) -> tuple[int, np.ndarray]:
        """(kind, parameters) for the kernel: the coefficient is the command (N s/m)."""
        return LINEAR_KIND, np.zeros(1)

    def force(self, velocity_m_s):
        return linear_damper_force(
            np.asarray(velocity_m_s, dtype=np.float64), self.coefficient_n_s_per_m
        )


class HydraulicDamper(FrozenModel):
    """Traditional hydraulic shock absorber: asymmetric, digressive (two slopes per direction).

    Defaults: a passenger-car corner damper referred to the wheel, chosen inside the usual
    ranges of J. C. Dixon, *The Shock Absorber Handbook* (2nd ed., Wiley 2007, ch. 1 and 5):
    rebound about three times compression at low speed, a digressive knee (blow-off) near
    0.13 m/s, high-speed slopes 40 % of the low-speed ones. At 0.5 m/s it gives 834 N in
    rebound and 278 N in compression, an equivalent linear coefficient of about 1110 N s/m,
    inside the 1000-1500 N s/m of the reference quarter cars (``docs/physics.md`` §5).
    """

    kind: Literal["hydraulic"] = "hydraulic"
    rebound_n_s_per_m: float = Field(3000.0, gt=0, description="low-speed rebound slope")
    rebound_high_n_s_per_m: float = Field(1200.0, ge=0, description="above the rebound knee")
    rebound_knee_m_s: float = Field(0.13, gt=0, description="rebound blow-off velocity")
    compression_n_s_per_m: float = Field(1000.0, gt=0, description="low-speed compression")
    compression_high_n_s_per_m: float = Field(400.0, ge=0, description="above the knee")
    compression_knee_m_s: float = Field(0.13, gt=0, description="compression blow-off velocity")

    @property
    def coefficients(self) -> tuple[float, float, float, float, float, float]:
        """Arguments of :func:`digressive_damper_force` after the velocity."""
        return (
            self.rebound_n_s_per_m,
            self.rebound_high_n_s_per_m,
            self.rebound_knee_m_s,
            self.compression_n_s_per_m,
            self.compression_high_n_s_per_m,
            self.compression_knee_m_s,
        )

    def kernel_parameters(self) -> tuple[int, np.ndarray]:
        """(kind, parameters) for the kernel: the arguments of the force formula."""
        return HYDRAULIC_KIND, np.array(self.coefficients)

    @property
    def max_slope_n_s_per_m(self) -> float:
        """The steepest slope of the force law (N s/m): its largest damping."""
        return max(self.coefficients[i] for i in (0, 1, 3, 4))

    def force(self, velocity_m_s):
        return digressive_damper_force(
            np.asarray(velocity_m_s, dtype=np.float64), *self.coefficients
        )
