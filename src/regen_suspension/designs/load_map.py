"""The damping a regenerative absorber's load resistance sets at the wheel, and its inverse:
the map from a damping a controller wants to the load the converter must present.

A resistive generator into a load R_L carries ``i = (|e| - V_d) / (R_a + R_L)`` (below the
converter's ratings, ``docs/physics.md`` §3.2). Its torque ``k i``, reflected through the gears
(ratio r, with their mesh loss, which is proportional to the torque: factor ``1 + μ``,
``μ = 1/η - 1``), the linkage (``g(x)`` rad per m of stroke) and the installation (motion
ratio MR), is a force at the wheel whose slope in the deflection rate is

    c(R_L, x) = K(x) / (R_a + R_L),   K(x) = (1 + μ) (MR r g(x) k)^2   (K in N s ohm/m)

above the rectifier threshold (a deflection rate of :meth:`LoadMap.threshold_rate_m_s`). It is
the part of the absorber's damping that the load controls, from 0 (open circuit) to
``K / R_a`` (short circuit); the linkage friction, which no load changes, the inertance
``B x''`` and the velocity-squared term are not in it. Since g varies with the stroke, so does
the map: every method takes the stroke ``x = x0 + MR s`` (default the static stroke x0); a
controller passes the present one. With armature inductance L it is the steady-state damping,
which the current follows with the time constant ``L / (R_a + R_L)``.

All methods are numpy, batched and broadcasting over their arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..models.absorber import RegenerativeAbsorber
from ..models.generator import ResistiveGenerator
from ..models.quarter_car import Installation
from ..numerics.arrays import FloatArray, as_float_array
from .presets import RsaPreset

#: Relative slack of the short-circuit end of the band: a damping computed as K / R_a at the
#: same stroke may round a few ulps above it.
_BAND_SLACK = 1e-12


@dataclass(frozen=True)
class LoadMap:
    """The load-to-damping map of one RSA design in its installation (module docstring): a
    view of the two validated models, derived quantities only."""

    absorber: RegenerativeAbsorber
    installation: Installation = field(default_factory=Installation)

    def __post_init__(self) -> None:
        if not isinstance(self.absorber, RegenerativeAbsorber):
            raise TypeError(f"absorber must be a RegenerativeAbsorber, not {type(self.absorber)}")
        if not isinstance(self.installation, Installation):
            raise TypeError(f"installation must be an Installation, not {type(self.installation)}")
        if not isinstance(self.absorber.generator, ResistiveGenerator):
            raise ValueError(
                "absorber.generator: the load map needs a load-controlled generator (kind "
                "'resistive'); the test-bench law has no load command"
            )

    @classmethod
    def of(cls, preset: RsaPreset) -> LoadMap:
        """The map of a named preset's absorber in its installation."""
        return cls(absorber=preset.absorber, installation=preset.installation)

    # -- constants -----------------------------------------------------------------------------
    @property
    def armature_resistance_ohm(self) -> float:
        """R_a (ohm): ``c = K / (R_a + R_L)``."""
        return self.absorber.generator.armature_resistance_ohm

    @property
    def static_stroke_m(self) -> float:
        """x0 (m), the stroke every method defaults to."""
        return self.installation.static_stroke_m

    # -- geometry ------------------------------------------------------------------------------
    def stroke_m(self, deflection_m: ArrayLike) -> FloatArray:
        """The absorber stroke ``x0 + MR s`` (m) at wheel deflections s (m, + rebound)."""
        s = as_float_array(deflection_m, "deflection_m")
        return self.installation.static_stroke_m + self.installation.motion_ratio * s

    def lever_rad_per_m(self, stroke_m: ArrayLike | None = None) -> FloatArray:
        """Rotor speed per wheel deflection rate, ``MR r g(x)`` (rad/m, signed as g)."""
        x = self.static_stroke_m if stroke_m is None else stroke_m
        g, _ = self.absorber.mechanism.transmission(x)
        return self.installation.motion_ratio * self.absorber.gear_ratio * g

    def gain_n_s_ohm_per_m(self, stroke_m: ArrayLike | None = None) -> FloatArray:
        """K(x) = (1 + μ) (MR r g(x) k)^2 (N s ohm/m): the damping is ``K / (R_a + R_L)``."""
        k = self.absorber.generator.emf_constant_v_s_per_rad
        lever = self.lever_rad_per_m(stroke_m)
        return (1.0 + self.absorber.mesh_loss_factor) * (k * lever) * (k * lever)

    # -- the map -------------------------------------------------------------------------------
    def damping_n_s_per_m(
        self, load_resistance_ohm: ArrayLike, stroke_m: ArrayLike | None = None
    ) -> FloatArray:
        """The damping at the wheel (N s/m) that a load R_L (ohm, 0 to inf: open circuit)
        sets at stroke x: ``K(x) / (R_a + R_L)``, 0 at open circuit."""
        load = np.asarray(load_resistance_ohm, dtype=np.float64)
        if np.any(np.isnan(load)) or np.any(load < 0):
            raise ValueError(
                "load_resistance_ohm must be >= 0 (0: short circuit, inf: open circuit); got "
                f"{load[np.isnan(load) | (load < 0)].flat[0]}"
            )
        return self.gain_n_s_ohm_per_m(stroke_m) / (self.armature_resistance_ohm + load)

    def load_resistance_ohm(
        self, damping_n_s_per_m: ArrayLike, stroke_m: ArrayLike | None = None
    ) -> FloatArray:
        """The load (ohm; inf for 0 damping: open circuit) that sets a damping at the wheel
        (N s/m) at stroke x: ``K(x) / c - R_a``. The damping must lie in the band the load
        can realize there (:meth:`damping_band_n_s_per_m`), else ValueError."""
        c = as_float_array(damping_n_s_per_m, "damping_n_s_per_m")
        gain = self.gain_n_s_ohm_per_m(stroke_m)
        r_a = self.armature_resistance_ohm
        c, gain = np.broadcast_arrays(c, gain)
        short = gain / r_a
        beyond = (c < 0) | (c > short * (1.0 + _BAND_SLACK))
        if np.any(beyond):
            j = np.flatnonzero(beyond)[0]
            x = np.broadcast_to(self.static_stroke_m if stroke_m is None else stroke_m, c.shape)
            raise ValueError(
                f"damping_n_s_per_m={c.flat[j]:.6g} N s/m is outside the band the load "
                f"realizes at stroke {x.flat[j]:.6g} m: 0 (open circuit) to "
                f"{short.flat[j]:.6g} N s/m (short circuit)"
            )
        with np.errstate(divide="ignore"):
            load = np.where(c < short, np.maximum(gain / c - r_a, 0.0), 0.0)  # not 1e-17
        return np.where(c > 0, load, np.inf)

    def short_circuit_damping_n_s_per_m(self, stroke_m: ArrayLike | None = None) -> FloatArray:
        """The largest damping the load sets at stroke x, ``K(x) / R_a`` (N s/m)."""
        return self.gain_n_s_ohm_per_m(stroke_m) / self.armature_resistance_ohm

    def damping_band_n_s_per_m(
        self, stroke_m: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """(lowest, highest) damping (N s/m) the load realizes at stroke x: open circuit (0)
        and short circuit."""
        high = self.short_circuit_damping_n_s_per_m(stroke_m)
        return np.zeros_like(high), high

    def threshold_rate_m_s(self, stroke_m: ArrayLike | None = None) -> FloatArray:
        """The deflection rate (m/s) below which the EMF stays under the rectifier threshold
        V_d plus a converter's minimum input voltage and no current flows at stroke x (no
        load-controlled damping there)."""
        gen = self.absorber.generator
        lever = np.abs(self.lever_rad_per_m(stroke_m))
        onset = gen.threshold_voltage_v + gen.minimum_input_voltage_v
        return onset / (gen.emf_constant_v_s_per_rad * lever)
