"""eval.oracle: the clairvoyant optimum, checked as a bound (replay, policies, determinism), its
results files (key, resume, refusals) and the shipped results."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import chute_env
from chute_env.conditions import Conditions
from eval import metrics, policies, runner
from eval.oracle import cli as oracle_cli
from eval.oracle import results as oracle_results
from eval.oracle import solver
from eval.suites import FLIGHT_ENV, load_suite

# The paper's gust case (Sec. II-D): 20 m/s between 3900 and 4000 m, no offset; the cheapest
# paper episode to solve (~6 s for both stages)
GUST_EPISODE = 10
REPLAY_MISS_M, REPLAY_IMPULSE = 0.5, 0.005  # the replay tolerances


@pytest.fixture(scope="module")
def paper():
    return load_suite("paper")


# The actuator models the oracle flies: the ideal thruster (MarsParachute-v0's default) and the
# flight setting's pulsed pair (its suite's env settings, as flight-heldout is flown)
ACTUATORS = {"ideal": {}, "pulsed": FLIGHT_ENV}


@pytest.fixture(scope="module", params=sorted(ACTUATORS))
def solved(request, paper) -> tuple[Conditions, dict, dict]:
    """The gust episode solved with each actuator model: (conditions, env settings, result)."""
    conditions, env = paper.episodes[GUST_EPISODE], ACTUATORS[request.param]
    return conditions, env, solver.solve(conditions, settings=solver.flown_settings(env))


def test_batch_rows_fly_like_single_rows(paper):
    """A row of a batch (also one copied from row 0 mid-descent) flies bit for bit as alone."""
    episode = solver.Episode(paper.episodes[9])
    rng = np.random.default_rng(0)
    base = rng.uniform(-1.0, 1.0, 700)
    actions = np.repeat(base[None, :], 3, axis=0)
    actions[1, 100:] = 0.3
    actions[2, 400:] = -1.0
    batch = episode.fly(actions, np.array([0, 100, 400]))
    for r in range(3):
        alone = episode.fly(actions[r:r + 1])
        assert batch.final_offset_m[r] == alone.final_offset_m[0]
        assert batch.impulse_n_s[r] == alone.impulse_n_s[0]
        assert batch.steps[r] == alone.steps[0]


def test_optimal_histories_replay_in_the_env(solved):
    """(a) Each optimal history replayed in MarsParachute-v0 (with the actuator model it was
    solved for) reproduces its miss within 0.5 m and its impulse within 0.5 %."""
    conditions, env, result = solved
    episode = solver.Episode(conditions, solver.flown_settings(env))
    expected = {"miss": (result["oracle_miss_m"], result["oracle_miss_fuel_kg"]),
                "fuel_100m": (result["oracle_fuel_miss_100m_m"], result["oracle_fuel_kg_100m"]),
                "fuel_floor": (result["oracle_fuel_miss_floor_m"],
                               result["oracle_fuel_kg_floor"])}
    assert set(result["histories"]) == set(expected)
    for key, history in result["histories"].items():
        assert np.all(np.abs(history) <= 1.0)
        info = solver.replay(conditions, history, env)
        miss, fuel = expected[key]
        assert info["miss_distance_m"] == pytest.approx(miss, abs=REPLAY_MISS_M)
        impulse = fuel * episode.exhaust_speed_m_s
        assert info["impulse_n_s"] == pytest.approx(impulse, rel=REPLAY_IMPULSE, abs=1e-9)
    assert result["oracle_fuel_miss_floor_m"] <= result["radius_floor_m"]
    assert result["oracle_fuel_kg_100m"] == 0.0  # the unguided descent lands within 100 m
    assert result["oracle_miss_m"] < 1.0


def test_no_policy_beats_the_bound(solved):
    """(b) PD and PID on the same episode and actuator model neither land closer than
    oracle_miss_m - 0.5 m nor within a radius on less propellant than oracle_fuel_kg of that
    radius."""
    conditions, env, result = solved
    record = {k: v for k, v in result.items() if k != "histories"}
    for name in ("pd", "pid"):
        rows = runner.run_chunk(policies.resolve_policy(name).flown_on(env),
                                [(GUST_EPISODE, conditions.to_dict())])
        assert metrics.bound_violations({GUST_EPISODE: record}, rows) == []


def test_a_row_that_beats_the_bound_is_found():
    record = {"oracle_miss_m": 0.8, "radius_100m_m": 100.0, "oracle_fuel_kg_100m": 0.0,
              "radius_floor_m": 1.0, "oracle_fuel_kg_floor": 0.3}
    cheat = [{"episode": GUST_EPISODE, "miss_distance_m": 0.5, "fuel_kg": 0.0,
              "numerical_failure": False}]  # within 1 m on no propellant
    assert len(metrics.bound_violations({GUST_EPISODE: record}, cheat)) == 1
    closer = {**record, "oracle_miss_m": 2.0}  # and 1.5 m closer than the oracle
    assert len(metrics.bound_violations({GUST_EPISODE: closer}, cheat)) == 2
    failed = [{**cheat[0], "numerical_failure": True}]  # a failed episode has no miss
    assert metrics.bound_violations({GUST_EPISODE: closer}, failed) == []


def test_each_figure_takes_the_best_history_of_any_stage(paper, monkeypatch):
    """Stage 1 stalling at 0.8 m while stage 2's floor solve lands at 0.4 m, and the 100 m solve
    stalling above the floor's propellant (both seen with the pulsed thrusters): each figure is
    the best history's, and the record says which came from another stage."""
    def slp(episode, blocks, start, radius_m, max_iterations=solver.MAX_ITERATIONS):
        offset = {None: 0.8, 100.0: 99.0}.get(radius_m, 0.4)  # stage 1, 100 m, floor
        best = solver.Iterate(np.zeros(blocks.count), offset, 1.0 + offset / 100.0, 600, False)
        return solver.Solution(best, "trust_region", 1, 1)

    monkeypatch.setattr(solver, "slp", slp)
    result = solver.solve(paper.episodes[GUST_EPISODE])
    assert result["oracle_miss_m"] == 0.4
    assert result["radius_floor_m"] == 1.0 and result["oracle_fuel_miss_floor_m"] == 0.4
    assert result["oracle_miss_fuel_kg"] == result["oracle_fuel_kg_floor"]
    # the floor history (1.004 kg within 0.4 m) is also the cheapest within 100 m (1.99 kg there)
    assert result["oracle_fuel_kg_100m"] == result["oracle_fuel_kg_floor"]
    assert result["taken_from_other_stage"] == ["oracle_miss_m", "oracle_fuel_kg_100m"]


def test_the_pulsed_polish_closes_in_on_the_quantised_target(paper):
    """With pulsed thrusters the flown miss is a staircase in the commands: from a history that
    misses by some metres, the polish lands closer (flown, not predicted) and never worse."""
    conditions = paper.episodes[GUST_EPISODE]
    episode = solver.Episode(conditions, solver.flown_settings(FLIGHT_ENV))
    blocks = solver.Blocks(10, 80)
    start = solver._iterate(episode, blocks, np.full(blocks.count, 0.05))
    assert abs(start.offset_m) > 5.0
    polished, flights = solver.polish(episode, blocks, start)
    assert abs(polished.offset_m) < 0.1 * abs(start.offset_m) and flights > 0
    again = solver._iterate(episode, blocks, polished.u)  # the record is the flown history's
    assert again.offset_m == polished.offset_m and again.fuel_kg == polished.fuel_kg


def test_the_lp_predicts_the_change_from_the_flown_merit():
    """The LP's propellant is the nominal thruster's w.|u|; a pulsed pair flies a few % off it
    (thrust scale, build-up, tail-off).  The predicted merit is the flown merit plus the LP's
    change, so a step that saves propellant within the radius is predicted as a decrease (the
    absolute LP value once hid it: flight-heldout episode 46 stopped at full thrust, 1.3 kg
    above its 100 m optimum)."""
    w, g = np.full(6, 0.2), np.linspace(25.0, 5.0, 6)
    u = np.full(6, -1.0)
    x = solver.Iterate(u, -0.05, 0.97 * float(w @ np.abs(u)), 600, False)  # 3 % below w.|u|
    for radius in (None, 100.0):
        du, predicted = solver._lp_step(x, g, w, 0.0, radius)  # no step allowed
        assert np.all(du == 0.0)
        assert predicted == pytest.approx(solver._merit(x, radius), abs=1e-12)
    du, predicted = solver._lp_step(x, g, w, 1.0, 100.0)
    saved_kg = float(w @ (np.abs(u) - np.abs(u + du)))
    assert saved_kg > 0.5  # the late, least effective blocks are cut
    assert abs(x.offset_m + g @ du) <= 100.0
    assert predicted == pytest.approx(x.fuel_kg - saved_kg, abs=1e-9)


def test_the_pulsed_sensitivity_step_points_into_the_bounds(paper):
    """With pulsed thrusters a block at full thrust is perturbed toward less thrust (a full
    period cannot be exceeded), by at least one minimum on-time; the ideal thruster's step
    stays +FD_STEP."""
    conditions = paper.episodes[GUST_EPISODE]
    pulsed = solver.Episode(conditions, solver.flown_settings(FLIGHT_ENV))
    assert pulsed.fd_step == pytest.approx(
        conditions.thrusters.min_on_time_s / pulsed.settings.control_period_s)
    assert solver.Episode(conditions).fd_step == solver.FD_STEP
    blocks = solver.Blocks(10, 80)
    x = solver._iterate(pulsed, blocks, np.ones(blocks.count))
    g, _ = solver._sensitivity(pulsed, blocks, x)
    flown = blocks.flown_steps(x.steps) > 0
    assert np.all(g[flown][:-1] != 0.0)  # each full block flown moves the miss


@pytest.mark.slow
def test_solve_is_deterministic(solved):
    conditions, env, result = solved
    again = solver.solve(conditions, settings=solver.flown_settings(env))
    for key, value in result.items():
        if key == "histories":
            for problem, history in value.items():
                np.testing.assert_array_equal(again[key][problem], history)
        elif key != "wall_s":
            assert again[key] == value, key


# --- the command line and the results files -------------------------------------------------
def _fake_solve(conditions: Conditions, full: bool, env: dict | None = None) -> dict:
    record = {"production": {"oracle_miss_m": abs(conditions.offset_m) / 10.0,
                             "status_miss": "optimal"}}
    if full:
        record["full_dimensional"] = {"oracle_miss_m": 0.0, "status_miss": "optimal"}
    return record


@pytest.fixture
def fake(monkeypatch) -> list[int]:
    """solve_episode replaced by a stub that records what it was asked to solve."""
    calls = []

    def solve_episode(conditions, full, env=None):
        calls.append(conditions.offset_m)
        return _fake_solve(conditions, full, env)

    monkeypatch.setattr(oracle_cli, "solve_episode", solve_episode)
    return calls


def test_results_resume_and_load(tmp_path, fake, paper):
    out = tmp_path / "results"
    oracle_cli.main(["--suite", "paper", "--episodes", "2", "--full-sample", "0", "--out", str(out),
                 "--no-progress"])
    assert fake == [100.0, 200.0]
    data = oracle_cli.main(["--suite", "paper", "--episodes", "4", "--full-sample", "0", "--out",
                        str(out), "--no-progress"])
    assert fake == [100.0, 200.0, 300.0, 400.0]  # resumed: only the new episodes
    assert data["key"]["suite_sha256"] == paper.sha256
    assert data["key"]["chute_env_version"] == chute_env.__version__
    records = oracle_results.oracle_metrics(paper, out)
    assert sorted(records) == [0, 1, 2, 3]
    assert records[3]["oracle_miss_m"] == 40.0
    # another suite version or env version: no metrics
    path = out / "paper.json"
    stale = json.loads(path.read_text())
    stale["key"]["chute_env_version"] = "0.0.0"
    path.write_text(json.dumps(stale))
    assert oracle_results.oracle_metrics(paper, out) is None


@pytest.mark.parametrize("before, solved, said", [
    (False, 0, "nothing was written"),
    (False, 1, "the episodes solved so far are kept in the results file"),
    (True, 0, "the results file is as it was")])
def test_an_interruption_says_what_the_results_file_holds(tmp_path, fake, monkeypatch, capsys,
                                                          before, solved, said):
    """``before``: a results file from an earlier run; ``solved``: episodes this run solves
    before the interruption.  Interrupted before anything was written, it leaves no folder."""
    out = tmp_path / "results"
    args = ["--suite", "paper", "--full-sample", "0", "--out", str(out), "--no-progress",
            "--workers", "1"]
    if before:
        oracle_cli.main([*args, "--episodes", "1"])
    solve = oracle_cli.solve_episode

    def interrupt(conditions, full, env=None):
        if len(fake) >= before + solved:
            raise KeyboardInterrupt
        return solve(conditions, full, env)

    monkeypatch.setattr(oracle_cli, "solve_episode", interrupt)
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        oracle_cli.main([*args, "--episodes", "3"])
    assert stop.value.code == 130
    assert capsys.readouterr().err.endswith(f"python -m eval.oracle: interrupted; {said}\n")
    assert out.exists() == (before or solved > 0)


def test_full_sample_is_added_on_resume(tmp_path, fake):
    out = tmp_path / "results"
    args = ["--suite", "paper", "--episodes", "3", "--out", str(out), "--no-progress"]
    oracle_cli.main([*args, "--full-sample", "0"])
    data = oracle_cli.main(args)  # paper has 11 episodes: all in the sample
    assert len(fake) == 6
    assert all("full_dimensional" in r for r in data["episodes"].values())
    assert oracle_results.full_sample(1000) == oracle_results.full_sample(1000)
    assert len(oracle_results.full_sample(1000)) == oracle_results.FULL_SAMPLE
    assert max(oracle_results.full_sample(1000)) < oracle_results.DEFAULT_EPISODES


@pytest.mark.parametrize("args, named", [
    (["--suite", "nosuch"], "--suite"),
    (["--suite", "preset:train"], "--suite"),
    (["--suite", "draw:ood"], "--suite"),
    (["--suite", "paper", "--episodes", "0"], "--episodes"),
    (["--suite", "paper", "--workers", "0"], "--workers"),
    (["--suite", "paper", "--workers", "10000"], "--workers"),
    (["--suite", "paper", "--full-sample", "-1"], "--full-sample"),
    (["--suite", "paper", "--full-sample", "301"], "--full-sample must be in [0, 300]"),
    (["--suite", "paper", "--ray-address", "localhost:1"], "--ray-address"),
])
def test_bad_arguments_exit_2_naming_the_field(tmp_path, capsys, fake, args, named):
    with pytest.raises(SystemExit) as exit_info:
        oracle_cli.main([*args, "--out", str(tmp_path / "r"), "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert fake == [] and not (tmp_path / "r").exists()


def test_foreign_files_are_refused(tmp_path, capsys, fake):
    foreign = tmp_path / "paper.json"
    foreign.write_text('{"something": "else"}')
    for out in (tmp_path, foreign):
        with pytest.raises(SystemExit) as exit_info:
            oracle_cli.main(["--suite", "paper", "--episodes", "1", "--out", str(out),
                         "--no-progress"])
        assert exit_info.value.code == 2
    assert foreign.read_text() == '{"something": "else"}' and fake == []


def test_shipped_results_match_their_suites():
    """Every shipped file keyed to its suite and this env version holds a status for each
    problem, and its figures are ordered as the definitions require.  A file whose key no
    longer matches (a changed suite or env version) is reported as a skip: the loader returns
    None for it and ``python -m eval.oracle --suite NAME`` recomputes it."""
    files = sorted(oracle_results.RESULTS_DIR.glob("*.json"))
    assert files, "no shipped oracle results"
    stale = []
    for path in files:
        suite = load_suite(path.stem)
        records = oracle_results.oracle_metrics(suite)
        if records is None:
            stale.append(path.name)
            continue
        for i, r in records.items():
            assert r["status_miss"] and r["status_fuel_floor"], (path.name, i)
            assert r["oracle_miss_m"] <= r["unguided_miss_m"] + 1e-9
            if r["oracle_fuel_kg_100m"] is not None:
                assert r["oracle_fuel_kg_100m"] <= r["oracle_fuel_kg_floor"] + 1e-9
            assert r["oracle_fuel_kg_floor"] <= r["oracle_miss_fuel_kg"] + 1e-9
    paper = load_suite("paper")
    if "paper.json" not in stale:
        assert sorted(oracle_results.oracle_metrics(paper)) == list(range(len(paper.episodes)))
    if stale:
        pytest.skip(f"stale oracle results (suite or env version changed): {stale}; rerun "
                    "python -m eval.oracle --suite NAME --shipped")


@pytest.mark.slow
def test_workers_and_a_suite_file_give_the_same_results(tmp_path):
    """End to end on a suite file of two quick episodes: the same metrics from one worker and
    from two (spawned) workers."""
    suite_file = tmp_path / "quick.json"
    suite_file.write_text(json.dumps([{"offset_m": 0.0}, {"offset_m": 5.0}]))
    results = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        data = oracle_cli.main(["--suite", str(suite_file), "--workers", workers, "--out", str(out),
                            "--full-sample", "0", "--no-progress"])
        results.append({i: {k: v for k, v in r["production"].items() if k != "wall_s"}
                        for i, r in data["episodes"].items()})
    assert results[0] == results[1]
    assert results[0]["0"]["oracle_miss_m"] < 1e-9  # on target unguided: no thrust needed
    assert results[0]["0"]["oracle_fuel_kg_floor"] == 0.0
    assert results[0]["1"]["oracle_fuel_miss_floor_m"] <= 1.0


@pytest.mark.parametrize("out", ["", ".", "eval", "agents/x"])
def test_the_project_and_its_sources_are_refused_as_out(capsys, fake, out):
    """Only the shipped results folder of the sources is the oracle's; the project's own folder
    and the rest of its sources are refused, as every command refuses them."""
    with pytest.raises(SystemExit) as exit_info:
        oracle_cli.main(["--suite", "paper", "--episodes", "1", "--out", out, "--no-progress"])
    assert exit_info.value.code == 2
    assert "the project's own folder" in capsys.readouterr().err and fake == []


def test_an_incomplete_record_is_solved_again_and_never_read(tmp_path):
    """A results file's episode that does not hold a solve (edited by hand) is left out of the
    metrics the evaluation reads and counts as not solved."""
    suite = load_suite("paper")
    good = {"production": {"oracle_miss_m": 1.0, "status_miss": "optimal"}}
    data = {"command": oracle_results.PROG, "key": oracle_results._key(suite),
            "episodes": {"0": good, "1": "bad", "2": {"production": {"oracle_miss_m": 2.0}},
                         "3": {**good, "full_dimensional": []}}}
    (tmp_path / "paper.json").write_text(json.dumps(data))
    assert sorted(oracle_results.oracle_metrics(suite, tmp_path)) == [0, 3]
    whole = [oracle_results._whole(r) for r in data["episodes"].values()]
    assert whole == [True, False, False, True]
    assert not oracle_results._whole(data["episodes"]["3"], "full_dimensional")



@pytest.mark.parametrize("write", [
    lambda p: os.mkfifo(p),  # reading it would hang python -m eval
    lambda p: p.symlink_to("/dev/zero"),  # reading it would never end
    lambda p: p.write_text('{"key": {}, "episodes": {}}'),  # not the oracle's
    lambda p: p.write_bytes(b"\xff\xfe"),
])
def test_metrics_are_none_for_anything_but_a_results_file(tmp_path, paper, write):
    write(tmp_path / "paper.json")
    assert oracle_results.oracle_metrics(paper, tmp_path) is None


def test_the_shipped_results_are_written_only_with_shipped(refused):
    """A quick solve never replaces eval/oracle_results: its default is reports/oracle_results,
    and naming the shipped folder needs --shipped."""
    assert oracle_cli.DEFAULT_OUT != oracle_results.RESULTS_DIR
    assert "--shipped" in refused(oracle_cli.main, ["--suite", "paper", "--out",
                                                    str(oracle_results.RESULTS_DIR)])
    assert "not both" in refused(oracle_cli.main, ["--suite", "paper", "--shipped", "--out",
                                                   "elsewhere"])
