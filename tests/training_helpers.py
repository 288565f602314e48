"""What the training tests share: a training that takes about a second."""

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
