"""The clairvoyant optimum of each episode: least miss, then least propellant (``oracle``).

For one episode, knowing all of its conditions (wind profile, gust, turbulence realisation,
dispersions), the open-loop lateral thrust history u(t) within +-T_max that

* stage 1 minimises the payload's miss distance at the hand-over altitude: ``oracle_miss_m``;
* stage 2 minimises the propellant among the histories with miss <= m:
  ``oracle_fuel_kg(m)`` for m = the success radius (100 m) and m = max(stage-1 miss, 1 m),

the two-stage least-miss-then-least-fuel formulation of powered-landing guidance (Acikmese &
Blackmore).  No causal policy can beat it: it is the reference every policy's miss and propellant
are measured against.

Dynamics
--------
Every history is flown on the env's own path: the multibody of ``chute_env.physics.kernel``,
stepped control step by control step through the compiled episode bookkeeping
``chute_env.physics.episode.step_batch`` (the function the single env steps with), in the
env's default settings (:func:`chute_env.envs.core.env_settings` with ``randomization=
"nominal"``, 10 Hz).  Rows of a batch are independent, so a history flown here gives the same
bits as ``gym.make("MarsParachute-v0", randomization="nominal")`` reset with the episode's
conditions and stepped with the history's commanded fractions.  Miss: |payload y| linearly
interpolated to the hand-over altitude; propellant: sum over the flown control steps of
|u| T_max dt / (Isp g0), the env's ``fuel_kg``.

Method: sequential linear programming
--------------------------------------
The command is piecewise constant over blocks of ``block_steps`` control steps (production:
:data:`BLOCK_S` = 1 s; the full-dimensional check: one block per control step).  The miss is
close to linear in the history (the thrust is small against the drag), so each iteration

1. takes the sensitivity g_j = d(final offset)/d(u_j) of every block by a forward difference of
   :data:`FD_STEP`, all perturbed histories flown side by side in one batched call (a row whose
   perturbation starts at block j is copied from the unperturbed row when it reaches block j:
   on average half the descent is flown per row);
2. solves an LP (HiGHS, ``scipy.optimize.linprog``) in the step du within a trust region
   |du_j| <= Delta and the thrust bounds |u_j + du_j| <= 1, with t_j >= |u_j + du_j|:
   stage 1: min s + eps w.t, s >= |y + g.du|; stage 2: min w.t + mu s, |y + g.du| <= m + s
   (w_j: propellant per unit |u_j| over the block's flown steps; the elastic slack s keeps the
   LP feasible; the exact-penalty weight mu exceeds the constraint's multiplier);
3. flies the step's history (the true nonlinear descent) and accepts it when the merit
   (stage 1: |y| + eps fuel; stage 2: fuel + mu max(|y| - m, 0)) falls, with the usual
   trust-region update on the ratio of actual to predicted decrease (predicted: the LP's change
   of its objective, applied to the flown merit; a pulsed pair's propellant is not w.|u|).

Each stage runs from several starts (zero thrust, full thrust toward the target, the PD's own
history averaged over the blocks; stage 2 also from stage 1's best history) and keeps the best;
with pulsed thrusters stage 1 ends with a coordinate search on the quantised miss (:func:`polish`);
stage 2 reports only a history whose *flown* miss is within m.  Everything is deterministic: the
same episode gives the same history and metrics.

Results
-------
``python -m eval.oracle --suite NAME`` (``eval.oracle.cli``) solves the first ``--episodes``
(default 300) episodes of a suite and writes ``eval/oracle_results/NAME.json``
(``eval.oracle.results``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from chute_env.aerodynamics import coefficient_table
from chute_env.conditions import Conditions
from chute_env.envs.core import Descents, EnvSettings, env_settings, settings_vector
from chute_env.envs.spec import OBS_INDEX, OBS_SCALE, observation_offset
from chute_env.physics import episode as E
from chute_env.physics import kernel

BLOCK_S = 1.0  # production parametrisation: the command held over 1 s blocks
FD_STEP = 0.01  # forward-difference perturbation of a block's command (fraction of T_max)
MISS_FLOOR_M = 1.0  # stage 2's second radius: max(stage-1 miss, 1 m)
TARGET_TOLERANCE_M = 1e-3  # stage 1 stops once the flown miss is this small
FUEL_TIE_M_PER_KG = 1e-3  # stage 1's eps: least propellant only breaks ties between misses
PENALTY_KG_PER_M = 1.0  # stage 2's mu (the miss constraint's multiplier is ~0.02 kg/m)
IDLE_WEIGHT_KG = 1e-6  # cost of a block after the hand-over (it is never flown: zero it)
MAX_ITERATIONS = 60
DECREASE_TOLERANCE = 1e-4  # stop when the LP predicts less merit decrease than this (m or kg)
RADIUS_MARGIN_M = 1e-3  # stage 2's LP aims this far inside the radius
MIN_TRUST = 1e-4  # stop when the trust region is this small (fraction of T_max)
POLISH_ROUNDS = 8  # pulsed thrusters: at most this many rounds of stage 1's coordinate polish
HORIZON_MARGIN_S = 5.0  # blocks beyond the zero-thrust descent time, for slower descents


# --- flying histories ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Flights:
    """Per row of a batch: the flown outcome (miss from the interpolated final offset)."""

    final_offset_m: np.ndarray
    impulse_n_s: np.ndarray
    fuel_kg: np.ndarray
    steps: np.ndarray  # control steps flown, including the one that crosses the hand-over
    failed: np.ndarray  # numerical failure or time limit: no miss distance

    @property
    def miss_m(self) -> np.ndarray:
        return np.abs(self.final_offset_m)


class Episode:
    """One episode's descent, flown for a batch of thrust histories at a time."""

    def __init__(self, conditions: Conditions, settings: EnvSettings | None = None) -> None:
        self.settings = s = settings or env_settings("nominal")
        self.conditions = conditions
        self.pulsed = s.thrusters == "pulsed"
        # pulsed: a step of at least one minimum on-time, so that the on-time quantisation (a
        # few % of it) and the rounding below the minimum stay small against it
        self.fd_step = max(FD_STEP, conditions.thrusters.min_on_time_s / s.control_period_s
                           ) if self.pulsed else FD_STEP
        one = Descents(s, 1)
        one.load(0, conditions)
        self._first = one  # row 0 after the reset: copied into every row of a batch
        self.max_thrust_n = float(one.book[0, E.MAX_THRUST_N])
        self.exhaust_speed_m_s = float(one.book[0, E.EXHAUST_SPEED_M_S])
        self.fuel_per_step_kg = self.max_thrust_n * s.control_period_s / self.exhaust_speed_m_s
        self._constants = (coefficient_table(s.vehicle.parachute), settings_vector(s),
                           OBS_INDEX.astype(np.int64), observation_offset(s.handover_altitude_m),
                           1.0 / OBS_SCALE)

    def fly(self, actions: np.ndarray, starts: np.ndarray | None = None) -> Flights:
        """Fly each row of ``actions`` (R, K): commanded fractions of T_max per control step.

        ``starts[r]``: row r equals row 0 before that control step (rows ordered by it), so it
        is flown from row 0's state there; ``None``: every row from the start."""
        rows, horizon = actions.shape
        starts = np.zeros(rows, dtype=np.int64) if starts is None else starts
        one = self._first
        arrays = {name: np.repeat(getattr(one, name), rows, axis=0)
                  for name in ("states", "params", "wind_params", "tables", "compression",
                               "status", "book", "outcome", "terms", "noise", "obs")}
        aero, settings, obs_index, obs_offset, inv_scale = self._constants
        command = np.zeros(rows)
        done = np.zeros(rows, dtype=bool)
        offset, impulse, steps = np.zeros(rows), np.zeros(rows), np.zeros(rows, dtype=np.int64)
        failed = np.zeros(rows, dtype=bool)
        active = 1
        for k in range(self.settings.max_steps):
            while not done[0] and active < rows and starts[active] <= k:
                for a in arrays.values():  # row `active` joins: row 0's state so far
                    a[active] = a[0]
                active += 1
            n = active
            command[:n] = actions[:n, k] if k < horizon else 0.0
            a = arrays
            E.step_batch(kernel.MULTIBODY, a["states"][:n], a["params"][:n], aero,
                         a["wind_params"][:n], a["tables"][:n], a["compression"][:n],
                         a["status"][:n], command[:n], a["book"][:n], a["outcome"][:n],
                         a["terms"][:n], settings, obs_index, obs_offset, inv_scale,
                         a["noise"][:n], a["obs"][:n])
            outcome = a["outcome"][:n]
            ended = (outcome[:, E.TERMINATED] | outcome[:, E.TRUNCATED]) & ~done[:n]
            for r in np.flatnonzero(ended):
                book = a["book"][r]
                offset[r], impulse[r] = book[E.FINAL_Y_M], book[E.IMPULSE_N_S]
                steps[r], failed[r] = k + 1, not outcome[r, E.TERMINATED]
            done[:n] |= ended
            if done[:n].all() and (done[0] or active == rows):
                break
        late = ~done  # never reached: identical to row 0 (its history ended first)
        offset[late], impulse[late], steps[late], failed[late] = (offset[0], impulse[0], steps[0],
                                                                 failed[0])
        return Flights(offset, impulse, impulse / self.exhaust_speed_m_s, steps, failed)

    def pd_history(self) -> np.ndarray:
        """The PD's commanded fractions per control step on this episode (a start)."""
        from agents.baselines import PD

        one = Descents(self.settings, 1)
        one.load(0, self.conditions)
        policy, history = PD(), []
        while not (one.outcome[0, E.TERMINATED] or one.outcome[0, E.TRUNCATED]):
            action, _ = policy.predict(one.obs, deterministic=True)
            history.append(float(action[0, 0]))
            one.step(np.asarray(action, dtype=np.float64)[:, 0])
        return np.asarray(history)


# --- the parametrisation ---------------------------------------------------------------------
@dataclass(frozen=True)
class Blocks:
    """The command held over ``size`` control steps at a time, ``count`` blocks."""

    size: int
    count: int

    def history(self, u: np.ndarray) -> np.ndarray:
        """(..., count) block commands -> (..., count * size) per control step."""
        return np.repeat(u, self.size, axis=-1)

    def average(self, history: np.ndarray) -> np.ndarray:
        """A per-step history (any length) -> the mean command of each block."""
        padded = np.zeros(self.count * self.size)
        n = min(history.size, padded.size)
        padded[:n] = history[:n]
        return padded.reshape(self.count, self.size).mean(axis=1)

    def flown_steps(self, steps: int) -> np.ndarray:
        """Control steps of each block flown in a descent of ``steps`` control steps."""
        first = np.arange(self.count) * self.size
        return np.clip(steps - first, 0, self.size)


# --- sequential linear programming -----------------------------------------------------------
@dataclass
class Iterate:
    u: np.ndarray  # block commands in [-1, 1]
    offset_m: float
    fuel_kg: float
    steps: int
    failed: bool


@dataclass
class Solution:
    best: Iterate | None  # the best history (stage 2: the best within the radius), or None
    status: str  # "optimal", "iteration_limit", "trust_region", "infeasible", "failed"
    iterations: int
    flights: int  # descents flown (FD rows and trial steps)


def _iterate(episode: Episode, blocks: Blocks, u: np.ndarray) -> Iterate:
    f = episode.fly(blocks.history(u)[None, :])
    return Iterate(u, float(f.final_offset_m[0]), float(f.fuel_kg[0]), int(f.steps[0]),
                   bool(f.failed[0]))


def _fly_moves(episode: Episode, blocks: Blocks, x: Iterate, moved: np.ndarray,
               values: np.ndarray) -> Flights:
    """Row 0: x's history; row r: block ``moved[r - 1]`` (ascending) set to ``values[r - 1]``,
    flown from row 0's state where it departs from it, all rows in one batched call."""
    u = np.repeat(x.u[None, :], moved.size + 1, axis=0)
    u[np.arange(1, moved.size + 1), moved] = values
    return episode.fly(blocks.history(u), np.concatenate([[0], moved * blocks.size]))


def _sensitivity(episode: Episode, blocks: Blocks, x: Iterate) -> tuple[np.ndarray, int]:
    """d(final offset)/d(u_j) [m per unit fraction] of every block flown, one batched call."""
    flown = np.flatnonzero(blocks.flown_steps(x.steps) > 0)
    # The ideal thruster is linear in the command beyond +-1 too; a pulsed one saturates at a
    # full period, so its step points into [-1, 1]
    step = np.full(flown.size, episode.fd_step)
    if episode.pulsed:
        step[x.u[flown] > 0.0] *= -1.0
    f = _fly_moves(episode, blocks, x, flown, x.u[flown] + step)
    g = np.zeros(blocks.count)
    g[flown] = (f.final_offset_m[1:] - f.final_offset_m[0]) / step
    return g, flown.size + 1


def _merit(x: Iterate, radius_m: float | None) -> float:
    """Stage 1 (radius None): |y| + eps fuel; stage 2: fuel + mu max(|y| - m, 0)."""
    if x.failed:
        return math.inf
    if radius_m is None:
        return abs(x.offset_m) + FUEL_TIE_M_PER_KG * x.fuel_kg
    return x.fuel_kg + PENALTY_KG_PER_M * max(abs(x.offset_m) - radius_m, 0.0)


def _lp_step(x: Iterate, g: np.ndarray, w: np.ndarray, trust: float,
             radius_m: float | None) -> tuple[np.ndarray, float]:
    """The LP of the module docstring: (du, predicted merit at u + du)."""
    from scipy.optimize import linprog
    from scipy.sparse import bmat, csr_matrix, identity

    n = g.size
    eye = identity(n, format="csr")
    # rows: du - t <= -u, -du - t <= u (t >= |u + du|); then the two miss rows with slack s
    upper = bmat([[eye, -eye, None], [-eye, -eye, None],
                  [csr_matrix(g), None, csr_matrix([[-1.0]])],
                  [csr_matrix(-g), None, csr_matrix([[-1.0]])]], format="csr")
    m = 0.0 if radius_m is None else radius_m
    rhs = np.concatenate([-x.u, x.u, [m - x.offset_m, m + x.offset_m]])
    if radius_m is None:  # s is the miss itself
        cost = np.concatenate([np.zeros(n), FUEL_TIE_M_PER_KG * w, [1.0]])
    else:  # s is the excess over the radius
        cost = np.concatenate([np.zeros(n), w, [PENALTY_KG_PER_M]])
    bounds = ([(max(-1.0 - ui, -trust), min(1.0 - ui, trust)) for ui in x.u]
              + [(0.0, None)] * (n + 1))
    res = linprog(cost, A_ub=upper, b_ub=rhs, bounds=bounds, method="highs")
    current = _merit(x, radius_m)
    if res.status != 0:
        return np.zeros(n), current
    # The prediction is the LP's *change* from du = 0 applied to the flown merit: the LP's
    # propellant w.|u| is the nominal thruster's, and a pulsed one's (thrust scale, build-up and
    # tail-off) differs from it by a few %, more than any decrease near the optimum
    t0 = np.abs(x.u)
    at_zero = (abs(x.offset_m) + FUEL_TIE_M_PER_KG * float(w @ t0) if radius_m is None
               else float(w @ t0) + PENALTY_KG_PER_M * max(abs(x.offset_m) - m, 0.0))
    return res.x[:n], current - (at_zero - float(res.fun))


def slp(episode: Episode, blocks: Blocks, start: np.ndarray, radius_m: float | None,
        max_iterations: int = MAX_ITERATIONS) -> Solution:
    """Stage 1 (``radius_m`` None) or stage 2 (least fuel with miss <= radius_m) from ``start``.

    After an accepted step the sensitivity is kept (a chord step: the map is nearly linear, so
    an earlier g with the flown offset converges at one descent per step); it is taken afresh
    when a step is rejected or fits poorly, and always before convergence is declared."""
    x = _iterate(episode, blocks, np.clip(start, -1.0, 1.0))
    flights = 1
    if x.failed:
        return Solution(None, "failed", 0, flights)
    # the LP aims just inside the radius, so that the flown miss lands within it
    aim = None if radius_m is None else max(radius_m - RADIUS_MARGIN_M, 0.0)

    def better(a: Iterate | None, b: Iterate) -> Iterate | None:
        """The better of two histories that count (stage 2: only those within the radius)."""
        if radius_m is not None and abs(b.offset_m) > radius_m:
            return a
        return b if a is None or _merit(b, radius_m) < _merit(a, radius_m) else a

    best = better(None, x)
    trust, status, iterations = 1.0, "iteration_limit", 0
    g, fresh = None, False
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (reported after the loop)
        if radius_m is None and abs(x.offset_m) <= TARGET_TOLERANCE_M:
            status = "optimal"
            break
        if g is None:
            g, rows = _sensitivity(episode, blocks, x)
            flights += rows
            fresh = True
        w = episode.fuel_per_step_kg * blocks.flown_steps(x.steps)
        w = np.where(w > 0.0, w, IDLE_WEIGHT_KG)
        du, predicted = _lp_step(x, g, w, trust, aim)
        current = _merit(x, radius_m)
        decrease = current - predicted
        if decrease <= DECREASE_TOLERANCE:
            if fresh:
                status = "optimal"
                break
            g = None  # converged on an old sensitivity: check with a fresh one
            continue
        trial = _iterate(episode, blocks, np.clip(x.u + du, -1.0, 1.0))
        flights += 1
        ratio = (current - _merit(trial, radius_m)) / decrease
        if ratio < 0.25 and aim is not None and abs(trial.offset_m) > radius_m:
            # second-order correction: the same LP with the model's error on this step added
            # to the offset, so that the step lands within the radius it aimed at
            error = trial.offset_m - (x.offset_m + float(g @ du))
            shifted = Iterate(x.u, x.offset_m + error, x.fuel_kg, x.steps, x.failed)
            du_c, predicted_c = _lp_step(shifted, g, w, trust, aim)
            corrected = _iterate(episode, blocks, np.clip(x.u + du_c, -1.0, 1.0))
            flights += 1
            ratio_c = (current - _merit(corrected, radius_m)) / decrease
            if ratio_c > ratio:
                du, trial, ratio = du_c, corrected, ratio_c
        if ratio > 0.0:
            x = trial
            best = better(best, x)
            if ratio > 0.75 and np.max(np.abs(du)) >= 0.99 * trust:
                trust = min(2.0 * trust, 1.0)
            elif ratio < 0.25:
                trust *= 0.5
            if ratio < 0.5:
                g = None
            fresh = False
        elif not fresh:
            g = None  # an old sensitivity may be what failed: retry with a fresh one
        else:
            trust = 0.25 * np.max(np.abs(du))
            if trust < MIN_TRUST:
                status = "trust_region"
                break
    if best is None:
        status = "infeasible"
    return Solution(best, status, iterations, flights)


def polish(episode: Episode, blocks: Blocks, x: Iterate) -> tuple[Iterate, int]:
    """Stage 1's end with pulsed thrusters: the flown miss is a staircase in the commands (on-time
    quanta, minimum on-time), on which the SLP's trust region stalls up to a metre or so from
    the target.  A coordinate search on the staircase itself: each round flies side by side one
    row per block, that block's command moved by the step its sensitivity says cancels the
    offset, and keeps the closest row while it is closer.  Returns (iterate, descents flown)."""
    flights = 0
    for _ in range(POLISH_ROUNDS):
        if abs(x.offset_m) <= TARGET_TOLERANCE_M:
            break
        g, rows = _sensitivity(episode, blocks, x)
        flights += rows
        moved = np.flatnonzero((blocks.flown_steps(x.steps) > 0) & (g != 0.0))
        values = np.clip(x.u[moved] - x.offset_m / g[moved], -1.0, 1.0)
        f = _fly_moves(episode, blocks, x, moved, values)
        flights += moved.size + 1
        miss = np.where(f.failed, np.inf, f.miss_m)
        r = int(np.argmin(miss[1:])) + 1
        if not miss[r] < abs(x.offset_m):
            break
        u = x.u.copy()
        u[moved[r - 1]] = values[r - 1]
        x = Iterate(u, float(f.final_offset_m[r]), float(f.fuel_kg[r]), int(f.steps[r]), False)
    return x, flights


# --- the two stages ---------------------------------------------------------------------------
def _pick(solutions: list[Solution], radius_m: float | None) -> Solution:
    found = [s for s in solutions if s.best is not None]
    if not found:
        return Solution(None, "infeasible" if radius_m is not None else "failed",
                        sum(s.iterations for s in solutions), sum(s.flights for s in solutions))
    top = min(found, key=lambda s: _merit(s.best, radius_m))
    return Solution(top.best, top.status, sum(s.iterations for s in solutions),
                    sum(s.flights for s in solutions))


def solve(conditions: Conditions, block_s: float | None = BLOCK_S,
          settings: EnvSettings | None = None, warm: dict | None = None) -> dict:
    """Both stages on one episode.  ``block_s`` None: one free command per control step.

    Starts: zero thrust, full thrust toward the target and the PD's history for stage 1; stage
    1's best, zero thrust and the PD's history for stage 2 (pulsed thrusters: stage 1's best
    after :func:`polish`, and the SLP's own end as a fourth start).  ``warm``: per-step histories by
    problem (``"miss"``, ``"fuel_100m"``, ``"fuel_floor"``: another parametrisation's optima);
    with it each problem has two starts, the warm one and zero thrust (stage 1) or stage 1's
    best (stage 2).  Returns the metrics (``oracle_miss_m``,
    ``oracle_fuel_kg_100m`` ...), each problem's solver status, and the optimal histories
    (commanded fractions per control step) under ``histories``."""
    started = time.perf_counter()
    warm = warm or {}
    episode = Episode(conditions, settings)
    s = episode.settings
    size = 1 if block_s is None else max(1, round(block_s / s.control_period_s))
    unguided = episode.fly(np.zeros((1, 0)))
    horizon = int(unguided.steps[0]) + round(HORIZON_MARGIN_S / s.control_period_s)
    blocks = Blocks(size, math.ceil(horizon / size))
    toward = -math.copysign(1.0, float(unguided.final_offset_m[0]) or 1.0)
    zero, pd = np.zeros(blocks.count), blocks.average(episode.pd_history())

    def run(problem: str, radius_m: float | None, starts: list[np.ndarray]) -> Solution:
        if warm:  # the warm start and the first of the others
            starts = [starts[0], blocks.average(np.asarray(warm[problem], dtype=float))]
        return _pick([slp(episode, blocks, u, radius_m) for u in starts], radius_m)

    stage1 = run("miss", None, [zero, np.full(blocks.count, toward), pd])
    stage2_starts = [zero, pd]
    if episode.pulsed and stage1.best is not None:
        polished, polish_flights = polish(episode, blocks, stage1.best)
        if polished is not stage1.best:  # the SLP's own end stays a start of stage 2
            stage2_starts.append(stage1.best.u)
        stage1 = Solution(polished, stage1.status, stage1.iterations,
                          stage1.flights + polish_flights)
    out = {"block_steps": size, "blocks": blocks.count,
           "unguided_miss_m": float(unguided.miss_m[0]), "status_miss": stage1.status,
           "iterations_miss": stage1.iterations}
    histories = {}
    flights = stage1.flights
    if stage1.best is None:  # every start diverged (never seen): nothing to report
        out.update(oracle_miss_m=None, flights=flights, wall_s=time.perf_counter() - started)
        return {**out, "histories": histories}
    miss = abs(stage1.best.offset_m)
    out.update(oracle_miss_m=miss, oracle_final_offset_m=stage1.best.offset_m,
               oracle_miss_fuel_kg=stage1.best.fuel_kg)
    histories["miss"] = blocks.history(stage1.best.u)
    found = []  # stage 2's best histories
    for key, radius in (("100m", s.success_radius_m), ("floor", max(miss, MISS_FLOOR_M))):
        out[f"radius_{key}_m"] = radius
        if miss > radius:  # nothing lands within it: no propellant figure
            out.update({f"oracle_fuel_kg_{key}": None, f"status_fuel_{key}": "infeasible"})
            continue
        stage2 = run(f"fuel_{key}", radius, [stage1.best.u, *stage2_starts])
        flights += stage2.flights
        best = stage2.best
        out.update({f"oracle_fuel_kg_{key}": best.fuel_kg,
                    f"oracle_fuel_miss_{key}_m": abs(best.offset_m),
                    f"status_fuel_{key}": stage2.status,
                    f"iterations_fuel_{key}": stage2.iterations})
        histories[f"fuel_{key}"] = blocks.history(best.u)
        found.append(best)
    out["taken_from_other_stage"] = _best_of_all(out, histories, [stage1.best, *found], blocks)
    out.update(flights=flights, wall_s=time.perf_counter() - started)
    return {**out, "histories": histories}


def _best_of_all(out: dict, histories: dict, found: list[Iterate], blocks: Blocks) -> list[str]:
    """Each figure from the best history any stage found: the closest for ``oracle_miss_m``, the
    cheapest landing within the radius for each ``oracle_fuel_kg_*`` (with the pulsed
    thrusters' quantised impulses one SLP can stall short of a history another stage found;
    the floor radius stays the one stage 2 was solved for, max(stage 1's miss, 1 m)).  Updates
    ``out`` and ``histories``; returns the figures taken from another stage's history."""
    taken = []
    closest = min(found, key=lambda b: abs(b.offset_m))
    if abs(closest.offset_m) < out["oracle_miss_m"]:
        out.update(oracle_miss_m=abs(closest.offset_m), oracle_final_offset_m=closest.offset_m,
                   oracle_miss_fuel_kg=closest.fuel_kg)
        histories["miss"] = blocks.history(closest.u)
        taken.append("oracle_miss_m")
    for key in ("100m", "floor"):
        figure = f"oracle_fuel_kg_{key}"
        if out.get(figure) is None:
            continue
        within = [b for b in found if abs(b.offset_m) <= out[f"radius_{key}_m"]]
        cheapest = min(within, key=lambda b: b.fuel_kg)
        if cheapest.fuel_kg < out[figure]:
            out.update({figure: cheapest.fuel_kg,
                        f"oracle_fuel_miss_{key}_m": abs(cheapest.offset_m)})
            histories[f"fuel_{key}"] = blocks.history(cheapest.u)
            taken.append(figure)
    return taken


def flown_settings(env: dict | None = None) -> EnvSettings:
    """The settings a suite's episodes are flown with (its ``env``: e.g. the flight setting's
    pulsed thrusters), as the evaluation flies them: ``randomization="nominal"``."""
    return env_settings("nominal", **(env or {}))


def solve_episode(conditions: Conditions, full: bool, env: dict | None = None) -> dict:
    """The production solve (1-s blocks) of one episode flown with the env settings ``env``;
    with ``full``, also the full-dimensional one (one command per control step, from the
    production optima and one other start each) and the gaps between them."""
    settings = flown_settings(env)
    production = solve(conditions, settings=settings)
    warm = production.pop("histories")
    record = {"production": production}
    if full:
        dense = solve(conditions, None, settings, warm=warm)
        dense.pop("histories")
        record["full_dimensional"] = dense
        record["gap"] = gaps(production, dense)
    return record


GAP_KEYS = ("oracle_miss_m", "oracle_fuel_kg_100m", "oracle_fuel_kg_floor")


def gaps(production: dict, dense: dict) -> dict:
    """production - full-dimensional, per figure (> 0: the 1-s blocks lose that much)."""
    out = {}
    for key in GAP_KEYS:
        a, b = production.get(key), dense.get(key)
        out[key] = None if a is None or b is None else a - b
    return out


# --- checking it as a bound --------------------------------------------------------------------
def replay(conditions: Conditions, history: np.ndarray, env_kwargs: dict | None = None) -> dict:
    """Fly a per-step history in ``gym.make("MarsParachute-v0", randomization="nominal",
    **env_kwargs)`` reset with ``conditions`` (float32 actions, as a policy gives them; zero
    thrust after the history ends); the env's final metrics."""
    import gymnasium as gym

    env = gym.make("MarsParachute-v0", randomization="nominal", **(env_kwargs or {}))
    env.reset(options=conditions)
    k, info, done = 0, {}, False
    while not done:
        action = np.array([history[k] if k < len(history) else 0.0], dtype=np.float32)
        _, _, terminated, truncated, info = env.step(action)
        done, k = terminated or truncated, k + 1
    env.close()
    return info


