"""Speed figures: RK4 substeps/s of the compiled kernel, env steps/s against LunarLander.

    python -m chute_env.bench [--seconds S] [--skip-env]

Prints figures; asserts nothing.  Every ratio is against a baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from chute_env.params import Vehicle
from chute_env.physics import kernel
from chute_env.simulator import Simulator, initial_state
from chute_env.wind import Dryden, Gust, WindField


def _rate(run, units_per_call: int, seconds: float) -> float:
    run()  # warm (compilation, caches)
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        run()
        calls += 1
    return calls * units_per_call / (time.perf_counter() - start)


def kernel_figures(seconds: float) -> dict[str, float]:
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
        states = np.tile(start, (n, 1))
        params = np.tile(sim.params, (n, 1))
        w = np.tile(sim.wind_params, (n, 1))
        tables = np.tile(sim.wind_table, (n, 1))
        thrust, t0 = np.full(n, 250.0), np.zeros(n)
        compression, status = np.zeros((n, 2)), np.zeros(n, dtype=np.int64)
        batch_steps = max(10, steps // n)

        def batch():
            states[:] = start
            kernel.integrate_batch(kernel.MULTIBODY, states, params, sim.aero, w, tables,
                                   thrust, t0, sim.dt_s, batch_steps, compression, status)

        figures[f"batch{n}"] = _rate(batch, n * batch_steps, seconds)
    return figures


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per figure")
    parser.add_argument("--skip-env", action="store_true", help="kernel figures only")
    args = parser.parse_args(argv)
    k = kernel_figures(args.seconds)
    print(f"RK4 substeps/s, single vehicle      : {k['single']:12,.0f}")
    for n in (1, 64, 256):
        per = k[f"batch{n}"]
        print(f"RK4 substeps/s per vehicle, N = {n:3d} : {per:12,.0f}  "
              f"({per / k['single']:.2f} x single)")
    if not args.skip_env:
        from chute_env.bench_env import env_figures

        env_figures(args.seconds)


if __name__ == "__main__":
    main()
