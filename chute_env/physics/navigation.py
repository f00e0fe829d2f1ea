"""Compiled navigation solution of ``navigation="flight"`` (sensors: chute_env.hardware).

Lateral channel: an inertial solution (IMU-propagated from entry) corrected by terrain-relative
position fixes through an error-state Kalman filter.  Its state is the inertial solution's
error e = (position, velocity, accelerometer bias); the true error evolves as

    e_y' = e_y + dt e_v + dt^2 / 2 b,   e_v' = e_v + dt b + w,   b' = b,   w ~ N(0, q dt)

(q: the velocity random walk squared), and a fix measures z = e_y + n, n ~ N(0, sigma_fix^2).
The filter propagates its estimate and covariance with the same model and updates them at each
fix; the policy observes truth + (e - e_hat) for the payload's lateral position and velocity.
Attitudes carry the IMU's alignment error plus its gyro bias integrated over time (backshell,
payload) or white noise (the canopy, inferred from the riser geometry); rates, altitude and
vertical speed white noise.  Everything random comes from the episode's noise stream (the
draws are passed in), so an episode's navigation errors replay with its noise seed.

``navigation="flight-v2"`` (:func:`step_batch_v2`) keeps the IMU, the prior and the filter and
changes the fixes and adds the radar (chute_env.hardware.NavigationConditions, per episode in
the nav row): a fix measures z = e_y + b + g, b the episode's map-tie bias, g a first-order
Gauss-Markov error g' = phi g + sigma sqrt(1 - phi^2) n, phi = exp(-dt_fix / tau), which the
filter fuses as white noise of sigma; the first fix comes a delay after the TRN start
altitude, a fix due while the payload (the camera's body) is off nadir or turning beyond the
LVS's limits is skipped; below the radar lock the filter fuses a ground-relative velocity
z_v = e_v + sigma_v n each control step, and the altitude's noise is a fraction of the range.
The canopy's attitude and rate are observed as 0 (their error NaN) unless asked for.

``nav`` (N, N_NAV) holds per vehicle the true and estimated errors, the covariance, the time of
the next fix and the attitude errors (and v2's state and conditions); ``sensors`` the flat
vector of the sensor figures.
"""

import math

from chute_env.physics import layout as L
from chute_env.physics.jit import fma, jit, jit_inline

# --- nav columns ---
(E_Y, E_V, E_B, H_Y, H_V, H_B) = range(6)  # true error, then the filter's estimate of it
P0 = 6  # 9 columns: the covariance, row-major
NEXT_FIX_S = 15
ATTITUDE_RAD = 16  # 3 columns: alignment error per body (parachute, backshell, payload)
GYRO_BIAS_RAD_S = 19  # 3 columns
# flight-v2: the Gauss-Markov fix error, the time of its last draw, the fixes fused and skipped
(GM_ERROR_M, LAST_FIX_S, FIXES, SKIPPED_FIXES) = range(22, 26)
# flight-v2: the episode's NavigationConditions, in its field order
(MAP_TIE_BIAS_M, TRN_SIGMA_M, TRN_TAU_S, FIRST_FIX_DELAY_S, MAX_OFF_NADIR_RAD, MAX_RATE_RAD_S,
 RADAR_LOCK_M, RADAR_VELOCITY_M_S, ALTITUDE_FRACTION) = range(26, 35)
N_NAV = 35
# --- sensors vector (NavigationSensors, in its field order) ---
(N_PRIOR_M, N_PRIOR_V, N_FIX_M, N_FIX_BELOW_M, N_FIX_PERIOD_S, N_ACCEL_BIAS, N_VRW, N_ATTITUDE,
 N_GYRO_BIAS, N_RATE, N_CANOPY_ATTITUDE, N_CANOPY_RATE, N_ALTITUDE, N_VZ) = range(14)
N_SENSORS = 14
N_START_DRAWS = 9  # per episode: the three true errors, three alignments, three gyro biases
N_STEP_DRAWS = 8  # per step: velocity walk, fix, altitude, vertical speed, canopy, three rates
N_STEP_DRAWS_V2 = 9  # flight-v2: those and the radar's lateral velocity
PAYLOAD = 2 * L.BODY
CANOPY_ATTITUDE, CANOPY_RATE = 4, 7  # observation indices flight-v2 does not observe


@jit_inline
def start(nav, sensors, draws):
    """One episode's initial errors (``draws``: N_START_DRAWS standard normals)."""
    sigma = (sensors[N_PRIOR_M], sensors[N_PRIOR_V], sensors[N_ACCEL_BIAS])
    for k in range(3):
        nav[E_Y + k] = sigma[k] * draws[k]
        nav[H_Y + k] = 0.0
        for m in range(3):
            nav[P0 + 3 * k + m] = sigma[k] ** 2 if k == m else 0.0
    nav[NEXT_FIX_S] = math.inf
    for body in range(3):
        alignment = sensors[N_CANOPY_ATTITUDE] if body == 0 else sensors[N_ATTITUDE]
        nav[ATTITUDE_RAD + body] = 0.0 if body == 0 else alignment * draws[3 + body]
        nav[GYRO_BIAS_RAD_S + body] = 0.0 if body == 0 else sensors[N_GYRO_BIAS] * draws[6 + body]


@jit_inline
def _dot3(a0, a1, a2, b0, b1, b2):
    """a . b summed as a BLAS 3 x 3 kernel sums it: a product, then fused multiply-adds in order
    (so the covariance keeps the bits of the matrix products this replaced, without their
    allocation and library call)."""
    return fma(a2, b2, fma(a1, b1, a0 * b0))


@jit_inline
def _times_row(f, r, p):
    """Row r of F P (both row-major 9-tuples)."""
    return (_dot3(f[3 * r], f[3 * r + 1], f[3 * r + 2], p[0], p[3], p[6]),
            _dot3(f[3 * r], f[3 * r + 1], f[3 * r + 2], p[1], p[4], p[7]),
            _dot3(f[3 * r], f[3 * r + 1], f[3 * r + 2], p[2], p[5], p[8]))


@jit_inline
def _propagate(nav, sensors, draws, dt):
    """The true errors and the filter over one control step (``draws[0]``: the walk)."""
    e_y, e_v, b = nav[E_Y], nav[E_V], nav[E_B]
    nav[E_Y] = e_y + dt * e_v + 0.5 * dt * dt * b
    nav[E_V] = e_v + dt * b + sensors[N_VRW] * math.sqrt(dt) * draws[0]
    h_y, h_v, h_b = nav[H_Y], nav[H_V], nav[H_B]
    nav[H_Y] = h_y + dt * h_v + 0.5 * dt * dt * h_b
    nav[H_V] = h_v + dt * h_b
    # P <- F P F^T + Q, F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]], Q = diag(0, q dt, 0)
    f = (1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0)
    p = (nav[P0], nav[P0 + 1], nav[P0 + 2], nav[P0 + 3], nav[P0 + 4], nav[P0 + 5], nav[P0 + 6],
         nav[P0 + 7], nav[P0 + 8])
    fp = (_times_row(f, 0, p), _times_row(f, 1, p), _times_row(f, 2, p))
    for r in range(3):  # (F P) F^T: row r of F P times row c of F
        for c in range(3):
            nav[P0 + 3 * r + c] = _dot3(fp[r][0], fp[r][1], fp[r][2], f[3 * c], f[3 * c + 1],
                                        f[3 * c + 2])
    nav[P0 + 4] += sensors[N_VRW] ** 2 * dt
    for body in range(3):
        nav[ATTITUDE_RAD + body] += nav[GYRO_BIAS_RAD_S + body] * dt


@jit_inline
def _fuse(nav, j, z, variance):
    """Kalman update with the measurement z of error state j (H = e_j), noise ``variance``."""
    s = nav[P0 + 4 * j] + variance  # H P H^T + R
    gain = (nav[P0 + j] / s, nav[P0 + 3 + j] / s, nav[P0 + 6 + j] / s)
    innovation = z - nav[H_Y + j]
    for k in range(3):
        nav[H_Y + k] += gain[k] * innovation
    row = (nav[P0 + 3 * j], nav[P0 + 3 * j + 1], nav[P0 + 3 * j + 2])  # P <- (I - K H) P
    for r in range(3):
        for c in range(3):
            nav[P0 + 3 * r + c] -= gain[r] * row[c]


@jit_inline
def advance(nav, sensors, draws, t_s, dt, payload_altitude_m):
    """Propagate the errors and the filter over one control step ending at ``t_s``; fuse a fix
    when one is due.  ``draws``: N_STEP_DRAWS standard normals."""
    _propagate(nav, sensors, draws, dt)
    if payload_altitude_m <= sensors[N_FIX_BELOW_M] and nav[NEXT_FIX_S] == math.inf:
        nav[NEXT_FIX_S] = t_s  # the first fix as soon as the terrain is in view
    if t_s >= nav[NEXT_FIX_S] - 1e-9:
        nav[NEXT_FIX_S] += sensors[N_FIX_PERIOD_S]
        _fuse(nav, 0, nav[E_Y] + sensors[N_FIX_M] * draws[1], sensors[N_FIX_M] ** 2)


@jit_inline
def _off_nadir_rad(theta):
    """|attitude from vertical| of a body axis at theta (-pi/2 hanging), wrapped to [0, pi]."""
    a = theta + 0.5 * math.pi
    return abs(a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi)))


@jit_inline
def advance_v2(nav, sensors, draws, t_s, dt, payload):
    """flight-v2: propagate, fuse the radar's velocity below its lock and a due, valid fix
    (``payload``: the payload's state block; ``draws``: N_STEP_DRAWS_V2 standard normals)."""
    _propagate(nav, sensors, draws, dt)
    altitude = payload[L.Z]
    if altitude <= nav[RADAR_LOCK_M]:
        sigma_v = nav[RADAR_VELOCITY_M_S]
        _fuse(nav, 1, nav[E_V] + sigma_v * draws[8], sigma_v * sigma_v)
    if altitude <= sensors[N_FIX_BELOW_M] and nav[NEXT_FIX_S] == math.inf:
        nav[NEXT_FIX_S] = t_s + nav[FIRST_FIX_DELAY_S]
    if t_s >= nav[NEXT_FIX_S] - 1e-9:
        nav[NEXT_FIX_S] += sensors[N_FIX_PERIOD_S]
        if (_off_nadir_rad(payload[L.THETA]) > nav[MAX_OFF_NADIR_RAD]
                or abs(payload[L.OMEGA]) > nav[MAX_RATE_RAD_S]):
            nav[SKIPPED_FIXES] += 1.0  # the camera swings: no landmark match
            return
        sigma = nav[TRN_SIGMA_M]
        if nav[LAST_FIX_S] == -math.inf:  # the first fix: the process's stationary spread
            nav[GM_ERROR_M] = sigma * draws[1]
        else:
            phi = math.exp(-(t_s - nav[LAST_FIX_S]) / nav[TRN_TAU_S])
            nav[GM_ERROR_M] = phi * nav[GM_ERROR_M] + sigma * math.sqrt(1.0 - phi * phi) * draws[1]
        nav[LAST_FIX_S] = t_s
        nav[FIXES] += 1.0
        _fuse(nav, 0, nav[E_Y] + nav[MAP_TIE_BIAS_M] + nav[GM_ERROR_M], sigma * sigma)


@jit_inline
def observe(i, nav, sensors, draws, states, obs_index, obs_offset, inv_scale, limit, obs,
            error):
    """Row i's observation of the navigation solution (the layout and scaling of the truth's)
    and ``error[i]``: solution - truth of the ten observed quantities [SI]."""
    s = states[i]
    noise = (nav[E_Y] - nav[H_Y], nav[E_V] - nav[H_V], sensors[N_ALTITUDE] * draws[2],
             sensors[N_VZ] * draws[3], sensors[N_CANOPY_ATTITUDE] * draws[4],
             nav[ATTITUDE_RAD + 1], nav[ATTITUDE_RAD + 2], sensors[N_CANOPY_RATE] * draws[5],
             sensors[N_RATE] * draws[6], sensors[N_RATE] * draws[7])
    for k in range(obs_index.shape[0]):
        error[i, k] = noise[k]
        x = (s[obs_index[k]] + obs_offset[k] + noise[k]) * inv_scale[k]
        obs[i, k] = min(max(x, -limit), limit)


@jit_inline
def observe_v2(i, nav, sensors, draws, states, obs_index, obs_offset, inv_scale, limit, obs,
               error, observe_canopy):
    """flight-v2's observation: the radar's altitude and vertical speed below its lock, the
    canopy's attitude and rate 0 (error NaN) unless ``observe_canopy``."""
    s = states[i]
    below = s[PAYLOAD + L.Z] <= nav[RADAR_LOCK_M]
    sigma_z = nav[ALTITUDE_FRACTION] * max(s[PAYLOAD + L.Z], 0.0) if below else sensors[N_ALTITUDE]
    sigma_vz = nav[RADAR_VELOCITY_M_S] if below else sensors[N_VZ]
    noise = (nav[E_Y] - nav[H_Y], nav[E_V] - nav[H_V], sigma_z * draws[2], sigma_vz * draws[3],
             sensors[N_CANOPY_ATTITUDE] * draws[4], nav[ATTITUDE_RAD + 1], nav[ATTITUDE_RAD + 2],
             sensors[N_CANOPY_RATE] * draws[5], sensors[N_RATE] * draws[6],
             sensors[N_RATE] * draws[7])
    for k in range(obs_index.shape[0]):
        if not observe_canopy and (k == CANOPY_ATTITUDE or k == CANOPY_RATE):
            error[i, k] = math.nan
            obs[i, k] = 0.0
            continue
        error[i, k] = noise[k]
        x = (s[obs_index[k]] + obs_offset[k] + noise[k]) * inv_scale[k]
        obs[i, k] = min(max(x, -limit), limit)


@jit_inline
def start_v2(nav, conditions):
    """flight-v2's state and the episode's NavigationConditions into its nav row."""
    nav[GM_ERROR_M], nav[LAST_FIX_S], nav[FIXES], nav[SKIPPED_FIXES] = 0.0, -math.inf, 0.0, 0.0
    for k in range(conditions.shape[0]):
        nav[MAP_TIE_BIAS_M + k] = conditions[k]


@jit
def start_slot_v2(i, nav, sensors, conditions, start_draws, step_draws, states, obs_index,
                  obs_offset, inv_scale, limit, obs, error, observe_canopy):
    """A new flight-v2 episode in row i (``conditions``: its NavigationConditions' numbers)."""
    start(nav[i], sensors, start_draws)
    start_v2(nav[i], conditions)
    observe_v2(i, nav[i], sensors, step_draws, states, obs_index, obs_offset, inv_scale, limit,
               obs, error, observe_canopy)


@jit
def start_slot(i, nav, sensors, start_draws, step_draws, states, obs_index, obs_offset,
               inv_scale, limit, obs, error):
    """A new episode in row i: its initial errors and first observation."""
    start(nav[i], sensors, start_draws)
    observe(i, nav[i], sensors, step_draws, states, obs_index, obs_offset, inv_scale, limit,
            obs, error)


@jit_inline
def _delay(i, history, obs):
    """Row i sees its observation ``history.shape[1] - 1`` control steps late: this step's
    enters the history, the oldest is observed."""
    h = history[i]
    for lag in range(h.shape[0] - 1, 0, -1):
        for k in range(obs.shape[1]):
            h[lag, k] = h[lag - 1, k]
    for k in range(obs.shape[1]):
        h[0, k] = obs[i, k]
        obs[i, k] = h[h.shape[0] - 1, k]


@jit
def step_batch(nav, sensors, draws, states, times_s, dt, obs_index, obs_offset, inv_scale,
               limit, obs, error, history):
    """Every row after a control step: propagate, fuse a due fix, observe (``history``: the
    latency's buffer of observations)."""
    for i in range(nav.shape[0]):
        advance(nav[i], sensors, draws[i], times_s[i], dt, states[i, PAYLOAD + L.Z])
        observe(i, nav[i], sensors, draws[i], states, obs_index, obs_offset, inv_scale, limit,
                obs, error)
        _delay(i, history, obs)


@jit
def step_batch_v2(nav, sensors, draws, states, times_s, dt, obs_index, obs_offset, inv_scale,
                  limit, obs, error, history, observe_canopy):
    """flight-v2's :func:`step_batch`."""
    for i in range(nav.shape[0]):
        advance_v2(nav[i], sensors, draws[i], times_s[i], dt, states[i, PAYLOAD:PAYLOAD + L.BODY])
        observe_v2(i, nav[i], sensors, draws[i], states, obs_index, obs_offset, inv_scale, limit,
                   obs, error, observe_canopy)
        _delay(i, history, obs)
