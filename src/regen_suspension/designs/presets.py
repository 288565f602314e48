"""Named presets: vehicles and absorbers with their installation (derivations in
``docs/physics.md`` §5 and §8)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Annotated

from pydantic import AfterValidator

from ..models.absorber import Friction, RegenerativeAbsorber
from ..models.battery import Battery
from ..models.converter import Converter
from ..models.damper import HydraulicDamper, LinearDamper
from ..models.gears import EpicyclicGear
from ..models.generator import ResistiveGenerator, calibrate_to_test_bench
from ..models.machine import SIEMENS_1FT7044, PmsmDatasheet
from ..models.mechanism import ArmMechanism
from ..models.prototype import prototype_gear
from ..models.quarter_car import Installation, QuarterCar, TopMount
from .gear_sizing import SizingRule, StageSizing, StageTeeth, size_stage

#: Vehicle corners. "passenger": the Hrovat-style reference (250 / 35 kg, 16 / 160 kN/m).
VEHICLES: dict[str, QuarterCar] = {"passenger": QuarterCar()}

#: Linear damper of the reference quarter car, at the wheel (N s/m).
REFERENCE_DAMPING_N_S_PER_M = 1200.0
#: The v1 RSA's nominal load: the one whose damping at the static stroke is this (N s/m). The
#: comfort-vs-energy study (experiments/comfort_vs_energy, README finding 7) found it the
#: least-regret fixed load over classes B-D at 10-30 m/s; the reference damper's 1200, the
#: nominal before, buys road holding at a large cost in comfort and some in harvest.
V1_NOMINAL_DAMPING_N_S_PER_M = 400.0


@dataclass(frozen=True)
class RsaPreset:
    """An RSA design, how it is installed, and the load it runs at by default."""

    absorber: RegenerativeAbsorber
    installation: Installation
    nominal_load_resistance_ohm: float
    description: str
    battery: Battery = field(default_factory=Battery)
    """The battery its converter charges (the default: the 12 V battery of a lumped converter)."""


def scaled_gear(linear_scale: float, stage_efficiency: float) -> EpicyclicGear:
    """The prototype's tooth counts with every part scaled geometrically by ``linear_scale``:
    inertias x s^5, masses x s^3, radii x s (torque capacity grows about as s^3)."""
    s = linear_scale
    stages = tuple(
        stage.model_copy(
            update={
                "sun_inertia_kg_m2": stage.sun_inertia_kg_m2 * (s * s * s * s * s),
                "carrier_inertia_kg_m2": stage.carrier_inertia_kg_m2 * (s * s * s * s * s),
                "planet_inertia_kg_m2": stage.planet_inertia_kg_m2 * (s * s * s * s * s),
                "planet_mass_kg": stage.planet_mass_kg * (s * s * s),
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


# -- the vehicle-scale design an engineer would build (docs/physics.md §8.2) -------------------
#: The 48 V bus (a mild-hybrid network: Audi's eROT runs on one) and its pack (0.5 kWh).
BUS_VOLTAGE_V = 48.0
BATTERY_48V = Battery(nominal_voltage_v=BUS_VOLTAGE_V, capacity_ah=10.4, converter_efficiency=1.0)
#: The speed (rad/s) up to which the rewound machine's EMF stays within 90 % of the bus.
CONTROLLED_SPEED_RAD_S = 3600.0 * 2.0 * math.pi / 60.0
#: Stage teeth: 25/20/65 and 20/16/52, three planets each, 3.6 x 3.6 = 12.96.
STAGE_TEETH = (
    StageTeeth(sun_teeth=25, planet_teeth=20, ring_teeth=65, planet_count=3),
    StageTeeth(sun_teeth=20, planet_teeth=16, ring_teeth=52, planet_count=3),
)
#: The gears are sized for the machine's short-time torque times this application factor
#: (moderate shocks); the inertial peaks of end-stop hits above it need a torque limiter.
GEAR_APPLICATION_FACTOR = 1.25
#: A planetary stage's catalogue efficiency at rated torque and its no-load drag there, as a
#: fraction of its fast-shaft rated torque at 3000 rpm (Beckhoff AG2250 / AG3210: 97 %, 2-3 %).
CATALOGUE_STAGE_EFFICIENCY = 0.97
DRAG_FRACTION_OF_RATED = 0.025
DRAG_REFERENCE_SPEED_RAD_S = 3000.0 * 2.0 * math.pi / 60.0
#: The viscous share of that drag at the reference speed (no catalogue gives a speed law:
#: an assumption, swept in experiments/rsa_sensitivity).
DRAG_VISCOUS_SHARE = 0.3


def converter_48v() -> Converter:
    """The three-phase active rectifier on the 48 V bus (docs/physics.md §9.2): 100 V
    MOSFETs of 1.5 mΩ (Infineon IPT015N10N5) at 1.7x hot plus a 0.25 mΩ shunt; 20 kHz,
    80 ns switching edges and 1 µs dead time with 0.8 V body diodes; 3 W standby; the
    battery takes up to 42 A (2 kW) from one corner."""
    f_sw, edges_s, dead_s, diode_v = 20e3, 80e-9, 1e-6, 0.8
    # per dc-equivalent ampere (i = √3 I, mean |i_phase| = (2√2/π) I over three legs)
    mean_abs_per_dc_amp = 3.0 * (2.0 * math.sqrt(2.0) / math.pi) / math.sqrt(3.0)
    switching = 0.5 * BUS_VOLTAGE_V * edges_s * f_sw * mean_abs_per_dc_amp
    dead_time = 2.0 * dead_s * f_sw * diode_v * mean_abs_per_dc_amp
    return Converter(
        bus_voltage_v=BUS_VOLTAGE_V,
        minimum_input_voltage_v=0.5,
        standby_power_w=3.0,
        conduction_resistance_ohm=1.7 * 1.5e-3 + 0.25e-3,
        switching_loss_v=switching + dead_time,
        charge_current_limit_a=42.0,
    )


def sized_gear(machine: PmsmDatasheet) -> tuple[EpicyclicGear, tuple[StageSizing, ...]]:
    """Two stages sized (gear_sizing) for the machine's short-time torque reflected to each
    carrier times GEAR_APPLICATION_FACTOR, with the catalogue-calibrated losses: the drag
    ``DRAG_FRACTION_OF_RATED`` of the stage's fast-shaft torque at 3000 rpm, split into
    Coulomb and viscous parts, and a mesh efficiency such that the stage makes
    CATALOGUE_STAGE_EFFICIENCY at that point: ``1/η_m = 1/η_cat - T_0/T_N``."""
    rule = SizingRule(application_factor=GEAR_APPLICATION_FACTOR)
    mesh_efficiency = 1.0 / (1.0 / CATALOGUE_STAGE_EFFICIENCY - DRAG_FRACTION_OF_RATED)
    sizings, fast_torque = [], machine.max_torque_nm
    for teeth in reversed(STAGE_TEETH):  # from the machine outwards
        carrier_torque = fast_torque * teeth.speed_ratio
        sizing = size_stage(carrier_torque, teeth, rule, efficiency=mesh_efficiency)
        drag = DRAG_FRACTION_OF_RATED * fast_torque
        stage = sizing.stage.model_copy(
            update={
                "drag_torque_nm": (1.0 - DRAG_VISCOUS_SHARE) * drag,
                "drag_viscous_n_m_s": DRAG_VISCOUS_SHARE * drag / DRAG_REFERENCE_SPEED_RAD_S,
            }
        )
        sizings.append(dataclasses.replace(sizing, stage=stage))
        fast_torque = carrier_torque
    sizings.reverse()
    gear = EpicyclicGear(stages=tuple(z.stage for z in sizings), loss_model="transmitted_torque")
    return gear, tuple(sizings)


def vehicle_rsa_v1() -> RsaPreset:
    """The vehicle-scale RSA with datasheet hardware (docs/physics.md §8.2): the Siemens
    1FT7044 PMSM rewound for the 48 V bus, an active rectifier with its losses and brake path,
    two stages sized for the machine's torque with catalogue-calibrated losses; the legacy
    preset's linkage (0.25 m arms, motion ratio 0.8, 20 N friction)."""
    machine = SIEMENS_1FT7044.rewound_for_bus(BUS_VOLTAGE_V, CONTROLLED_SPEED_RAD_S)
    gear, _ = sized_gear(machine)
    legacy = vehicle_scale_rsa().absorber
    absorber = RegenerativeAbsorber(
        mechanism=legacy.mechanism,
        gear=gear,
        generator=machine.dc_equivalent(converter_48v()),
        plate_inertia_kg_m2=legacy.plate_inertia_kg_m2,
        rotor_inertia_kg_m2=machine.rotor_inertia_kg_m2,
        friction=legacy.friction,
    )
    installation = Installation(motion_ratio=0.8)
    from .load_map import LoadMap  # it reads presets: imported here, not at the top

    # nominal: the comfort-vs-energy study's compromise load (V1_NOMINAL_DAMPING_N_S_PER_M)
    nominal = float(
        LoadMap(absorber, installation).load_resistance_ohm(V1_NOMINAL_DAMPING_N_S_PER_M)
    )
    return RsaPreset(
        absorber,
        installation,
        nominal,
        "vehicle-scale RSA with datasheet machine, sized gears, 48 V converter and battery",
        BATTERY_48V,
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


#: Tyre vertical damping of a passenger tyre (N s/m): MF-Tyre's 185/80R14 example file gives
#: 50 N s/m, TMeasy's passenger-car rule (ξ = 0.05 on the tyre's own 11.5 kg, 160 kN/m) 68.
TYRE_DAMPING_N_S_PER_M = 60.0
#: The RSA's linkage (plate, rods and joints) and the share of it the wheel carries: a lever
#: pivoted on the body moves about a third of its mass with the wheel (kinetic energy of a
#: uniform bar pivoted at one end); machine and gears sit on the body (as Audi's eROT).
LINKAGE_MASS_KG = 1.5
LINKAGE_UNSPRUNG_SHARE = 1.0 / 3.0


#: The RSA housing's rubber mount to the body (no source found for either figure: assumed
#: mid-range of 0.5-3 MN/m, a rubber loss factor of 0.15; the sensitivity study sweeps them).
MOUNT_STIFFNESS_N_PER_M = 2.0e6
MOUNT_LOSS_FACTOR = 0.15


def rsa_v1_housing_mass_kg() -> float:
    """The machine and the gear parts (sized, housing shell not counted) (kg): the node."""
    machine = SIEMENS_1FT7044
    _, sizings = sized_gear(machine.rewound_for_bus(BUS_VOLTAGE_V, CONTROLLED_SPEED_RAD_S))
    return machine.mass_kg + sum(z.stage_mass_kg for z in sizings)


def rsa_v1_masses(housing_kg: float | None = None) -> tuple[float, float]:
    """(sprung, unsprung) mass (kg) the v1 RSA adds to the corner: its housing (sized unless
    given) and two thirds of the linkage sprung, a third unsprung."""
    housing = rsa_v1_housing_mass_kg() if housing_kg is None else housing_kg
    unsprung = LINKAGE_UNSPRUNG_SHARE * LINKAGE_MASS_KG
    return housing + LINKAGE_MASS_KG - unsprung, unsprung


def passenger_v1() -> QuarterCar:
    """The passenger corner with its tyre's damping, the v1 RSA's masses and the housing's
    mount (docs §5.1-5.2): the reference corner's 250 / 35 kg taken as the car without its
    absorber; the mount's damping is the loss factor's at the housing's own frequency on it,
    ``c = η sqrt(k m)``."""
    base = QuarterCar()
    housing = rsa_v1_housing_mass_kg()
    sprung, unsprung = rsa_v1_masses(housing)
    mount = TopMount(
        stiffness_n_per_m=MOUNT_STIFFNESS_N_PER_M,
        damping_n_s_per_m=MOUNT_LOSS_FACTOR * math.sqrt(MOUNT_STIFFNESS_N_PER_M * housing),
        node_mass_kg=housing,
    )
    return QuarterCar(
        **{
            **base.model_dump(),
            "sprung_mass_kg": base.sprung_mass_kg + sprung,
            "unsprung_mass_kg": base.unsprung_mass_kg + unsprung,
            "tire_damping_n_s_per_m": TYRE_DAMPING_N_S_PER_M,
            "top_mount": mount.model_dump(),
        }
    )


VEHICLES["passenger_v1"] = passenger_v1()

RSA_PRESETS = {
    "vehicle": vehicle_scale_rsa,
    "vehicle_v1": vehicle_rsa_v1,
    "prototype": prototype_rsa,
}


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
