"""What the training tests share: a training that takes about a second."""

from pathlib import Path

#: the run folder's name of env v1 (the zoo's: "/" as "-")
RUN_NAME = "regen_suspension-QuarterCarRSA-v1"
#: PPO hyperparameters of a training that takes about a second (agents/ppo.yaml's format)
TINY_PPO = """\
regen_suspension/QuarterCarRSA-v1:
  n_envs: 4
  n_timesteps: 1536
  normalize: true
  frame_stack: 2
  n_steps: 32
  batch_size: 64
  n_epochs: 2
  learning_rate: lin_3e-4
  policy_kwargs: "dict(net_arch=[16, 16], log_std_init=-1.0)"
"""

#: train()'s arguments for the tiny runs: evaluations and checkpoints every few rollouts
TRAIN_ARGS = {"eval_freq": 256, "save_freq": 512, "eval_episodes": 2,
        "overrides": {"episode_duration_s": 2.0}}  # fmt: skip


def write_file(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path
