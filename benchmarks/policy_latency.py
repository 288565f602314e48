"""Latency of one load-policy call for a single observation: the exported ONNX file through
onnxruntime (one thread), the numpy-only runner, and the SB3 policy (one torch thread).

    python benchmarks/policy_latency.py [--policy v1-energy0.0125] [--repeats 7] [--calls 2000]

Each runtime is timed ``repeats`` times over ``calls`` calls on recorded observations, in one
run; prints best and median microseconds per call and the ratios to onnxruntime."""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="v1-energy0.0125")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=2000)
    opts = parser.parse_args()

    import onnxruntime
    import torch

    from regen_suspension.rl.export import write_npz, write_onnx
    from regen_suspension.rl.numpy_policy import NumpyPolicy
    from regen_suspension.rl.policy import TrainedPolicy

    torch.set_num_threads(1)
    policy = TrainedPolicy(opts.policy)
    folder = Path(tempfile.mkdtemp())
    onnx_file, npz_file = write_onnx(policy, folder / "p.onnx"), write_npz(policy, folder / "p.npz")
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    session = onnxruntime.InferenceSession(str(onnx_file), options,
                                           providers=["CPUExecutionProvider"])  # fmt: skip
    runner = NumpyPolicy.load(npz_file)
    width = len(policy.channels) * policy.frame_stack
    rng = np.random.default_rng(0)
    observations = rng.normal(0.0, 1.0, (opts.calls, 1, width)).astype(np.float32)
    cases = {
        "onnxruntime": lambda x: session.run(None, {"observation": x}),
        "numpy runner": runner,
        "SB3 policy (torch)": policy.act,
    }
    results = {}
    for name, call in cases.items():
        call(observations[0])
        times = []
        for _ in range(opts.repeats):
            start = time.perf_counter()
            for x in observations:
                call(x)
            times.append((time.perf_counter() - start) / opts.calls * 1e6)
        results[name] = (min(times), float(np.median(times)), max(times))
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"onnxruntime {onnxruntime.__version__}, torch {torch.__version__}")  # fmt: skip
    base = results["onnxruntime"][0]
    for name, (best, median, worst) in results.items():
        print(f"{name:20s} best {best:7.1f} us  median {median:7.1f} us  worst {worst:7.1f} us"
              f"  ({best / base:.1f}x onnxruntime)")  # fmt: skip


if __name__ == "__main__":
    main()
