"""Generator and regeneration unit: the paper's test-bench law and a resistive-load machine.

Two models share one output type, :class:`GeneratorOutput`, and one call,
``evaluate(speed_rad_s, load_resistance_ohm)``, with the speed signed (rotation either way) and
the torque returned signed with it (the torque the generator resists with; ``T ω >= 0``).

* :class:`TestBenchGenerator`: Syuhri et al. 2018 Sect. 2.4, Eqs. 10-18. Current is the linear
  fit of Eq. 10 (zero below its zero crossing, 27.31 rad/s), voltage the tangent lines of Eq. 13
  assembled as in Eq. 17, torque ``T_e = V I / ω`` (Eq. 18 with ``k_e = V/ω``). The DC booster
  holds the battery side near 13 V, so the torque is nearly Coulomb-like, not viscous. It takes
  no load command: the booster and battery are the load.
* :class:`ResistiveGenerator`: a permanent-magnet DC machine into a converter that presents a
  controllable resistance ``R_L`` (what load modulation needs). EMF ``e = k ω``, torque
  ``T = k i``, armature resistance ``R_a``, optional inductance, a rectifier/converter threshold
  ``V_d`` below which no current flows, optional current and power ratings.

Derivations and the calibration of the resistive model to the test bench: ``docs/physics.md`` §3.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, model_validator

from ..common.config import FrozenModel
from ..numerics.arrays import FloatArray, as_float_array
from ..numerics.formula import formula, where
from .converter import Converter


@dataclass(frozen=True)
class GeneratorOutput:
    """Generator state for a batch (arrays, SI). The powers close the ledger
    ``T ω = harvested + copper + threshold + magnetic + converter + brake`` (magnetic only
    with inductance, the last two only with a :class:`~.converter.Converter`); all are >= 0
    but the harvest behind a converter, which its standby power can make negative."""

    current_a: FloatArray
    """Armature current (A), signed with the speed."""
    torque_nm: FloatArray
    """Electromagnetic torque resisting the rotation (N m), signed with the speed."""
    terminal_voltage_v: FloatArray
    """Voltage across the load / converter input (V), >= 0 (after the rectifier)."""
    harvested_power_w: FloatArray
    """Power harvested (W): into the load, or with a converter into the battery."""
    copper_loss_w: FloatArray
    """Armature resistance loss i^2 R_a (W)."""
    threshold_loss_w: FloatArray
    """Rectifier / converter threshold loss V_d |i| (W)."""
    magnetic_power_w: FloatArray
    """Rate of change of the stored magnetic energy L i di/dt (W); zero without inductance."""
    current_rate_a_s: FloatArray
    """di/dt (A/s) for a machine with inductance; zero otherwise."""
    converter_loss_w: FloatArray
    """Converter loss: standby, conduction and switching (W); zero without a converter."""
    brake_loss_w: FloatArray
    """Power above the battery's charge limit, dumped in the brake resistor (W)."""


def _zeros_like(array: FloatArray) -> FloatArray:
    return np.zeros_like(array, dtype=np.float64)


# ----------------------------------------------------------------------------------------
# The paper's test-bench law
# ----------------------------------------------------------------------------------------
class VoltageLine(FrozenModel):
    """One tangent line ``V = slope ω + offset`` of the paper's voltage law (Eq. 13 / 17)."""

    slope_v_s_per_rad: float
    offset_v: float


_PAPER_VOLTAGE_LINES = (
    VoltageLine(slope_v_s_per_rad=0.3407, offset_v=-12.887),  # tangent at 40 rad/s (Eq. 13)
    VoltageLine(slope_v_s_per_rad=1.3581, offset_v=-55.453),  # tangent at 43 rad/s
    VoltageLine(slope_v_s_per_rad=5.4146, offset_v=-237.327),  # tangent at 46 rad/s
    VoltageLine(slope_v_s_per_rad=0.000775, offset_v=12.93),  # linear region (Eq. 11)
)


class TestBenchGenerator(FrozenModel):
    """The prototype's measured generator + DC booster + 12 V battery (paper Eqs. 10-18).

    Voltage is zero up to the first line's zero crossing, then follows each line in turn; the
    breakpoints are the intersections of consecutive lines (37.83, 41.84, 44.84, 46.23 rad/s
    for the paper's lines), as the printed Eq. 17 breakpoints are. ``rated_power_w`` (the
    paper quotes 20 W) caps the harvested power by scaling the current; None: no cap.
    """

    __test__ = False  # not a pytest test class despite its name

    kind: Literal["test_bench"] = "test_bench"
    current_slope_a_s_per_rad: float = Field(0.001008, gt=0, description="k_I (A s/rad), Eq. 10")
    current_offset_a: float = Field(-0.02753, le=0, description="I_0 (A), Eq. 10")
    voltage_lines: tuple[VoltageLine, ...] = Field(_PAPER_VOLTAGE_LINES, min_length=1)
    rated_power_w: float | None = Field(None, gt=0, description="harvested power cap (W)")

    @model_validator(mode="after")
    def _check_lines(self) -> TestBenchGenerator:
        first = self.voltage_lines[0]
        if first.slope_v_s_per_rad <= 0:
            raise ValueError("voltage_lines[0].slope_v_s_per_rad must be > 0")
        for i, (a, b) in enumerate(pairwise(self.voltage_lines)):
            if a.slope_v_s_per_rad == b.slope_v_s_per_rad:
                raise ValueError(f"voltage_lines[{i}] and [{i + 1}] are parallel: no breakpoint")
        breaks = self.voltage_breakpoints_rad_s
        if breaks[0] < 0 or any(b <= a for a, b in pairwise(breaks)):
            raise ValueError(
                f"voltage_lines must intersect at increasing, non-negative speeds; "
                f"intersections are {breaks} rad/s"
            )
        return self

    @property
    def current_dead_zone_rad_s(self) -> float:
        """Speed below which the fitted current is zero: -I_0 / k_I (rad/s)."""
        return -self.current_offset_a / self.current_slope_a_s_per_rad

    @property
    def voltage_breakpoints_rad_s(self) -> tuple[float, ...]:
        """Speeds (rad/s) where the voltage law changes line: zero crossing, then
        intersections of consecutive lines."""
        lines = self.voltage_lines
        breaks = [-lines[0].offset_v / lines[0].slope_v_s_per_rad]
        for a, b in pairwise(lines):
            breaks.append((b.offset_v - a.offset_v) / (a.slope_v_s_per_rad - b.slope_v_s_per_rad))
        return tuple(breaks)

    def current(self, speed_rad_s: ArrayLike) -> FloatArray:
        """Fitted current magnitude I(|ω|) in A (Eqs. 10, 15)."""
        w = np.abs(as_float_array(speed_rad_s, "speed_rad_s"))
        return np.maximum(self.current_slope_a_s_per_rad * w + self.current_offset_a, 0.0)

    def voltage(self, speed_rad_s: ArrayLike) -> FloatArray:
        """Voltage V(|ω|) in V (Eqs. 13, 17)."""
        w = np.abs(as_float_array(speed_rad_s, "speed_rad_s"))
        breaks = self.voltage_breakpoints_rad_s
        conditions = [w >= b for b in breaks]
        lines = [line.slope_v_s_per_rad * w + line.offset_v for line in self.voltage_lines]
        # np.select takes the first true condition, so test from the top line down.
        return np.select(conditions[::-1], lines[::-1], default=0.0)

    def evaluate(
        self, speed_rad_s: ArrayLike, load_resistance_ohm: ArrayLike | None = None
    ) -> GeneratorOutput:
        """Generator output at signed rotor speed ω (rad/s). The test bench takes no load."""
        if load_resistance_ohm is not None:
            raise ValueError(
                "TestBenchGenerator takes no load_resistance_ohm: its load is the booster and "
                "battery of the test bench; use ResistiveGenerator for load modulation"
            )
        w = as_float_array(speed_rad_s, "speed_rad_s")
        speed = np.abs(w)
        current = self.current(speed)
        voltage = self.voltage(speed)
        power = voltage * current
        if self.rated_power_w is not None:
            scale = np.minimum(1.0, self.rated_power_w / np.maximum(power, 1e-300))
            current = current * scale
            power = voltage * current
        torque = np.divide(power, speed, out=_zeros_like(speed), where=speed > 0)
        sign = np.sign(w)
        zeros = _zeros_like(speed)
        return GeneratorOutput(
            current_a=sign * current,
            torque_nm=sign * torque,
            terminal_voltage_v=voltage,
            harvested_power_w=power,
            copper_loss_w=zeros,
            threshold_loss_w=zeros,
            magnetic_power_w=zeros,
            current_rate_a_s=zeros,
            converter_loss_w=zeros,
            brake_loss_w=zeros,
        )


# ----------------------------------------------------------------------------------------
# Resistive-load machine
# ----------------------------------------------------------------------------------------
# Pure formulas on floats or arrays, shared with the simulator kernel. "No rating" is inf.
@formula
def rated_current_magnitude(drive_v, current, r_a, rated_current, rated_power):
    """Current magnitude (A) the converter allows, for drive voltage ``u = |e| - V_d``.

    Feasible currents satisfy ``i <= rated_current`` and a load power
    ``i (u - i R_a) <= rated_power``; the latter excludes the band between the roots
    ``i_low < i_high`` of ``R_a i^2 - u i + P = 0``. The converter takes the feasible current
    nearest the unlimited one ``current`` by changing the resistance it presents.
    """
    disc = drive_v * drive_v - 4.0 * r_a * rated_power
    banded = disc > 0.0  # otherwise the load power can never exceed the rating
    root = np.sqrt(np.maximum(disc, 0.0))
    i_low = where(banded, 2.0 * rated_power / (drive_v + root + 1e-300), np.inf)
    i_high = (drive_v + root) / (2.0 * r_a)
    upper_limit = np.minimum(rated_current, drive_v / r_a)  # short circuit bounds the current
    lower = np.minimum(np.minimum(current, rated_current), i_low)
    upper = np.minimum(np.maximum(current, i_high), upper_limit)
    take_upper = (
        banded & (i_high <= upper_limit) & (np.abs(upper - current) < np.abs(lower - current))
    )
    return where(take_upper, upper, lower)


@formula
def quasi_static_current(
    speed, r_load, k, r_a, v_d, rated_current, rated_power, bus_emf, reactance_per_speed
):
    """Signed armature current (A) without inductance: ``sign(e) max(|e| - V_d, 0)/(R_a + R_L)``
    within the ratings, ``v_d`` the EMF at which current starts (the rectifier's drop plus a
    converter's minimum input voltage). ``r_load = inf`` is open circuit. Above ``bus_emf``
    (V, inf without a converter) the bridge cannot hold its terminals below the bus: its
    diodes conduct at least ``(|e| - bus_emf)/|Z|`` whatever the command and the ratings,
    ``|Z| = sqrt(R_a² + (p L ω)²)`` the machine's impedance at the electrical frequency
    (``reactance_per_speed = p L``, ohm s/rad)."""
    emf = k * speed
    drive = np.maximum(np.abs(emf) - v_d, 0.0)
    magnitude = rated_current_magnitude(
        drive, drive / (r_a + r_load), r_a, rated_current, rated_power
    )
    reactance = reactance_per_speed * speed
    floor = np.maximum(np.abs(emf) - bus_emf, 0.0) / np.sqrt(r_a * r_a + reactance * reactance)
    return np.sign(emf) * where(floor > magnitude, floor, magnitude)


@formula
def inductive_current_split(speed, current, r_load, k, r_a, inductance, v_d, rated_current):
    """The armature equation with inductance split as ``di/dt = N - λ i`` (A/s): the decay
    rate ``λ = (R_a + R_L)/L`` (1/s, inf at open circuit) and the forcing ``N`` (A/s).

    ``L di/dt = e - V_d sign(i) - (R_a + R_L) i`` while the rectifier conducts (from rest once
    ``|e| > V_d``; ``v_d`` includes a converter's minimum input voltage); at the current
    rating the converter stops its growth (``N = λ i``). The split lets the integrator
    treat the stiff ``-λ i`` exactly (exponential integrator), so the update is stable for
    every load up to open circuit. Returns (N, λ)."""
    emf = k * speed
    decay = (r_a + r_load) / inductance
    direction = where(current != 0.0, np.sign(current), np.sign(emf))
    conducting = (current != 0.0) | (np.abs(emf) > v_d)
    forcing = where(conducting, (emf - direction * v_d) / inductance, 0.0)
    # open circuit: the current is 0 (|λ| == inf: np.isinf's intrinsic does not vectorize)
    finite_decay = where(np.abs(decay) == np.inf, 0.0, decay)
    growing = (forcing - finite_decay * current) * current > 0.0
    at_limit = (np.abs(current) >= rated_current) & growing
    return where(at_limit, finite_decay * current, forcing), decay


@formula
def inductive_current_rate(speed, current, r_load, k, r_a, inductance, v_d, rated_current):
    """di/dt (A/s) with inductance, ``N - λ i`` of :func:`inductive_current_split`. At open
    circuit (λ = inf) only a zero current is defined, and it stays zero."""
    forcing, decay = inductive_current_split(
        speed, current, r_load, k, r_a, inductance, v_d, rated_current
    )
    open_circuit = np.isinf(decay)
    return where(open_circuit, 0.0, forcing - where(open_circuit, 0.0, decay) * current)


@formula
def machine_power_split(speed, current, current_rate, k, r_a, inductance, v_d):
    """(torque N m, harvested W, copper W, threshold W, magnetic W) for a given current:
    ``e i = harvested + i^2 R_a + V_d |i| + L i di/dt``."""
    copper = r_a * current * current
    threshold = v_d * np.abs(current)
    magnetic = inductance * current * current_rate
    harvested = k * speed * current - copper - threshold - magnetic
    return k * current, harvested, copper, threshold, magnetic


class ResistiveGenerator(FrozenModel):
    """PM DC machine into a converter presenting a load resistance R_L (short to open circuit).

    Without inductance the current is quasi-static,
    ``i = sign(e) max(|e| - V_d - V_min, 0) / (R_a + R_L)`` (``V_min`` the converter's minimum
    input voltage, 0 without a :class:`~.converter.Converter`). The converter keeps within its
    ratings by changing the resistance it presents: load power at most ``rated_power_w``, then
    ``|i|`` at most ``rated_current_a``. ``load_resistance_ohm = inf`` is open circuit (no
    current). With inductance the current is a state (``di/dt`` returned) and only the current
    rating applies. Without a converter the load's power is the harvest; with one, what reaches
    the battery is (the converter's losses and brake path, :mod:`.converter`), and the power
    rating is its brake path's job: ``rated_power_w`` then is refused.
    """

    kind: Literal["resistive"] = "resistive"
    emf_constant_v_s_per_rad: float = Field(gt=0, description="k: EMF (V s/rad) = torque (N m/A)")
    armature_resistance_ohm: float = Field(gt=0, description="R_a (ohm)")
    inductance_h: float = Field(0.0, ge=0, description="armature inductance L (H); 0: quasi-static")
    threshold_voltage_v: float = Field(0.0, ge=0, description="V_d rectifier/converter drop (V)")
    rated_current_a: float | None = Field(None, gt=0, description="converter current limit (A)")
    rated_power_w: float | None = Field(None, gt=0, description="load power limit (W)")
    converter: Converter | None = None
    synchronous_inductance_h: float = Field(
        0.0, ge=0, description="phase inductance for the reactance of the bridge's diodes above "
        "the bus (H); the current stays quasi-static",
    )  # fmt: skip
    pole_pairs: int = Field(1, ge=1, description="p: electrical per mechanical speed")

    @model_validator(mode="after")
    def _check_converter(self) -> ResistiveGenerator:
        if self.converter is not None and self.rated_power_w is not None:
            raise ValueError(
                "rated_power_w lowers the current at the rating, softening the damping; with a "
                "converter its brake path takes the power above the battery's charge limit "
                "(converter.charge_current_limit_a) and keeps the damping: set rated_power_w to "
                "None"
            )
        return self

    @property
    def bus_emf_v(self) -> float:
        """The dc-equivalent EMF (V) above which the bridge's diodes conduct into the bus
        (its line-to-line peak √2 e reaches the bus voltage); inf without a converter."""
        return np.inf if self.converter is None else self.converter.bus_voltage_v / np.sqrt(2.0)

    @property
    def minimum_input_voltage_v(self) -> float:
        """The converter's V_min (V); 0 without a converter."""
        return 0.0 if self.converter is None else self.converter.minimum_input_voltage_v

    @property
    def short_circuit_damping_n_m_s(self) -> float:
        """Rotary damping k^2 / R_a at short circuit (N m s/rad), above the threshold."""
        k = self.emf_constant_v_s_per_rad
        return k * k / self.armature_resistance_ohm

    def rotary_damping_n_m_s(self, load_resistance_ohm: ArrayLike) -> FloatArray:
        """Incremental rotary damping k^2 / (R_a + R_L) in N m s/rad (0 at open circuit)."""
        r_load = self._check_load(load_resistance_ohm)
        k = self.emf_constant_v_s_per_rad
        return k * k / (self.armature_resistance_ohm + r_load)

    @staticmethod
    def _check_load(load_resistance_ohm: ArrayLike) -> FloatArray:
        r_load = np.asarray(load_resistance_ohm, dtype=np.float64)
        if np.any(np.isnan(r_load)):
            raise ValueError("load_resistance_ohm must not be NaN")
        if np.any(r_load < 0):
            raise ValueError(
                f"load_resistance_ohm must be >= 0 (0: short circuit, inf: open circuit); "
                f"got {r_load[r_load < 0].flat[0]}"
            )
        return r_load

    @property
    def kernel_ratings(self) -> tuple[float, float]:
        """(rated current A, rated power W) with inf for 'no rating', as the formulas take."""
        return (
            np.inf if self.rated_current_a is None else self.rated_current_a,
            np.inf if self.rated_power_w is None else self.rated_power_w,
        )

    def evaluate(
        self,
        speed_rad_s: ArrayLike,
        load_resistance_ohm: ArrayLike,
        current_a: ArrayLike | None = None,
    ) -> GeneratorOutput:
        """Generator output at signed rotor speed ω (rad/s) into load R_L (ohm).

        With ``inductance_h > 0`` pass the present armature current ``current_a`` (a state);
        the output then carries ``di/dt`` for the integrator.
        """
        w = as_float_array(speed_rad_s, "speed_rad_s")
        r_load = self._check_load(load_resistance_ohm)
        w, r_load = np.broadcast_arrays(w, r_load)
        k, r_a, v_d = (
            self.emf_constant_v_s_per_rad,
            self.armature_resistance_ohm,
            self.threshold_voltage_v,
        )
        onset = v_d + self.minimum_input_voltage_v  # the EMF at which current starts (V)
        rated_current, rated_power = self.kernel_ratings
        if self.inductance_h == 0.0:
            if current_a is not None:
                raise ValueError("current_a is a state only for a machine with inductance_h > 0")
            current = quasi_static_current(
                w, r_load, k, r_a, onset, rated_current, rated_power, self.bus_emf_v,
                self.pole_pairs * self.synchronous_inductance_h,
            )  # fmt: skip
            rate = _zeros_like(w)
        else:
            if current_a is None:
                raise ValueError("inductance_h > 0: pass the armature current state current_a")
            current = np.broadcast_to(as_float_array(current_a, "current_a"), w.shape)
            if np.any(np.isinf(r_load) & (current != 0.0)):
                raise ValueError(
                    "open circuit (load_resistance_ohm = inf) with a non-zero current_a: an "
                    "inductor current cannot be interrupted instantly (the simulator's "
                    "exponential update lets it decay within the step)"
                )
            rate = inductive_current_rate(
                w, current, r_load, k, r_a, self.inductance_h, onset, rated_current
            )
        torque, load_power, copper, threshold, magnetic = machine_power_split(
            w, current, rate, k, r_a, self.inductance_h, v_d
        )
        magnitude = np.abs(current)
        terminal = np.divide(load_power, magnitude, out=_zeros_like(w), where=magnitude > 0)
        if self.converter is None:
            harvested, converter_loss, brake = load_power, _zeros_like(w), _zeros_like(w)
        else:
            converter_loss, brake, harvested = self.converter.power_split(load_power, current)
        return GeneratorOutput(
            current_a=current,
            torque_nm=torque,
            terminal_voltage_v=terminal,
            harvested_power_w=harvested,
            copper_loss_w=copper,
            threshold_loss_w=threshold,
            magnetic_power_w=magnetic,
            current_rate_a_s=rate,
            converter_loss_w=converter_loss,
            brake_loss_w=brake,
        )


@dataclass(frozen=True)
class PrototypeCalibration:
    """A resistive machine and load that reproduce the test bench's current law."""

    generator: ResistiveGenerator
    load_resistance_ohm: float
    reference_speed_rad_s: float
    armature_fraction: float


def calibrate_to_test_bench(
    bench: TestBenchGenerator | None = None,
    reference_speed_rad_s: float = 250.0,
    armature_fraction: float = 0.25,
) -> PrototypeCalibration:
    """Fit a :class:`ResistiveGenerator` + fixed load to the test-bench current law.

    The resistive current ``(k ω - V_d)/(R_a + R_L)`` is linear in ω, like Eq. 10, so two of its
    constants follow exactly: slope ``k/(R_a + R_L) = k_I`` and zero crossing ``V_d/k = -I_0/k_I``.
    The bench law does not fix ``k`` or the split of R_a + R_L, so two assumptions are stated:

    1. ``k`` makes the electrical power ``k i ω`` equal the bench's ``V I`` at the
       ``reference_speed_rad_s`` (default 250 rad/s, mid-range of the 0.01 m / 3 Hz test);
    2. the armature takes ``armature_fraction`` of the total resistance (default 25 %).
    """
    bench = bench or TestBenchGenerator()
    if reference_speed_rad_s <= bench.current_dead_zone_rad_s:
        raise ValueError(
            f"reference_speed_rad_s={reference_speed_rad_s} must exceed the current dead zone "
            f"{bench.current_dead_zone_rad_s:.4g} rad/s"
        )
    if not 0 < armature_fraction < 1:
        raise ValueError(f"armature_fraction must lie in (0, 1); got {armature_fraction}")
    w_ref = reference_speed_rad_s
    k = float(bench.voltage(w_ref)) / w_ref
    total_resistance = k / bench.current_slope_a_s_per_rad
    generator = ResistiveGenerator(
        emf_constant_v_s_per_rad=k,
        armature_resistance_ohm=armature_fraction * total_resistance,
        threshold_voltage_v=k * bench.current_dead_zone_rad_s,
        rated_power_w=bench.rated_power_w,
    )
    return PrototypeCalibration(
        generator=generator,
        load_resistance_ohm=(1 - armature_fraction) * total_resistance,
        reference_speed_rad_s=w_ref,
        armature_fraction=armature_fraction,
    )
