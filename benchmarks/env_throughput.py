"""Environment steps per second: the single env against Gymnasium's Pendulum-v1 in the same
run (unwrapped, and through gym.make), the native vector env at N = 1024, and the SB3 adapter
against DummyVecEnv at N = 16.

    python benchmarks/env_throughput.py [--repeats 5] [--json]

100 Hz control, 1 kHz RK4 physics, default spec (class C, 20 m/s), constant action 0.
Best and median of the repeats (the machine is shared)."""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import regen_suspension  # noqa: F401  (registers the environment)
from regen_suspension import __version__
from regen_suspension.common.provenance import git_commit
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv
from regen_suspension.rl.sb3_vec_env import QuarterCarSB3VecEnv


def rate(step, steps, repeats, envs=1):
    results = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            step()
        results.append(envs * steps / (time.perf_counter() - start))
    return max(results), statistics.median(results)


def single(env_factory, steps, repeats):
    env = env_factory()
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)

    def step():
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    step()
    return rate(step, steps, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = {}
    rows["single QuarterCarRSA-v0"] = single(QuarterCarRSAEnv, 5000, args.repeats)
    rows["single Pendulum-v1"] = single(
        lambda: gym.make("Pendulum-v1").unwrapped, 5000, args.repeats
    )
    # as users make them: gym.make's wrappers (Pendulum's time limit among them) included
    rows["gym.make QuarterCarRSA-v0"] = single(
        lambda: gym.make("regen_suspension/QuarterCarRSA-v0"), 5000, args.repeats
    )
    rows["gym.make QuarterCarRSA-v1"] = single(
        lambda: gym.make("regen_suspension/QuarterCarRSA-v1"), 5000, args.repeats
    )
    rows["gym.make Pendulum-v1"] = single(lambda: gym.make("Pendulum-v1"), 5000, args.repeats)

    venv = QuarterCarRSAVectorEnv(1024)
    venv.reset(seed=0)
    actions = np.zeros((1024, 1), np.float32)
    venv.step(actions)
    rows["vector N=1024"] = rate(lambda: venv.step(actions), 100, args.repeats, 1024)

    for name, make in (
        ("SB3 adapter N=16", lambda: QuarterCarSB3VecEnv(16, seed=0)),
        ("DummyVecEnv N=16", lambda: DummyVecEnv([QuarterCarRSAEnv] * 16)),
    ):
        vec = make()
        vec.reset()
        act = np.zeros((16, 1), np.float32)

        def step(vec=vec, act=act):
            vec.step_async(act)
            vec.step_wait()

        step()
        rows[name] = rate(step, 500, args.repeats, 16)

    single_ratio = rows["gym.make QuarterCarRSA-v0"][0] / rows["gym.make Pendulum-v1"][0]
    sb3_ratio = rows["SB3 adapter N=16"][0] / rows["DummyVecEnv N=16"][0]
    meta = {"version": __version__, "git_commit": git_commit()}
    if args.json:
        print(json.dumps({"steps_per_s": {k: {"best": b, "median": m} for k, (b, m) in
                                          rows.items()},
                          "ratios": {"single_vs_pendulum": single_ratio,
                                     "sb3_adapter_vs_dummy": sb3_ratio}, "meta": meta},
                         indent=2))  # fmt: skip
        return
    print(f"regen-suspension {meta['version']} ({meta['git_commit'][:12]})")
    for name, (best, median) in rows.items():
        print(f"{name:<26} best {best:>10.0f} env-steps/s   median {median:>10.0f}")
    print(
        f"single env / Pendulum-v1 (both through gym.make): {single_ratio:.3f};  "
        f"SB3 adapter / DummyVecEnv: {sb3_ratio:.2f}"
    )


if __name__ == "__main__":
    main()
