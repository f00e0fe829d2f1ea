"""The options the commands share, declared once: one name, one type and one help text each.

Every command of ``eval`` (and ``python -m train.seeds``) declares ``--policies``, ``--suite``,
``--episodes``, ``--seed``, ``--workers``, ``--backend`` / ``--ray-address``,
``--powered-descent``, ``--out`` and ``--no-progress`` through these functions; a command
passes its own default and, where the option means a little more there, a ``note``.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

from eval.commandline import POWERED_DESCENT_HELP, UsageError, check_range
from eval.policies import PolicySpec, resolve_policies
from eval.suites import MAX_AD_HOC_EPISODES, SUITE_NAMES
from eval.workers import BACKENDS

VALIDATION_SEEDS = "10,000,000-19,999,999"  # the episodes agents and baselines are tuned on
# a number as a command line writes it: decimal digits, a point, an exponent; no "1_0" (Python's
# int() and float() read it as 10), no "0x10", no "inf" or "nan"
DECIMAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
WHOLE = re.compile(r"[+-]?\d+")


def whole_number(text: str) -> int:
    """argparse ``type`` of a whole-number option: decimal digits only."""
    if not WHOLE.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"must be a whole number in decimal digits, got "
                                         f"{text[:80]!r}")
    return int(text)


def decimal_option(text: str) -> float:
    """argparse ``type`` of a number option: decimal notation only (:data:`DECIMAL`)."""
    try:
        return decimal_number(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in decimal notation, got "
                                         f"{text[:80]!r}") from None


def decimal_number(text: str) -> float:
    """A number in decimal notation (see :data:`DECIMAL`); ValueError otherwise."""
    if not DECIMAL.fullmatch(text.strip()):
        raise ValueError(text)
    return float(text)


def _help(text: str, note: str, default: str | None) -> str:
    parts = [text + (f" ({note})" if note else "")]
    if default is not None:
        parts.append(f"Default: {default}")
    return (". ".join(parts)).replace("%", "%%")  # argparse %-formats help


def add_policies(parser: argparse.ArgumentParser, default: str, note: str = "",
                 adds_zero: bool = True) -> None:
    parser.add_argument("--policies", default=default, help=_help(
        "comma-separated policies, as python -m eval takes them (python -m eval --help lists "
        "them; headline: zero, the classical laws flown without privileged information and the "
        "shipped agents" + ("; zero is always added)" if adds_zero else ")"), note, default))


def add_suite(parser: argparse.ArgumentParser, default: str | None, note: str = "",
              ad_hoc: bool = True) -> None:
    """``--suite`` (required where ``default`` is None; ``ad_hoc``: preset:NAME and draw:NAME
    suites are taken too)."""
    drawn = ("; preset:NAME (--episodes drawn from a randomization preset with base seed "
             "--seed) or draw:NAME (--episodes of a drawn named suite's definition from base "
             "seed --seed, e.g. draw:ood --seed 10000000 for validation episodes like ood's; "
             "refused where it would redraw a frozen suite's episodes)") if ad_hoc else ""
    parser.add_argument("--suite", default=default, required=default is None, help=_help(
        f"a named frozen suite ({', '.join(SUITE_NAMES)}) or a JSON file of per-episode "
        "conditions (a list of condition dicts with the keys of env.reset(options=...); "
        f"missing keys are nominal){drawn}", note, default))


def add_episodes(parser: argparse.ArgumentParser, default: int | None, note: str = "",
                 default_text: str | None = None, ad_hoc: bool = True) -> None:
    parser.add_argument("--episodes", type=whole_number, default=default, help=_help(
        "fly the first N episodes of the suite (at most its size" + (
            f"; a preset:NAME or draw:NAME suite: at most {MAX_AD_HOC_EPISODES:,})" if ad_hoc
            else ")"), note,
        default_text or ("all of them" if default is None else str(default))))


def add_seed(parser: argparse.ArgumentParser, note: str = "") -> None:
    parser.add_argument("--seed", type=whole_number, default=0, help=_help(
        "the base seed of a preset:NAME or draw:NAME suite (episode i drawn as "
        "env.reset(seed=SEED + i) would; seeds below 2,000,000 may coincide with training "
        "(0, 1, ...) or training-evaluation (1,000,000 + i) streams; validation episodes: "
        f"{VALIDATION_SEEDS})", note, "0"))


def add_workers(parser: argparse.ArgumentParser, per_cpu: int, default: int | None = None,
                note: str = "") -> None:
    """``--workers`` (default: the number of CPUs)."""
    parser.add_argument("--workers", type=whole_number, default=default or os.cpu_count() or 1,
                        help=_help("worker processes (or Ray CPUs); results are identical for "
                                   f"any number; local: at most {per_cpu} per CPU", note,
                                   "the number of CPUs" if default is None else str(default)))


def add_backend(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--ray-address``."""
    parser.add_argument("--backend", choices=BACKENDS, default="local", help=_help(
        "local: a process pool on this machine; ray: Ray tasks (pip install "
        "'chute-env[ray]'), on a local Ray started here or on --ray-address (its nodes need "
        "chute-env installed)", "", "local"))
    parser.add_argument("--ray-address", default=None, help=_help(
        "address of a running Ray cluster, HOST:PORT, ray://HOST:PORT or auto (with --backend "
        "ray; an address that cannot be reached is an error)", "",
        "start a local one with --workers CPUs"))


def add_powered_descent(parser: argparse.ArgumentParser, note: str = "") -> None:
    parser.add_argument("--powered-descent", default=None,
                        help=_help(POWERED_DESCENT_HELP, note, None))


def add_out(parser: argparse.ArgumentParser, default: Path | None, what: str = "",
            default_text: str | None = None) -> None:
    """``--out``: ``what`` says what the command writes there."""
    parser.add_argument("--out", type=Path, default=default, required=False, help=_help(
        f"output folder{': ' + what if what else ''}: created, or replaced when it holds an "
        "earlier output of this command and nothing else; any other folder or a file is "
        "refused", "", default_text or (None if default is None else str(default))))


def add_policy_timeout(parser: argparse.ArgumentParser) -> None:
    """``--policy-timeout-s``: the longest ``predict`` call of a user's policy."""
    from eval.policies import PREDICT_LIMIT_S

    parser.add_argument("--policy-timeout-s", type=decimal_option, default=PREDICT_LIMIT_S,
                        help=_help("the longest building (import, factory) or one predict() "
                                   "call of a user's policy (module:attribute) may take, in "
                                   "(0, 3600] s; one that runs longer stops the run naming it "
                                   "(timed by SIGALRM: a policy that handles that signal itself "
                                   "is not held to it; one that ends the interpreter itself "
                                   "with os._exit ends the command with its own exit status "
                                   "where it runs in the command's process, its first check "
                                   "or --workers 1, and stops the run naming it in a worker "
                                   "process)", "", f"{PREDICT_LIMIT_S:g}"))


def check_policy_timeout(args: argparse.Namespace) -> float:
    """The checked ``--policy-timeout-s``."""
    check_range("--policy-timeout-s", args.policy_timeout_s, 0.0, 3600.0, low_open=True)
    return float(args.policy_timeout_s)


def parse_policies(args: argparse.Namespace) -> list[PolicySpec]:
    """The checked ``--policies`` as specs (with the checked ``--policy-timeout-s`` where the
    command declares it); :class:`UsageError` naming the option otherwise."""
    tokens = [t.strip() for t in args.policies.split(",") if t.strip()]
    if not tokens:
        raise UsageError("--policies is empty: give policy names, e.g. pid,flight_law")
    limit = check_policy_timeout(args) if hasattr(args, "policy_timeout_s") else None
    try:
        return resolve_policies(tokens, limit)
    except ValueError as error:
        raise UsageError(f"--policies: {error}") from None


def add_progress(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
