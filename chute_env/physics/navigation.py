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

``nav`` (N, N_NAV) holds per vehicle the true and estimated errors, the covariance, the time of
the next fix and the attitude errors; ``sensors`` the flat vector of the sensor figures.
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
N_NAV = 22
# --- sensors vector (NavigationSensors, in its field order) ---
(N_PRIOR_M, N_PRIOR_V, N_FIX_M, N_FIX_BELOW_M, N_FIX_PERIOD_S, N_ACCEL_BIAS, N_VRW, N_ATTITUDE,
 N_GYRO_BIAS, N_RATE, N_CANOPY_ATTITUDE, N_CANOPY_RATE, N_ALTITUDE, N_VZ) = range(14)
N_SENSORS = 14
N_START_DRAWS = 9  # per episode: the three true errors, three alignments, three gyro biases
N_STEP_DRAWS = 8  # per step: velocity walk, fix, altitude, vertical speed, canopy, three rates
PAYLOAD = 2 * L.BODY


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
def advance(nav, sensors, draws, t_s, dt, payload_altitude_m):
    """Propagate the errors and the filter over one control step ending at ``t_s``; fuse a fix
    when one is due.  ``draws``: N_STEP_DRAWS standard normals."""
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
    if payload_altitude_m <= sensors[N_FIX_BELOW_M] and nav[NEXT_FIX_S] == math.inf:
        nav[NEXT_FIX_S] = t_s  # the first fix as soon as the terrain is in view
    if t_s >= nav[NEXT_FIX_S] - 1e-9:
        nav[NEXT_FIX_S] += sensors[N_FIX_PERIOD_S]
        z = nav[E_Y] + sensors[N_FIX_M] * draws[1]
        s = nav[P0] + sensors[N_FIX_M] ** 2  # H P H^T + R, H = [1, 0, 0]
        gain = (nav[P0] / s, nav[P0 + 3] / s, nav[P0 + 6] / s)
        innovation = z - nav[H_Y]
        for k in range(3):
            nav[H_Y + k] += gain[k] * innovation
        row = (nav[P0], nav[P0 + 1], nav[P0 + 2])  # P <- (I - K H) P
        for r in range(3):
            for c in range(3):
                nav[P0 + 3 * r + c] -= gain[r] * row[c]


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
