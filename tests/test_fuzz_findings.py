"""What the env fuzzer (benchmarks/fuzz_env.py, issue #7's 10 M-step campaign) found, each
reproduced on the single env and now fixed: a regression test per finding. The acceptance
bound is issue #7's: every accepted config's episode ledger within 1e-4 of the road's energy
throughput."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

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


def _short_run_ledgers(road_class: str, speed: float, seconds: float) -> np.ndarray:
    """Ledger errors of 64 vehicle-RSA cars on their own roads after ``seconds`` at 1 ms,
    the load switched at random between short and open circuit every 10 ms."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    road = IsoRoad(road_class=road_class)
    sim.reset([road.profile(3 * speed, np.random.default_rng([7, k])) for k in range(64)], speed)
    loads = np.random.default_rng(0)
    for _ in range(round(seconds / sim.config.control_interval_s)):
        sim.step(np.where(loads.random(64) < 0.5, 0.0, np.inf))
    return energy_metrics_from_sums(sim.sums())["energy_balance_error"]


@pytest.mark.parametrize(
    ("road_class", "speed", "seconds"),
    [("H", 40.0, 0.05), ("G", 50.0, 0.2), ("H", 50.0, 1.5)],
    ids=["H-40-short", "G-50", "H-50-long"],
)
def test_short_runs_on_rough_roads_close_the_ledger(road_class, speed, seconds):
    """Found: 2 263 of 23 181 fuzzed episodes broke the bound, nearly all shorter than 1 s on
    classes F-H at 1 ms (worst 2.6e-2). The state was right (1e-7 against a 10 us run); the
    road's work, integrated as the quadrature of F z_r', was not: its terms are many times
    their sum (5 % of one step's work on class H at 10 m/s). Now it comes from an identity
    (stages._book_road_work). Here before: 3.1e-4, 5.9e-4, 1.3e-4; after: 1.8e-6, 2.7e-5,
    2.3e-5."""
    worst = float(np.max(_short_run_ledgers(road_class, speed, seconds)))
    assert worst <= LEDGER_TOLERANCE / 2, worst


def test_a_lift_off_the_step_start_does_not_foresee_is_sub_stepped():
    """Found with the above: the wheel lifting off within a step whose start extrapolated
    contact to its end (class H, 10 m/s, at 0.0619 s) was integrated across the tyre's kink
    in one step. Now a step that ends on another branch of a force law (tyre, stops, the
    hydraulic damper's reversal) is redone in fine sub-steps. The wheel's velocity 70 ms in,
    against a 10 us run: 1.1e-7 m/s (5.4e-5 without the redo)."""
    rsa = vehicle_scale_rsa()
    road = IsoRoad(road_class="H").profile(30.0, np.random.default_rng([8, 21]))
    loads = np.where(np.random.default_rng(8).random((7, 64))[:, 21] < 0.5, 0.0, np.inf)
    wheel_speed = []
    for step in (1e-3, 1e-5):
        sim = QuarterCarSimulator(
            rsa.absorber, installation=rsa.installation,
            config=SimulationConfig(physics_step_s=step),
        )  # fmt: skip
        sim.reset(road, 10.0)
        for load in loads:
            sim.step(load)
        wheel_speed.append(sim.car_state(0)["wheel_velocity_m_s"])
    assert abs(wheel_speed[0] - wheel_speed[1]) <= 2e-6, wheel_speed
