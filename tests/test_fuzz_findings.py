"""What the env fuzzer (benchmarks/fuzz_env.py, issue #7's 10 M-step campaign) found, each
reproduced on the single env and now fixed: a regression test per finding. The acceptance
bound is issue #7's: every accepted config's episode ledger within 1e-4 of the road's energy
throughput."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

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


@pytest.mark.parametrize("integrator", ["euler", "heun"])
def test_integrators_that_grow_oscillations_are_refused(integrator):
    """Found: explicit Euler diverged on class G at 30 m/s even at 0.25 ms (ledger 2.8e4, a
    stroke failure at 0.90 s, solid-stop 'penetrations' of 6e57 m, non-finite states on F/H);
    Heun left ledger errors of 5e-3. Both miss the imaginary axis in their stability regions,
    so every lightly damped oscillation grows: no physics step makes them safe."""
    with pytest.raises(ValidationError, match=f"integrator '{integrator}' is not offered"):
        QuarterCarRSAEnv({"simulation": {"integrator": integrator, "physics_step_s": 2.5e-4}})


def test_one_step_episodes_are_refused_and_a_second_closes_the_ledger():
    """Found: a one-step (10 ms) episode's ledger error was 2e-4..6e-4 on every class, the
    start from rest integrated relative to a small throughput. Now the static tyre load's road
    work is exact (the quadrature sees only the dynamic load), episodes are at least 1 s, and a
    1 s episode closes the ledger far below the bound."""
    with pytest.raises(ValidationError, match="shorter than 1 s"):
        QuarterCarRSAEnv({"episode_duration_s": 0.01})
    for road_class in ("A", "D", "F"):
        config = {"episode_duration_s": 1.0, "road_classes": [road_class]}
        assert episode_ledger(config, seed=3) <= LEDGER_TOLERANCE / 3, road_class


def test_rk4_ledger_where_road_samples_meet_physics_steps():
    """Found: at 1 ms the ledger error rose 300x when the road's sample period (35.3 mm /
    speed) approached the physics step, 32-34 m/s (4.1e-4 here). Now a sub-step passes at
    most 0.75 road samples (below 1e-5 from 10 to 50 m/s on class C)."""
    config = {"road_classes": ["C"], "speed_range_m_s": [33.0, 33.0], "episode_duration_s": 10.0}
    assert episode_ledger(config, seed=7) <= LEDGER_TOLERANCE / 10
