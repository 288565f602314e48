"""Array layouts of the batched simulator: the contract between the compiled kernel and its
readers (the simulator, the environments' compiled bookkeeping, rendering).

Each physics model owns the layout of its own kernel parameters next to its formulas
(:mod:`.quarter_car`, :mod:`.damper`, :mod:`.absorber`); this module holds only what the
simulator itself lays out: the per-car state, running statistics, sensors and traces.
"""

from __future__ import annotations

from ..common.columns import COLUMNS

# -- per-car state: positions and velocities (m, m/s), armature current (A), energies (J) ------
# then E_ROAD_ABS: ∫ |road power| dt, the energy throughput that scales the ledger error; ZN,
# VN: the top mount's node (m, m/s), without a mount never advanced (and unread)
(ZS, ZU, VS, VU, CURRENT, E_ROAD, E_TYRE, E_STOP, E_DAMPER, E_HARVESTED, E_COPPER, E_THRESHOLD,
 E_FRICTION, E_CONVERTER, E_BRAKE, E_MOUNT, E_ROAD_ABS, ZN, VN, N_STATE, *_) = COLUMNS  # fmt: skip
ENERGY_NAMES = (
    "road_input", "tire_damping", "end_stop_damping", "damper", "harvested", "copper",
    "threshold", "friction", "converter", "brake", "mount",
)  # fmt: skip
assert len(ENERGY_NAMES) == E_MOUNT + 1 - E_ROAD  # one name per energy, E_ROAD .. E_MOUNT

# -- per-sample auxiliary outputs of the right-hand side ----------------------------------------
# the sensor channels, then the kernel's own step-size inputs: b at the wheel (kg), the port's
# damping at the wheel (N s/m), the armature current's decay rate λ (1/s)
(X_AS, X_AU, X_S, X_SD, X_FT, X_PHARV, X_STROKE, X_CURRENT, X_ROTOR, X_INERTANCE, X_DAMPING,
 X_DECAY, N_AUX_ALL, *_) = COLUMNS  # fmt: skip
N_AUX = X_INERTANCE  # the sensor channels
#: channels of ``QuarterCarSimulator.sensors``: the auxiliary outputs at the end of the last
#: control interval, then the road elevation under the tyre
SENSOR_NAMES = (
    "body_accel_m_s2", "wheel_accel_m_s2", "deflection_m", "deflection_rate_m_s",
    "tire_force_n", "harvested_power_w", "stroke_m", "current_a", "rotor_speed_rad_s", "road_m",
)  # fmt: skip
N_SENSOR = N_AUX + 1
assert len(SENSOR_NAMES) == N_SENSOR

# -- per-car running statistics (rectangle rule over the physics samples) ----------------------
(S_TIME, S_AW2, S_AW4, S_AWMAX, S_AS2, S_S2, S_SMAX, S_DF2, S_LIFTOFF, S_BUMP_HITS,
 S_REBOUND_HITS, S_IN_BUMP, S_IN_REBOUND, S_SOLID_MAX, S_FINE_STEPS,
 N_STATS, *_) = COLUMNS  # fmt: skip

# -- recorded trace channels ---------------------------------------------------------------------
TRACE_NAMES = (
    "time_s", "road_m", "body_m", "wheel_m", "deflection_m", "body_accel_m_s2",
    "weighted_accel_m_s2", "tire_force_n", "harvested_power_w", "stroke_m",
)  # fmt: skip
N_TRACE = len(TRACE_NAMES)

# -- per-car battery state: state of charge, energy stored (J), energy curtailed (J) -------------
B_SOC, B_STORED, B_CURTAILED, N_BATTERY, *_ = COLUMNS

# -- per-car status codes (``QuarterCarSimulator.status``): a failed car is frozen ---------------
FAILURE_NONE, FAILURE_STROKE, FAILURE_NONFINITE = 0, 1, 2
