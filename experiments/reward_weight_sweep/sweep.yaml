# How the comfort-energy weight moves a trained policy along the front (issue 11):
# `regen-suspension sweep experiments/reward_weight_sweep/sweep.yaml` (local Ray, ~10 min).
name: reward_weight_sweep
question: >-
  How does the reward's energy weight move a PPO load controller trained on env v1 (class C at
  20 m/s) along the comfort-energy front, and how much do training seeds scatter it?
env: regen_suspension/QuarterCarRSA-v1
# 2 M steps a trial (the shipped policies had 10 M; the front's order is set by then), an
# evaluation on the 16 held-out roads every 500 k
train: {timesteps: 2000000, eval_freq: 500000, save_freq: 1000000, eval_episodes: 16}
seeds: [0, 1]
grid:
  override.reward.weights.energy: [0.008, 0.0125, 0.019, 0.03]
max_concurrent: 2
