"""A training run killed with SIGKILL and resumed against the same run uninterrupted.

    python benchmarks/resume_after_kill.py [--timesteps 2000000] [--out /tmp/resume_check]

Runs ``regen-suspension train`` twice on env v1 with the shipped hyperparameters: once through,
once killed (``kill -9``) at a random moment after its second checkpoint and then resumed with
``--resume``. Prints whether the final weights, the normalization statistics, the counters and
the evaluation history are equal bit for bit, and writes the comparison as JSON."""

from __future__ import annotations

import argparse
import json
import os
import pickle
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

NAME = "regen_suspension-QuarterCarRSA-v1"


def _train(run: Path, timesteps: int, extra: list[str]) -> subprocess.Popen:
    command = [sys.executable, "-m", "regen_suspension", "train", "--run-dir", str(run),
               "--timesteps", str(timesteps), "--save-freq", str(timesteps // 4),
               "--eval-freq", str(timesteps // 4), "--no-progress", *extra]  # fmt: skip
    return subprocess.Popen(command)


def compare(a: Path, b: Path) -> dict:
    import numpy as np
    import torch
    from stable_baselines3 import PPO

    ma, mb = (PPO.load(p / f"{NAME}.zip", device="cpu") for p in (a, b))
    wa, wb = ma.policy.state_dict(), mb.policy.state_dict()
    na, nb = (pickle.loads((p / NAME / "vecnormalize.pkl").read_bytes()) for p in (a, b))
    ea, eb = (np.load(p / "evaluations.npz") for p in (a, b))
    return {
        "weights_equal": all(torch.equal(wa[k], wb[k]) for k in wa),
        "max_weight_difference": max(float((wa[k] - wb[k]).abs().max()) for k in wa),
        "counters": [[ma.num_timesteps, ma._n_updates], [mb.num_timesteps, mb._n_updates]],
        "obs_rms_equal": bool(np.array_equal(na.obs_rms.mean, nb.obs_rms.mean)
                              and np.array_equal(na.obs_rms.var, nb.obs_rms.var)),
        "ret_rms_equal": bool(np.array_equal(na.ret_rms.var, nb.ret_rms.var)),
        "evaluations_equal": all(np.array_equal(ea[k], eb[k]) for k in ea.files),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=2_000_000)
    parser.add_argument("--out", type=Path, default=Path("/tmp/resume_check"))
    parser.add_argument("--seed", type=int, default=0, help="of the kill's moment")
    opts = parser.parse_args()
    shutil.rmtree(opts.out, ignore_errors=True)
    opts.out.mkdir(parents=True)
    through, killed = opts.out / "through", opts.out / "killed"
    t0 = time.perf_counter()
    if _train(through, opts.timesteps, []).wait() != 0:
        sys.exit("the uninterrupted run failed")
    one_run_s = time.perf_counter() - t0
    process = _train(killed, opts.timesteps, [])
    while not list(killed.glob("rl_model_resume_*_steps.pkl"))[1:]:  # two checkpoints
        time.sleep(0.2)
    delay = random.Random(opts.seed).uniform(0.0, 0.2 * one_run_s)
    time.sleep(delay)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    checkpoints = sorted(p.name for p in killed.glob("rl_model_resume_*"))
    if _train(killed, opts.timesteps, ["--resume"]).wait() != 0:
        sys.exit("the resumed run failed")
    result = {"timesteps": opts.timesteps, "killed_after_s": delay,
              "checkpoints_at_kill": checkpoints, **compare(through, killed)}  # fmt: skip
    (opts.out / "comparison.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
