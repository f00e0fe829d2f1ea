"""MarsParachute-v0's results stay those of version 0.1.1 on a frozen suite.

``tests/data/nominal_pd_pid_zero_v0.1.1.csv.gz`` is ``episodes.csv`` of ``python -m eval
--policies pd,pid,zero --suite nominal`` written by chute-env 0.1.1 (before the typed condition
record and the compiled bookkeeping).  Every figure must come out bit for bit the same, except
the RMS attitude columns and the descent time: the RMS now use the same wrapped attitude from
vertical as the peaks (``attitude_from_vertical``), which rounds differently in the last digit
(no episode of the suite turns a body past 180 deg, where the two would differ by more); the
descent time is the env's own (the control periods summed), where 0.1.1 multiplied the steps by
the period.
"""

from __future__ import annotations

import csv
import gzip
import math
from pathlib import Path

import pytest

from eval.cli import main

REFERENCE = Path(__file__).parent / "data" / "nominal_pd_pid_zero_v0.1.1.csv.gz"
RMS_COLUMNS = {f"rms_attitude_{b}_deg" for b in ("parachute", "backshell", "payload")}
# the env's own descent time (the control periods summed), where 0.1.1 multiplied the steps by
# the period: the same to the last few digits
ROUNDED_COLUMNS = {*RMS_COLUMNS, "descent_time_s"}


@pytest.mark.slow
def test_nominal_suite_episodes_are_those_of_version_0_1_1(tmp_path):
    out = tmp_path / "eval"
    main(["--policies", "pd,pid,zero", "--suite", "nominal", "--workers", "1", "--no-report",
          "--no-progress", "--out", str(out)])
    with gzip.open(REFERENCE, "rt", newline="") as handle:
        reference = list(csv.DictReader(handle))
    with open(out / "episodes.csv", newline="") as handle:
        now = list(csv.DictReader(handle))
    assert len(now) == len(reference) == 1500
    for old, new in zip(reference, now):
        for key, value in old.items():
            if key in ROUNDED_COLUMNS:
                assert math.isclose(float(new[key]), float(value), rel_tol=1e-13), key
            else:
                assert new[key] == value, (old["policy"], old["episode"], key)
