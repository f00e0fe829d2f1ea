"""Every episode of the frozen suites flies as it did at chute-env 0.2.0.

``tests/data/episodes_SUITE_v0.2.0.csv.gz`` is ``episodes.csv`` of ``python -m eval --policies
pd,pid,zem,ppo,sac,ppo_flight --suite SUITE --workers 2`` (``zero`` added, as always) written by
chute-env 0.2.0 before the structure of its packages changed: ``nominal`` whole, the first 300
episodes of ``train-heldout`` and of ``flight-heldout``.  The test flies the first episodes of
each (:data:`SUITES`; ``test_bit_identity`` flies the whole of ``nominal`` for pd, pid and
zero).  Every value must come out the same, to
the last digit, under the CSV's column names, but ``descent_time_s``: it is now the env's own
figure (``info["descent_time_s"]``, the control periods summed step by step) where 0.2.0
multiplied the steps by the period, which rounds differently in the last digits.  ``ppo_flight``'s
rows of ``nominal`` and ``train-heldout`` are those it flies since a policy no longer sets the
task (it flies the suite's ideal thrusters and true state there, not its training hardware).
"""

from __future__ import annotations

import csv
import gzip
import math
from pathlib import Path

import pytest

from eval.cli import main

DATA = Path(__file__).parent / "data"
SUITES = {"nominal": 250, "train-heldout": 200, "flight-heldout": 200}  # episodes flown
SUMMED = "descent_time_s"


@pytest.mark.slow
@pytest.mark.parametrize("suite", sorted(SUITES))
def test_frozen_suite_episodes_are_those_of_version_0_2_0(tmp_path, suite):
    out = tmp_path / "eval"
    count = SUITES[suite]
    main(["--policies", "pd,pid,zem,ppo,sac,ppo_flight", "--suite", suite, "--episodes",
          str(count), "--workers", "1", "--no-report", "--no-progress", "--out", str(out)])
    with gzip.open(DATA / f"episodes_{suite}_v0.2.0.csv.gz", "rt", newline="") as handle:
        reference = [row for row in csv.DictReader(handle) if int(row["episode"]) < count]
    with open(out / "episodes.csv", newline="") as handle:
        now = list(csv.DictReader(handle))
    assert len(now) == len(reference) == 7 * count
    assert list(now[0]) == list(reference[0])
    for old, new in zip(reference, now):
        assert math.isclose(float(new.pop(SUMMED)), float(old.pop(SUMMED)), rel_tol=1e-12)
        assert new == old, (old["policy"], old["episode"],
                            {k: (v, new[k]) for k, v in old.items() if new[k] != v})
