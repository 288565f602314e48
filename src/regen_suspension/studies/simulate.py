"""One quarter-car run on an ISO 8608 road: the ``regen-suspension simulate`` command."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..common.config import FrozenModel
from ..common.provenance import provenance
from ..designs.presets import RSA_PRESETS, VEHICLES, RsaPresetName, VehicleName, passive_absorber
from ..metrics.energy import energy_metrics_from_sums
from ..metrics.ride import ride_metrics_from_sums
from ..models import limits
from ..models.road import IsoRoad, RoadClass
from ..simulation.simulator import QuarterCarSimulator, SimulationConfig


class SimulateSpec(FrozenModel):
    """Everything a ``simulate`` run depends on (SI units)."""

    absorber: Literal["linear", "hydraulic", "rsa"] = "rsa"
    damping_n_s_per_m: float | None = Field(None, ge=0, description="linear damper only")
    load_resistance_ohm: float | None = Field(
        None, ge=0, allow_inf_nan=True, description="RSA only (ohm, inf: open circuit)"
    )
    rsa_preset: RsaPresetName = "vehicle"
    road_class: RoadClass = "C"
    speed_m_s: float = Field(20.0, gt=0)
    duration_s: float = Field(300.0, gt=0)
    seed: int = Field(0, ge=0)
    vehicle: VehicleName = "passenger"
    simulation: SimulationConfig = Field(default_factory=SimulationConfig)

    @field_validator("speed_m_s")
    @classmethod
    def _speed_in_envelope(cls, value: float) -> float:
        limits.check_speed(value, "speed_m_s")
        return value

    @field_validator("duration_s")
    @classmethod
    def _duration_in_envelope(cls, value: float) -> float:
        limits.check_range(
            value, "duration_s", limits.MIN_SIMULATE_DURATION_S, limits.MAX_SIMULATE_DURATION_S,
            "s", "shorter runs at walking pace ride a flat road; an hour converges the metrics",
        )  # fmt: skip
        return value

    @model_validator(mode="after")
    def _commands_match(self) -> SimulateSpec:
        limits.check_lead_in(self.simulation.lead_in_s, self.duration_s, "duration_s")
        if self.damping_n_s_per_m is not None and self.absorber != "linear":
            raise ValueError(
                f"damping_n_s_per_m applies to the linear absorber, not {self.absorber}"
            )
        if self.load_resistance_ohm is not None and self.absorber != "rsa":
            raise ValueError(
                f"load_resistance_ohm applies to the rsa absorber, not {self.absorber}"
            )
        return self


@dataclass(frozen=True)
class SimulationResult:
    spec: SimulateSpec
    metrics: dict[str, float]
    vehicle: dict[str, float]
    road: dict[str, Any]
    absorber: dict[str, Any]
    traces: dict[str, np.ndarray]

    def as_json(self) -> dict[str, Any]:
        """The ``--json`` document, strict JSON: an open circuit (infinite load resistance)
        is the string ``"open_circuit"``, and a metric that is undefined for the run is
        ``null`` with its reason in ``undefined_metrics``."""
        metrics, undefined = defined_metrics(self.metrics)
        config = self.spec.model_dump(mode="json")
        config["load_resistance_ohm"] = json_load_resistance(config["load_resistance_ohm"])
        absorber = dict(self.absorber)
        if "load_resistance_ohm" in absorber:
            absorber["load_resistance_ohm"] = json_load_resistance(absorber["load_resistance_ohm"])
        return {
            "metrics": metrics,
            "undefined_metrics": undefined,
            "vehicle": self.vehicle,
            "road": self.road,
            "absorber": absorber,
            "provenance": provenance(config),
        }


#: JSON has no infinity: an infinite load resistance is written as this string.
OPEN_CIRCUIT = "open_circuit"

#: Why a metric can be undefined (non-finite) for a run that is otherwise valid.
UNDEFINED_REASONS = {
    "energy_balance_error": "the road did no work on the car (zero energy throughput), so "
    "there is nothing to relate the ledger residual to",
}


def json_load_resistance(value: float | None) -> float | str | None:
    return OPEN_CIRCUIT if value is not None and math.isinf(value) else value


def defined_metrics(metrics: dict[str, float]) -> tuple[dict[str, float | None], dict[str, str]]:
    """The metrics with every non-finite value replaced by ``None``, and the reason for each."""
    out, undefined = {}, {}
    for name, value in metrics.items():
        if math.isfinite(value):
            out[name] = value
        else:
            out[name] = None
            undefined[name] = UNDEFINED_REASONS.get(name, f"the value is {value}")
    return out, undefined


def simulate(spec: SimulateSpec, record: bool = True) -> SimulationResult:
    """Run one car over one seeded road realization."""
    vehicle = VEHICLES[spec.vehicle]
    if spec.absorber == "rsa":
        preset = RSA_PRESETS[spec.rsa_preset]()
        absorber, installation, battery = preset.absorber, preset.installation, preset.battery
        command = (
            preset.nominal_load_resistance_ohm
            if spec.load_resistance_ohm is None
            else spec.load_resistance_ohm
        )
        absorber_info = {
            "kind": "rsa",
            "preset": spec.rsa_preset,
            "load_resistance_ohm": command,
            "motion_ratio": installation.motion_ratio,
        }
    else:
        absorber = passive_absorber(spec.absorber, spec.damping_n_s_per_m)
        installation, battery = None, None
        command = absorber.coefficient_n_s_per_m if spec.absorber == "linear" else None
        absorber_info = {"kind": spec.absorber, **absorber.model_dump(mode="json")}
    road = IsoRoad(road_class=spec.road_class)
    length = spec.speed_m_s * (spec.duration_s + 2 * spec.simulation.control_interval_s)
    profile = road.profile(length, np.random.default_rng(spec.seed))
    sim = QuarterCarSimulator(
        absorber, vehicle=vehicle, installation=installation, config=spec.simulation,
        battery=battery,
    )  # fmt: skip
    sim.reset(profile, spec.speed_m_s)
    sums, traces = sim.run(spec.duration_s, command, record=record)
    metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
    return SimulationResult(
        spec=spec,
        metrics={k: float(np.asarray(v)[0]) for k, v in metrics.items()},
        vehicle={
            "sprung_mass": vehicle.sprung_mass_kg,
            "unsprung_mass": vehicle.unsprung_mass_kg,
            "spring_stiffness": vehicle.spring_stiffness_n_per_m,
            "tire_stiffness": vehicle.tire_stiffness_n_per_m,
            "tire_damping": vehicle.tire_damping_n_s_per_m,
        },
        road={
            "class": road.road_class,
            "gd_n0": road.gd_n0_m3,
            "n0": 0.1,
            "waviness": road.waviness,
            "n_min": road.n_min_cycles_per_m,
            "n_max": road.n_max_cycles_per_m,
            "speed": spec.speed_m_s,
        },
        absorber=absorber_info,
        traces={k: v[0] for k, v in traces.items()} if traces else {},
    )


def plot_result(result: SimulationResult, path: Path) -> None:
    """Road, body acceleration (raw and W_k), travel, tyre load and harvested power vs time."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..common.provenance import write_atomic

    tr = result.traces
    t = tr["time_s"]
    fig = Figure(figsize=(11, 11))
    FigureCanvasAgg(fig)  # its own canvas: pyplot and the global backend are never touched
    axes = fig.subplots(5, 1, sharex=True)
    axes[0].plot(t, 1e3 * tr["road_m"], lw=0.7)
    axes[0].set_ylabel("road (mm)")
    axes[1].plot(t, tr["body_accel_m_s2"], lw=0.5, label="body")
    axes[1].plot(t, tr["weighted_accel_m_s2"], lw=0.5, label="W_k weighted")
    axes[1].set_ylabel("accel. (m/s²)")
    axes[1].legend(loc="upper right")
    axes[2].plot(t, 1e3 * tr["deflection_m"], lw=0.6)
    axes[2].set_ylabel("travel (mm)")
    axes[3].plot(t, 1e-3 * tr["tire_force_n"], lw=0.6)
    axes[3].set_ylabel("tyre load (kN)")
    axes[4].plot(t, tr["harvested_power_w"], lw=0.6)
    axes[4].set_ylabel("harvested (W)")
    axes[4].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    m, s = result.metrics, result.spec
    fig.suptitle(
        f"{s.absorber} on class {s.road_class} at {s.speed_m_s} m/s: a_w = "
        f"{m['weighted_rms_accel']:.3f} m/s², harvested {m['mean_harvested_power_w']:.1f} W"
    )
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    write_atomic(Path(path), buffer.getvalue())
