"""The operating envelope of the package: every speed, duration, step and memory bound that a
config or a call is checked against, each with the reason it has that value.

They are bounds a vehicle engineer would accept (nothing a passenger car does on a road lies
outside them); their purpose is that an accepted input never exhausts the machine or yields a
non-finite number. ``SimulateSpec`` (``simulate``) and ``QuarterCarEnvConfig`` (the
environments) check the speeds, durations and steps, :meth:`IsoRoad.profile` and the
deterministic roads the road memory. MAX_ROAD_BATCH_BYTES is for the simulator, where it
stores a batch's roads.
"""

from __future__ import annotations

#: Slowest vehicle speed (m/s): 1.8 km/h, walking pace, slow enough to creep over a speed bump.
#: Slower is not driving, and the road a run covers shrinks with the speed: a realization holds
#: only the wavelengths that fit in it, so a crawl rides a flat road (at 1e-9 m/s a_w = 0 and
#: the crest factor and energy-balance error are 0/0).
MIN_SPEED_M_S = 0.5

#: Fastest vehicle speed (m/s): 252 km/h, above the top speed of nearly every passenger car.
#: There the ISO 8608 band (<= 2.83 cycles/m) forces the wheel at up to 198 Hz, and a 1 ms
#: physics step still takes 5 steps per period of it.
MAX_SPEED_M_S = 70.0

#: Shortest ``simulate`` run (s). A ``simulate`` road is speed x duration long: at
#: MIN_SPEED_M_S a run shorter than 0.7 s covers less than the band's shortest wavelength
#: (0.35 m), rides a flat road and has a_w = 0 exactly (crest factor, energy-balance error
#: 0/0). One second also spans most of a period of W_k's lowest corner (0.4 Hz).
MIN_SIMULATE_DURATION_S = 1.0

#: Longest ``simulate`` run (s), one hour of driving: a_w and the energy ledger converge within
#: minutes (ISO 2631-1 extrapolates longer exposures through VDV). At MAX_SPEED_M_S it needs a
#: 252 km road, 7.1 M samples: 1.13 GiB while the road is generated, 54 MiB once stored.
MAX_SIMULATE_DURATION_S = 3600.0

#: Longest environment episode (s), ten minutes: learning needs many episodes rather than long
#: ones. At MAX_SPEED_M_S (and the longest preview) an episode's road is 42 km, 1.19 M samples:
#: 193 MiB while it is generated and 9.1 MiB per env stored, so 9.1 GiB for 1024 envs (see
#: MAX_ROAD_BATCH_BYTES; at the defaults, 30 s at 20 m/s, the same batch stores 133 MiB).
MAX_EPISODE_DURATION_S = 600.0

#: Shortest environment episode (s), as the shortest ``simulate`` run: W_k's 0.4 Hz
#: high-pass needs seconds to settle, so a shorter episode's comfort metric measures the
#: start, and its energy ledger, relative to a small throughput, is dominated by the start
#: from rest (1e-4 on class F over 10 ms).
MIN_EPISODE_DURATION_S = 1.0

#: Coarsest physics step (s). The simulator feeds the W_k filter one body-acceleration sample
#: per physics step, and ``metrics.iso2631.wk_discrete`` refuses sample rates below 400 Hz:
#: its zero-order-hold discretisation departs from the analog W_k about as (f / fs)^2, by
#: 7.0 % (0.6 dB) at 80 Hz, the highest ISO 2631-1 Table 3 band, at 400 Hz (0.44 % up to
#: 20 Hz), but by 23 % at 250 Hz and 47 % at 200 Hz. So the step must be <= 1/400 s = 2.5 ms.
MAX_PHYSICS_STEP_S = 1.0 / 400.0

#: Finest physics step (s), 10 us: 800 steps per period of the stiffest mode of the shipped car
#: (the wheel on its solid end stop, ~120 Hz). Finer steps only cost time (a 600 s episode
#: would be 6e7 steps per car), and an absurdly small one never ends (1e-300 s).
MIN_PHYSICS_STEP_S = 1e-5

#: Longest control interval (s), the time a command is held: a semi-active suspension is
#: commanded at 10 Hz to 1 kHz, and a command held longer than a second is no control (a
#: constant load is ``simulate --load-resistance``). It also bounds the extra road a run needs.
MAX_CONTROL_INTERVAL_S = 1.0

#: Peak memory of generating an ISO 8608 realization, per road sample (bytes): the result,
#: which is the in-place transform's buffer (8 B), and the transform's table of roots of unity
#: (a quarter of the period, complex: 4 B a sample); 12 B, measured in tests/models/test_limits.py,
#: with an 8 % margin. (A realization is a whole period of a power-of-two FFT: up to twice
#: the length asked for.)
ROAD_GENERATION_BYTES_PER_SAMPLE = 13

#: Largest memory the generation of one road may take (bytes): 2 GiB, a twelfth of the 24 GiB
#: development machine. It admits 165 M samples, 5837 km at the default 35 mm spacing, more
#: than the longest ``simulate`` road; a longer request is refused before any allocation.
MAX_ROAD_GENERATION_BYTES = 2 * 1024**3

#: Largest sample count of any road profile (the deterministic roads use the same bound).
MAX_ROAD_SAMPLES = MAX_ROAD_GENERATION_BYTES // ROAD_GENERATION_BYTES_PER_SAMPLE

#: Largest memory the stored roads of one simulator batch may take (bytes): 8 GiB, a third of
#: the machine. The simulator keeps every car's road (8 B per sample) for its whole episode, so
#: a batch costs n_cars x samples x 8 B (not checked yet: the simulator is to, where it
#: stacks the roads in ``reset``).
MAX_ROAD_BATCH_BYTES = 8 * 1024**3


def check_range(value: float, name: str, low: float, high: float, unit: str, why: str) -> None:
    """Raise ValueError naming ``name`` and giving ``why`` unless ``low <= value <= high``."""
    if not low <= value <= high:
        raise ValueError(f"{name}={value!r} {unit} is outside {low:g}..{high:g} {unit} ({why})")


def check_speed(value_m_s: float, name: str) -> None:
    """Raise ValueError naming ``name`` unless the speed lies in the envelope."""
    check_range(
        value_m_s, name, MIN_SPEED_M_S, MAX_SPEED_M_S, "m/s",
        "1.8-252 km/h: slower runs see no road, faster is above a car's top speed",
    )  # fmt: skip


def check_time_steps(physics_step_s: float, control_interval_s: float, name: str) -> None:
    """Raise ValueError naming ``name.physics_step_s`` when the step is too coarse for the W_k
    filter or absurdly fine, or ``name.control_interval_s`` when the hold is too long."""
    if physics_step_s > MAX_PHYSICS_STEP_S:
        raise ValueError(
            f"{name}.physics_step_s={physics_step_s!r} s is too coarse for the ISO 2631-1 W_k "
            f"filter, which is fed once per physics step: it extends to 100 Hz and needs "
            f">= 400 Hz, i.e. a step <= {MAX_PHYSICS_STEP_S:g} s"
        )
    check_range(
        physics_step_s, f"{name}.physics_step_s", MIN_PHYSICS_STEP_S, MAX_PHYSICS_STEP_S, "s",
        "finer than 100 steps per period of a car's stiffest mode only costs time",
    )  # fmt: skip
    check_range(
        control_interval_s, f"{name}.control_interval_s", MIN_PHYSICS_STEP_S,
        MAX_CONTROL_INTERVAL_S, "s", "a command held longer than a second is no control",
    )  # fmt: skip


def road_generation_bytes(samples: int) -> int:
    """Estimated peak memory (bytes) of generating an ISO 8608 road of ``samples`` samples."""
    return samples * ROAD_GENERATION_BYTES_PER_SAMPLE


def check_road_samples(samples: int, length_m: float, spacing_m: float) -> None:
    """Refuse a road profile longer than MAX_ROAD_SAMPLES, before it is allocated."""
    if samples > MAX_ROAD_SAMPLES:
        need = road_generation_bytes(samples)
        raise ValueError(
            f"a road of {length_m:.6g} m at spacing_m={spacing_m:g} needs {samples:,} samples "
            f"(~{need / 1024**3:.3g} GiB to generate); the limit is {MAX_ROAD_SAMPLES:,} samples "
            f"({MAX_ROAD_GENERATION_BYTES / 1024**3:g} GiB): shorten the run (speed x duration)"
        )


def check_lead_in(lead_in_s: float, duration_s: float, name: str) -> None:
    """Refuse a lead-in longer than half the run ``name`` (its road would be mostly ramp)."""
    if lead_in_s > 0.5 * duration_s:
        raise ValueError(
            f"simulation.lead_in_s={lead_in_s!r} s exceeds half of {name}={duration_s!r} s: the "
            "run would measure mostly the ramp onto the road, not the road"
        )
