"""ISO 2631-1 whole-body vibration: the W_k frequency weighting, a_w, VDV, crest factor.

W_k (vertical, seated) is the product of four analog sections (ISO 2631-1:1997, Annex A):

    band limiting  H_h = s^2 / (s^2 + ω1 s / Q1 + ω1^2)          f1 = 0.4 Hz, Q1 = 1/√2
                   H_l = ω2^2 / (s^2 + ω2 s / Q2 + ω2^2)         f2 = 100 Hz, Q2 = 1/√2
    a-v transition H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s^2/ω4^2)  f3 = f4 = 12.5 Hz, Q4 = 0.63
    upward step    H_s = (1 + s/(Q5 ω5) + s^2/ω5^2) / (1 + s/(Q6 ω6) + s^2/ω6^2) (ω5/ω6)^2
                       = (s^2 + ω5 s/Q5 + ω5^2) / (s^2 + ω6 s/Q6 + ω6^2)
                                                  f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91

This module holds the one W_k implementation of the project: the analog cascade is put in
state space section by section (well conditioned) and discretised exactly for a sample-and-hold
input (zero-order hold) at the sampling rate. :class:`WkFilter` streams it over a batch; the
simulator runs the same matrices with :func:`filter_step` inside its kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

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
        ([1.0, 0.0, 0.0], [1.0, w1 / c["q1"], w1**2]),
        ([w2**2], [1.0, w2 / c["q2"], w2**2]),
        ([w4**2 / w3, w4**2], [1.0, w4 / c["q4"], w4**2]),
        ([1.0, w5 / c["q5"], w5**2], [1.0, w6 / c["q6"], w6**2]),
    ]


def wk_analog(frequency_hz: ArrayLike) -> np.ndarray:
    """Complex analog W_k at frequencies (Hz)."""
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=np.float64)
    response = np.ones_like(s)
    for num, den in _sections():
        response = response * np.polyval(num, s) / np.polyval(den, s)
    return response


def _cascade_state_space() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Series connection of the four sections' state spaces (analog)."""
    from scipy.signal import tf2ss

    a = np.zeros((0, 0))
    b = np.zeros((0, 1))
    c = np.zeros((1, 0))
    d = 1.0
    for num, den in _sections():
        a2, b2, c2, d2 = tf2ss(num, den)
        d2 = float(d2[0, 0])
        n1, n2 = a.shape[0], a2.shape[0]
        # x1' = a x1 + b u ; y1 = c x1 + d u ; x2' = a2 x2 + b2 y1 ; y = c2 x2 + d2 y1
        a_new = np.zeros((n1 + n2, n1 + n2))
        a_new[:n1, :n1] = a
        a_new[n1:, :n1] = b2 @ c
        a_new[n1:, n1:] = a2
        b_new = np.vstack([b, b2 * d])
        c_new = np.hstack([d2 * c, c2])
        a, b, c, d = a_new, b_new, c_new, d2 * d
    return a, b, c, d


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


def _modal_form(a, b, c):
    """Similarity transform to real 2x2 blocks: for λ = α + iβ with eigenvector v_r + i v_i,
    ``A [v_r v_i] = [v_r v_i] [[α, β], [-β, α]]``."""
    eigenvalues, vectors = np.linalg.eig(a)
    if np.any(np.abs(eigenvalues.imag) < 1e-12):
        raise ValueError("modal form expects complex pole pairs only")
    keep = eigenvalues.imag > 0
    columns, blocks = [], []
    for lam, v in zip(eigenvalues[keep], vectors[:, keep].T, strict=True):
        columns += [v.real, v.imag]
        blocks.append([[lam.real, lam.imag], [-lam.imag, lam.real]])
    t = np.column_stack(columns)
    return np.array(blocks), np.linalg.solve(t, b), c @ t


#: complex pole pairs of the W_k cascade (band limits and weighting): its order is twice that,
#: fixed, which lets the kernel's W_k pass unroll the blocks and vectorize across the cars
WK_PAIRS = 4


def wk_discrete(sample_rate_hz: float) -> DiscreteFilter:
    """W_k discretised with a zero-order hold at ``sample_rate_hz``."""
    from scipy.signal import cont2discrete

    if not sample_rate_hz >= 400.0:
        raise ValueError(
            f"sample_rate_hz={sample_rate_hz}: W_k extends to 100 Hz and needs >= 400 Hz"
        )
    a, b, c, d = _cascade_state_space()
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.array([[d]])), 1.0 / sample_rate_hz, "zoh")
    blocks, b_modal, c_modal = _modal_form(ad, bd[:, 0], cd[0])
    assert blocks.shape == (WK_PAIRS, 2, 2)  # the cascade's, whatever the sample rate
    return DiscreteFilter(
        np.ascontiguousarray(blocks), np.ascontiguousarray(b_modal),
        np.ascontiguousarray(c_modal), float(dd[0, 0]), float(sample_rate_hz),
    )  # fmt: skip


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
    return (np.sum(a**4, axis=-1) / sample_rate_hz) ** 0.25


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
