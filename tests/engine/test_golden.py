"""Golden records: the v0 environment and the three absorbers' simulate runs, bit for bit.

Issue 8 adds a new vehicle-scale preset under a new name so that QuarterCarRSA-v0 and every
result already published stay reproducible; issue 12 restructures the kernel bit-identically.
These hashes hold both to it: any change of the physics, the integrator, the road generator or
the env's bookkeeping that alters a single bit of these runs fails here. A change that is
meant to alter them (a physics fix) updates the digests in the same commit, saying why:

    python tests/test_golden.py        # prints the current digests
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.studies.simulate import SimulateSpec, simulate

GOLDEN = {
    "env_v0": "d45ff2c3e11e584458e6fd8fa9c585b66f1b84014a6c6cd25a4ab66940d99ca0",
    "simulate_hydraulic": "c4223b7802a49b400d914e326bec5b51ab9dc14e316349f774418692ddbd7780",
    "simulate_linear": "d9d09ddc0359a1ca048cb8b5e1f7799875db51ae70ae3a1291abb37054688c13",
    "simulate_rsa": "0105666f754559c11dbcfcbae247a2d9f3493028cf51589b27a479c7fc782303",
}


def env_digest() -> str:
    """200 steps of the default spec from seed 0 under a fixed random action sequence."""
    env = QuarterCarRSAEnv()
    obs, _ = env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (200, 1)).astype(np.float32)
    digest = hashlib.sha256(obs.tobytes())
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        digest.update(obs.tobytes())
        digest.update(np.float64(reward).tobytes())
        digest.update(bytes([terminated, truncated]))
    return digest.hexdigest()


#: Metrics added after the records were taken (issue 8's converter and top mount): zero for
#: these runs, which have neither, and left out of the digests so that the records stay comparable.
ADDED_METRICS = ("mean_converter_loss_w", "mean_brake_loss_w", "mean_mount_loss_w")


def simulate_digest(absorber: str) -> str:
    """A 5 s `simulate` run on class D at 25 m/s: its metrics and traces."""
    result = simulate(SimulateSpec(absorber=absorber, road_class="D", speed_m_s=25.0,
                                   duration_s=5.0, seed=3))  # fmt: skip
    digest = hashlib.sha256()
    for name in ADDED_METRICS:
        assert result.metrics[name] == 0.0, (name, result.metrics[name])
    for name in sorted(set(result.metrics) - set(ADDED_METRICS)):
        digest.update(name.encode())
        digest.update(np.float64(result.metrics[name]).tobytes())
    for name in sorted(result.traces):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(result.traces[name], dtype=np.float64).tobytes())
    return digest.hexdigest()


def current_digests() -> dict[str, str]:
    return {
        "env_v0": env_digest(),
        **{f"simulate_{a}": simulate_digest(a) for a in ("rsa", "hydraulic", "linear")},
    }


@pytest.mark.bits
def test_runs_are_bit_identical_to_their_golden_records():
    assert current_digests() == GOLDEN


if __name__ == "__main__":
    for name, digest in current_digests().items():
        print(f'    "{name}": "{digest}",')
