"""The one error of refused input, and the one check of a number.

:class:`UsageError` is what a command refuses (an argument, a config value, an output folder):
the command lines print it in one line and exit with status 2 (``eval.commandline.run_main``).
"""

from __future__ import annotations

import math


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
