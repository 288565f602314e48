"""Drawing (paper figures, the simulate plot, the env's rgb_array frame) uses matplotlib's
object API on an Agg canvas: it never switches the backend of the program importing it."""

from __future__ import annotations

import subprocess
import sys

BACKEND_CODE = """
import sys
from pathlib import Path
import matplotlib
matplotlib.use("svg")
import gymnasium as gym
import numpy as np
import regen_suspension
from regen_suspension.studies import paper_report, simulate
from regen_suspension.studies.paper import PaperTestConfig, reproduce
from regen_suspension.envs import render

out = Path(sys.argv[1])
rep = reproduce(PaperTestConfig(sweep_amplitudes_m=(0.01, 0.02), sweep_frequencies_hz=(1.0, 3.0)))
paper_report.fig6_force(rep, out / "fig6.png")
paper_report.fig9_sweep_force(rep, out / "fig9.png")
run = simulate.simulate(simulate.SimulateSpec(duration_s=1.0))
simulate.plot_result(run, out / "run.png")
env = gym.make("regen_suspension/QuarterCarRSA-v0", render_mode="rgb_array")
env.reset(seed=0)
env.step(np.zeros(1, np.float32))
frame = env.render()
assert frame.ndim == 3 and frame.std() > 10
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def test_drawing_leaves_matplotlibs_backend_alone(tmp_path):
    result = subprocess.run(
        [sys.executable, "-c", BACKEND_CODE, str(tmp_path)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["svg", "False"]
    for name in ("fig6.png", "fig9.png", "run.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
