"""The env's episode ledger (issue 7's bound, 1e-4 of the road's energy throughput): one-step
episodes refused, a 1 s episode and road samples meeting the physics steps within it."""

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


def test_one_step_episodes_are_refused_and_a_second_closes_the_ledger():
    """Found: a one-step (10 ms) episode's ledger error was 2e-4..6e-4 on every class, the
    start from rest integrated relative to a small throughput. Now the road's work comes from
    an identity (stages._book_road_work), episodes are at least 1 s, and a 1 s episode closes
    the ledger far below the bound."""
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
