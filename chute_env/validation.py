"""The one error of refused input, and the checks of a number.

:class:`UsageError` is what a command refuses (an argument, a config value, an output folder):
the command lines print it in one line and exit with status 2 (``eval.commandline.run_main``);
:func:`check_range` is its check of a parsed number.  :func:`check_number` is the one check of
every number chute_env is given (a setting, a parameter, an episode condition): it raises
ValueError.  :func:`memory_budget_bytes` is what a run's envs may take of this machine's memory.
"""

from __future__ import annotations

import math
import numbers
import os

# each env of the vector env holds about 67 kB (measured: MarsParachuteVectorEnv(num_envs=2000))
ENV_BYTES = 70_000
MEMORY_SHARE = 0.5  # of this machine's physical memory


def memory_budget_bytes() -> float:
    """:data:`MEMORY_SHARE` of this machine's physical memory: the most a run's envs (and a
    training's rollouts) may take, to refuse what cannot fit before it starts."""
    return MEMORY_SHARE * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


class UsageError(Exception):
    """Refused input (an argument, a config value, an output folder): exit status 2."""


def check_range(name: str, value: float, low: float = -math.inf, high: float = math.inf,
                low_open: bool = False) -> None:
    """A command-line value (already of its type) in ``[low, high]`` (``(low, high]`` with
    ``low_open``) and finite, by :func:`check_number`; else :class:`UsageError` in the command
    lines' words (``--episodes must be >= 1, got 0``)."""
    try:
        check_number(name, value, low, high, low_open=low_open)
    except ValueError:
        bounds = _allowed(None, low, high, low_open)
        if high == math.inf and low != -math.inf and isinstance(value, float):
            bounds = f"finite and {bounds}"
        raise UsageError(f"{name} must be {bounds}, got {value!r}") from None


def _bound(limit: float) -> str:
    """A range's limit as written: a whole number in full (4294967295, not 4.29497e+09)."""
    return str(int(limit)) if math.isfinite(limit) and float(limit).is_integer() \
        and abs(limit) < 1e16 else f"{limit:g}"


def check_number(name: str, value: object, low: float = -math.inf, high: float = math.inf, *,
                 whole: bool = False, integer: bool = False, low_open: bool = False,
                 high_open: bool = False) -> float | int:
    """``value`` as a float (an int where ``whole`` or ``integer``) when it is a real number
    (numpy's too; not a bool or a string), finite, in ``[low, high]`` (``low_open`` and
    ``high_open`` leave that end out), of integer value where ``whole`` and of an integer type
    where ``integer``.  Otherwise ValueError: ``"{name} must be ... in [low, high], got
    {value!r}"`` (cut to 300 characters)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and (
            not integer or isinstance(value, numbers.Integral)):
        try:
            number = float(value)
        except OverflowError:  # an integer too large for a float
            number = math.nan
        if math.isfinite(number) and (number > low if low_open else number >= low) and (
                number < high if high_open else number <= high) and (
                not whole or number.is_integer()):
            if not (whole or integer):
                return number
            return int(value) if isinstance(value, numbers.Integral) else int(number)
    what = "an integer" if integer else "a whole number" if whole else "a number"
    raise ValueError(f"{name} must be {_allowed(what, low, high, low_open, high_open)}, got "
                     f"{value!r}"[:300])


def _allowed(what: str | None, low: float, high: float, low_open: bool = False,
             high_open: bool = False) -> str:
    """What a range allows, in words: ``what`` ("a number", "a whole number", ...) and its
    bounds; ``what`` None: the bounds alone (the command lines' form, e.g. ">= 1")."""
    low_sign, high_sign = (">" if low_open else ">="), ("<" if high_open else "<=")
    if low == -math.inf and high == math.inf:
        return "finite" if what is None else "a finite number" if what == "a number" else what
    noun = "" if what is None else ("a finite number " if what == "a number" else what + " ")
    if high == math.inf:
        return f"{noun}{low_sign} {_bound(low)}"
    if low == -math.inf:
        return f"{noun}{high_sign} {_bound(high)}"
    return (f"{'' if what is None else what + ' '}in {'(' if low_open else '['}{_bound(low)}, "
            f"{_bound(high)}{')' if high_open else ']'}")


def check_seed(name: str, value) -> int | None:
    """A reset's seed: None or an int >= 0 (gymnasium's seeding takes a python int, so a numpy
    integer becomes one; a bool, a float or a negative number is refused, naming ``name``)."""
    if value is None:
        return None
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{name} must be None or an int >= 0, got {value!r}"[:300])
    return int(value)
