"""Index layout of the kernel's flat arrays (the one place it is written down).

State vector, per body i = 0 (parachute), 1 (backshell), 2 (payload), at offset 6 i:
    y [m] horizontal, z [m] altitude (up), theta [rad] direction of the body axis pointing down
    the chain (-pi/2 hanging vertically), vy [m/s], vz [m/s], omega [rad/s].
The rigid-body model (Sec. IV) uses one such block for the system COM.
"""

Y, Z, THETA, VY, VZ, OMEGA = range(6)
BODY = 6
N_BODIES = 3
N_STATE = BODY * N_BODIES
N_RIGID = BODY

# Parameter vector (filled by chute_env.params.pack)
(M1, I1, M2, I2, M3, I3,
 L1A, L2A, L2B, L3B, K_A, K_B, LEN_A, LEN_B, TENSION_ONLY,
 SREF, D0, Z_COP, ADDED_VOLUME, ADDED_RADIUS2,
 MU, R_MARS, DENSITY_SCALE, AERO_SCALE, AIRSPEED_AT_POINT, AERO_ON, GRAVITY_ON,
 P0, P_DECAY, T_UP0, T_UP_SLOPE, T_LO0, T_LO_SLOPE, T_SWITCH, GAS_R,
 RB_MASS, RB_INERTIA, RB_ARM_PC, RB_ARM_BS) = range(39)
N_PARAMS = 39

# Wind parameter vector (filled by chute_env.wind.WindField.build)
(GUST_SPEED, GUST_TOP, GUST_BOTTOM, GUST_RAMP,
 SINE_AMPLITUDE, SINE_OMEGA, SINE_PHASE, TABLE_Z0, TABLE_DZ,
 UPDRAFT_SPEED, UPDRAFT_TOP, UPDRAFT_BOTTOM, UPDRAFT_RAMP) = range(13)
N_WIND = 13

# Aerodynamic table rows (chute_env.aerodynamics.coefficient_table), on a uniform grid of the
# angle of attack from -pi to pi inclusive
CD_ROW, CL_ROW, CM_ROW = range(3)
