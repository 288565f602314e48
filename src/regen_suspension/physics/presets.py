"""Named presets: vehicles and absorbers with their installation (derivations in
``docs/physics.md`` §5 and §8)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import AfterValidator

from .absorber import Friction, RegenerativeAbsorber
from .damper import HydraulicDamper, LinearDamper
from .gears import EpicyclicGear
from .generator import ResistiveGenerator, calibrate_to_test_bench
from .mechanism import ArmMechanism
from .prototype import prototype_gear
from .quarter_car import Installation, QuarterCar

#: Vehicle corners. "passenger": the Hrovat-style reference (250 / 35 kg, 16 / 160 kN/m).
VEHICLES: dict[str, QuarterCar] = {"passenger": QuarterCar()}

#: Linear damper of the reference quarter car, at the wheel (N s/m).
REFERENCE_DAMPING_N_S_PER_M = 1200.0


@dataclass(frozen=True)
class RsaPreset:
    """An RSA design, how it is installed, and the load it runs at by default."""

    absorber: RegenerativeAbsorber
    installation: Installation
    nominal_load_resistance_ohm: float
    description: str


def scaled_gear(linear_scale: float, stage_efficiency: float) -> EpicyclicGear:
    """The prototype's tooth counts with every part scaled geometrically by ``linear_scale``:
    inertias x s^5, masses x s^3, radii x s (torque capacity grows about as s^3)."""
    s = linear_scale
    stages = tuple(
        stage.model_copy(
            update={
                "sun_inertia_kg_m2": stage.sun_inertia_kg_m2 * s**5,
                "carrier_inertia_kg_m2": stage.carrier_inertia_kg_m2 * s**5,
                "planet_inertia_kg_m2": stage.planet_inertia_kg_m2 * s**5,
                "planet_mass_kg": stage.planet_mass_kg * s**3,
                "carrier_radius_m": stage.carrier_radius_m * s,
            }
        )
        for stage in prototype_gear(stage_efficiency).stages
    )
    return EpicyclicGear(stages=stages)


def vehicle_scale_rsa() -> RsaPreset:
    """The prototype scaled to a passenger-car corner (``docs/physics.md`` §8): arm lengths x5
    (0.25 m, stroke +-125 mm) at motion ratio 0.8, gears x2.5, a 2 kW-class PM machine."""
    absorber = RegenerativeAbsorber(
        mechanism=ArmMechanism(
            upper_joint_spacing_m=0.25, lower_joint_spacing_m=0.25, rod_length_m=0.25
        ),
        gear=scaled_gear(2.5, stage_efficiency=0.95),
        generator=ResistiveGenerator(
            emf_constant_v_s_per_rad=0.06,
            armature_resistance_ohm=0.12,
            threshold_voltage_v=0.7,
            rated_current_a=150.0,
            rated_power_w=2000.0,
        ),
        plate_inertia_kg_m2=2.6e-3,
        rotor_inertia_kg_m2=3.0e-5,
        friction=Friction(coulomb_force_n=20.0, smoothing_velocity_m_s=0.01),
    )
    return RsaPreset(
        absorber,
        Installation(motion_ratio=0.8),
        0.3,
        "vehicle-scale RSA derived from the prototype",
    )


def prototype_rsa() -> RsaPreset:
    """The paper's prototype (Table 1, lossless gears) with its generator replaced by the
    resistive model calibrated to the test bench, installed at motion ratio 0.16 so that
    +-75 mm of wheel travel uses +-12 mm of its +-25 mm stroke (52 % margin to the toggle,
    as the vehicle-scale design)."""
    calibration = calibrate_to_test_bench()
    absorber = RegenerativeAbsorber(generator=calibration.generator)
    return RsaPreset(
        absorber,
        Installation(motion_ratio=0.16),
        calibration.load_resistance_ohm,
        "the paper's prototype (calibrated)",
    )


RSA_PRESETS = {"vehicle": vehicle_scale_rsa, "prototype": prototype_rsa}


def _known(table: dict, what: str):
    def check(name: str) -> str:
        if name not in table:
            raise ValueError(f"unknown {what} {name!r}; valid: {', '.join(table)}")
        return name

    return AfterValidator(check)


#: Config field types: a preset name, validated with the valid ones listed on error.
VehicleName = Annotated[str, _known(VEHICLES, "vehicle")]
RsaPresetName = Annotated[str, _known(RSA_PRESETS, "rsa_preset")]


def passive_absorber(kind: str, damping_n_s_per_m: float | None = None):
    """A linear (``damping_n_s_per_m`` or the reference) or the default hydraulic damper."""
    if kind == "linear":
        if damping_n_s_per_m is None:
            damping_n_s_per_m = REFERENCE_DAMPING_N_S_PER_M
        return LinearDamper(coefficient_n_s_per_m=damping_n_s_per_m)
    if kind == "hydraulic":
        if damping_n_s_per_m is not None:
            raise ValueError("damping_n_s_per_m applies to the linear damper only")
        return HydraulicDamper()
    raise ValueError(f"unknown passive absorber {kind!r}; valid: linear, hydraulic")
