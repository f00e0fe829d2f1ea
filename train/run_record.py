"""A run folder's ``run.json`` as ``python -m train`` writes it, read back with its fields checked
(the one validator of the record a resumed session and ``train.run`` read)."""

from __future__ import annotations

import re
from pathlib import Path

from agents.run_config import MAX_TIMESTEPS
from chute_env.validation import UsageError, check_number
from eval.commandline import parse_json

PROG = "python -m train"
SEED_RANGE = (0, 2**32 - 1)  # numpy's seeds
SHA256 = re.compile(r"[0-9a-f]{64}")


def run_record(out: Path) -> dict:
    """The run.json of the run in ``out``, with the fields a resumed session reads checked as
    :mod:`train.run` writes them; :class:`UsageError` otherwise."""
    path = Path(out) / "run.json"
    try:
        record = parse_json(path.read_text())
        if not isinstance(record, dict):
            raise ValueError("not a JSON object")
        check_number("seed", record.get("seed"), *SEED_RANGE, integer=True)
        for key in ("wall_s", "env_s"):
            check_number(key, record.get(key, 0.0), 0.0)
        steps = record.get("resumed_from", [])
        if not isinstance(steps, list):
            raise ValueError(f"resumed_from must be a list of checkpoint steps, got {steps!r}")
        for step in steps:
            check_number("resumed_from", step, 0, MAX_TIMESTEPS, integer=True)
        digest = record.get("config_sha256")
        if digest is not None and not (isinstance(digest, str) and SHA256.fullmatch(digest)):
            raise ValueError(f"config_sha256 must be 64 hexadecimal digits, got {digest!r}"[:300])
    except (OSError, ValueError, RecursionError) as error:  # UnicodeDecodeError is a ValueError
        raise UsageError(f"--resume: {path} is not a run record as {PROG} writes it "
                         f"({error})") from None
    return record


def run_finished(out: Path) -> bool:
    """Whether the run in ``out`` has trained its whole budget: its final model saved and its
    run.json (:func:`run_record`) at ``timesteps_done >= timesteps_planned``."""
    record = run_record(out)
    done, planned = record.get("timesteps_done"), record.get("timesteps_planned")
    if isinstance(done, bool) or isinstance(planned, bool) or not (
            isinstance(done, int) and isinstance(planned, int)):
        return False
    return done >= planned and (Path(out) / "final_model.zip").is_file()
