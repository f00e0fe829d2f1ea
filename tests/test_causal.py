"""eval.causal: the causal references of a flight suite (branches of an episode, reachability
from the start, the first fix and the side relaxation, a policy's reach at its own fix, the gap
split, the cached results and the flight report's section)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from chute_env.envs.core import Descents
from eval import causal
from eval.policies import law_token, resolve_policy
from eval.suites import load_suite


@pytest.fixture
def coarse_levels(monkeypatch):
    """The mission test at the full-thrust levels and none: the tests of the command's files
    and of the report need its figures, not its resolution (the shipped results fly every
    level of causal.MISSION_LEVELS)."""
    monkeypatch.setattr(causal, "MISSION_LEVELS", (-1.0, 0.0, 1.0))


def _suite(tmp_path, offsets, env=None, name="mine"):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({"name": name, "env": env or {"navigation": "flight-v2"},
                                "episodes": [{"offset_m": y} for y in offsets]}))
    return load_suite(str(path))


def test_a_restored_snapshot_flies_on_bit_for_bit():
    suite = load_suite("preset:flight-v2", 3, 10_000_000)
    settings = causal.settings_of(suite)
    original = Descents(settings, 3)
    for i, conditions in enumerate(suite.episodes):
        original.load(i, conditions)
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (250, 3))
    for k in range(80):
        original.step(actions[k])
    branch = Descents(settings, 3)
    for i in range(3):  # into other slots, in reverse
        branch.restore(2 - i, original.snapshot(i))
    for k in range(80, 250):
        original.step(actions[k])
        branch.step(actions[k][::-1])
    for name in Descents.SLOT_ARRAYS:
        assert np.array_equal(getattr(original, name), getattr(branch, name)[::-1],
                              equal_nan=True), name


def test_a_snapshot_refuses_other_settings():
    v2 = causal.settings_of(load_suite("preset:flight-v2", 1, 10_000_000))
    v1 = causal.settings_of(load_suite("preset:flight", 1, 10_000_000))
    core = Descents(v2, 1)
    core.load(0, load_suite("preset:flight-v2", 1, 10_000_000).episodes[0])
    with pytest.raises(ValueError, match="other settings"):
        Descents(v1, 1).restore(0, core.snapshot(0))


def test_references_of_hand_made_episodes(tmp_path):
    # on the target: reachable from anywhere; 300 m off in calm air: from the start and, with
    # the side known, before the fix; 5 km off: beyond any full-thrust descent; 1.5 km off:
    # the 100 m circle is out of reach, the mission is not (full thrust from the start hands
    # over ~300 m off, within the lander's divert); 2.5 km off: neither
    suite = _suite(tmp_path, [0.0, 300.0, -5000.0, 1500.0, 2500.0])
    refs = causal.references(suite)
    assert refs["start"] == [1, 1, 0, 0, 0]
    assert refs["first_fix"][0] == 1 and refs["first_fix"][2] == 0
    assert refs["side"][:2] == [1, 1] and refs["side"][2] == 0
    assert refs["oracle"] == [None] * 5  # no oracle results for a file of our own
    assert refs["mission_start"] == [1, 1, 0, 1, 0]
    assert refs["mission_first_fix"][0] == 1 and refs["mission_first_fix"][2] == 0
    # the best fraction is the most reaching one of every fraction tried, per figure
    for side, by in (("side", "side_by_fraction"), ("mission_side", "mission_side_by_fraction")):
        counts = {f: sum(v) for f, v in refs[by].items()}
        assert sum(refs[side]) == max(counts.values())
        assert set(refs[by]) == {f"{f:g}" for f in causal.SIDE_FRACTIONS}
        # the truth from the start covers every reference flown with the truth
        for reached in (refs["mission_first_fix"], *refs["mission_side_by_fraction"].values()):
            assert all(s or not r for s, r in zip(refs["mission_start"], reached))


def test_the_mission_test_scores_each_levels_hand_over_through_the_divert(tmp_path):
    """reaches' mission is True exactly where some level's hand-over is a mission success of
    chute_env.mission.touchdown (1.5 km off: full thrust toward the target hands over ~300 m
    off with ~24 m/s, which the divert lands; at no thrust it is 1.5 km off)."""
    from chute_env.mission import touchdown

    suite = _suite(tmp_path, [1500.0, 2500.0])
    snaps = causal.start_snapshots(causal.settings_of(suite), suite.episodes)
    descent = causal.descent_of(suite)
    states = {lv: causal.hand_over_states(snaps, causal.constant(lv))
              for lv in causal.MISSION_LEVELS}
    assert states[-1.0][0, 0] == pytest.approx(1500.0 - 1188.0, abs=30.0)
    assert states[0.0][0, 0] == pytest.approx(1500.0, abs=1.0)
    wins = [[touchdown(*s[i], descent).mission_success for s in states.values()]
            for i in range(2)]
    assert wins[0][0] and not wins[0][len(causal.MISSION_LEVELS) // 2] and not any(wins[1])
    [(circle, mission), (none_circle, none_mission)] = causal.reaches([snaps, [None]], descent)
    assert mission.tolist() == [any(w) for w in wins]
    assert circle.tolist() == causal.continuity(snaps).tolist() == [False, False]
    assert none_circle.tolist() == none_mission.tolist() == [False]


def test_side_fractions_fly_as_pulses_whose_mean_is_the_level():
    """A pulsed thruster's minimum on-time swallows a partial-period command: the open-loop
    level is flown as whole pulses, so a small level still moves the hand-over, in proportion."""
    suite = load_suite("flight-heldout-v2").first(4)
    settings = causal.settings_of(suite)
    shift = {}
    for level in (0.0, 0.1, 0.2):
        snaps = causal.open_loop_fix_snapshots(settings, suite.episodes, lambda i, v=level: v)
        shift[level] = causal.hand_over_states(snaps, lambda i: 0.0)[:, 0]
    one, two = shift[0.1] - shift[0.0], shift[0.2] - shift[0.0]
    assert np.all(one > 10.0)  # toward +y, metres at least
    assert np.allclose(two, 2.0 * one, rtol=0.25)


@pytest.mark.usefixtures("coarse_levels")
def test_zero_reaches_at_its_own_fix_what_the_first_fix_reference_does():
    suite = load_suite("flight-heldout-v2").first(12)
    refs = causal.references(suite)
    entry = causal.policy_entry(resolve_policy("zero"), suite)
    assert entry["reachable_at_fix"] == refs["first_fix"]
    assert entry["token"] == law_token(resolve_policy("zero"), suite.env)
    assert entry["token"].startswith("law:zero@") and len(entry["success"]) == 12
    # a policy cannot be certified reachable at its fix where the truth is not from the start
    pid = causal.policy_entry(resolve_policy("pid"), suite)
    assert all(s or not p for s, p in zip(refs["start"], pid["reachable_at_fix"]))


def test_the_gap_split_sums_to_the_failures():
    refs = {"start": [1, 1, 1, 0], "oracle": [None, None, None, 1], "first_fix": [1, 0, 0, 0],
            "mission_start": [1, 1, 0, 0]}
    lower = {"reachable_at_fix": [1, 1, 0, 0], "mission_reachable_at_fix": [1, 0, 0, 0]}
    own = {"reachable_at_fix": [1, 0, 0, 0], "mission_reachable_at_fix": [1, 0, 0, 0]}
    splits = causal.gap_splits(refs, lower, own, success=[0, 0, 0, 0], missions=[1, 0, 0, 0])
    # the 100 m circle: the oracle's landing counts as reached from the start
    assert splits["success"] == pytest.approx({"physics": 0.0, "information": 0.5,
                                               "before_fix": 0.25, "after_fix": 0.25})
    assert splits["mission"] == pytest.approx({"physics": 0.5, "information": 0.25,
                                               "before_fix": 0.0, "after_fix": 0.0})
    for split, rate in ((splits["success"], 0.0), (splits["mission"], 0.25)):
        assert sum(split.values()) == pytest.approx(1.0 - rate)
    split = causal.gap_split([1, 1, 1, 1], None, own=[1, 1, 0, 0], success=[1, 1, 1, 0])
    assert split["information"] is None and split["before_fix"] is None
    assert split["after_fix"] == pytest.approx(-0.25)  # lands what the test does not certify


@pytest.mark.usefixtures("coarse_levels")
def test_command_writes_results_a_report_reads(tmp_path, capsys, monkeypatch):
    out = tmp_path / "results"
    data = causal.main(["--suite", "flight-heldout-v2", "--episodes", "6", "--policies",
                        "zero,flight_law", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "truth from the start" in printed and "flight_law" in printed
    assert set(data["policies"]) == {"zero", "flight_law"}
    stored = json.loads((out / "flight-heldout-v2.json").read_text())
    assert stored["key"]["episodes"] == 6 and stored["references"] == data["references"]
    # a second run for one policy keeps the other's entry and the references of its key
    with monkeypatch.context() as second:
        second.setattr(causal, "references", lambda *a, **k: pytest.fail("flown again"))
        causal.main(["--suite", "flight-heldout-v2", "--episodes", "6", "--policies", "zero",
                     "--out", str(out)])
    assert set(json.loads((out / "flight-heldout-v2.json").read_text())["policies"]) == {
        "zero", "flight_law"}
    # the report's summary reads it for these episodes and their first ones, not more
    suite = load_suite("flight-heldout-v2").first(4)
    monkeypatch.setattr(causal, "RESULTS_DIR", out)
    specs = [resolve_policy("zero"), resolve_policy("flight_law"), resolve_policy("pid")]
    rows = {s.name: [{"success": bool(v), "mission_success": bool(m)} for v, m in zip(
        *(data["policies"].get(s.name, {k: [0] * 6 for k in ("success", "mission_success")})[k]
          for k in ("success", "mission_success")))][:4] for s in specs}
    summary = causal.report_summary(suite, specs, rows)
    assert summary["available"] and summary["episodes"] == 4
    assert summary["policies"]["pid"] is None  # not cached
    zero, summarised = data["policies"]["zero"], summary["policies"]["zero"]
    for split_key, rate_key, reach_key in (
            ("split", "success", "reachable_at_fix"),
            ("mission_split", "mission_success", "mission_reachable_at_fix")):
        assert sum(summarised[split_key].values()) == pytest.approx(
            1.0 - np.mean(zero[rate_key][:4])), split_key
        assert summarised[reach_key]["rate"] == np.mean(zero[reach_key][:4])
    assert summarised["mission_split"]["physics"] == pytest.approx(
        1.0 - np.mean(data["references"]["mission_start"][:4]))
    assert summary["references"]["mission_start"]["rate"] == np.mean(
        data["references"]["mission_start"][:4])
    # the flight report's section: both reaches per reference, both splits per cached policy
    from eval.reports.evaluation import causal_blocks
    from eval.reports.render import render_markdown

    figures = {s.name: {"privileged": False,
                        "success_rate": float(np.mean([r["success"] for r in rows[s.name]])),
                        "mission_success_rate": float(np.mean([r["mission_success"]
                                                               for r in rows[s.name]]))}
               for s in specs}
    text = render_markdown("r", causal_blocks([s.name for s in specs],
                                              {"causal": summary, "policies": figures}))
    mission = summary["references"]["mission_start"]
    assert "mission reachable [95 % CI]" in text
    assert "| truth from the start | the winds from t = 0 | " in text
    assert f"{100 * mission['rate']:.1f} % [" in text.split("| truth from the start |")[1]
    zero_rows = [line for line in text.splitlines() if line.startswith("| zero |")
                 or line.startswith("|  | mission |")]
    assert len(zero_rows) >= 2 and "| success |" in zero_rows[0]
    assert "No cached reach at the fix for pid" in text
    assert not causal.report_summary(load_suite("flight-heldout-v2").first(7), specs,
                                     rows)["available"]
    assert causal.report_summary(load_suite("train-heldout").first(2), specs, rows)[
        "note"].startswith("Not a flight suite")


@pytest.mark.usefixtures("coarse_levels")
def test_a_file_of_an_older_format_is_replaced(tmp_path, capsys):
    """A results file this command wrote in an older format (its entries lack the mission's
    reach) is its own: replaced, with a word, and not read by the reports."""
    out = tmp_path / "results"
    causal.main(["--suite", "flight-heldout-v2", "--episodes", "2", "--policies", "zero",
                 "--out", str(out)])
    path = out / "flight-heldout-v2.json"
    data = json.loads(path.read_text())
    data["key"]["format"] = causal.FORMAT - 1
    del data["policies"]["zero"]["mission_reachable_at_fix"]
    path.write_text(json.dumps(data))
    assert causal.cached(load_suite("flight-heldout-v2").first(2), out) is None
    causal.main(["--suite", "flight-heldout-v2", "--episodes", "2", "--policies", "zero",
                 "--out", str(out)])
    assert "file format" in capsys.readouterr().err
    assert json.loads(path.read_text())["key"]["format"] == causal.FORMAT


@pytest.mark.parametrize("edit, stale", [
    (lambda d: d["key"].update(mission_model="0" * 16), True),  # another mission model
    (lambda d: d["references"].update(oracle=[None, None]), False),  # other oracle results
])
@pytest.mark.usefixtures("coarse_levels")
def test_references_of_another_model_or_oracle_are_computed_again(edit, stale, tmp_path, capsys,
                                                                 monkeypatch):
    out = tmp_path / "results"
    argv = ["--suite", "flight-heldout-v2", "--episodes", "2", "--policies", "zero", "--out",
            str(out)]
    first = causal.main(argv)
    path = out / "flight-heldout-v2.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    assert (causal.cached(load_suite("flight-heldout-v2").first(2), out) is None) == stale
    computed = []
    references = causal.references
    monkeypatch.setattr(causal, "references",
                        lambda *a, **k: computed.append(1) or references(*a, **k))
    again = causal.main(argv)
    assert computed == [1] and again["references"] == first["references"]
    assert ("computed for another" in capsys.readouterr().err) == stale
    assert json.loads(path.read_text())["key"] == first["key"]


def test_a_file_not_ours_is_left_as_it_is(tmp_path, refused):
    out = tmp_path / "results"
    out.mkdir()
    foreign = out / "flight-heldout-v2.json"
    foreign.write_text('{"mine": 1}')
    message = refused(causal.main, ["--suite", "flight-heldout-v2", "--episodes", "2",
                                    "--out", str(out)])
    assert "not a results file" in message and foreign.read_text() == '{"mine": 1}'


@pytest.mark.parametrize("argv, option", [
    (["--suite", "flight-heldout-v2", "--episodes", "0"], "--episodes"),
    (["--suite", "flight-heldout-v2", "--episodes", "x"], "--episodes"),
    (["--suite", "flight-heldout-v2", "--episodes", "1001"], "--episodes"),
    (["--suite", "flight-heldout-v2", "--episodes", "99999999999999999999"], "--episodes"),
    (["--suite", "nope"], "--suite"),
    (["--suite", "preset:flight-v2"], "--suite"),
    (["--suite", "train-heldout"], "flight suite"),
    (["--suite", "flight-heldout-v2", "--policies", ","], "--policies"),
    (["--suite", "flight-heldout-v2", "--policies", "nope"], "--policies"),
    (["--suite", "flight-heldout-v2", "--policies", "test_user_policy:HoldStill"],
     "user policy"),
    (["--suite", "flight-heldout-v2", "--shipped", "--out", "x"], "--shipped"),
    (["--suite", "flight-heldout-v2", "--out", "eval/causal_results"], "--out"),
])
def test_bad_input_is_refused_in_one_line(argv, option, refused):
    assert option in refused(causal.main, argv)


@pytest.mark.parametrize("path", sorted(causal.RESULTS_DIR.glob("*.json")), ids=lambda p: p.stem)
def test_the_shipped_results_are_current(path):
    """Each shipped results file is keyed by its suite as it is now (else the reports would
    silently lose it), and its figures hang together."""
    count = json.loads(path.read_text())["key"]["episodes"]
    data = causal.cached(load_suite(path.stem).first(count))
    assert data is not None, f"{path} is stale: python -m eval.causal --suite {path.stem} --shipped"
    refs, n = data["references"], data["key"]["episodes"]
    assert all(len(v) == n for k, v in refs.items() if isinstance(v, list))
    assert data["policies"]["zero"]["reachable_at_fix"] == refs["first_fix"]
    # nothing reaches more at a fix than the truth from the start allows
    start = causal.truth_start(refs, n)
    for name, p in data["policies"].items():
        assert all(s or not r for s, r in zip(start, p["reachable_at_fix"])), name
    assert sum(refs["side"]) >= sum(refs["first_fix"])
    # the mission: zero's reach at its fix is the first-fix reference's; the truth from the
    # start covers every reference flown with the truth
    assert data["policies"]["zero"]["mission_reachable_at_fix"] == refs["mission_first_fix"]
    for key in ("mission_first_fix", "mission_side"):
        assert all(s or not r for s, r in zip(refs["mission_start"], refs[key])), key
    assert sum(refs["mission_start"]) >= sum(refs["start"])  # the divert widens the target
    # the oracle's landings as shipped now (a newer oracle solve makes the file stale)
    from eval.oracle.results import flown_records

    records = flown_records(load_suite(path.stem).first(n)) or {}
    assert refs["oracle"] == [None if i not in records else int(
        records[i]["oracle_miss_m"] <= data["key"]["radius_m"]) for i in range(n)], (
        f"{path} predates the shipped oracle results: python -m eval.causal --suite "
        f"{path.stem} --shipped")


def test_the_readme_table_carries_the_shipped_references():
    from eval.reports import publish

    published = publish.Published()
    refs = causal.shipped_references(published.suites["flight-heldout-v2"])
    rows = publish._causal_rows(published)
    start = next(r for r in rows if "the truth from t = 0" in r)
    assert f"| {100 * np.mean(refs['start']):.1f} [" in start
    assert f"| {100 * np.mean(refs['mission']['start']):.1f} [" in start
    assert f"first {refs['episodes']}" in start
    assert causal.shipped_references(published.suites["train-heldout"]) is None  # ideal env


@pytest.mark.parametrize("path", sorted(causal.RESULTS_DIR.glob("*.json")), ids=lambda p: p.stem)
def test_the_shipped_results_agree_with_the_benchmark(path):
    """Each cached policy's success and mission success, episode by episode, are the shipped
    benchmark's on the same episodes: neither cache is stale against the other."""
    from eval.benchmark.cache import cache_key, read_cache
    from eval.reports.publish import CACHE

    entries = read_cache(CACHE)
    suite = load_suite(path.stem)
    data = json.loads(path.read_text())
    n = data["key"]["episodes"]
    for name, p in data["policies"].items():
        key = cache_key(p["token"], suite, len(suite.episodes))
        assert key in entries, (name, key)
        flown = entries[key]["per_episode"]
        assert p["success"] == flown["success"][:n], name
        assert p["mission_success"] == flown["mission_success"][:n], name


def test_snapshot_restore_and_step_refuse_what_is_not_theirs():
    suite = load_suite("preset:flight-v2", 2, 10_000_000)
    settings = causal.settings_of(suite)
    core = Descents(settings, 2)
    with pytest.raises(ValueError, match="holds no episode yet"):
        core.snapshot(0)
    core.load(0, suite.episodes[0])
    for index in (2, -1, 1.0, True, "0"):
        with pytest.raises(ValueError, match=r"slot must be an integer in \[0, 1\]"):
            core.snapshot(index)
    snapshot = core.snapshot(0)
    with pytest.raises(ValueError, match="takes a snapshot"):
        core.restore(1, {})
    with pytest.raises(ValueError, match="the snapshot's states is not a slot's"):
        core.restore(1, {**snapshot, "states": 0.0})
    for edit, message in (({"noise_rng": None}, "noise_rng is not a numpy Generator"),
                          ({"conditions": {}}, "conditions are not a Conditions"),
                          ({"states": np.full_like(snapshot["states"], np.nan)},
                           "states are not finite in a descent still flying"),
                          ({"obs": np.full_like(snapshot["obs"], np.inf)},
                           "obs are not finite in a descent still flying"),
                          ({"_history": np.full_like(snapshot["_history"], np.nan)},
                           "_history are not finite in a descent still flying"),
                          *(({name: np.full_like(snapshot[name], np.nan)},
                             f"{name} hold NaN in a descent still flying")
                            for name in ("nav", "book", "params", "wind_params", "_fuel_kg"))):
        with pytest.raises(ValueError, match=f"^the snapshot's {message}$"):
            core.restore(1, {**snapshot, **edit})
    nav_unobserved = {**snapshot, "navigation_error": np.full_like(
        snapshot["navigation_error"], np.nan)}  # the canopy's error is NaN when unobserved
    core.restore(1, nav_unobserved)
    for index in (2, -1, 1.5, None):
        with pytest.raises(ValueError, match=r"slot must be an integer in \[0, 1\]"):
            core.load(index, suite.episodes[0])
    for conditions in (None, {}, suite.episodes[0].to_dict()):
        with pytest.raises(ValueError, match="^conditions must be a chute_env.conditions."
                                             "Conditions"):
            core.load(1, conditions)
    for actions, message in ((np.array([1.0]), "shape \\(2,\\)"),
                             (np.zeros((2, 1)), "shape \\(2,\\)"),
                             (np.zeros(2, dtype=np.float32), "float64"),
                             (np.array([np.nan, 0.0]), "finite and in \\[-1, 1\\]"),
                             (np.array([5.0, 0.0]), "finite and in \\[-1, 1\\]")):
        with pytest.raises(ValueError, match=message):
            core.step(actions)


@pytest.mark.parametrize("settings, slots, threads, message", [
    (None, 1, 1, "^settings must be an EnvSettings"),
    ({}, 1, 1, "^settings must be an EnvSettings"),
    ("ok", 0, 1, r"^num_slots must be"),
    ("ok", 1.5, 1, r"^num_slots must be"),
    ("ok", True, 1, r"^num_slots must be"),
    ("ok", "2", 1, r"^num_slots must be"),
    ("ok", -1, 1, r"^num_slots must be"),
    ("ok", 10**9, 1, r"^num_slots must be in \[1, \d+\], got 1000000000: each env holds"),
    ("ok", 1, 0, r"^threads must be"),
    ("ok", 1, 2.5, r"^threads must be"),
    ("ok", 1, "x", r"^threads must be"),
    ("ok", 1, 10**6, r"^threads must be")], ids=repr)
def test_descents_refuse_settings_counts_and_threads_in_one_line(settings, slots, threads,
                                                                 message):
    if settings == "ok":
        settings = causal.settings_of(load_suite("preset:flight-v2", 1, 10_000_000))
    with pytest.raises(ValueError, match=message):
        Descents(settings, slots, threads)


@pytest.mark.parametrize("edit, named", [
    (lambda d: d["policies"].update(zero={"bogus": 1}), "policy 'zero'"),
    (lambda d: d["policies"].update(zero=5), "policy 'zero'"),
    (lambda d: d["policies"]["zero"].update(success=[1] * 2 + [2]), "policy 'zero'"),
    (lambda d: d["policies"]["zero"].update(success=[1]), "policy 'zero'"),
    (lambda d: d["policies"].update(pd=d["policies"]["zero"]),
     "policy 'pd' holds another policy's token 'law:zero@"),
    (lambda d: d["policies"]["zero"].update(token="model:" + "0" * 64),
     "policy 'zero' holds another policy's token"),
    (lambda d: d["policies"]["zero"].update(token="model:xyz"),
     "policy 'zero' holds another policy's token"),
    (lambda d: d["policies"]["zero"].update(fixed=[0, 0, 0], reachable_at_fix=[1, 0, 0]),
     "policy 'zero' has an episode reachable at a fix it never had"),
    (lambda d: d["policies"]["zero"].update(fixed=[0, 0, 0],
                                            mission_reachable_at_fix=[0, 1, 0],
                                            reachable_at_fix=[0, 0, 0]),
     "policy 'zero' has an episode reachable at a fix it never had"),
    (lambda d: d["policies"]["zero"].pop("mission_reachable_at_fix"), "policy 'zero'"),
    (lambda d: d["references"].pop("mission_side"), "its references"),
    (lambda d: d["references"]["start"].append(1), "its references"),
    (lambda d: d["references"]["first_fix"].__setitem__(0, 2), "its references"),
    (lambda d: d["references"].update(side_fraction="0.5"), "its references"),
    (lambda d: d["references"]["side_by_fraction"].update(x=[1]), "its references"),
    (lambda d: d["references"].update(mission_side_by_fraction={}), "its references"),
])
@pytest.mark.usefixtures("coarse_levels")
def test_a_hand_edited_results_file_is_not_taken_for_its_own(edit, named, tmp_path, refused):
    out = tmp_path / "results"
    causal.main(["--suite", "flight-heldout-v2", "--episodes", "3", "--policies", "zero",
                 "--out", str(out)])
    path = out / "flight-heldout-v2.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    text = path.read_text()
    err = refused(causal.main, ["--suite", "flight-heldout-v2", "--episodes", "3",
                                "--policies", "zero", "--out", str(out)])
    assert "is not a results file" in err and named in err and path.read_text() == text


def test_the_help_says_what_the_command_does(capsys):
    with pytest.raises(SystemExit):
        causal.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "zero is always added" not in text and "preset:NAME or draw:NAME suite" not in text
    assert "300, or all of a smaller suite" in text


@pytest.mark.parametrize("where, said", [
    ("references", "nothing was written"),
    ("policy_entry", "the references and the policies finished so far are kept in the results "
                     "file")])
def test_an_interruption_says_what_the_results_file_holds(tmp_path, capsys, monkeypatch,
                                                           where, said):
    """Of a suite file whose name is not its file's: the results file is the suite's name."""
    path = tmp_path / "file-stem.json"
    path.write_text(json.dumps({"name": "its-name", "env": {"navigation": "flight-v2"},
                                "episodes": [{"offset_m": 0.0}, {"offset_m": 300.0}]}))
    refs = {"start": [1, 1], "oracle": [None, None], "first_fix": [1, 0], "side": [1, 1],
            "side_fraction": 1.0, "side_by_fraction": {"1": [1, 1]}}
    monkeypatch.setattr(causal, "references", lambda suite: refs)

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(causal, where, interrupt)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        causal.main(["--suite", str(path), "--policies", "zero", "--out", str(out)])
    assert stop.value.code == 130
    assert capsys.readouterr().err.endswith(f"python -m eval.causal: interrupted; {said}\n")
    assert (out / "its-name.json").is_file() == (where == "policy_entry")
