"""The operating envelope (models/limits.py): speed, duration and step bounds of the specs, the
road generator's memory limit and its unchanged realizations."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.metrics.iso2631 import wk_discrete
from regen_suspension.models import limits
from regen_suspension.models.road import BumpRoad, IsoRoad, SineRoad, StepRoad
from regen_suspension.studies.simulate import SimulateSpec, simulate

# sha256 of elevation_m.tobytes(), recorded with the portable generator (issue 21: the same
# on every host, natively and under tests/cpu_levels.py's emulations):
# (class, length m, seed, spacing m or None) -> hash
REALIZATIONS = {
    ("A", 1.0, 0, None): "6942c2dad51665f56d58e7b0b2f2af1108fc48c6e4c3e1f0db83bf7450429d7e",
    ("C", 37.3, 1, None): "975a765d7b4e2441475adb68f6e5cab86b83b559063878e6ee0933269c077fbb",
    ("H", 1000.0, 12345, None): "8fa6530ece1a3abaf6fab5970ae34b34f593af31e369e2a0593f79085b6b89cf",
    ("E", 6000.5, 7, None): "8206cf0dd49b2318dafc75f7fcadd9624e00554046a80a21bbb016f9b08be698",
    ("C", 250.0, 3, 0.01): "76145a2a265496b92aa746eb12d19d3b910378679b407735806f1ff2a38405ac",
    ("B", 99.99, 2**40, 0.0175): "74ade3bbf79c400b02cb1346d21cb8f5fa8554a2b5d8edde9713acc4661aad13",
    ("G", 12.0, 0, 0.001): "a56ab2b285ff8c8f18d8b69eecc44a86f8998c360ed3fd835f0c57fb3c5427d1",
    ("D", 601.4, 42, None): "47c7e7372252e5e8c881382508075357c422580ac153697f2042865fd10762dc",
}


@pytest.mark.bits
@pytest.mark.parametrize(("case", "digest"), REALIZATIONS.items())
def test_road_realizations_are_unchanged(case, digest):
    road_class, length, seed, spacing = case
    road = IsoRoad(road_class=road_class)
    profile = road.profile(length, np.random.default_rng(seed), spacing_m=spacing)
    assert profile.elevation_m.size == road.sample_count(length, spacing)
    assert hashlib.sha256(profile.elevation_m.tobytes()).hexdigest() == digest


def plain_realization(road: IsoRoad, length_m: float, rng, spacing_m=None) -> np.ndarray:
    """The generator's formula written plainly with numpy's functions and FFT (one temporary
    per operation): the reference its portable arithmetic must match to rounding."""
    ds = road.default_spacing_m if spacing_m is None else spacing_m
    points = road.sample_count(length_m, ds) - 1  # a whole period, closed
    n = np.fft.rfftfreq(points, d=ds)
    amplitude = np.sqrt(2.0 * road.psd(n) * (1.0 / (points * ds)))
    phase = rng.uniform(0.0, 2.0 * np.pi, n.size)
    spectrum = 0.5 * points * amplitude * np.exp(1j * phase)
    spectrum[0] = 0.0
    spectrum[-1] = spectrum[-1].real
    elevation = np.fft.irfft(spectrum, n=points)
    return np.append(elevation, elevation[0])


@pytest.mark.parametrize("waviness", [0.5, 1.0, 1.5, 2.0, 3.0])
def test_the_generator_is_the_plain_formula_to_rounding(waviness):
    draw = np.random.default_rng(int(waviness * 10))
    for _ in range(4):
        lo = float(draw.uniform(0.005, 0.2))
        road = IsoRoad(
            road_class=str(draw.choice(list("ABCDEFGH"))), waviness=waviness,
            n_min_cycles_per_m=lo, n_max_cycles_per_m=float(draw.uniform(2 * lo, 5.0)),
        )  # fmt: skip
        length, seed = float(draw.uniform(0.5, 3000.0)), int(draw.integers(2**32))
        got = road.profile(length, np.random.default_rng(seed)).elevation_m
        want = plain_realization(road, length, np.random.default_rng(seed))
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_a_road_beyond_the_memory_limit_is_refused_before_allocation():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"needs 536,870,913 samples .*GiB.*limit is 165,191,049"):
        IsoRoad().profile(1e7, rng)  # 10 000 km
    for road in (SineRoad(), BumpRoad(), StepRoad()):
        with pytest.raises(ValueError, match="samples"):
            road.profile(1e9)
    for length in (math.inf, math.nan, -1.0, 1e300):
        with pytest.raises(ValueError, match="length_m"):
            IsoRoad().profile(length, rng, spacing_m=1e-300 if length == 1e300 else None)


def test_the_longest_simulate_road_is_within_the_limit():
    longest = limits.MAX_SPEED_M_S * (limits.MAX_SIMULATE_DURATION_S + 2 * 0.01)
    samples = IsoRoad().sample_count(longest)
    assert samples <= limits.MAX_ROAD_SAMPLES
    assert limits.road_generation_bytes(samples) <= limits.MAX_ROAD_GENERATION_BYTES


PEAK_SCRIPT = """
import gc, sys
import numpy as np
from regen_suspension.models.road import IsoRoad

def status(key):  # this process's memory (bytes): VmRSS now, VmHWM its peak since the reset
    with open("/proc/self/status") as lines:
        return next(int(l.split()[1]) * 1024 for l in lines if l.startswith(key))

road, length = IsoRoad(), {length}
road.profile(10.0, np.random.default_rng(0))
gc.collect()
with open("/proc/self/clear_refs", "w") as clear:
    clear.write("5")  # reset the peak (ru_maxrss would start at the parent's size at fork)
before = status("VmRSS")
z = road.profile(length, np.random.default_rng(1)).elevation_m
print((status("VmHWM") - before) / z.size)
"""


def peak_bytes_per_sample(length_m: float) -> float:
    from pathlib import Path

    script = PEAK_SCRIPT.format(tests=str(Path(__file__).parent), length=length_m)
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    return float(done.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_generator_peak_memory_per_sample():
    # 35 km: a period of 2^20 samples (the transform's table of roots is not cached at that
    # length): the result, which is the transform's buffer (8 B), and the table (4 B)
    length = 35_000.0
    assert IsoRoad().sample_count(length) == 2**20 + 1
    peak = peak_bytes_per_sample(length)
    assert peak <= limits.ROAD_GENERATION_BYTES_PER_SAMPLE  # the estimate bounds it
    assert peak >= 0.85 * limits.ROAD_GENERATION_BYTES_PER_SAMPLE  # and is not loose


# -- the bounds of the specs --------------------------------------------------------------------


def test_simulate_speed_and_duration_bounds_name_field_and_limit():
    SimulateSpec(speed_m_s=limits.MIN_SPEED_M_S, duration_s=limits.MAX_SIMULATE_DURATION_S)
    SimulateSpec(speed_m_s=limits.MAX_SPEED_M_S, duration_s=limits.MIN_SIMULATE_DURATION_S)
    for value in (0.49, 70.01, 1e-9, 1e5):
        with pytest.raises(ValidationError, match=r"speed_m_s=.* is outside 0\.5\.\.70 m/s"):
            SimulateSpec(speed_m_s=value)
    for value in (0.99, 3600.5, 1e6):
        with pytest.raises(ValidationError, match=r"duration_s=.* is outside 1\.\.3600 s"):
            SimulateSpec(duration_s=value)


def test_env_speed_and_episode_bounds_name_field_and_limit():
    QuarterCarEnvConfig(speed_range_m_s=(0.5, 70.0), episode_duration_s=600.0)
    with pytest.raises(ValidationError, match=r"speed_range_m_s\[0\]=0\.4 m/s is outside"):
        QuarterCarEnvConfig(speed_range_m_s=(0.4, 20.0))
    with pytest.raises(ValidationError, match=r"speed_range_m_s\[1\]=100000\.0 m/s is outside"):
        QuarterCarEnvConfig(speed_range_m_s=(20.0, 1e5))
    with pytest.raises(ValidationError, match="min <= max"):
        QuarterCarEnvConfig(speed_range_m_s=(30.0, 20.0))
    with pytest.raises(ValidationError, match=r"episode_duration_s=600\.01 s exceeds 600 s"):
        QuarterCarEnvConfig(episode_duration_s=600.01)
    with pytest.raises(ValidationError, match=r"episode_duration_s=1e-300 s is shorter than 1 s"):
        QuarterCarEnvConfig(episode_duration_s=1e-300)
    with pytest.raises(ValidationError, match="whole number of control intervals"):
        QuarterCarEnvConfig(episode_duration_s=1.005)


def test_physics_step_limit_is_the_wk_filters():
    wk_discrete(1.0 / limits.MAX_PHYSICS_STEP_S)  # the coarsest accepted step works
    with pytest.raises(ValueError, match="400 Hz"):
        wk_discrete(0.999 / limits.MAX_PHYSICS_STEP_S)
    coarse = {"physics_step_s": 0.005, "control_interval_s": 0.01}
    message = r"simulation\.physics_step_s=0\.005 s is too coarse for the ISO 2631-1 W_k filter"
    for model in (SimulateSpec, QuarterCarEnvConfig):
        model(simulation={"physics_step_s": limits.MAX_PHYSICS_STEP_S, "control_interval_s": 0.01})
        with pytest.raises(ValidationError, match=message):
            model(simulation=coarse)


@pytest.mark.parametrize("absorber", ["rsa", "linear", "hydraulic"])
def test_the_envelope_corners_give_finite_metrics(absorber):
    for road_class in ("A", "H"):
        for speed in (limits.MIN_SPEED_M_S, limits.MAX_SPEED_M_S):
            spec = SimulateSpec(
                absorber=absorber, road_class=road_class, speed_m_s=speed,
                duration_s=limits.MIN_SIMULATE_DURATION_S,
            )  # fmt: skip
            metrics = simulate(spec, record=False).metrics
            bad = {key: value for key, value in metrics.items() if not math.isfinite(value)}
            assert not bad, (road_class, speed, bad)
