"""The portable elementary functions: accurate (against mpmath, which shares no code with
them), the same bits from plain Python, from their compiled twins and from a vectorized
compiled pass, and exact at their special values."""

from __future__ import annotations

import math
import re

import mpmath
import numba
import numpy as np
import pytest

from regen_suspension.numerics import portable_math as pm

mpmath.mp.prec = 200
pytestmark = pytest.mark.bits


def ulp_error(value: float, exact) -> float:
    """|value - exact| in ulps of the exact result (the spacing at its magnitude)."""
    exact_float = float(exact)
    if exact_float == 0.0:
        return 0.0 if value == 0.0 else math.inf
    spacing = math.ulp(abs(exact_float))
    return float(abs(mpmath.mpf(value) - exact) / spacing)


def _inputs(name: str, n: int = 3000) -> np.ndarray:
    rng = np.random.default_rng(7)
    ranges = {
        "exp": [(-745, 709.7), (-1, 1), (-1e-6, 1e-6)],
        "log": [(1e-300, 1e-200), (0.5, 2.0), (1e-3, 1e5), (1e300, 1e308)],
        "sin": [(-7, 7), (-1e-4, 1e-4), (-1e5, 1e5)],
        "cos": [(-7, 7), (-1e-4, 1e-4), (-1e5, 1e5)],
        "tanh": [(-0.6, 0.6), (-25, 25), (-1e-5, 1e-5), (0.5, 0.6)],
        "atan": [(-3, 3), (-1e3, 1e3), (-0.5, 0.5)],
        "acos": [(-1, 1), (0.999, 1.0), (-1.0, -0.999)],
    }[name]
    return np.concatenate([rng.uniform(lo, hi, n) for lo, hi in ranges])


REFERENCE = {"exp": mpmath.exp, "log": mpmath.log, "sin": mpmath.sin, "cos": mpmath.cos,
             "tanh": mpmath.tanh, "atan": mpmath.atan, "acos": mpmath.acos}  # fmt: skip
BOUND_ULP = {"exp": 1.0, "log": 1.0, "sin": 1.0, "cos": 1.0, "tanh": 2.0, "atan": 1.0,
             "acos": 3.0}  # fmt: skip


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_each_function_is_within_its_ulp_bound_of_mpmath(name):
    scalar = pm.SCALAR_CORES[name]
    worst = max(ulp_error(scalar(x), REFERENCE[name](mpmath.mpf(x))) for x in _inputs(name))
    assert worst <= BOUND_ULP[name], f"{name}: {worst:.3f} ulp"


def test_pow_is_within_its_stated_bound():
    rng = np.random.default_rng(3)
    for x, y in zip(rng.uniform(0.01, 100, 2000), rng.uniform(-3, 3, 2000), strict=True):
        exact = mpmath.power(mpmath.mpf(x), mpmath.mpf(y))
        assert ulp_error(pm.pow_positive(x, y), exact) <= 1.0 + 2.0 * abs(y * math.log(x))


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_python_compiled_and_array_paths_give_the_same_bits(name):
    x = _inputs(name, 2000)
    python = np.array([pm.SCALAR_CORES[name](v) for v in x.tolist()])
    compiled = pm.COMPILED_CORES[name]
    twin = np.array([compiled(v) for v in x[:200].tolist()])  # dispatch per call is slow
    array = getattr(pm, name)(x)
    assert python.tobytes() == array.tobytes()
    assert python[:200].tobytes() == twin.tobytes()


@numba.njit(error_model="numpy")  # as the kernel: no zero-division checks
def _tanh_pass(x, out):  # a loop the compiler vectorizes: no calls left in it
    for i in range(x.size):
        out[i] = pm.tanh(x[i])


def test_a_vectorized_compiled_pass_gives_the_python_bits():
    x = _inputs("tanh", 1001)  # odd: a vector body and a remainder
    out = np.empty_like(x)
    _tanh_pass(x, out)
    assert out.tobytes() == np.array([pm.SCALAR_CORES["tanh"](v) for v in x.tolist()]).tobytes()
    llvm = next(iter(_tanh_pass.inspect_llvm().values()))
    start = llvm.index("define")
    body = llvm[start : llvm.index("\n}\n", start)]  # the loop's own function
    calls = set(re.findall(r"call [^@]*@([\w.]+)", body))
    assert {c for c in calls if not c.startswith(("llvm.", "NRT_"))} == set()  # no libm
    assert re.search(r"<\d+ x double>", body)  # and it vectorized


def test_the_split_constants_are_exact_to_their_bits():
    pi_half = mpmath.pi / 2
    assert abs(mpmath.mpf(pm.PIO2_1) + pm.PIO2_2 + pm.PIO2_3 - pi_half) < mpmath.mpf(2) ** -120
    assert abs(mpmath.mpf(pm.LN2_HI) + pm.LN2_LO - mpmath.log(2)) < mpmath.mpf(2) ** -85
    for piece in (pm.PIO2_1, pm.PIO2_2, pm.LN2_HI):  # trailing zero bits: n * piece is exact
        mantissa = int(math.frexp(piece)[0] * 2**53)
        assert mantissa % 2**20 == 0


@pytest.mark.parametrize(
    ("name", "x", "expected"),
    [("exp", 0.0, 1.0), ("exp", -math.inf, 0.0), ("exp", math.inf, math.inf),
     ("exp", 710.0, math.inf), ("exp", -746.0, 0.0), ("log", 1.0, 0.0), ("log", 0.0, -math.inf),
     ("log", math.inf, math.inf), ("sin", 0.0, 0.0), ("cos", 0.0, 1.0), ("tanh", 0.0, 0.0),
     ("tanh", 30.0, 1.0), ("tanh", -30.0, -1.0), ("tanh", math.inf, 1.0), ("atan", 0.0, 0.0),
     ("atan", math.inf, float(mpmath.pi / 2)), ("acos", 1.0, 0.0), ("acos", -1.0, math.pi)],
)  # fmt: skip
def test_special_values(name, x, expected):
    assert getattr(pm, name)(x) == expected


@pytest.mark.parametrize("name", ["exp", "log", "sin", "cos", "tanh", "atan", "acos"])
def test_nan_in_nan_out_and_domains(name):
    assert math.isnan(getattr(pm, name)(math.nan))
    assert math.isnan(pm.log(-1.0)) and math.isnan(pm.acos(1.5)) and math.isnan(pm.sin(1e7))
    assert math.isnan(pm.pow_positive(-2.0, 0.5)) and math.isnan(pm.pow_positive(0.0, 1.0))


def test_arrays_keep_their_shape_and_zero_d_gives_a_float():
    x = np.linspace(0.1, 2.0, 12).reshape(3, 4)
    assert pm.exp(x).shape == (3, 4)
    assert isinstance(pm.exp(np.float64(1.0)), float)
    assert isinstance(pm.exp(np.array(1.0)), float)
    assert pm.pow_positive(np.array([2.0, 3.0]), 2.0).tolist() == [
        pm.pow_positive(2.0, 2.0), pm.pow_positive(3.0, 2.0)]  # fmt: skip
