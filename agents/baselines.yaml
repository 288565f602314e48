# Baseline gains, tuned by `regen-suspension tune`
# (src/regen_suspension/studies/tuning.py, grids in tuning.GRIDS):
# least mean a_w (groundhook: rms dynamic tyre load) at no less mean harvest than the comfort-best fixed load; if no point meets it, the least shortfall,
# on the tuning roads numpy default_rng(1000 + s), s = 0..5,
# disjoint from the evaluation roads (simulate's seeds 0, 1, ...); one cell.
tuning:
  cell:
    rsa_preset: vehicle_v1
    vehicle: passenger_v1
    road_class: C
    speed_m_s: 20.0
    duration_s: 60.0
    warmup_s: 5.0
  tuning_seeds: numpy default_rng(1000 + s), s = 0..5
  objective: 'least mean a_w (groundhook: rms dynamic tyre load) at no less mean harvest
    than the comfort-best fixed load; if no point meets it, the least shortfall'
  fixed_load:
    best_damping_n_s_per_m: 240.0
    weighted_rms_accel: 0.8649857707094416
    mean_harvested_power_w: 31.436084113141973
    rms_dynamic_tire_load_ratio: 0.3531276357213873
  version: 0.1.0
  git_commit: fe2ec8bc2103f276c81e153cc7116ba344bc05ef
laws:
  skyhook:
    gains:
      sky_damping_n_s_per_m: 3500.0
      min_damping_n_s_per_m: 140.0
      max_damping_n_s_per_m: 500.0
    feasible: true
    objective: weighted_rms_accel
    points: 51
    at_grid_edge: []
    tuning_metrics:
      weighted_rms_accel: 0.8072684003447863
      mean_harvested_power_w: 31.683403410282548
      rms_dynamic_tire_load_ratio: 0.3429569327384909
  skyhook-on-off:
    gains:
      min_damping_n_s_per_m: 75.0
      max_damping_n_s_per_m: 400.0
    feasible: true
    objective: weighted_rms_accel
    points: 16
    at_grid_edge: []
    tuning_metrics:
      weighted_rms_accel: 0.8055656644196901
      mean_harvested_power_w: 31.473177989330566
      rms_dynamic_tire_load_ratio: 0.34221521322025156
  groundhook:
    gains:
      ground_damping_n_s_per_m: 1000.0
      min_damping_n_s_per_m: 1264.197530864198
    feasible: true
    objective: rms_dynamic_tire_load_ratio
    points: 23
    at_grid_edge: []
    tuning_metrics:
      weighted_rms_accel: 1.2178668045435106
      mean_harvested_power_w: 34.52677644779593
      rms_dynamic_tire_load_ratio: 0.22889493362117738
  hybrid:
    gains:
      sky_share: 0.95
      sky_damping_n_s_per_m: 1800.0
      ground_damping_n_s_per_m: 1200.0
      min_damping_n_s_per_m: 170.0
      max_damping_n_s_per_m: 800.0
    feasible: true
    objective: weighted_rms_accel
    points: 20
    at_grid_edge: []
    tuning_metrics:
      weighted_rms_accel: 0.8068833173877076
      mean_harvested_power_w: 31.49052855817361
      rms_dynamic_tire_load_ratio: 0.3448019423741313
  mixed-sh-add:
    gains:
      min_damping_n_s_per_m: 170.0
      max_damping_n_s_per_m: 500.0
      crossover_rad_s: 9.0
    feasible: true
    objective: weighted_rms_accel
    points: 27
    at_grid_edge: []
    tuning_metrics:
      weighted_rms_accel: 0.8088801904066907
      mean_harvested_power_w: 31.453106305911614
      rms_dynamic_tire_load_ratio: 0.3441713391510113
  lqr:
    gains:
      travel_weight_1_per_s4: 0.1111111111111111
      tyre_weight_1_per_s4: 0.010000000000000002
      force_weight_1_per_kg2: 1.0e-05
      min_damping_n_s_per_m: 120.41666666666667
      max_damping_n_s_per_m: 500.0
    feasible: true
    objective: weighted_rms_accel
    points: 172
    at_grid_edge:
    - tyre_weight_1_per_s4
    tuning_metrics:
      weighted_rms_accel: 0.8098264564047465
      mean_harvested_power_w: 31.51696511172565
      rms_dynamic_tire_load_ratio: 0.34493759904957827
