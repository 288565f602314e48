"""Arm (two-rod spatial linkage) mechanism: upper-plate stroke to bottom-plate rotation.

Geometry (Syuhri et al. 2018, Sect. 2.2 and Appendix; derivation in ``docs/physics.md`` §1).
The upper plate carries ball joints A and B a distance ``L_AB`` apart and translates along Y;
the bottom plate carries C and D a distance ``L_CD`` apart and turns by ``theta`` about Y. Rods
AD and BC have length ``L_AD``. The plate separation is ``y = x + L_AD / 2`` (paper Eq. 22), with
``x`` the stroke in metres, positive when the plates move apart. Closure of rod AD,

    (L_CD/2 sin θ)^2 + y^2 + ((L_AB - L_CD cos θ)/2)^2 = L_AD^2,

gives ``cos θ = (y^2 + (L_AB^2 + L_CD^2)/4 - L_AD^2) / (L_AB L_CD / 2)`` with θ in (0, π).

The stroke ends where the linkage degenerates:

* top (toggle): θ -> 0, ``sin θ -> 0`` and the transmission ``g = dθ/dx`` diverges;
* bottom: θ -> π (rods fold flat) or the plates meet (y -> 0), whichever comes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, model_validator

from ..common.config import FrozenModel
from ..numerics import portable_math as pm
from ..numerics.arrays import FloatArray, as_float_array
from ..numerics.formula import formula, where


@formula
def arm_transmission(x, rest_separation, toggle_separation, fold_term, half_product):
    """cos θ, g = dθ/dx and g' = dg/dx at stroke x (m) from the closure, no checks.

    A pure formula on floats or arrays (also compiled into the simulator kernel). With the
    plate separation ``y = x + rest_separation``, ``P = L_AB L_CD / 2``, the toggle separation
    ``y_t = sqrt(L_AD^2 - (L_AB - L_CD)^2/4)`` and ``f = (L_AB + L_CD)^2/4 - L_AD^2``:

        P (1 - cos θ) = y_t^2 - y^2 = (y_t - y)(y_t + y),    P (1 + cos θ) = y^2 + f,

    factored so that neither end of the stroke loses precision (for f < 0 the second is
    ``(y - y_f)(y + y_f)`` with the fold separation ``y_f = sqrt(-f)``). Then
    ``g = -2 y / (P sin θ)`` and ``g' = -2 / (P sin θ) - g^2 cot θ``.
    """
    y = x + rest_separation
    one_minus = np.maximum((toggle_separation - y) * (toggle_separation + y), 0.0)
    fold = np.sqrt(np.maximum(-fold_term, 0.0))
    one_plus = np.maximum(where(fold_term < 0.0, (y - fold) * (y + fold), y * y + fold_term), 0.0)
    p_cos = 0.5 * (one_plus - one_minus)  # P cos θ
    inverse = 1.0 / np.sqrt(one_minus * one_plus)  # 1 / (P sin θ)
    g = -2.0 * y * inverse
    g_slope = -(2.0 + g * g * p_cos) * inverse
    return np.minimum(np.maximum(p_cos / half_product, -1.0), 1.0), g, g_slope


class StrokeError(ValueError):
    """A stroke position lies outside the mechanism's open stroke interval."""


@dataclass(frozen=True)
class ArmKinematics:
    """Kinematic state of the bottom plate for a batch of stroke states (arrays, SI)."""

    angle_rad: FloatArray
    """Bottom-plate angle θ (rad), in (0, π)."""
    transmission_rad_per_m: FloatArray
    """g = dθ/dx (rad/m); negative: closing the plates (x' < 0) turns θ up."""
    transmission_slope_rad_per_m2: FloatArray
    """g' = dg/dx (rad/m^2)."""
    angular_velocity_rad_s: FloatArray
    """ω = g x' (rad/s)."""
    angular_acceleration_rad_s2: FloatArray
    """α = g x'' + g' x'^2 (rad/s^2)."""


class ArmMechanism(FrozenModel):
    """Two-rod arm mechanism of the regenerative shock absorber (lengths in metres)."""

    upper_joint_spacing_m: float = Field(0.05, gt=0, description="L_AB, distance A-B (m)")
    lower_joint_spacing_m: float = Field(0.05, gt=0, description="L_CD, distance C-D (m)")
    rod_length_m: float = Field(0.05, gt=0, description="L_AD = L_BC, rod length (m)")

    @model_validator(mode="after")
    def _check_assembly(self) -> ArmMechanism:
        l_ab, l_cd, l_ad = self.upper_joint_spacing_m, self.lower_joint_spacing_m, self.rod_length_m
        if l_ad <= abs(l_ab - l_cd) / 2:
            raise ValueError(
                f"rod_length_m={l_ad} cannot assemble: it must exceed |L_AB - L_CD|/2 = "
                f"{abs(l_ab - l_cd) / 2}"
            )
        rest = l_ad / 2
        if not self._separation_low < rest < self._separation_toggle:
            raise ValueError(
                "geometry cannot assemble at rest: the rest separation L_AD/2 = "
                f"{rest} m lies outside the open interval ({self._separation_low}, "
                f"{self._separation_toggle}) m set by upper_joint_spacing_m, "
                "lower_joint_spacing_m and rod_length_m"
            )
        return self

    # -- stroke limits ---------------------------------------------------------------------
    @property
    def _separation_toggle(self) -> float:
        half_diff = (self.upper_joint_spacing_m - self.lower_joint_spacing_m) / 2
        return math.sqrt(self.rod_length_m * self.rod_length_m - half_diff * half_diff)

    @property
    def _separation_low(self) -> float:
        half_sum = (self.upper_joint_spacing_m + self.lower_joint_spacing_m) / 2
        return math.sqrt(max(self.rod_length_m * self.rod_length_m - half_sum * half_sum, 0.0))

    @property
    def rest_separation_m(self) -> float:
        """Plate separation at x = 0 (m): L_AD / 2 (paper Eq. 22)."""
        return self.rod_length_m / 2

    @property
    def stroke_max_m(self) -> float:
        """Upper stroke end (m): the toggle, θ = 0, where g diverges. Excluded."""
        return self._separation_toggle - self.rest_separation_m

    @property
    def stroke_min_m(self) -> float:
        """Lower stroke end (m): rods folded flat (θ = π) or plates meeting. Excluded."""
        return self._separation_low - self.rest_separation_m

    @property
    def lower_end_is_fold(self) -> bool:
        """True if the lower end is θ = π (g diverges there too), False if the plates meet."""
        return self._separation_low > 0.0

    @property
    def closure_coefficients(self) -> tuple[float, float, float, float]:
        """(rest separation m, toggle separation m, fold term m^2, P m^2) for
        :func:`arm_transmission`."""
        l_ab, l_cd, l_ad = self.upper_joint_spacing_m, self.lower_joint_spacing_m, self.rod_length_m
        fold_term = ((l_ab + l_cd) / 2) * ((l_ab + l_cd) / 2) - l_ad * l_ad
        return self.rest_separation_m, self._separation_toggle, fold_term, l_ab * l_cd / 2

    # -- kinematics -------------------------------------------------------------------------
    def check_stroke(self, stroke_m: ArrayLike) -> FloatArray:
        """Return the stroke as an array, or raise :class:`StrokeError` if any is outside."""
        x = as_float_array(stroke_m, "stroke_m")
        outside = (x <= self.stroke_min_m) | (x >= self.stroke_max_m)
        if np.any(outside):
            worst = x[outside].flat[0] if x.ndim else float(x)
            raise StrokeError(
                f"stroke {worst:.6g} m is outside the open stroke interval "
                f"({self.stroke_min_m:.6g}, {self.stroke_max_m:.6g}) m of the arm mechanism "
                "(upper end: toggle, lower end: "
                + ("rods folded flat)" if self.lower_end_is_fold else "plates meet)")
            )
        return x

    def angle(self, stroke_m: ArrayLike) -> FloatArray:
        """Bottom-plate angle θ(x) in rad, from the exact closure."""
        cos_theta = arm_transmission(self.check_stroke(stroke_m), *self.closure_coefficients)[0]
        return pm.acos(cos_theta)

    def transmission(self, stroke_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Return (g, g') in rad/m and rad/m^2: g = dθ/dx and its stroke derivative.

        Differentiating the closure: ``-sin θ dθ = 2 y dy / (L_AB L_CD / 2)`` so
        ``g = -4 y / (L_AB L_CD sin θ)`` and ``g' = -4 / (L_AB L_CD sin θ) - g^2 cot θ``.
        """
        _, g, g_slope = arm_transmission(self.check_stroke(stroke_m), *self.closure_coefficients)
        return g, g_slope

    def kinematics(
        self, stroke_m: ArrayLike, velocity_m_s: ArrayLike, acceleration_m_s2: ArrayLike
    ) -> ArmKinematics:
        """Bottom-plate angle, rate and acceleration for stroke states (x, x', x'')."""
        cos_theta, g, g_slope = arm_transmission(
            self.check_stroke(stroke_m), *self.closure_coefficients
        )
        theta = pm.acos(cos_theta)
        v = as_float_array(velocity_m_s, "velocity_m_s")
        a = as_float_array(acceleration_m_s2, "acceleration_m_s2")
        return ArmKinematics(
            angle_rad=theta,
            transmission_rad_per_m=g,
            transmission_slope_rad_per_m2=g_slope,
            angular_velocity_rad_s=g * v,
            angular_acceleration_rad_s2=g * a + g_slope * v * v,
        )

    def paper_force_ratio(self, stroke_m: ArrayLike) -> FloatArray:
        """The paper's static force-to-torque ratio (rad/m), Eq. 5 with Eq. 4's 0.5 factors kept.

        ``2 L_ADY / |L_CDZ L_ADZ - L_CDX L_ADX| = 4 y / (L_CD |L_AB cos θ - L_CD|)``. It pairs
        the rod components wrongly: for L_AB = L_CD it equals ``|g| cot(θ/2)`` instead of the
        virtual-work ratio ``|g|`` (``docs/physics.md`` §4). Used only by the paper mode.
        """
        theta = self.angle(stroke_m)
        y = np.asarray(stroke_m, dtype=np.float64) + self.rest_separation_m
        l_ab, l_cd = self.upper_joint_spacing_m, self.lower_joint_spacing_m
        return 4.0 * y / (l_cd * np.abs(l_ab * pm.cos(theta) - l_cd))
