# regen_suspension/QuarterCarRSA-v1: the default specification (SI units). Against v0: the
# vehicle-scale RSA from datasheets on its corner, a logarithmic action map centred on the
# preset's nominal load, and an energy weight at the semi-active front's exchange rate
# (docs/control.md, "Env v1"). Every key is validated; omitted keys take the defaults.
vehicle: passenger_v1         # 250 kg / 35 kg corner with the RSA's masses, tyre damping, top mount
rsa_preset: vehicle_v1        # datasheet PMSM, sized gears, 48 V converter (docs/physics.md §8.2)
road_classes: [C]             # ISO 8608 classes drawn per episode
speed_range_m_s: [20.0, 20.0] # uniform per episode (m/s)
episode_duration_s: 30.0      # truncation (s)
simulation:
  physics_step_s: 0.001       # RK4 step (s)
  control_interval_s: 0.01    # action hold (s)
  integrator: rk4
  lead_in_s: 0.1              # the road blends in from level over this time (s)
action:
  scale: log                  # c(a) = c_min (c_max / c_min)^((a + 1)/2)
  min_damping_n_s_per_m: 50.0   # at a = -1
  max_damping_n_s_per_m: 3200.0 # at a = +1; a = 0: 400 N s/m, the preset's nominal load
  rate_limit_per_s: null
observation:
  mode: sensors               # sensors | full_state
  noise_std: {}
  preview_distances_m: []
  # the body velocity as the sensor laws estimate it (leaky integrator of the accelerometer,
  # 0.2 Hz): without it a sensors-only MLP policy cannot integrate the body mode (1.2 Hz)
  body_velocity_estimate_hz: 0.2
reward:
  # energy 0.019 per W: inside 0.0165-0.0215, the weights that make the reward's optimum on the
  # semi-active front the first point with no less harvest than the best fixed load
  # (python benchmarks/reward_exchange_rate.py); v0's 0.01 drifts to less harvest
  weights: {comfort: 1.0, energy: 0.019, travel: 0.1, end_stop: 1.0, road_holding: 0.0}
  preference: false
  travel_scale_m: 0.075
termination:
  on_end_stop_hit: false
