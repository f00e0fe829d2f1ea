"""The reproduction's experiments: each item of the paper runs here and returns a typed record.

Every multibody run is one nominal MarsParachute-v0 episode (``randomization="nominal"``) under an
agent of ``agents.baselines`` (the SB3 predict protocol), flown and recorded at the control rate
by the evaluation's rollout loop ``eval.runner.fly`` (:class:`Episode`); the rigid-body items use
``eval.stability``.  :func:`reproduce` runs them all and returns a :class:`Reproduction`, whose
:meth:`~Reproduction.results` is the content of ``results.json``.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.linalg import expm

from agents.baselines import PD, Baseline
from agents.catalogue import baseline_for, make_baseline
from agents.gains import (
    PDGains,
    PIDGains,
    gain_sensitivity,
    pd_gains,
    pid_gains,
    wind_feedforward_n_per_m_s,
)
from agents.policy import Policy
from chute_env.envs.vector import MarsParachuteVectorEnv
from chute_env.params import Vehicle
from chute_env.physics import layout as L
from chute_env.wind import Gust
from eval import stability
from eval.paper import published as P
from eval.runner import fly
from eval.stability import Descent, first_crossing

DEFAULT_CONTROL_RATE_HZ = 50.0
MAX_EPISODE_TIME_S = 200.0
TABLE3_SAMPLE_S = 0.05  # sampling of the Table 3 descent (crossings interpolated between)
TABLE3_STOP_M = 40.0  # below Table 3's lowest altitude, 50 m
PAPER_GUST = Gust()  # Sec. II-D: the defaults are the paper's gust
GUST_DECAY_DELAY_S = 10.0  # damping measure: RMS excursion from 10 s after the gust
TURBULENCE_OMEGAS_RAD_S = (0.1, 0.3, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0,
                           3.25, 3.5, 4.0, 5.0, 6.0, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5, 10.0, 12.0,
                           15.0, 20.0, 30.0, P.TURBULENCE_KOLMOGOROV_RAD_S)  # rad/s (NOTES)
WIND_SEARCH_M_S = (15.0, 35.0)
WIND_SEARCH_TOL_M_S = 0.05
BASELINE_CASES = ((100.0, 0.0), (500.0, 0.0), (900.0, 0.0), (500.0, 5.0), (500.0, 10.0),
                  (300.0, 15.0), (500.0, 15.0), (500.0, 20.0), (500.0, 26.0))
BASELINE_NAMES = ("zero", "pd", "pid", "ff_pid")
WIND_LIMIT_NAMES = ("pd", "pid", "ff_pid")


# --- running the env --------------------------------------------------------------------------
@dataclass
class Episode:
    """Histories of one env episode (sampled at the control rate) and its final metrics."""

    t_s: np.ndarray  # (n,)
    y_m: np.ndarray  # (n, 3)
    vy_m_s: np.ndarray  # (n, 3)
    z_m: np.ndarray  # (n, 3)
    theta_deg: np.ndarray  # (n, 3)
    attitude_deg: np.ndarray  # (n, 3) attitude from vertical, theta + 90 deg wrapped to +-180
    omega_deg_s: np.ndarray  # (n, 3)
    thrust_n: np.ndarray  # (n,), held over the step that ends at t_s[i + 1]
    final: dict  # eval.runner's episode metrics
    physics_dt_s: float

    @property
    def peak_excursion_deg(self) -> list[float]:
        """Largest |attitude from vertical| per body over the episode (control-rate samples)."""
        return [float(v) for v in np.abs(self.attitude_deg).max(axis=0)]


def run_episode(agent: Policy, options: dict, control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ,
                vehicle: Vehicle | None = None, observe_wind: bool = False) -> Episode:
    """One nominal MarsParachute-v0 episode under ``agent`` (``env.reset(seed=0, options=
    {"nominal": True, **options})``), flown and recorded by ``eval.runner.fly``."""
    env = MarsParachuteVectorEnv(num_envs=1, randomization="nominal",
                                 control_rate_hz=control_rate_hz, vehicle=vehicle,
                                 observe_wind=observe_wind, time_limit_s=MAX_EPISODE_TIME_S)
    obs, _ = env.reset(seed=0, options={"nominal": True, **options})
    (final,), _ = fly(agent, env, obs, 1, record=True)
    if final["numerical_failure"]:
        raise RuntimeError(f"numerical failure in the episode with options {options}")
    if final["timed_out"]:
        raise RuntimeError(f"episode with options {options} did not reach the hand-over altitude")
    tr = final.pop("trajectory")
    thrust = tr["thrust_n"][1:]
    return Episode(tr["t_s"], tr["y_m"], tr["vy_m_s"], tr["z_m"], np.degrees(tr["theta_rad"]),
                   np.degrees(tr["attitude_rad"]), np.degrees(tr["omega_rad_s"]),
                   np.append(thrust, thrust[-1]), final, env.settings.physics_dt_s)


def delay_time_s(t_s: np.ndarray, y_m: np.ndarray) -> float:
    """t_d: first time y reaches 50 % of its initial value (linear interpolation)."""
    return first_crossing(t_s, y_m / y_m[0], 0.5)


# --- Table 3 ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Table3Row:
    altitude_m: float
    t_s: float  # crossing time, interpolated between samples
    vz_m_s: float


def table3(speed_m_s: float = P.TABLE3_V0_M_S) -> tuple[list[Table3Row], Descent]:
    """Rigid body (Eqs. 4-5) from the Table 3 initial condition: crossing time and Vz at the
    Table 3 altitudes."""
    d = stability.rigid_descent(P.TABLE3_Z0_M, speed_m_s, P.TABLE3_GAMMA0_DEG, TABLE3_STOP_M,
                                TABLE3_SAMPLE_S)
    rows = [Table3Row(h, first_crossing(d.t_s, d.z_m, h), first_crossing(d.vz_m_s, d.z_m, h))
            for h in P.TABLE3_PAPER]
    return rows, d


# --- Sec. V-A: gust, risers, turbulence ------------------------------------------------------
def gust_episode(upper_m: float, lower_m: float, rate_hz: float) -> Episode:
    """Open loop (Zero agent), the 20 m/s gust of Sec. II-D, riser lengths (upper, lower)."""
    return run_episode(make_baseline("zero"), {"gust": asdict(PAPER_GUST)}, rate_hz,
                       Vehicle().with_risers(upper_m, lower_m))


@dataclass(frozen=True)
class GustDecay:
    """How well the gust oscillation is damped: RMS attitude from vertical per body [deg] from
    ``window_start_s`` (``GUST_DECAY_DELAY_S`` after the canopy leaves the gust band) to the end
    of the descent."""

    rms_deg: list[float]
    window_start_s: float


def gust_decay(episode: Episode, delay_s: float = GUST_DECAY_DELAY_S) -> GustDecay:
    exit_index = int(np.nonzero(episode.z_m[:, 0] < PAPER_GUST.bottom_m)[0][0])
    start = episode.t_s[exit_index] + delay_s
    window = episode.t_s >= start
    rms = np.sqrt(np.mean(episode.attitude_deg[window] ** 2, axis=0))
    return GustDecay([float(v) for v in rms], float(start))


def turbulence_episode(omega_rad_s: float, rate_hz: float) -> Episode:
    """Open loop, Eq. 10 sinusoid of amplitude 2.4 m/s at omega [rad/s], Table 6 vehicle."""
    return run_episode(make_baseline("zero"), {"turbulence": {
        "amplitude_m_s": P.TURBULENCE_AMPLITUDE_M_S, "omega_rad_s": omega_rad_s}}, rate_hz)


# --- Sec. V-B: closed loop --------------------------------------------------------------------
def closed_loop_episode(agent: Policy, offset_m: float, wind_m_s: float, rate_hz: float,
                        observe_wind: bool = False) -> Episode:
    return run_episode(agent, {"offset_m": offset_m, "wind_m_s": wind_m_s}, rate_hz,
                       observe_wind=observe_wind)


@dataclass(frozen=True)
class Fig6Row:
    offset_m: float
    t_d_s: float
    final_offset_m: float
    final_vy_m_s: float
    impulse_n_s: float
    fuel_kg: float
    saturated_s: float


def fig6_row(offset_m: float, episode: Episode) -> Fig6Row:
    f = episode.final
    return Fig6Row(offset_m, delay_time_s(episode.t_s, episode.y_m[:, 2]),
                   float(f["miss_distance_m"]), float(f["lateral_speed_m_s"]),
                   float(f["impulse_n_s"]), float(f["fuel_kg"]), float(f["saturated_time_s"]))


def linear_prediction(a_closed: np.ndarray, offset_m: float, duration_s: float) -> dict:
    """The linear closed loop of Eq. 12 from a lateral offset over ``duration_s``: the final
    offset [m] and lateral speed [m/s] the linear theory predicts at the hand-over."""
    x = np.zeros(L.N_RIGID)
    x[L.Y] = offset_m
    xt = expm(a_closed * duration_s) @ x
    return {"final_offset_m": float(xt[L.Y]), "final_vy_m_s": float(xt[L.VY])}


def holds(agent_name: str, wind_m_s: float, rate_hz: float,
          offset_m: float = P.FIG7_OFFSET_M) -> bool:
    """The guidance holds a wind when the payload ends no farther from the target than it started
    (the thrust balances the wind drag: Sec. V-B)."""
    episode = closed_loop_episode(_agent(agent_name, rate_hz), offset_m, wind_m_s, rate_hz,
                                  observe_wind=True)
    return episode.final["miss_distance_m"] <= offset_m


def largest_wind_m_s(agent_name: str, rate_hz: float, low: float = WIND_SEARCH_M_S[0],
                     high: float = WIND_SEARCH_M_S[1], tol: float = WIND_SEARCH_TOL_M_S) -> float:
    """Bisection for the largest constant wind :func:`holds` (500 m offset, wind away from the
    target)."""
    if not holds(agent_name, low, rate_hz) or holds(agent_name, high, rate_hz):
        raise RuntimeError(f"the wind limit of {agent_name} is not inside [{low}, {high}] m/s")
    while high - low > tol:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if holds(agent_name, mid, rate_hz) else (low, mid)
    return 0.5 * (low + high)


def _agent(name: str, rate_hz: float) -> Baseline:
    """The classical law built for the wind-observing env it flies here (its control rate, its
    observation with the wind)."""
    return baseline_for(name, {"control_rate_hz": rate_hz, "observe_wind": True})


@dataclass(frozen=True)
class BaselineRow:
    """One classical law on one (offset, wind) case, wind observed (privileged)."""

    agent: str
    offset_m: float
    wind_m_s: float
    miss_distance_m: float
    final_vy_m_s: float
    fuel_kg: float
    saturated_s: float
    peak_excursion_deg: list[float]


def baseline_row(name: str, offset_m: float, wind_m_s: float, rate_hz: float) -> BaselineRow:
    e = closed_loop_episode(_agent(name, rate_hz), offset_m, wind_m_s, rate_hz, True)
    f = e.final
    return BaselineRow(name, offset_m, wind_m_s, float(f["miss_distance_m"]),
                       float(f["lateral_speed_m_s"]), float(f["fuel_kg"]),
                       float(f["saturated_time_s"]), e.peak_excursion_deg)


# --- the whole reproduction -------------------------------------------------------------------
@dataclass
class Reproduction:
    """Every item's result, with the histories the figures draw."""

    control_rate_hz: float
    gains: PDGains
    table3: list[Table3Row]
    table3_printed_v0: list[Table3Row]
    descent: Descent  # the Table 3 descent
    table4: dict  # eval.stability.table4 at Eq. 12
    gain_sensitivity: list[dict]
    trajectory: dict[str, np.ndarray]  # eval.stability.eigenvalues_along_trajectory
    riser: dict[tuple[float, float], Episode]  # (L_pc-bs, L_bs-pl) -> gust episode
    turbulence: dict[float, Episode]  # omega [rad/s] -> episode
    fig6: dict[float, Episode]  # offset [m] -> PD episode
    fig7: Episode
    largest_wind_m_s: dict[str, float]
    baselines: list[BaselineRow]
    pid: PIDGains
    wind_feedforward_n_per_m_s: float
    timings_s: dict[str, float] = field(default_factory=dict)

    def results(self) -> dict:
        """The content of ``results.json`` (SI units, angles in degrees, bodies ordered
        parachute, backshell, payload)."""
        t4 = self.table4
        model, a_closed = t4["model"], t4["a_closed"]
        open_loop, open_analytic = t4["open_loop"], t4["open_loop_analytic"]
        decay = {case: gust_decay(e) for case, e in self.riser.items()}
        return {
            "gains": asdict(self.gains),
            "table3": [asdict(r) for r in self.table3],
            "table4": t4["textbook"].to_dict(),
            "fig3_gust": {"peak_excursion_deg": self.riser[(0.0, 5.0)].peak_excursion_deg},
            "riser_sweep": [{"l_pc_bs_m": u, "l_bs_pl_m": lo,
                             "peak_excursion_deg": self.riser[(u, lo)].peak_excursion_deg}
                            for u, lo in P.RISER_CASES],
            "riser_decay": [{"l_pc_bs_m": u, "l_bs_pl_m": lo,
                             "rms_after_gust_deg": decay[(u, lo)].rms_deg,
                             "window_start_s": decay[(u, lo)].window_start_s}
                            for u, lo in P.RISER_CASES],
            "turbulence": [{"omega_rad_s": w, "peak_excursion_deg": e.peak_excursion_deg}
                           for w, e in self.turbulence.items()],
            "fig6": [asdict(fig6_row(off, e)) for off, e in self.fig6.items()],
            "fig7_wind26": {"final_theta_deg": [float(v) for v in self.fig7.theta_deg[-1]],
                            "final_offset_m": float(self.fig7.final["miss_distance_m"])},
            # --- beyond the required keys ---
            "largest_wind_m_s": self.largest_wind_m_s,
            "table3_printed_v0": [asdict(r) for r in self.table3_printed_v0],
            "table4_exact_response": {k: float(v) for k, v in t4["exact"].items()
                                      if k not in ("t", "y")},
            "table4_eq24": t4["eq24_textbook"].to_dict(),
            "eigenvalues": {
                "open_loop": open_loop.to_dict(), "open_loop_eqs15_19": open_analytic.to_dict(),
                "closed_loop": [[float(e.real), float(e.imag)]
                                for e in t4["closed_loop_eigenvalues"]],
                "horizontal": [t4["horizontal_pair"].real, t4["horizontal_pair"].imag],
                "horizontal_eq24": [t4["horizontal_pair_eq24"].real,
                                    t4["horizontal_pair_eq24"].imag],
                "jacobian_max_abs_diff_eq14": float(np.abs(model.a - t4["a_analytic"]).max()),
            },
            "linearisation": {"density_kg_m3": model.density_kg_m3,
                              "inertial_mass_kg": model.inertial_mass_kg,
                              "inertia_kg_m2": model.inertia_kg_m2,
                              "a": model.a.tolist(), "b": model.b.tolist()},
            "gain_sensitivity": self.gain_sensitivity,
            "pid_gains": asdict(self.pid),
            "wind_feedforward_n_per_m_s": self.wind_feedforward_n_per_m_s,
            "baselines": [asdict(b) for b in self.baselines],
            "fig7_peak_excursion_deg": self.fig7.peak_excursion_deg,
            "fig6_descent_s": [float(e.t_s[-1]) for e in self.fig6.values()],
            "fig6_linear_prediction": [
                {"offset_m": off, **linear_prediction(a_closed, off, float(e.t_s[-1]))}
                for off, e in self.fig6.items()],
            "config": {
                "control_rate_hz": self.control_rate_hz,
                "physics_dt_s": {"table5_0m_5m": self.riser[(0.0, 5.0)].physics_dt_s,
                                 "table6_5m_5m": self.fig6[P.FIG6_OFFSETS_M[0]].physics_dt_s,
                                 "rigid": self.descent.dt_s},
                "isp_s": Vehicle().thrusters.isp_s,
                "cpu_count": os.cpu_count(),
            },
            "timings_s": self.timings_s,
        }


def reproduce(rate_hz: float = DEFAULT_CONTROL_RATE_HZ) -> Reproduction:
    """Run every item at the env control rate ``rate_hz``."""
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    t3, descent = table3()
    t3_printed, _ = table3(P.TABLE3_V0_PRINTED_M_S)
    lap("table3")

    gains = pd_gains()  # Table 4, Eqs. 14-25
    t4 = stability.table4(gains=gains)
    sensitivity = gain_sensitivity()
    trajectory = stability.eigenvalues_along_trajectory(gains=gains)
    lap("table4")

    riser = {(u, lo): gust_episode(u, lo, rate_hz) for u, lo in P.RISER_CASES}  # Figs. 3-5
    lap("gust")

    turbulence = {w: turbulence_episode(w, rate_hz) for w in TURBULENCE_OMEGAS_RAD_S}
    lap("turbulence")

    pd = PD.from_gains(gains)
    fig6 = {off: closed_loop_episode(pd, off, 0.0, rate_hz) for off in P.FIG6_OFFSETS_M}
    lap("fig6")

    fig7 = closed_loop_episode(pd, P.FIG7_OFFSET_M, P.FIG7_WIND_M_S, rate_hz)
    wind_limits = {name: largest_wind_m_s(name, rate_hz) for name in WIND_LIMIT_NAMES}
    lap("fig7")

    baselines = [baseline_row(name, offset, wind, rate_hz)
                 for name in BASELINE_NAMES for offset, wind in BASELINE_CASES]
    lap("baselines")

    return Reproduction(rate_hz, gains, t3, t3_printed, descent, t4, sensitivity, trajectory,
                        riser, turbulence, fig6, fig7, wind_limits, baselines, pid_gains(),
                        wind_feedforward_n_per_m_s(), timings)

