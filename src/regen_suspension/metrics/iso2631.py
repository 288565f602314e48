"""ISO 2631-1 whole-body vibration: the W_k frequency weighting, a_w, VDV, crest factor.

W_k (vertical, seated) is the product of four analog sections (ISO 2631-1:1997, Annex A):

    band limiting  H_h = s^2 / (s^2 + ω1 s / Q1 + ω1^2)          f1 = 0.4 Hz, Q1 = 1/√2
                   H_l = ω2^2 / (s^2 + ω2 s / Q2 + ω2^2)         f2 = 100 Hz, Q2 = 1/√2
    a-v transition H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s^2/ω4^2)  f3 = f4 = 12.5 Hz, Q4 = 0.63
    upward step    H_s = (1 + s/(Q5 ω5) + s^2/ω5^2) / (1 + s/(Q6 ω6) + s^2/ω6^2) (ω5/ω6)^2
                       = (s^2 + ω5 s/Q5 + ω5^2) / (s^2 + ω6 s/Q6 + ω6^2)
                                                  f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91

This module holds the one W_k implementation of the project: the analog cascade is
discretised exactly for a sample-and-hold input (zero-order hold) at the sampling rate, mode by
mode from its poles and residues, with the portable functions (the same bits on every host).
:class:`WkFilter` streams it over a batch; the simulator runs the same matrices with
:func:`filter_step` inside its kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from ..numerics import portable_math as pm

WK_CORNERS = {
    "f1": 0.4, "q1": 1 / math.sqrt(2), "f2": 100.0, "q2": 1 / math.sqrt(2),
    "f3": 12.5, "f4": 12.5, "q4": 0.63, "f5": 2.37, "q5": 0.91, "f6": 3.35, "q6": 0.91,
}  # fmt: skip

#: ISO 2631-1 Table 3, W_k x 1000 at the one-third-octave centre frequencies (Hz).
WK_TABLE = {
    0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631,
    3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902, 16.0: 768,
    20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186, 80.0: 132,
}  # fmt: skip

#: ISO 2631-1 Annex C comfort bands for a_w (m/s^2), lower bound of each.
COMFORT_BANDS = (
    (0.0, "not uncomfortable"),
    (0.315, "a little uncomfortable"),
    (0.5, "fairly uncomfortable"),
    (0.8, "uncomfortable"),
    (1.25, "very uncomfortable"),
    (2.0, "extremely uncomfortable"),
)


def _sections() -> list[tuple[list[float], list[float]]]:
    c = WK_CORNERS
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * c[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    return [
        ([1.0, 0.0, 0.0], [1.0, w1 / c["q1"], w1 * w1]),
        ([w2 * w2], [1.0, w2 / c["q2"], w2 * w2]),
        ([w4 * w4 / w3, w4 * w4], [1.0, w4 / c["q4"], w4 * w4]),
        ([1.0, w5 / c["q5"], w5 * w5], [1.0, w6 / c["q6"], w6 * w6]),
    ]


def wk_analog(frequency_hz: ArrayLike) -> np.ndarray:
    """Complex analog W_k at frequencies (Hz)."""
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=np.float64)
    response = np.ones_like(s)
    for num, den in _sections():
        response = response * np.polyval(num, s) / np.polyval(den, s)
    return response


@dataclass(frozen=True)
class DiscreteFilter:
    """x[k+1] = A x[k] + B u[k];  y[k] = C x[k] + D u[k] (one input, one output), with A in
    real modal form: 2x2 blocks ``blocks[j]`` on the diagonal (one per complex pole pair), so
    a sample costs a few dozen multiplications."""

    blocks: np.ndarray  # (n_pairs, 2, 2)
    b: np.ndarray  # (2 n_pairs,)
    c: np.ndarray  # (2 n_pairs,)
    d: float
    sample_rate_hz: float

    @property
    def order(self) -> int:
        return self.b.shape[0]


# Complex numbers as (re, im) pairs of floats, each operation written out: the design's bits
# then come from IEEE operations alone (a C library's complex routines may fuse or reorder).
def _mul(a, b):
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def _div(a, b):
    scale = b[0] * b[0] + b[1] * b[1]
    return ((a[0] * b[0] + a[1] * b[1]) / scale, (a[1] * b[0] - a[0] * b[1]) / scale)


def _polyval(coefficients, s):
    """The polynomial (highest power first) at the complex s."""
    acc = (0.0, 0.0)
    for c in coefficients:
        acc = _mul(acc, s)
        acc = (acc[0] + c, acc[1])
    return acc


def _upper_pole(den):
    """The pole of s^2 + a1 s + a0 in the upper half-plane (complex pairs only)."""
    _, a1, a0 = den
    disc = a0 - 0.25 * a1 * a1
    if not disc > 0.0:
        raise ValueError("the W_k design expects complex pole pairs only")
    return (-0.5 * a1, math.sqrt(disc))


def _phi1(w):
    """(e^w - 1) / w of a complex w: its series near 0, where the quotient cancels."""
    if w[0] * w[0] + w[1] * w[1] < 0.25:
        total, term = (0.0, 0.0), (1.0, 0.0)  # w^j / (j + 1)!
        for j in range(30):
            total = (total[0] + term[0], total[1] + term[1])
            term = _mul(term, w)
            term = (term[0] / (j + 2), term[1] / (j + 2))
        return total
    sin, cos = pm.sincos(w[1])
    growth = pm.exp(w[0])
    return _div((growth * cos - 1.0, growth * sin), w)


def _modal_zoh(sections, dt):
    """The cascade's exact zero-order-hold discretisation in real modal form, from its
    partial fractions W(s) = sum r/(s - p) + conj: the residue at a pole p of section k is
    N_k(p) / (p - conj p) times the other sections at p; the mode x' = p x + u, y = r x
    holds to x[n+1] = e^{p dt} x[n] + dt phi1(p dt) u[n], whose real and imaginary parts
    are the block's two states (output 2 Re(r x))."""
    blocks, b, c = [], [], []
    for k, (num_k, den_k) in enumerate(sections):
        p = _upper_pole(den_k)
        residue = _div(_polyval(num_k, p), (0.0, 2.0 * p[1]))
        for m, (num, den) in enumerate(sections):
            if m != k:
                residue = _mul(residue, _div(_polyval(num, p), _polyval(den, p)))
        sin, cos = pm.sincos(p[1] * dt)
        growth = pm.exp(p[0] * dt)
        z = (growth * cos, growth * sin)
        g = _phi1((p[0] * dt, p[1] * dt))
        blocks.append([[z[0], -z[1]], [z[1], z[0]]])
        b += [dt * g[0], dt * g[1]]
        c += [2.0 * residue[0], -2.0 * residue[1]]
    return np.array(blocks), np.array(b), np.array(c)


#: complex pole pairs of the W_k cascade (band limits and weighting): its order is twice that,
#: fixed, which lets the kernel's W_k pass unroll the blocks and vectorize across the cars
WK_PAIRS = 4


def wk_discrete(sample_rate_hz: float) -> DiscreteFilter:
    """W_k discretised with a zero-order hold at ``sample_rate_hz``: exactly, in modal form,
    from the analog sections' poles and residues (``docs/physics.md`` §7), with the same bits
    on every host (no LAPACK: its kernels depend on the CPU)."""
    if not sample_rate_hz >= 400.0:
        raise ValueError(
            f"sample_rate_hz={sample_rate_hz}: W_k extends to 100 Hz and needs >= 400 Hz"
        )
    blocks, b, c = _modal_zoh(_sections(), 1.0 / sample_rate_hz)
    assert blocks.shape == (WK_PAIRS, 2, 2)  # one pole pair per section
    # strictly proper (numerator degree 5, denominator 8): no feedthrough
    return DiscreteFilter(blocks, b, c, 0.0, float(sample_rate_hz))


@numba.njit(cache=True, error_model="numpy", inline="always")
def filter_step(blocks, b, c, d, state, ch, u):
    """Advance channel ``ch`` (row of ``state``) by one sample in place; return the output for
    input ``u``. The row is indexed in place: a view would count references (atomic updates)
    at every sample of every car in the kernel."""
    y = d * u
    for j in range(blocks.shape[0]):
        z0 = state[ch, 2 * j]
        z1 = state[ch, 2 * j + 1]
        y += c[2 * j] * z0 + c[2 * j + 1] * z1
        state[ch, 2 * j] = blocks[j, 0, 0] * z0 + blocks[j, 0, 1] * z1 + b[2 * j] * u
        state[ch, 2 * j + 1] = blocks[j, 1, 0] * z0 + blocks[j, 1, 1] * z1 + b[2 * j + 1] * u
    return y


@numba.njit(cache=True, error_model="numpy")
def _filter_block(blocks, b, c, d, state, x, out):
    for ch in range(x.shape[0]):
        for k in range(x.shape[1]):
            out[ch, k] = filter_step(blocks, b, c, d, state, ch, x[ch, k])


class WkFilter:
    """Streaming, batched W_k: ``process(x)`` for ``x`` of shape (channels, samples) keeps its
    state between calls, so a signal may be fed in blocks of any length."""

    def __init__(self, sample_rate_hz: float, channels: int = 1) -> None:
        self.design = wk_discrete(sample_rate_hz)
        self.state = np.zeros((channels, self.design.order))

    def reset(self) -> None:
        self.state[:] = 0.0

    def process(self, x: ArrayLike) -> np.ndarray:
        block = np.atleast_2d(np.asarray(x, dtype=np.float64))
        if block.shape[0] != self.state.shape[0]:
            raise ValueError(f"expected {self.state.shape[0]} channels, got {block.shape[0]}")
        if not np.all(np.isfinite(block)):
            raise ValueError("W_k input must be finite")
        out = np.empty_like(block)
        f = self.design
        _filter_block(f.blocks, f.b, f.c, f.d, self.state, block, out)
        return out


def weighted_acceleration(acceleration_m_s2: ArrayLike, sample_rate_hz: float) -> np.ndarray:
    """W_k-weighted acceleration (m/s^2) of signals (..., samples), filter starting at rest."""
    x = np.asarray(acceleration_m_s2, dtype=np.float64)
    flat = x.reshape(-1, x.shape[-1])
    return WkFilter(sample_rate_hz, flat.shape[0]).process(flat).reshape(x.shape)


def rms(x: ArrayLike) -> np.ndarray:
    """Root mean square over the last axis."""
    x = np.asarray(x, dtype=np.float64)
    return np.sqrt(np.mean(x * x, axis=-1))


def vibration_dose_value(weighted_m_s2: ArrayLike, sample_rate_hz: float) -> np.ndarray:
    """VDV = (∫ a_w^4 dt)^(1/4) (m/s^1.75) over the last axis."""
    a = np.asarray(weighted_m_s2, dtype=np.float64)
    return np.sqrt(np.sqrt(np.sum(a * a * (a * a), axis=-1) / sample_rate_hz))


def crest_factor(weighted_m_s2: ArrayLike) -> np.ndarray:
    """max |a_w| / a_w,rms over the last axis (ISO 2631-1 6.2.1: basic method if <= 9)."""
    a = np.asarray(weighted_m_s2, dtype=np.float64)
    return np.max(np.abs(a), axis=-1) / rms(a)


def comfort_band(a_w_m_s2: float) -> str:
    """ISO 2631-1 Annex C reaction for a weighted RMS acceleration (bands overlap; the
    highest band whose lower bound is reached is returned)."""
    label = COMFORT_BANDS[0][1]
    for lower, name in COMFORT_BANDS:
        if a_w_m_s2 >= lower:
            label = name
    return label
