"""Classical guidance baselines with Stable-Baselines3's ``predict`` interface.

Every agent here answers ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`` like an SB3 policy, so the same evaluation code runs them
and the learned agents (e.g. ``stable_baselines3.common.evaluation.evaluate_policy``):

* ``observation``: one observation, shape (obs_dim,), or a batch, shape (n, obs_dim), as
  MarsParachute-v0 emits it (scaled; ``chute_env.envs.spec``); another size or a non-finite
  value is refused (obs_dim: a law's ``observation_size``, 10, or 11 for a law that reads the
  wind; a law for an env that observes more is built by ``agents.catalogue.baseline_for``,
  which sets it, or told ``law.observation_size = env.observation_space.shape[0]``);
* returns actions of shape (1,) or (n, 1), float32 in [-1, 1] (action = T / 500 N, the nominal
  T_max; the env clips and scales by the episode's T_max), and a ``state``: None for the
  memoryless agents; for the PID, the integrators, an array of shape (n,) [m s] (one per env,
  recurrent-policy convention: pass it back on the next call; entries where ``episode_start`` is
  True are reset to zero before the update).

The agents read only the observation: payload lateral position relative to the target (obs[0]) and
velocity (obs[1]); the feed-forward variant also reads the payload altitude and vertical speed
(obs[2], obs[3]) and, as a documented *privileged* input, the wind at the canopy (obs[10], present
only with the env option ``observe_wind=True``).

* :class:`PD`     -- Eq. 20, T = -K_p dy - K_d dVy, saturated at +-T_max; gains derived by
  ``agents.gains.pd_gains`` from Table 4's omega and zeta (not typed in).
* :class:`PID`    -- the paper's suggested remedy for the residual error (Sec. V-B): an integral
  term, with conditional-integration anti-windup.
* :class:`FeedForwardPID` -- PID plus wind feed-forward from the airspeed (the paper's "more
  sophisticated control law taking the effective airspeed into account", Sec. V-B).
* :class:`Zero`   -- no thrust (unguided descent).
"""

from __future__ import annotations

import functools
import inspect
import math

import numpy as np

from agents.gains import (
    TABLE4_OMEGA_RAD_S,
    LinearisationPoint,
    PDGains,
    PIDGains,
    default_pd_gains,
    default_pid_gains,
    wind_feedforward_n_per_m_s,
)
from agents.policy import check_observation
from chute_env.envs.core import env_settings
from chute_env.envs.spec import OBS_SCALE, WIND_SCALE
from chute_env.params import Vehicle, pack
from chute_env.physics import kernel
from chute_env.validation import check_number

NOMINAL_MAX_THRUST_N = 500.0  # Sec. V-B, T_max: action = T / 500 N
# The env's default control period (1 / its control_rate_hz default), read from its signature
DEFAULT_CONTROL_PERIOD_S = 1.0 / float(
    inspect.signature(env_settings).parameters["control_rate_hz"].default)
DEFAULT_HANDOVER_ALTITUDE_M = 1000.0  # the env default: obs[2] is the altitude above it
Y_SCALE_M, VY_SCALE_M_S, Z_SCALE_M, VZ_SCALE_M_S = (float(v) for v in OBS_SCALE[:4])
WIND_INDEX = len(OBS_SCALE)  # obs[10] with observe_wind=True
# Conditional integration: the integrator runs only while the payload is quasi-steady laterally
# (|Vy| <= this gate).  A bias (wind drag) shows as a standing offset, not as an approach; from an
# initial offset an always-on integral must overshoot (zero steady-state bias needs
# integral(y dt) = 0 over the whole response), which costs more than it gains in a 60 s descent.
DEFAULT_INTEGRAL_SPEED_GATE_M_S = 0.5


def check_vehicle(vehicle: object) -> Vehicle | None:
    """The one check of a law's ``vehicle`` argument: a ``chute_env.params.Vehicle`` or None
    (the MPF vehicle), else ValueError naming what was given."""
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a chute_env.params.Vehicle or None, got "
                         f"{type(vehicle).__name__}")
    return vehicle


def _batch(observation: np.ndarray) -> tuple[np.ndarray, bool]:
    """A checked observation (:meth:`Baseline.predict` checks it first: ``check_observation``)
    as a batch (n, obs_dim), and whether it was one observation."""
    obs = np.asarray(observation, dtype=np.float64)
    if obs.ndim == 1:
        return obs[None, :], True
    if obs.ndim == 2:
        return obs, False
    raise ValueError(f"observation must have shape (obs_dim,) or (n, obs_dim), got {obs.shape}")


def _checked_predict(predict):
    """``predict`` with its observation checked first (shape and finiteness,
    :func:`agents.policy.check_observation`), so that every law's ``predict`` refuses the same
    inputs with the same message, whichever class defines it."""
    if getattr(predict, "_checks_observation", False):
        return predict

    @functools.wraps(predict)
    def checked(self, observation, *args, **kwargs):
        check_observation(observation, self.observation_size, (
            ": it reads the wind at obs[10], make the env with observe_wind=True"
            if self.env_kwargs.get("observe_wind") else ""))
        return predict(self, observation, *args, **kwargs)

    checked._checks_observation = True
    return checked


class Baseline:
    """Common SB3-style interface: subclasses implement :meth:`thrust_n` (or override predict).

    ``env_kwargs``: the MarsParachute-v0 settings the agent needs (the evaluation flies it with
    them; ``observe_wind=True`` marks it privileged)."""

    stateful = False
    env_kwargs: dict = {}

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "predict" in cls.__dict__:  # every law's predict checks its observation first
            cls.predict = _checked_predict(cls.__dict__["predict"])

    def __init__(self, max_thrust_n: float = NOMINAL_MAX_THRUST_N) -> None:
        self.max_thrust_n = float(check_number("max_thrust_n", max_thrust_n, 0.0,
                                               low_open=True))

    @property
    def observation_size(self) -> int:
        """The size of the observations :meth:`predict` takes: MarsParachute-v0's with this
        law's ``env_kwargs`` (10, 11 with ``observe_wind``), unless set to the size of the env it
        flies (``agents.catalogue.baseline_for`` sets it from the env's settings)."""
        size = vars(self).get("_observation_size")
        if size is None:
            return len(OBS_SCALE) + int(bool(self.env_kwargs.get("observe_wind")))
        return size

    @observation_size.setter
    def observation_size(self, size: int) -> None:
        self._observation_size = check_number("observation_size", size, len(OBS_SCALE),
                                              len(OBS_SCALE) + 2, integer=True)

    def thrust_n(self, obs: np.ndarray) -> np.ndarray:
        """Commanded lateral thrust [N] for a batch of observations (n, obs_dim)."""
        raise NotImplementedError

    def _actions(self, thrust_n: np.ndarray, single: bool) -> np.ndarray:
        action = np.clip(thrust_n / self.max_thrust_n, -1.0, 1.0).astype(np.float32)[:, None]
        return action[0] if single else action

    @_checked_predict
    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """SB3 ``BasePolicy.predict``: (actions (1,) or (n, 1) float32 in [-1, 1], state).
        An observation of another size than :attr:`observation_size`, or not finite, is refused
        (ValueError), in every law (``agents.policy.check_observation``)."""
        obs, single = _batch(observation)
        return self._actions(self.thrust_n(obs), single), None

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({fields})"


class Zero(Baseline):
    """No thrust: the unguided (open-loop) descent."""

    def thrust_n(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[0])


class PD(Baseline):
    """Eq. 20: T = -K_p (y - y_ref) - K_d Vy on the payload's lateral position and velocity,
    saturated at +-T_max.

    ``kp_n_m`` / ``kd_n_s_m`` default to the gains that place the rigid body's closed-loop
    horizontal eigenpair at Table 4's omega = 0.0706 rad/s, zeta = 0.906 (``agents.gains``).
    The observation's position is already relative to the target, so y_ref = 0.
    """

    def __init__(self, kp_n_m: float | None = None, kd_n_s_m: float | None = None,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N,
                 vehicle: Vehicle | None = None) -> None:
        super().__init__(max_thrust_n)
        check_vehicle(vehicle)
        given = {"kp_n_m": kp_n_m, "kd_n_s_m": kd_n_s_m}
        for name, value in given.items():
            if value is not None:
                check_number(name, value, 0.0)
        gains = default_pd_gains(vehicle) if None in given.values() else None
        self.kp_n_m = float(gains.kp_n_m if kp_n_m is None else kp_n_m)
        self.kd_n_s_m = float(gains.kd_n_s_m if kd_n_s_m is None else kd_n_s_m)

    @classmethod
    def from_gains(cls, gains: PDGains, **kw) -> PD:
        return cls(gains.kp_n_m, gains.kd_n_s_m, **kw)

    def thrust_n(self, obs: np.ndarray) -> np.ndarray:
        y, vy = obs[:, 0] * Y_SCALE_M, obs[:, 1] * VY_SCALE_M_S
        return -self.kp_n_m * y - self.kd_n_s_m * vy  # Eq. 20


class PID(Baseline):
    """T = -K_p y - K_d Vy - K_i integral(y dt) (+ feed-forward in subclasses), saturated.

    Gains default to ``agents.gains.pid_gains``: Table 4's eigenpair kept and a third, real
    closed-loop eigenvalue at -``integral_pole_rad_s`` for the integrator.  The integral is
    accumulated once per ``predict`` call (rectangular rule over ``control_period_s``, which must
    match the env's control period, 1 / control_rate_hz; default: the env's default period).

    Anti-windup (conditional integration): the error is integrated only while the payload is
    quasi-steady, |Vy| <= ``integral_gate_m_s`` (default 0.5 m/s: a wind bias shows as a standing
    offset, while integrating during the approach from an initial offset only winds up), and
    |y| <= ``integral_band_m`` (default: no band); an update is discarded when the command, with
    it, is saturated and the update pushes further into saturation; the integral term is clamped
    to +-T_max.  The integrators live in the returned ``state`` (shape (n,), m s), so one PID
    serves a vectorised env.

    Default design (``integral_pole_rad_s`` = Table 4's omega): closed-loop poles at Table 4's pair
    and at -omega, i.e. K_p = 5.31 N/m, K_d = 53.0 N s/m, K_i = 0.133 N/(m s); the report's
    baseline table compares it with the PD.
    """

    stateful = True

    def __init__(self, kp_n_m: float | None = None, kd_n_s_m: float | None = None,
                 ki_n_m_s: float | None = None, control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 integral_pole_rad_s: float = TABLE4_OMEGA_RAD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 integral_gate_m_s: float = DEFAULT_INTEGRAL_SPEED_GATE_M_S,
                 integral_band_m: float = math.inf) -> None:
        super().__init__(max_thrust_n)
        check_vehicle(vehicle)
        check_number("control_period_s", control_period_s, 0.0, low_open=True)
        check_number("integral_pole_rad_s", integral_pole_rad_s, 0.0, low_open=True)
        check_number("integral_gate_m_s", integral_gate_m_s, 0.0, low_open=True)
        if not (isinstance(integral_band_m, float) and integral_band_m == math.inf):
            # math.inf: no band (the default)
            check_number("integral_band_m (or math.inf: no band)", integral_band_m, 0.0,
                         low_open=True)
        given = {"kp_n_m": kp_n_m, "kd_n_s_m": kd_n_s_m, "ki_n_m_s": ki_n_m_s}
        for name, value in given.items():
            if value is not None:
                check_number(name, value, 0.0)
        gains = (default_pid_gains(vehicle, integral_pole_rad_s) if None in given.values()
                 else None)
        self.kp_n_m = float(gains.kp_n_m if kp_n_m is None else kp_n_m)
        self.kd_n_s_m = float(gains.kd_n_s_m if kd_n_s_m is None else kd_n_s_m)
        self.ki_n_m_s = float(gains.ki_n_m_s if ki_n_m_s is None else ki_n_m_s)
        self.control_period_s = float(control_period_s)
        self.integral_gate_m_s = float(integral_gate_m_s)
        self.integral_band_m = float(integral_band_m)

    @classmethod
    def from_gains(cls, gains: PIDGains, **kw) -> PID:
        return cls(gains.kp_n_m, gains.kd_n_s_m, gains.ki_n_m_s, **kw)

    def initial_state(self, n_envs: int = 1) -> np.ndarray:
        """Zero integrators [m s], shape (n_envs,)."""
        return np.zeros(n_envs)

    def feedforward_n(self, obs: np.ndarray) -> np.ndarray:
        """Extra open-loop thrust [N] (zero here; see :class:`FeedForwardPID`)."""
        return np.zeros(obs.shape[0])

    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        obs, single = _batch(observation)
        n = obs.shape[0]
        integral = self.initial_state(n) if state is None else np.array(state, dtype=np.float64)
        integral = integral.reshape(-1)
        if integral.shape != (n,):
            raise ValueError(f"state must have shape ({n},) (one integrator per env), "
                             f"got {np.shape(state)}")
        if episode_start is not None:
            integral[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        y, vy = obs[:, 0] * Y_SCALE_M, obs[:, 1] * VY_SCALE_M_S
        base = -self.kp_n_m * y - self.kd_n_s_m * vy + self.feedforward_n(obs)
        t_max = self.max_thrust_n
        active = (np.abs(y) <= self.integral_band_m) & (np.abs(vy) <= self.integral_gate_m_s)
        candidate = integral + np.where(active, y, 0.0) * self.control_period_s
        if self.ki_n_m_s > 0.0:  # integral term clamped to +-T_max
            limit = t_max / self.ki_n_m_s
            candidate = np.clip(candidate, -limit, limit)
        unsaturated = base - self.ki_n_m_s * candidate
        winding = (np.abs(unsaturated) > t_max) & (
            np.sign(candidate - integral) == -np.sign(unsaturated))
        integral = np.where(winding, integral, candidate)
        thrust = base - self.ki_n_m_s * integral
        return self._actions(thrust, single), integral

    def thrust_n(self, obs: np.ndarray) -> np.ndarray:
        """Thrust of a fresh episode (zero integrators); use :meth:`predict` in closed loop."""
        return self.predict(obs)[0].reshape(-1).astype(np.float64) * self.max_thrust_n


class WindFeedForward:
    """The thrust [N] that holds the vehicle still against the drag of a wind V_w [m/s]:
    T_ff = k_w V_w rho(z) |Vz| / (rho(1000 m) 70 m/s).

    k_w [N/(m/s)] is the steady-state thrust per unit wind of the linearised rigid body at Eq. 12
    (``agents.gains.wind_feedforward_n_per_m_s``: the tilt and thrust that zero the horizontal
    force and moment with Vy = 0), scaled to the current flight condition by rho(z) |Vz| since
    every aerodynamic derivative of Eq. 14 is proportional to rho |x5|.  rho(z) is Eq. 9 at the
    payload altitude read from obs[2] (altitude above ``handover_altitude_m``) and |Vz| from
    obs[3].
    """

    def __init__(self, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 n_per_m_s: float | None = None) -> None:
        vehicle = check_vehicle(vehicle) or Vehicle()
        check_number("handover_altitude_m", handover_altitude_m, 0.0)
        if n_per_m_s is not None:  # either sign: the default is negative (-22.3 N/(m/s))
            check_number("feedforward_n_per_m_s", n_per_m_s)
        point = LinearisationPoint()
        self.n_per_m_s = float(wind_feedforward_n_per_m_s(vehicle, point)
                               if n_per_m_s is None else n_per_m_s)
        self.handover_altitude_m = float(handover_altitude_m)
        self._params = pack(vehicle)
        self._reference_rho_v = float(kernel.density(self._params, point.altitude_m)) * abs(
            point.vz_m_s)

    def thrust_n(self, wind_m_s: np.ndarray, obs: np.ndarray) -> np.ndarray:
        z = obs[:, 2] * Z_SCALE_M + self.handover_altitude_m
        speed = np.abs(obs[:, 3] * VZ_SCALE_M_S)
        rho = np.array([kernel.density(self._params, float(h)) for h in z])
        return self.n_per_m_s * wind_m_s * rho * speed / self._reference_rho_v


class FeedForwardPID(PID):
    """PID plus wind feed-forward: the thrust that holds the vehicle still against the local
    wind drag (the paper's "more sophisticated control law taking the effective airspeed into
    account", Sec. V-B; :class:`WindFeedForward`).

    Privileged input: the wind at the canopy, obs[10] (env option ``observe_wind=True``, declared
    in ``env_kwargs``).
    """

    env_kwargs = {"observe_wind": True}

    def __init__(self, kp_n_m: float | None = None, kd_n_s_m: float | None = None,
                 ki_n_m_s: float | None = None, control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 integral_pole_rad_s: float = TABLE4_OMEGA_RAD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 feedforward_n_per_m_s: float | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 integral_gate_m_s: float = DEFAULT_INTEGRAL_SPEED_GATE_M_S,
                 integral_band_m: float = math.inf) -> None:
        super().__init__(kp_n_m, kd_n_s_m, ki_n_m_s, control_period_s, integral_pole_rad_s,
                         max_thrust_n, vehicle, integral_gate_m_s, integral_band_m)
        self._feedforward = WindFeedForward(vehicle, handover_altitude_m, feedforward_n_per_m_s)
        self.feedforward_n_per_m_s = self._feedforward.n_per_m_s
        self.handover_altitude_m = self._feedforward.handover_altitude_m

    def feedforward_n(self, obs: np.ndarray) -> np.ndarray:
        if obs.shape[1] <= WIND_INDEX:
            raise ValueError("FeedForwardPID reads the wind at obs[10]: make the env with "
                             "observe_wind=True")
        return self._feedforward.thrust_n(obs[:, WIND_INDEX] * WIND_SCALE, obs)
