"""python -m eval.ladder: one factor per rung, the last rung the frozen v2 suite."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from eval import ladder
from eval.suites import load_suite

# the record fields each rung may change (beyond those, a rung's episodes are the rung above's)
CHANGES = {"navigation": {"navigation"}, "fix validity": {"navigation"},
           "thrusters": {"thrusters", "dispersion"},
           "winds": {"wind_m_s", "shear_m_s_per_km", "vertical_wind"},
           "generator": {"offset_m", "prior_error_m"}}


def test_each_rung_changes_only_its_factor():
    rungs = ladder.rungs()
    assert [r.name for r in rungs] == ["v1", *CHANGES]
    suites = [ladder.rung_suite(r, 30, 7_000_000) for r in rungs]
    for before, after, rung in zip(suites, suites[1:], rungs[1:]):
        changed = {f.name for a, b in zip(before.episodes, after.episodes)
                   for f in fields(a) if getattr(a, f.name) != getattr(b, f.name)}
        assert changed and changed <= CHANGES[rung.name], rung.name


def test_the_last_rung_is_the_frozen_v2_suite():
    last = ladder.rung_suite(ladder.rungs()[-1], 20, 7_000_000)
    frozen = load_suite("flight-heldout-v2", 20)
    assert last.episodes == frozen.episodes and last.env == frozen.env


def test_a_small_ladder_writes_its_table(tmp_path):
    out = tmp_path / "ladder"
    result = ladder.main(["--episodes", "2", "--policies", "pid", "--no-progress",
                          "--out", str(out)])
    assert [r["rung"] for r in result["rungs"]] == ["v1", *CHANGES]
    assert json.loads((out / "ladder.json").read_text())["rungs"][0]["policies"].keys() == {
        "pid", "zero"}
    table = (out / "ladder.md").read_text()
    assert "| generator |" in table and "Mission success" in table
    assert len((out / "ladder.csv").read_text().splitlines()) == 1 + 6 * 2


@pytest.mark.parametrize("argv, message", [
    (["--episodes", "0"], "--episodes"), (["--base-seed", "-1"], "--base-seed"),
    (["--policies", ","], "--policies is empty"), (["--policies", "nope"], "--policies"),
    (["--workers", "0"], "--workers")])
def test_bad_options_are_refused_before_any_flying(refused, argv, message, tmp_path):
    assert message in refused(ladder.main, [*argv, "--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()
