"""A real inverse FFT whose bits are the same on every host (power-of-two lengths).

numpy's and scipy's pocketfft compute their twiddle factors with the C library's ``sin`` and
``cos``, whose last bits depend on the host (``portable_math``); this transform takes them from
:func:`portable_math.sincos` and combines them in a fixed order (radix 2, decimation in time),
compiled without FMA contraction. Its convention is numpy's ``irfft`` (the ``1/n`` on the
inverse), and it works in place: the one-sided spectrum X[0 .. n/2 - 1] lies as complex
numbers in the memory of the ``n`` real outputs, X[n/2] (the Nyquist bin, real) beside it,
so a road of ``n`` samples needs ``8 n`` bytes and no temporary.

Derivation (``docs/physics.md`` §6): with M = n/2, the even and odd samples e[m] = x[2m],
o[m] = x[2m+1] are the real and imaginary parts of z = IFFT_M(Z), where

    Z[k] = E[k] + i O[k],   E[k] = (X[k] + conj X[M-k]) / 2,
    O[k] = (X[k] - conj X[M-k]) e^{2 pi i k / n} / 2                     (k = 0 .. M-1).
"""

from __future__ import annotations

import numba
import numpy as np

from . import portable_math as pm

_JIT = {"cache": True, "error_model": "numpy"}

#: tables up to this length are kept (an episode's road length; longer ones are rebuilt per
#: call, so that a long road's table does not outlive it)
CACHED_TWIDDLES_MAX = 1 << 19
_TWIDDLES: dict[int, np.ndarray] = {}


@numba.njit(**_JIT)
def _fill_twiddles(n, out):
    """out[j] = e^{2 pi i j / n} for j <= n/4 (the first quadrant; the transform rotates it
    for the second), each from an angle folded into [0, pi/4], where j/n is exact."""
    for j in range(n // 4 + 1):
        eighths = 8 * j  # 2 pi j / n = (pi/4) (8j / n); octant 0 or 1 (2 at j = n/4)
        if eighths <= n:
            s, c = pm.sincos(pm.PIO4 * (eighths / n))
            out[j] = complex(c, s)
        else:  # pi/4 < angle <= pi/2: cos and sin of its complement
            s, c = pm.sincos(pm.PIO4 * ((2 * n - eighths) / n))
            out[j] = complex(s, c)


def twiddles(n: int) -> np.ndarray:
    """e^{2 pi i j / n} for j = 0 .. n/4 (cached per length up to CACHED_TWIDDLES_MAX)."""
    table = _TWIDDLES.get(n)
    if table is None:
        table = np.empty(n // 4 + 1, dtype=np.complex128)
        _fill_twiddles(n, table)
        if n <= CACHED_TWIDDLES_MAX:
            _TWIDDLES[n] = table
    return table


@numba.njit(inline="always", **_JIT)
def _root(quadrant, j):
    """e^{2 pi i j / n} for j < n/2 from the first quadrant's table (n = 4 (size - 1))."""
    quarter = quadrant.size - 1
    if j <= quarter:
        return quadrant[j]
    w = quadrant[j - quarter]  # times i: a quarter turn further
    return complex(-w.imag, w.real)


@numba.njit(**_JIT)
def _inverse_in_place(z, quadrant):
    """z <- IFFT(z) without the 1/M (M = z.size a power of two); the roots of unity of
    2M from their first quadrant."""
    m = z.size
    j = 0  # bit reversal
    for i in range(1, m):
        bit = m >> 1
        while j & bit:
            j ^= bit
            bit >>= 1
        j |= bit
        if i < j:
            z[i], z[j] = z[j], z[i]
    length = 2
    while length <= m:
        half = length // 2
        stride = 2 * m // length  # e^{2 pi i t / length} = root(t * stride) of 2M
        split = min(half, (quadrant.size - 1) // stride + 1)  # t below: in the table
        for start in range(0, m, length):
            for t in range(split):
                _butterfly(z, start + t, half, quadrant[t * stride])
            for t in range(split, half):
                w = quadrant[t * stride - (quadrant.size - 1)]  # times i: a quarter turn on
                _butterfly(z, start + t, half, complex(-w.imag, w.real))
        length *= 2


@numba.njit(inline="always", **_JIT)
def _butterfly(z, i, half, w):
    """(z[i], z[i + half]) <- (a + b w, a - b w), the product written out for its order."""
    a = z[i]
    b = z[i + half]
    bw_r = b.real * w.real - b.imag * w.imag
    bw_i = b.real * w.imag + b.imag * w.real
    z[i] = complex(a.real + bw_r, a.imag + bw_i)
    z[i + half] = complex(a.real - bw_r, a.imag - bw_i)


@numba.njit(inline="always", **_JIT)
def _unfold(a, b, w):
    """Z = E + i O of X[k] = a and X[M - k] = b, with w = e^{2 pi i k / n}."""
    er = 0.5 * (a.real + b.real)  # E = (a + conj b) / 2
    ei = 0.5 * (a.imag - b.imag)
    dr = 0.5 * (a.real - b.real)  # (a - conj b) / 2
    di = 0.5 * (a.imag + b.imag)
    o_r = dr * w.real - di * w.imag  # O = d w
    o_i = dr * w.imag + di * w.real
    return complex(er - o_i, ei + o_r)


@numba.njit(**_JIT)
def _irfft_in_place(buffer, nyquist, quadrant):
    """buffer: n floats holding X[0 .. M-1] as complex pairs, nyquist = Re X[M] -> the n
    real samples of irfft(X)."""
    n = buffer.size
    m = n // 2
    x = buffer.view(np.complex128)
    x[0] = _unfold(complex(x[0].real, 0.0), complex(nyquist, 0.0), _root(quadrant, 0))
    for k in range(1, m // 2 + 1):  # the pairs (k, M - k); k = M/2 pairs with itself
        a = x[k]
        b = x[m - k]
        x[k] = _unfold(a, b, _root(quadrant, k))
        if k < m - k:
            x[m - k] = _unfold(b, a, _root(quadrant, m - k))
    _inverse_in_place(x, quadrant)
    scale = 1.0 / m
    for i in range(n):
        buffer[i] *= scale


def irfft_in_place(buffer: np.ndarray, nyquist: float) -> None:
    """numpy's ``irfft`` of the spectrum X (X[k] in ``buffer.view(complex)[k]`` for
    k < n/2, ``nyquist`` = Re X[n/2]; imaginary parts of X[0] and X[n/2] ignored) into the
    same ``n`` floats. n must be a power of two >= 4; buffer C-contiguous float64."""
    n = buffer.size
    if n < 4 or n & (n - 1):
        raise ValueError(f"irfft_in_place needs a power-of-two length >= 4; got {n}")
    if buffer.dtype != np.float64 or not buffer.flags.c_contiguous:
        raise ValueError("irfft_in_place needs a C-contiguous float64 buffer")
    _irfft_in_place(buffer, float(nyquist), twiddles(n))


def irfft(spectrum: np.ndarray, n: int) -> np.ndarray:
    """numpy's ``irfft(spectrum, n)`` for a power-of-two ``n`` and ``n/2 + 1`` bins."""
    spectrum = np.asarray(spectrum, dtype=np.complex128)
    if spectrum.shape != (n // 2 + 1,):
        raise ValueError(f"irfft of length {n} needs {n // 2 + 1} bins; got {spectrum.shape}")
    out = np.empty(n)
    out.view(np.complex128)[:] = spectrum[: n // 2]
    irfft_in_place(out, spectrum[n // 2].real)
    return out
