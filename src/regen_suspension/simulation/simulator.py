"""Batched, fixed-step simulator of N quarter cars, each on its own road: the public class.

The physics is compiled once (numba) from the pure formulas of the models, in the engine
(:mod:`regen_suspension.engine`): one car's right-hand side, the driver that advances a batch
by whole physics steps (adaptive sub-steps where a car's local mode is stiff, an exact
exponential update of the armature current), the array layouts they share. This module
validates the cars, owns the per-car arrays (packed by the engine's declaration,
``engine.state.SIMULATOR``) and exposes the results; its configuration and the batch's checks
are :mod:`.setup`'s. Why numba: a single car must run a physics step in a few microseconds
(``docs/performance.md``), far below numpy's per-call overhead.

Why one module of about 750 lines: :class:`QuarterCarSimulator` is one object whose arrays
every method shares (validate, reset, step, read); about 100 lines are imports, 40 of them the
layout re-exported as this module's API.

Deterministic: no randomness inside; roads and initial states come from the caller's seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..engine import (
    CONTACT_OSCILLATION_STEP,
    DAMPING_STEP,
    MAX_SUBSTEPS,
    OSCILLATION_STEP,
    P_DAMPING,
    P_INERTANCE,
    RK_METHODS,
    IncompatibleStateError,
    advance_for,
    energies,
    port_batch,
    runs_off_road,
    stiffest_rate,
    substeps_for,
    work_arrays,
)
from ..engine.layout import (  # noqa: F401  (re-exported: the layout is part of this module's API)
    B_CURTAILED,
    B_SOC,
    B_STORED,
    CURRENT,
    E_HARVESTED,
    E_ROAD,
    E_ROAD_ABS,
    ENERGY_NAMES,
    FAILURE_NONE,
    FAILURE_NONFINITE,
    FAILURE_STROKE,
    N_BATTERY,
    N_SENSOR,
    N_STATE,
    N_STATS,
    N_TRACE,
    S_AS2,
    S_AW2,
    S_AW4,
    S_AWMAX,
    S_BUMP_HITS,
    S_DF2,
    S_FINE_STEPS,
    S_IN_BUMP,
    S_IN_REBOUND,
    S_LIFTOFF,
    S_REBOUND_HITS,
    S_S2,
    S_SMAX,
    S_SOLID_MAX,
    S_TIME,
    SENSOR_NAMES,
    TRACE_NAMES,
    VS,
    VU,
    ZN,
    ZS,
    ZU,
)
from ..engine.state import (
    C_INTERVAL,
    C_ROAD_LIMIT,
    C_SPACING,
    C_STEP,
    C_TIME,
    C_WK_D,
    N_CLOCK,
    N_KIND,
    N_SETUP,
    N_SUBSTEPS,
    SIMULATOR,
)
from ..metrics.iso2631 import wk_discrete
from ..models.absorber import RSA_KIND, RegenerativeAbsorber
from ..models.battery import Battery
from ..models.damper import LINEAR_KIND, HydraulicDamper
from ..models.quarter_car import Installation, QuarterCar, car_kernel_parameters
from ..models.road import RoadProfile, blend_in, road_elevations
from .setup import (
    Absorber,
    SimulationConfig,
    StrokeLimitError,
    _check_battery_matches,
    _check_road_memory,
    _check_spacing,
    _check_speeds,
    absorber_kernel_parameters,
)


@dataclass(frozen=True)
class RunSums:
    """Cumulative per-car quantities since reset (arrays [N]); metrics are computed from it."""

    duration_s: np.ndarray
    energies_j: dict[str, np.ndarray]
    road_energy_throughput_j: np.ndarray  # ∫ |P_road| dt
    mechanical_energy_change_j: np.ndarray
    sum_weighted_accel_sq: np.ndarray  # ∫ a_w^2 dt (m^2/s^3)
    sum_weighted_accel_4: np.ndarray  # ∫ a_w^4 dt
    max_weighted_accel: np.ndarray
    sum_body_accel_sq: np.ndarray
    sum_deflection_sq: np.ndarray
    max_deflection: np.ndarray
    sum_dynamic_tire_load_sq: np.ndarray
    liftoff_time_s: np.ndarray
    bump_stop_hits: np.ndarray
    rebound_stop_hits: np.ndarray
    max_solid_penetration_m: np.ndarray  # deepest penetration into a stop's solid contact
    substeps_added: np.ndarray  # sub-steps taken beyond one per physics step (stiff moments)
    static_tire_load_n: np.ndarray
    battery_soc: np.ndarray
    battery_energy_j: np.ndarray
    curtailed_energy_j: np.ndarray


#: the engine's road-limit check, called from Python (its compiled self is inlined into the
#: compiled interval): one check, written once
_runs_off_road = runs_off_road.py_func


class QuarterCarSimulator:
    """N quarter cars carrying one absorber design; vehicles (and commands) may differ.

    ``reset(roads, speeds)`` places each car at static equilibrium on its road; ``step(command)``
    advances one control interval. Commands: load resistance (ohm, 0 to inf) for the RSA,
    damping coefficient (N s/m) for the linear damper, none for the hydraulic damper.
    """

    def __init__(
        self,
        absorber: Absorber,
        vehicle: QuarterCar | Sequence[QuarterCar] | None = None,
        installation: Installation | None = None,
        config: SimulationConfig | None = None,
        battery: Battery | None = None,
    ) -> None:
        self.absorber = absorber
        self.installation = installation or Installation()
        self.config = config = config or SimulationConfig()
        self.battery = battery or Battery()
        _check_battery_matches(absorber, self.battery)
        vehicle = vehicle or QuarterCar()
        self.vehicles = (vehicle,) if isinstance(vehicle, QuarterCar) else tuple(vehicle)
        if not self.vehicles:
            raise ValueError("vehicle: give a QuarterCar or a non-empty sequence of them")
        self._car_vehicles: list[QuarterCar] = list(self.vehicles)  # each car's, once reset
        self.kind, self.absorber_params = absorber_kernel_parameters(absorber)
        for vehicle in self.vehicles:
            self._check_vehicle(vehicle)
        rk_a, rk_b, rk_c = RK_METHODS[config.integrator]
        self._rk = (np.array(rk_a, float), np.array(rk_b, float), np.array(rk_c, float))
        self.wk = wk_discrete(1.0 / config.physics_step_s)
        self._substeps = config.substeps
        self._interval = config.substeps * config.physics_step_s
        self.n_cars = 0
        self._zero_command = np.zeros(0)
        self._last_command = (None, None)

    # -- set-up ---------------------------------------------------------------------------------
    def _check_vehicle(self, vehicle: QuarterCar) -> None:
        """Refuse a corner this absorber and step cannot run: its stops outside the
        mechanism's stroke, or a mode too stiff for the sub-steps."""
        if not isinstance(vehicle, QuarterCar):
            raise TypeError(f"vehicle must be a QuarterCar, not {type(vehicle).__name__}")
        self._check_stroke_fits(vehicle)
        self._check_stiffness(vehicle, self.config.physics_step_s)

    def _check_stiffness(self, vehicle: QuarterCar, step: float) -> None:
        """Refuse a car whose stiffest mode would need more than MAX_SUBSTEPS sub-steps of
        the physics step (the kernel sub-steps adaptively below that), naming the cause."""
        stops = vehicle.end_stops
        veh = car_kernel_parameters(vehicle, self.installation)
        rigid = car_kernel_parameters(
            vehicle.model_copy(update={"top_mount": None}), self.installation
        )  # each cause on its own: the mount's mode would show in every one
        deepest = stops.solid_penetration_m * (1.0 + 1e-9) + 0.01
        inertance, damping = self._worst_port(vehicle, deepest)
        bottomed = -stops.bump_travel_m - deepest
        causes = {
            "end_stops (solid_stiffness_n_per_m, stiffness_n_per_m, "
            "cubic_stiffness_n_per_m3, damping_n_s_per_m)": stiffest_rate(
                rigid, bottomed, 0.0, 0.0, 0.0, 0.0, 0.0
            ),
            "tire_stiffness_n_per_m / tire_damping_n_s_per_m": stiffest_rate(
                rigid, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            ),
            "the absorber's damping": stiffest_rate(rigid, 0.0, 0.0, 0.0, inertance, damping, 0.0),
        }
        if vehicle.top_mount is not None:
            causes["top_mount (stiffness_n_per_m, damping_n_s_per_m, node_mass_kg)"] = (
                stiffest_rate(veh, 0.0, 0.0, 0.0, inertance, 0.0, 0.0)
            )
            causes["top_mount together with the end stops and the absorber"] = stiffest_rate(
                veh, bottomed, 0.0, 0.0, inertance, damping, 0.0
            )
        for cause, rates in causes.items():
            if substeps_for(rates, step) >= MAX_SUBSTEPS:
                omega, rate_c, contact = rates
                oscillation = CONTACT_OSCILLATION_STEP if contact else OSCILLATION_STEP
                per_second = max(omega / oscillation, rate_c / DAMPING_STEP)
                raise ValueError(
                    f"{cause}: the car's stiffest mode ({max(omega, rate_c):.4g} 1/s) "
                    f"needs {MAX_SUBSTEPS} or more sub-steps of physics_step_s={step}; use "
                    f"physics_step_s <= {0.99 * MAX_SUBSTEPS / per_second:.3g} s or a "
                    "softer setting"
                )

    def _worst_port(self, vehicle: QuarterCar, beyond_stop_m: float) -> tuple[float, float]:
        """(inertance kg, damping N s/m) at the wheel where the absorber makes the car's
        damping rate largest over the travel the stops allow (short circuit for the RSA)."""
        mr = self.installation.motion_ratio
        if isinstance(self.absorber, HydraulicDamper):
            return 0.0, mr * mr * self.absorber.max_slope_n_s_per_m
        if not isinstance(self.absorber, RegenerativeAbsorber):
            return 0.0, 0.0  # the linear damper's command is checked when it is given
        stops, mech = vehicle.end_stops, self.absorber.mechanism
        x0 = self.installation.static_stroke_m
        lo = max(x0 - mr * (stops.bump_travel_m + beyond_stop_m), mech.stroke_min_m * 0.999)
        hi = min(x0 + mr * (stops.rebound_travel_m + beyond_stop_m), mech.stroke_max_m * 0.999)
        x = np.linspace(lo, hi, 201)
        zeros = np.zeros_like(x)
        terms = port_batch(self.kind, self.absorber_params, zeros, x, zeros, zeros)
        inertance, damping = mr * mr * terms[:, P_INERTANCE], mr * mr * terms[:, P_DAMPING]
        veh = car_kernel_parameters(vehicle, self.installation)
        rates = [stiffest_rate(veh, 0.0, 0.0, 0.0, b, c, 0.0)[1]
                 for b, c in zip(inertance, damping, strict=True)]  # fmt: skip
        worst = int(np.argmax(rates))
        return float(inertance[worst]), float(damping[worst])

    def _check_stroke_fits(self, vehicle: QuarterCar) -> None:
        if self.kind != RSA_KIND:
            return
        mech = self.absorber.mechanism
        stops = vehicle.end_stops
        mr, x0 = self.installation.motion_ratio, self.installation.static_stroke_m
        lo, hi = x0 - mr * stops.bump_travel_m, x0 + mr * stops.rebound_travel_m
        if not (mech.stroke_min_m < lo and hi < mech.stroke_max_m):
            raise ValueError(
                f"the end stops map to absorber strokes [{lo:.4g}, {hi:.4g}] m, outside "
                f"the mechanism's stroke ({mech.stroke_min_m:.4g}, {mech.stroke_max_m:.4g})"
                " m: reduce the motion ratio or the travel"
            )

    def reset(
        self,
        roads: RoadProfile | Sequence[RoadProfile],
        speed_m_s: float | ArrayLike,
        start_m: float | ArrayLike = 0.0,
    ) -> None:
        """Place each car at rest vertically, in static equilibrium at its road's elevation,
        on the simulator's vehicles (:meth:`reset_cars` may give a car another)."""
        roads = [roads] if isinstance(roads, RoadProfile) else list(roads)
        speeds = np.atleast_1d(np.asarray(speed_m_s, dtype=np.float64))
        n = max(len(roads), speeds.size, len(self.vehicles))
        for name, count in (
            ("roads", len(roads)),
            ("speed_m_s", speeds.size),
            ("vehicle", len(self.vehicles)),
        ):
            if count not in (1, n):
                raise ValueError(f"{name}: {count} values for {n} cars (give 1 or {n})")
        _check_speeds(speeds)
        self.spacing = roads[0].spacing_m
        _check_spacing(roads, self.spacing)
        points = max(r.elevation_m.size for r in roads)
        _check_road_memory(n, points)
        self.road = np.empty((n, points))
        self.road_length = np.empty(n)
        for i in range(n):
            self._write_road(i, roads[i if len(roads) > 1 else 0])
        self.speed = np.broadcast_to(speeds, (n,)).copy()
        self.distance0 = np.broadcast_to(np.asarray(start_m, dtype=np.float64), (n,)).copy()
        if np.any(self.distance0 < 0) or np.any(self.distance0 > self.road_length):
            raise ValueError("start_m must lie on the road")
        for i in range(n):
            self._blend_in(i)
        vehicles = self.vehicles if len(self.vehicles) == n else self.vehicles * n
        self._car_vehicles = list(vehicles)
        self.veh = np.stack([car_kernel_parameters(v, self.installation) for v in vehicles])
        self.n_cars = n
        self._zero_command = np.zeros(n)
        self._last_command = (None, None)
        self.car_time = np.zeros(n)  # time since each car's (re)start (s)
        self.y = np.zeros((n, N_STATE))
        z0 = road_elevations(self.road, self.spacing, self.distance0)
        self.y[:, ZS] = z0
        self.y[:, ZU] = z0
        self.y[:, ZN] = z0  # a top mount's node with the body: the preloaded mount at rest
        self.wk_state = np.zeros((n, self.wk.order))
        self.stats = np.zeros((n, N_STATS))
        self.status = np.zeros(n, dtype=np.int64)
        #: sensor values at the end of the last interval (channels SENSOR_NAMES)
        self.sensors = np.zeros((n, N_SENSOR))
        self.initial_energy = self._mechanical_energy()
        self.battery_state = np.zeros((n, N_BATTERY))
        self.battery_state[:, B_SOC] = self.battery.initial_state_of_charge
        self._battery_params = np.array(
            [self.battery.converter_efficiency, self.battery.capacity_j]
        )
        self._static_load = np.array([v.static_tire_load_n for v in vehicles])
        self._no_trace = np.zeros((1, 1, N_TRACE))
        self._pack_kernel_state()
        # the first time any car would run off its road
        self._clock[C_ROAD_LIMIT] = np.min((self.road_length - self.distance0) / self.speed)
        self._kernel(self._zero_command, 0, None)  # zero steps: fills the sensors at rest

    def reset_cars(
        self,
        cars: ArrayLike,
        roads: Sequence[RoadProfile],
        speed_m_s: float | ArrayLike,
        start_m: float | ArrayLike = 0.0,
        vehicles: Sequence[QuarterCar] | None = None,
    ) -> None:
        """Restart some cars of the batch (new road, speed, static equilibrium, zeroed sums)
        while the others go on; the batch clock keeps running. ``vehicles`` (one per car)
        gives them other corners (a drawn payload, a tyre), checked as the constructor's."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before reset_cars()")
        cars = np.atleast_1d(np.asarray(cars, dtype=np.int64))
        roads = list(roads)
        if len(roads) != cars.size:
            raise ValueError(f"roads: {len(roads)} profiles for {cars.size} cars")
        if vehicles is not None:
            vehicles = list(vehicles)
            if len(vehicles) != cars.size:
                raise ValueError(f"vehicles: {len(vehicles)} corners for {cars.size} cars")
            for vehicle in vehicles:
                self._check_vehicle(vehicle)
        speeds = np.broadcast_to(np.asarray(speed_m_s, dtype=np.float64), cars.shape)
        _check_speeds(speeds)
        _check_spacing(roads, self.spacing)
        points = max(r.elevation_m.size for r in roads)
        if points > self.road.shape[1]:
            _check_road_memory(self.n_cars, points)
            grown = np.empty((self.n_cars, points))
            grown[:, : self.road.shape[1]] = self.road
            grown[:, self.road.shape[1] :] = self.road[:, -1:]
            self.road = grown
        starts = np.broadcast_to(np.asarray(start_m, dtype=np.float64), cars.shape)
        for i, road, start in zip(cars, roads, starts, strict=True):
            if not 0 <= start <= road.length_m:
                raise ValueError(f"start_m={start} must lie on the road of car {i}")
            self._write_road(i, road)
        if vehicles is not None:
            for i, vehicle in zip(cars, vehicles, strict=True):
                self._car_vehicles[i] = vehicle
                self.veh[i] = car_kernel_parameters(vehicle, self.installation)
                self._static_load[i] = vehicle.static_tire_load_n
        self.speed[cars] = speeds
        self.distance0[cars] = starts
        for i in cars:
            self._blend_in(i)
        self.car_time[cars] = 0.0
        z0 = road_elevations(self.road[cars], self.spacing, starts.copy())
        self.y[cars] = 0.0
        self.y[cars, ZS] = z0
        self.y[cars, ZU] = z0
        self.y[cars, ZN] = z0
        self.wk_state[cars] = 0.0
        self.stats[cars] = 0.0
        self.status[cars] = 0
        self.battery_state[cars] = 0.0
        self.battery_state[cars, B_SOC] = self.battery.initial_state_of_charge
        self.initial_energy[cars] = self._mechanical_energy()[cars]
        self._clock[C_ROAD_LIMIT] = self.time + float(
            np.min((self.road_length - self.distance0) / self.speed - self.car_time)
        )
        self._kernel(self._held_command, 0, None)  # refresh the sensors

    def restart_statistics(self) -> None:
        """Start the running sums anew from the present state (a stationary window after a
        warm-up): the ride statistics, the energy flows, the stored energy's reference and the
        battery's stored and curtailed energy; the state, the W_k filter, the battery's charge
        and whether a stop is engaged (so a hit in progress is not counted again) carry on."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before restart_statistics()")
        engaged = self.stats[:, [S_IN_BUMP, S_IN_REBOUND]].copy()
        self.stats[:] = 0.0
        self.stats[:, [S_IN_BUMP, S_IN_REBOUND]] = engaged
        self.y[:, E_ROAD : E_ROAD + len(ENERGY_NAMES)] = 0.0
        self.y[:, E_ROAD_ABS] = 0.0
        self.battery_state[:, [B_STORED, B_CURTAILED]] = 0.0
        self.initial_energy = self._mechanical_energy()

    @property
    def static_tire_load_n(self) -> np.ndarray:
        """(m_s + m_u) g of each car (N)."""
        return self._static_load

    def _write_road(self, car: int, road: RoadProfile) -> None:
        """Car ``car``'s row of the road array, padded with its last elevation."""
        self.road[car, : road.elevation_m.size] = road.elevation_m
        self.road[car, road.elevation_m.size :] = road.elevation_m[-1]
        self.road_length[car] = road.length_m

    def _blend_in(self, car: int) -> None:
        """Car ``car``'s road, from its start, blended in from level over the lead-in."""
        length = self.speed[car] * self.config.lead_in_s
        if length > 0.0:
            blend_in(self.road[car], self.spacing, self.distance0[car], length)

    def _mechanical_energy(self) -> np.ndarray:
        distance = self.distance0 + self.speed * self.car_time
        return energies(
            self.y, self.veh, self.kind, self.absorber_params, self.road, self.spacing, distance
        )

    # -- stepping -------------------------------------------------------------------------------
    def _command(self, command: float | ArrayLike | None) -> np.ndarray:
        if self.kind not in (LINEAR_KIND, RSA_KIND):
            if command is not None:
                raise ValueError("the hydraulic damper is passive: it takes no command")
            return self._zero_command
        if command is None:
            raise ValueError(
                "a command is needed: load_resistance_ohm for the RSA, damping (N s/m) for the "
                "linear damper"
            )
        if command is self._last_command[0]:  # run() holds one command object: checked once
            return self._last_command[1]
        values = np.asarray(command, dtype=np.float64)
        if values.shape != (self.n_cars,):
            values = np.ascontiguousarray(np.broadcast_to(values, (self.n_cars,)))
        linear = self.kind == LINEAR_KIND
        if not (values >= 0.0).all() or (linear and not np.isfinite(values).all()):
            name = "damping (N s/m)" if linear else "load resistance (ohm)"
            limits = "finite and >= 0" if linear else ">= 0 (inf: open circuit)"
            raise ValueError(f"command {name} must be {limits}; got {values.tolist()}")
        if linear and (values > self._max_linear_damping).any():
            raise ValueError(
                f"command damping (N s/m) up to {values.max():.6g} would need more than "
                f"{MAX_SUBSTEPS} sub-steps of physics_step_s={self.config.physics_step_s} "
                f"(stiffest mode); the largest this car allows is "
                f"{self._max_linear_damping:.6g} N s/m: use a smaller physics_step_s"
            )
        if isinstance(command, float):  # immutable: safe to reuse its validated array
            self._last_command = (command, values)
        return values

    @property
    def _max_linear_damping(self) -> float:
        """The linear damping (N s/m) at which the damping rate c/μ reaches the sub-step cap."""
        mr = self.installation.motion_ratio
        reduced = min(v.sprung_mass_kg * v.unsprung_mass_kg /
                      (v.sprung_mass_kg + v.unsprung_mass_kg)
                      for v in self._car_vehicles)  # fmt: skip
        return 0.99 * MAX_SUBSTEPS * DAMPING_STEP / self.config.physics_step_s * reduced / (mr * mr)

    def step(
        self,
        command: float | ArrayLike | None = None,
        trace: np.ndarray | None = None,
        freeze_failed: bool = False,
    ):
        """Advance all cars by one control interval holding ``command``; ``trace`` (cars,
        substeps, channels) receives every physics sample if given. A car that fails raises
        (:class:`StrokeLimitError` or ``FloatingPointError``) after the others have stepped,
        or with ``freeze_failed`` stays frozen with its ``status`` set, as in
        :meth:`step_trusted`."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before step()")
        if self.step_trusted(self._command(command), trace) and not freeze_failed:
            self._raise_status()

    def step_trusted(self, cmd: np.ndarray, trace: np.ndarray | None = None) -> int:
        """:meth:`step` for a command array already known valid (contiguous float64, one per
        car, in the absorber's range): the environments' fast path. It does not raise for a
        car that fails (its stroke leaves the mechanism or its state turns non-finite): that
        car is frozen in its last valid state with ``status[car]`` set (``FAILURE_*``, see
        :meth:`failure_reason`) until :meth:`reset_cars` restarts it, while the others go on.
        Returns the worst status of the batch (0: every car runs)."""
        clock = self._clock  # (the compiled interval for one car: engine.interval_one_car)
        if _runs_off_road(clock):
            self.raise_off_road()
        t_end = clock[C_TIME] + clock[C_INTERVAL]
        code = self._kernel(cmd, self._substeps, trace)
        if cmd is not self._held_command:
            self._held_command[:] = cmd
        clock[C_TIME] = t_end
        return code

    def raise_off_road(self) -> None:
        """The error of a step that would take a car off its road (nothing was advanced)."""
        left = (self.road_length - self.distance0) / self.speed - self.car_time
        i = int(np.argmin(left))
        raise ValueError(
            f"car {i} runs off its road {left[i]:.6g} s from now: its profile is "
            f"{self.road_length[i]:.6g} m long from the start at {self.distance0[i]:.6g} m"
        )

    def _kernel(self, command: np.ndarray, n_sub: int, trace: np.ndarray | None) -> int:
        """Advance by ``n_sub`` physics steps (the cars' clocks too); the worst status code."""
        f, ints = self._pack.float_buffer, self._pack.int_buffer
        if trace is None:
            return self._advance(f, ints, self.road, command, n_sub, self._no_trace, False)
        return self._advance(f, ints, self.road, command, n_sub, trace, True)

    def _pack_kernel_state(self) -> None:
        """Move the kernel's arrays into one pack (:data:`regen_suspension.engine.state.
        SIMULATOR`), the attributes made its views: the kernel takes them all in two
        arguments. Once per :meth:`reset` (:meth:`reset_cars` updates them in place; the road
        is apart, as it may grow)."""
        rk_a, rk_b, rk_c = self._rk
        wk = self.wk
        work, iwork = work_arrays(self.n_cars)
        clock = np.zeros(N_CLOCK)
        clock[C_SPACING], clock[C_STEP] = self.spacing, self.config.physics_step_s
        clock[C_INTERVAL], clock[C_WK_D] = self._interval, wk.d
        setup = np.zeros(N_SETUP, dtype=np.int64)
        setup[N_KIND], setup[N_SUBSTEPS] = self.kind, self._substeps
        arrays = dict(
            y=self.y, veh=self.veh, absorber_params=self.absorber_params,
            distance0=self.distance0, speed=self.speed, car_time=self.car_time, rk_a=rk_a,
            rk_b=rk_b, rk_c=rk_c, wk_blocks=wk.blocks, wk_b=wk.b, wk_c=wk.c,
            wk_state=self.wk_state, stats=self.stats, battery_state=self.battery_state,
            battery_params=self._battery_params, sensors=self.sensors, work=work,
            held_command=self._zero_command, static_load=self._static_load, clock=clock,
            no_trace=self._no_trace, status=self.status, iwork=iwork, setup=setup,
        )  # fmt: skip
        self._pack = SIMULATOR.pack(arrays)
        self._advance = advance_for(self.veh)
        self._take_views()

    def _take_views(self) -> None:
        """The attributes that are the pack's views (:attr:`.PackLayout.attributes`)."""
        for attribute, name in SIMULATOR.attributes.items():
            setattr(self, attribute, self._pack.views[name])

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        if "_pack" in state:  # the views travel in the pack (packing.Pack)
            for attribute in SIMULATOR.attributes:
                del state[attribute]
        return state

    def __setstate__(self, state: dict) -> None:
        if state.get("n_cars") and "_pack" not in state:
            raise IncompatibleStateError(
                "a QuarterCarSimulator pickled by an earlier regen-suspension (before its "
                "kernel arrays were packed): restore it with that version, or start anew"
            )
        self.__dict__.update(state)
        if "_pack" in state:
            self._take_views()

    @property
    def time(self) -> float:
        """The batch's clock (s) since :meth:`reset`."""
        return float(self._clock[C_TIME]) if self.n_cars else 0.0

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The pack's float and int buffers (slots of :data:`regen_suspension.engine.state.
        SIMULATOR`) for compiled callers, valid until the next :meth:`reset`; with
        :attr:`road` (valid until the next reset or :meth:`reset_cars`) they are the
        arguments of :func:`regen_suspension.engine.interval_one_car`."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before packed()")
        return self._pack.float_buffer, self._pack.int_buffer

    def failure_reason(self, car: int) -> str | None:
        """Why car ``car`` stopped (None if it runs), with its own clock: the time since its
        (re)start at which it was frozen in its last valid state."""
        code = int(self.status[car])
        if code == FAILURE_NONE:
            return None
        t = f"t = {self.car_time[car]:.6g} s after its start"
        if code == FAILURE_STROKE:
            return (
                f"car {car}: the absorber stroke reached its mechanism's end at {t}; the end "
                "stops are too soft for this road"
            )
        return f"car {car}: the state became non-finite at {t}"

    def _raise_status(self) -> None:
        i = int(np.flatnonzero(self.status)[0])
        error = StrokeLimitError if self.status[i] == FAILURE_STROKE else FloatingPointError
        raise error(self.failure_reason(i))

    def sums(self) -> RunSums:
        st = self.stats
        return RunSums(
            duration_s=st[:, S_TIME].copy(),
            energies_j={n: self.y[:, E_ROAD + k].copy() for k, n in enumerate(ENERGY_NAMES)},
            road_energy_throughput_j=self.y[:, E_ROAD_ABS].copy(),
            mechanical_energy_change_j=self._mechanical_energy() - self.initial_energy,
            sum_weighted_accel_sq=st[:, S_AW2].copy(),
            sum_weighted_accel_4=st[:, S_AW4].copy(),
            max_weighted_accel=st[:, S_AWMAX].copy(),
            sum_body_accel_sq=st[:, S_AS2].copy(),
            sum_deflection_sq=st[:, S_S2].copy(),
            max_deflection=st[:, S_SMAX].copy(),
            sum_dynamic_tire_load_sq=st[:, S_DF2].copy(),
            liftoff_time_s=st[:, S_LIFTOFF].copy(),
            bump_stop_hits=st[:, S_BUMP_HITS].copy(),
            rebound_stop_hits=st[:, S_REBOUND_HITS].copy(),
            max_solid_penetration_m=np.maximum(st[:, S_SOLID_MAX], 0.0),
            substeps_added=st[:, S_FINE_STEPS].copy(),
            static_tire_load_n=self._static_load.copy(),
            battery_soc=self.battery_state[:, B_SOC].copy(),
            battery_energy_j=self.battery_state[:, B_STORED].copy(),
            curtailed_energy_j=self.battery_state[:, B_CURTAILED].copy(),
        )

    def run(
        self,
        duration_s: float,
        command: float | ArrayLike | None = None,
        record: bool = False,
        freeze_failed: bool = False,
    ) -> tuple[RunSums, dict[str, np.ndarray] | None]:
        """Step a whole number of control intervals covering ``duration_s`` at a fixed
        command; optionally record every physics sample (channels :data:`TRACE_NAMES`);
        ``freeze_failed`` as in :meth:`step`."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s must be finite and > 0; got {duration_s}")
        steps = math.ceil(duration_s / self.config.control_interval_s - 1e-9)
        n_sub = self.config.substeps
        traces = np.empty((self.n_cars, steps * n_sub, N_TRACE)) if record else None
        block = np.empty((self.n_cars, n_sub, N_TRACE)) if record else None
        for k in range(steps):
            self.step(command, block, freeze_failed)
            if record:
                traces[:, k * n_sub : (k + 1) * n_sub] = block
        channels = None
        if record:
            channels = {name: traces[:, :, j] for j, name in enumerate(TRACE_NAMES)}
        return self.sums(), channels

    # -- read API for the environments --------------------------------------------------------
    # What the environments read of the simulator, besides its methods (reset, reset_cars,
    # step_trusted, sums, failure_reason): one view of the live arrays for compiled
    # bookkeeping, and named per-car readings for Python. Its other attributes are internal.
    @dataclass(frozen=True)
    class KernelView:
        """The simulator's live per-car arrays (N cars on axis 0), for compiled readers such
        as the environments' per-step bookkeeping. The kernel updates them in place at every
        step; :meth:`QuarterCarSimulator.reset` and :meth:`~QuarterCarSimulator.reset_cars`
        may replace them (a longer road grows the road array), so take a new view after each.
        Read only: writing to them changes the simulation.

        The column layouts are the contract of :mod:`regen_suspension.engine.layout`:
        ``state`` by ``ZS, ZU, VS, VU, CURRENT`` and the energies ``E_*`` (``ENERGY_NAMES``,
        then ``E_ROAD_ABS``), ``stats`` by ``S_*``, ``sensors`` by ``SENSOR_NAMES``,
        ``status`` the ``FAILURE_*`` codes."""

        state: np.ndarray  # (N, N_STATE): m, m/s, A, J
        stats: np.ndarray  # (N, N_STATS): running sums since each car's (re)start
        sensors: np.ndarray  # (N, N_SENSOR): at the end of the last control interval
        status: np.ndarray  # (N,) int64: FAILURE_NONE while the car runs
        speed_m_s: np.ndarray  # (N,)
        road_m: np.ndarray  # (N, samples): elevation j at j * road_spacing_m (padded rows)
        road_spacing_m: float
        start_m: np.ndarray  # (N,) where each car started on its road
        car_time_s: np.ndarray  # (N,) time since each car's (re)start; position =
        #                         start_m + speed_m_s * car_time_s
        static_tire_load_n: np.ndarray  # (N,) (m_s + m_u) g

    def kernel_view(self) -> QuarterCarSimulator.KernelView:
        """The live arrays for compiled readers (:class:`KernelView`), valid until the next
        :meth:`reset` or :meth:`reset_cars`."""
        if self.n_cars == 0:
            raise RuntimeError("call reset() before kernel_view()")
        return QuarterCarSimulator.KernelView(
            state=self.y, stats=self.stats, sensors=self.sensors, status=self.status,
            speed_m_s=self.speed, road_m=self.road, road_spacing_m=self.spacing,
            start_m=self.distance0, car_time_s=self.car_time,
            static_tire_load_n=self._static_load,
        )  # fmt: skip

    def _car_index(self, car: int) -> int:
        if self.n_cars == 0:
            raise RuntimeError("call reset() before reading a car")
        if not (isinstance(car, int | np.integer) and 0 <= car < self.n_cars):
            raise IndexError(f"car {car!r}: the batch has cars 0..{self.n_cars - 1}")
        return int(car)

    def car_time_s(self, car: int) -> float:
        """Time since car ``car``'s (re)start (s); a failed car's clock stopped with it."""
        i = self._car_index(car)
        return float(self.car_time[i])

    def car_speed_m_s(self, car: int) -> float:
        """Car ``car``'s speed along its road (m/s)."""
        i = self._car_index(car)
        return float(self.speed[i])

    def car_position_m(self, car: int) -> float:
        """Where car ``car``'s tyre is on its road (m from the road's start)."""
        i = self._car_index(car)
        return float(self.distance0[i] + self.speed[i] * self.car_time[i])

    def road_ahead_m(self, car: int, offsets_m: ArrayLike) -> np.ndarray:
        """Road elevation (m) at ``offsets_m`` ahead of car ``car``'s tyre (negative: behind),
        interpolated as the kernel does; distances beyond the road's ends take its ends."""
        i = self._car_index(car)
        offsets = np.atleast_1d(np.asarray(offsets_m, dtype=np.float64))
        if not np.all(np.isfinite(offsets)):
            raise ValueError("offsets_m must be finite")
        here = self.distance0[i] + self.speed[i] * self.car_time[i]
        distances = np.clip(here + offsets, 0.0, self.road_length[i])
        return RoadProfile(self.spacing, self.road[i]).elevation_at(distances)

    def sensor(self, car: int, name: str) -> float:
        """Sensor ``name`` (one of :data:`SENSOR_NAMES`, unit in the name) of car ``car`` at
        the end of the last control interval."""
        i = self._car_index(car)
        if name not in SENSOR_NAMES:
            raise ValueError(f"unknown sensor {name!r}; valid: {', '.join(SENSOR_NAMES)}")
        return float(self.sensors[i, SENSOR_NAMES.index(name)])

    def sensor_readings(self, car: int) -> dict[str, float]:
        """Every sensor of car ``car`` by name (:data:`SENSOR_NAMES`)."""
        row = self.sensors[self._car_index(car)]
        return {name: float(row[k]) for k, name in enumerate(SENSOR_NAMES)}

    def car_state(self, car: int) -> dict[str, float]:
        """Car ``car``'s mechanical and electrical state: body and wheel heights (m, from the
        static equilibrium on a level road at zero elevation), their velocities (m/s) and the
        armature current (A)."""
        y = self.y[self._car_index(car)]
        return {
            "body_m": float(y[ZS]),
            "wheel_m": float(y[ZU]),
            "body_velocity_m_s": float(y[VS]),
            "wheel_velocity_m_s": float(y[VU]),
            "current_a": float(y[CURRENT]),
        }
