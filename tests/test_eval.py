"""python -m eval: frozen suites, common random numbers, metrics, validation, reports, workers."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import pickle
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from agents.baselines import PD, PID
from chute_env.conditions import PRESETS, Conditions
from chute_env.envs.mars_parachute import BODY_NAMES, MarsParachuteEnv
from chute_env.physics.episode import attitude_from_vertical
from eval import api, metrics, policies, runner, stats
from eval.cli import EPISODE_COLUMNS, OUTPUT, main
from eval.commandline import check_output
from eval.suites import (
    DRAWN_SUITES,
    SUITE_NAMES,
    SUITES_DIR,
    SuiteError,
    generate_suite,
    load_suite,
    load_suite_file,
    suite_hash,
)

REQUIRED_SUMMARY = ("success_rate", "miss_p50_m", "miss_p95_m", "fuel_p50_kg",
                    "payload_excursion_p50_deg", "episodes")


@pytest.fixture(scope="module")
def heldout():
    return load_suite("train-heldout", 24)


@pytest.fixture(scope="module")
def learned_run(tmp_path_factory) -> Path:
    """A run folder like python -m train writes (untrained PPO, 5 Hz, with VecNormalize)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out = tmp_path_factory.mktemp("run") / "tiny_ppo"
    out.mkdir()
    env_settings = {"randomization": "train", "control_rate_hz": 5.0, "observe_wind": False,
                    "reward_weights": {}, "navigation_noise": {}, "num_envs": 2}
    config = yaml.safe_dump({"algo": "ppo", "env": env_settings})
    (out / "config.yaml").write_text(config)
    (out / "run.json").write_text(json.dumps({
        "command": "python -m train --algo ppo", "seed": 0,
        "config_sha256": hashlib.sha256(config.encode()).hexdigest()}))
    venv = VecNormalize(DummyVecEnv([lambda: MarsParachuteEnv(control_rate_hz=5.0)]))
    venv.seed(0)
    venv.reset()
    for _ in range(50):
        venv.step(np.array([[0.3]]))
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=64, batch_size=64,
                policy_kwargs={"net_arch": [32, 32]})
    model.save(out / "best_model.zip")
    with open(out / "best_vecnormalize.pkl", "wb") as handle:
        pickle.dump(venv, handle)
    return out


# --- suites -------------------------------------------------------------------------------------
def test_shipped_suites_equal_their_generator():
    for name in SUITE_NAMES:
        shipped = json.loads((SUITES_DIR / f"{name}.json").read_text())
        generated = generate_suite(name).to_json()
        assert shipped == generated, f"{name}.json drifted: run python -m eval.suites {name}"
        records = [Conditions.from_dict(e) for e in shipped["episodes"]]
        assert [c.to_dict() for c in records] == shipped["episodes"]  # the round trip is exact
        assert shipped["sha256"] == suite_hash(records)
        assert load_suite(name).sha256 == shipped["sha256"]
    assert len(load_suite("train-heldout").episodes) >= 500
    assert {len(load_suite(n).episodes) for n in ("nominal", "stress", "ood")} == {500}


def test_a_suite_s_identity_follows_its_episodes():
    suite = load_suite("nominal", 5)
    assert suite.sha256 == suite_hash(suite.episodes) == suite.sha256
    suite.episodes[0] = suite.episodes[1]  # the list edited in place: another identity
    assert suite.sha256 == suite_hash(suite.episodes) != load_suite("nominal", 5).sha256
    suite.episodes.pop()
    assert suite.sha256 == suite_hash(suite.episodes)
    assert suite.head(2).sha256 == suite_hash(suite.episodes[:2])


def test_suite_files_follow_the_published_schema():
    """The shipped schema is the one generated from the record; every shipped episode, and the
    record's dict form of every kind of gust and turbulence, validate against it; the schema
    refuses what the record refuses (a string, a missing key, a key too many)."""
    import jsonschema

    from chute_env.conditions import json_schema
    from eval.suites import SCHEMA_PATH

    schema = json.loads(SCHEMA_PATH.read_text())
    assert schema == json_schema(), "run python -m eval.suites to regenerate the schema"
    validator = jsonschema.Draft202012Validator(schema)
    for name in SUITE_NAMES:
        for episode in json.loads((SUITES_DIR / f"{name}.json").read_text())["episodes"]:
            validator.validate(episode)
    good = Conditions().to_dict()
    for bad in ({**good, "offset_m": "10"}, {**good, "wind_m_s": 41.0},
                {k: v for k, v in good.items() if k != "gust"}, {**good, "extra": 1},
                {**good, "gust": {**good["gust"], "kind": "storm"}},
                {**good, "turbulence": {**good["turbulence"], "seed": 1.5}}):
        assert not validator.is_valid(bad), bad
    # the thrusters' bounds are the record's own (chute_env.hardware.THRUSTER_RANGES)
    from chute_env.hardware import THRUSTER_RANGES

    for key, (low, high) in THRUSTER_RANGES.items():
        for value, accepted in ((low, True), (high, True), (high + 0.01 * (high - low), False),
                                (low - 0.01 * (high - low), False)):
            episode = {**good, "thrusters": {**good["thrusters"], key: value}}
            assert validator.is_valid(episode) == accepted, (key, value)
            if accepted:
                Conditions.from_dict(episode)
            else:
                with pytest.raises(ValueError, match=f"thrusters.{key}"):
                    Conditions.from_dict(episode)


def test_drawn_episode_is_the_env_first_reset_on_its_seed():
    """Suite episode i = what MarsParachute-v0 draws at reset(seed=base + i)."""
    spec = DRAWN_SUITES["train-heldout"]
    suite = load_suite("train-heldout")
    env = MarsParachuteEnv(randomization="train")
    for i in (0, 1, 517):
        _, info = env.reset(seed=spec.base_seed + i)
        assert Conditions.from_dict(info["conditions"]) == suite.episodes[i]


def test_suite_seeds_never_used_in_training():
    """Training seeds sub-env k with seed + k (small seeds); its evaluation uses 1,000,000 + k."""
    ranges = sorted((s.base_seed, s.base_seed + s.count) for s in DRAWN_SUITES.values())
    assert ranges[0][0] >= 2_000_000
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))  # disjoint


def test_named_suites_have_their_distributions():
    paper = load_suite("paper")
    assert [c.offset_m for c in paper.episodes[:9]] == [100.0 * k for k in range(1, 10)]
    assert all(c.wind_m_s == 0.0 for c in paper.episodes[:9])
    assert (paper.episodes[9].offset_m, paper.episodes[9].wind_m_s) == (500.0, 26.0)
    assert paper.episodes[10].to_dict()["gust"] == {"kind": "band", "speed_m_s": 20.0,
                                                    "top_m": 4000.0, "bottom_m": 3900.0,
                                                    "ramp_m": 10.0}
    nominal = load_suite("nominal").episodes
    assert max(abs(c.wind_m_s) for c in nominal) <= 8.0
    gusts = [abs(c.gust.speed_m_s) for c in nominal if c.gust is not None]
    assert gusts and max(gusts) <= 8.0
    ood = load_suite("ood").episodes
    assert all(15.0 <= abs(c.wind_m_s) <= 22.0 for c in ood[0::2])
    assert all(900.0 <= abs(c.offset_m) <= 1500.0 for c in ood[1::2])
    assert max(abs(c.wind_m_s) for c in load_suite("train-heldout").episodes) <= \
        PRESETS["train"].wind_m_s[1]


def _write(path: Path, data) -> Path:
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("episodes, index, key", [
    ([{}, {"offset_m": 10.0}, {"windd": 3.0}], 2, "windd"),
    ([{"wind_m_s": 1.0}, {"wind_m_s": 99.0}], 1, "wind_m_s"),
    ([{"gust": {"speed_m_s": 5.0, "top_m": 3000.0}}], 0, "gust"),
    ([{}, {}, {}, {"dispersion": {"density": -1.0}}], 3, "dispersion"),
    ([{"turbulence": {"intensity_m_s": 1.0, "length_m": 100.0, "seed": -4}}], 0, "turbulence"),
    ([{"offset_m": "far"}], 0, "offset_m"),
    ([{"nominal": False, "offset_m": 3.0}], 0, "nominal"),
    ([{"offset_m": 1.0}, 7], 1, None),
])
def test_invalid_suite_names_episode_and_key(tmp_path, episodes, index, key):
    path = _write(tmp_path / "bad.json", episodes)
    with pytest.raises(SuiteError) as caught:
        load_suite_file(path)
    assert caught.value.index == index and caught.value.key == key
    assert f"episode {index}" in str(caught.value)
    if key:
        assert repr(key) in str(caught.value)


def test_invalid_suite_file_level_errors(tmp_path):
    for content, fragment in (("[", "not valid JSON"), ("[]", "non-empty"),
                              ('{"offset": 1}', "'episodes'"),
                              ('[{"offset_m": NaN}]', "non-finite")):
        path = tmp_path / "bad.json"
        path.write_text(content)
        with pytest.raises(SuiteError, match=fragment):
            load_suite_file(path)
    shipped = json.loads((SUITES_DIR / "paper.json").read_text())
    shipped["episodes"][3]["offset_m"] = 123.0  # edited without its hash
    with pytest.raises(SuiteError, match="sha256"):
        load_suite_file(_write(tmp_path / "edited.json", shipped))
    with pytest.raises(SuiteError, match="neither a named suite"):
        load_suite("no-such-suite")


def test_cli_rejects_invalid_suite_and_writes_nothing(tmp_path, capsys):
    path = _write(tmp_path / "bad.json", [{"offset_m": 5.0}, {"offset_m": 5.0, "wind_m_s": 90}])
    out = tmp_path / "report"
    with pytest.raises(SystemExit) as caught:
        main(["--policies", "pd", "--suite", str(path), "--out", str(out), "--no-progress"])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "episode 1" in err and "'wind_m_s'" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [path]
    with pytest.raises(SystemExit):
        main(["--policies", "pd,nonsense", "--suite", "paper", "--out", str(out)])
    assert not out.exists()


def _spoil_no_stats(run):
    (run / "best_vecnormalize.pkl").unlink()


def _spoil_model(run):
    (run / "best_model.zip").write_bytes(b"not a zip")


def _trained_with(run, config: str) -> None:
    """The run as if trained with this config.yaml (its run.json records the text's sha256)."""
    (run / "config.yaml").write_text(config)
    record = json.loads((run / "run.json").read_text())
    record["config_sha256"] = hashlib.sha256(config.encode()).hexdigest()
    (run / "run.json").write_text(json.dumps(record))


def _spoil_config(key, value):
    def spoil(run):
        config = yaml.safe_load((run / "config.yaml").read_text())
        section, name = key.split(".")
        config.setdefault(section, {})[name] = value
        _trained_with(run, yaml.safe_dump(config))
    return spoil


def _spoil_yaml(run):
    _trained_with(run, "algo: ppo\nenv: {control_rate_hz: [\n")


def _spoil_record(text):
    def spoil(run):
        if text is None:
            (run / "run.json").unlink()
        else:
            (run / "run.json").write_text(text)
    return spoil


def _spoil_edited(run):
    (run / "config.yaml").write_text((run / "config.yaml").read_text() + "# edited\n")


@pytest.mark.parametrize("spoil, message", [
    (_spoil_no_stats, "no best_vecnormalize.pkl"),
    (_spoil_model, "not a readable PPO model"),
    (_spoil_config("env.observe_wind", True), "observes"),
    (_spoil_config("training.action_bound", 1.5), "action_bound"),
    (_spoil_config("training.normalize_observations", False), "norm_obs"),
    (_spoil_config("env.control_rate_hz", "fast"), "env.control_rate_hz"),
    (_spoil_yaml, "config.yaml is not valid YAML: line 3, column 1: "),
    (_spoil_record(None), "has no run.json"),
    (_spoil_record("{not json"), "run.json is not a readable run record"),
    (_spoil_record("[1, 2]"), "run.json is not a run record"),
    (_spoil_edited, "config.yaml changed since the run was trained"),
])
def test_cli_checks_a_run_folder_before_anything_flies(monkeypatch, tmp_path, capsys,
                                                       learned_run, spoil, message):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    spoil(run)
    monkeypatch.setattr(runner, "run_policies", lambda *a, **k: pytest.fail("flew"))
    with pytest.raises(SystemExit) as caught:
        main(["--policies", f"pd,{run}", "--suite", "paper", "--out", str(tmp_path / "out"),
              "--no-progress"])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_user_suite_missing_keys_are_nominal(tmp_path):
    suite = load_suite_file(_write(tmp_path / "mine.json",
                                   {"name": "mine", "episodes": [{"offset_m": 250.0}]}))
    assert suite.name == "mine"
    assert suite.episodes[0] == Conditions(offset_m=250.0)


# --- common random numbers and the runner -------------------------------------------------------
def test_paired_conditions_identical_across_policies(monkeypatch, heldout, learned_run):
    """Every policy's env is reset with the suite's complete dict; the env flies exactly it."""
    seen: dict[str, list[dict]] = {}
    current = [""]
    from chute_env.envs.vector import MarsParachuteVectorEnv

    original = MarsParachuteVectorEnv.reset_at

    def spy(env, index, **kwargs):
        obs = original(env, index, **kwargs)
        seen.setdefault(current[0], []).append(env.conditions[index])
        return obs

    monkeypatch.setattr(MarsParachuteVectorEnv, "reset_at", spy)
    specs = policies.resolve_policies(["pd", "zero", str(learned_run)])
    episodes = heldout.episodes[:6]
    for spec in specs:
        current[0] = spec.name
        runner.run_chunk(spec, list(enumerate(episodes)))
    assert set(seen) == {"pd", "zero", "tiny_ppo"}
    for name, flown in seen.items():
        assert flown == episodes, name


def test_result_depends_only_on_policy_and_conditions(heldout, learned_run):
    """The same episode in different slots, chunks and batch-mates gives the same result."""
    episode = heldout.episodes[5]
    noisy = policies.PolicySpec("pd_noisy", "baseline", "pd",
                              {"navigation_noise": {"position_m": 5.0, "velocity_m_s": 0.3}})
    for token in ("pd", "pid", str(learned_run), noisy):
        spec = token if isinstance(token, policies.PolicySpec) else policies.resolve_policy(token)
        alone = runner.run_chunk(spec, [(0, episode)])[0]
        crowd = [(k, heldout.episodes[k]) for k in range(10)] + [(99, episode)]
        mixed = {r["episode"]: r for r in runner.run_chunk(spec, crowd)}
        assert mixed[99] | {"episode": 0} == alone, spec.name
        assert mixed[5] | {"episode": 0} == alone, spec.name


def test_runner_matches_single_env_and_hand_computed_metrics(heldout):
    """Metrics of the runner against an episode flown and measured by hand on the single env."""
    for k in (0, 3):
        conditions = heldout.episodes[k]
        env, pd = MarsParachuteEnv(), PD()
        obs, _ = env.reset(options=conditions)
        thrusters = conditions.dispersion.apply(env.vehicle).thrusters
        max_thrust_n, isp_s = thrusters.max_thrust_n, thrusters.isp_s
        sq, steps, saturated, impulse = np.zeros(3), 0, 0.0, 0.0
        peak = np.zeros(3)
        y_prev, z_prev = None, None
        while True:
            action, _ = pd.predict(obs)
            s_before = env.state.copy()
            y_prev, z_prev = s_before[12], s_before[13]
            obs, _, terminated, truncated, info = env.step(action)
            deviation = attitude_from_vertical(info["state"]["theta_rad"])
            sq += deviation ** 2
            peak = np.maximum(peak, np.abs(deviation))
            steps += 1
            a = float(np.clip(action[0], -1, 1))
            saturated += 0.1 if abs(a) >= 1.0 else 0.0
            impulse += abs(a * max_thrust_n) * 0.1
            if terminated or truncated:
                break
        y1, z1 = info["state"]["y_m"][2], info["state"]["z_m"][2]
        f = (z_prev - 1000.0) / (z_prev - z1)
        signed = y_prev + f * (y1 - y_prev)
        got = runner.run_chunk(policies.resolve_policy("pd"), [(k, conditions)])[0]
        assert got["miss_distance_m"] == pytest.approx(abs(signed), abs=1e-9)
        assert got["final_offset_m"] == pytest.approx(signed, abs=1e-9)
        assert got["miss_distance_m"] == info["miss_distance_m"]
        assert got["lateral_speed_m_s"] == info["lateral_speed_m_s"]
        assert got["impulse_n_s"] == pytest.approx(impulse, rel=1e-12)
        assert got["fuel_kg"] == pytest.approx(
            impulse / (isp_s * 9.80665), rel=1e-12)
        assert got["saturated_time_s"] == pytest.approx(saturated, abs=1e-9)
        assert got["steps"] == steps and got["descent_time_s"] == pytest.approx(0.1 * steps)
        assert got["success"] == (abs(signed) <= 100.0) and not got["numerical_failure"]
        for b, body in enumerate(BODY_NAMES):
            assert got[f"peak_attitude_{body}_deg"] == pytest.approx(math.degrees(peak[b]))
            assert got[f"rms_attitude_{body}_deg"] == pytest.approx(
                math.degrees(math.sqrt(sq[b] / steps)), rel=1e-12)


def test_stateful_pid_and_noisy_pd_match_single_env(heldout):
    noise = {"position_m": 5.0, "velocity_m_s": 0.3}
    env, pd = MarsParachuteEnv(navigation_noise=noise), PD()
    obs, _ = env.reset(options=heldout.episodes[4])
    while True:
        obs, _, terminated, truncated, info = env.step(pd.predict(obs)[0])
        if terminated or truncated:
            break
    spec = policies.PolicySpec("pd_noisy", "baseline", "pd", {"navigation_noise": noise})
    got = runner.run_chunk(spec, [(k, heldout.episodes[k]) for k in range(8)])[4]
    assert got["miss_distance_m"] == info["miss_distance_m"]

    env, pid = MarsParachuteEnv(), PID()
    obs, _ = env.reset(options=heldout.episodes[2])
    state, start = None, np.array([True])
    while True:
        action, state = pid.predict(obs[None], state=state, episode_start=start)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action[0])
        if terminated or truncated:
            break
    crowd = [(k, heldout.episodes[k]) for k in range(8)]
    got = runner.run_chunk(policies.resolve_policy("pid"), crowd)[2]
    assert got["miss_distance_m"] == info["miss_distance_m"]
    assert got["fuel_kg"] == info["fuel_kg"]


def test_worker_count_invariance(heldout, learned_run):
    specs = policies.resolve_policies(["pd", str(learned_run)])
    one = runner.run_policies(specs, heldout.episodes, workers=1)
    two = runner.run_policies(specs, heldout.episodes, workers=2, chunk_size=5)
    assert one == two
    assert [r["episode"] for r in two[0]] == list(range(len(heldout.episodes)))
    three = runner.run_policies(specs[:1], heldout.episodes[:2], workers=np.int64(1))
    assert three == [one[0][:2]]  # numpy's integers are whole numbers of workers too


@pytest.mark.parametrize("workers", [0, -1, 1.0, True, "2", None, np.float64(2.0)])
def test_run_policies_refuses_a_bad_worker_count(workers):
    with pytest.raises(ValueError, match=r"^workers must be an integer >= 1, got "):
        runner.run_policies(policies.resolve_policies(["pd"]), [{}], workers=workers)


@pytest.mark.slow
def test_ray_backend_matches_local(heldout):
    ray = pytest.importorskip("ray", reason="Ray is not installed: pip install 'chute-env[ray]'")
    specs = policies.resolve_policies(["pd", "zero"])
    episodes = heldout.episodes[:12]
    local = runner.run_policies(specs, episodes, workers=1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = runner.run_policies(specs, episodes, workers=2, backend="ray", chunk_size=4)
    finally:
        ray.shutdown()
    assert remote == local


def test_policy_resolution(learned_run, tmp_path):
    ff = policies.resolve_policy("ff")
    assert ff.env_kwargs == {"observe_wind": True} and ff.target == "ff_pid"
    learned = policies.resolve_policy(str(learned_run))
    assert learned.kind == "learned" and learned.env_kwargs["control_rate_hz"] == 5.0
    assert "randomization" not in learned.env_kwargs and learned.trained_on == "train"
    # the same policy named again is flown once; two policies showing one name are told apart
    assert [s.name for s in policies.resolve_policies(["pd", "PD", " pd", "pd"])] == ["pd"]
    from eval import api

    assert list(api.evaluate(["zero", "ZERO", "zero"], "paper", episodes=1).rows) == ["pd",
                                                                                      "zero"]
    twin = tmp_path / "twin" / learned_run.name
    shutil.copytree(learned_run, twin)
    assert [s.name for s in policies.resolve_policies(
        [str(learned_run), str(learned_run) + "/", str(twin)])] == [
        learned_run.name, f"{learned_run.name}#2"]
    with pytest.raises(ValueError, match="unknown policy"):
        policies.resolve_policy("nonsense")


# --- statistics ---------------------------------------------------------------------------------
def _rows(miss, fuel=None, success=None):
    n = len(miss)
    fuel = fuel if fuel is not None else [1.0] * n
    rows = []
    for i, m in enumerate(miss):
        row = {"episode": i, "miss_distance_m": m, "fuel_kg": fuel[i],
               "impulse_n_s": 2200.0 * fuel[i], "lateral_speed_m_s": -0.5, "saturated_time_s": 0.0,
               "success": m <= 100.0 if success is None else success[i],
               "numerical_failure": False, "timed_out": False}
        for body in BODY_NAMES:
            row[f"peak_attitude_{body}_deg"] = 10.0 + i
            row[f"rms_attitude_{body}_deg"] = 2.0
        rows.append(row)
    return rows


def test_an_episode_cut_off_by_the_time_limit_has_no_miss_and_never_succeeds():
    """A tiny time limit cuts an episode off kilometres up: it is a failure, counted apart, and
    none of its figures enters the miss or propellant statistics or a paired difference."""
    rows = _rows([10.0, 30.0, 4000.0], success=[True, True, True])
    rows[2]["timed_out"] = True
    s = metrics.summarize(rows)
    assert s["successes"] == 2 and s["timed_out"] == 1
    assert s["miss_max_m"] == 30.0 and s["miss_p50_m"] == 20.0
    paired = metrics.paired_differences(_rows([10.0, 30.0, 50.0]), rows)
    assert paired["miss_distance_m"]["episodes"] == 2
    assert paired["success"]["episodes"] == 3
    assert paired["success"]["mean"] == pytest.approx(-1 / 3)  # the cut-off one failed


def test_summary_statistics_by_hand():
    miss = [float(v) for v in range(10, 210, 10)]  # 10, 20, ..., 200: 10 successes of 20
    s = metrics.summarize(_rows(miss))
    assert s["episodes"] == 20 and s["success_rate"] == 0.5
    # Wilson score interval, z = 1.959964: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1+z^2/n)
    z, n, p = 1.959963984540054, 20, 0.5
    centre, half = (p + z * z / (2 * n)), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert s["success_ci95"] == pytest.approx([(centre - half) / (1 + z * z / n),
                                               (centre + half) / (1 + z * z / n)])
    assert s["miss_mean_m"] == pytest.approx(105.0)
    assert s["miss_p50_m"] == pytest.approx(105.0)
    assert s["miss_p95_m"] == pytest.approx(190.5)  # linear: 10 + 0.95 * 19 * 10
    assert s["miss_max_m"] == 200.0
    assert s["miss_cvar10_m"] == pytest.approx(195.0)  # mean of the worst 2
    assert s["payload_excursion_p50_deg"] == pytest.approx(19.5)
    assert s["payload_excursion_p95_deg"] == pytest.approx(10 + 0.95 * 19)
    assert stats.cvar(np.arange(1.0, 101.0)) == pytest.approx(95.5)
    assert stats.cvar(np.array([3.0, 1.0])) == 3.0


def test_paired_differences():
    ref = _rows([50.0, 80.0, 120.0, 300.0])
    same = metrics.paired_differences(ref, ref)
    assert same["miss_distance_m"]["mean"] == 0.0 and same["miss_distance_m"]["ci95"] == [0, 0]
    better = _rows([40.0, 60.0, 90.0, 150.0])
    d = metrics.paired_differences(ref, better, seed=3)
    assert d["miss_distance_m"]["mean"] == pytest.approx(-52.5)
    low, high = d["miss_distance_m"]["ci95"]
    assert low <= -52.5 <= high and high < 0  # all four differences are negative
    assert d["success"]["mean"] == pytest.approx(0.25)
    assert d["miss_distance_m"]["lower_fraction"] == 1.0
    assert metrics.paired_differences(ref, better, seed=3) == d  # seeded
    with pytest.raises(ValueError, match="same episodes"):
        metrics.paired_differences(ref, better[:3])


def test_benchmark_bar_by_hand():
    ref = _rows([50.0, 80.0, 120.0, 300.0])  # the reference lands episodes 0 and 1
    other = _rows([10.0, 20.0, 30.0, 150.0], fuel=[1.05, 1.2, 2.0, 2.0])
    bar = metrics.benchmark_bar(ref, other, winds_m_s=[2.0, -10.0, 14.0, 20.0])
    assert bar["success_wind_le_15_m_s"] == {"value": 1.0, "episodes": 3, "target": ">= 0.9",
                                             "met": True}
    assert bar["success_wind_le_8_m_s"]["episodes"] == 1 and bar["success_wind_le_8_m_s"]["met"]
    assert bar["miss_p50_ratio"]["value"] == pytest.approx(25.0 / 100.0)
    assert bar["payload_excursion_p50_increase_deg"] == {"value": 0.0, "target": "<= 0",
                                                         "met": True}
    fuel = bar["fuel_increase_on_reference_landed"]
    assert fuel["value"] == pytest.approx(0.125) and fuel["episodes"] == 2 and not fuel["met"]
    assert bar["all_met"] is False
    frugal = _rows([10.0, 20.0, 30.0, 150.0], fuel=[1.05, 1.1, 2.0, 2.0])  # +7.5 %
    assert metrics.benchmark_bar(ref, frugal, [2.0, -10.0, 14.0, 20.0])["all_met"] is True
    windy = metrics.benchmark_bar(ref, frugal, [16.0, -18.0, 20.0, 22.0])
    assert windy["success_wind_le_15_m_s"]["met"] is None and windy["all_met"] is None
    with pytest.raises(ValueError, match="same episodes"):
        metrics.benchmark_bar(ref, other[:3], [0.0] * 4)


def _failed(rows, episodes, miss):
    """``rows`` with a numerical failure at ``episodes``: a nonsense miss, and is_success set."""
    for i in episodes:
        rows[i].update(numerical_failure=True, miss_distance_m=miss, success=True,
                       fuel_kg=miss, **{f"peak_attitude_{b}_deg": miss for b in BODY_NAMES})
    return rows


@pytest.mark.parametrize("miss", [math.nan, 1e27])
def test_numerical_failures_counted_apart_never_averaged(miss):
    rows = _failed(_rows([10.0, 20.0, 30.0, 40.0]), [1, 3], miss)
    s = metrics.summarize(rows)
    assert s["episodes"] == 4 and s["numerical_failures"] == 2
    assert s["successes"] == 2 and s["success_rate"] == 0.5  # failures count as failures
    assert s["miss_mean_m"] == 20.0 and s["miss_max_m"] == 30.0 and s["miss_cvar10_m"] == 30.0
    assert s["fuel_mean_kg"] == 1.0 and s["payload_excursion_p95_deg"] <= 12.0
    d = metrics.paired_differences(_rows([50.0, 80.0, 120.0, 300.0]), rows)
    assert d["miss_distance_m"]["episodes"] == 2  # the pairs both flew
    assert d["miss_distance_m"]["mean"] == pytest.approx(-65.0)
    assert d["fuel_kg"]["mean"] == 0.0
    assert d["success"]["episodes"] == 4 and d["success"]["mean"] == 0.0  # +1 and -1
    bar = metrics.benchmark_bar(_rows([50.0, 80.0, 120.0, 300.0]), rows, [0.0] * 4)
    assert bar["success_wind_le_8_m_s"]["value"] == 0.5
    assert bar["miss_p50_ratio"]["value"] == pytest.approx(20.0 / 100.0)
    assert bar["fuel_increase_on_reference_landed"]["episodes"] == 1
    json.dumps([s, d, bar], allow_nan=False)  # no NaN reaches summary.json


def test_all_episodes_failed_gives_no_statistic():
    rows = _failed(_rows([10.0, 20.0]), [0, 1], math.nan)
    s = metrics.summarize(rows)
    assert s["success_rate"] == 0.0 and s["numerical_failures"] == 2
    assert s["miss_p50_m"] is None and s["fuel_mean_kg"] is None
    d = metrics.paired_differences(_rows([10.0, 20.0]), rows)
    assert d["miss_distance_m"]["mean"] is None and d["miss_distance_m"]["episodes"] == 0
    bar = metrics.benchmark_bar(_rows([10.0, 20.0]), rows, [0.0, 0.0])
    assert bar["miss_p50_ratio"]["met"] is None and bar["all_met"] is None
    json.dumps([s, d, bar], allow_nan=False)


# --- end to end ---------------------------------------------------------------------------------
def test_end_to_end_report(tmp_path, learned_run):
    out = tmp_path / "report"
    summary = main(["--policies", f"pid,zero,{learned_run}", "--suite", "paper", "--workers", "1",
                    "--trajectories", "2", "--out", str(out), "--no-progress"])
    names = ["pd", "pid", "zero", "tiny_ppo"]  # the reference is added first
    assert list(summary["policies"]) == names
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    for name in names:
        assert all(key in on_disk["policies"][name] for key in REQUIRED_SUMMARY)
        assert on_disk["policies"][name]["episodes"] == 11
    assert "paired_vs_reference" not in on_disk["policies"]["pd"]
    assert "benchmark_bar" not in on_disk["policies"]["pd"]
    assert on_disk["policies"]["zero"]["benchmark_bar"]["all_met"] is False
    assert on_disk["policies"]["zero"]["fuel_p50_kg"] == 0.0
    assert on_disk["policies"]["tiny_ppo"]["env_kwargs"]["control_rate_hz"] == 5.0
    # trained on the train preset: the 26 m/s wind and the 20 m/s gust lie outside it
    ood = on_disk["policies"]["tiny_ppo"]["distribution"]
    assert (ood["in_distribution"], ood["episodes_outside"], ood["fields"]) == (
        False, 2, {"wind_m_s": 1, "gust.speed_m_s": 1})
    assert on_disk["policies"]["pid"]["distribution"] is None  # a classical law: no marking
    assert on_disk["suite"]["sha256"] == load_suite("paper").sha256
    assert "python -m eval --policies" in on_disk["command"]

    with open(out / "episodes.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == EPISODE_COLUMNS and len(rows) == 44
    pd_rows = [r for r in rows if r["policy"] == "pd"]
    assert [int(r["episode"]) for r in pd_rows] == list(range(11))
    # The PD corrects 100 m in still air within a few metres (the paper: about 1 m).
    assert float(pd_rows[0]["miss_distance_m"]) < 10.0

    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for fragment in ("## Summary", "| pd |", "Paired differences against pd", "dispersion.png",
                     "miss_cdf.png", "fuel_vs_miss.png", "attitude.png", "trajectory_",
                     on_disk["suite"]["sha256"], "python -m eval"):
        assert fragment in md, fragment
    assert "**Warning**" not in md  # the re-flown trajectories match the table
    assert "Benchmark bar against pd" in md
    assert ("| tiny_ppo | train | **out** | 2 of 11 | wind_m_s (1), gust.speed_m_s (1) |"
            in md)
    for table in re.findall(r"(?:^\|.*\|\n)+", md, flags=re.MULTILINE):
        widths = {len(re.split(r"(?<!\\)\|", line)) for line in table.splitlines()}
        assert len(widths) == 1, table  # a literal | in a cell is escaped, headers included
    assert html.count("data:image/png;base64,") >= 6
    assert "<table>" in html and "http://" not in html and "https://" not in html
    assert not list(tmp_path.glob(".report.partial-*"))
    check_output(out, OUTPUT)  # recognised as our own: the next run may replace it

    # suite.json replays the same episodes
    replay = load_suite_file(out / "suite.json")
    assert replay.sha256 == on_disk["suite"]["sha256"]


def test_report_counts_numerical_failures_apart(monkeypatch, tmp_path):
    """Episode 1 fails numerically for every policy (NaN miss, is_success set regardless)."""
    real = runner.run_chunk

    def failing(spec, chunk, record=False):
        rows = real(spec, chunk, record)
        for row in rows:
            if row["episode"] == 1:
                row.update(numerical_failure=True, miss_distance_m=math.nan, success=True)
        return rows

    monkeypatch.setattr(runner, "run_chunk", failing)
    out = tmp_path / "report"
    summary = main(["--policies", "pd,zero", "--suite", "paper", "--workers", "1",
                    "--trajectories", "11", "--out", str(out), "--no-progress"])
    for name in ("pd", "zero"):
        entry = summary["policies"][name]
        assert entry["numerical_failures"] == 1 and entry["successes"] <= 10
        assert math.isfinite(entry["miss_mean_m"]) and math.isfinite(entry["miss_max_m"])
    paired = summary["policies"]["zero"]["paired_vs_reference"]
    assert paired["miss_distance_m"]["episodes"] == 10 and paired["success"]["episodes"] == 11
    assert "NaN" not in (out / "summary.json").read_text()
    md = (out / "report.md").read_text()
    assert "Numerical failures: pd 1, zero 1" in md
    assert "trajectory_1.png" not in md  # a failed episode is never plotted


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["--help"])
    assert caught.value.code == 0
    text = capsys.readouterr().out
    for option in ("--policies", "--suite", "--episodes", "--seed", "--workers", "--backend",
                   "--ray-address", "--reference", "--trajectories", "--out", "--no-report",
                   "--no-progress", "train-heldout", "preset:NAME", "draw:NAME"):
        assert option in text, option


def test_preset_suite_and_episode_subset(tmp_path):
    suite = load_suite("preset:train", episodes=3, seed=7_000_000)
    env = MarsParachuteEnv(randomization="train")
    _, info = env.reset(seed=7_000_001)
    assert suite.episodes[1] == Conditions.from_dict(info["conditions"])
    head = load_suite("train-heldout", 5)
    assert head.episodes == load_suite("train-heldout").episodes[:5]
    with pytest.raises(SuiteError, match="needs --episodes"):
        load_suite("preset:stress")


def test_draw_suite_is_a_named_suites_definition_from_another_seed():
    """draw:NAME: episode i is what the suite's randomization i % n draws at base seed + i, with
    the suite's env settings; ood alternates its two randomizations as the frozen suite does."""
    stress = load_suite("draw:stress", episodes=3, seed=10_000_000)
    assert stress.episodes == load_suite("preset:stress", episodes=3, seed=10_000_000).episodes
    env = MarsParachuteEnv(randomization="stress")
    _, info = env.reset(seed=10_000_002)
    assert stress.episodes[2] == Conditions.from_dict(info["conditions"])
    ood = load_suite("draw:ood", episodes=6, seed=10_000_000)
    assert ood.source == "draw:ood" and len(ood.episodes) == 6
    assert all(abs(c.wind_m_s) >= 15.0 for c in ood.episodes[0::2])
    assert all(abs(c.offset_m) >= 900.0 for c in ood.episodes[1::2])
    assert [label.split(":")[0] for label in ood.labels] == ["ood-wind", "ood-offset"] * 3
    assert load_suite("draw:flight-heldout", episodes=2, seed=10_000_000).env == \
        DRAWN_SUITES["flight-heldout"].env != {}
    records, entry = api.oracle_results(ood)  # drawn on demand: no frozen identity
    assert records is None and "draw:NAME suite has no frozen identity" in entry["note"]


@pytest.mark.parametrize("token, seed, episodes", [
    ("draw:stress", 4_000_000, 500),  # the frozen suite itself
    ("draw:stress", 3_999_990, 11),  # its first episode
    ("preset:stress", 4_000_499, 1),  # its last one
    ("preset:train", 1_999_000, 5_000),  # around the whole of train-heldout
    ("draw:ood", 5_000_499, 1),
    ("preset:flight", 6_000_500, 10),
    ("preset:train", 6_000_000, 5),  # flight-heldout's weather, without its thrusters
    ("draw:flight-heldout", 2_000_000, 5)])
def test_an_ad_hoc_suite_never_redraws_a_frozen_one(token, seed, episodes):
    name = next(n for n, s in DRAWN_SUITES.items() if s.base_seed <= seed + episodes - 1
                and seed <= s.base_seed + s.count - 1)
    with pytest.raises(SuiteError, match=f"redraws episodes of the frozen suite {name} .*"
                                         f"fly --suite {name}, or validation episodes"):
        load_suite(token, episodes, seed)


@pytest.mark.parametrize("episodes, seed, field", [
    (0, 10_000_000, "episodes"), (2.5, 10_000_000, "episodes"), (10**9, 10_000_000, "episodes"),
    (True, 10_000_000, "episodes"), (3, -1, "base seed"), (3, 1.5e7, "base seed"),
    (3, "10000000", "base seed"), (3, None, "base seed")])
def test_an_ad_hoc_suite_refuses_counts_and_seeds_that_are_not_whole(episodes, seed, field):
    with pytest.raises(SuiteError, match=f"suite's {field} must be a whole number"):
        load_suite("draw:ood", episodes, seed)


def test_an_ad_hoc_suite_from_a_training_seed_is_flown_with_a_note(tmp_path, capsys):
    summary = main(["--policies", "pd", "--suite", "draw:ood", "--episodes", "2", "--workers",
                    "1", "--no-report", "--no-progress", "--out", str(tmp_path / "o")])
    assert "note: draw:ood is drawn from base seed 0; seeds below 2,000,000 may coincide with " \
        "training" in capsys.readouterr().err
    assert summary["oracle"]["command"] == "python -m eval.oracle --suite suite.json --shipped"
    assert len(load_suite("draw:ood", np.int64(2), np.int64(10_000_000)).episodes) == 2


def test_an_ad_hoc_suite_beside_a_frozen_one_is_flown():
    """Right after a frozen suite's seeds, or on its seeds with another randomization."""
    assert len(load_suite("draw:stress", 5, 4_000_500).episodes) == 5
    assert len(load_suite("preset:stress", 5, 3_999_995).episodes) == 5
    assert len(load_suite("preset:train", 5, 3_000_000).episodes) == 5  # nominal caps train


def test_suite_rejects_what_the_env_cannot_fly(tmp_path):
    path = _write(tmp_path / "shear.json", [{}, {"shear_m_s_per_km": 12.0}])
    with pytest.raises(SuiteError) as caught:
        load_suite_file(path)
    assert (caught.value.index, caught.value.key) == (1, "shear_m_s_per_km")
    for name in SUITE_NAMES:  # every shipped episode can be flown
        for c in load_suite(name).episodes:
            c.wind_field(1000.0).build(None, 500.0, 6500.0)


def test_api_evaluate_returns_what_the_command_writes(tmp_path):
    from eval import api

    summary = main(["--policies", "zero", "--suite", "train-heldout", "--episodes", "3",
                    "--workers", "1", "--no-report", "--no-progress", "--out",
                    str(tmp_path / "out")])
    result = api.evaluate(["zero"], "train-heldout", episodes=3)
    assert [s.name for s in result.specs] == ["pd", "zero"] and result.reference == "pd"
    assert result.summary["policies"] == summary["policies"]
    assert [r["episode"] for r in result.rows["zero"]] == [0, 1, 2]
    assert result.timing["episodes"] == 6 and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_suite_file_cannot_take_a_frozen_suites_name(tmp_path):
    from eval.suites import SuiteError, load_suite

    other = tmp_path / "mine.json"
    other.write_text(json.dumps({"name": "paper", "episodes": [{"offset_m": 5.0}]}))
    with pytest.raises(SuiteError, match="its name 'paper' is a frozen suite's"):
        load_suite(str(other))
    # the first episodes of the frozen suite, as an evaluation's suite.json writes them, replay
    frozen = load_suite("paper")
    head = tmp_path / "head.json"
    head.write_text(json.dumps({**frozen.head(2).to_json(), "sha256": None}))
    assert load_suite(str(head)).episodes == frozen.episodes[:2]


@pytest.mark.parametrize("name", ["../../x", "a/b", ".hidden", "", "x" * 101, 7, None, "a b"])
def test_a_suite_name_that_is_not_a_file_name_is_refused(name, tmp_path):
    from eval.suites import SuiteError, load_suite

    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": name, "episodes": [{"offset_m": 5.0}]}))
    with pytest.raises(SuiteError, match="'name' must be"):
        load_suite(str(path))


def test_deeply_nested_json_is_a_one_line_refusal(tmp_path, capsys):
    from eval.commandline import parse_json
    from eval.suites import SuiteError, load_suite

    deep = "[" * 200000 + "]" * 200000
    with pytest.raises(ValueError, match="nested too deeply"):
        parse_json(deep)
    path = tmp_path / "deep.json"
    path.write_text(deep)
    with pytest.raises(SuiteError, match="nested too deeply"):
        load_suite(str(path))
    with pytest.raises(SystemExit) as exit_:
        main(["--policies", "pd", "--suite", str(path), "--out", str(tmp_path / "x"),
              "--no-progress"])
    assert exit_.value.code == 2 and "Traceback" not in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["--policies", "pd", "--suite", "paper", "--powered-descent", deep,
              "--out", str(tmp_path / "x"), "--no-progress"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "nested too deeply" in err and len(err) < 400


def test_a_key_given_twice_is_refused(tmp_path, capsys):
    from eval.suites import SuiteError, load_suite

    path = tmp_path / "twice.json"
    path.write_text('{"name": "mine", "episodes": [{"offset_m": 5.0, "offset_m": 900.0}]}')
    with pytest.raises(SuiteError, match=r"duplicate key\(s\) \['offset_m'\]"):
        load_suite(str(path))
    with pytest.raises(SystemExit) as exit_:
        main(["--policies", "pd", "--suite", "paper", "--out", str(tmp_path / "x"),
              "--powered-descent", '{"max_tilt_deg": 10, "max_tilt_deg": 30}', "--no-progress"])
    assert exit_.value.code == 2 and "duplicate key" in capsys.readouterr().err


@pytest.mark.parametrize("changes, match", [
    ({"suite": [{"offset_m": 1.0}]}, "suite must be a suite name"),
    ({"episodes": 2.5}, "episodes must be a whole number"),
    ({"episodes": True}, "episodes must be a whole number"),
    ({"episodes": 0}, "episodes must be >= 1"),
    ({"seed": -1}, "seed must be >= 0"),
    ({"workers": "2"}, "workers must be a whole number"),
    ({"backend": "dask"}, "backend must be one of"),
    ({"descent": {"max_tilt_deg": -3}}, "powered_descent.max_tilt_deg"),
    ({"workers": 10**6}, r"workers must be in \[1, \d+\] \(local: at most 4 per CPU\), got "
                         "1000000"),
    ({"workers": 0}, r"workers must be in \[1, \d+\]"),
    ({"workers": 2.0}, r"workers must be a whole number in \[1, \d+\]"),
    ({"ray_address": "localhost:1"}, "ray_address needs backend ray, got backend 'local'"),
    ({"ray_address": 6379}, r"ray_address must be a Ray address \(a string, host:port\) or "
                            "None, got int"),
    ({"unguided": 1}, "unguided must be True or False, got 1"),
    ({"unguided": "no"}, "unguided must be True or False, got 'no'"),
    ({"command": ["python", "-m", "eval"]}, "command must be a string or None, got list"),
])
def test_the_api_refuses_what_the_cli_refuses(changes, match):
    from eval import api

    kwargs = {"suite": "paper", "episodes": 1, **changes}
    with pytest.raises(ValueError, match=match):
        api.evaluate(["pd"], **kwargs)


def test_the_api_and_the_cli_share_one_workers_rule(tmp_path, refused):
    """The local cap and the Ray address: evaluate() refuses what python -m eval refuses, in
    the same words (its argument names for the options')."""
    from eval import api

    cap = api.LOCAL_WORKERS_PER_CPU * (os.cpu_count() or 1)
    base = ["--policies", "pd", "--suite", "paper", "--episodes", "1", "--no-progress",
            "--out", str(tmp_path / "o")]
    err = refused(main, [*base, "--workers", str(cap + 1)])
    assert f"--workers must be in [1, {cap}] (local: at most 4 per CPU), got {cap + 1}" in err
    with pytest.raises(ValueError, match=re.escape(f"workers must be in [1, {cap}]")):
        api.evaluate(["pd"], "paper", episodes=1, workers=cap + 1)
    err = refused(main, [*base, "--workers", "1", "--ray-address", "localhost:1"])
    assert "--ray-address needs --backend ray, got --backend 'local'" in err
    assert not (tmp_path / "o").exists()


def test_a_suite_files_unknown_top_level_key_is_refused_naming_it(tmp_path, refused):
    """A misspelt "env" would fly the suite with the default settings: refused, naming the key
    and the allowed ones; every key a suite file (Suite.to_json) writes is read."""
    from eval.suites import SUITE_KEYS, SuiteError, load_suite

    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "mine", "evn": {"thrusters": "pulsed"},
                                "episodes": [{"offset_m": 300.0}]}))
    with pytest.raises(SuiteError, match=r"unknown key 'evn' in the suite object; allowed: "
                                         r"\['name', 'version', .*'env'") as caught:
        load_suite(str(path))
    assert caught.value.key == "evn"
    err = refused(main, ["--policies", "pd", "--suite", str(path), "--no-progress",
                         "--out", str(tmp_path / "o")])
    assert "unknown key 'evn'" in err and not (tmp_path / "o").exists()
    written = load_suite("paper").to_json()
    assert set(written) == set(SUITE_KEYS)
    path.write_text(json.dumps({**written, "name": "mine", "version": 99}))
    assert load_suite(str(path)).version == 99  # a user file's own revision: any integer


@pytest.mark.parametrize("text, match", [
    ('[{"offset_m": 1%s}]' % ("0" * 400), "offset_m must be a number"),
    ('{"name": "x", "env": {"randomization": "stress"}, "episodes": [{}]}',
     "must not set 'randomization'"),
])
def test_suite_files_with_numbers_or_settings_out_of_reach_are_refused(text, match, tmp_path):
    from eval.suites import SuiteError, load_suite

    path = tmp_path / "s.json"
    path.write_text(text)
    with pytest.raises(SuiteError, match=match):
        load_suite(str(path))


def test_a_reference_that_burns_nothing_leaves_the_fuel_ratio_undefined():
    """With zero as the reference the propellant increase has no denominator: None, not inf."""
    result = api.evaluate(["zero", "pid"], "nominal", episodes=4, reference="zero", workers=1)
    bar = result.summary["policies"]["pid"]["benchmark_bar"]
    fuel = next(v for k, v in _walk(bar) if k == "fuel_increase_on_reference_landed")
    assert fuel["value"] is None and fuel["met"] is None


def _walk(tree):
    """(key, value) of every dict in a nested summary."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield key, value
            yield from _walk(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from _walk(value)


@pytest.mark.parametrize("kwargs, field", [
    ({"policies": None}, "policies"), ({"policies": "pid"}, "policies"),
    ({"policies": ["zero"], "progress": 5}, "progress"),
    ({"policies": ["zero"], "progress": "x"}, "progress")])
def test_the_api_checks_its_policies_and_progress_before_flying(kwargs, field):
    with pytest.raises(ValueError, match=field):
        api.evaluate(suite="nominal", episodes=1, **kwargs)
