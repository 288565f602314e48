# PPO load controllers against the fixed-load front and the semi-active baselines (issue 10):
# `regen-suspension benchmark experiments/ppo_vs_baselines/experiment.yaml`. The policies were
# trained on class C at 20 m/s only (env v1; training roads SeedSequence(10000 + 4096 s + i),
# held-out evaluation roads default_rng(20000 + k)): classes A, B, D, E and 10 and 30 m/s are
# unseen. Road seed k of a class is simulate's --seed k, the same roads for every entry.
name: ppo_vs_baselines
question: >-
  Do PPO load controllers trained on class C at 20 m/s lower ride comfort's a_w below the
  best fixed load at no less harvested power, and below the best semi-active law, on that
  cell and on road classes and speeds they never saw?
rsa_preset: vehicle_v1
vehicle: passenger_v1
road_classes: [A, B, C, D, E]
speeds_m_s: [10, 20, 30]
seeds: 0-9
duration_s: 60
warmup_s: 5
fixed_loads_n_s_per_m: [0, 10, 20, 35, 50, 70, 100, 140, 200, 280, 400, 560, 800, 1100, 1600, 2300]
controllers:
  # the default task (energy weight 0.019), three training seeds
  - controller: ppo:v1-seed0
  - controller: ppo:v1-seed1
  - controller: ppo:v1-seed2
  # the comfort-energy range: three lower energy weights (seed 0)
  - controller: ppo:v1-energy0.015
  - controller: ppo:v1-energy0.0125
  - controller: ppo:v1-energy0.010
  # a generalist: trained on classes B-D at 10-30 m/s with a payload of -50..+50 kg
  - controller: ppo:v1-bcd
  - controller: fixed-load
    label: nominal
  - controller: skyhook
    sensors: true
  - controller: skyhook-on-off
  - controller: hybrid
  - controller: mixed-sh-add
  - controller: lqr
    sensors: true
# the last-bit probe (docs/reproducibility.md): these entries again on every road moved up by one
# ulp; cells where a road's a_w moves by more than 1e-6 are marked chaotic
perturbation:
  labels: [open circuit, nominal, ppo-v1-energy0.0125]
trace:
  labels: [best-fixed, skyhook-sensors, ppo-v1-seed0]
  road_class: C
  speed_m_s: 20
  seed: 0
  start_s: 20
  seconds: 4
workers: 1
