"""The environment layer's use of the simulator's read API: it reads the simulator only through its
methods, and the task follows a replaced road array."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import regen_suspension
from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.envs.task import QuarterCarTask

SHORT = {"episode_duration_s": 1.0}


def test_the_task_follows_a_replaced_road_array():
    """A restart onto a longer road replaces the simulator's road array: the observation's
    road preview must read the new road."""
    config = QuarterCarEnvConfig(**SHORT, observation={"preview_distances_m": [5.0]})
    task = QuarterCarTask(config, 2)
    task.reset([0, 1], [0, 1], [None, None])
    task.step(np.zeros(2))
    task.reset([1], [7], [{"speed": 60.0}])  # a three times longer road
    obs = task.observe()
    sim = task.sim
    preview = sim.road_ahead_m(1, [5.0])[0] - sim.sensor(1, "road_m")
    assert obs[1, 7] == np.float32(preview)
    assert task.speed_m_s[1] == 60.0 and task.episode_time_s[1] == 0.0


def test_the_env_layer_reads_the_simulator_only_through_its_api():
    """No module of envs/ or agents/ reads the simulator's own arrays (y, stats, sensors,
    road, ...): only its methods and the read API."""
    public = {
        "reset", "reset_cars", "step", "step_trusted", "run", "restart_statistics", "sums",
        "failure_reason", "kernel_view", "packed", "raise_off_road",
        "car_time_s", "car_speed_m_s", "car_position_m", "road_ahead_m", "sensor",
        "sensor_readings", "car_state",
    }  # fmt: skip
    package = Path(regen_suspension.__file__).parent
    used = {}
    for folder in ("envs", "agents"):
        for path in (package / folder).glob("*.py"):
            for name in re.findall(r"\bsim\.(\w+)", path.read_text()):
                used.setdefault(name, set()).add(path.name)
    assert used, "the pattern finds the simulator's uses"
    private = {name: files for name, files in used.items() if name not in public}
    assert not private, private
    for path in (package / "envs").glob("*.py"):
        assert "simulation.simulator import (" not in path.read_text(), path.name  # layout
