"""Reproduction of Syuhri et al. 2018, Sect. 4: sinusoidal test and amplitude/frequency sweep.

The upper plate follows ``x = A sin(2 π f t)`` (paper Eq. 21). Each published figure is
computed by the paper model (as the paper must have computed it) and by the physical model, and
compared. The published values are those of the paper's text (Sect. 4.1-4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..models.absorber import AbsorberOutput, PaperForceModel, RegenerativeAbsorber
from ..models.generator import TestBenchGenerator
from ..models.prototype import PAPER_STAGE_EFFICIENCY, prototype_gear
from ..numerics import portable_math as pm
from ..numerics.arrays import FloatArray

#: Figures quoted in the paper's text, keyed by the names the CLI reports (SI units).
PUBLISHED: dict[str, float] = {
    "peak_force_n": 44.55,  # Sect. 4.1, Fig. 6a (44.5 N in Sect. 4.2)
    "peak_time_s": 0.1017,
    "valley_force_n": -17.69,  # printed as a magnitude, 17.69 N, on the rebound side
    "mech_force_at_peak_n": 19.04,  # Sect. 4.2
    "elec_force_at_peak_n": 25.51,
    "max_mech_power_w": 4.67,  # Fig. 8
    "max_regen_power_w": 3.14,
    "efficiency_pct": 67.29,
    "efficiency_low_pct": 101.3,  # A = 0.005 m, f = 1 Hz, Sect. 4.2
    "current_dead_zone_rad_s": 27.31,  # Eq. 10
}

FIGURE_DESCRIPTIONS: dict[str, str] = {
    "peak_force_n": "peak total force, A = 0.01 m, f = 3 Hz (N)",
    "peak_time_s": "time of the peak in the first cycle (s)",
    "valley_force_n": "valley (most negative) total force (N)",
    "mech_force_at_peak_n": "mechanical (inertial) force at the peak (N)",
    "elec_force_at_peak_n": "electrical force at the peak (N)",
    "max_mech_power_w": "maximum mechanical (input) power (W)",
    "max_regen_power_w": "maximum regenerative power (W)",
    "efficiency_pct": "efficiency, ratio of the two power peaks (%)",
    "efficiency_low_pct": "the same efficiency at A = 0.005 m, f = 1 Hz (%)",
    "current_dead_zone_rad_s": "generator speed below which the fitted current is zero (rad/s)",
}


class PaperTestConfig(FrozenModel):
    """The paper's test conditions (m, Hz) and the sampling of one cycle."""

    amplitude_m: float = Field(0.01, gt=0, description="A of the Sect. 4.1 test (m)")
    frequency_hz: float = Field(3.0, gt=0, description="f of the Sect. 4.1 test (Hz)")
    low_amplitude_m: float = Field(0.005, gt=0, description="A of the low-point efficiency (m)")
    low_frequency_hz: float = Field(1.0, gt=0, description="f of the low-point efficiency (Hz)")
    sweep_amplitudes_m: tuple[float, ...] = Field(
        (0.005, 0.0075, 0.01, 0.0125, 0.015, 0.0175, 0.02), min_length=2
    )
    sweep_frequencies_hz: tuple[float, ...] = Field(
        (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0), min_length=2
    )
    samples_per_cycle: int = Field(20_000, ge=1_000, description="time samples in one cycle")


@dataclass(frozen=True)
class SinusoidRun:
    """One cycle of the sinusoidal test: prescribed motion and the absorber's response."""

    amplitude_m: float
    frequency_hz: float
    time_s: FloatArray
    stroke_m: FloatArray
    velocity_m_s: FloatArray
    output: AbsorberOutput


def run_sinusoid(
    absorber: RegenerativeAbsorber,
    amplitude_m: float,
    frequency_hz: float,
    samples: int,
    load_resistance_ohm: float | None = None,
) -> SinusoidRun:
    """Drive the upper plate with x = A sin(2π f t) over one cycle (endpoint included);
    ``load_resistance_ohm`` is the fixed load of a resistive generator."""
    omega = 2 * np.pi * frequency_hz
    t = np.linspace(0.0, 1.0 / frequency_hz, samples + 1)
    x = amplitude_m * pm.sin(omega * t)
    v = amplitude_m * omega * pm.cos(omega * t)
    a = -omega * omega * x
    output = absorber.evaluate(x, v, a, load_resistance_ohm)
    return SinusoidRun(amplitude_m, frequency_hz, t, x, v, output)


def peak_efficiency_pct(run: SinusoidRun) -> float:
    """The paper's efficiency: peak regenerative power over peak mechanical power (%)."""
    out = run.output
    return float(100 * out.harvested_power_w.max() / out.input_power_w.max())


def cycle_efficiency_pct(run: SinusoidRun) -> float:
    """Energy efficiency over the cycle: harvested energy / input work (%)."""
    out = run.output
    return float(
        100
        * np.trapezoid(out.harvested_power_w, run.time_s)
        / np.trapezoid(out.input_power_w, run.time_s)
    )


def energy_balance_error(time_s: FloatArray, stroke_m: FloatArray, out: AbsorberOutput) -> float:
    """Relative energy-ledger error of a sampled motion.

    Input work is integrated over displacement (``∫ F dx``, not from the power the ledger
    uses), losses and harvest over time, the kinetic-energy change from its end values:
    ``|W_in - ΔT - E_out| / ∫|P_in| dt``.
    """
    t = time_s
    work_in = -np.trapezoid(out.force_n, stroke_m)
    g = out.generator
    losses = (
        g.harvested_power_w
        + g.copper_loss_w
        + g.threshold_loss_w
        + g.magnetic_power_w
        + out.friction_loss_w
    )
    energy_out = np.trapezoid(losses, t)
    delta_kinetic = out.kinetic_energy_j[-1] - out.kinetic_energy_j[0]
    scale = np.trapezoid(np.abs(out.input_power_w), t)
    return float(abs(work_in - delta_kinetic - energy_out) / scale)


def model_figures(
    absorber: RegenerativeAbsorber, run: SinusoidRun, low_run: SinusoidRun
) -> dict[str, float]:
    """The published figures computed from one model's runs (names as :data:`PUBLISHED`)."""
    out = run.output
    first_cycle = run.time_s < run.time_s[-1]
    peak = int(np.argmax(np.where(first_cycle, out.force_n, -np.inf)))
    if not isinstance(absorber.generator, TestBenchGenerator):
        raise TypeError("the paper's figures need the test_bench generator")
    return {
        "peak_force_n": float(out.force_n[peak]),
        "peak_time_s": float(run.time_s[peak]),
        "valley_force_n": float(out.force_n.min()),
        "mech_force_at_peak_n": float(out.mechanical_force_n[peak]),
        "elec_force_at_peak_n": float(out.generator_force_n[peak]),
        "max_mech_power_w": float(out.input_power_w.max()),
        "max_regen_power_w": float(out.harvested_power_w.max()),
        "efficiency_pct": peak_efficiency_pct(run),
        "efficiency_low_pct": peak_efficiency_pct(low_run),
        "current_dead_zone_rad_s": absorber.generator.current_dead_zone_rad_s,
    }


@dataclass(frozen=True)
class SweepResult:
    """Fig. 9-10 quantities on the amplitude x frequency grid, arrays [n_A, n_f]."""

    amplitudes_m: FloatArray
    frequencies_hz: FloatArray
    peak_force_n: FloatArray
    mech_share_pct: FloatArray
    elec_share_pct: FloatArray
    max_regen_power_w: FloatArray
    mean_regen_power_w: FloatArray
    efficiency_pct: FloatArray
    cycle_efficiency_pct: FloatArray

    def as_dict(self) -> dict[str, list]:
        return {name: np.asarray(value).tolist() for name, value in self.__dict__.items()}


def run_sweep(absorber: RegenerativeAbsorber, config: PaperTestConfig) -> SweepResult:
    """Peak force, its mechanical/electrical shares at the peak, regenerative power and
    efficiency over the configured amplitudes and frequencies (paper Figs. 9-10)."""
    amps = np.asarray(config.sweep_amplitudes_m, dtype=np.float64)
    freqs = np.asarray(config.sweep_frequencies_hz, dtype=np.float64)
    shape = (amps.size, freqs.size)
    fields = {name: np.empty(shape) for name in SweepResult.__dataclass_fields__}
    del fields["amplitudes_m"], fields["frequencies_hz"]
    for i, amp in enumerate(amps):
        for j, freq in enumerate(freqs):
            run = run_sinusoid(absorber, amp, freq, config.samples_per_cycle)
            out = run.output
            peak = int(np.argmax(out.force_n))
            mech, elec = out.mechanical_force_n[peak], out.generator_force_n[peak]
            fields["peak_force_n"][i, j] = out.force_n[peak]
            fields["mech_share_pct"][i, j] = 100 * mech / (mech + elec)
            fields["elec_share_pct"][i, j] = 100 * elec / (mech + elec)
            fields["max_regen_power_w"][i, j] = out.harvested_power_w.max()
            fields["mean_regen_power_w"][i, j] = (
                np.trapezoid(out.harvested_power_w, run.time_s) * freq
            )
            fields["efficiency_pct"][i, j] = peak_efficiency_pct(run)
            fields["cycle_efficiency_pct"][i, j] = cycle_efficiency_pct(run)
    return SweepResult(amplitudes_m=amps, frequencies_hz=freqs, **fields)


@dataclass(frozen=True)
class Reproduction:
    """Everything the paper command reports and draws."""

    config: PaperTestConfig
    paper_absorber: RegenerativeAbsorber
    physical_absorber: RegenerativeAbsorber
    paper_run: SinusoidRun
    physical_run: SinusoidRun
    paper_figures: dict[str, float]
    physical_figures: dict[str, float]
    physical_block: dict[str, float]
    paper_sweep: SweepResult
    physical_sweep: SweepResult

    def figures_table(self) -> dict[str, dict[str, float]]:
        """``{name: {"published", "paper_mode", "physical"}}`` as the CLI's JSON reports."""
        return {
            name: {
                "published": published,
                "paper_mode": self.paper_figures[name],
                "physical": self.physical_figures[name],
            }
            for name, published in PUBLISHED.items()
        }


def reproduce(config: PaperTestConfig | None = None) -> Reproduction:
    """Run the paper's tests in both force models."""
    config = config or PaperTestConfig()
    paper = RegenerativeAbsorber(force_model=PaperForceModel())
    # The physical model applies the paper's stated 20 % loss per stage, consistently.
    physical = RegenerativeAbsorber(gear=prototype_gear(PAPER_STAGE_EFFICIENCY))
    runs = {}
    for name, absorber in (("paper", paper), ("physical", physical)):
        main = run_sinusoid(
            absorber, config.amplitude_m, config.frequency_hz, config.samples_per_cycle
        )
        low = run_sinusoid(
            absorber, config.low_amplitude_m, config.low_frequency_hz, config.samples_per_cycle
        )
        runs[name] = (main, model_figures(absorber, main, low))
    physical_run = runs["physical"][0]
    block = {
        "gear_ratio": physical.gear_ratio,
        "total_inertia_kg_m2": physical.total_inertia_kg_m2,
        "reflected_mass_mid_stroke_kg": float(physical.reflected_mass_kg(0.0)),
        "transmission_mid_stroke_rad_per_m": float(physical.mechanism.transmission(0.0)[0]),
        "max_generator_speed_rad_s": float(np.abs(physical_run.output.rotor_speed_rad_s).max()),
        "energy_balance_error": energy_balance_error(
            physical_run.time_s, physical_run.stroke_m, physical_run.output
        ),
        "cycle_efficiency_pct": cycle_efficiency_pct(physical_run),
        "mean_regen_power_w": float(
            np.trapezoid(physical_run.output.harvested_power_w, physical_run.time_s)
            * config.frequency_hz
        ),
    }
    return Reproduction(
        config=config,
        paper_absorber=paper,
        physical_absorber=physical,
        paper_run=runs["paper"][0],
        physical_run=physical_run,
        paper_figures=runs["paper"][1],
        physical_figures=runs["physical"][1],
        physical_block=block,
        paper_sweep=run_sweep(paper, config),
        physical_sweep=run_sweep(physical, config),
    )
