"""``python -m eval.oracle_cost``: the stored descents priced at measured rates, and its refusals.
The solves themselves are the oracle's (tests/test_oracle.py); here a stand-in reports them."""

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

    from eval.oracle import full_sample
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
    (["--episodes", "2", "--full", "3"], "--full must be in [0, 2], got 3"),
    (["--full", "-1"], "--full must be in [0, 2], got -1"),
    (["--workers", "0"], "--workers must be in [1, "),
    (["--workers", "1000"], "--workers must be in [1, "),
])
def test_bad_arguments_are_refused_before_any_solve(monkeypatch, capsys, argv, text):
    monkeypatch.setattr(oracle_cost, "_task", lambda job: pytest.fail("a solve started"))
    with pytest.raises(SystemExit) as exit_:
        oracle_cost.main(argv)
    assert exit_.value.code == 2
    assert text in capsys.readouterr().err
