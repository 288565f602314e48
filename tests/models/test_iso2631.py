"""ISO 2631-1: W_k against the standard's table, a_w, VDV, crest factor, comfort bands."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.metrics.iso2631 import (
    WK_TABLE,
    WkFilter,
    comfort_band,
    crest_factor,
    rms,
    vibration_dose_value,
    weighted_acceleration,
    wk_analog,
    wk_discrete,
)

FS = 1000.0


def test_analog_wk_matches_the_iso_table():
    f = np.array(sorted(WK_TABLE))
    table = np.array([WK_TABLE[x] for x in f]) / 1000
    np.testing.assert_allclose(np.abs(wk_analog(f)), table, rtol=0.006)


@pytest.mark.parametrize("frequency", sorted(WK_TABLE))
def test_discrete_wk_gain_matches_the_table(frequency):
    """Steady-state gain of the streaming filter at 1 kHz for a sine at each third-octave
    band centre 0.5-80 Hz, measured on the filtered signal. Up to 20 Hz the table's three
    digits are the limit (worst 0.11 %, tolerance 0.35 %); above, the zero-order hold
    bends the gain down (-0.78 % at 80 Hz, tolerance 2 %)."""
    cycles = max(40, int(20 * frequency))
    t = np.arange(int((cycles + 20 / frequency + 10) * FS / frequency)) / FS
    y = weighted_acceleration(np.sin(2 * np.pi * frequency * t), FS)
    tail = y[-int(cycles * FS / frequency) :]
    gain = np.sqrt(2) * rms(tail)
    tolerance = 0.0035 if frequency <= 20.0 else 0.02
    assert gain == pytest.approx(WK_TABLE[frequency] / 1000, rel=tolerance)


def test_streaming_in_blocks_equals_one_pass():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 5000))
    whole = WkFilter(FS, 3).process(x)
    stream = WkFilter(FS, 3)
    parts = [stream.process(x[:, a:b]) for a, b in ((0, 7), (7, 2500), (2500, 5000))]
    np.testing.assert_allclose(np.concatenate(parts, axis=1), whole, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="3 channels"):
        stream.process(x[:2])
    with pytest.raises(ValueError, match="finite"):
        stream.process(np.full((3, 2), np.nan))


def test_vdv_crest_factor_and_comfort_bands():
    t = np.arange(0, 10, 1 / FS)
    a = 2.0 * np.sin(2 * np.pi * 5 * t)
    # whole cycles of 200 samples: the sampled sums are exact (round-off achieved)
    assert rms(a) == pytest.approx(np.sqrt(2), rel=1e-14)
    assert crest_factor(a) == pytest.approx(np.sqrt(2), rel=1e-14)
    # ∫ (A sin)^4 dt = 3/8 A^4 T
    assert vibration_dose_value(a, FS) == pytest.approx((3 / 8 * 16 * 10) ** 0.25, rel=1e-14)
    assert comfort_band(0.2) == "not uncomfortable"
    assert comfort_band(0.9) == "uncomfortable"
    assert comfort_band(3.0) == "extremely uncomfortable"


def test_sample_rate_must_cover_the_band():
    with pytest.raises(ValueError, match="needs >= 400 Hz"):
        wk_discrete(200.0)
