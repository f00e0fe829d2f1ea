"""Guidance an EDL engineer would fly: a wind estimator on the observation, and three laws on it.

None of these reads a privileged input except :class:`PrivilegedMPC` (``mpc_wind``), which is the
causal reference: the MPC told the current wind at the canopy (env option ``observe_wind=True``),
not the future gusts.  All answer SB3's ``predict`` like ``agents.baselines``; their ``state`` is an
array of shape (n, k) per env row (the estimate, the last command, and for the MPC its hold), reset
where ``episode_start`` is True.

Model (shared by the estimator and the predictions)
---------------------------------------------------
The horizontal block of the rigid-body linearisation (Sec. IV, Eq. 14;
``agents.gains.linear_model``) x = (y, phi, Vy, omega) of the system COM, phi = theta + 90 deg,
with the thrust T [N] (Eq. 22) and the wind W [m/s] as inputs.  The wind enters only through the
canopy airspeed (Vy - W), so df/dW = -df/dVy in the dynamic rows (as for
``agents.gains.wind_feedforward_n_per_m_s``).  The aerodynamic derivatives scale with rho |Vz|,
so the model is scheduled on altitude: linearised every ``GRID_STEP_M`` from ``GRID_BOTTOM_M`` to
``GRID_TOP_M`` at that altitude's terminal descent speed (``agents.gains.terminal_speed_m_s``);
the nearest grid point is used.  Discretised exactly (zero-order hold, matrix exponential) at the
control period and at whole multiples of it.

The multibody observation read through the rigid body (:meth:`Descent.measure`): the system COM's
y and Vy rebuilt from the payload's and the three attitudes along the chain (Sec. II-C geometry:
the COM's velocity does not see the payload's swing under a thrust step, which the rigid model
lacks; it halves the estimator's wind error after a 500 N step), and the canopy's attitude and
rate (obs[4], obs[7]) as phi and omega (the canopy carries the aerodynamic moment: at 1000 m in an
8 m/s wind held by thrust the multibody's canopy tilts 0.131 rad where the rigid model's
equilibrium is 0.124 rad).

Estimator (:class:`WindEstimator`)
----------------------------------
A steady-state Kalman filter on (y, phi, Vy, omega, W), the wind a random walk, one gain per grid
altitude (discrete algebraic Riccati equation at the control period).  Its measurements are the
four above; the wind shows fast in the canopy's weathervaning into the airspeed (the attitude pair
is ~40x faster than the drift) and slowly in the drift.  Noise (1 sigma, tuned on validation
episodes, preset ``train``, seeds >= 10,000,000): see :class:`EstimatorNoise`.  It is given the
command of the previous step (T = action x 500 N: it does not know the episode's thrust
dispersion, which it absorbs, like mass, drag and density dispersions, as an equivalent wind).

Time to go (:class:`Descent`)
-----------------------------
From the payload altitude above the hand-over (obs[2]) and the vertical speed (obs[3]): the
descent is taken at terminal speed, v(z) proportional to rho(z)^-1/2 (m_g g = q S C_D0), scaled
to the observed speed: t_go = integral dz / v(z) with rho from Eq. 9 (the kernel's atmosphere).

Laws
----
* :class:`EstimatorPD` (``est``): the PD (Eq. 20) plus the wind feed-forward of ``ff_pid``
  (``agents.baselines.WindFeedForward``) on the estimated wind.
* :class:`ZEMGuidance` (``zem``): predicted-miss guidance.  The model predicts the payload's
  miss at the hand-over with no further thrust (zero-effort miss, ZEM, with the estimated wind
  held) and its sensitivity g_k [m/N] to the thrust of each planning block; the command is the
  first block of the least-energy history that nulls it, T_k = -ZEM (g_k / dt_k) / sum(g_j^2 /
  dt_j), times a gain ``gain`` (>= 1 front-loads it), recomputed every control step.  For a
  double integrator this is the classical ZEM law a = 3 ZEM / t_go^2.
* :class:`MPCGuidance` (``mpc``): shrinking-horizon convex MPC to the hand-over: least L1
  propellant sum |T_k| dt_k over the blocks to go, subject to the predicted terminal miss
  |ZEM + g.T| <= ``miss_target_m`` + s (soft: a slack s >= 0 at ``SLACK_WEIGHT`` times the
  dearest block's impulse per metre, so it is always feasible) and |T_k| <= T_max; an LP solved by
  scipy's HiGHS, re-planned every ``plan_step_s`` (1 s), the first block held in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import expm, solve_discrete_are
from scipy.optimize import linprog

from agents.baselines import (
    DEFAULT_CONTROL_PERIOD_S,
    DEFAULT_HANDOVER_ALTITUDE_M,
    NOMINAL_MAX_THRUST_N,
    VY_SCALE_M_S,
    VZ_SCALE_M_S,
    WIND_INDEX,
    Y_SCALE_M,
    Z_SCALE_M,
    Baseline,
    WindFeedForward,
    _batch,
)
from agents.gains import pd_gains
from chute_env.envs.spec import OBS_SCALE, WIND_SCALE
from chute_env.linear import (
    HORIZONTAL_STATES,
    LinearisationPoint,
    linear_model,
    terminal_speed_m_s,
)
from chute_env.params import Vehicle, pack
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.validation import check_number

GRID_BOTTOM_M, GRID_TOP_M, GRID_STEP_M = 500.0, 7000.0, 250.0  # model schedule (COM altitude)
ATMOSPHERE_STEP_M = 10.0  # quadrature step of the time-to-go integral
PHI_SCALE_RAD, OMEGA_SCALE_RAD_S = float(OBS_SCALE[4]), float(OBS_SCALE[7])
N_EST = 5  # estimator state: y [m], phi [rad], Vy [m/s], omega [rad/s], W [m/s] (COM)
WIND = 4
SLACK_WEIGHT = 10.0
MAX_PLAN_STEP_S = 60.0  # a planning block: at most a minute (the whole descent)
CONTROL_PERIOD_RANGE_S = (1.0e-3, 10.0)  # the laws' control period: 1 ms to 10 s
MAX_MISS_TARGET_M, MAX_MISS_FUNNEL_M_S = 1.0e6, 1.0e4  # the MPC's terminal-miss allowance
MAX_PD_OMEGA_RAD_S = 10.0  # est's pole: far above the riser modes' bandwidth already
# A position innovation above this is a navigation fix's jump: 3 sigma of the flight-v2 fix error
# (map tie 15 m and terrain-relative 12 m, chute_env.hardware.NavigationConditions, ~19 m 1-sigma)
DEFAULT_FIX_GATE_M = 60.0


@dataclass(frozen=True)
class EstimatorNoise:
    """1-sigma noise of the Kalman filter.  Process: unmodelled lateral and angular accelerations
    (the multibody's swings and riser modes, which the rigid model lacks) and the wind's random
    walk [m/s per sqrt(s)]; measurement: payload y, Vy and canopy attitude and rate as the rigid
    body's (model mismatch, not sensor noise: the observation is exact unless the env adds
    navigation noise)."""

    accel_m_s2: float = 0.05
    angular_accel_rad_s2: float = 0.05
    wind_walk_m_s_sqrt_s: float = 0.5
    position_m: float = 0.5
    velocity_m_s: float = 0.3
    attitude_rad: float = 0.03
    rate_rad_s: float = 0.03


class Descent:
    """The scheduled linear model along the descent and the time to go to the hand-over."""

    def __init__(self, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M) -> None:
        if vehicle is not None and not isinstance(vehicle, Vehicle):
            raise ValueError(f"vehicle must be a chute_env.params.Vehicle or None, got "
                             f"{type(vehicle).__name__}")
        check_number("handover_altitude_m (below the model schedule's top)",
                     handover_altitude_m, 0.0, GRID_TOP_M - GRID_STEP_M, high_open=True)
        self.vehicle = vehicle or Vehicle()
        self.handover_altitude_m = float(handover_altitude_m)
        self.grid_m = np.arange(GRID_BOTTOM_M, GRID_TOP_M + 0.5 * GRID_STEP_M, GRID_STEP_M)
        self.a, self.b = _continuous_models(self.vehicle, tuple(self.grid_m))
        self.payload_below_com_m = -self.vehicle.rigid_arms_m[2]
        v = self.vehicle
        masses = np.array([v.parachute.mass_kg, v.backshell.mass_kg, v.payload.mass_kg])
        self._mass = masses / masses.sum()
        # lengths [m] along (parachute, backshell, payload) axes from the payload COM up to the
        # backshell COM and to the canopy COM
        to_backshell = np.array([0.0, v.backshell.lower_hinge_m,
                                 v.payload.hinge_m + v.risers.lower_length_m])
        to_canopy = to_backshell + np.array([v.risers.upper_length_m + v.parachute.hinge_distance_m,
                                             v.backshell.upper_hinge_m, 0.0])
        self._chain = (to_canopy, to_backshell)
        # t_go quadrature: F(z) = integral from the hand-over to z of sqrt(rho) dz
        params = pack(self.vehicle)
        self._z_m = np.arange(self.handover_altitude_m, GRID_TOP_M + ATMOSPHERE_STEP_M,
                              ATMOSPHERE_STEP_M)
        self._sqrt_rho = np.sqrt([float(kernel.density(params, float(z))) for z in self._z_m])
        self._f = np.concatenate([[0.0], np.cumsum(0.5 * (self._sqrt_rho[1:] + self._sqrt_rho[:-1])
                                                   * ATMOSPHERE_STEP_M)])

    def index(self, altitude_m: np.ndarray) -> np.ndarray:
        """Nearest grid point of each altitude."""
        k = np.rint((np.asarray(altitude_m) - GRID_BOTTOM_M) / GRID_STEP_M).astype(np.int64)
        return np.clip(k, 0, self.grid_m.size - 1)

    def discrete(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(Ad (G, 5, 5), Bd (G, 5)) of the estimator state (W held) for a hold of dt_s."""
        return _discrete_models(self.vehicle, tuple(self.grid_m), float(dt_s))

    def altitude_m(self, obs: np.ndarray) -> np.ndarray:
        return obs[:, 2] * Z_SCALE_M + self.handover_altitude_m

    def time_to_go_s(self, obs: np.ndarray) -> np.ndarray:
        """t_go = integral dz / v(z), v = |Vz| sqrt(rho(z_now) / rho(z)) (terminal speed)."""
        z = self.altitude_m(obs)
        speed = np.maximum(np.abs(obs[:, 3] * VZ_SCALE_M_S), 1.0)
        return np.maximum(np.interp(z, self._z_m, self._f), 0.0) / (
            speed * np.interp(z, self._z_m, self._sqrt_rho))

    def altitude_at_m(self, obs: np.ndarray, t_s: np.ndarray) -> np.ndarray:
        """Altitude after t_s more seconds (rows x times), the inverse of the t_go integral."""
        z = self.altitude_m(obs)
        speed = np.maximum(np.abs(obs[:, 3] * VZ_SCALE_M_S), 1.0)
        rate = speed * np.interp(z, self._z_m, self._sqrt_rho)
        f = np.interp(z, self._z_m, self._f)[:, None] - rate[:, None] * t_s
        return np.interp(np.maximum(f, 0.0), self._f, self._z_m)

    def measure(self, obs: np.ndarray) -> np.ndarray:
        """(COM y, COM Vy, canopy phi, canopy omega) in SI units, (n, 4).

        The system COM is rebuilt from the payload's position and velocity and the three
        attitudes along the chain (Sec. II-C geometry): payload COM, its hinge, the lower riser
        (taken along the payload axis), the backshell's hinges, the upper riser (along the canopy
        axis: the suspension lines continue into it), the canopy COM.  Unlike the payload's, the
        COM's velocity does not see the payload's and backshell's swing under a thrust step (the
        rigid model has no such mode); it moves only under the external forces."""
        si = obs[:, :10] * OBS_SCALE
        y, vy = si[:, 0], si[:, 1]
        phi, omega = si[:, 4:7], si[:, 7:10]  # parachute, backshell, payload
        sin, rate = np.sin(phi), np.cos(phi) * omega
        y_com, vy_com = self._mass[2] * y, self._mass[2] * vy
        for arms, weight in zip(self._chain, self._mass[:2]):
            # a body's COM = payload COM - sum over the chain of length * sin(phi)
            y_com = y_com + weight * (y - sin @ arms)
            vy_com = vy_com + weight * (vy - rate @ arms)
        return np.column_stack([y_com, vy_com, si[:, 4], si[:, 7]])

    def output_matrix(self) -> np.ndarray:
        """H (4, 5): the measurements of :meth:`measure` from the estimator state."""
        h = np.zeros((4, N_EST))
        h[0, 0] = h[1, 2] = h[2, 1] = h[3, 3] = 1.0
        return h


@lru_cache(maxsize=4)
def _continuous_models(vehicle: Vehicle, grid_m: tuple) -> tuple[np.ndarray, np.ndarray]:
    """A (G, 5, 5) with the wind as a constant 5th state, B (G, 5) per grid altitude."""
    a_all, b_all = [], []
    for z in grid_m:
        model = linear_model(vehicle, LinearisationPoint(
            altitude_m=z, vz_m_s=-terminal_speed_m_s(vehicle, z)))
        h = HORIZONTAL_STATES  # (y, theta, Vy, omega)
        a = np.zeros((N_EST, N_EST))
        a[:4, :4] = model.a[np.ix_(h, h)]
        a[2:4, WIND] = -model.a[[L.VY, L.OMEGA], L.VY]  # df/dW = -df/dVy (dynamic rows)
        a_all.append(a)
        b_all.append(np.append(model.b[h], 0.0))
    return np.array(a_all), np.array(b_all)


@lru_cache(maxsize=32)
def _discrete_models(vehicle: Vehicle, grid_m: tuple, dt_s: float):
    a_all, b_all = _continuous_models(vehicle, grid_m)
    ad, bd = [], []
    for a, b in zip(a_all, b_all):
        m = np.zeros((N_EST + 1, N_EST + 1))
        m[:N_EST, :N_EST], m[:N_EST, N_EST] = a, b
        e = expm(m * dt_s)  # zero-order hold
        ad.append(e[:N_EST, :N_EST])
        bd.append(e[:N_EST, N_EST])
    return np.array(ad), np.array(bd)


class WindEstimator:
    """Steady-state Kalman filter of (y, phi, Vy, omega, W), gains scheduled on altitude.

    Two options for the flight setting (off by default, so ``est``, ``zem`` and ``mpc`` fly as
    they always have):

    * ``fix_gate_m``: a position innovation larger than this is a navigation fix's jump (the
      navigation solution snapping to a terrain-relative fix), not a motion: the position
      estimate is moved onto the measurement and nothing else is corrected by it, so the jump
      never leaks into the velocity and wind estimates (and no law thrusts the wrong way after
      it).
    * ``canopy_optional``: a row whose canopy attitude and rate read exactly 0 (the flight-v2
      navigation does not observe the canopy, obs[4] = obs[7] = 0) is corrected on the payload's
      position and velocity alone, with the steady-state gain of that measurement pair."""

    def __init__(self, descent: Descent, control_period_s: float,
                 noise: EstimatorNoise | None = None, fix_gate_m: float | None = None,
                 canopy_optional: bool = False) -> None:
        if fix_gate_m is not None:
            check_number("fix_gate_m (or None: no gate)", fix_gate_m, 0.0, low_open=True)
        self.descent = descent
        self.noise = noise or EstimatorNoise()
        self.control_period_s = float(control_period_s)
        self.fix_gate_m = None if fix_gate_m is None else float(fix_gate_m)
        if not isinstance(canopy_optional, bool):  # bool('False') is True
            raise ValueError(f"canopy_optional must be True or False, got {canopy_optional!r}")
        self.canopy_optional = canopy_optional
        self.ad, self.bd = descent.discrete(self.control_period_s)
        self.h = descent.output_matrix()
        n = self.noise
        dt = self.control_period_s
        q = np.diag([0.0, 0.0, (n.accel_m_s2 ** 2) * dt, (n.angular_accel_rad_s2 ** 2) * dt,
                     (n.wind_walk_m_s_sqrt_s ** 2) * dt])
        q[0, 0], q[1, 1] = q[2, 2] * dt * dt / 3.0, q[3, 3] * dt * dt / 3.0  # integrated
        r = np.diag([n.position_m, n.velocity_m_s, n.attitude_rad, n.rate_rad_s]) ** 2
        self.gain = self._gains(q, r, self.h)  # (G, 5, 4)
        # the payload's position and velocity alone (canopy not observed): (G, 5, 4), the
        # canopy columns zero
        self.gain_without_canopy = np.zeros_like(self.gain)
        if self.canopy_optional:
            self.gain_without_canopy[:, :, :2] = self._gains(q, r[:2, :2], self.h[:2])

    def _gains(self, q: np.ndarray, r: np.ndarray, h: np.ndarray) -> np.ndarray:
        return np.array([steady_state_gain(ad, h, q, r) for ad in self.ad])

    def initial(self, obs: np.ndarray) -> np.ndarray:
        """Estimate of a fresh episode: the measured state, no wind."""
        m = self.descent.measure(obs)
        return np.column_stack([m[:, 0], m[:, 2], m[:, 1], m[:, 3], np.zeros(obs.shape[0])])

    def update(self, x: np.ndarray, thrust_n: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Predict over one control period with the previous command, then correct."""
        k = self.descent.index(self.descent.altitude_m(obs))
        prior = np.einsum("nij,nj->ni", self.ad[k], x) + self.bd[k] * thrust_n[:, None]
        innovation = self.descent.measure(obs) - prior @ self.h.T
        if self.fix_gate_m is not None:
            jump = np.abs(innovation[:, 0]) > self.fix_gate_m
            prior[jump, 0] += innovation[jump, 0]
            innovation[jump, 0] = 0.0
        if not self.canopy_optional:
            return prior + np.einsum("nij,nj->ni", self.gain[k], innovation)
        unobserved = (obs[:, 4] == 0.0) & (obs[:, 7] == 0.0)
        gain = np.where(unobserved[:, None, None], self.gain_without_canopy[k], self.gain[k])
        return prior + np.einsum("nij,nj->ni", gain, innovation)


def steady_state_gain(ad: np.ndarray, h: np.ndarray, q: np.ndarray, r: np.ndarray
                      ) -> np.ndarray:
    """The steady-state Kalman gain of x' = ad x + w (cov q), z = h x + v (cov r): the prior
    covariance from the discrete algebraic Riccati equation.  A pure function of the numbers,
    kept per process (every law built for the same descent and noise solves the same
    equations)."""
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (ad, h, q, r)]
    return _steady_state_gain(*((a.tobytes(), a.shape) for a in arrays)).copy()


@lru_cache(maxsize=4096)
def _steady_state_gain(*arrays: tuple[bytes, tuple]) -> np.ndarray:
    ad, h, q, r = (np.frombuffer(data, dtype=float).reshape(shape) for data, shape in arrays)
    p = solve_discrete_are(ad.T, h.T, q, r)  # prior covariance
    return p @ h.T @ np.linalg.inv(h @ p @ h.T + r)


class EstimatingGuidance(Baseline):
    """The SB3 protocol around a :class:`WindEstimator`: state (n, 6 + extra) =
    (estimate (5), last command [N], :meth:`command`'s extra columns)."""

    stateful = True
    env_kwargs: dict = {}
    extra_state = 0

    def __init__(self, control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None, fix_gate_m: float | None = None,
                 canopy_optional: bool = False) -> None:
        super().__init__(max_thrust_n)
        check_number("control_period_s", control_period_s, *CONTROL_PERIOD_RANGE_S)
        if noise is not None and not isinstance(noise, EstimatorNoise):
            raise ValueError(f"noise must be an agents.guidance.EstimatorNoise or None, got "
                             f"{type(noise).__name__}")
        self.control_period_s = float(control_period_s)
        self._descent = Descent(vehicle, handover_altitude_m)
        self._estimator = WindEstimator(self._descent, self.control_period_s, noise, fix_gate_m,
                                        canopy_optional)

    @property
    def state_width(self) -> int:
        return N_EST + 1 + self.extra_state

    def initial_state(self, n_envs: int = 1) -> np.ndarray:
        """Placeholder state of fresh episodes (re-initialised from the first observation)."""
        return np.zeros((n_envs, self.state_width))

    def wind_estimate_m_s(self, state: np.ndarray) -> np.ndarray:
        """The estimated wind [m/s] held in a state returned by :meth:`predict`."""
        return np.asarray(state).reshape(-1, self.state_width)[:, WIND]

    def estimate(self, obs: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Hook for the privileged variant: the estimate the law acts on."""
        return x

    def command(self, obs: np.ndarray, x: np.ndarray, extra: np.ndarray,
                start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(thrust [N] (n,), new extra state (n, extra_state))."""
        raise NotImplementedError

    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        obs, single = _batch(observation)
        n = obs.shape[0]
        if state is None:
            state, start = self.initial_state(n), np.ones(n, dtype=bool)
        else:
            if np.size(state) != n * self.state_width:
                raise ValueError(f"state must have shape ({n}, {self.state_width}) (one row "
                                 f"per env), got {np.shape(state)}")
            state = np.array(state, dtype=np.float64).reshape(n, self.state_width)
            start = (np.zeros(n, dtype=bool) if episode_start is None
                     else np.asarray(episode_start, dtype=bool).reshape(-1))
        x = self._estimator.update(state[:, :N_EST], state[:, N_EST], obs)
        if start.any():
            x[start] = self._estimator.initial(obs[start])
        x = self.estimate(obs, x)
        thrust, extra = self.command(obs, x, state[:, N_EST + 1:], start)
        applied = np.clip(thrust, -self.max_thrust_n, self.max_thrust_n)
        return self._actions(thrust, single), np.column_stack([x, applied, extra])

    def thrust_n(self, obs: np.ndarray) -> np.ndarray:
        """Thrust of a fresh episode; use :meth:`predict` in closed loop."""
        return self.predict(obs)[0].reshape(-1).astype(np.float64) * self.max_thrust_n


class EstimatorPD(EstimatingGuidance):
    """``est``: T = -K_p y - K_d Vy + k_w(rho, Vz) W_hat, the PD of Eq. 20 with the wind
    feed-forward of ``ff_pid`` on the estimated wind.  Gains: the pole placement of
    ``agents.gains.pd_gains`` at (``omega_rad_s``, ``zeta``); default 0.10 rad/s, 0.9 (K_p = 3.8
    N/m, K_d = 46 N s/m), chosen on validation episodes over Table 4's 0.0706 rad/s (too slow to
    settle a 900 m offset in a 60 s descent: median miss 15 m) and 0.12-0.20 rad/s (more
    propellant for the same success)."""

    def __init__(self, omega_rad_s: float = 0.10, zeta: float = 0.9,
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None) -> None:
        super().__init__(control_period_s, max_thrust_n, vehicle, handover_altitude_m, noise)
        check_number("omega_rad_s", omega_rad_s, 0.0, MAX_PD_OMEGA_RAD_S, low_open=True)
        check_number("zeta", zeta, 0.0, 1.0, low_open=True, high_open=True)
        gains = pd_gains(vehicle, omega_rad_s=omega_rad_s, zeta=zeta)
        self.kp_n_m, self.kd_n_s_m = gains.kp_n_m, gains.kd_n_s_m
        self._feedforward = WindFeedForward(vehicle, handover_altitude_m)

    def command(self, obs, x, extra, start):
        y, vy = obs[:, 0] * Y_SCALE_M, obs[:, 1] * VY_SCALE_M_S
        pd = -self.kp_n_m * y - self.kd_n_s_m * vy  # Eq. 20
        return pd + self._feedforward.thrust_n(x[:, WIND], obs), extra


class MissPredictor:
    """The payload's miss at the hand-over predicted by the scheduled model, and its sensitivity to
    the thrust of each planning block (blocks of ``plan_step_s`` to the hand-over, the last one
    shortened, each a whole number of control periods; the wind held at its estimate)."""

    def __init__(self, descent: Descent, control_period_s: float, plan_step_s: float) -> None:
        check_number("plan_step_s (from the control period)", plan_step_s, control_period_s,
                     MAX_PLAN_STEP_S)
        steps = round(plan_step_s / control_period_s)
        if steps < 1 or abs(steps * control_period_s - plan_step_s) > 1e-9:
            raise ValueError(f"plan_step_s must be a whole multiple of the control period "
                             f"{control_period_s} s, got {plan_step_s!r}")
        self.descent = descent
        self.control_period_s = float(control_period_s)
        self.block_steps = steps
        models = [descent.discrete(j * control_period_s) for j in range(1, steps + 1)]
        self.ad = np.array([m[0] for m in models])  # (steps, G, 5, 5)
        self.bd = np.array([m[1] for m in models])  # (steps, G, 5)
        self.output = np.zeros(N_EST)
        self.output[0], self.output[1] = 1.0, descent.payload_below_com_m  # y_pl = y + d phi

    def blocks(self, obs: np.ndarray) -> np.ndarray:
        """Control periods in each block to go, (n, N_max) ints (0 past a row's hand-over)."""
        left = np.maximum(np.rint(self.descent.time_to_go_s(obs) / self.control_period_s), 1.0)
        n_max = int(math.ceil(left.max(initial=1.0) / self.block_steps))  # an empty batch: 1
        start = np.arange(n_max) * self.block_steps
        return np.clip(left[:, None] - start[None, :], 0, self.block_steps).astype(np.int64)

    def predict(self, obs: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
        """(zero-effort miss [m] (n,), sensitivities g [m/N] (n, N), block durations [s] (n, N)).

        Backward recursion: lambda_N = c (payload y), g_k = lambda_{k+1} Bd_k,
        lambda_k = lambda_{k+1} Ad_k; ZEM = lambda_0 x."""
        steps = self.blocks(obs)
        n, n_blocks = steps.shape
        mid_s = (np.cumsum(steps, axis=1) - 0.5 * steps) * self.control_period_s
        grid = self.descent.index(self.descent.altitude_at_m(obs, mid_s))
        lam = np.tile(self.output, (n, 1))
        g = np.zeros((n, n_blocks))
        for k in range(n_blocks - 1, -1, -1):
            active = steps[:, k] > 0
            if not active.any():
                continue
            rows = np.flatnonzero(active)
            j, idx = steps[rows, k] - 1, grid[rows, k]
            g[rows, k] = np.einsum("ni,ni->n", lam[rows], self.bd[j, idx])
            lam[rows] = np.einsum("ni,nij->nj", lam[rows], self.ad[j, idx])
        return np.einsum("ni,ni->n", lam, x), g, steps * self.control_period_s


class ZEMGuidance(EstimatingGuidance):
    """``zem``: least-energy predicted-miss guidance (module docstring), every control step."""

    def __init__(self, gain: float = 1.0, plan_step_s: float = 1.0,
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None, fix_gate_m: float | None = None,
                 canopy_optional: bool = False) -> None:
        super().__init__(control_period_s, max_thrust_n, vehicle, handover_altitude_m, noise,
                         fix_gate_m, canopy_optional)
        check_number("gain", gain, 0.0, low_open=True)
        self.gain = float(gain)
        self._predictor = MissPredictor(self._descent, self.control_period_s, plan_step_s)
        self.plan_step_s = float(plan_step_s)

    def command(self, obs, x, extra, start):
        zem, g, dt = self._predictor.predict(obs, x)
        weight = np.divide(g, dt, out=np.zeros_like(g), where=dt > 0)
        energy = np.maximum(np.sum(g * weight, axis=1), 1e-12)
        return -self.gain * zem * weight[:, 0] / energy, extra


class GatedZEMGuidance(ZEMGuidance):
    """``zem_gated``: ``zem`` with the estimator's two flight options on (:class:`WindEstimator`):
    a position jump larger than ``fix_gate_m`` (a navigation fix) moves the position estimate
    and nothing else, and a row whose canopy is not observed is corrected on the payload's
    position and velocity alone.  ``zem`` itself stays as it was, with its stored episodes."""

    def __init__(self, gain: float = 1.0, plan_step_s: float = 1.0,
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None,
                 fix_gate_m: float = DEFAULT_FIX_GATE_M) -> None:
        super().__init__(gain, plan_step_s, control_period_s, max_thrust_n, vehicle,
                         handover_altitude_m, noise, fix_gate_m, canopy_optional=True)


class MPCGuidance(EstimatingGuidance):
    """``mpc``: shrinking-horizon least-L1-propellant MPC to the hand-over (module docstring).

    Extra state: control periods left in the held block, and its thrust [N]."""

    extra_state = 2

    def __init__(self, miss_target_m: float = 1.0, miss_funnel_m_per_s: float = 0.5,
                 plan_step_s: float = 1.0,
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None) -> None:
        super().__init__(control_period_s, max_thrust_n, vehicle, handover_altitude_m, noise)
        # finite and bounded: the LP's radius (target + funnel x time to go) must stay finite
        check_number("miss_target_m", miss_target_m, 0.0, MAX_MISS_TARGET_M)
        check_number("miss_funnel_m_per_s", miss_funnel_m_per_s, 0.0, MAX_MISS_FUNNEL_M_S)
        self.miss_target_m = float(miss_target_m)
        self.miss_funnel_m_per_s = float(miss_funnel_m_per_s)
        self._predictor = MissPredictor(self._descent, self.control_period_s, plan_step_s)
        self.plan_step_s = float(plan_step_s)

    def plan(self, zem_m: float, g: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
        """Least-L1 thrust history [N] of the blocks (g, dt: one row), the LP of the module
        docstring: variables (T+ (N), T- (N), slack [m]), T = T+ - T-."""
        keep = dt_s > 0
        g, dt_s = g[keep], dt_s[keep]
        n = g.size
        useful = np.abs(g) > 0
        dearest = np.max(dt_s[useful] / np.abs(g[useful])) if useful.any() else 1.0
        cost = np.concatenate([dt_s, dt_s, [SLACK_WEIGHT * dearest]])
        rows = np.zeros((2, 2 * n + 1))
        rows[0, :n], rows[0, n:2 * n], rows[0, -1] = g, -g, -1.0  # ZEM + g.T <= r + s
        rows[1, :n], rows[1, n:2 * n], rows[1, -1] = -g, g, -1.0  # -(ZEM + g.T) <= r + s
        bounds = [(0.0, self.max_thrust_n)] * (2 * n) + [(0.0, None)]
        radius = self.miss_target_m + self.miss_funnel_m_per_s * float(dt_s.sum())
        result = linprog(cost, A_ub=rows, b_ub=[radius - zem_m, radius + zem_m],
                         bounds=bounds, method="highs")
        if result.status != 0:
            raise RuntimeError(f"MPC: the LP failed ({result.message}); it is always feasible, "
                               f"so this is a bug")
        return result.x[:n] - result.x[n:2 * n]

    def command(self, obs, x, extra, start):
        left = np.where(start, 0.0, extra[:, 0])
        hold = np.where(start, 0.0, extra[:, 1])
        due = np.flatnonzero(left <= 0)
        if due.size:
            zem, g, dt = self._predictor.predict(obs[due], x[due])
            for r, row in enumerate(due):
                hold[row] = self.plan(float(zem[r]), g[r], dt[r])[0]
                left[row] = round(dt[r, 0] / self.control_period_s)
        return hold, np.column_stack([left - 1.0, hold])


class PrivilegedMPC(MPCGuidance):
    """``mpc_wind``: the MPC told the current wind at the canopy (obs[10], env option
    ``observe_wind=True``) in place of its estimate: the privileged *causal* reference (it knows
    the wind now, not the gusts to come)."""

    env_kwargs = {"observe_wind": True}

    def estimate(self, obs, x):
        if obs.shape[1] <= WIND_INDEX:
            raise ValueError("PrivilegedMPC reads the wind at obs[10]: make the env with "
                             "observe_wind=True")
        x = x.copy()
        x[:, WIND] = obs[:, WIND_INDEX] * WIND_SCALE
        return x
