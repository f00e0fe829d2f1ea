"""python -m eval.benchmark: its statistics against hand-computed numbers, the manifest's checks,
the command end to end on a tiny budget, its cache (a rerun flies nothing new; an interrupted
run resumes), and the refusal of bad input before anything flies."""

from __future__ import annotations

import json
import math
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import chute_env
from agents import baselines
from agents.gains import PDGains
from chute_env.envs.mars_parachute import MarsParachuteEnv
from eval import api, benchmark
from eval.benchmark import cache as bench_cache
from eval.benchmark import cli as benchmark_cli
from eval.benchmark import manifest
from eval.benchmark import tables as bench_tables
from eval.benchmark.cache import cache_key
from eval.benchmark.manifest import Configuration, ManifestError, Run, load_manifest
from eval.benchmark.tables import Plan, build_tables
from eval.policies import law_token, resolve_policy
from eval.reports.benchmark import markdown
from eval.stats import (
    bootstrap_iqms,
    iqm,
    median_index,
    seed_sd,
    stratified_bootstrap_iqm,
    t_interval,
)
from eval.suites import load_suite

PROG = "python -m eval.benchmark"
EVALUATE = api.evaluate  # the real one (tests replace it)


# --- statistics ---------------------------------------------------------------------------------
def test_t_interval_of_three_seeds_by_hand():
    # mean 0.93; deviations -0.03, 0.01, 0.02: s^2 = (9 + 1 + 4) e-4 / 2 = 7e-4, s = 0.0264575;
    # standard error s / sqrt(3) = 0.0152753; t(0.975, 2 dof) = 4.302653: half-width 0.0657241
    low, high = t_interval([0.90, 0.94, 0.95])
    assert low == pytest.approx(0.93 - 0.0657241, abs=1e-6)
    assert high == pytest.approx(0.93 + 0.0657241, abs=1e-6)
    assert seed_sd([0.90, 0.94, 0.95]) == pytest.approx(math.sqrt(7e-4), rel=1e-9)
    # two seeds: t(0.975, 1) = 12.7062, s = |a - b| / sqrt(2), se = |a - b| / 2
    low, high = t_interval([0.8, 0.9])
    assert (high - low) / 2 == pytest.approx(12.7062047 * 0.05, rel=1e-6)
    assert t_interval([0.9]) is None and seed_sd([0.9]) is None and t_interval([]) is None


def test_iqm_of_known_lists():
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # middle four: 3, 4, 5, 6
    assert iqm([1, 0, 0.5, 1, 0.7, 0, 1, 0.6]) == pytest.approx(0.7)  # 0.5, 0.6, 0.7, 1
    assert iqm([5, 1, 4, 2, 3]) == pytest.approx(3.0)  # int(0.25 * 5) = 1 cut at each end
    assert iqm([0.4]) == pytest.approx(0.4)
    with pytest.raises(ValueError):
        iqm([])


def test_median_index_takes_the_lower_middle_run():
    assert median_index([0.9, 0.7, 0.8]) == 2
    assert median_index([0.9, 0.7, 0.8, 0.6]) == 1  # 0.6, 0.7 | 0.8, 0.9: the lower, 0.7
    assert median_index([0.5]) == 0


STRATUM_LOW = [0.0, 0.1, 0.2, 0.3]
STRATUM_HIGH = [0.9, 0.9, 1.0, 1.0]


def test_stratified_bootstrap_keeps_the_suites_apart():
    """Each resample holds four low and four high scores: its IQM (the two highest low ones and
    the two lowest high ones) lies in [(0 + 0 + 0.9 + 0.9) / 4, (0.3 + 0.3 + 1 + 1) / 4] =
    [0.45, 0.65]; resampling the pooled scores would leave that range."""
    boot = bootstrap_iqms([STRATUM_LOW, STRATUM_HIGH], resamples=2000, seed=3)
    assert boot.shape == (2000,)
    assert boot.min() >= 0.45 - 1e-12 and boot.max() <= 0.65 + 1e-12
    assert boot.max() - boot.min() > 0.05  # it does resample
    pooled = np.array(STRATUM_LOW + STRATUM_HIGH)
    rng = np.random.default_rng(3)
    mixed = [iqm(pooled[rng.integers(0, 8, 8)]) for _ in range(2000)]
    assert min(mixed) < 0.45 or max(mixed) > 0.65  # the range does tell the schemes apart
    result = stratified_bootstrap_iqm([STRATUM_LOW, STRATUM_HIGH], resamples=2000, seed=3)
    assert result["iqm"] == pytest.approx(0.575)  # 0.2, 0.3, 0.9, 0.9
    low, high = result["ci95"]
    assert 0.45 <= low <= result["iqm"] <= high <= 0.65
    assert (low, high) == tuple(np.percentile(boot, [2.5, 97.5]))


def test_stratified_bootstrap_is_seeded():
    a = bootstrap_iqms([STRATUM_LOW, STRATUM_HIGH], 500, seed=1)
    assert np.array_equal(a, bootstrap_iqms([STRATUM_LOW, STRATUM_HIGH], 500, seed=1))
    assert not np.array_equal(a, bootstrap_iqms([STRATUM_LOW, STRATUM_HIGH], 500, seed=2))
    one = stratified_bootstrap_iqm([[0.8], [0.6], [0.9]])  # one run per suite: no spread
    # int(0.25 * 3) = 0 scores cut at each end: the plain mean, 2.3 / 3
    assert one["iqm"] == pytest.approx(2.3 / 3) and one["ci95"] == pytest.approx([2.3 / 3] * 2)
    with pytest.raises(ValueError):
        bootstrap_iqms([[0.5], []])


# --- run folders and the manifest --------------------------------------------------------------
ENV_SETTINGS = {"randomization": "train", "control_rate_hz": 5.0, "observe_wind": False,
                "reward_weights": {}, "navigation_noise": {}, "num_envs": 2}


def _tiny_run(out: Path, seed: int) -> Path:
    """A run folder as python -m train writes it (an untrained PPO of seed ``seed``)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out.mkdir(parents=True)
    (out / "config.yaml").write_text(yaml.safe_dump({"algo": "ppo", "env": ENV_SETTINGS}))
    venv = VecNormalize(DummyVecEnv([lambda: MarsParachuteEnv(control_rate_hz=5.0)]))
    venv.seed(seed)
    venv.reset()
    for _ in range(20):
        venv.step(np.array([[0.3]]))
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", n_steps=64, batch_size=64,
                policy_kwargs={"net_arch": [16, 16]})
    model.save(out / "best_model.zip")
    with open(out / "best_vecnormalize.pkl", "wb") as handle:
        pickle.dump(venv, handle)
    (out / "run.json").write_text(json.dumps({
        "command": f"python -m train --algo ppo --seed {seed} --out {out.name}", "seed": seed,
        "timesteps_done": 0}))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """A folder with two seeds of a tiny configuration."""
    root = tmp_path_factory.mktemp("runs")
    for seed in (3, 4):
        _tiny_run(root / "seeds" / f"tiny_seed{seed}", seed)
    return root


def _manifest(folder: Path, configurations: dict, name: str = "runs.json") -> Path:
    path = folder / name
    path.write_text(json.dumps({"configurations": configurations}))
    return path


@pytest.fixture()
def workspace(tmp_path, runs) -> Path:
    """A copy of the two runs and a manifest naming them."""
    shutil.copytree(runs / "seeds", tmp_path / "seeds")
    _manifest(tmp_path, {"tiny": {"runs": ["seeds/tiny_seed3", "seeds/tiny_seed4"],
                                  "shipped": "seeds/tiny_seed4"}})
    return tmp_path


def test_the_shipped_manifest_names_the_shipped_agents():
    """Its shipped run of each configuration is the model agents/pretrained/NAME ships."""
    configurations = {c.name: c for c in load_manifest(manifest.DEFAULT_MANIFEST)}
    assert {"ppo", "sac"} <= set(configurations)
    for name in ("ppo", "sac"):
        shipped = benchmark.PRETRAINED_DIR / name / benchmark.MODEL_FILE
        assert configurations[name].shipped.model_sha256 == manifest.file_sha256(shipped)


def test_manifest_reads_seeds_and_model_hashes(workspace):
    (c,) = load_manifest(workspace / "runs.json")
    assert c.name == "tiny" and [r.seed for r in c.runs] == [3, 4]
    assert c.shipped.folder == "seeds/tiny_seed4" and c.runs[0].shipped is False
    assert c.runs[0].model_sha256 == manifest.file_sha256(
        workspace / "seeds/tiny_seed3/best_model.zip")
    assert c.runs[0].model_sha256 != c.runs[1].model_sha256
    assert "--seed 3" in c.runs[0].command


def _copy(workspace: Path, source: str, target: str, seed: int | None = None) -> None:
    shutil.copytree(workspace / source, workspace / target)
    if seed is not None:
        record = json.loads((workspace / target / "run.json").read_text())
        record["seed"] = seed
        (workspace / target / "run.json").write_text(json.dumps(record))


BAD_MANIFESTS = [  # (configurations, setup, text the error must contain)
    ({"tiny": {"runs": ["seeds/missing"], "shipped": "seeds/missing"}}, None,
     "configuration 'tiny': run 'seeds/missing': no such folder"),
    ({"tiny": {"runs": ["seeds/tiny_seed3", "seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3"}},
     None, "run 'seeds/tiny_seed3' is listed twice"),
    ({"a": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3"},
      "b": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3"}}, None,
     "configuration 'b': run 'seeds/tiny_seed3' is listed twice (also in configuration 'a')"),
    ({"tiny": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed4"}}, None,
     "configuration 'tiny': shipped 'seeds/tiny_seed4' is not in its runs"),
    ({"tiny": {"runs": [], "shipped": None}}, None, "'runs' must be a non-empty list"),
    ({"tiny": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3", "best": 1}}, None,
     "configuration 'tiny': unknown key 'best'"),
    ({"tiny": {"runs": ["seeds/tiny_seed3", "seeds/copy"], "shipped": "seeds/copy"}},
     ("seeds/tiny_seed3", "seeds/copy", 9), "run 'seeds/copy' holds the same best_model.zip"),
    ({"tiny": {"runs": ["seeds/tiny_seed3", "seeds/tiny_seed4"], "shipped": "seeds/tiny_seed3"}},
     "same seed", "run 'seeds/tiny_seed4' has seed 3, as run 'seeds/tiny_seed3'"),
    ({"tiny": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3"}}, "no seed",
     "run 'seeds/tiny_seed3': run.json has no integer 'seed'"),
    ({"tiny": {"runs": ["seeds/tiny_seed3"], "shipped": "seeds/tiny_seed3"}}, "no model",
     "run 'seeds/tiny_seed3': no best_model.zip"),
]


@pytest.mark.parametrize("configurations, setup, text", BAD_MANIFESTS)
def test_bad_manifest_entries_are_named(workspace, configurations, setup, text):
    run_json = workspace / "seeds/tiny_seed4/run.json"
    if isinstance(setup, tuple):
        _copy(workspace, *setup)
    elif setup == "same seed":
        run_json.write_text(run_json.read_text().replace('"seed": 4', '"seed": 3'))
    elif setup == "no seed":
        (workspace / "seeds/tiny_seed3/run.json").write_text('{"command": "x"}')
    elif setup == "no model":
        (workspace / "seeds/tiny_seed3/best_model.zip").unlink()
    path = _manifest(workspace, configurations, "bad.json")
    with pytest.raises(ManifestError) as error:
        load_manifest(path)
    assert text in str(error.value)


def test_manifest_that_is_not_one(tmp_path):
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(ManifestError, match="not valid JSON"):
        load_manifest(tmp_path / "a.json")
    (tmp_path / "b.json").write_text('{"configurations": {}}')
    with pytest.raises(ManifestError, match="'configurations' is empty"):
        load_manifest(tmp_path / "b.json")
    with pytest.raises(ManifestError, match="cannot read the manifest"):
        load_manifest(tmp_path / "missing.json")


# --- the command end to end --------------------------------------------------------------------
def _argv(workspace: Path, *extra: str) -> list[str]:
    return ["--manifest", str(workspace / "runs.json"), "--suites", "paper", "--classical", "pd",
            "--episodes", "3", "--workers", "1", "--out", str(workspace / "BENCHMARK.md"),
            *extra]


class Counting:
    """eval.api.evaluate, counting the (policy, suite) pairs it flies."""

    def __init__(self, interrupt_after: int | None = None) -> None:
        self.flown: list[tuple[str, str]] = []
        self.interrupt_after = interrupt_after
        self.evaluate = EVALUATE

    def __call__(self, policies, suite, **kwargs):
        if self.interrupt_after is not None and len(self.flown) >= self.interrupt_after:
            raise KeyboardInterrupt
        self.flown.append((policies[0].name, suite.name))
        return self.evaluate(policies, suite, **kwargs)


def test_end_to_end_tables_and_cache(workspace, monkeypatch, capsys):
    counting = Counting()
    monkeypatch.setattr(api, "evaluate", counting)
    tables = benchmark_cli.main(_argv(workspace))
    assert sorted(counting.flown) == [("pd", "paper"), ("tiny_seed3", "paper"),
                                      ("tiny_seed4", "paper")]
    text = (workspace / "BENCHMARK.md").read_text()
    assert text.startswith(benchmark.MARKER)
    cache = json.loads((workspace / "benchmark.json").read_text())
    assert cache["command"].startswith(PROG) and len(cache["entries"]) == 3

    # the figures are eval.api.evaluate's on the same episodes
    (table,) = tables["configurations"][0]["suites"]
    direct = counting.evaluate([str(workspace / "seeds/tiny_seed3")], "paper", episodes=3,
                               reference="pd").summary["policies"]
    row = table["rows"][0]
    assert row["seed"] == 3 and table["rows"][1]["seed"] == 4
    assert row["label"] == "seeds/tiny_seed3" and table["rows"][1]["label"].endswith("(shipped)")
    for key in bench_cache.CACHED_FIGURES:
        assert row[key] == pytest.approx(direct["tiny_seed3"][key], rel=1e-12)
    # the success on the reachable episodes is the evaluation's own (the paper has the oracle)
    assert row["reachable_success_rate"] == pytest.approx(
        direct["tiny_seed3"]["oracle_relative"]["reachable_success_rate"], rel=1e-12)
    assert table["best_classical"]["label"] == "pd"
    assert table["best_classical"]["success_rate"] == direct["pd"]["success_rate"]
    rates = [r["success_rate"] for r in table["rows"]]
    stats = table["statistics"]["success_rate"]
    assert stats["mean"] == pytest.approx(np.mean(rates))
    assert stats["ci95"] == t_interval(rates) and stats["sd"] == seed_sd(rates)
    entry = cache["entries"][next(k for k in cache["entries"] if k.startswith("law:pd"))]
    assert entry["episodes"] == 3 and entry["chute_env"] == chute_env.__version__
    assert len(entry["per_episode"]["success"]) == 3
    assert sum(entry["per_episode"]["success"]) == 3 * entry["figures"]["success_rate"]
    assert "| `seeds/tiny_seed3` | 3 |" in text and "best classical: `pd`" in text
    assert "IQM success %" in text
    assert "first 3 of 11 episodes; the oracle's first 3, 3 of them reachable" in text

    # a second run flies nothing and writes the same table
    counting.flown.clear()
    benchmark_cli.main(_argv(workspace))
    assert counting.flown == []
    assert (workspace / "BENCHMARK.md").read_text() == text
    # a law whose defaults change is a law the cache has not flown
    with monkeypatch.context() as changed:
        changed.setattr(baselines, "default_pd_gains", lambda vehicle: PDGains(20.0, 600.0))
        benchmark_cli.main(_argv(workspace))
    assert counting.flown == [("pd", "paper")]
    counting.flown.clear()
    # another comparator flies only that law; more episodes fly everything again
    benchmark_cli.main(_with(_argv(workspace), "--classical", "pd,pid"))
    assert counting.flown == [("pid", "paper")]
    counting.flown.clear()
    benchmark_cli.main(_with(_argv(workspace), "--episodes", "4"))
    assert len(counting.flown) == 3


def test_interrupted_run_resumes(workspace, monkeypatch, capsys):
    monkeypatch.setattr(api, "evaluate", Counting(interrupt_after=0))  # before the first
    with pytest.raises(SystemExit) as stop:
        benchmark_cli.main(_argv(workspace))
    assert capsys.readouterr().err.endswith("interrupted; nothing was written\n")
    assert not (workspace / "benchmark.json").exists()
    monkeypatch.setattr(api, "evaluate", Counting(interrupt_after=1))
    with pytest.raises(SystemExit) as stop:
        benchmark_cli.main(_argv(workspace))
    assert stop.value.code == 130
    assert "rerun the same command to resume" in capsys.readouterr().err
    cache = json.loads((workspace / "benchmark.json").read_text())
    assert len(cache["entries"]) == 1  # written after the first (policy, suite)
    assert not (workspace / "BENCHMARK.md").exists()
    counting = Counting()
    monkeypatch.setattr(api, "evaluate", counting)
    benchmark_cli.main(_argv(workspace))
    assert len(counting.flown) == 2 and ("tiny_seed3", "paper") not in counting.flown


def _entry(version: str, mission_model: str | None = None) -> dict:
    """A cache entry with every part the tables read (``bench_cache.cache_entry``'s keys)."""
    return {"policy": "law:pd", "name": "pd", "kind": "baseline", "suite": "paper",
            "episodes": 11, "privileged": [], "chute_env": version,
            "mission_model": mission_model or bench_cache.mission_model(),
            "figures": {key: 0.5 for key in bench_cache.CACHED_FIGURES},
            "per_episode": {field: [] for field in bench_cache.EPISODE_FIELDS}}


def test_cache_keys_and_other_versions(tmp_path, monkeypatch):
    suite = load_suite("paper")
    key = cache_key("law:pd", suite, 11)
    assert suite.sha256 in key and chute_env.__version__ in key and "11 episodes" in key
    assert f"mission {bench_cache.mission_model()}" in key
    assert cache_key("law:pd", suite, 3) != key
    flight = load_suite("flight-heldout", 3)
    assert "+env:" in cache_key("law:pd", flight, 3)  # its thrusters and navigation
    entries = {key: _entry(chute_env.__version__), "old": _entry("0.0.1"),
               "old mission model": _entry(chute_env.__version__, "0" * 16)}
    bench_cache.write_cache(tmp_path / "benchmark.json", entries, PROG)
    assert list(bench_cache.read_cache(tmp_path / "benchmark.json")) == [key]
    # a second run writing the same cache keeps what the first added meanwhile
    other = {"other": _entry(chute_env.__version__)}
    bench_cache.write_cache(tmp_path / "benchmark.json", other, PROG)
    assert sorted(bench_cache.read_cache(tmp_path / "benchmark.json")) == sorted([key, "other"])
    assert sorted(other) == sorted([key, "other"])


@pytest.mark.parametrize("damage", [
    lambda e: "bad", lambda e: {**e, "figures": None},
    lambda e: {**e, "figures": {"success_rate": 1.0}},
    lambda e: {k: v for k, v in e.items() if k != "per_episode"},
    lambda e: {**e, "per_episode": {"success": 3}}])
def test_an_incomplete_cache_entry_is_flown_again(tmp_path, capsys, damage):
    """An entry edited by hand (or cut short) is dropped, said once, never read as figures."""
    path = tmp_path / "benchmark.json"
    version = chute_env.__version__
    bench_cache.write_cache(path, {"kept": _entry(version)}, PROG)
    record = json.loads(path.read_text())
    record["entries"]["edited"] = damage(_entry(version))
    path.write_text(json.dumps(record))
    assert list(bench_cache.read_cache(path)) == ["kept"]
    assert "1 entries of --cache" in capsys.readouterr().err


# --- rendering of several seeds ----------------------------------------------------------------
def _figures(success: float, mission: float, miss: float, propellant: float) -> dict:
    return {"success_rate": success, "mission_success_rate": mission, "miss_p50_m": miss,
            "total_propellant_mean_kg": propellant, "numerical_failures": 0}


def test_three_seeds_render_with_their_statistics(tmp_path):
    suite = load_suite("paper")
    runs = tuple(Run("agent", f"seeds/agent_seed{s}", tmp_path, s, "python -m train", 100,
                     f"{s:064x}", s == 2) for s in (1, 2, 3))
    laws = [resolve_policy("pd"), resolve_policy("zem"), resolve_policy("ff")]
    plan = Plan([Configuration("agent", runs, "seed 2, on validation episodes")], [suite],
                {"paper": 11}, laws, {}, tmp_path / "BENCHMARK.md", tmp_path / "benchmark.json",
                tmp_path / "runs.json")
    marking = {"in_distribution": False, "reason": "out: 2 of 11 episodes (wind)"}
    # per-episode success: the paper's episode 9 is the one the oracle cannot land (unreachable)
    landed = {"seed 1": [1] * 9 + [1, 0], "seed 2": [1] * 11, "seed 3": [1] * 9 + [0, 1],
              "law": [1] * 11}
    entries = {}
    for run, figures in zip(runs, [_figures(0.90, 0.80, 20.0, 3.0),
                                   _figures(0.95, 0.85, 10.0, 2.0),
                                   _figures(0.94, 0.90, 15.0, 2.5)]):
        entries[cache_key(f"model:{run.model_sha256}", suite, 11)] = {
            "figures": figures, "privileged": [], "distribution": marking,
            "per_episode": {"success": landed[f"seed {run.seed}"]}}
    for name, figures, privileged in (("pd", _figures(0.6, 0.5, 80.0, 4.0), []),
                                      ("zem", _figures(0.8, 0.7, 30.0, 3.5), []),
                                      ("ff_pid", _figures(0.99, 0.9, 5.0, 2.0), ["wind"])):
        entries[cache_key(law_token(resolve_policy(name), suite.env), suite, 11)] = {
            "figures": figures, "privileged": privileged, "distribution": None,
            "per_episode": {"success": landed["law"]}}
    tables = build_tables(plan, entries)
    (table,) = tables["configurations"][0]["suites"]
    assert [r["reachable_success_rate"] for r in table["rows"]] == [0.9, 1.0, 1.0]
    assert table["median"]["seed"] == 3  # 0.90, 0.94, 0.95: the middle one
    assert table["best_classical"]["label"] == "zem"  # ff_pid is privileged
    assert table["outside"] and table["distribution"] == marking
    tables.update(command=f"{PROG} --test", flown=0, wall_s=0.0)
    text = markdown(tables)
    assert "| mean [95 % t-interval] | n = 3 | 93.0, [86.4, 99.6] |" in text
    assert "| seed-to-seed SD |  | 2.6 | 5.0 | 5.0 | 0.50 |" in text
    assert "| median seed (`seeds/agent_seed3`) | 3 | 94.0 | 90.0 | 15.0 | 2.50 | 100.0 |" in text
    assert "| best classical: `zem` |  | 80.0 | 70.0 | 30.0 | 3.50 |" in text
    assert "| `seeds/agent_seed2 (shipped)` | 2 | 95.0 |" in text
    assert "**paper** (out: 2 of 11 episodes (wind))" in text
    assert "### agent on paper (11 episodes; the oracle's first 11, 10 of them reachable)" in text
    aggregate = tables["aggregates"][0]
    assert aggregate["success_rate"]["iqm"] == pytest.approx(iqm([0.90, 0.95, 0.94]))
    # one seed: no interval, no deviation
    plan = Plan([Configuration("agent", runs[1:2], "")], [suite], {"paper": 11}, laws[:1], {},
                plan.out, plan.cache, plan.manifest)
    tables = build_tables(plan, entries)
    tables.update(command=PROG, flown=0, wall_s=0.0)
    text = markdown(tables)
    assert "| mean [95 % t-interval] | n = 1 | 95.0, n/a (one seed) |" in text
    assert "| seed-to-seed SD |  | n/a (one seed) |" in text


def test_a_suite_without_oracle_results_shows_no_reachable_figure(tmp_path):
    suite = load_suite("preset:train", 3, seed=10_000_000)  # no frozen identity: no oracle
    assert bench_tables.oracle_coverage(suite) == (0, [])
    runs = tuple(Run("agent", f"seeds/agent_seed{s}", tmp_path, s, "python -m train", 100,
                     f"{s:064x}", s == 1) for s in (1, 2))
    plan = Plan([Configuration("agent", runs, "")], [suite], {suite.name: 3},
                [resolve_policy("pd")], {}, tmp_path / "BENCHMARK.md",
                tmp_path / "benchmark.json", tmp_path / "runs.json")
    entries = {cache_key(policy, suite, 3): {
        "figures": _figures(1.0, 1.0, 5.0, 2.0), "privileged": [],
        "per_episode": {"success": [1, 1, 1]}}
        for policy in (*(f"model:{r.model_sha256}" for r in runs),
                       law_token(resolve_policy("pd"), suite.env))}
    tables = build_tables(plan, entries)
    (table,) = tables["configurations"][0]["suites"]
    assert [r["reachable_success_rate"] for r in table["rows"]] == [None, None]
    tables.update(command=PROG, flown=0, wall_s=0.0)
    text = markdown(tables)
    assert "| mean [95 % t-interval] | n = 2 | 100.0, [100.0, 100.0] | " in text
    for row in ("| mean [95 % t-interval] | n = 2 |", "| seed-to-seed SD |  |",
                "| median seed (`seeds/agent_seed1`) | 1 |", "| best classical: `pd` |  |"):
        line = next(line for line in text.splitlines() if line.startswith(row))
        assert line.endswith(" | — |"), line


# --- refused input ------------------------------------------------------------------------------
def _refused(argv: list[str], capsys, progress: bool = False) -> str:
    """The one-line refusal (after the progress lines of what flew, with ``progress``)."""
    with pytest.raises(SystemExit) as stop:
        benchmark_cli.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    if progress:
        err = err.splitlines()[-1]
    assert err.startswith(f"{PROG}: error: ") and "\n" not in err and "Traceback" not in err
    return err


@pytest.fixture()
def nothing_flies(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("flew before the input was checked")

    monkeypatch.setattr(api, "evaluate", refuse)


def _with(argv: list[str], option: str, value: str) -> list[str]:
    argv = list(argv)
    argv[argv.index(option) + 1] = value
    return argv


@pytest.mark.parametrize("option, value, text", [
    ("--suites", "paper,mars", "--suites: unknown suite 'mars'"),
    ("--suites", "paper,paper", "--suites names 'paper' twice"),
    ("--suites", ",", "--suites is empty"),
    ("--out", "", "--out '.' is not a file path"),
    ("--suites", "train-heldout.json", "unknown suite"),
    ("--episodes", "0", "--episodes must be >= 1, got 0"),
    ("--episodes", "-5", "--episodes must be >= 1"),
    ("--workers", "0", "--workers must be in [1,"),
    ("--workers", "100000", "--workers must be in [1,"),
    ("--classical", "pd,ppo", "--classical 'ppo' is not a classical law"),
    ("--classical", "pd,zorro", "--classical: unknown policy 'zorro'"),
    ("--classical", "ff,ff_pid", "--classical names 'ff_pid' twice"),
])
def test_bad_arguments_are_refused(workspace, nothing_flies, capsys, option, value, text):
    assert text in _refused(_with(_argv(workspace), option, value), capsys)
    assert not (workspace / "BENCHMARK.md").exists()
    assert not (workspace / "benchmark.json").exists()


def test_bad_manifest_is_refused_naming_the_entry(workspace, nothing_flies, capsys):
    _manifest(workspace, {"tiny": {"runs": ["seeds/tiny_seed3", "seeds/gone"],
                                   "shipped": "seeds/tiny_seed3"}})
    err = _refused(_argv(workspace), capsys)
    assert "configuration 'tiny': run 'seeds/gone': no such folder" in err
    err = _refused(_with(_argv(workspace), "--manifest", str(workspace / "none.json")), capsys)
    assert "cannot read the manifest" in err


def test_a_run_folder_that_does_not_load_is_refused(workspace, nothing_flies, capsys):
    (workspace / "seeds/tiny_seed3/best_model.zip").write_bytes(b"not a model")
    err = _refused(_argv(workspace), capsys)
    assert "run 'seeds/tiny_seed3'" in err and "not a readable PPO model" in err


def test_foreign_output_files_are_left_untouched(workspace, nothing_flies, capsys):
    out, cache = workspace / "BENCHMARK.md", workspace / "benchmark.json"
    out.write_text("# my own notes\n")
    err = _refused(_argv(workspace), capsys)
    assert f"--out {out} exists and was not written by {PROG}" in err
    assert out.read_text() == "# my own notes\n"
    out.unlink()
    cache.write_text('{"entries": {}}')  # no command naming this one
    assert "--cache" in _refused(_argv(workspace), capsys)
    assert cache.read_text() == '{"entries": {}}' and not out.exists()
    cache.unlink()
    out.mkdir()
    assert "is not a regular file" in _refused(_argv(workspace), capsys)
    other = workspace / "elsewhere.json"
    other.write_text("[1]")
    out.rmdir()
    assert "--cache" in _refused(_argv(workspace, "--cache", str(other)), capsys)
    assert other.read_text() == "[1]"
    missing = workspace / "no" / "BENCHMARK.md"
    assert "does not exist" in _refused(_with(_argv(workspace), "--out", str(missing)), capsys)
    assert "are the same file" in _refused(_argv(workspace, "--cache", str(out)), capsys)


def test_output_replaced_during_the_run_is_kept(workspace, monkeypatch, capsys):
    out = workspace / "BENCHMARK.md"

    def meanwhile(policies, suite, **kwargs):
        out.write_text("someone else's\n")
        return EVALUATE(policies, suite, **kwargs)

    monkeypatch.setattr(api, "evaluate", meanwhile)
    err = _refused(_argv(workspace), capsys, progress=True)
    assert "was replaced during the run" in err and out.read_text() == "someone else's\n"
    cache = json.loads((workspace / "benchmark.json").read_text())
    assert len(cache["entries"]) == 3  # the results are kept


def test_the_shipped_table_is_written_only_with_shipped(capsys):
    """The default output is the user's reports/BENCHMARK.md; the shipped files only with
    --shipped (which takes no --out)."""
    args = benchmark_cli.build_parser().parse_args([])
    assert args.out is None and not args.shipped
    assert benchmark_cli.DEFAULT_OUT.parts[-2:] == ("reports", "BENCHMARK.md")
    for option, path in (("--out", benchmark_cli.SHIPPED_OUT),
                         ("--cache", benchmark_cli.SHIPPED_OUT.with_name("benchmark.json"))):
        err = _refused(["--suites", "paper", option, str(path)], capsys)
        assert "write them with --shipped" in err
    err = _refused(["--shipped", "--out", "x.md"], capsys)
    assert "not both" in err


def test_a_user_table_reads_the_shipped_cache_without_writing_it(workspace, monkeypatch):
    """Entries the shipped cache holds are not flown again for a table elsewhere, and the
    shipped cache is left as it was."""
    counting = Counting()
    monkeypatch.setattr(api, "evaluate", counting)
    shipped = workspace / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(benchmark_cli, "SHIPPED_OUT", shipped / "BENCHMARK.md")
    benchmark_cli.main(_argv(workspace))
    flown = len(counting.flown)
    (shipped / "benchmark.json").write_text((workspace / "benchmark.json").read_text())
    before = (shipped / "benchmark.json").read_text()
    other = workspace / "other"
    other.mkdir()
    benchmark_cli.main([*_argv(workspace)[:-1], str(other / "BENCHMARK.md")])
    assert len(counting.flown) == flown  # everything came from the shipped cache
    assert (shipped / "benchmark.json").read_text() == before
    assert (other / "benchmark.json").is_file()


def test_a_cached_entry_flown_with_other_settings_is_flown_again():
    """An entry records the env settings it was flown with; one written before that record is
    read as flown under chute-env 0.2.0's rule (the policy's own settings under the suite's):
    ppo_flight's entries of the ideal suites, flown on its training hardware, are stale, the
    others are not."""
    from eval.benchmark.cache import flies_as_cached

    ideal, flight = load_suite("paper"), load_suite("flight-heldout", 2)
    agent, law = resolve_policy("ppo_flight"), resolve_policy("pid")
    legacy: dict = {}
    assert not flies_as_cached(legacy, agent, ideal)
    assert flies_as_cached(legacy, agent, flight) and flies_as_cached(legacy, law, ideal)
    assert flies_as_cached(legacy, resolve_policy("ppo"), ideal)  # its settings are the task's
    now = {"flown_env": agent.flown_on(ideal.env).env_kwargs}
    assert flies_as_cached(now, agent, ideal) and not flies_as_cached(now, agent, flight)
    assert not flies_as_cached({"flown_env": {"control_rate_hz": -1}}, agent, ideal)


def test_a_cached_result_is_marked_again_by_todays_rules():
    """A cached entry keeps its figures and gets its distribution marking made again: the
    flight agent (trained on the mission reward) is inside its own setting's suite, however the
    entry was marked when it was flown; a law has no marking, an entry without one keeps none."""
    suite = load_suite("flight-heldout-v2").first(5)
    stale = {"figures": {"success_rate": 0.5},
             "distribution": {"in_distribution": False, "reason": "out: stale"}}
    fresh = bench_cache.remarked(stale, resolve_policy("flight_agent"), suite)
    assert fresh["figures"] == stale["figures"] and fresh["distribution"]["in_distribution"]
    assert fresh["distribution"]["reason"].startswith("in: all 5 episodes")
    assert stale["distribution"]["reason"] == "out: stale"  # the cached entry is not changed
    law = bench_cache.remarked(stale, resolve_policy("flight_law"), suite)
    assert law["distribution"] is None
    assert bench_cache.remarked({"figures": {}}, resolve_policy("flight_agent"), suite) == {
        "figures": {}}
