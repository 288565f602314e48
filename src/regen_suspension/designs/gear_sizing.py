"""Size one planetary stage (ring fixed, carrier in, sun out) for the carrier torque it carries.

Strength rule, sun-planet mesh (20° spur, standard teeth, no profile shift). With the ring
fixed the sun carries T_s = T_c / (1 + n_r/n_s) (mesh losses only lower the real sun torque)
and, with the planets sharing equally, each sun-planet mesh carries F_t = K_γ T_s / (r_s n).
K_γ >= 1 is an optional load-sharing factor; 1 is the equal-sharing assumption. Then

    σ_H = Z_E Z_H sqrt(K_A K_v F_t (u + 1) / (b d_1 u))     ISO 6336-2 basic contact stress
    σ_F = K_A K_v F_t / (b m Y)                              Lewis bending, Y(teeth) below

with u = n_p/n_s and d_1 = d_s; (u + 1)/(d_1 u) = 1/d_s + 1/d_p, so it does not matter which
of the two is the smaller gear. Z_E = 189.8 sqrt(MPa) (steel on steel), Z_H = 2.495.
The ring-planet mesh carries the same F_t on a concave ring flank (smaller relative curvature,
lower contact stress) and the ring's teeth are thicker at the root, so only sun-planet is checked.
The planet is an idler loaded on both flanks (sun and ring), so its bending allowable is cut
to 70 % (AGMA's usual advice for idlers in reversed bending; assumed, not sourced here).

Allowables, AGMA 2001, carburized and hardened steel (10^7 cycles, 99 % reliability):
contact s_ac = 180 000 / 225 000 psi = 1241 / 1551 MPa for grade 1 / 2, as tabulated at
https://ns2.engineersedge.com/gears/agma_allowable_contact_stress_15854.htm. Bending s_at:
no primary source was found; ASSUMED 55 000 / 65 000 psi = 380 / 450 MPa (grade 1 / 2), the
values commonly quoted from AGMA 2001-D04 and used in public gear-design code. No life
factor is applied, so a rare peak torque is checked as if it were the fatigue load (conservative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..models.gears import PlanetaryStage
from ..numerics import portable_math as pm

ISO_54_MODULES_M = (1e-3, 1.25e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 5e-3, 6e-3, 8e-3)
PRESSURE_ANGLE_RAD = math.radians(20.0)
ZONE_FACTOR = math.sqrt(2.0 / (pm.sin(PRESSURE_ANGLE_RAD) * pm.cos(PRESSURE_ANGLE_RAD)))
# Face width guideline b = 6..12 m (10 m the common choice); the sizer takes the smallest module
# whose strength-required width fits, so b lands where strength puts it inside this range.
FACE_WIDTH_MODULES = (6.0, 12.0)
# Geometry rules for masses (all bodies steel):
PLANET_BORE_FRACTION = 0.4  # bearing bore / planet pitch diameter (needle bearing on a pin)
CARRIER_PLATE_FRACTION = 0.3  # each of two carrier side plates is 0.3 b thick
RING_RIM_MODULES = 3.0  # ring rim beyond its root circle (root = pitch + 1.25 m dedendum)

# Lewis form factor Y (σ = F_t/(b m Y)), 20° full-depth teeth, load at the tip, as tabulated at
# https://gearpy.readthedocs.io/en/latest/mechanical_objects/HelicalGear/lewis_factor.html
# (the classic table, cf. Shigley's Table 14-2); linear interpolation between tooth counts.
_LEWIS_TEETH = np.array(
    [10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 24, 26, 28, 30, 32, 34, 36, 38, 40,
     43, 45, 50, 55, 60, 65, 70, 75, 80, 90, 100, 150, 200, 300, 400, 500], dtype=float,
)  # fmt: skip
_LEWIS_Y = np.array(
    [0.201, 0.226, 0.245, 0.264, 0.276, 0.289, 0.295, 0.302, 0.308, 0.314, 0.320, 0.325,
     0.330, 0.337, 0.344, 0.352, 0.358, 0.364, 0.370, 0.377, 0.383, 0.389, 0.394, 0.399,
     0.408, 0.415, 0.421, 0.425, 0.429, 0.433, 0.436, 0.442, 0.446, 0.458, 0.463, 0.471,
     0.478, 0.484],
)  # fmt: skip


class StageTeeth(FrozenModel):
    """Tooth counts and planet count of a stage; PlanetaryStage checks that they assemble.

    The defaults are issue 8's first-stage candidate: 18/27/72 teeth, three planets, ratio 5.
    """

    sun_teeth: int = Field(18, gt=0)
    planet_teeth: int = Field(27, gt=0)
    ring_teeth: int = Field(72, gt=0)
    planet_count: int = Field(3, ge=1)

    @property
    def speed_ratio(self) -> float:
        """ω_sun / ω_carrier = 1 + n_r / n_s, also T_carrier / T_sun for an ideal stage."""
        return 1.0 + self.ring_teeth / self.sun_teeth


class GearMaterial(FrozenModel):
    """Allowable stress numbers (already for the design life and reliability) and density."""

    allowable_contact_stress_pa: float = Field(gt=0, description="s_ac (Pa)")
    allowable_bending_stress_pa: float = Field(gt=0, description="s_at, one-way bending (Pa)")
    elastic_coefficient_sqrt_pa: float = Field(189.8e3, gt=0, description="Z_E (sqrt(Pa))")
    density_kg_m3: float = Field(7850.0, gt=0, description="steel, 7850 kg/m^3")


CARBURIZED_GRADE_1 = GearMaterial(
    allowable_contact_stress_pa=1241e6, allowable_bending_stress_pa=380e6
)
CARBURIZED_GRADE_2 = GearMaterial(
    allowable_contact_stress_pa=1551e6, allowable_bending_stress_pa=450e6
)


class SizingRule(FrozenModel):
    """Material, load factors on F_t and the minimum safety factors the sizer must keep."""

    material: GearMaterial = CARBURIZED_GRADE_1
    application_factor: float = Field(1.0, ge=1, description="K_A; 1: the torque is the load")
    dynamic_factor: float = Field(1.1, ge=1, description="K_v; low pitch-line speed")
    load_sharing_factor: float = Field(1.0, ge=1, description="K_γ; 1: planets share equally")
    contact_safety_factor: float = Field(1.2, ge=1, description="S_H, minimum")
    bending_safety_factor: float = Field(1.5, ge=1, description="S_F, minimum")
    idler_bending_fraction: float = Field(0.7, gt=0, le=1, description="planet s_at fraction")


DEFAULT_RULE = SizingRule()


@dataclass(frozen=True)
class MeshStresses:
    """Sun-planet mesh stresses and the safety factors achieved (allowable / stress)."""

    tangential_force_n: float
    contact_stress_pa: float
    sun_bending_stress_pa: float
    planet_bending_stress_pa: float
    contact_safety_factor: float
    bending_safety_factor: float  # the worse of sun and planet (planet at the idler fraction)


@dataclass(frozen=True)
class StageSizing:
    """A sized stage: its geometry, stresses, masses and the PlanetaryStage that follows."""

    carrier_torque_n_m: float
    module_m: float
    face_width_m: float
    stresses: MeshStresses
    sun_mass_kg: float
    planet_mass_kg: float  # one planet
    carrier_mass_kg: float  # side plates and planet pins
    ring_mass_kg: float
    stage_mass_kg: float
    stage: PlanetaryStage


def lewis_form_factor(teeth: int) -> float:
    """Lewis Y for 20° full-depth teeth, interpolated in the cited table (10..500 teeth)."""
    if not _LEWIS_TEETH[0] <= teeth <= _LEWIS_TEETH[-1]:
        raise ValueError(f"teeth={teeth}: the Lewis table covers 10..500 teeth")
    return float(np.interp(teeth, _LEWIS_TEETH, _LEWIS_Y))


def mesh_stresses(
    carrier_torque_n_m: float,
    teeth: StageTeeth,
    module_m: float,
    face_width_m: float,
    rule: SizingRule = DEFAULT_RULE,
) -> MeshStresses:
    """Contact and bending stress of the sun-planet mesh for a carrier (input) torque."""
    if not carrier_torque_n_m > 0:
        raise ValueError(f"carrier_torque_n_m={carrier_torque_n_m} must be positive")
    sun_torque_n_m = carrier_torque_n_m / teeth.speed_ratio
    sun_diameter_m = module_m * teeth.sun_teeth
    sun_radius_m = sun_diameter_m / 2
    force_n = rule.load_sharing_factor * sun_torque_n_m / (sun_radius_m * teeth.planet_count)
    load_n = rule.application_factor * rule.dynamic_factor * force_n
    u = teeth.planet_teeth / teeth.sun_teeth  # d_p = u d_s
    contact_pa = (
        rule.material.elastic_coefficient_sqrt_pa
        * ZONE_FACTOR
        * math.sqrt(load_n * (u + 1) / (face_width_m * sun_diameter_m * u))
    )
    sun_bending_pa = load_n / (face_width_m * module_m * lewis_form_factor(teeth.sun_teeth))
    planet_bending_pa = load_n / (face_width_m * module_m * lewis_form_factor(teeth.planet_teeth))
    s_at = rule.material.allowable_bending_stress_pa
    bending_safety = min(
        s_at / sun_bending_pa, rule.idler_bending_fraction * s_at / planet_bending_pa
    )
    return MeshStresses(
        tangential_force_n=force_n,
        contact_stress_pa=contact_pa,
        sun_bending_stress_pa=sun_bending_pa,
        planet_bending_stress_pa=planet_bending_pa,
        contact_safety_factor=rule.material.allowable_contact_stress_pa / contact_pa,
        bending_safety_factor=bending_safety,
    )


def tube_mass_and_inertia(
    outer_diameter_m: float, inner_diameter_m: float, length_m: float, density_kg_m3: float
) -> tuple[float, float]:
    """Mass (kg) and axial inertia (kg m^2) of a hollow cylinder: m (r_o^2 + r_i^2) / 2."""
    r_o, r_i = outer_diameter_m / 2, inner_diameter_m / 2
    r_o2, r_i2 = r_o * r_o, r_i * r_i
    mass_kg = density_kg_m3 * math.pi * (r_o2 - r_i2) * length_m
    return mass_kg, mass_kg * (r_o2 + r_i2) / 2


def build_stage(
    carrier_torque_n_m: float,
    teeth: StageTeeth,
    module_m: float,
    face_width_m: float,
    rule: SizingRule = DEFAULT_RULE,
    efficiency: float = 1.0,
) -> StageSizing:
    """Masses, inertias and stresses of a stage of given module and face width.

    Toothed bodies are cylinders of their pitch diameter (tips and spaces roughly cancel):
    the sun solid; each planet with a bore of 0.4 d_p; the carrier two solid side plates of
    radius r_c + d_p/2, 0.3 b thick each (holes ignored: slightly heavy), plus one steel pin
    per planet, bore diameter and length b, orbiting at r_c = m (n_s + n_p)/2; the fixed ring
    an annulus from its pitch circle to root + 3 m rim, mass only.
    """
    rho = rule.material.density_kg_m3
    n_s, n_p, n_r, count = teeth.sun_teeth, teeth.planet_teeth, teeth.ring_teeth, teeth.planet_count
    sun_d, planet_d = module_m * n_s, module_m * n_p
    bore_d = PLANET_BORE_FRACTION * planet_d
    carrier_radius_m = module_m * (n_s + n_p) / 2
    sun_kg, sun_j = tube_mass_and_inertia(sun_d, 0.0, face_width_m, rho)
    planet_kg, planet_j = tube_mass_and_inertia(planet_d, bore_d, face_width_m, rho)
    plate_d = 2 * carrier_radius_m + planet_d
    plates_kg, plates_j = tube_mass_and_inertia(
        plate_d, 0.0, 2 * CARRIER_PLATE_FRACTION * face_width_m, rho
    )
    pin_kg, pin_j = tube_mass_and_inertia(bore_d, 0.0, face_width_m, rho)
    carrier_kg = plates_kg + count * pin_kg
    carrier_j = plates_j + count * (pin_j + pin_kg * carrier_radius_m * carrier_radius_m)
    ring_outer_d = module_m * (n_r + 2 * (1.25 + RING_RIM_MODULES))
    ring_kg, _ = tube_mass_and_inertia(ring_outer_d, module_m * n_r, face_width_m, rho)
    stage = PlanetaryStage(
        **teeth.model_dump(),
        sun_inertia_kg_m2=sun_j,
        carrier_inertia_kg_m2=carrier_j,
        planet_inertia_kg_m2=planet_j,
        planet_mass_kg=planet_kg,
        carrier_radius_m=carrier_radius_m,
        efficiency=efficiency,
    )
    stresses = mesh_stresses(carrier_torque_n_m, teeth, module_m, face_width_m, rule)
    return StageSizing(
        carrier_torque_n_m=carrier_torque_n_m,
        module_m=module_m,
        face_width_m=face_width_m,
        stresses=stresses,
        sun_mass_kg=sun_kg,
        planet_mass_kg=planet_kg,
        carrier_mass_kg=carrier_kg,
        ring_mass_kg=ring_kg,
        stage_mass_kg=sun_kg + count * planet_kg + carrier_kg + ring_kg,
        stage=stage,
    )


def required_face_width_m(stresses_at_unit_width: MeshStresses, rule: SizingRule) -> float:
    """Face width (m) meeting both minimum safety factors, from the stresses at b = 1 m.

    Contact safety grows as sqrt(b), bending safety as b.
    """
    ratio = rule.contact_safety_factor / stresses_at_unit_width.contact_safety_factor
    contact_m = ratio * ratio
    bending_m = rule.bending_safety_factor / stresses_at_unit_width.bending_safety_factor
    return max(contact_m, bending_m)


def size_stage(
    carrier_torque_n_m: float,
    teeth: StageTeeth,
    rule: SizingRule = DEFAULT_RULE,
    efficiency: float = 1.0,
    modules_m: tuple[float, ...] = ISO_54_MODULES_M,
) -> StageSizing:
    """The smallest module (ISO 54 first choice) whose required face width, rounded up to a
    whole mm and at least 6 m, is at most 12 m; raises ValueError if none is."""
    low, high = FACE_WIDTH_MODULES
    for module_m in sorted(modules_m):
        unit = mesh_stresses(carrier_torque_n_m, teeth, module_m, 1.0, rule)
        needed_m = max(required_face_width_m(unit, rule), low * module_m)
        width_m = math.ceil(round(needed_m * 1e3, 9)) / 1e3
        if width_m <= high * module_m * (1 + 1e-12):
            return build_stage(carrier_torque_n_m, teeth, module_m, width_m, rule, efficiency)
    raise ValueError(
        f"carrier_torque_n_m={carrier_torque_n_m}: no module up to {max(modules_m) * 1e3:g} mm "
        f"carries it within b <= {high:g} m (the largest needs b = {needed_m * 1e3:.1f} mm); "
        "use more planets, a stronger material or a larger module"
    )
