"""Road profiles: ISO 8608 random roads, deterministic obstacles and measured profiles.

Every profile is generated in space, on a uniform grid of ``spacing_m``, so one realization can
be driven at several speeds (the elevation a wheel sees at speed V is ``z(s0 + V t)``).

ISO 8608 displacement PSD (one-sided, m^3 = m^2 per cycle/m):

    G_d(n) = G_d(n0) (n / n0)^(-w),   n0 = 0.1 cycles/m,  w = 2 (waviness),

with ``G_d(n0)`` the class's geometric mean (A 16e-6 m^3, then x4 per class up to H). A
realization is the sum of cosines at the grid's spatial frequencies ``n_k = k / L`` inside the
band, with amplitudes ``sqrt(2 G_d(n_k) Δn)`` and independent uniform phases, computed by one
inverse real FFT (O(N log N)). Derivation and validation: ``docs/physics.md`` §6.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numba
import numpy as np
from pydantic import AfterValidator, Field, field_validator, model_validator

from ..common.config import FrozenModel
from ..numerics import portable_math as pm
from ..numerics.arrays import FloatArray
from ..numerics.portable_fft import irfft_in_place
from .limits import check_road_samples

REFERENCE_SPATIAL_FREQUENCY = 0.1  # n0 (cycles/m), ISO 8608
ISO_CLASSES = ("A", "B", "C", "D", "E", "F", "G", "H")
#: ISO 8608 classification band (cycles/m)
ISO_BAND = (0.011, 2.83)


def class_gd_n0(road_class: str) -> float:
    """Geometric-mean G_d(n0) of an ISO 8608 class (m^3): 16e-6 x 4^k for A..H."""
    if road_class not in ISO_CLASSES:
        raise ValueError(
            f"unknown road class {road_class!r}; valid classes are {', '.join(ISO_CLASSES)}"
        )
    return 16e-6 * 4 ** ISO_CLASSES.index(road_class)


def _check_road_class(value: str) -> str:
    class_gd_n0(value)  # raises, listing the valid classes
    return value


#: Config field type: an ISO 8608 class letter, validated with the valid ones listed on error.
RoadClass = Annotated[str, AfterValidator(_check_road_class)]


def classify(gd_n0_m3: float) -> str:
    """ISO 8608 class of a G_d(n0) (m^3): class bounds are x0.5 and x2 of the geometric mean."""
    if not gd_n0_m3 > 0:
        raise ValueError(f"gd_n0_m3 must be > 0; got {gd_n0_m3}")
    k = round(pm.log(gd_n0_m3 / 16e-6) / pm.log(4.0))
    return ISO_CLASSES[min(max(k, 0), len(ISO_CLASSES) - 1)]


@numba.njit(cache=True, error_model="numpy", inline="always")
def road_sample_row(roads, i, spacing, distance):
    """Elevation (m) and slope (m/m) at a distance (m) along a sampled profile: the quintic
    Hermite curve through the samples with central-difference first and second derivatives
    at each sample, so that the road velocity a tyre sees, ``V dz/ds``, and its rate are
    continuous (C2; a C1 cubic would leave a kink in the road acceleration at every sample,
    which limits an explicit integrator's accuracy at speed). Clamped to the profile's ends.
    The profile is row i of ``roads`` (indexed in place: a row view would count references,
    whose atomic updates cost the kernel more than the interpolation)."""
    last = roads.shape[1] - 1
    position = distance / spacing
    j = min(max(int(position), 0), last - 1)
    u = position - j
    p0, p1 = roads[i, j], roads[i, j + 1]
    before = roads[i, j - 1] if j > 0 else 2.0 * p0 - p1
    after = roads[i, j + 2] if j + 1 < last else 2.0 * p1 - p0
    m0, m1 = 0.5 * (p1 - before), 0.5 * (after - p0)
    a0, a1 = p1 - 2.0 * p0 + before, after - 2.0 * p1 + p0
    u2 = u * u
    u3 = u2 * u
    # quintic Hermite basis: value, first and second derivative at each end
    v = p0 + u * (m0 + u * 0.5 * a0)
    v += u3 * (10.0 * (p1 - p0) - 6.0 * m0 - 4.0 * m1 - 1.5 * a0 + 0.5 * a1)
    v += u3 * u * (-15.0 * (p1 - p0) + 8.0 * m0 + 7.0 * m1 + 1.5 * a0 - a1)
    v += u3 * u2 * (6.0 * (p1 - p0) - 3.0 * m0 - 3.0 * m1 - 0.5 * a0 + 0.5 * a1)
    d = m0 + u * a0
    d += u2 * 3.0 * (10.0 * (p1 - p0) - 6.0 * m0 - 4.0 * m1 - 1.5 * a0 + 0.5 * a1)
    d += u3 * 4.0 * (-15.0 * (p1 - p0) + 8.0 * m0 + 7.0 * m1 + 1.5 * a0 - a1)
    d += u2 * u2 * 5.0 * (6.0 * (p1 - p0) - 3.0 * m0 - 3.0 * m1 - 0.5 * a0 + 0.5 * a1)
    return v, d / spacing


@numba.njit(cache=True, error_model="numpy", inline="always")
def road_sample(profile, spacing, distance):
    """:func:`road_sample_row` of a single profile (1-D; a strided one is copied)."""
    row = np.ascontiguousarray(profile).reshape((1, profile.shape[0]))
    return road_sample_row(row, 0, spacing, distance)


@numba.njit(cache=True, error_model="numpy")
def road_elevations(profiles, spacing, distances):
    """Elevation of row i of ``profiles`` at ``distances[i]`` (m)."""
    out = np.empty(distances.shape[0])
    for i in range(distances.shape[0]):
        out[i], _ = road_sample_row(profiles, i, spacing, distances[i])
    return out


@numba.njit(cache=True, error_model="numpy")
def blend_in(elevation, spacing, start, length):
    """Make a sampled road (row ``elevation``, m, on a grid of ``spacing`` m) start level at
    ``start`` (m) and rise into its own profile over ``length`` (m), in place: before the
    start the elevation is that at the start, z0; over the lead-in z0 + w(u) (z - z0), with
    u the fraction covered and w = 10u^3 - 15u^4 + 6u^5, whose first two derivatives vanish
    at both ends, so the road velocity and its rate start at zero and join the profile's
    smoothly."""
    z0, _ = road_sample(elevation, spacing, start)
    for j in range(elevation.shape[0]):
        u = (j * spacing - start) / length
        if u >= 1.0:
            break
        if u <= 0.0:
            elevation[j] = z0
        else:
            w = u * u * u * (10.0 + u * (6.0 * u - 15.0))
            elevation[j] = z0 + w * (elevation[j] - z0)


@dataclass(frozen=True)
class RoadProfile:
    """Elevation on a uniform distance grid: ``elevation_m[j]`` at ``j * spacing_m``."""

    spacing_m: float
    elevation_m: FloatArray
    description: dict = field(default_factory=dict)

    @property
    def length_m(self) -> float:
        return (self.elevation_m.shape[-1] - 1) * self.spacing_m

    @property
    def distance_m(self) -> FloatArray:
        return np.arange(self.elevation_m.shape[-1]) * self.spacing_m

    def blended_in(self, start_m: float, length_m: float) -> RoadProfile:
        """A copy that starts level at ``start_m`` and blends into this profile over
        ``length_m`` (m; :func:`blend_in`), as the simulator drives it."""
        elevation = np.array(self.elevation_m, dtype=np.float64)
        blend_in(elevation, self.spacing_m, float(start_m), float(length_m))
        return RoadProfile(self.spacing_m, elevation, self.description)

    def elevation_at(self, distance_m) -> FloatArray:
        """Elevation (m) at distances (m) inside the profile, interpolated as the simulator
        does (:func:`road_sample`); always a 1-D array."""
        d = np.atleast_1d(np.asarray(distance_m, dtype=np.float64))
        if not np.all(np.isfinite(d)) or np.any((d < 0) | (d > self.length_m)):
            raise ValueError(f"distance outside the road profile [0, {self.length_m:.6g}] m")
        out = np.empty(d.size)
        for k, distance in enumerate(d):
            out[k], _ = road_sample(self.elevation_m, self.spacing_m, distance)
        return out


class IsoRoad(FrozenModel):
    """An ISO 8608 random road class with its waviness and spatial band."""

    kind: Literal["iso8608"] = "iso8608"
    road_class: RoadClass = Field("C", description="ISO 8608 class A..H (geometric-mean G_d(n0))")
    waviness: float = Field(2.0, gt=0, description="w, PSD slope exponent (ISO: 2)")
    n_min_cycles_per_m: float = Field(ISO_BAND[0], gt=0, description="lowest spatial frequency")
    n_max_cycles_per_m: float = Field(ISO_BAND[1], gt=0, description="highest spatial frequency")

    @model_validator(mode="after")
    def _band(self) -> IsoRoad:
        if self.n_max_cycles_per_m <= self.n_min_cycles_per_m:
            raise ValueError(
                f"n_max_cycles_per_m={self.n_max_cycles_per_m} must exceed "
                f"n_min_cycles_per_m={self.n_min_cycles_per_m}"
            )
        return self

    @property
    def gd_n0_m3(self) -> float:
        """G_d(n0) (m^3) of the class."""
        return class_gd_n0(self.road_class)

    @property
    def default_spacing_m(self) -> float:
        """Ten samples per shortest wavelength (m)."""
        return 0.1 / self.n_max_cycles_per_m

    def psd(self, n_cycles_per_m) -> FloatArray:
        """One-sided displacement PSD G_d(n) (m^3) inside the band, zero outside."""
        n = np.asarray(n_cycles_per_m, dtype=np.float64)
        inside = (n >= self.n_min_cycles_per_m) & (n <= self.n_max_cycles_per_m)
        safe = np.where(inside, n, REFERENCE_SPATIAL_FREQUENCY)
        shape = pm.pow_positive(safe / REFERENCE_SPATIAL_FREQUENCY, -self.waviness)
        return np.where(inside, self.gd_n0_m3 * shape, 0.0)

    def band_variance_m2(self) -> float:
        """Elevation variance (m^2) of the band: the integral of G_d over it."""
        n0, w = REFERENCE_SPATIAL_FREQUENCY, self.waviness
        lo, hi = self.n_min_cycles_per_m, self.n_max_cycles_per_m
        if w == 1.0:
            return self.gd_n0_m3 * n0 * pm.log(hi / lo)
        power = pm.pow_positive
        return self.gd_n0_m3 * power(n0, w) * (power(hi, 1 - w) - power(lo, 1 - w)) / (1 - w)

    def sample_count(self, length_m: float, spacing_m: float | None = None) -> int:
        """Samples of a realization of ``length_m``: a period of the power-of-two FFT length
        that covers it with a sample to spare, and the closing sample."""
        ds = self.default_spacing_m if spacing_m is None else spacing_m
        _check_grid(length_m, ds)
        return _fft_points(length_m, ds) + 1

    def profile(
        self, length_m: float, rng: np.random.Generator, spacing_m: float | None = None
    ) -> RoadProfile:
        """One realization of at least ``length_m`` metres (seeded by ``rng``); refused
        before any allocation when it would need more than ``limits.MAX_ROAD_SAMPLES``.
        Its bits are the same on every host (:mod:`regen_suspension.numerics.portable_fft`)."""
        ds = self.default_spacing_m if spacing_m is None else spacing_m
        _check_grid(length_m, ds)
        if ds > 0.5 / self.n_max_cycles_per_m:
            raise ValueError(
                f"spacing_m={ds} cannot represent n_max_cycles_per_m={self.n_max_cycles_per_m} "
                f"(Nyquist needs spacing <= {0.5 / self.n_max_cycles_per_m:.4g} m)"
            )
        points = _fft_points(length_m, ds)
        check_road_samples(points + 1, length_m, ds)
        # The result's memory is the only buffer: the N/2 + 1 phases are drawn into its upper
        # half, the spectrum written over its lower half (each bin after its phase is read),
        # the transform done in place.
        elevation = np.empty(points + 1)
        half = points // 2
        # uniform(0, 2π) draws 0 + 2π u from the stream that random() fills with u
        rng.random(out=elevation[half:])
        nyquist = _spectrum_in_place(
            elevation, points, ds, self.gd_n0_m3, self.waviness,
            self.n_min_cycles_per_m, self.n_max_cycles_per_m,
        )  # fmt: skip
        irfft_in_place(elevation[:points], nyquist)
        elevation[points] = elevation[0]  # close the period: length = points ds
        return RoadProfile(ds, elevation, self.model_dump(mode="json"))


@numba.njit(cache=True, error_model="numpy")
def _spectrum_in_place(buffer, points, ds, gd_n0, waviness, n_min, n_max):
    """The one-sided spectrum ``X_k = 0.5 N sqrt(2 G_d(n_k) Δn) e^{i φ_k}`` of a realization,
    n_k = k / (N ds), Δn = 1 / (N ds), written as complex pairs over ``buffer[:N]`` whose
    upper half ``buffer[N/2:]`` holds the phases' uniforms u_k (φ_k = 2π u_k): bin k takes
    floats 2k and 2k + 1, whose uniforms were those of bins 2k - N/2 and 2k + 1 - N/2,
    already used. Returns Re X_{N/2} (the Nyquist bin, outside the band)."""
    half = points // 2
    dn = 1.0 / (points * ds)
    nyquist_n = half * dn
    nyquist = 0.0
    if n_min <= nyquist_n <= n_max:
        nyquist = _bin_amplitude(nyquist_n, dn, points, gd_n0, waviness) * pm.cos(
            2.0 * pm.PI * buffer[points]
        )
    for k in range(half):
        u = buffer[half + k]
        n = k * dn
        re = im = 0.0
        if k > 0 and n_min <= n <= n_max:
            amplitude = _bin_amplitude(n, dn, points, gd_n0, waviness)
            s, c = pm.sincos(2.0 * pm.PI * u)
            re, im = amplitude * c, amplitude * s
        buffer[2 * k] = re
        buffer[2 * k + 1] = im
    return nyquist


@numba.njit(cache=True, error_model="numpy", inline="always")
def _bin_amplitude(n, dn, points, gd_n0, waviness):
    """0.5 N sqrt(2 G_d(n) Δn) with G_d(n) = G_d(n0) (n / n0)^-w."""
    g = gd_n0 * pm.pow_positive(n / REFERENCE_SPATIAL_FREQUENCY, -waviness)
    return 0.5 * points * math.sqrt(2.0 * g * dn)


class SineRoad(FrozenModel):
    """A sinusoidal road ``A sin(2π s / λ)`` (m)."""

    kind: Literal["sine"] = "sine"
    amplitude_m: float = Field(0.01, gt=0)
    wavelength_m: float = Field(10.0, gt=0)

    def profile(self, length_m: float, spacing_m: float = 0.01) -> RoadProfile:
        s = _grid(length_m, spacing_m)
        z = self.amplitude_m * pm.sin(2 * np.pi * s / self.wavelength_m)
        return RoadProfile(spacing_m, z, self.model_dump(mode="json"))


class BumpRoad(FrozenModel):
    """A raised-cosine speed bump (height > 0) or pothole (``kind: pothole``, a dip) of
    ``length_m`` starting at ``position_m`` on an otherwise flat road."""

    kind: Literal["speed_bump", "pothole"] = "speed_bump"
    height_m: float = Field(0.08, gt=0, description="bump height or pothole depth (m)")
    length_m: float = Field(0.5, gt=0, description="length along the road (m)")
    position_m: float = Field(5.0, ge=0, description="where it starts (m)")

    def profile(self, length_m: float, spacing_m: float = 0.01) -> RoadProfile:
        s = _grid(length_m, spacing_m)
        local = (s - self.position_m) / self.length_m
        inside = (local >= 0) & (local <= 1)
        z = np.where(inside, 0.5 * self.height_m * (1 - pm.cos(2 * np.pi * local)), 0.0)
        sign = -1.0 if self.kind == "pothole" else 1.0
        return RoadProfile(spacing_m, sign * z, self.model_dump(mode="json"))


class StepRoad(FrozenModel):
    """A step of ``height_m`` (negative: a drop) at ``position_m``, rising as a half cosine
    over ``rise_length_m`` (a true step has an infinite slope, which no tyre sees, and a
    corner would be integrated with an error that no step size removes)."""

    kind: Literal["step"] = "step"
    height_m: float = Field(0.05)
    position_m: float = Field(5.0, ge=0)
    rise_length_m: float = Field(0.02, gt=0)

    @field_validator("height_m")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("height_m must be non-zero")
        return value

    def profile(self, length_m: float, spacing_m: float = 0.01) -> RoadProfile:
        s = _grid(length_m, spacing_m)
        rise = np.clip((s - self.position_m) / self.rise_length_m, 0.0, 1.0)
        ramp = 0.5 * (1.0 - pm.cos(np.pi * rise))  # smooth: no corner for the tyre to hit
        return RoadProfile(spacing_m, self.height_m * ramp, self.model_dump(mode="json"))


class MeasuredRoad(FrozenModel):
    """A measured profile from a CSV file of ``distance_m, elevation_m`` rows (a header row
    is allowed; ``#`` starts a comment). Resampled linearly onto the simulation grid."""

    kind: Literal["measured"] = "measured"
    path: Path

    def read(self) -> tuple[FloatArray, FloatArray]:
        """(distance m, elevation m), validated; errors name the file and line."""
        return read_profile_csv(self.path)

    def profile(self, length_m: float, spacing_m: float = 0.01) -> RoadProfile:
        distance, elevation = self.read()
        if length_m > distance[-1] - distance[0]:
            raise ValueError(
                f"{self.path}: the profile covers {distance[-1] - distance[0]:.6g} m, "
                f"less than the {length_m:.6g} m needed"
            )
        s = _grid(length_m, spacing_m)
        z = np.interp(s + distance[0], distance, elevation)
        return RoadProfile(spacing_m, z, {"kind": "measured", "path": str(self.path)})


def read_profile_csv(path: Path) -> tuple[FloatArray, FloatArray]:
    """Read ``distance_m, elevation_m`` rows; raise ValueError naming the line of bad input."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ValueError(f"cannot read road profile {path}: {error.strerror}") from error
    distance, elevation = [], []
    for line_no, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        if len(row) != 2:
            raise ValueError(
                f"{path}:{line_no}: expected 2 columns (distance_m, elevation_m), got {len(row)}"
            )
        try:
            d, z = float(row[0]), float(row[1])
        except ValueError:
            if not distance and line_no == _first_content_line(text):
                continue  # a header row
            raise ValueError(f"{path}:{line_no}: not a number: {','.join(row)!r}") from None
        if not (math.isfinite(d) and math.isfinite(z)):
            raise ValueError(f"{path}:{line_no}: NaN or infinite value: {','.join(row)!r}")
        if distance and d <= distance[-1]:
            raise ValueError(
                f"{path}:{line_no}: distance {d} does not increase (previous {distance[-1]})"
            )
        distance.append(d)
        elevation.append(z)
    if len(distance) < 2:
        raise ValueError(f"{path}: a road profile needs at least 2 data rows")
    return np.asarray(distance), np.asarray(elevation)


def _first_content_line(text: str) -> int:
    for line_no, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            return line_no
    return 0


def _check_grid(length_m: float, spacing_m: float) -> None:
    if not (math.isfinite(length_m) and length_m > 0):
        raise ValueError(f"road length_m must be finite and > 0; got {length_m}")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"road spacing_m must be finite and > 0; got {spacing_m}")
    # the sample count must be computable before it is checked against the memory limit
    if not math.isfinite(length_m / spacing_m):
        raise ValueError(f"road length_m={length_m} is not finite in samples of {spacing_m} m")


def _fft_points(length_m: float, spacing_m: float) -> int:
    """The realization's FFT length, its period in samples: the power of two (>= 4) that
    covers ``length_m`` with a sample to spare (it fixes every value)."""
    needed = math.ceil(length_m / spacing_m) + 1
    return max(4, 1 << (needed - 1).bit_length())


def _grid(length_m: float, spacing_m: float) -> FloatArray:
    _check_grid(length_m, spacing_m)
    samples = math.ceil(length_m / spacing_m) + 1
    check_road_samples(samples, length_m, spacing_m)
    return np.arange(samples) * spacing_m


def estimate_psd(profile: RoadProfile, segment_m: float = 200.0) -> tuple[FloatArray, FloatArray]:
    """Welch estimate of the one-sided displacement PSD: (n cycles/m, G_d m^3)."""
    from scipy.signal import welch

    per_segment = min(int(segment_m / profile.spacing_m), profile.elevation_m.shape[-1])
    n, g = welch(
        profile.elevation_m, fs=1.0 / profile.spacing_m, nperseg=per_segment, detrend="constant"
    )
    return n, g


def estimate_class(profile: RoadProfile, waviness: float = 2.0) -> tuple[str, float]:
    """Fit G_d(n0) with fixed waviness over the ISO band (mean of the Welch PSD scaled by
    ``(n/n0)^w``) and classify it. Returns (class, G_d(n0) m^3)."""
    n, g = estimate_psd(profile)
    lo, hi = ISO_BAND
    band = (n >= lo) & (n <= min(hi, 0.5 / profile.spacing_m)) & (g > 0)
    if band.sum() < 3:
        raise ValueError("profile too short or too coarse to classify over the ISO band")
    scaled = g[band] * (n[band] / REFERENCE_SPATIAL_FREQUENCY) ** waviness
    gd_n0 = float(np.mean(scaled))
    return classify(gd_n0), gd_n0
