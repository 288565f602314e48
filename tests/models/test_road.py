"""Roads: ISO 8608 classes and generation, deterministic profiles, measured CSV input."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.models.damper import LinearDamper
from regen_suspension.models.road import (
    ISO_CLASSES,
    BumpRoad,
    IsoRoad,
    MeasuredRoad,
    RoadProfile,
    SineRoad,
    StepRoad,
    class_gd_n0,
    classify,
)
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig
from regen_suspension.studies.validation import road_class_check, road_spectrum_check


def test_class_values_are_the_iso_geometric_means():
    expected = [16, 64, 256, 1024, 4096, 16384, 65536, 262144]
    for road_class, value in zip(ISO_CLASSES, expected, strict=True):
        assert class_gd_n0(road_class) == pytest.approx(value * 1e-6)
        assert classify(value * 1e-6) == road_class
        assert classify(value * 1e-6 * 1.9) == road_class  # bounds x0.5 .. x2
        assert classify(value * 1e-6 * 0.55) == road_class


def test_unknown_class_lists_the_valid_ones():
    with pytest.raises(ValueError, match="A, B, C, D, E, F, G, H"):
        class_gd_n0("Z")
    with pytest.raises(ValidationError, match="valid classes are A, B"):
        IsoRoad(road_class="c")


@pytest.mark.parametrize("road_class", ISO_CLASSES)
def test_generated_psd_matches_the_target_in_every_octave_band(road_class):
    """Welch estimates of 8 independent realizations (8 km each, seeds of their own per
    class) averaged: the power in each octave band of the ISO range against the integral of
    the target G_d over the band. The relative scatter of a band power falls as one over the
    square root of the lines in the band, which double per octave, so the tolerance halves
    every two octaves: 10 % in the lowest (worst achieved 3.7 %, class D), 0.9 % in the
    highest (worst 0.25 %)."""
    rows = road_spectrum_check(road_class)
    assert len(rows) == 8
    for octave, row in enumerate(rows):
        tolerance = 0.10 * 2.0 ** (-octave / 2)
        assert row["simulated"] == pytest.approx(row["reference"], rel=tolerance), row


def test_classes_are_independent_realizations_not_scaled_copies():
    """Each class draws its own phases. With one seed for all classes the realizations are
    scaled copies of one another and every class shows the same relative deviation."""
    spectra = [road_spectrum_check(road_class, realizations=2) for road_class in ("C", "D")]
    c, d = ([row["simulated"] / row["reference"] for row in rows] for rows in spectra)
    assert np.max(np.abs(np.subtract(c, d))) > 1e-3
    deviations = [row["simulated"] / row["reference"] - 1 for row in road_class_check()]
    assert len(set(np.round(deviations, 6))) == len(ISO_CLASSES)


def test_amplitudes_are_fixed_and_only_the_phases_are_random():
    """docs/physics.md §6: every line has the amplitude sqrt(2 G_d Δn), so the power per line
    of a whole realization is the same for every seed; the phases differ."""
    road = IsoRoad(road_class="C")
    a = road.profile(1000.0, np.random.default_rng(1)).elevation_m[:-1]  # one period
    b = road.profile(1000.0, np.random.default_rng(2)).elevation_m[:-1]
    spectrum_a, spectrum_b = np.fft.rfft(a), np.fft.rfft(b)
    power_a, power_b = np.abs(spectrum_a) ** 2, np.abs(spectrum_b) ** 2
    lines = power_a > 1e-6 * power_a.max()
    np.testing.assert_allclose(power_a[lines], power_b[lines], rtol=1e-13)
    assert power_a[~lines].max() < 1e-20 * power_a.max()  # nothing outside the band
    phase_gap = np.angle(spectrum_a[lines] / spectrum_b[lines])
    assert np.std(phase_gap) > 1.5  # uniform on (-π, π]: π/√3 = 1.81


@pytest.mark.parametrize("road_class", ISO_CLASSES)
def test_estimated_class_is_the_requested_one(road_class):
    """One 3 km realization per class, each with its own seed: worst achieved 0.33 %."""
    row = road_class_check()[ISO_CLASSES.index(road_class)]
    assert row["match"]
    assert row["simulated"] == pytest.approx(class_gd_n0(road_class), rel=0.01)


def test_variance_matches_the_band_integral_and_seeds_are_reproducible():
    """The variance of one realization is the band integral ∫ G_d dn = G_d(n0) n0^2
    (1/n_min - 1/n_max) but for the grid: each line stands for a band 1/L wide, so the lowest
    starts up to half a spacing from n_min, which moves the variance by at most 1/(2 n_min L)
    (docs/physics.md §6; achieved -0.906 % against 0.909 % here, for both seeds)."""
    road = IsoRoad(road_class="C")
    a = road.profile(5000.0, np.random.default_rng(3))
    b = road.profile(5000.0, np.random.default_rng(3))
    c = road.profile(5000.0, np.random.default_rng(4))
    assert np.array_equal(a.elevation_m, b.elevation_m)
    assert not np.array_equal(a.elevation_m, c.elevation_m)
    assert a.length_m >= 5000.0
    band_integral = 256e-6 * 0.1**2 * (1 / 0.011 - 1 / 2.83)
    assert road.band_variance_m2() == pytest.approx(band_integral, rel=1e-12)
    bound = 1 / (2 * 0.011 * a.length_m)
    for profile in (a, c):
        deviation = profile.elevation_m[:-1].var() / band_integral - 1
        assert abs(deviation) <= 1.01 * bound, (deviation, bound)


def test_interpolation_passes_through_the_samples_with_a_continuous_slope():
    profile = IsoRoad(road_class="B").profile(300.0, np.random.default_rng(1))
    np.testing.assert_allclose(
        profile.elevation_at(profile.distance_m[:100]), profile.elevation_m[:100], atol=1e-15
    )
    from regen_suspension.models.road import road_sample

    ds = profile.spacing_m
    for j in (5, 50, 500):
        _, left = road_sample(profile.elevation_m, ds, j * ds - 1e-9)
        _, right = road_sample(profile.elevation_m, ds, j * ds + 1e-9)
        assert right == pytest.approx(left, abs=1e-6)
    with pytest.raises(ValueError, match="outside the road profile"):
        profile.elevation_at(-1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_min_cycles_per_m": 3.0}, "must exceed"),
        ({"waviness": 0.0}, "waviness"),
        ({"road_clas": "C"}, "road_clas"),
    ],
)
def test_bad_iso_road(kwargs, message):
    with pytest.raises(ValidationError, match=message):
        IsoRoad(**kwargs)


def test_bad_generation_arguments():
    road = IsoRoad()
    with pytest.raises(ValueError, match="length_m"):
        road.profile(0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="Nyquist"):
        road.profile(100.0, np.random.default_rng(0), spacing_m=0.5)


def test_deterministic_profiles():
    sine = SineRoad(amplitude_m=0.02, wavelength_m=4.0).profile(8.0, 0.01)
    assert sine.elevation_m.max() == pytest.approx(0.02, abs=1e-6)
    assert sine.elevation_at(1.0)[0] == pytest.approx(0.02, abs=1e-6)
    bump = BumpRoad(height_m=0.1, length_m=0.4, position_m=2.0).profile(5.0, 0.01)
    assert bump.elevation_at(2.2)[0] == pytest.approx(0.1, abs=1e-6)
    assert bump.elevation_at(1.9)[0] == 0.0 and bump.elevation_at(2.5)[0] == 0.0
    hole = BumpRoad(kind="pothole", height_m=0.05, length_m=0.6, position_m=1.0)
    assert hole.profile(3.0, 0.01).elevation_m.min() == pytest.approx(-0.05, abs=1e-4)
    step = StepRoad(height_m=-0.03, position_m=1.0, rise_length_m=0.02).profile(2.0, 0.005)
    assert step.elevation_at(0.5)[0] == 0.0 and step.elevation_at(1.5)[0] == -0.03
    with pytest.raises(ValidationError, match="height_m"):
        StepRoad(height_m=0.0)


def test_measured_profile_round_trip(tmp_path):
    path = tmp_path / "road.csv"
    s = np.linspace(0, 20, 201)
    rows = "\n".join(f"{d},{0.01 * np.sin(d)}" for d in s)
    path.write_text("# measured by hand\ndistance_m,elevation_m\n" + rows + "\n")
    profile = MeasuredRoad(path=path).profile(15.0, 0.05)
    np.testing.assert_allclose(profile.elevation_at(10.0), 0.01 * np.sin(10.0), atol=2e-5)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("0,0\n1,0,3\n", r"road.csv:2: expected 2 columns"),
        ("0,0\n1,abc\n", r"road.csv:2: not a number"),
        ("0,0\n1,nan\n", r"road.csv:2: NaN or infinite"),
        ("0,0\n1,0\n1,0.1\n", r"road.csv:3: distance 1.0 does not increase"),
        ("0,0\n", "at least 2 data rows"),
        ("x,y\nz,w\n", r"road.csv:2: not a number"),
    ],
)
def test_malformed_csv_names_the_line(tmp_path, content, message):
    path = tmp_path / "road.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        MeasuredRoad(path=path).read()


def test_measured_profile_too_short_or_missing(tmp_path):
    path = tmp_path / "road.csv"
    path.write_text("0,0\n1,0.01\n2,0\n")
    with pytest.raises(ValueError, match="covers 2 m, less than"):
        MeasuredRoad(path=path).profile(5.0)
    with pytest.raises(ValueError, match="cannot read road profile"):
        MeasuredRoad(path=tmp_path / "missing.csv").read()


def test_blend_in_starts_level_and_joins_the_profile_smoothly():
    """Against the closed form z0 + w(u) (z - z0), w = 10u^3 - 15u^4 + 6u^5: level (z0, slope
    0) at the start and before it, the profile itself bit for bit past the lead-in, and the
    interpolated slope continuous where the ramp ends."""
    profile = IsoRoad(road_class="F").profile(40.0, np.random.default_rng(3))
    start, length = 5.0, 8.0
    blended = profile.blended_in(start, length)
    x, z = profile.distance_m, profile.elevation_m
    z0 = profile.elevation_at([start])[0]
    u = np.clip((x - start) / length, 0.0, 1.0)
    expected = z0 + (10 * u**3 - 15 * u**4 + 6 * u**5) * (z - z0)
    assert np.allclose(blended.elevation_m, expected, rtol=0, atol=1e-15)
    past = x >= start + length
    assert np.array_equal(blended.elevation_m[past], z[past])
    # the interpolant near the start also sees the first ramp samples: level to 6e-10 m
    assert blended.elevation_at([start])[0] == pytest.approx(z0, abs=2e-9)
    eps = 1e-6
    slope_at_start = np.diff(blended.elevation_at([start - eps, start + eps]))[0] / (2 * eps)
    assert abs(slope_at_start) < 2e-7  # 5e-8 achieved; the profile's slopes reach 0.4
    end = start + length
    left, mid, right = blended.elevation_at([end - 2 * eps, end, end + 2 * eps])
    assert (mid - left) / (2 * eps) == pytest.approx((right - mid) / (2 * eps), rel=1e-4)


def test_simulator_drives_the_blended_road_and_its_lead_in_is_checked():
    profile = IsoRoad(road_class="H").profile(60.0, np.random.default_rng(5))
    for lead_in, driven in ((0.25, profile.blended_in(2.0, 5.0)), (0.0, profile)):
        sim = QuarterCarSimulator(LinearDamper(), config=SimulationConfig(lead_in_s=lead_in))
        sim.reset(profile, 20.0, start_m=2.0)
        ahead = np.linspace(-2.0, 30.0, 97)
        assert np.array_equal(sim.road_ahead_m(0, ahead), driven.elevation_at(2.0 + ahead))
    with pytest.raises(ValidationError, match="lead_in_s"):
        SimulationConfig(lead_in_s=-0.1)
    with pytest.raises(ValidationError, match="exceeds half of episode_duration_s"):
        QuarterCarEnvConfig(episode_duration_s=1.0, simulation={"lead_in_s": 0.6})


def test_a_strided_profile_samples_as_its_copy():
    """A profile that is a strided view (every other sample) samples as its contiguous copy
    (the compiled sampler indexes rows of a 2-D array; a strided row is copied first)."""
    strided = np.sin(np.arange(400.0) * 0.1)[::2]
    view, copy = RoadProfile(0.1, strided, {}), RoadProfile(0.1, strided.copy(), {})
    points = [1.0, 3.3, 19.85]
    assert np.array_equal(view.elevation_at(points), copy.elevation_at(points))
