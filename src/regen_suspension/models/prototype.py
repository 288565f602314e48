"""The paper's prototype (Syuhri et al. 2018, Table 1): arm mechanism and gear parameters."""

from __future__ import annotations

from .gears import EpicyclicGear, PlanetaryStage
from .mechanism import ArmMechanism

#: Bottom plate (rod CD) inertia about its axis, J_CD (kg m^2), Table 1.
PROTOTYPE_PLATE_INERTIA_KG_M2 = 3.3717e-4
#: Generator rotor inertia, J_G (kg m^2), Table 1.
PROTOTYPE_ROTOR_INERTIA_KG_M2 = 1.2778e-7


def prototype_mechanism() -> ArmMechanism:
    """L_AB = L_CD = L_AD = 0.05 m (Table 1)."""
    return ArmMechanism(upper_joint_spacing_m=0.05, lower_joint_spacing_m=0.05, rod_length_m=0.05)


#: The paper's assumed friction loss, 20 % per gear stage (Sect. 2.3).
PAPER_STAGE_EFFICIENCY = 0.8


def prototype_gear(stage_efficiency: float = 1.0) -> EpicyclicGear:
    """The two-stage epicyclic gear of Table 1 with the given mesh efficiency per stage.

    Lossless by default. The paper states 20 % loss per stage (:data:`PAPER_STAGE_EFFICIENCY`)
    but its own equations never apply it consistently (``docs/physics.md`` §4)."""
    sun_inertia = 1.2778e-7  # J_s1 = J_s2 (kg m^2)
    return EpicyclicGear(
        stages=(
            PlanetaryStage(
                sun_teeth=14,
                planet_teeth=25,
                ring_teeth=64,
                planet_count=3,
                sun_inertia_kg_m2=sun_inertia,
                carrier_inertia_kg_m2=1.0633e-5,
                planet_inertia_kg_m2=6.7584e-8,
                planet_mass_kg=0.00135,
                carrier_radius_m=0.00975,
                efficiency=stage_efficiency,
            ),
            PlanetaryStage(
                sun_teeth=8,
                planet_teeth=28,
                ring_teeth=64,
                planet_count=3,
                sun_inertia_kg_m2=sun_inertia,
                carrier_inertia_kg_m2=5.7181e-6,
                planet_inertia_kg_m2=1.6073e-7,
                planet_mass_kg=0.00255,
                carrier_radius_m=0.011,
                efficiency=stage_efficiency,
            ),
        )
    )
