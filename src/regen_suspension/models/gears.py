"""Multi-stage epicyclic (planetary) step-up gear with fixed rings (paper Sect. 2.3).

Each stage: ring fixed, carrier in, sun out. Stage k's sun drives stage k+1's carrier. With the
ring fixed the Willis equation gives, per stage (paper Eq. 6),

    ω_sun / ω_carrier    = 1 + n_ring / n_sun          (step-up ratio)
    ω_planet / ω_carrier = 1 - n_ring / n_planet       (absolute planet spin)

and the kinetic energy of the train referred to the first carrier gives the equivalent inertia
(paper Eq. 7): each body's inertia times the square of its speed ratio, planets counted with
their orbital term ``m_p r_c^2`` on the carrier. Derivation: ``docs/physics.md`` §2.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from ..common.config import FrozenModel
from ..numerics import portable_math as pm


class PlanetaryStage(FrozenModel):
    """One planetary stage with a fixed ring: carrier input, sun output."""

    sun_teeth: int = Field(gt=0, description="n_s")
    planet_teeth: int = Field(gt=0, description="n_p")
    ring_teeth: int = Field(gt=0, description="n_r")
    planet_count: int = Field(ge=1, description="number of planets n")
    sun_inertia_kg_m2: float = Field(ge=0, description="J_s about the sun axis (kg m^2)")
    carrier_inertia_kg_m2: float = Field(ge=0, description="J_c, carrier alone (kg m^2)")
    planet_inertia_kg_m2: float = Field(ge=0, description="J_p, one planet about its axis")
    planet_mass_kg: float = Field(ge=0, description="m_p, one planet (kg)")
    carrier_radius_m: float = Field(gt=0, description="r_c, planet orbit radius (m)")
    efficiency: float = Field(
        1.0, gt=0, le=1, description="mesh efficiency of the stage (power out / power in)"
    )
    drag_torque_nm: float = Field(
        0.0, ge=0, description="no-load drag, Coulomb part, at the sun (fast) shaft (N m)"
    )
    drag_viscous_n_m_s: float = Field(
        0.0, ge=0, description="no-load drag, viscous part, at the sun shaft (N m s/rad)"
    )

    @model_validator(mode="after")
    def _check_meshing(self) -> PlanetaryStage:
        if self.ring_teeth != self.sun_teeth + 2 * self.planet_teeth:
            raise ValueError(
                f"ring_teeth={self.ring_teeth} does not mesh: coaxial gears need "
                f"ring = sun + 2 planet = {self.sun_teeth + 2 * self.planet_teeth}"
            )
        if (self.sun_teeth + self.ring_teeth) % self.planet_count:
            raise ValueError(
                f"planet_count={self.planet_count} cannot be assembled evenly spaced: "
                f"(sun_teeth + ring_teeth) = {self.sun_teeth + self.ring_teeth} must be a "
                "multiple of the planet count"
            )
        # Neighbouring planets must clear each other: centre distance 2 a sin(π/n) with
        # a = m (n_s + n_p) / 2 must exceed the tip diameter m (n_p + 2) (standard addendum).
        if self.planet_count > 1 and (
            (self.sun_teeth + self.planet_teeth) * pm.sin(math.pi / self.planet_count)
            <= self.planet_teeth + 2
        ):
            raise ValueError(
                f"planet_count={self.planet_count}: neighbouring planets of {self.planet_teeth} "
                f"teeth would collide around a {self.sun_teeth}-tooth sun"
            )
        return self

    @property
    def speed_ratio(self) -> float:
        """ω_sun / ω_carrier = 1 + n_r / n_s (paper Eq. 6)."""
        return 1.0 + self.ring_teeth / self.sun_teeth

    @property
    def planet_speed_ratio(self) -> float:
        """ω_planet / ω_carrier = 1 - n_r / n_p (absolute planet spin, paper Eq. 6)."""
        return 1.0 - self.ring_teeth / self.planet_teeth

    @property
    def carrier_assembly_inertia_kg_m2(self) -> float:
        """Carrier plus planets' orbital inertia, J_c + n m_p r_c^2 (kg m^2)."""
        return self.carrier_inertia_kg_m2 + (
            self.planet_count * self.planet_mass_kg * self.carrier_radius_m * self.carrier_radius_m
        )


class EpicyclicGear(FrozenModel):
    """Planetary stages in series: stage 1's carrier is the input, the last sun the output.

    ``loss_model`` says what the mesh loss acts on (``docs/physics.md`` §2.1):
    ``"generator_torque"`` (the original model: the reflected generator torque over the
    efficiency) or ``"transmitted_torque"`` (a mesh friction torque ``(1/η - 1)|T_t|``
    against the rotation, ``T_t`` the whole torque the teeth carry: the generator's and the
    inertial torque of everything beyond the first carrier). The stages' no-load drag acts
    in either.
    """

    stages: tuple[PlanetaryStage, ...] = Field(min_length=1)
    loss_model: Literal["generator_torque", "transmitted_torque"] = "generator_torque"

    @property
    def ratio(self) -> float:
        """Overall step-up ratio r = ω_out / ω_in (dimensionless)."""
        return math.prod(stage.speed_ratio for stage in self.stages)

    @property
    def efficiency(self) -> float:
        """Overall mesh efficiency: product of the stage efficiencies."""
        return math.prod(stage.efficiency for stage in self.stages)

    def carrier_speed_ratios(self) -> tuple[float, ...]:
        """ω_carrier,k / ω_in for each stage k (1 for the first)."""
        ratios = [1.0]
        for stage in self.stages[:-1]:
            ratios.append(ratios[-1] * stage.speed_ratio)
        return tuple(ratios)

    def planet_speed_ratios(self) -> tuple[float, ...]:
        """ω_planet,k / ω_in for each stage k."""
        return tuple(
            c * s.planet_speed_ratio
            for c, s in zip(self.carrier_speed_ratios(), self.stages, strict=True)
        )

    def sun_speed_ratios(self) -> tuple[float, ...]:
        """ω_sun,k / ω_in for each stage k; the last one equals :attr:`ratio`."""
        return tuple(
            c * s.speed_ratio for c, s in zip(self.carrier_speed_ratios(), self.stages, strict=True)
        )

    @property
    def equivalent_inertia_kg_m2(self) -> float:
        """J_eq referred to the input carrier (kg m^2), paper Eq. 7.

        Sum over stages of ``J_s (ω_s/ω_in)^2 + (J_c + n m_p r_c^2)(ω_c/ω_in)^2
        + n J_p (ω_p/ω_in)^2``. A stage's sun and the next carrier are one rigid body; both
        inertias count.
        """
        total = 0.0
        for stage, carrier, sun, planet in zip(
            self.stages,
            self.carrier_speed_ratios(),
            self.sun_speed_ratios(),
            self.planet_speed_ratios(),
            strict=True,
        ):
            total += stage.sun_inertia_kg_m2 * (sun * sun)
            total += stage.carrier_assembly_inertia_kg_m2 * (carrier * carrier)
            total += stage.planet_count * stage.planet_inertia_kg_m2 * (planet * planet)
        return total

    @property
    def first_carrier_inertia_kg_m2(self) -> float:
        """The first carrier with its planets' orbital inertia (kg m^2): the input side of
        the first mesh, moving with the arm shaft."""
        return self.stages[0].carrier_assembly_inertia_kg_m2

    @property
    def drag_at_input(self) -> tuple[float, float]:
        """The stages' no-load drag referred to the input carrier by power: (Coulomb N m,
        viscous N m s/rad) = (Σ ρ_k T_c,k, Σ ρ_k² c_k), ρ_k the k-th sun's speed ratio."""
        coulomb = viscous = 0.0
        for stage, sun in zip(self.stages, self.sun_speed_ratios(), strict=True):
            coulomb += sun * stage.drag_torque_nm
            viscous += sun * sun * stage.drag_viscous_n_m_s
        return coulomb, viscous
