"""eval.reachable: reachability by continuity with the truth, from the start and the first fix."""

from __future__ import annotations

import json

import pytest

from eval import reachable
from eval.suites import load_suite


def _suite(tmp_path, offsets, env=None):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "mine", "env": env or {},
                                "episodes": [{"offset_m": y} for y in offsets]}))
    return load_suite(str(path))


def test_reachable_by_hand(tmp_path):
    # on the target: reachable from anywhere; 4 km off: beyond any full-thrust descent
    suite = _suite(tmp_path, [0.0, 300.0, -4000.0], {"navigation": "flight"})
    out = reachable.reachable(suite)
    assert out["start"]["episodes"] == [0, 1] and out["start"]["reachable"] == 2
    assert 0 in out["first fix"]["episodes"] and 2 not in out["first fix"]["episodes"]
    # thrusting only from the fix cannot reach more than from the start
    assert set(out["first fix"]["episodes"]) <= set(out["start"]["episodes"])
    low, high = out["start"]["ci95"]
    assert low < 2 / 3 < high
    # a full-thrust descent from the start covers the paper's 900 m (Sec. V-B)
    offsets = reachable.hand_over_offsets(_suite(tmp_path, [900.0]), "start", -1.0)
    assert offsets[0] < 0.0


def test_command_prints_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = reachable.main(["--suite", "paper", "--episodes", "2"])
    printed = capsys.readouterr().out
    assert "from the start" in printed and "from the first fix" in printed
    assert out["episodes"] == 2 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, option", [
    (["--episodes", "0"], "--episodes"), (["--radius", "0"], "--radius"),
    (["--radius", "nan"], "--radius"), (["--seed", "-1"], "--seed"),
    (["--suite", "nope"], "--suite"), (["--suite", "paper", "--episodes", "12"], "--episodes")])
def test_bad_input_is_refused_in_one_line(argv, option, refused):
    assert option in refused(reachable.main, argv)


def test_flight_v2_thrusts_from_its_first_fix_not_from_the_fix_altitude(tmp_path):
    """flight-v2's first fix comes first_fix_delay_s after the payload passes 4.2 km: the later
    it comes, the less a full-thrust descent from it moves the hand-over."""
    def offset(delay_s: float) -> float:
        path = tmp_path / f"v2-{delay_s}.json"
        path.write_text(json.dumps({"name": "mine", "env": {"navigation": "flight-v2"},
                                    "episodes": [{"navigation": {"first_fix_delay_s": delay_s}}]}))
        return float(reachable.hand_over_offsets(load_suite(str(path)), "first fix", 1.0)[0])

    early, late = offset(0.0), offset(6.0)
    assert 0.0 < late < early
    # six seconds of full thrust at ~0.8 m/s^2 of lateral acceleration: tens of metres at least
    assert early - late > 20.0
