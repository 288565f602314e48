"""Elementary functions whose bits are the same on every host.

The C library's ``exp``, ``sin``, ``tanh``... and numpy's ufuncs are not one function: glibc
picks an FMA build or a plain one by the CPU (``ifunc``), numpy picks AVX-512, AVX2 or baseline
loops at run time, and other systems ship other libraries. Each is accurate to about an ulp,
but not the same ulp: measured on one AMD EPYC, ``math.exp`` and ``np.tanh`` over 2e5 inputs
change bits when glibc's FMA variant or numpy's X86_V3 loops are switched off. One last bit
on a road or a damping grows into a different a_w where the car hits its end stops
(``docs/reproducibility.md``).

So every transcendental function on the path from a seed to a metric is computed here, with
nothing but IEEE-754 double operations that every conforming machine rounds alike (``+ - * /``,
``sqrt``, comparisons, exact scalings by powers of two) in a fixed order. numba compiles
these without contracting ``a * b + c`` into an FMA (it sets no fast-math flags) and LLVM only
vectorizes them without reassociating, so a compiled call, a vectorized pass and the plain
Python function give the same bits (``tests/numerics/test_portable_math.py`` holds them to it,
and to mpmath: 1 ulp for most, ``tanh`` 2 and ``acos`` 3).

Use: ``portable_math.exp(x)`` with a float (plain Python, no compilation) or an array (one
compiled loop); from compiled code, the same name is inlined as scalar arithmetic.

The algorithms are the classic ones (Cody & Waite's reductions, the fdlibm forms of the
polynomial cores) with series coefficients derived exactly below (Bernoulli numbers,
``Fraction``), not copied tables; the constants ln 2 and pi are split from their decimal
expansions. Domains: ``sin``/``cos`` need ``|x| < 2^20 pi/2`` (NaN beyond; the project uses
them on angles and phases), the others take every double.
"""

from __future__ import annotations

import math
import types as python_types
import warnings
from fractions import Fraction

import numba
import numpy as np
from numba import types
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import overload

# --------------------------------------------------------------------------------------------
# Constants, derived exactly (Fraction arithmetic and correctly rounded float conversion)
# --------------------------------------------------------------------------------------------

_PI = Fraction("3.14159265358979323846264338327950288419716939937510582097494459230781640628620")
_LN2 = Fraction("0.693147180559945309417232121458176568075500134360255254120680009493393621969")


def _to_bits(value: Fraction, bits: int) -> float:
    """``value`` rounded to ``bits`` significant bits (exact as a float for bits <= 53)."""
    if value == 0:
        return 0.0
    exponent = math.floor(math.log2(abs(value)))  # may be one off; the rounding absorbs it
    scale = Fraction(2) ** (bits - 1 - exponent)
    return float(Fraction(round(value * scale)) / scale)


def _split(value: Fraction, parts: int, bits: int = 33) -> tuple[float, ...]:
    """Cody & Waite's split: ``parts`` floats summing to ``value``, all but the last of
    ``bits`` bits, so that an integer below ``2^(53 - bits)`` times each is exact."""
    out = []
    rest = value
    for k in range(parts):
        piece = _to_bits(rest, bits if k < parts - 1 else 53)
        out.append(piece)
        rest -= Fraction(piece)
    return tuple(out)


def _bernoulli(count: int) -> list[Fraction]:
    """B_0 .. B_{count-1} (B_1 = -1/2), by the Akiyama-Tanigawa algorithm."""
    out, row = [], []
    for m in range(count):
        row.append(Fraction(1, m + 1))
        for j in range(m, 0, -1):
            row[j - 1] = j * (row[j - 1] - row[j])
        out.append(row[0])
    out[1] = -out[1] if count > 1 else out[0]  # the algorithm gives B_1 = +1/2
    return out


_B = _bernoulli(40)
LN2_HI, LN2_LO = _split(_LN2, 2, bits=32)  # k LN2_HI exact for |k| < 2^21
INV_LN2 = float(1 / _LN2)
PIO2_1, PIO2_2, PIO2_3 = _split(_PI / 2, 3)  # n PIO2_1, n PIO2_2 exact for |n| < 2^20
INV_PIO2 = float(2 / _PI)
PI = float(_PI)
PIO2_HI, PIO2_LO = _split(_PI / 2, 2, bits=53)
PIO4 = float(_PI / 4)
#: |x| below which sin/cos reduce exactly enough (three parts of pi/2, n < 2^20)
TRIG_MAX_ARG = float(2**20 * _PI / 2)
EXP_OVERFLOW = 709.782712893383973096  # above: inf (exp(x) > DBL_MAX)
EXP_UNDERFLOW = -745.13321910194110842  # below: 0 (exp(x) < half the least subnormal)

# exp(r) = 1 + r + r c / (2 - c), c = r - (R(r) - 2), R(r) = r coth(r / 2) = 2 + sum P_n r^2n
_EXP_P = tuple(float(2 * _B[2 * n] / math.factorial(2 * n)) for n in range(1, 9))
# log(1 + f) = 2 atanh(s), s = f / (2 + f): 2 s + s sum L_n s^2n, L_n = 2 / (2n + 1)
_LOG_L = tuple(float(Fraction(2, 2 * n + 1)) for n in range(1, 13))
# sin x = x + sum S_n x^(2n+1); cos x = 1 - x^2/2 + sum C_n x^(2n+2)
_SIN_S = tuple(float(Fraction((-1) ** n, math.factorial(2 * n + 1))) for n in range(1, 10))
_SIN_S1, _SIN_REST = _SIN_S[0], _SIN_S[1:]
_COS_C = tuple(float(Fraction((-1) ** (n + 1), math.factorial(2 * n + 2))) for n in range(1, 10))
# atan t = t + sum A_n t^(2n+1) for |t| <= 7/16 (after the reduction below)
_ATAN_A = tuple(float(Fraction((-1) ** n, 2 * n + 1)) for n in range(1, 27))
_ATAN_A1, _ATAN_REST = _ATAN_A[0], _ATAN_A[1:]


def _atan_exact(x: Fraction, terms: int = 200) -> Fraction:
    """atan of a small rational by its series (for the reduction's breakpoints)."""
    total, power = Fraction(0), x
    for n in range(terms):
        total += power / (2 * n + 1) * (-1) ** n
        power *= x * x
    return total


_ATAN_HALF = _atan_exact(Fraction(1, 2))
_ATAN_BREAKS = (  # (breakpoint c, atan(c) hi, lo) of fdlibm's reduction t = (x - c)/(1 + c x)
    (0.5, *_split(_ATAN_HALF, 2, bits=53)),
    (1.0, *_split(_PI / 4, 2, bits=53)),
    (1.5, *_split(_PI / 2 - _atan_exact(Fraction(2, 3)), 2, bits=53)),
)
_A_HALF, _A_HALF_LO = _ATAN_BREAKS[0][1:]
_A_ONE, _A_ONE_LO = _ATAN_BREAKS[1][1:]
_A_3HALF, _A_3HALF_LO = _ATAN_BREAKS[2][1:]


def _tanh_rational(depth: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Lambert's continued fraction tanh x = x / (1 + z / (3 + z / (5 + ...))), z = x^2,
    cut at ``depth`` levels, as x P(z) / Q(z): returns (Q - P) / z and Q, their integer
    coefficients highest power first."""
    num, den = [Fraction(1)], [Fraction(2 * depth + 1)]  # the innermost level
    for j in range(depth - 1, -1, -1):
        # (2j + 1) + z * num / den  =  ((2j + 1) den + z num) / den
        new = [Fraction(0)] * (max(len(den), len(num) + 1))
        for i, c in enumerate(reversed(den)):
            new[i] += (2 * j + 1) * c
        for i, c in enumerate(reversed(num)):
            new[i + 1] += c
        num, den = den, list(reversed(new))
    num = [Fraction(0)] * (len(den) - len(num)) + num
    difference = [q - p for q, p in zip(den, num, strict=True)]
    assert difference[-1] == 0  # P(0) = Q(0): tanh x / x -> 1
    return tuple(float(c) for c in difference[:-1]), tuple(float(c) for c in den)


#: depth 9: the cut's error at |x| = 0.55 is below 1e-20 (tests check against mpmath)
_TANH_D, _TANH_Q = _tanh_rational(9)
TANH_SMALL = 0.55  # below: the rational form; above: (1 - e^-2|x|) / (1 + e^-2|x|)
TANH_ONE = 22.0  # above: tanh is 1 to the last bit


# --------------------------------------------------------------------------------------------
# Scalar cores: plain Python that numba also compiles (see _compiled below)
# --------------------------------------------------------------------------------------------


def _horner(coefficients, z):
    """sum c_k z^k over the tuple (c_0 first), innermost last: c_0 + z (c_1 + z (...))."""
    acc = 0.0
    for k in range(len(coefficients) - 1, -1, -1):
        acc = acc * z + coefficients[k]
    return acc


def _exp_reduced(x):
    """(e^r, k) with x = k ln2 + r, |r| <= ln2 / 2: Cody & Waite's reduction (k LN2_HI is
    exact) and fdlibm's rational form of e^r."""
    k = math.floor(x * INV_LN2 + 0.5)
    hi = x - k * LN2_HI
    lo = k * LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * _horner(_EXP_P, t)
    return 1.0 - ((lo - (r * c) / (2.0 - c)) - hi), k


def exp(x):
    """e^x within 1 ulp."""
    if not x < EXP_OVERFLOW:
        return x if x != x else math.inf  # nan stays nan
    if x < EXP_UNDERFLOW:
        return 0.0
    if abs(x) < 2.0**-28:
        return 1.0 + x
    y, k = _exp_reduced(x)
    return math.ldexp(y, k)


def _exp_small_range(x):
    """e^x for -45 <= x <= 0 without a library call (the scaling 2^k by exact products), so
    that a compiled pass calling it still vectorizes; ``tanh`` uses it."""
    y, k = _exp_reduced(x)
    n = -k  # 0 .. 65: 2^-n as a product of 2^-1, 2^-2, 2^-4, ..., 2^-64
    y *= 0.5 if n & 1 else 1.0
    y *= 0.25 if n & 2 else 1.0
    y *= 0.0625 if n & 4 else 1.0
    y *= 2.0**-8 if n & 8 else 1.0
    y *= 2.0**-16 if n & 16 else 1.0
    y *= 2.0**-32 if n & 32 else 1.0
    y *= 2.0**-64 if n & 64 else 1.0
    return y


def log(x):
    """Natural logarithm within 1 ulp (nan below 0, -inf at 0)."""
    if not x > 0.0:
        if x == 0.0:
            return -math.inf
        return math.nan
    if x == math.inf:
        return x
    m, k = math.frexp(x)  # x = m 2^k, 0.5 <= m < 1
    if m < 0.70710678118654752440:
        m *= 2.0
        k -= 1
    f = m - 1.0  # exact (Sterbenz): sqrt(2)/2 <= m < sqrt(2)
    s = f / (2.0 + f)
    z = s * s
    r = z * _horner(_LOG_L, z)
    hfsq = 0.5 * f * f
    if k == 0:
        return f - (hfsq - s * (hfsq + r))
    return k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)


def pow_positive(x, y):
    """x^y for x > 0 as e^(y ln x): within (1 + 2 |y ln x|) ulp, which the project's uses (an
    action map's ratio, a spectrum's slope) keep to a few ulp. x <= 0: nan."""
    if not x > 0.0:
        return math.nan
    return exp(y * log(x))


def _sin_kernel(x, y):
    """sin(x + y) for |x + y| <= pi/4, y a correction tiny against x (fdlibm's form)."""
    z = x * x
    v = z * x
    r = _horner(_SIN_REST, z)
    return x - ((z * (0.5 * y - v * r) - y) - v * _SIN_S1)


def _cos_kernel(x, y):
    """cos(x + y) for |x + y| <= pi/4 (fdlibm's form: 1 - x^2/2 kept exact enough)."""
    z = x * x
    r = z * _horner(_COS_C, z)
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def _reduce(x):
    """(n mod 4, r hi, r lo) with x = n pi/2 + r, |r| <= pi/4 (about), three-part pi/2."""
    n = math.floor(x * INV_PIO2 + 0.5)
    t = x - n * PIO2_1  # exact
    u = n * PIO2_2  # exact
    head = t - u
    tail = ((t - head) - u) - n * PIO2_3
    hi = head + tail
    lo = tail - (hi - head)
    return n & 3, hi, lo


def sincos(x):
    """(sin x, cos x), each within 1 ulp, for |x| < TRIG_MAX_ARG (nan beyond)."""
    if not abs(x) < TRIG_MAX_ARG:
        return math.nan, math.nan
    if abs(x) <= PIO4:
        return _sin_kernel(x, 0.0), _cos_kernel(x, 0.0)
    q, hi, lo = _reduce(x)
    s = _sin_kernel(hi, lo)
    c = _cos_kernel(hi, lo)
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


def sin(x):
    """sin x within 1 ulp for |x| < TRIG_MAX_ARG."""
    return sincos(x)[0]


def cos(x):
    """cos x within 1 ulp for |x| < TRIG_MAX_ARG."""
    return sincos(x)[1]


def tanh(x):
    """tanh x within 2 ulp. Both forms are computed and one selected, with no branch and no
    library call, so that a compiled pass of it vectorizes."""
    a = abs(x)
    z = a * a  # tanh a = a P/Q = a - a z D/Q, D = (Q - P)/z: the correction a tenth of a
    small = a - a * z * _horner_desc(_TANH_D, z) / _horner_desc(_TANH_Q, z)
    t = _exp_small_range(-2.0 * (a if a < TANH_ONE else TANH_ONE))  # nan: the bound
    large = (1.0 - t) / (1.0 + t)
    y = small if a < TANH_SMALL else large
    y = 1.0 if a >= TANH_ONE else y
    y = x if x != x else y
    return math.copysign(y, x)


def _horner_desc(coefficients, z):
    """The polynomial with coefficients highest power first, at z."""
    acc = 0.0
    for c in coefficients:
        acc = acc * z + c
    return acc


def atan(x):
    """atan x within 1 ulp (fdlibm's reduction at 7/16, 11/16, 19/16 and 39/16)."""
    if x != x:
        return x
    a = abs(x)
    if a > 2.0**66:
        return math.copysign(PIO2_HI + PIO2_LO, x)
    if a < 0.4375:
        if a < 2.0**-29:
            return x
        z = x * x
        return x + x * z * (_ATAN_A1 + z * _horner(_ATAN_REST, z))
    if a < 0.6875:
        t = (2.0 * a - 1.0) / (2.0 + a)
        hi, lo = _A_HALF, _A_HALF_LO
    elif a < 1.1875:
        t = (a - 1.0) / (a + 1.0)
        hi, lo = _A_ONE, _A_ONE_LO
    elif a < 2.4375:
        t = (a - 1.5) / (1.0 + 1.5 * a)
        hi, lo = _A_3HALF, _A_3HALF_LO
    else:
        t = -1.0 / a
        hi, lo = PIO2_HI, PIO2_LO
    z = t * t
    tail = t * z * _horner(_ATAN_A, z)
    return math.copysign(hi + ((tail + lo) + t), x)


def acos(x):
    """arccos x (rad, [0, pi]) within 3 ulp: 2 atan(sqrt((1 - x) / (1 + x)))."""
    if not abs(x) <= 1.0:
        return math.nan
    if x == -1.0:
        return PI
    return 2.0 * atan(math.sqrt((1.0 - x) / (1.0 + x)))


# --------------------------------------------------------------------------------------------
# Compiled twins: the same functions, their calls to each other bound to compiled versions
# --------------------------------------------------------------------------------------------

_JIT = {"cache": True, "error_model": "numpy"}
# Inlining these twins (conditional expressions, several returns) trips a pedantic check of
# numba's SSA pass on Python 3.11 (numba issue 9489: the inlined variables' scope), which
# warns but compiles correctly (the bit-identity tests compare every path). Silenced for the
# twins' own variables only, which carry the "compiled_" prefix.
warnings.filterwarnings(
    "ignore", message=r"variable '.*compiled_\w+.*' is not in scope",
    category=NumbaIRAssumptionWarning,
)  # fmt: skip


_SOURCES = {}  # compiled twin -> the Python function it compiles (the overloads' bodies)


def _compiled(function, **callees):
    copy = python_types.FunctionType(
        function.__code__, {**function.__globals__, **callees}, function.__name__
    )
    copy.__qualname__ = f"compiled_{function.__name__}"
    twin = numba.njit(inline="always", **_JIT)(copy)
    _SOURCES[twin] = copy
    return twin


_horner_c = _compiled(_horner)
_horner_desc_c = _compiled(_horner_desc)
_exp_reduced_c = _compiled(_exp_reduced, _horner=_horner_c)
exp_c = _compiled(exp, _exp_reduced=_exp_reduced_c)
_exp_small_range_c = _compiled(_exp_small_range, _exp_reduced=_exp_reduced_c)
log_c = _compiled(log, _horner=_horner_c)
pow_positive_c = _compiled(pow_positive, exp=exp_c, log=log_c)
_sin_kernel_c = _compiled(_sin_kernel, _horner=_horner_c)
_cos_kernel_c = _compiled(_cos_kernel, _horner=_horner_c)
_reduce_c = _compiled(_reduce)
sincos_c = _compiled(sincos, _sin_kernel=_sin_kernel_c, _cos_kernel=_cos_kernel_c,
                     _reduce=_reduce_c)  # fmt: skip
sin_c = _compiled(sin, sincos=sincos_c)
cos_c = _compiled(cos, sincos=sincos_c)
tanh_c = _compiled(tanh, _horner_desc=_horner_desc_c, _exp_small_range=_exp_small_range_c)
atan_c = _compiled(atan, _horner=_horner_c)
acos_c = _compiled(acos, atan=atan_c)

# one compiled loop serves every function on arrays (one compilation, not one per function)
_UNARY = ("exp", "log", "sin", "cos", "tanh", "atan", "acos")


@numba.njit(**_JIT)
def _map(code, x, out):
    for i in range(x.size):
        v = x[i]
        if code == 0:
            out[i] = exp_c(v)
        elif code == 1:
            out[i] = log_c(v)
        elif code == 2:
            out[i] = sin_c(v)
        elif code == 3:
            out[i] = cos_c(v)
        elif code == 4:
            out[i] = tanh_c(v)
        elif code == 5:
            out[i] = atan_c(v)
        else:
            out[i] = acos_c(v)


@numba.njit(**_JIT)
def _map_pow(x, y, out):
    for i in range(x.size):
        out[i] = pow_positive_c(x[i], y[i])


def _is_scalar(x) -> bool:
    return isinstance(x, (float, int, np.floating, np.integer)) and not isinstance(x, bool)


def _public(name: str, scalar):
    code = _UNARY.index(name)

    def function(x):
        if _is_scalar(x):
            return scalar(float(x))
        a = np.asarray(x, dtype=np.float64)
        out = np.empty(a.shape)
        _map(code, np.ascontiguousarray(a).reshape(-1), out.reshape(-1))
        return out if out.ndim else float(out)

    function.__name__ = name
    function.__qualname__ = name
    function.__doc__ = (scalar.__doc__ or "") + "\n\nFloats, ints or arrays (elementwise)."
    return function


_SCALARS = {"exp": exp, "log": log, "sin": sin, "cos": cos, "tanh": tanh, "atan": atan,
            "acos": acos}  # fmt: skip
_COMPILED = {"exp": exp_c, "log": log_c, "sin": sin_c, "cos": cos_c, "tanh": tanh_c,
             "atan": atan_c, "acos": acos_c}  # fmt: skip

# the public names: Python callers get float/array functions, compiled callers the scalar
# arithmetic inlined (an overload per name)
exp, log, sin, cos, tanh, atan, acos = (_public(n, _SCALARS[n]) for n in _UNARY)
_pow_scalar = pow_positive


def pow_positive(x, y):
    """x^y for x > 0 (nan otherwise) as e^(y ln x), within (1 + 2 |y ln x|) ulp; floats or
    arrays (broadcast)."""
    if _is_scalar(x) and _is_scalar(y):
        return _pow_scalar(float(x), float(y))
    a, b = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    out = np.empty(a.shape)
    _map_pow(np.ascontiguousarray(a).reshape(-1), np.ascontiguousarray(b).reshape(-1),
             out.reshape(-1))  # fmt: skip
    return out if out.ndim else float(out)


_NUMBER = (types.Float, types.Integer)


#: the functions inlined where compiled code calls them: tanh and acos sit in the kernel's
#: vectorized passes (a call would keep the pass from vectorizing); the others are called, as
#: one compiled function each (inlined at every call site, they took seconds of a cold
#: start's compilation, docs/performance.md). Either way the arithmetic is the same.
INLINED = ("tanh", "acos")


def _body(compiled, inline: bool):
    """What an overload returns: the twin's Python source, inlined into the caller, or a
    function that calls the twin compiled once (its own callees inlined into it)."""
    source = _SOURCES[compiled]
    if inline:
        return source
    copy = python_types.FunctionType(source.__code__, source.__globals__, source.__name__)
    copy.__qualname__ = source.__qualname__.replace("compiled_", "called_")
    called = numba.njit(**_JIT)(copy)
    if source.__code__.co_argcount == 1:
        return lambda x: called(x)
    return lambda x, y: called(x, y)


def _overload_scalar(public, compiled, inline: bool):
    body = _body(compiled, inline)

    @overload(public, inline="always" if inline else "never")
    def _unary(x):
        if isinstance(x, _NUMBER):
            return body
        return None


def _overload_binary(public, compiled, inline: bool):
    body = _body(compiled, inline)

    @overload(public, inline="always" if inline else "never")
    def _binary(x, y):
        if isinstance(x, _NUMBER) and isinstance(y, _NUMBER):
            return body
        return None


for _name in _UNARY:
    _overload_scalar(globals()[_name], _COMPILED[_name], _name in INLINED)
_overload_binary(pow_positive, pow_positive_c, False)

_sincos_scalar = sincos


def sincos(x):
    """(sin x, cos x) of a float (each within 1 ulp), or two arrays of an array."""
    if _is_scalar(x):
        return _sincos_scalar(float(x))
    return sin(x), cos(x)


_overload_scalar(sincos, sincos_c, False)

#: the pure-Python scalar cores, for tests that compare them with the compiled twins
SCALAR_CORES = {**_SCALARS, "pow_positive": _pow_scalar, "sincos": _sincos_scalar}
COMPILED_CORES = {**_COMPILED, "pow_positive": pow_positive_c, "sincos": sincos_c}

__all__ = ["acos", "atan", "cos", "exp", "log", "pow_positive", "sin", "sincos", "tanh"]
