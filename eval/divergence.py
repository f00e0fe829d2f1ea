"""``python -m eval.divergence``: the env flown at the bounds of its validated inputs, counting
the numerical failures (a diverged RK4 substep: ``info["numerical_failure"]``).

Each case (env settings and episode conditions) is flown open loop with no thrust and with full
bang-bang thrust (+1, -1, and +1/-1 alternating at every control step), on the ideal and on the
pulsed thrusters, at the env's default physics step and at the largest step it accepts for the
case (:func:`largest_accepted_step_s`).  The cases: every validated condition alone at its
bounds, the corners of the density, drag and mass dispersions with the strongest winds, gusts
and turbulence together, the env settings at their bounds, and each vehicle override at its
bounds (``chute_env.params.vehicle_factors``) and within them, also at the dispersions' corner
nearest to divergence.  A validated case never diverges: the grid measured the limits of
``chute_env.simulator`` (STABILITY_MARGIN, START_MARGIN, START_WIND_RATIO, the swung canopy's
limit, the terminal-speed start) and the ranges they need (``chute_env.wind``'s limits,
``params.DISPERSION_RANGES``, ``params.vehicle_factors``; issue 31, item 7).  Prints each
failure or refusal and the counts (exit status 1 if any); writes nothing.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from dataclasses import dataclass, field, fields

import numpy as np

from chute_env.envs.mars_parachute import MarsParachuteEnv
from chute_env.params import (
    DISPERSION_RANGES,
    VEHICLE_COMPONENTS,
    Dispersion,
    Vehicle,
    vehicle_factors,
    vehicle_from_dict,
)
from chute_env.physics import episode as E
from chute_env.record import RANGES
from chute_env.simulator import (
    START_MARGIN,
    START_WIND_RATIO,
    largest_step_s,
    stable_step_limit_s,
    start_step_limit_s,
    terminal_speed_m_s,
)
from chute_env.wind import DRYDEN_LIMIT_M_S, GUST_LIMIT_M_S, SINE_LIMIT_M_S, VERTICAL_LIMIT_M_S
from eval.commandline import command_main, description

PATTERNS = ("zero", "plus", "minus", "alternate")
THRUSTERS = ("ideal", "pulsed")
STEPS = ("default", "largest")
CONTROL_PERIOD_S = 0.1  # about the control period of the largest-step flights (10 Hz)

# The bounds the grid flies at: the validators' (chute_env.record.RANGES, chute_env.wind)
OFFSET_M, WIND_M_S = RANGES["offset_m"][1], RANGES["wind_m_s"][1]
SHEAR_M_S_PER_KM = RANGES["shear_m_s_per_km"][1]
GUST_M_S, SINE_M_S = GUST_LIMIT_M_S, SINE_LIMIT_M_S
DRYDEN_M_S, VERTICAL_M_S = DRYDEN_LIMIT_M_S, VERTICAL_LIMIT_M_S
DRYDEN_LENGTHS_M = (5.0, 5000.0)
# The Eq. 10 frequencies [rad/s] up to the validator's 500: 5 rad/s stiffens the flight most
SINE_OMEGAS_RAD_S = (0.0, 1.0, 2.0, 5.0, 10.0, 30.0, 100.0, 500.0)
DESCENT_SPEED_M_S = 100.0  # the default start, whose largest start wind the strong winds blow
# The height above the hand-over the shear cases reach the start wind at: just above the default
# start's force point (5021 m), so their start wind stays within the limit
SHEAR_HEIGHT_M = 5100.0
DRYDEN_SEED = 2  # its field is -1.1 m/s at the default start: the start wind stays in the limit


@dataclass(frozen=True)
class Case:
    """One point of the grid: env settings and the episode's conditions (their dict forms)."""

    label: str
    settings: dict = field(default_factory=dict)
    conditions: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Flight:
    """One flight of a case: its step, thrusters and thrust pattern, and how it ended."""

    case: Case
    step: str
    thrusters: str
    pattern: str
    physics_dt_s: float
    failed: bool
    t_s: float


def action(pattern: str, k: int) -> float:
    """The open-loop command of control step k."""
    return {"zero": 0.0, "plus": 1.0, "minus": -1.0}.get(pattern, 1.0 - 2.0 * (k % 2))


def largest_accepted_step_s(case: Case) -> tuple[float, float]:
    """(physics step, control rate [Hz]): the largest step the env accepts for ``case`` (the
    riser modes' limit, lowered for a lighter mass dispersion, and the start's aerodynamic one,
    dispersed where it is the lower, as at reset) and a control rate whose period it divides:
    about 10 Hz, or the case's own rate (its period divided into the fewest whole steps)."""
    s = MarsParachuteEnv(**{**case.settings, "randomization": "nominal"}).settings
    d = Dispersion(**case.conditions.get("dispersion", {}))
    riser = stable_step_limit_s(s.vehicle)
    start = start_step_limit_s(s.vehicle, s.canopy_altitude_m, s.descent_speed_m_s)
    if start < riser:  # aerodynamics-limited: the dispersed start's own modes
        start = min(start, start_step_limit_s(d.apply(s.vehicle), s.canopy_altitude_m,
                                              s.descent_speed_m_s, d.density, d.drag))
    # a heavier mass dispersion leaves the step the nominal mass's (the check at construction)
    step = min(largest_step_s(riser, min(d.mass, 1.0)), largest_step_s(start, margin=START_MARGIN))
    if "control_rate_hz" in case.settings:
        period = s.control_period_s
        return period / math.ceil(period / step - 1e-12), case.settings["control_rate_hz"]
    return step, 1.0 / (step * round(CONTROL_PERIOD_S / step))


def fly(case: Case, step: str = "default", thrusters: str = "ideal",
        pattern: str = "zero") -> Flight:
    """One open-loop descent of ``case`` to its end (hand-over, time limit or divergence)."""
    settings = {**case.settings, "randomization": "nominal", "thrusters": thrusters}
    if step == "largest":
        settings["physics_dt_s"], settings["control_rate_hz"] = largest_accepted_step_s(case)
    env = MarsParachuteEnv(**settings)
    env.reset(seed=0, options={"nominal": True, **case.conditions})
    core, command, k = env.core, np.zeros(1), 0
    while not (core.outcome[0, E.TERMINATED] or core.outcome[0, E.TRUNCATED]):
        command[0] = action(pattern, k)
        core.step(command)
        k += 1
    return Flight(case, step, thrusters, pattern, env.physics_dt_s,
                  bool(core.outcome[0, E.FAILED]), float(core.book[0, E.T_S]))


def fly_all(cases: list[Case], steps: tuple[str, ...] = STEPS,
            thrusters: tuple[str, ...] = THRUSTERS,
            patterns: tuple[str, ...] = PATTERNS) -> list[Flight]:
    return [fly(case, step, model, pattern) for case in cases for step in steps
            for model in thrusters for pattern in patterns]


# --- the grid ------------------------------------------------------------------------------------
def gust(speed_m_s: float, bottom_m: float = 3900.0, top_m: float = 4000.0) -> dict:
    """A gust band with no ramp: a step in the wind, the sharpest the validator allows."""
    return {"gust": {"speed_m_s": speed_m_s, "top_m": top_m, "bottom_m": bottom_m,
                     "ramp_m": 0.0}}


def sine(amplitude_m_s: float, omega_rad_s: float, phase_rad: float = 0.0) -> dict:
    return {"turbulence": {"amplitude_m_s": amplitude_m_s, "omega_rad_s": omega_rad_s,
                           "phase_rad": phase_rad}}


def dryden(intensity_m_s: float, length_m: float) -> dict:
    return {"turbulence": {"intensity_m_s": intensity_m_s, "length_m": length_m,
                           "seed": DRYDEN_SEED}}


def vertical(speed_m_s: float, bottom_m: float = 3000.0, top_m: float = 4000.0) -> dict:
    """An updraft or downdraft band with no ramp."""
    return {"vertical_wind": {"speed_m_s": speed_m_s, "top_m": top_m, "bottom_m": bottom_m,
                              "ramp_m": 0.0}}


def windy(start_wind_m_s: float) -> dict:
    """A start wind as the constant wind and a gust band over the whole descent on it (no shear:
    the same at every canopy altitude), with Eq. 10 at its stiffest frequency."""
    constant = min(start_wind_m_s, WIND_M_S)
    band = gust(start_wind_m_s - constant, 0.0, 20000.0) if start_wind_m_s > constant else {}
    return {"wind_m_s": constant, **band, **sine(SINE_M_S, 5.0)}


def largest_start_wind_m_s(descent_speed_m_s: float) -> float:
    """The largest start wind allowed, or that the constant wind and the gust can blow."""
    return min(START_WIND_RATIO * descent_speed_m_s, WIND_M_S + GUST_M_S)


LIGHTEST = {"density": 0.7, "drag": 0.7, "mass": 0.8}  # the corner nearest to divergence


def single_cases() -> list[Case]:
    """Every validated condition alone at its bounds (the others nominal)."""
    cases = [Case(f"offset {s * OFFSET_M:+g} m", conditions={"offset_m": s * OFFSET_M})
             for s in (1, -1)]
    for s in (1, -1):
        cases += [Case(f"wind {s * WIND_M_S:+g} m/s", conditions={"wind_m_s": s * WIND_M_S}),
                  Case(f"shear {s * SHEAR_M_S_PER_KM:+g} m/s/km",
                       conditions={"shear_m_s_per_km": s * SHEAR_M_S_PER_KM}),
                  Case(f"step gust {s * GUST_M_S:+g} m/s", conditions=gust(s * GUST_M_S)),
                  Case(f"gust {s * GUST_M_S:+g} m/s at every altitude",
                       conditions=gust(s * GUST_M_S, 0.0, 20000.0)),
                  Case(f"vertical wind {s * VERTICAL_M_S:+g} m/s",
                       conditions=vertical(s * VERTICAL_M_S)),
                  Case(f"vertical wind {s * VERTICAL_M_S:+g} m/s at every altitude",
                       conditions=vertical(s * VERTICAL_M_S, 0.0, 20000.0))]
    cases += [Case(f"sine {SINE_M_S:g} m/s at {w:g} rad/s",
                   conditions=sine(SINE_M_S, w, math.pi / 2 if w == 0.0 else 0.0))
              for w in SINE_OMEGAS_RAD_S]
    cases += [Case(f"Dryden {DRYDEN_M_S:g} m/s, {n:g} m", conditions=dryden(DRYDEN_M_S, n))
              for n in DRYDEN_LENGTHS_M]
    cases += [Case(f"dispersion.{k} {v:g}", conditions={"dispersion": {k: v}})
              for k, bounds in DISPERSION_RANGES.items() for v in bounds]
    thrusters = {"min_on_time_s": 0.5, "on_time_quantum_s": 0.1, "open_delay_s": 0.5,
                 "close_delay_s": 0.5, "rise_time_constant_s": 0.5,
                 "tail_time_constant_s": 0.5, "misalignment_plus_rad": 0.2,
                 "misalignment_minus_rad": -0.2, "propellant_kg": 0.0}
    cases += [Case(f"thrusters.{k} {v:g}", conditions={"thrusters": {k: v}})
              for k, v in thrusters.items()]
    cases += [Case("thrusters instantaneous", conditions={"thrusters": dict.fromkeys(
        ("min_on_time_s", "on_time_quantum_s", "open_delay_s", "close_delay_s",
         "rise_time_constant_s", "tail_time_constant_s"), 0.0)}),
              Case("thrusters at 1.5 and 0", conditions={"thrusters": {
                  "scale_plus": 1.5, "scale_minus": 0.0}}),
              Case("thruster failed on from the start", conditions={"thrusters": {
                  "failed_thruster": "plus", "failure_altitude_m": 20000.0,
                  "failure_fraction": 1.0}})]
    return cases


def strong_winds() -> list[Case]:
    """The strongest winds together: the largest start wind (a constant wind and a shear, or a
    gust band over the whole descent) with a step gust and the stiffest turbulence (Eq. 10 at
    5 rad/s or the shortest Dryden field), and with an updraft or a downdraft."""
    start = largest_start_wind_m_s(DESCENT_SPEED_M_S)
    steady = {"wind_m_s": WIND_M_S, "shear_m_s_per_km": (start - WIND_M_S) / SHEAR_HEIGHT_M * 1e3}
    worst = {**steady, **gust(GUST_M_S), **sine(SINE_M_S, 5.0)}
    return [Case("start wind, step gust, sine", conditions=worst),
            Case("start wind, step gust, Dryden", conditions={
                **steady, **gust(-GUST_M_S), **dryden(DRYDEN_M_S, DRYDEN_LENGTHS_M[0])}),
            Case("start shear, step gust, sine", conditions={
                "wind_m_s": start - SHEAR_M_S_PER_KM * SHEAR_HEIGHT_M / 1e3,
                "shear_m_s_per_km": SHEAR_M_S_PER_KM, **gust(GUST_M_S), **sine(SINE_M_S, 2.0)}),
            Case("start gust band, sine", conditions=windy(start)),
            Case("start wind, step gust, sine, downdraft", conditions={
                **worst, **vertical(-VERTICAL_M_S)}),
            Case("start wind, step gust, sine, updraft", conditions={
                **worst, **vertical(VERTICAL_M_S, 0.0, 20000.0)})]


def corner_cases() -> list[Case]:
    """The corners of the density, drag and mass dispersions, each with the strongest winds."""
    corners = itertools.product(*(DISPERSION_RANGES[k] for k in ("density", "drag", "mass")))
    return [Case(f"{c.label} at density {d:g}, drag {k:g}, mass {m:g}", c.settings,
                 {**c.conditions, "dispersion": {"density": d, "drag": k, "mass": m}})
            for d, k, m in corners for c in strong_winds()]


def settings_cases() -> list[Case]:
    """The env settings at their bounds, in calm air and in the largest start wind with
    turbulence (:func:`windy`), also at the corner of the dispersions measured nearest to
    divergence.  A canopy at 1000 m or 20000 m starts at its terminal speed (the slowest start
    allowed), a canopy at 20000 m also descends to the default hand-over."""
    mpf = Vehicle()
    settings = ({"control_rate_hz": 0.1}, {"control_rate_hz": 1000.0, "time_limit_s": 40.0},
                {"canopy_altitude_m": 1000.0, "handover_altitude_m": 0.0,
                 "descent_speed_m_s": terminal_speed_m_s(mpf, 1000.0)},
                {"canopy_altitude_m": 1000.0, "handover_altitude_m": 900.0},
                {"canopy_altitude_m": 20000.0, "handover_altitude_m": 19900.0,
                 "descent_speed_m_s": terminal_speed_m_s(mpf, 20000.0)},
                {"canopy_altitude_m": 20000.0, "time_limit_s": 600.0,
                 "descent_speed_m_s": terminal_speed_m_s(mpf, 20000.0)},
                {"descent_speed_m_s": terminal_speed_m_s(mpf, 6000.0)},
                {"descent_speed_m_s": 1000.0})
    cases = []
    for s in settings:
        strong = windy(largest_start_wind_m_s(s.get("descent_speed_m_s", DESCENT_SPEED_M_S)))
        cases += [Case(f"{s} calm", s), Case(f"{s} windy", s, strong),
                  Case(f"{s} windy at the lightest corner", s, {**strong, "dispersion": LIGHTEST})]
    return cases


# The factors of the MPF's numbers a vehicle case flies: its bounds (params.vehicle_factors)
# and, within them, where the swung canopy's mode becomes the stiffest (canopy inertia, mass
# and suspension: simulator.stable_step_limit_s)
INSIDE_FACTORS = (0.75, 1.25)


def vehicle_case(label: str, override: dict) -> Case:
    """A vehicle override in the largest start wind; a vehicle whose terminal speed is above
    the default start starts at it."""
    speed = max(DESCENT_SPEED_M_S, terminal_speed_m_s(vehicle_from_dict(override), 6000.0))
    settings: dict = {"vehicle": override}
    if speed > DESCENT_SPEED_M_S:
        settings["descent_speed_m_s"] = speed
    return Case(label, settings, windy(largest_start_wind_m_s(speed)))


def vehicle_cases() -> list[Case]:
    """Each number a vehicle override may set at its bounds (params.vehicle_factors) and at
    INSIDE_FACTORS x the MPF's within them, and the canopy's mass and inertia together
    (eval.model_error's canopy variants), with no dispersion and at the corner nearest to
    divergence."""
    cases = []
    for component in VEHICLE_COMPONENTS:
        record = getattr(Vehicle(), component)
        for f in fields(record):
            value = getattr(record, f.name)
            if f.type not in ("float", float) or value == 0.0:
                continue
            low, high = vehicle_factors(component, f.name)
            factors = sorted({low, high, *(x for x in INSIDE_FACTORS if low <= x <= high)})
            cases += [vehicle_case(f"vehicle.{component}.{f.name} x {factor:g}",
                                   {component: {f.name: value * factor}}) for factor in factors]
    canopy = Vehicle().parachute
    cases += [vehicle_case(f"vehicle.parachute mass and inertia x {factor:g}", {"parachute": {
        "mass_kg": canopy.mass_kg * factor, "inertia_kg_m2": canopy.inertia_kg_m2 * factor}})
              for factor in (*vehicle_factors("parachute", "mass_kg"), 0.75)]
    return cases + [Case(f"{c.label} at the lightest corner", c.settings,
                         {**c.conditions, "dispersion": LIGHTEST}) for c in cases]


def grid() -> list[Case]:
    return single_cases() + corner_cases() + settings_cases() + vehicle_cases()


PROG = "python -m eval.divergence"


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=PROG, description=description(__doc__))


def run(args: argparse.Namespace, command: str) -> int:
    """Fly the grid; print each failure and each case the validators refuse (the grid's bounds
    out of date), and the counts; 1 if any."""
    cases, flights, refused = grid(), [], 0
    for case in cases:
        try:
            flown = fly_all([case])
        except ValueError as error:
            refused += 1
            print(f"REFUSED {case.label} ({case.settings}): {error}", flush=True)
            continue
        flights += flown
        for f in flown:
            if f.failed:
                print(f"FAILED {case.label} ({case.settings}): {f.step} step "
                      f"{f.physics_dt_s:.4g} s, {f.thrusters}, {f.pattern}, at {f.t_s:.1f} s",
                      flush=True)
    failed = sum(f.failed for f in flights)
    print(f"{len(cases)} cases, {len(flights)} flights: {failed} numerical failures, "
          f"{refused} cases refused")
    return 1 if failed or refused else 0


def main(argv: list[str] | None = None) -> int:
    """The command (it takes no options: ``--help`` describes it, anything else is refused
    before any flight)."""
    return command_main(PROG, build_parser(), argv, lambda args: (), run,
                        lambda args: "nothing was written")


if __name__ == "__main__":
    sys.exit(main())
