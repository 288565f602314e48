"""The operating envelope (physics/limits.py): speed, duration and step bounds of the specs, the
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
from regen_suspension.experiments.simulate import SimulateSpec, simulate
from regen_suspension.metrics.iso2631 import wk_discrete
from regen_suspension.physics import limits
from regen_suspension.physics.road import BumpRoad, IsoRoad, SineRoad, StepRoad

# sha256 of elevation_m.tobytes(), recorded with the generator as it was before it was made to
# work in place (commit c1fdb1d): (class, length m, seed, spacing m or None) -> hash
REALIZATIONS = {
    ("A", 1.0, 0, None): "d5252926257d21fbca8bf73d1179ce1c0106f0e68caedb0f137f6da4bd662e5a",
    ("C", 37.3, 1, None): "5c209ab66f77c0971ed14b0c64b2bfe24ccb8f22ccb0734e655362eade394c87",
    ("H", 1000.0, 12345, None): "3e6126b2e9d06306288ec32884ea7e5237531362f1733de9b81426c04771e2b6",
    ("E", 6000.5, 7, None): "393ab524bfcfda1bdf94a9b3843bd69775442c1b5e862a0731e6737d876f0fca",
    ("C", 250.0, 3, 0.01): "8b6e990e1c9ae7b53dcc71e7e6c2a955d35e5c58a6f58e946528aba4f2eedd23",
    ("B", 99.99, 2**40, 0.0175): "1799f534b6dd8cf07a8d3ee7efc15c74213b56e80e6bd99eb7f1425c27289013",
    ("G", 12.0, 0, 0.001): "65f66a1f8def85bae635d6cdc50b70219b633ea64c133386328a9d0c08f744bf",
    ("D", 601.4, 42, None): "518e062a79e5d7addaed95330f96295f9a885e9d7cee9df04b3866da9f20836f",
}


@pytest.mark.parametrize(("case", "digest"), REALIZATIONS.items())
def test_road_realizations_are_unchanged(case, digest):
    road_class, length, seed, spacing = case
    road = IsoRoad(road_class=road_class)
    profile = road.profile(length, np.random.default_rng(seed), spacing_m=spacing)
    assert profile.elevation_m.size == road.sample_count(length, spacing)
    assert hashlib.sha256(profile.elevation_m.tobytes()).hexdigest() == digest


def plain_realization(road: IsoRoad, length_m: float, rng, spacing_m=None) -> np.ndarray:
    """The generator as first written (one temporary per operation), the reference."""
    ds = road.default_spacing_m if spacing_m is None else spacing_m
    points = 2 * math.ceil(length_m / ds / 2) + 2
    n = np.fft.rfftfreq(points, d=ds)
    amplitude = np.sqrt(2.0 * road.psd(n) * (1.0 / (points * ds)))
    phase = rng.uniform(0.0, 2.0 * np.pi, n.size)
    spectrum = 0.5 * points * amplitude * np.exp(1j * phase)
    spectrum[0] = 0.0
    spectrum[-1] = spectrum[-1].real
    elevation = np.fft.irfft(spectrum, n=points)
    return np.append(elevation, elevation[0])


@pytest.mark.parametrize("waviness", [0.5, 1.0, 1.5, 2.0, 3.0])
def test_in_place_generator_equals_the_plain_formula_bit_for_bit(waviness):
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
        assert got.tobytes() == want.tobytes()


def test_a_road_beyond_the_memory_limit_is_refused_before_allocation():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"needs 28,300,003 samples .*GiB.*limit is 12,632,256"):
        IsoRoad().profile(1e6, rng)  # 1000 km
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
from regen_suspension.physics.road import IsoRoad
sys.path.insert(0, {tests!r})
from test_limits import plain_realization

def status(key):  # this process's memory (bytes): VmRSS now, VmHWM its peak since the reset
    with open("/proc/self/status") as lines:
        return next(int(l.split()[1]) * 1024 for l in lines if l.startswith(key))

road, length = IsoRoad(), {length}
road.profile(10.0, np.random.default_rng(0))
plain_realization(road, 10.0, np.random.default_rng(0))
gc.collect()
with open("/proc/self/clear_refs", "w") as clear:
    clear.write("5")  # reset the peak (ru_maxrss would start at the parent's size at fork)
before = status("VmRSS")
if sys.argv[1] == "plain":
    z = plain_realization(road, length, np.random.default_rng(1))
else:
    z = road.profile(length, np.random.default_rng(1)).elevation_m
print((status("VmHWM") - before) / z.size)
"""


def peak_bytes_per_sample(kind: str, length_m: float) -> float:
    from pathlib import Path

    script = PEAK_SCRIPT.format(tests=str(Path(__file__).parent), length=length_m)
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script), kind],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    return float(done.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_generator_peak_memory_per_sample():
    # 35 km: an FFT length (990 502 = 2 x 79 x 6269) that makes numpy's FFT use Bluestein's
    # algorithm, the worst case; measured 161 B/sample in place, 173 B/sample plain
    length = 35_000.0
    assert IsoRoad().sample_count(length) == 990_503
    in_place = peak_bytes_per_sample("in_place", length)
    plain = peak_bytes_per_sample("plain", length)
    assert in_place <= limits.ROAD_GENERATION_BYTES_PER_SAMPLE  # the estimate bounds it
    assert in_place >= 0.8 * limits.ROAD_GENERATION_BYTES_PER_SAMPLE  # and is not loose
    assert in_place <= plain - 8.0  # no temporary of a full sample's size is back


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
