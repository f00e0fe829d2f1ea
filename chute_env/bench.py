"""Speed figures: RK4 substeps/s of the compiled kernel, env steps/s against LunarLander.

    python -m chute_env.bench [--seconds S] [--skip-env]

Prints figures; asserts nothing.  Every ratio is against a baseline measured in the same run;
the vector env's 2 threads against 1 also beside two busy processes that the bench starts.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from chute_env.distributions import FLIGHT_SETTINGS, FLIGHT_V2_SETTINGS, draw_conditions
from chute_env.envs.core import Descents, env_settings
from chute_env.params import Vehicle
from chute_env.physics import kernel
from chute_env.physics.jit import set_num_threads
from chute_env.simulator import Simulator, initial_state
from chute_env.validation import UsageError, check_range
from chute_env.wind import Dryden, Gust, WindField

PROG = "python -m chute_env.bench"
MAX_SECONDS = 600.0  # measuring time per figure (the bench measures about 20)


def _rate(run, units_per_call: int, seconds: float) -> float:
    run()  # warm (compilation, caches)
    calls, start = 0, time.perf_counter()
    while calls == 0 or time.perf_counter() - start < seconds:  # at least one measured call
        run()
        calls += 1
    return calls * units_per_call / (time.perf_counter() - start)


def kernel_figures(seconds: float) -> dict[str, float]:
    set_num_threads(1)  # per-vehicle figures on one thread, as the default envs step
    vehicle = Vehicle()
    sim = Simulator(vehicle)
    wind = WindField(constant_m_s=5.0, gust=Gust(), turbulence=Dryden())
    sim.set_wind(wind, np.random.default_rng(0), 0.0, 7000.0)
    start = initial_state(vehicle)
    steps = 2000

    def single():
        sim.reset(start)
        sim.advance(250.0, steps)

    figures = {"single": _rate(single, steps, seconds)}
    for n in (1, 64, 256):
        figures[f"batch{n}"] = _batch_rate(sim, start, n, max(10, steps // n), seconds)
    figures["env_single"] = _episode_step_rate(1, 1, seconds)
    figures["env_vector"] = _episode_step_rate(64, 1, seconds)
    return figures


def _episode_step_rate(n: int, threads: int, seconds: float) -> float:
    """RK4 substeps/s per vehicle of the env's compiled step (integration + bookkeeping) for n
    vehicles on ``threads`` threads (one: the calling thread, as the single env and the default
    vector env step)."""
    settings = env_settings("train")
    core = Descents(settings, n, threads)
    rng = np.random.default_rng(0)
    for i in range(n):
        core.load(i, draw_conditions(rng, settings.randomization))
    start = core.states.copy(), core.book.copy()
    actions = np.full(n, 0.5)

    def steps():
        core.states[:], core.book[:] = start  # 100 steps from the episodes' start
        for _ in range(100):
            core.step(actions)

    return _rate(steps, 100 * n * settings.physics_substeps, seconds)


def _episode_steps_per_s(env, actions: np.ndarray, seconds: float) -> float:
    """Steps/s of a single env with pre-drawn uniform random actions (the same cost for every
    env measured), resetting each episode as it ends; the loop is what a plain rollout does."""
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while steps == 0 or time.perf_counter() - start < seconds:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    return steps / (time.perf_counter() - start)


def _vector_steps_per_s(env, actions: np.ndarray, seconds: float) -> float:
    """Agent-steps/s of a vector env (it resets its finished sub-envs itself)."""
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while steps == 0 or time.perf_counter() - start < seconds:
        for action in actions:
            env.step(action)
        steps += len(actions) * env.num_envs
    return steps / (time.perf_counter() - start)


# A busy loop that ends by itself once its parent has gone (killed or not).
BUSY = """
import os
parent = os.getppid()
while os.getppid() == parent:
    for _ in range(100_000):
        pass
"""


@contextmanager
def busy_processes(count: int) -> Iterator[None]:
    """``count`` busy-loop child processes while the block runs, killed after it (Ctrl-C too)."""
    children: list[subprocess.Popen] = []
    try:
        for _ in range(count):
            children.append(subprocess.Popen([sys.executable, "-c", BUSY],
                                             stderr=subprocess.DEVNULL))
        yield
    finally:
        for child in children:
            child.kill()
            child.wait()


def loaded_thread_figures(seconds: float) -> None:
    """The 64-env vector env on 2 threads against 1 beside two busy processes (which hold both
    cores of a 2-core machine): agent-steps/s in 5 alternating pairs, the median ratio."""
    import gymnasium as gym

    envs = [gym.make_vec("MarsParachute-v0", num_envs=64, threads=t) for t in (1, 2)]
    actions = np.random.default_rng(1).uniform(-1, 1, (20, 64, 1)).astype(np.float32)
    for env in envs:
        _vector_steps_per_s(env, actions[:5], 0.0)  # warm
    with busy_processes(2):
        pairs = [[_vector_steps_per_s(env, actions, seconds / 5) for env in envs]
                 for _ in range(5)]
    one, two = (float(np.median(rates)) for rates in zip(*pairs))
    ratios = sorted(b / a for a, b in pairs)
    print(f"vector env, 64 envs, beside 2 busy processes, agent-steps/s: 1 thread {one:,.0f}, "
          f"2 threads {two:,.0f}; 2 threads / 1 thread: {float(np.median(ratios)):.2f} x "
          f"(median of 5 alternating pairs, range {ratios[0]:.2f}-{ratios[-1]:.2f})")


def import_and_first_step_s() -> float:
    """Wall time of `import chute_env; gym.make; reset; step` in a fresh interpreter."""
    code = ("import time; t = time.perf_counter(); import gymnasium as gym, chute_env; "
            "e = gym.make('MarsParachute-v0'); e.reset(seed=0); e.step(e.action_space.sample()); "
            "print(time.perf_counter() - t)")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # warm cache
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return float(out.stdout.strip())


def env_figures(seconds: float) -> None:
    import gymnasium as gym

    import chute_env  # noqa: F401  (registers MarsParachute-v0)

    rng = np.random.default_rng(0)
    ours = gym.make("MarsParachute-v0")
    single = _episode_steps_per_s(ours, rng.uniform(-1, 1, (2000, 1)).astype(np.float32),
                                  seconds)
    print(f"MarsParachute-v0 steps/s (single env) : {single:12,.0f}")
    try:
        lander = gym.make("LunarLanderContinuous-v3")
    except gym.error.DependencyNotInstalled:
        print("LunarLanderContinuous-v3: not installed (pip install 'gymnasium[box2d]')")
    else:
        baseline = _episode_steps_per_s(lander, rng.uniform(-1, 1, (2000, 2)).astype(np.float32),
                                        seconds)
        print(f"LunarLanderContinuous-v3 steps/s     : {baseline:12,.0f}  "
              f"(MarsParachute-v0 is {single / baseline:.2f} x)")
        v2 = gym.make("MarsParachute-v0", **dict[str, Any](FLIGHT_V2_SETTINGS))
        v2_rate = _episode_steps_per_s(v2, rng.uniform(-1, 1, (2000, 1)).astype(np.float32),
                                       seconds)
        print(f"flight setting v2 steps/s (single env): {v2_rate:12,.0f}  "
              f"({v2_rate / baseline:.2f} x LunarLanderContinuous-v3)")
    # the flight hardware's cost: the same randomisation, ideal vs pulsed thrusters + navigation,
    # measured in alternating short bursts (the median ratio of the pairs: a load that comes and
    # goes meets both alike)
    ideal = gym.make("MarsParachute-v0", randomization="flight")
    flight = gym.make("MarsParachute-v0", **dict[str, Any](FLIGHT_SETTINGS))
    flight_actions = rng.uniform(-1, 1, (500, 1)).astype(np.float32)
    pairs = [(_episode_steps_per_s(ideal, flight_actions, seconds / 10),
              _episode_steps_per_s(flight, flight_actions, seconds / 10)) for _ in range(10)]
    ratios = sorted(i / f for i, f in pairs)
    print(f"flight setting step time / ideal      : {float(np.median(ratios)):12.2f} x  "
          f"(median of 10 alternating pairs, range {ratios[0]:.2f}-{ratios[-1]:.2f}; "
          "pulsed thrusters + navigation, flight randomization)")
    for threads in (1, 2):
        vec = gym.make_vec("MarsParachute-v0", num_envs=64, threads=threads)
        actions = rng.uniform(-1, 1, (200, 64, 1)).astype(np.float32)
        _vector_steps_per_s(vec, actions[:5], 0.0)  # warm
        rate = _vector_steps_per_s(vec, actions, seconds)
        print(f"vector env, 64 envs, {threads} thread(s), agent-steps/s: {rate:12,.0f}  "
              f"({rate / single:.2f} x single)")
    loaded_thread_figures(seconds)
    print(f"import + first step (warm numba cache): {import_and_first_step_s():.2f} s")


def _batch_rate(sim: Simulator, start: np.ndarray, n: int, steps: int, seconds: float) -> float:
    """Substeps/s per vehicle of one integrate_batch call over n copies of the vehicle."""
    states = np.tile(start, (n, 1))
    params, w = np.tile(sim.params, (n, 1)), np.tile(sim.wind_params, (n, 1))
    tables = np.tile(sim.wind_table, (n, 1))
    thrust, t0 = np.full(n, 250.0), np.zeros(n)
    compression, status = np.zeros((n, 2)), np.zeros(n, dtype=np.int64)

    def batch():
        states[:] = start
        kernel.integrate_batch(kernel.MULTIBODY, states, params, sim.aero, w, tables, thrust, t0,
                               sim.dt_s, steps, compression, status)

    return _rate(batch, n * steps, seconds)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0,
                        help=f"measuring time per figure, in (0, {MAX_SECONDS:g}]")
    parser.add_argument("--skip-env", action="store_true", help="kernel figures only")
    args = parser.parse_args(argv)
    try:
        check_range("--seconds", args.seconds, 0.0, MAX_SECONDS, low_open=True)
    except UsageError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    k = kernel_figures(args.seconds)
    print(f"RK4 substeps/s, single vehicle      : {k['single']:12,.0f}")
    for n in (1, 64, 256):
        per = k[f"batch{n}"]
        print(f"RK4 substeps/s per vehicle, N = {n:3d} : {per:12,.0f}  "
              f"({per / k['single']:.2f} x single)")
    print(f"env step, single env (serial, N = 1)  : {k['env_single']:12,.0f} substeps/s  "
          f"({k['env_single'] / k['env_vector']:.2f} x the vector env's per vehicle)")
    print(f"env step, vector env (1 thread, N = 64): {k['env_vector']:12,.0f} substeps/s "
          f"per vehicle")
    if not args.skip_env:
        env_figures(args.seconds)


if __name__ == "__main__":
    main()
