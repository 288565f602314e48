"""A three-phase permanent-magnet synchronous machine from its datasheet, rewound for a bus,
and its dc equivalent for the resistive-load model (``docs/physics.md`` §3.4).

With field-oriented control (``i_d = 0``) a sinusoidal PMSM makes ``T = k_T I`` (``I`` the rms
phase current, ``k_T`` the catalogue torque constant per rms ampere) with copper loss
``3 R_ph I²`` and phase EMF ``E = k_T ω / 3`` (rms; power ``3 E I = T ω``). Its dc equivalent,
``T = k i``, ``e = k ω``, copper ``R_a i²``, has the same torque, power and loss for
``i = √3 I``, ``k = k_T / √3``, ``R_a = R_ph``: so ``k² / R_a = k_T² / (3 R_ph)``, and the
mechanical time constant ``J R_a / k² = 3 R_ph J / k_T²`` is the catalogue's.

Rewinding the same stack with ``w`` times the turns (same copper volume) scales ``k_T`` by
``w``, ``R_ph`` and ``L`` by ``w²`` and the currents by ``1/w``; torque, rotor inertia,
``k_T² / R_ph`` and ``L / R_ph`` are unchanged. It sets the speed up to which the bridge can
control the current from a given bus: the line-to-line EMF peak ``√2 √3 E = (√6 / 3) k_T ω``
must stay below the bus voltage (space-vector modulation reaches line-to-line peaks up to the
bus voltage).
"""

from __future__ import annotations

import math

from pydantic import Field

from ..common.config import FrozenModel
from .converter import Converter
from .generator import ResistiveGenerator

#: Line-to-line EMF peak per (k_T ω): √2 √3 / 3 = √6 / 3.
LINE_PEAK_PER_KT_OMEGA = math.sqrt(6.0) / 3.0


class PmsmDatasheet(FrozenModel):
    """The catalogue figures of a three-phase PMSM (per-phase values, star connection)."""

    name: str
    torque_constant_nm_per_a_rms: float = Field(gt=0, description="k_T (N m per A rms)")
    phase_resistance_ohm: float = Field(gt=0, description="R_ph at 20 °C (ohm)")
    phase_inductance_h: float = Field(ge=0, description="L_d (H)")
    rotor_inertia_kg_m2: float = Field(gt=0, description="J without brake (kg m^2)")
    stall_torque_nm: float = Field(gt=0, description="M_0, continuous at standstill (N m)")
    max_torque_nm: float = Field(gt=0, description="M_max, short-time (N m)")
    max_speed_rad_s: float = Field(gt=0, description="mechanical speed limit (rad/s)")
    pole_pairs: int = Field(ge=1, description="p")
    mass_kg: float = Field(gt=0, description="machine mass (kg)")
    source: str = Field(description="where the figures come from")

    @property
    def mechanical_time_constant_s(self) -> float:
        """3 R_ph J / k_T² (s), the catalogue definition."""
        return (
            3.0
            * self.phase_resistance_ohm
            * self.rotor_inertia_kg_m2
            / (self.torque_constant_nm_per_a_rms * self.torque_constant_nm_per_a_rms)
        )

    def rewound(self, turns_factor: float) -> PmsmDatasheet:
        """The same stack with ``turns_factor`` times the turns (same copper volume)."""
        if not turns_factor > 0:
            raise ValueError(f"turns_factor must be > 0; got {turns_factor}")
        w = turns_factor
        return self.model_copy(
            update={
                "name": f"{self.name} rewound x{w:.4g} turns",
                "torque_constant_nm_per_a_rms": self.torque_constant_nm_per_a_rms * w,
                "phase_resistance_ohm": self.phase_resistance_ohm * w * w,
                "phase_inductance_h": self.phase_inductance_h * w * w,
            }
        )

    def rewound_for_bus(self, bus_voltage_v: float, controlled_speed_rad_s: float,
                        margin: float = 0.9) -> PmsmDatasheet:  # fmt: skip
        """Rewound so that the line-to-line EMF peak at ``controlled_speed_rad_s`` is
        ``margin`` of the bus voltage (the bridge controls the current up to that speed)."""
        k_t = margin * bus_voltage_v / (LINE_PEAK_PER_KT_OMEGA * controlled_speed_rad_s)
        return self.rewound(k_t / self.torque_constant_nm_per_a_rms)

    def controlled_speed_rad_s(self, bus_voltage_v: float) -> float:
        """The speed (rad/s) at which the line-to-line EMF peak reaches the bus voltage."""
        return bus_voltage_v / (LINE_PEAK_PER_KT_OMEGA * self.torque_constant_nm_per_a_rms)

    @property
    def max_current_a_rms(self) -> float:
        """The rms phase current of the short-time torque, M_max / k_T (A; linear model)."""
        return self.max_torque_nm / self.torque_constant_nm_per_a_rms

    def dc_equivalent(self, converter: Converter | None = None) -> ResistiveGenerator:
        """The dc-equivalent machine: k = k_T/√3, R_a = R_ph, current limit √3 M_max/k_T,
        quasi-static current (the converter's current loop, at kHz bandwidth, tracks the
        emulated-resistance law; ``docs/physics.md`` §3.4), no rectifier drop (an active
        rectifier's conduction loss is the converter's); L_d and the pole pairs set the
        impedance through which the bridge's diodes conduct above the bus."""
        return ResistiveGenerator(
            emf_constant_v_s_per_rad=self.torque_constant_nm_per_a_rms / math.sqrt(3.0),
            armature_resistance_ohm=self.phase_resistance_ohm,
            rated_current_a=math.sqrt(3.0) * self.max_current_a_rms,
            converter=converter,
            synchronous_inductance_h=self.phase_inductance_h,
            pole_pairs=self.pole_pairs,
        )


#: Siemens 1FT7044-AK7 (no brake), SIMOTICS S 1FT7 Configuration Manual 01/2009, Table 4-8.
SIEMENS_1FT7044 = PmsmDatasheet(
    name="Siemens 1FT7044-AK7",
    torque_constant_nm_per_a_rms=0.88,
    phase_resistance_ohm=0.61,
    phase_inductance_h=4.2e-3,
    rotor_inertia_kg_m2=5.43e-4,
    stall_torque_nm=5.0,
    max_torque_nm=23.0,
    max_speed_rad_s=9000.0 * 2.0 * math.pi / 60.0,
    pole_pairs=3,
    mass_kg=7.2,
    source="Siemens 1FT7 Synchronous Motors Configuration Manual 01/2009, Table 4-8",
)
