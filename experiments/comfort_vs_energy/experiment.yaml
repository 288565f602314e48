# The comfort-vs-energy benchmark (issue 9): `regen-suspension benchmark experiments/comfort_vs_energy/experiment.yaml`.
# Every entry drives the same roads: road seed k of a class is simulate's --seed k.
name: comfort_vs_energy
question: >-
  On each ISO 8608 road class and speed, what ride comfort (ISO 2631-1 a_w), harvested energy
  and road holding does the vehicle-scale RSA give at its best fixed load, what does each
  semi-active law gain or lose against that, and how do the passive and hydraulic dampers
  compare?
rsa_preset: vehicle_v1
vehicle: passenger_v1
road_classes: [A, B, C, D, E]
speeds_m_s: [10, 20, 30]
seeds: 0-9
duration_s: 60
warmup_s: 5
# constant loads, each named by the wheel damping it gives at the static stroke (N s/m), 0 the
# open circuit; about sqrt(2) apart from 35 to 2300 (class E at 30 m/s needs 1600), denser
# below 35 where classes A and B find their optimum
fixed_loads_n_s_per_m: [0, 10, 20, 35, 50, 70, 100, 140, 200, 280, 400, 560, 800, 1100, 1600, 2300]
controllers:
  - controller: fixed-load
    label: nominal
    # no load_resistance_ohm: the preset's nominal load
  - controller: skyhook
  - controller: skyhook
    sensors: true
  - controller: skyhook-on-off
  - controller: groundhook
  - controller: hybrid
  - controller: mixed-sh-add
  - controller: lqr
  - controller: lqr
    sensors: true
  - controller: passive
    params: {damping_n_s_per_m: 1200}
  - controller: hydraulic
trace:
  labels: [best-fixed, skyhook, mixed-sh-add]
  road_class: C
  speed_m_s: 20
  seed: 0
  start_s: 20
  seconds: 4
workers: 1
