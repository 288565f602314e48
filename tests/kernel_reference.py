"""A fixed set of simulator and environment runs whose every output bit is hashed: the kernel's
regression reference. A restructured kernel (issue 12) must give the same hashes.

    python tests/kernel_reference.py --write   # records tests/data/kernel_reference.json

The set covers the three absorber kinds, open and short circuit and loads between, the v1 RSA
with and without its top mount, ISO classes A to H at 10 to 40 m/s (end-stop hits, solid
contact and sub-steps on the rough ones), a car whose stroke leaves its mechanism (frozen with
its status set), the serial and the parallel kernel, and the environments v0 and v1, single and
vector, across autoresets. The hashes are of float64 bit patterns, so they hold for one
platform's libm (the machine the CI runs on); ``--write`` re-records them elsewhere.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parent / "data" / "kernel_reference.json"


def _hash(*arrays) -> str:
    digest = hashlib.sha256()
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(str(array.dtype).encode() + str(array.shape).encode())
        digest.update(array.tobytes())
    return digest.hexdigest()[:32]


def _simulator_case(absorber, installation, vehicle, battery, classes, speeds, commands,
                    seconds, seed):  # fmt: skip
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    rng = np.random.default_rng(seed)
    roads, car_speeds, car_commands = [], [], []
    for road_class in classes:
        for speed in speeds:
            for command in commands:
                length = speed * seconds + 5.0
                roads.append(IsoRoad(road_class=road_class).profile(length, rng))
                car_speeds.append(speed)
                car_commands.append(command)
    sim = QuarterCarSimulator(absorber, vehicle=vehicle, installation=installation,
                              battery=battery)  # fmt: skip
    sim.reset(roads, np.array(car_speeds))
    command = None if car_commands[0] is None else np.array(car_commands, dtype=float)
    sums, trace = sim.run(seconds, command, record=True, freeze_failed=True)
    channels = np.stack([trace[name] for name in sorted(trace)])
    summary = {
        "cars": sim.n_cars,
        "failed": int(np.count_nonzero(sim.status)),
        "end_stop_hits": float(np.sum(sums.bump_stop_hits + sums.rebound_stop_hits)),
        "substeps_added": float(np.sum(sums.substeps_added)),
        "solid": bool(np.any(sums.max_solid_penetration_m > 0)),
    }
    digest = _hash(sim.y, sim.stats, sim.sensors, sim.battery_state, sim.status, sim.car_time,
                   sim.wk_state, channels)  # fmt: skip
    return digest, summary


def simulator_cases():
    """(name, thunk) of each simulator run."""
    from regen_suspension.designs.presets import (
        VEHICLES,
        passive_absorber,
        prototype_rsa,
        vehicle_rsa_v1,
        vehicle_scale_rsa,
    )
    from regen_suspension.models.quarter_car import EndStops, QuarterCar

    rsa, v1, proto = vehicle_scale_rsa(), vehicle_rsa_v1(), prototype_rsa()
    rigid = VEHICLES["passenger_v1"].model_copy(update={"top_mount": None})
    rough = ("A", "C", "E", "G", "H")
    speeds = (10.0, 20.0, 40.0)
    loads = (0.0, 2.0, rsa.nominal_load_resistance_ohm, 60.0, np.inf)
    yield (
        "linear",
        lambda: _simulator_case(
            passive_absorber("linear"), None, None, None, rough, speeds, (400.0, 3000.0), 1.0, 1
        ),
    )
    yield (
        "hydraulic",
        lambda: _simulator_case(
            passive_absorber("hydraulic"), None, None, None, rough, speeds, (None,), 1.0, 2
        ),
    )
    yield (
        "rsa_loads",
        lambda: _simulator_case(
            rsa.absorber, rsa.installation, None, None, ("C", "F", "H"), speeds, loads, 1.0, 3
        ),
    )
    yield (
        "rsa_serial",
        lambda: _simulator_case(
            rsa.absorber, rsa.installation, None, None, ("D",), (20.0,), (0.0, 6.0, np.inf), 2.0, 4
        ),
    )
    v1_args = (v1.absorber, v1.installation)
    yield "rsa_v1_rigid", lambda: _simulator_case(
        *v1_args, rigid, v1.battery, ("B", "E", "H"), speeds,
        (0.5, v1.nominal_load_resistance_ohm, np.inf), 1.0, 5,
    )  # fmt: skip
    yield "rsa_v1_mount", lambda: _simulator_case(
        *v1_args, VEHICLES["passenger_v1"], v1.battery, ("C", "G"), (15.0, 30.0),
        (0.5, v1.nominal_load_resistance_ohm, np.inf), 1.0, 6,
    )  # fmt: skip
    yield "prototype", lambda: _simulator_case(
        proto.absorber, proto.installation, None, None, ("C", "E"), (10.0, 20.0),
        (proto.nominal_load_resistance_ohm,), 1.0, 7,
    )  # fmt: skip
    # stops that cannot hold a rough road (the RSA's stroke reaches its toggle), beside cars
    # that can: some cars fail and are frozen, the others go on
    soft = QuarterCar(
        end_stops=EndStops(
            stiffness_n_per_m=1e3,
            cubic_stiffness_n_per_m3=0.0,
            solid_stiffness_n_per_m=0.0,
            damping_n_s_per_m=0.0,
        )
    )
    mixed = [soft, QuarterCar()] * 4
    yield "rsa_stroke_failures", lambda: _simulator_case(
        rsa.absorber, rsa.installation, mixed, None, ("G", "H"), (20.0, 40.0), (np.inf, 0.3),
        3.0, 8,
    )  # fmt: skip


#: short episodes on rough roads, ended by an end-stop hit: autoresets within a few seconds
SHORT_ROUGH = {
    "episode_duration_s": 3.0,
    "road_classes": ["C", "E", "F"],
    "speed_range_m_s": [10.0, 30.0],
    "termination": {"on_end_stop_hit": True},
}


def _env_case(env_id, steps, seed, overrides=None):
    import gymnasium as gym

    import regen_suspension  # noqa: F401  (registers the environments)

    env = gym.make(env_id, overrides=overrides).unwrapped
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows, rewards, flags = [obs], [], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(
            rng.uniform(-1.2, 1.2, env.action_space.shape).astype(np.float32)
        )
        rows.append(obs)
        rewards.append(reward)
        flags.append((terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
            rows.append(obs)
    return _hash(np.array(rows), np.array(rewards, float), np.array(flags)), {"steps": steps}


def _vector_case(env_id, n_envs, steps, seed, overrides=None):
    from regen_suspension.envs import DEFAULT_SPECS
    from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv

    venv = QuarterCarRSAVectorEnv(n_envs, config=DEFAULT_SPECS[env_id], overrides=overrides)
    rng = np.random.default_rng(seed)
    obs, _ = venv.reset(seed=seed)
    rows, rewards, flags = [obs], [], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = venv.step(
            rng.uniform(-1.2, 1.2, (n_envs, 1)).astype(np.float32)
        )
        rows.append(obs)
        rewards.append(reward)
        flags.append(np.stack([terminated, truncated]))
    return _hash(np.array(rows), np.array(rewards), np.array(flags)), {"steps": steps}


def env_cases():
    """(name, thunk) of each environment run: episodes end inside (autoresets)."""
    v0, v1 = "regen_suspension/QuarterCarRSA-v0", "regen_suspension/QuarterCarRSA-v1"
    yield "env_v0_rough", lambda: _env_case(v0, 1500, 11, SHORT_ROUGH)
    yield "env_v1", lambda: _env_case(v1, 3100, 12)
    yield "env_v1_rough", lambda: _env_case(v1, 1500, 15, SHORT_ROUGH)
    yield "vector_v0_rough", lambda: _vector_case(v0, 5, 700, 13, SHORT_ROUGH)
    yield "vector_v1", lambda: _vector_case(v1, 40, 3100, 14)
    yield "vector_v1_rough", lambda: _vector_case(v1, 37, 700, 16, SHORT_ROUGH)


def all_cases():
    yield from simulator_cases()
    yield from env_cases()


def compute() -> dict:
    return {name: {"hash": digest, **summary}
            for name, run in all_cases() for digest, summary in [run()]}  # fmt: skip


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/kernel_reference.py --write")
    REFERENCE.parent.mkdir(exist_ok=True)
    results = compute()
    REFERENCE.write_text(json.dumps(results, indent=1) + "\n")
    print(json.dumps(results, indent=1))
