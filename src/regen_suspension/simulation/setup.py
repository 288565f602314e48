"""What a simulator is set up from and checked against before it runs: its time stepping
(:class:`SimulationConfig`), the absorbers it takes and their kernel parameters, and the checks
of a batch (speeds, the roads' memory and spacing, the battery on the RSA's bus). The simulator
(:mod:`.simulator`) re-exports the public names.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..common.config import FrozenModel
from ..models.absorber import N_RSA_PARAMETERS, RegenerativeAbsorber
from ..models.battery import Battery
from ..models.damper import HydraulicDamper, LinearDamper
from ..models.limits import MAX_ROAD_BATCH_BYTES, check_speed, check_time_steps
from ..models.road import RoadProfile

# -- configuration ----------------------------------------------------------------------------


class SimulationConfig(FrozenModel):
    """Time stepping: physics sub-steps of ``physics_step_s`` inside each control interval."""

    physics_step_s: float = Field(1e-3, gt=0, description="integrator step (s)")
    control_interval_s: float = Field(1e-2, gt=0, description="command hold time (s)")
    integrator: Literal["rk4"] = Field(
        "rk4",
        description="classical RK4 (Euler and Heun are not offered: their stability regions "
        "miss the imaginary axis, so every lightly damped oscillation of the car grows)",
    )
    #: Each car starts at rest, so its road blends in from level over this time (s; road.
    #: blend_in): a car driving onto a rough road meets it with its wheel already moving, but
    #: one started at rest on class H at 40 m/s, whose surface moves at metres per second,
    #: has its wheel thrown off the ground within the first millisecond. 0: the road as given.
    lead_in_s: float = Field(
        0.1,
        ge=0.0,
        description="time (s) over which each car's road blends in from level at its start "
        "(cars start at rest; 0: the road as given from the first instant)",
    )

    @field_validator("integrator", mode="before")
    @classmethod
    def _offered(cls, value):
        if value in ("euler", "heun"):
            raise ValueError(
                f"integrator {value!r} is not offered: its stability region misses the "
                "imaginary axis, so every lightly damped oscillation of the car grows (the "
                "fuzzer found ledger errors of 1e6 with Euler and 5e-3 with Heun); use 'rk4'"
            )
        return value

    @model_validator(mode="after")
    def _whole_substeps(self) -> SimulationConfig:
        check_time_steps(self.physics_step_s, self.control_interval_s, "simulation")
        ratio = self.control_interval_s / self.physics_step_s
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"control_interval_s={self.control_interval_s} is not a whole number of "
                f"physics steps of physics_step_s={self.physics_step_s} (ratio {ratio:.6g})"
            )
        return self

    @property
    def substeps(self) -> int:
        return round(self.control_interval_s / self.physics_step_s)


Absorber = LinearDamper | HydraulicDamper | RegenerativeAbsorber


def absorber_kernel_parameters(absorber: Absorber) -> tuple[int, np.ndarray]:
    """(kind code, parameter vector) of an absorber for the kernel; each model owns its own
    (``kernel_parameters()``) and rejects what the simulator cannot run."""
    if not isinstance(absorber, LinearDamper | HydraulicDamper | RegenerativeAbsorber):
        raise TypeError(f"unknown absorber type {type(absorber).__name__}")
    kind, params = absorber.kernel_parameters()
    padded = np.zeros(max(params.size, N_RSA_PARAMETERS))  # the kernel reads a fixed length
    padded[: params.size] = params
    return kind, padded


def _check_speeds(speeds: np.ndarray) -> None:
    for speed in np.unique(speeds):
        check_speed(float(speed), "speed_m_s")


def _check_road_memory(cars: int, samples: int) -> None:
    """Refuse a batch whose roads would not fit the stated memory limit, before allocating."""
    if cars * samples * 8 > MAX_ROAD_BATCH_BYTES:
        raise ValueError(
            f"{cars} roads of {samples} samples need {cars * samples * 8 / 2**30:.3g} GiB, "
            f"above the limit of {MAX_ROAD_BATCH_BYTES / 2**30:.3g} GiB "
            "(regen_suspension.models.limits.MAX_ROAD_BATCH_BYTES): use fewer cars, a lower "
            "speed or shorter runs"
        )


def _check_spacing(roads: Sequence[RoadProfile], spacing: float) -> None:
    if any(r.spacing_m != spacing for r in roads):
        raise ValueError("all roads of a batch need the same spacing_m")


def _check_battery_matches(absorber: Absorber, battery: Battery) -> None:
    """A converter modelled in the RSA charges its own bus: the battery must sit on that bus
    and must not apply a second, lumped converter efficiency."""
    converter = getattr(getattr(absorber, "generator", None), "converter", None)
    if converter is None:
        return
    if battery.converter_efficiency != 1.0:
        raise ValueError(
            f"battery.converter_efficiency={battery.converter_efficiency}: the RSA's converter "
            "already models the converter's losses; set it to 1"
        )
    if battery.nominal_voltage_v != converter.bus_voltage_v:
        raise ValueError(
            f"battery.nominal_voltage_v={battery.nominal_voltage_v} V differs from the RSA "
            f"converter's bus_voltage_v={converter.bus_voltage_v} V"
        )


class StrokeLimitError(RuntimeError):
    """The absorber's stroke reached its mechanism's singular end during a simulation."""
