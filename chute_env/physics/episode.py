"""Compiled episode bookkeeping of N descents: one control step of every vehicle in one call.

The single env (N = 1, :func:`step_batch`) and the vector env (:func:`step_batch_parallel`)
step through the same per-vehicle code; nothing here knows about Gymnasium.  For each vehicle
a step integrates the multibody over one control period (the ideal thrust held, or the pulsed
thrusters' history per physics step: ``chute_env.physics.thrusters``), then updates the
episode's record in row i of ``book`` (columns below), decides termination (payload at the
hand-over altitude) and truncation (numerical failure, time limit), interpolates the payload's
crossing of the hand-over altitude, computes the reward terms and the next observation.

Arrays (float64 unless stated): ``states`` (N, 18), ``params`` (N, N_PARAMS), ``wind_params``
(N, N_WIND), ``tables`` (N, T), ``compression`` (N, 2), ``status`` (N,) int64, ``actions``
(N,) in [-1, 1], ``book`` (N, N_BOOK), ``outcome`` (N, N_OUTCOME) bool, ``terms`` (N, N_TERMS + 1),
``noise`` (N, N_OBS) navigation noise added before scaling, ``obs`` (N, N_OBS + observe_wind)
float32.  ``settings`` is the flat vector of the env's settings (``S_*`` indices).
"""

import math

import numba
import numpy as np

from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.physics import thrusters as T
from chute_env.physics.jit import jit, jit_inline, jit_parallel

# --- book columns (one row per vehicle) ---
(T_S, STEPS, IMPULSE_N_S, SATURATED_S, ERROR_M, FINAL_Y_M, FINAL_VY_M_S, WIND_M_S, THRUST_N,
 MAX_THRUST_N, EXHAUST_SPEED_M_S) = range(11)
PEAK_RAD = 11  # 3 columns: peak |attitude from vertical| per body over the control steps
SUMSQ_RAD2 = 14  # 3 columns: sum over the control steps of (attitude from vertical)^2
THRUSTERS = 17  # the pulsed thrusters' conditions and state (chute_env.physics.thrusters)
N_BOOK = THRUSTERS + T.N_THRUSTER_COLUMNS
# --- outcome columns ---
TERMINATED, TRUNCATED, SUCCESS, FAILED = range(4)
N_OUTCOME = 4
# --- reward terms (weights: chute_env.envs.spec.RewardWeights; the env docstring's Rewards) ---
TERM_NAMES = ("progress", "propellant", "attitude", "miss", "lateral_speed", "success")
N_TERMS = 6
REWARD = 6  # the last column of ``terms``: the step's reward, the sum of the six terms
# --- settings vector ---
(S_CONTROL_DT, S_PHYSICS_DT, S_SUBSTEPS, S_HANDOVER_M, S_RADIUS_M, S_MAX_STEPS, S_COP_M,
 S_W_PROGRESS, S_W_MISS, S_W_LATERAL, S_W_SUCCESS, S_W_PROPELLANT, S_W_ATTITUDE,
 S_NOISE_ON, S_OBSERVE_WIND, S_WIND_SCALE, S_OBS_LIMIT, S_PULSED, S_OBSERVE_PROPELLANT,
 S_PROPELLANT_SCALE_KG) = range(20)
N_SETTINGS = 20
PAYLOAD = 2 * L.BODY


def attitude_from_vertical(theta_rad):
    """theta + 90 deg wrapped to [-180, 180) deg [rad]: a body's tilt from hanging vertically.

    The one definition used by the env, the evaluation, the paper reproduction and rendering
    (floats or numpy arrays); a tumble does not grow without bound.
    """
    return (theta_rad + 1.5 * math.pi) % (2.0 * math.pi) - math.pi


_attitude = jit_inline(attitude_from_vertical)


@jit_inline
def _observe(i, states, book, settings, obs_index, obs_offset, inv_scale, noise, obs):
    """Row i of the observation (chute_env.envs.spec: offset, noise, scale, clip, float32)."""
    limit = settings[S_OBS_LIMIT]
    for k in range(obs_index.shape[0]):
        x = states[i, obs_index[k]] + obs_offset[k]
        if settings[S_NOISE_ON] != 0.0:
            x += noise[i, k]
        x *= inv_scale[k]
        obs[i, k] = min(max(x, -limit), limit)
    k = obs_index.shape[0]
    if settings[S_OBSERVE_WIND] != 0.0:
        x = book[i, WIND_M_S] / settings[S_WIND_SCALE]
        obs[i, k] = min(max(x, -limit), limit)
        k += 1
    if settings[S_OBSERVE_PROPELLANT] != 0.0:  # the pulsed thrusters' tank [kg] / its scale
        left = (book[i, THRUSTERS + T.TH_PROPELLANT_KG]
                - book[i, IMPULSE_N_S] / book[i, EXHAUST_SPEED_M_S])
        obs[i, k] = min(max(left, 0.0) / settings[S_PROPELLANT_SCALE_KG], limit)


@jit_inline
def _wind_at_force_point(i, states, wind_params, tables, book, settings):
    """Wind at the canopy force point, where the aerodynamics take it (kernel.multibody_rhs)."""
    z = states[i, L.Z] - settings[S_COP_M] * math.sin(states[i, L.THETA])
    book[i, WIND_M_S] = kernel.wind_speed(wind_params[i], tables[i], z, book[i, T_S])


@jit
def start_slot(i, states, wind_params, tables, book, settings, obs_index, obs_offset, inv_scale,
               noise, obs):
    """After a reset of row i (state, parameters and book loaded): its wind and observation."""
    _wind_at_force_point(i, states, wind_params, tables, book, settings)
    _observe(i, states, book, settings, obs_index, obs_offset, inv_scale, noise, obs)


@jit_inline
def _step_slot(i, model, states, params, aero, wind_params, tables, compression, status,
               actions, book, outcome, terms, settings, obs_index, obs_offset, inv_scale, noise,
               obs):
    s = states[i]
    b = book[i]
    a = actions[i]
    y0, z0, vy0 = s[PAYLOAD + L.Y], s[PAYLOAD + L.Z], s[PAYLOAD + L.VY]
    dt = settings[S_CONTROL_DT]
    substeps = int(settings[S_SUBSTEPS])
    if settings[S_PULSED] == 0.0:  # the ideal thruster: a * T_max held over the period
        thrust = a * b[MAX_THRUST_N]
        status[i] = kernel.integrate(model, s, params[i], aero, wind_params[i], tables[i],
                                     thrust, b[T_S], settings[S_PHYSICS_DT], substeps,
                                     compression[i])
        impulse = abs(thrust) * dt
    else:  # the pulsed pair: its thrust history within the period, per physics step
        lateral, axial = np.empty(substeps), np.empty(substeps)
        impulse = T.period_thrust(b, THRUSTERS, a, b[T_S], dt, settings[S_PHYSICS_DT],
                                  b[MAX_THRUST_N], b[EXHAUST_SPEED_M_S], b[IMPULSE_N_S], z0,
                                  lateral, axial)
        status[i] = kernel.integrate_profile(model, s, params[i], aero, wind_params[i],
                                             tables[i], lateral, axial, b[T_S],
                                             settings[S_PHYSICS_DT], compression[i])
        thrust = lateral.mean()  # the period's mean lateral force (info["thrust_n"])
    b[T_S] += dt
    b[STEPS] += 1.0
    b[THRUST_N] = thrust
    b[IMPULSE_N_S] += impulse
    if abs(a) >= 1.0:
        b[SATURATED_S] += dt
    attitude_sq = 0.0
    for body in range(L.N_BODIES):
        d = _attitude(s[body * L.BODY + L.THETA])
        b[PEAK_RAD + body] = max(b[PEAK_RAD + body], abs(d))
        b[SUMSQ_RAD2 + body] += d * d
        attitude_sq += d ** 2

    y, z, vy = s[PAYLOAD + L.Y], s[PAYLOAD + L.Z], s[PAYLOAD + L.VY]
    failed = status[i] != kernel.OK
    handover = settings[S_HANDOVER_M]
    terminated = z <= handover and not failed
    truncated = failed or (b[STEPS] >= settings[S_MAX_STEPS] and not terminated)
    if terminated:  # linear interpolation to the hand-over altitude within the step
        f = min(max((z0 - handover) / max(z0 - z, 1e-12), 0.0), 1.0)
        y = y0 + f * (y - y0)
        vy = vy0 + f * (vy - vy0)
    error = abs(y)
    success = terminated and error <= settings[S_RADIUS_M]
    end = 1.0 if terminated else 0.0
    t = terms[i]
    t[0] = settings[S_W_PROGRESS] * (b[ERROR_M] - error) / 100.0
    t[1] = -settings[S_W_PROPELLANT] * impulse / b[EXHAUST_SPEED_M_S]
    t[2] = -settings[S_W_ATTITUDE] * (attitude_sq * dt)
    t[3] = -settings[S_W_MISS] * error / 100.0 * end
    t[4] = -settings[S_W_LATERAL] * abs(vy) * end
    t[5] = settings[S_W_SUCCESS] * (1.0 if success else 0.0)
    if failed:  # the state after a divergence says nothing: no reward for it
        for k in range(N_TERMS):
            t[k] = 0.0
    t[REWARD] = t[0] + t[1] + t[2] + t[3] + t[4] + t[5]  # in the order of TERM_NAMES
    b[ERROR_M] = error
    b[FINAL_Y_M] = y
    b[FINAL_VY_M_S] = vy
    outcome[i, TERMINATED] = terminated
    outcome[i, TRUNCATED] = truncated
    outcome[i, SUCCESS] = success
    outcome[i, FAILED] = failed
    _wind_at_force_point(i, states, wind_params, tables, book, settings)
    _observe(i, states, book, settings, obs_index, obs_offset, inv_scale, noise, obs)


@jit
def step_batch(model, states, params, aero, wind_params, tables, compression, status, actions,
               book, outcome, terms, settings, obs_index, obs_offset, inv_scale, noise, obs):
    """One control step of every vehicle, on the calling thread (the single env's path: it
    starts no thread pool, so the env stays safe in processes forked after a parallel call)."""
    for i in range(states.shape[0]):
        _step_slot(i, model, states, params, aero, wind_params, tables, compression, status,
                   actions, book, outcome, terms, settings, obs_index, obs_offset, inv_scale,
                   noise, obs)


@jit_parallel
def step_batch_parallel(model, states, params, aero, wind_params, tables, compression, status,
                        actions, book, outcome, terms, settings, obs_index, obs_offset,
                        inv_scale, noise, obs):
    """:func:`step_batch` as a parallel loop over numba's threads (the vector env's path with
    ``threads`` >= 2; the rows are independent, so the result does not depend on the thread
    count)."""
    for i in numba.prange(states.shape[0]):
        _step_slot(i, model, states, params, aero, wind_params, tables, compression, status,
                   actions, book, outcome, terms, settings, obs_index, obs_offset, inv_scale,
                   noise, obs)
