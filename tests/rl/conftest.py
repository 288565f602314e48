"""The tiny training runs the rl tests share (each trained once per session and only read)."""

from __future__ import annotations

from pathlib import Path

import pytest
from training_helpers import TINY_PPO, TRAIN_ARGS, write_file

from regen_suspension.rl.training import train


@pytest.fixture(scope="session")
def tiny(tmp_path_factory) -> Path:
    return write_file(tmp_path_factory.mktemp("hp"), "ppo.yaml", TINY_PPO)


@pytest.fixture(scope="session")
def uninterrupted(tiny, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "a"
    train(TRAIN_ARGS, run, tiny, progress=False)
    return run
