"""``python -m eval.oracle_cost``: the stored descents priced at measured rates, and its refusals.
The solves themselves are the oracle's (tests/test_oracle.py); here a stand-in reports them."""

import json
import os

import pytest

from eval import oracle_cost
from eval.oracle_cost import SuiteCost, stored_costs


def _record(flights: int, wall_s: float, full: tuple[int, float] | None = None) -> dict:
    def part(f, w):
        return {"oracle_miss_m": 0.1, "status_miss": "optimal", "flights": f, "wall_s": w}

    record = {"production": part(flights, wall_s)}
    if full is not None:
        record["full_dimensional"] = part(*full)
    return record


def test_stored_costs_sum_both_parts_and_skip_broken_records():
    data = {"episodes": {"0": _record(100, 1.0, (500, 3.0)), "1": _record(200, 2.0),
                         "2": {"production": {"flights": 7}}}}  # not a whole solve: skipped
    flights, wall_s = stored_costs(data)
    assert flights == {"production": 300, "full_dimensional": 500}
    assert wall_s == pytest.approx(6.0)


def test_projection_prices_each_part_at_its_rate():
    cost = SuiteCost("s", {"production": 1000, "full_dimensional": 4000}, 0.0,
                     {"production": 0.006, "full_dimensional": 0.005})
    assert cost.projected_s(2) == pytest.approx((1000 * 0.006 + 4000 * 0.005) / 2)
    unmeasured = SuiteCost("s", {"production": 1000, "full_dimensional": 4000}, 0.0,
                           {"production": 0.006})  # --full 0: the blocks' rate for both
    assert unmeasured.projected_s(1) == pytest.approx(5000 * 0.006)


def test_end_to_end_on_the_shipped_files(monkeypatch, capsys):
    """Every shipped suite is measured; a stand-in solve makes nominal's descents cost 5 ms and
    every other suite's 10 ms, so the rates, the ratio and the projection are known."""
    def solve(job):
        index, conditions, full, env = job
        rate = 0.005 if conditions == nominal_first else 0.010
        record = {"production": {"flights": 100, "wall_s": 100 * rate}}
        if full:
            record["full_dimensional"] = {"flights": 400, "wall_s": 400 * rate * 0.8}
        return index, record

    from eval.oracle.results import full_sample
    from eval.suites import load_suite

    suite = load_suite("nominal")
    nominal_first = suite.episodes[full_sample(len(suite.episodes))[0]].to_dict()
    monkeypatch.setattr(oracle_cost, "_task", solve)
    costs = {c.name: c for c in oracle_cost.main(["--episodes", "1", "--full", "1",
                                                  "--workers", "1"])}
    assert {"nominal", "train-heldout", "stress", "ood", "paper", "flight-heldout"} <= set(costs)
    assert costs["nominal"].measured_s_per_flight == pytest.approx(
        {"production": 0.005, "full_dimensional": 0.004})
    assert costs["ood"].measured_s_per_flight["production"] == pytest.approx(0.010)
    out = capsys.readouterr().out
    assert "2.00x" in out  # ood against nominal
    stored = costs["ood"].stored_flights
    assert costs["ood"].projected_s(1) == pytest.approx(
        stored["production"] * 0.010 + stored["full_dimensional"] * 0.008)
    total = sum(c.projected_s(1) for c in costs.values()) / 3600
    assert f"{total:.2f} h projected" in out


@pytest.mark.parametrize("argv, text", [
    (["--episodes", "0"], "--episodes must be in [1, 20], got 0"),
    (["--episodes", "21"], "--episodes must be in [1, 20], got 21"),
    (["--episodes", "2", "--full", "3"], "--full (at most --episodes) must be in [0, 2], got 3"),
    (["--full", "-1"], "--full (at most --episodes) must be in [0, 2], got -1"),
    (["--workers", "0"], "--workers must be in [1, "),
    (["--workers", "1000"], "--workers must be in [1, "),
])
def test_bad_arguments_are_refused_before_any_solve(monkeypatch, refused, argv, text):
    monkeypatch.setattr(oracle_cost, "_task", lambda job: pytest.fail("a solve started"))
    assert text in refused(oracle_cost.main, argv)


# --- the results files: each kind of bad one is left out by name, before any solve -----------
def _shipped(name: str) -> dict:
    from eval.oracle.results import RESULTS_DIR
    return json.loads((RESULTS_DIR / f"{name}.json").read_text())


@pytest.fixture
def results(tmp_path, monkeypatch):
    """A copy of the shipped nominal and ood results in a folder of the test's own."""
    for name in ("nominal", "ood"):
        (tmp_path / f"{name}.json").write_text(json.dumps(_shipped(name)))
    monkeypatch.setattr(oracle_cost, "RESULTS_DIR", tmp_path)
    monkeypatch.setattr(oracle_cost, "_task", lambda job: pytest.fail("a solve started"))
    return tmp_path


def _edited(field: str, value) -> str:
    data = _shipped("ood")
    data["episodes"]["0"]["production"][field] = value
    return json.dumps(data)


def _key_changed() -> str:
    data = _shipped("ood")
    data["key"]["chute_env_version"] = "0.0.0"
    return json.dumps(data)


@pytest.mark.parametrize("write, reason", [
    (lambda p: p.write_text('{"command": "python -m eval.oracle'), "Unterminated string"),
    (lambda p: p.write_text(""), "Expecting value"),
    (lambda p: p.write_bytes(b"\xff\xfe{}"), "can't decode"),
    (lambda p: p.write_text("[1, 2, 3]"), "its command, key or episodes are not those it writes"),
    (lambda p: p.write_text('{"command": "python -m eval.oracle", "key": {}, "episodes": []}'),
     "its command, key or episodes are not those it writes"),
    (lambda p: os.mkfifo(p), "not a regular file"),  # reading it would hang
    (lambda p: p.mkdir(), "not a regular file"),
    (lambda p: p.symlink_to("/dev/zero"), "not a regular file"),  # reading it would never end
    (lambda p: p.symlink_to(p.parent / "missing.json"), "not a regular file"),
    (lambda p: p.write_text(_key_changed()), "computed for another suite version"),
    (lambda p: p.write_text(_edited("flights", -1)), "episode 0: production.flights is -1"),
    (lambda p: p.write_text(_edited("flights", 1.5)), "production.flights is 1.5"),
    (lambda p: p.write_text(_edited("flights", True)), "production.flights is True"),
    (lambda p: p.write_text(_edited("flights", "12")), "production.flights is '12'"),
    (lambda p: p.write_text(_edited("flights", 10**400)), "expected a whole number in [0, "),
    (lambda p: p.write_text(_edited("wall_s", float("nan"))), "production.wall_s is nan"),
    (lambda p: p.write_text(_edited("wall_s", float("inf"))), "production.wall_s is inf"),
    (lambda p: p.write_text(_edited("wall_s", -1.0)), "production.wall_s is -1.0"),
    (lambda p: p.write_text(_edited("wall_s", None)), "production.wall_s is None"),
])
def test_a_bad_results_file_is_left_out_by_name(results, capsys, write, reason):
    path = results / "ood.json"
    path.unlink()
    write(path)
    shipped, left_out = oracle_cost.validate(oracle_cost.build_parser().parse_args([]))
    assert [suite.name for suite, _ in shipped] == ["nominal"] and left_out == ["ood"]
    err = capsys.readouterr().err
    assert f"{path}: " in err and reason in err and err.rstrip().endswith("not counted")


def test_the_total_names_the_suites_left_out(capsys):
    cost = SuiteCost("nominal", {"production": 10**6, "full_dimensional": 0}, 7200.0,
                     {"production": 0.0036})
    oracle_cost.report([cost], ["ood", "stress"], 1)
    assert ("all shipped results but ood, stress's on 1 worker(s): 1.00 h projected at the "
            "rates measured now (2.00 h recorded" in capsys.readouterr().out)


def test_other_files_in_the_folder_are_not_read(results):
    (results / "foo.json").write_text("not json")
    (results / ".nominal.json").write_text("not json")
    os.mkfifo(results / "Nominal.json")
    shipped, left_out = oracle_cost.validate(oracle_cost.build_parser().parse_args([]))
    assert [suite.name for suite, _ in shipped] == ["nominal", "ood"] and left_out == []


@pytest.mark.parametrize("remove", ["file", "folder"])
def test_without_the_baseline_nothing_runs(results, refused, remove):
    if remove == "file":
        (results / "nominal.json").write_text(_key_changed())
    else:
        oracle_cost.RESULTS_DIR = results / "missing"  # restored by monkeypatch
    assert "no usable results file" in refused(oracle_cost.main, [])
