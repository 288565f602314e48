"""What the env fuzzer (benchmarks/fuzz_env.py, issue #7's 10 M-step campaign) found: minimal
reproductions, each on the single env (the vector env's column i is the single env seeded
``seed + i``), expected to fail until the physics is fixed (xfail, strict: a fix makes them
pass, and then the mark must go). The acceptance bound is issue #7's: every accepted config's
episode ledger within 1e-4 of the road's energy throughput."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.envs.env import QuarterCarRSAEnv

LEDGER_TOLERANCE = 1e-4


def episode_ledger(config: dict, seed: int = 0, action: float = 0.0) -> float:
    """energy_balance_error of one episode at a constant action."""
    env = QuarterCarRSAEnv(config)
    env.reset(seed=seed)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([action], np.float32))
        done = terminated or truncated
    return info["episode_metrics"]["energy_balance_error"]


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="explicit Euler is accepted at every physics step, but it is first order and "
    "adds energy to every oscillation: the ledger error is ~1e-2 at the default 1 ms step on "
    "class C and falls below 1e-4 only near the finest accepted step, 1e-5 s (8e-5)",
)
def test_euler_at_the_default_step_closes_the_ledger():
    config = {"episode_duration_s": 1.0, "simulation": {"integrator": "euler"}}
    assert episode_ledger(config) <= LEDGER_TOLERANCE  # measured 9.0e-3


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="explicit Euler accepted at 0.25 ms diverges on class G at 30 m/s at a constant "
    "action: the car grows until its stroke leaves the mechanism (a failure at 0.90 s) and "
    "the ledger error is 2.8e4; the stability guard passes it. The fuzzer found ledger errors "
    "up to 1e4 and solid-stop penetrations up to 6e57 m (all Euler)",
)
def test_euler_accepted_at_a_fine_step_stays_stable_on_a_rough_road():
    # fuzzer: seed 0 case 113 (euler 1 ms, prototype, class G, ~30 m/s): ledger 1.0e4
    config = {
        "episode_duration_s": 3.0,
        "road_classes": ["G"],
        "speed_range_m_s": [30.0, 30.0],
        "simulation": {"integrator": "euler", "physics_step_s": 2.5e-4},
    }
    env = QuarterCarRSAEnv(config)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        done = terminated or truncated
    assert "failure" not in info, info["failure"]  # measured: the stroke leaves at 0.9035 s
    assert info["episode_metrics"]["energy_balance_error"] <= LEDGER_TOLERANCE  # 2.8e4


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="Heun at the default 1 ms step closes the ledger over long episodes (~4e-5) but "
    "not over short ones: ~1e-4..2e-4 at 0.1 s and ~8e-3 at 10 ms (the start-up transient, "
    "relative to a small throughput)",
)
def test_heun_short_episode_closes_the_ledger():
    config = {"episode_duration_s": 0.1, "simulation": {"integrator": "heun"}}
    assert episode_ledger(config, seed=3) <= LEDGER_TOLERANCE  # measured 2.3e-4


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="RK4 at the default 1 ms step: a one-step (10 ms) episode's ledger error is "
    "2e-4..6e-4 on every class (scale-free: the same on A and D, so it is the integration of "
    "the start from rest, not the road); below 1e-4 from ~0.1 s on",
)
def test_rk4_one_step_episode_closes_the_ledger():
    # fuzzer: seed 0 case 2 (rk4 1 ms, 2 ms hold, 4 ms episodes, class A/D): up to 2.6e-2
    config = {"episode_duration_s": 0.01}
    assert episode_ledger(config, seed=3) <= LEDGER_TOLERANCE  # measured 6.5e-4


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="explicit Euler at the default 1 ms step on a class F/H road at 38.5 m/s, open "
    "circuit: the first episode ends with the stroke leaving the mechanism (ledger 84), the "
    "second with a non-finite state at 0.196 s (caught by the simulator, but a non-finite "
    "state of an accepted config)",
)
def test_euler_on_a_rough_road_keeps_a_finite_state():
    # fuzzer: seed 0 case 107 column 52 (env seed 617501360 + 52), episode 1
    config = {
        "road_classes": ["F", "H"],
        "speed_range_m_s": [38.5381207739548, 38.5381207739548],
        "episode_duration_s": 1.265,
        "simulation": {"control_interval_s": 0.005, "integrator": "euler"},
        "action": {"max_damping_n_s_per_m": 2353.0573738461944},
    }
    env = QuarterCarRSAEnv(config)
    env.reset(seed=934871735)
    failures = []
    for _ in range(2):  # episode 0, then episode 1 on the continued streams (an autoreset)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
            done = terminated or truncated
        failures.append(info.get("failure", ""))
        env.reset()
    assert not any("non-finite" in reason for reason in failures), failures


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="RK4 at the default 1 ms step over a 10 s episode: the ledger error rises ~300x "
    "when the road's sample period (35.3 mm / speed) approaches the physics step, 32-34 m/s "
    "at 1 ms (class C, 32 envs: max 6e-4 at 33 m/s, 1e-5 at 28 and 36 m/s; at 0.5 ms the same "
    "road gives 9e-7). Of the fuzzer's rk4 violations in episodes of 1 s or more, every one "
    "above 2e-4 lies at 32-38 m/s (classes A, C, D, G, H)",
)
def test_rk4_ledger_where_road_samples_meet_physics_steps():
    # fuzzer: seed 0 case 137 (class C, 33.7 m/s, 10.8 s, bang-bang): 3.0e-4
    config = {"road_classes": ["C"], "speed_range_m_s": [33.0, 33.0], "episode_duration_s": 10.0}
    assert episode_ledger(config, seed=7) <= LEDGER_TOLERANCE  # measured 4.1e-4
