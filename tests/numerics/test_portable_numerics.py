"""The portable replacements of library numerics, each against the library it replaces
(numpy's FFT, scipy's ZOH discretisation and Riccati solver, scipy's t quantile, torch's
forward pass): the same results to rounding, computed without them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import linalg, signal, stats

from regen_suspension.metrics import iso2631
from regen_suspension.numerics import portable_fft, portable_linalg
from regen_suspension.studies.statistics import best_damping, student_t_quantile


@pytest.mark.parametrize("n", [4, 8, 64, 1024, 1 << 15])
def test_irfft_is_numpys_to_rounding(n):
    rng = np.random.default_rng(n)
    spectrum = rng.normal(size=n // 2 + 1) + 1j * rng.normal(size=n // 2 + 1)
    expected = np.fft.irfft(spectrum, n)
    got = portable_fft.irfft(spectrum, n)
    assert np.max(np.abs(got - expected)) <= 1e-15 * np.log2(n) * np.max(np.abs(expected))


def test_irfft_refuses_lengths_it_does_not_do():
    with pytest.raises(ValueError, match="power-of-two"):
        portable_fft.irfft_in_place(np.zeros(12), 0.0)
    with pytest.raises(ValueError, match="bins"):
        portable_fft.irfft(np.zeros(4, complex), 8)


def test_twiddles_are_the_first_quadrants_unit_roots():
    n = 1 << 12
    w = portable_fft.twiddles(n)
    exact = np.exp(2j * np.pi * np.arange(n // 4 + 1) / n)
    assert np.max(np.abs(w - exact)) < 3e-16
    assert w[0] == 1.0 and w[-1] == 1j  # the quadrant's ends exactly


def _scipy_wk(sample_rate_hz):
    """The W_k cascade by scipy (sections to state space, LAPACK's matrix exponential):
    the reference the modal design must match."""
    num, den = [1.0], [1.0]
    for n_k, d_k in iso2631._sections():
        num, den = np.polymul(num, n_k), np.polymul(den, d_k)
    a, b, c, d, _ = signal.cont2discrete(signal.tf2ss(num, den), 1 / sample_rate_hz, "zoh")
    return a, b[:, 0], c[0], d[0, 0]


@pytest.mark.parametrize("rate", [400.0, 1000.0, 4000.0])
def test_the_modal_wk_design_is_scipys_zoh(rate):
    design = iso2631.wk_discrete(rate)
    a, b, c, d = _scipy_wk(rate)
    x = np.random.default_rng(1).normal(size=6000)
    expected, state = np.empty_like(x), np.zeros(a.shape[0])
    for k, u in enumerate(x):
        expected[k] = c @ state + d * u
        state = a @ state + b * u
    got = iso2631.WkFilter(rate).process(x)[0]
    assert np.max(np.abs(got - expected)) < 1e-8 * np.max(np.abs(expected))
    assert design.d == 0.0


def test_student_t_quantile_is_scipys():
    for dof in [*range(1, 40), 99, 200, 1001]:
        assert student_t_quantile(0.975, dof) == pytest.approx(stats.t.ppf(0.975, dof), rel=5e-14)
    assert student_t_quantile(0.9, 3) == pytest.approx(stats.t.ppf(0.9, 3), rel=5e-14)
    with pytest.raises(ValueError, match="integer dof"):
        student_t_quantile(0.975, 2.5)


def test_best_damping_is_the_parabola_vertex_in_log_damping():
    damping = np.array([100.0, 200.0, 400.0, 800.0])
    a_w = np.array([1.0, 0.8, 0.85, 1.2])
    coefficients = np.polyfit(np.log(damping[:3]), a_w[:3], 2)
    expected = np.exp(-coefficients[1] / (2 * coefficients[0]))
    assert best_damping(damping, a_w) == pytest.approx(expected, rel=1e-12)


def test_care_gain_is_scipys():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(4, 4)) - 3 * np.eye(4)  # Hurwitz: the zero gain stabilizes it
    b = rng.normal(size=(4, 1))
    q = np.eye(4) + 0.1 * np.ones((4, 4))
    r = np.array([[0.5]])
    s = 0.05 * rng.normal(size=(4, 1))
    p = linalg.solve_continuous_are(a, b, q, r, s=s)
    expected = np.linalg.solve(r, b.T @ p + s.T)
    gain, riccati = portable_linalg.care_gain(a.tolist(), b.tolist(), q.tolist(), r.tolist(),
                                              s.tolist(), [[0.0] * 4])  # fmt: skip
    assert np.allclose(gain, expected, rtol=1e-11, atol=0)
    assert np.allclose(riccati, p, rtol=1e-11, atol=1e-14)


def test_solve_refuses_a_singular_matrix():
    with pytest.raises(ValueError, match="singular"):
        portable_linalg.solve([[1.0, 2.0], [2.0, 4.0]], [[1.0], [1.0]])


def test_the_portable_actor_is_torchs_and_rows_do_not_depend_on_their_batch():
    from regen_suspension.rl.policy import TrainedPolicy, mlp_forward

    policy = TrainedPolicy("v1-seed0")
    obs = np.random.default_rng(0).normal(size=(33, policy.observation_size)).astype(np.float32)
    normalized = policy.normalization.normalize_obs(obs)
    torch_action, _ = policy.model.predict(normalized, deterministic=True)
    assert np.max(np.abs(policy.act(obs) - np.clip(torch_action.ravel(), -1, 1))) < 1e-6
    net = policy.network
    rows = np.ascontiguousarray(normalized, dtype=np.float64)
    together, alone = np.empty(33), np.empty(1)
    mlp_forward(rows, net.parameters, net.shapes, net.activation, together)
    for i in range(33):
        mlp_forward(rows[i : i + 1], net.parameters, net.shapes, net.activation, alone)
        assert alone[0] == together[i]
