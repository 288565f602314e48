"""Closed-loop rollouts of a controller on a batch of cars at the control rate (100 Hz): one
simulator, one vectorized controller call per control interval, no per-car Python loop. The
metrics cover a stationary window: the first ``warmup_s`` are run and then discarded
(:meth:`QuarterCarSimulator.restart_statistics`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np

from ..designs.load_map import LoadMap
from ..designs.presets import RsaPreset
from ..engine.layout import FAILURE_NONE, N_TRACE, SENSOR_NAMES, TRACE_NAMES, VS, VU, ZU
from ..metrics.energy import energy_metrics_from_sums
from ..metrics.ride import ride_metrics_from_sums
from ..models.damper import HydraulicDamper, LinearDamper
from ..models.quarter_car import QuarterCar
from ..models.road import RoadProfile
from ..simulation.simulator import QuarterCarSimulator, SimulationConfig
from .controllers import Controller, Measurements

_COLUMN = {name: j for j, name in enumerate(SENSOR_NAMES)}


def realizable_load(load_map: LoadMap, damping_n_s_per_m: np.ndarray, stroke_m: np.ndarray):
    """The load (ohm) that sets a wheel damping (N s/m) at each stroke, the damping first
    clipped to the band the load realizes there (0 to the short-circuit damping)."""
    top = load_map.short_circuit_damping_n_s_per_m(stroke_m)
    return load_map.load_resistance_ohm(np.clip(damping_n_s_per_m, 0.0, top), stroke_m)


def measurements(
    view: QuarterCarSimulator.KernelView, dt_s: float, full_state: bool
) -> Measurements:
    """What a controller sees now (the simulator's read view): the sensors, and the true
    velocities for full state."""
    sensors = view.sensors
    return Measurements(
        dt_s=dt_s,
        body_accel_m_s2=sensors[:, _COLUMN["body_accel_m_s2"]].copy(),
        wheel_accel_m_s2=sensors[:, _COLUMN["wheel_accel_m_s2"]].copy(),
        deflection_m=sensors[:, _COLUMN["deflection_m"]].copy(),
        deflection_rate_m_s=sensors[:, _COLUMN["deflection_rate_m_s"]].copy(),
        stroke_m=sensors[:, _COLUMN["stroke_m"]].copy(),
        rotor_speed_rad_s=sensors[:, _COLUMN["rotor_speed_rad_s"]].copy(),
        current_a=sensors[:, _COLUMN["current_a"]].copy(),
        speed_m_s=view.speed_m_s.copy(),
        body_velocity_m_s=view.state[:, VS].copy() if full_state else None,
        wheel_velocity_m_s=view.state[:, VU].copy() if full_state else None,
        tyre_deflection_m=view.state[:, ZU] - sensors[:, _COLUMN["road_m"]] if full_state else None,
    )


def _check_window(duration_s: float, warmup_s: float) -> None:
    if duration_s <= 0 or warmup_s < 0:
        raise ValueError(f"duration_s={duration_s} must be > 0 and warmup_s={warmup_s} >= 0")


Failures = Literal["raise", "record"]


def _window_metrics(sim: QuarterCarSimulator, failures: Failures) -> dict[str, np.ndarray]:
    """``simulate``'s per-car metrics over the window since the last restart. With
    ``failures="record"`` a car that failed (frozen before the window's end, see
    :meth:`QuarterCarSimulator.step_trusted`) has every metric NaN and its code in
    ``failure_code`` (0: ran to the end)."""
    sums = sim.sums()
    metrics = {**ride_metrics_from_sums(sums), **energy_metrics_from_sums(sums)}
    if failures == "record":
        status = sim.kernel_view().status
        failed = status != FAILURE_NONE
        metrics = {name: np.where(failed, np.nan, value) for name, value in metrics.items()}
        metrics["failure_code"] = status.copy()
    return metrics


def _simulator(preset: RsaPreset, vehicle: QuarterCar, config: SimulationConfig | None):
    return QuarterCarSimulator(preset.absorber, vehicle=vehicle, installation=preset.installation,
                               config=config, battery=preset.battery)  # fmt: skip


def _drive(
    sim: QuarterCarSimulator,
    load_map: LoadMap,
    controller: Controller,
    dt: float,
    warmup_steps: int,
    steps: int,
    freeze_failed: bool,
    on_step: Callable[[int, np.ndarray], np.ndarray | None] | None = None,
) -> None:
    """The closed loop: ``warmup_steps`` control intervals, a restart of the statistics, then
    ``steps`` more. ``on_step(k, load)`` may return a trace block for step k's samples."""
    view = sim.kernel_view()
    state = controller.start(view.state.shape[0])
    full_state = controller.reads == "full_state"
    for k in range(warmup_steps + steps):
        if k == warmup_steps:
            sim.restart_statistics()
        m = measurements(view, dt, full_state)
        command = np.asarray(controller.command(m, state), dtype=np.float64)
        if controller.commands == "damping":
            command = realizable_load(load_map, command, m.stroke_m)
        block = on_step(k, command) if on_step else None
        sim.step(command, block, freeze_failed)


def rollout(
    preset: RsaPreset,
    vehicle: QuarterCar,
    controller: Controller,
    roads: Sequence[RoadProfile],
    speeds_m_s: float | np.ndarray,
    duration_s: float,
    warmup_s: float = 5.0,
    config: SimulationConfig | None = None,
    failures: Failures = "raise",
) -> dict[str, np.ndarray]:
    """Per-car metrics (``simulate``'s names) of ``controller`` driving the RSA of ``preset``
    on ``vehicle`` over ``roads`` (one per car) for ``duration_s`` after ``warmup_s``. A car
    that fails raises, or with ``failures="record"`` is frozen and reported (NaN metrics,
    ``failure_code``) while the others go on."""
    _check_window(duration_s, warmup_s)
    sim = _simulator(preset, vehicle, config)
    sim.reset(list(roads), speeds_m_s)
    dt = (config or SimulationConfig()).control_interval_s
    _drive(sim, LoadMap.of(preset), controller, dt, round(warmup_s / dt),
           round(duration_s / dt), failures == "record")  # fmt: skip
    return _window_metrics(sim, failures)


def trace_rollout(
    preset: RsaPreset,
    vehicle: QuarterCar,
    controller: Controller,
    road: RoadProfile,
    speed_m_s: float,
    start_s: float,
    seconds: float,
    warmup_s: float = 5.0,
    config: SimulationConfig | None = None,
) -> dict[str, np.ndarray]:
    """The physics samples (channels :data:`TRACE_NAMES`, plus the held
    ``load_resistance_ohm``) of one car from ``start_s`` to ``start_s + seconds`` of the
    window that follows ``warmup_s``: the run :func:`rollout` makes on this road."""
    _check_window(seconds, warmup_s)
    if start_s < 0:
        raise ValueError(f"start_s={start_s} must be >= 0 (seconds into the window)")
    sim = _simulator(preset, vehicle, config)
    sim.reset([road], speed_m_s)
    config = config or SimulationConfig()
    dt = config.control_interval_s
    warmup_steps = round(warmup_s / dt)
    first, count = warmup_steps + round(start_s / dt), round(seconds / dt)
    n_sub = config.substeps
    samples = np.empty((count, n_sub, N_TRACE))
    loads = np.empty((count, n_sub))

    def on_step(k: int, load: np.ndarray) -> np.ndarray | None:
        if not first <= k < first + count:
            return None
        loads[k - first] = load[0]
        return samples[k - first][np.newaxis]

    _drive(sim, LoadMap.of(preset), controller, dt, warmup_steps,
           first + count - warmup_steps, False, on_step)  # fmt: skip
    channels = {name: samples[:, :, j].ravel() for j, name in enumerate(TRACE_NAMES)}
    channels["time_s"] = channels["time_s"] - warmup_s  # seconds into the window
    return {**channels, "load_resistance_ohm": loads.ravel()}


def passive_rollout(
    absorber: LinearDamper | HydraulicDamper,
    vehicle: QuarterCar,
    roads: Sequence[RoadProfile],
    speeds_m_s: float | np.ndarray,
    duration_s: float,
    warmup_s: float = 5.0,
    config: SimulationConfig | None = None,
    failures: Failures = "raise",
) -> dict[str, np.ndarray]:
    """Per-car metrics of a passive damper (its own force law, at the wheel) on the same
    roads and window as :func:`rollout`."""
    _check_window(duration_s, warmup_s)
    sim = QuarterCarSimulator(absorber, vehicle=vehicle, config=config)
    sim.reset(list(roads), speeds_m_s)
    command = absorber.coefficient_n_s_per_m if isinstance(absorber, LinearDamper) else None
    freeze = failures == "record"
    if warmup_s > 0:
        sim.run(warmup_s, command, freeze_failed=freeze)
    sim.restart_statistics()
    sim.run(duration_s, command, freeze_failed=freeze)
    return _window_metrics(sim, failures)
