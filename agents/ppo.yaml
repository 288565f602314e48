# PPO hyperparameters in rl-baselines3-zoo's format: one entry per env id (`regen-suspension
# train --env ID`; `--config FILE` for another file). policy_kwargs and normalize may be YAML
# mappings or the zoo's dict(...) strings (read without eval). What was tried and what mattered:
# agents/README.md, "PPO".
regen_suspension/QuarterCarRSA-v1:
  n_envs: 64
  n_timesteps: !!float 1e7
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}   # VecNormalize; its gamma is PPO's
  frame_stack: 4
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0, activation_fn=nn.Tanh)"

regen_suspension/QuarterCarRSA-v0:
  n_envs: 64
  n_timesteps: !!float 1e7
  policy: MlpPolicy
  normalize: true
  frame_stack: 4
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
