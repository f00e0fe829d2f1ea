"""The one error of refused input, and the checks of a number.

:class:`UsageError` is what a command refuses (an argument, a config value, an output folder):
the command lines print it in one line and exit with status 2 (``eval.commandline.run_main``);
:func:`check_range` is its check of a parsed number.  :func:`check_number` is the one check of
every number chute_env is given (a setting, a parameter, an episode condition): it raises
ValueError.
"""

from __future__ import annotations

import math
import numbers


class UsageError(Exception):
    """Refused input (an argument, a config value, an output folder): exit status 2."""


def check_range(name: str, value: float, low: float = -math.inf, high: float = math.inf,
                low_open: bool = False) -> None:
    """Refuse ``value`` outside ``[low, high]`` (``(low, high]`` with ``low_open``), and any
    value that is not finite."""
    above = value > low if low_open else value >= low
    if math.isfinite(value) and above and value <= high:
        return
    sign = ">" if low_open else ">="
    lo, hi = _bound(low), _bound(high)
    if high == math.inf:
        allowed = f"finite and {sign} {lo}" if isinstance(value, float) else f"{sign} {lo}"
    elif low == -math.inf:
        allowed = f"<= {hi}"
    else:
        allowed = f"in {'(' if low_open else '['}{lo}, {hi}]"
    raise UsageError(f"{name} must be {allowed}, got {value!r}")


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
    if low == -math.inf and high == math.inf:
        allowed = "a finite number" if what == "a number" else what
    elif low == -math.inf or high == math.inf:
        side = (f"{'<' if high_open else '<='} {_bound(high)}" if low == -math.inf
                else f"{'>' if low_open else '>='} {_bound(low)}")
        allowed = f"{'a finite number' if what == 'a number' else what} {side}"
    else:
        allowed = (f"{what} in {'(' if low_open else '['}{_bound(low)}, {_bound(high)}"
                   f"{')' if high_open else ']'}")
    raise ValueError(f"{name} must be {allowed}, got {value!r}"[:300])
