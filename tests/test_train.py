"""Training pipeline: tiny-budget runs, load-and-predict, resume, config validation."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import chute_env  # noqa: F401
from agents.catalogue import learned_configurations
from agents.learned import LearnedAgent, RunFolderError, pretrained
from agents.run_config import ConfigError, parse_config
from chute_env.envs.mars_parachute import BODY_NAMES
from chute_env.envs.sb3 import NativeVecEnv, WideActionVecEnv
from chute_env.envs.vector import MarsParachuteVectorEnv
from eval.commandline import write_checksums
from eval.runner import fly
from train import run as train_run
from train.checkpoints import find_checkpoints, save_checkpoint
from train.cli import main
from train.config import load_config
from train.run import summarize

TINY = ["--set", "env.num_envs=2", "--set", "algorithm.batch_size=64",
        "--set", "training.eval_freq=256", "--set", "training.eval_episodes=2",
        "--set", "training.checkpoint_freq=256", "--no-progress"]
TINY_ALGO = {"ppo": ["--set", "algorithm.n_steps=128"],
             "sac": ["--set", "algorithm.learning_starts=64",
                     "--set", "algorithm.buffer_size=2000"]}
TINY_ALGO["recurrent_ppo"] = TINY_ALGO["ppo"]
TINY_ALGO["tqc"] = TINY_ALGO["sac"]


def _rewrite_config(out: Path, text: str) -> None:
    """A run folder's config.yaml replaced, with run.json recording it (as if trained so): the
    checks of a folder's parts behind the unedited-config check."""
    import hashlib

    (out / "config.yaml").write_text(text)
    record = json.loads((out / "run.json").read_text())
    record["config_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    (out / "run.json").write_text(json.dumps(record))


def tiny_run(tmp_path: Path, algo: str, timesteps: int = 512, seed: int = 0,
             extra: list[str] | None = None) -> Path:
    out = tmp_path / f"{algo}_{seed}"
    main(["--algo", algo, "--seed", str(seed), "--timesteps", str(timesteps), "--out", str(out),
          *TINY, *TINY_ALGO[algo], *(extra or [])])
    return out


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_train_then_load_then_predict(tmp_path, algo):
    out = tiny_run(tmp_path, algo)
    for name in ("config.yaml", "run.json", "evaluations.csv", "best_model.zip",
                 "best_vecnormalize.pkl", "final_model.zip", "vecnormalize.pkl",
                 "learning_curve.png", "monitor.monitor.csv"):
        assert (out / name).exists(), name
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["model_256_steps",
                                                                       "model_512_steps"]
    assert list((out / "tensorboard").rglob("events.out.tfevents.*"))
    run = json.loads((out / "run.json").read_text())
    assert run["seed"] == 0 and run["timesteps_done"] == 512
    assert run["packages"]["stable-baselines3"] and "python -m train" in run["command"]
    assert 0 < run["env_time_share"] < 1 and run["env_steps_per_s"] > 0
    rows = list(csv.DictReader(open(out / "evaluations.csv")))
    assert [int(r["timesteps"]) for r in rows] == [256, 512]
    # config.yaml holds the config's policy_kwargs, not what SB3 adds to them (SAC: use_sde)
    recorded = yaml.safe_load((out / "config.yaml").read_text())["algorithm"]
    assert recorded["policy_kwargs"] == load_config(f"{algo}.yaml").algorithm["policy_kwargs"]

    agent = LearnedAgent(out)
    env = gym.make("MarsParachute-v0", **agent.env_kwargs)
    obs, _ = env.reset(seed=3)
    action, state = agent.predict(obs)
    assert action.shape == (1,) and state is None and -1 <= action[0] <= 1
    batch, _ = agent.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1)
    # normalised alike; torch's CPU matmul does not promise the same rounding for every batch
    # shape (rows of one batch can differ in the last bit), so the actions agree to 1e-6
    np.testing.assert_array_equal(agent.normalizer.normalize_obs(np.stack([obs, obs]))[0],
                                  agent.normalizer.normalize_obs(obs))
    np.testing.assert_allclose(batch[0], action, rtol=1e-6, atol=1e-7)
    bound = agent.config["training"]["action_bound"]
    assert agent.model.action_space.high[0] == pytest.approx(bound)
    assert bound == (1.25 if algo == "sac" else 1.0)  # the shipped YAMLs


def test_wide_action_bound_saturates_like_full_thrust():
    wide = WideActionVecEnv(NativeVecEnv(2, seed=5), 1.25)
    plain = NativeVecEnv(2, seed=5)
    assert wide.action_space.high[0] == np.float32(1.25) and wide.num_envs == 2
    np.testing.assert_array_equal(wide.reset(), plain.reset())
    for action in ([[1.2], [-1.25]], [[0.3], [-0.7]]):
        wide_obs, wide_reward, _, _ = wide.step(np.array(action, dtype=np.float32))
        clipped = np.clip(np.array(action, dtype=np.float32), -1, 1)
        plain_obs, plain_reward, _, _ = plain.step(clipped)
        np.testing.assert_array_equal(wide_obs, plain_obs)
        np.testing.assert_array_equal(wide_reward, plain_reward)
    with pytest.raises(ValueError, match=r"action bound must be a number in \[1, 2\]"):
        WideActionVecEnv(plain, 0.9)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_same_seed_same_first_evaluation(tmp_path, algo):
    first = tiny_run(tmp_path / "a", algo, timesteps=256)
    second = tiny_run(tmp_path / "b", algo, timesteps=256)
    rows = [list(csv.DictReader(open(out / "evaluations.csv")))[0] for out in (first, second)]
    assert rows[0] == rows[1]


def test_resume_from_checkpoint(tmp_path, capsys):
    out = tiny_run(tmp_path, "ppo", timesteps=512)
    # the 512-step checkpoint lost its normalisation statistics: resume falls back to 256
    (out / "checkpoints" / "model_512_steps" / "vecnormalize.pkl").unlink()
    first_wall = json.loads((out / "run.json").read_text())["wall_s"]
    capsys.readouterr()
    main(["--algo", "ppo", "--timesteps", "768", "--out", str(out), "--resume", "--no-progress"])
    assert "resuming from model_256_steps" in capsys.readouterr().err
    run = json.loads((out / "run.json").read_text())
    assert run["timesteps_done"] == 768 and run["seed"] == 0
    assert run["resumed_from"] == [256]
    # the new budget is applied for real, and recorded
    assert load_config(out / "config.yaml").training.total_timesteps == 768
    assert run["wall_s"] > first_wall  # timing summed over the sessions
    assert (out / "monitor_resume1.monitor.csv").exists()
    rows = list(csv.DictReader(open(out / "evaluations.csv")))
    assert [int(r["timesteps"]) for r in rows][-1] == 768


class _Interrupted:
    """A model whose save is interrupted while it writes the normalisation statistics."""

    num_timesteps = 768

    def save(self, path):
        Path(path).write_bytes(b"model")

    def get_vec_normalize_env(self):
        return self

    def save_replay_buffer(self, path):
        raise KeyboardInterrupt


def _fake_checkpoint(out: Path, name: str, files=("model.zip", "vecnormalize.pkl")) -> None:
    folder = out / "checkpoints" / name
    folder.mkdir(parents=True)
    for file in files:
        (folder / file).write_bytes(b"x")
    write_checksums(folder)


def test_interrupted_save_never_becomes_a_checkpoint(tmp_path):
    _fake_checkpoint(tmp_path, "model_512_steps")
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(_Interrupted(), tmp_path, "sac")
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["model_512_steps"]
    # what a killed process leaves: a partial folder, a checkpoint without its statistics
    _fake_checkpoint(tmp_path, ".partial-model_1024_steps-abc", ("model.zip",))
    _fake_checkpoint(tmp_path, "model_768_steps", ("model.zip",))
    complete, incomplete = find_checkpoints(tmp_path, "ppo")
    assert [c.steps for c in complete] == [512]
    assert [c.path.name for c in incomplete] == [".partial-model_1024_steps-abc",
                                                 "model_768_steps"]
    assert find_checkpoints(tmp_path, "sac")[0] == []  # SAC's also need the replay buffer


def test_resume_takes_the_newest_complete_checkpoint_and_says_so(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.yaml").write_text(yaml.safe_dump(load_config("ppo.yaml").to_dict()))
    (out / "run.json").write_text(json.dumps({"command": "python -m train --algo ppo",
                                              "seed": 4}))
    _fake_checkpoint(out, "model_256_steps")
    _fake_checkpoint(out, "model_512_steps", ("model.zip",))
    _fake_checkpoint(out, ".partial-model_768_steps-abc")
    chosen = {}

    def train(config, seed, out, checkpoint, **_):
        chosen.update(seed=seed, checkpoint=checkpoint)

    monkeypatch.setattr(train_run, "train", train)
    main(["--algo", "ppo", "--out", str(out), "--resume", "--no-progress"])
    assert chosen["seed"] == 4 and chosen["checkpoint"].steps == 256
    err = capsys.readouterr().err
    assert "resuming from model_256_steps" in err
    assert ".partial-model_768_steps-abc" in err and "model_512_steps" in err
    shutil.rmtree(out / "checkpoints" / "model_256_steps")
    with pytest.raises(SystemExit) as caught:
        main(["--algo", "ppo", "--out", str(out), "--resume", "--no-progress"])
    assert caught.value.code == 2
    assert "no complete checkpoint" in capsys.readouterr().err


def test_resume_at_the_budget_finishes_below_it_is_refused(tmp_path, capsys):
    out = tiny_run(tmp_path, "ppo", timesteps=256)
    (out / "best_model.zip").unlink()  # the session ends with an evaluation of its own
    main(["--algo", "ppo", "--timesteps", "256", "--out", str(out), "--resume", "--no-progress"])
    assert (out / "best_model.zip").is_file()
    assert json.loads((out / "run.json").read_text())["resumed_from"] == [256]
    # 128 steps train one whole rollout, 2 envs x 128 = 256: the run is at that budget
    main(["--algo", "ppo", "--timesteps", "128", "--out", str(out), "--resume", "--no-progress"])
    err = capsys.readouterr().err
    assert "training.total_timesteps = 128 trains 256 steps" in err
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps_planned"] == 256 and record["timesteps_configured"] == 128
    assert record["resumed_from"] == [256, 256]
    longer = tiny_run(tmp_path, "ppo", timesteps=512, seed=1)  # checkpoints at 256 and 512
    with pytest.raises(SystemExit) as caught:
        main(["--algo", "ppo", "--timesteps", "256", "--out", str(longer), "--resume"])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and "training.total_timesteps must train at least 512" in err


def test_resume_sac_restores_replay_buffer(tmp_path):
    out = tiny_run(tmp_path, "sac", timesteps=256)
    assert (out / "checkpoints" / "model_256_steps" / "replay_buffer.pkl").is_file()
    main(["--algo", "sac", "--seed", "0", "--timesteps", "384", "--out", str(out), "--resume",
          *TINY, *TINY_ALGO["sac"]])
    assert json.loads((out / "run.json").read_text())["timesteps_done"] == 384


def test_training_evaluation_leaves_numerical_failures_out():
    def episode(miss, failed=False):  # a row of eval.runner.fly
        row = {"return": 1.0, "success": True, "miss_distance_m": miss, "fuel_kg": 1.0,
               "impulse_n_s": 2200.0, "lateral_speed_m_s": 0.0, "saturated_time_s": 0.0,
               "numerical_failure": failed, "timed_out": False}
        for body in BODY_NAMES:
            row[f"peak_attitude_{body}_deg"] = row[f"rms_attitude_{body}_deg"] = 5.0
        return row

    s = summarize([episode(10.0), episode(30.0), episode(1e27, failed=True)])
    assert s["success_rate"] == pytest.approx(2 / 3) and s["miss_p50_m"] == 20.0
    assert s["miss_p95_m"] == pytest.approx(29.0)
    s = summarize([episode(float("nan"), failed=True)])
    assert s["success_rate"] == 0.0 and s["miss_p50_m"] is None


def test_training_evaluation_flies_the_seeds_episodes():
    """Slot i of the evaluation's vector env flies the episodes of a single env seeded
    eval_seed + i: with no more episodes than slots, the first of each (the same figures)."""
    from agents.catalogue import make_baseline

    env_kwargs = load_config("ppo.yaml").env_kwargs()
    pd, seed, episodes = make_baseline("pd"), 1_000_000, 3
    rows = train_run.run_episodes(pd, env_kwargs, episodes, seed)
    single = []
    for i in range(episodes):
        env = gym.make("MarsParachute-v0", **env_kwargs)
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(pd.predict(obs)[0])
            total += reward
            done = terminated or truncated
        single.append((info["miss_distance_m"], info["fuel_kg"], info["payload_excursion_deg"],
                       bool(info["is_success"]), total))
    flown = [(r["miss_distance_m"], r["fuel_kg"], r["peak_attitude_payload_deg"], r["success"],
              r["return"]) for r in rows]
    assert sorted(flown) == sorted(single)
    figures = summarize(rows)
    assert figures["mean_reward"] == pytest.approx(np.mean([e[4] for e in single]), rel=1e-12)
    assert figures["miss_p50_m"] == np.median([e[0] for e in single])
    assert figures["success_rate"] == np.mean([e[3] for e in single])


@pytest.mark.parametrize("raw, message", [
    ({"algo": "ppo", "env": {"bogus": 1}}, "env.bogus"),
    ({"algo": "ppo", "training": {"total_timesteps": "many"}}, "training.total_timesteps"),
    ({"algo": "ppo", "algorithm": {"learning_rat": 1.0e-4}}, "algorithm.learning_rat"),
    ({"algo": "ppo", "algorithm": {"n_steps": 12.5}}, "algorithm.n_steps"),
    ({"algo": "sac", "algorithm": {"batch_size": "256"}}, "algorithm.batch_size"),
    ({"algo": "ppo", "env": {"randomization": "windy"}}, "randomization"),
    ({"algo": "ppo", "env": {"reward_weights": {"mis": 1.0}}}, "reward_weights"),
    ({"algo": "sac", "training": {"action_bound": 0.5}}, "training.action_bound"),
    ({"algo": "dqn"}, "algo"),
    ({"algo": "ppo", "extras": {}}, "extras"),
])
def test_config_validation_names_the_key(raw, message):
    with pytest.raises(ConfigError, match=message):
        parse_config(raw)


@pytest.mark.parametrize("key, text, number", [
    ("algorithm.learning_rate", "3e-4", 3e-4), ("env.control_rate_hz", "1e1", 10.0),
    ("training.total_timesteps", "2e5", 200_000), ("algorithm.ent_coef", "1e-2", 0.01),
    ("algorithm.learning_rate", "12345678e-12", 1.2345678e-5),
    ("algorithm.gamma", "99999999e-8", 0.99999999),
    ("algorithm.target_kl", "1e-2", 0.01)])  # a parameter whose default is None
def test_yaml_scientific_float_pitfall_is_caught_and_its_spelling_loads(tmp_path, key, text,
                                                                        number):
    section, name = key.split(".")
    path = tmp_path / "bad.yaml"
    path.write_text(f"algo: ppo\n{section}:\n  {name}: {text}\n")  # PyYAML: a string
    with pytest.raises(ConfigError, match=f"'{key}': YAML reads '{text}' as text, not a number; "
                                          "write ") as bad:
        load_config(path)
    written = str(bad.value).rsplit("write ", 1)[1]
    path.write_text(f"algo: ppo\n{section}:\n  {name}: {written}\n")
    config = load_config(path)
    loaded = (config.algorithm[name] if section == "algorithm"
              else getattr(getattr(config, section), name))
    assert loaded == number  # the spelling reads back as the very number, not rounded


@pytest.mark.parametrize("raw, message", [
    ({"env": {"reward_weights": {"miss": "1e-3"}}}, "'env.reward_weights.miss': YAML reads "
                                                    "'1e-3' as text, not a number; write 0.001"),
    ({"algorithm": {"policy_kwargs": {"net_arch": ["1e2", 64]}}},
     r"'algorithm.policy_kwargs.net_arch\[0\]': .* write 100$"),
    ({"training": {"total_timesteps": "inf"}}, "'inf' as text, not a number; every number here "
                                               "must be finite"),
    ({"training": {"total_timesteps": "1e400"}}, "must be finite"),
    ({"algorithm": {"gamma": "nan"}}, "must be finite"),
    ({"algorithm": {"policy_kwargs": {"log_std_init": math.nan}}},
     r"^'algorithm.policy_kwargs.log_std_init' must be a finite number, got nan$"),
    ({"algorithm": {"policy_kwargs": {"net_arch": [64, math.inf]}}},
     r"^'algorithm.policy_kwargs.net_arch\[1\]' must be a finite number, got inf$"),
    ({"env": {"vehicle": {"thrusters": {"isp_s": -math.inf}}}},
     r"^'env.vehicle.thrusters.isp_s' must be a finite number, got -inf$"),
    ({"algorithm": {"learning_rate": math.nan}},
     r"^'algorithm.learning_rate' must be a finite number, got nan$")])
def test_number_text_is_refused_anywhere_in_a_config(raw, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({"algo": "ppo", **raw})


@pytest.mark.parametrize("text, read", [("1:30", "90"), ("1:0", "60"), ("-2:00", "-120"),
                                        ("1:30.5", "90.5")])
def test_a_base_60_number_is_refused_saying_what_yaml_reads(tmp_path, text, read):
    """YAML 1.1 reads 1:30 as 90: a config says so instead of training at 90 Hz."""
    path = tmp_path / "sexagesimal.yaml"
    path.write_text(f"algo: ppo\nenv:\n  control_rate_hz: {text}\n")
    with pytest.raises(ConfigError, match=re.escape(f"YAML reads {text!r} as a base-60 number "
                                                    f"({read}); write {read} or quote it")):
        load_config(path)
    path.write_text(f"algo: ppo\nenv:\n  randomization: '{text}'\n")  # quoted: text
    with pytest.raises(ConfigError, match="randomization"):
        load_config(path)


@pytest.mark.parametrize("setting, allowed", [
    ("training.total_timesteps=100000000000", r"\[1, 10000000000\]"),
    ("training.eval_episodes=1000000000", r"\[1, 100000\]"),
    ("training.torch_threads=1000", r"\[1, 256\]")])
def test_budgets_beyond_any_run_are_refused(setting, allowed):
    """Days of training, an evaluation without end, a thread pool torch aborts on: refused
    with the range before anything is built."""
    with pytest.raises(ConfigError, match=f"{setting.split('=')[0].split('.')[1]} must be in "
                                          f"{allowed}"):
        load_config("ppo.yaml", [setting])


def test_a_number_spelled_out_of_range_names_the_range():
    with pytest.raises(ConfigError, match="write -1000000$"):
        load_config("ppo.yaml", ["training.total_timesteps=-1e6"])
    with pytest.raises(ConfigError,
                       match=r"total_timesteps must be in \[1, 10000000000\], got -1000000$"):
        load_config("ppo.yaml", ["training.total_timesteps=-1000000"])
    with pytest.raises(ConfigError, match=r"eval_seed must be in \[0, 4294967295\], got "):
        load_config("ppo.yaml", ["training.eval_seed=10000000000"])


@pytest.mark.parametrize("algo, key, value, accepted", [
    ("ppo", "target_kl", None, True), ("ppo", "target_kl", 0.02, True),
    ("ppo", "target_kl", "abc", False),  # float | None: SB3 would fail mid-training
    ("sac", "ent_coef", 0.001, True), ("sac", "ent_coef", "auto_0.1", True),  # str | float
    ("sac", "ent_coef", [1], False), ("ppo", "ent_coef", "auto", False),  # PPO's: float
    ("ppo", "learning_rate", True, False)])
def test_algorithm_settings_take_the_types_sb3_annotates(algo, key, value, accepted):
    raw = {"algo": algo, "algorithm": {key: value}}
    if accepted:
        assert parse_config(raw).algorithm[key] == value
    else:
        with pytest.raises(ConfigError, match=f"'algorithm.{key}' must be of type "):
            parse_config(raw)


@pytest.mark.parametrize("text, place", [
    ("algo: ppo\ntraining:\n  total_timesteps: [1\n", "line 4, column 1: expected ',' or ']'"),
    ("algo: ppo\n\tenv: {}\n", "line 2, column 1: found character '\\t'"),
    ("algo: ppo\nenv: *x\n", "line 2, column 6: a config may not use aliases (*name)"),
    ("a: &a [1, 1]\nb: &b [*a, *a]\nc: [*b, *b]\nalgo: ppo\n",  # an alias bomb's first rungs
     "line 2, column 8: a config may not use aliases (*name)"),
    ("algo: ppo\ntraining:\n  total_timesteps: 5\n  total_timesteps: 6\n",
     "line 4, column 3: the key 'total_timesteps' is given twice"),
    ("algo: ppo\nalgo: sac\n", "line 2, column 1: the key 'algo' is given twice"),
    ("algo: ppo\ntraining:\n  total_timesteps: !!int 1e9\n",
     "a tagged value cannot be built (invalid literal for int() with base 10: '1e9')"),
    ("algo: ppo\nalgorithm:\n  learning_rate: !!float abc\n", "a tagged value cannot be built"),
    ("algo: ppo\nx: " + "[" * 20000 + "\n", "nested too deeply")])
def test_a_yaml_error_is_one_line_naming_the_place(tmp_path, text, place):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as bad:
        load_config(path)
    assert str(bad.value).startswith(f"config {path} is not valid YAML: ")
    assert "\n" not in str(bad.value) and place in str(bad.value)


def test_a_yaml_error_in_a_set_value_is_one_line():
    with pytest.raises(ConfigError) as bad:
        load_config("ppo.yaml", ["env.num_envs=[1"])
    assert str(bad.value) == (
        "--set env.num_envs=[1: the value is not valid YAML: line 1, column 3: expected ',' or "
        "']', but got '<stream end>' (while parsing a flow sequence that began at line 1, column "
        "1)")
    with pytest.raises(ConfigError, match=r"^--set algorithm.learning_rate=\[{53}\.\.\.: the "
                                          "value is not valid YAML: nested too deeply$"):
        load_config("ppo.yaml", ["algorithm.learning_rate=" + "[" * 20000])


def test_shipped_configs_are_valid():
    for algo in ("ppo", "sac"):
        assert load_config(f"{algo}.yaml").algo == algo


def test_a_config_starts_from_its_base_and_replaces_key_by_key(tmp_path):
    """base: a chain of files; each file's algo and section keys replace the base's, a nested
    mapping (reward weights) whole; overrides come last."""
    (tmp_path / "a.yaml").write_text(
        "base: ppo.yaml\nenv:\n  reward_weights: {miss: 10.0}\ntraining:\n"
        "  total_timesteps: 5000\n")  # ppo.yaml: not beside it, so from train/configs
    (tmp_path / "b.yaml").write_text(
        "base: a.yaml\nalgo: recurrent_ppo\nenv:\n  reward_weights: {success: 2.0}\n")
    ppo = load_config("ppo.yaml")
    b = load_config(tmp_path / "b.yaml", ["training.eval_seed=10000000"])
    assert b.algo == "recurrent_ppo"
    assert b.env.reward_weights == {"success": 2.0}  # replaced, not merged with miss
    assert (b.training.total_timesteps, b.training.eval_seed) == (5000, 10_000_000)
    assert b.env.num_envs == ppo.env.num_envs and b.algorithm == ppo.algorithm
    assert "base" not in b.to_dict()


@pytest.mark.parametrize("files, message", [
    ({"c.yaml": "base: 3\n"}, r"'base' must name a config file \(e.g. ppo.yaml\), got 3$"),
    ({"c.yaml": "base: ''\n"}, "'base' must name a config file"),
    ({"c.yaml": "base: [a.yaml]\n"}, "'base' must name a config file"),
    ({"c.yaml": "base: nowhere.yaml\n"},
     r"c.yaml: its base 'nowhere.yaml' \(looked for as .*nowhere.yaml and in .*configs\): "
     r"cannot be read \(No such file or directory\)$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "base: c.yaml\n"},
     "its base chain comes back to a file: c.yaml -> d.yaml -> c.yaml$"),
    ({"c.yaml": "base: c.yaml\n"}, "comes back to a file: c.yaml -> c.yaml$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "[1, 2]\n"},
     r"its base 'd.yaml' .*: is not a config mapping \(a YAML list\)$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": ""}, r"is not a config mapping \(an empty mapping\)$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "0\n"}, r"is not a config mapping \(a YAML int\)$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "false\n"}, "is not a config mapping"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "algo: ppo\nenv: [\n"},
     r"its base 'd.yaml' .* is not valid YAML: "),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": b"\xff\xfe"}, r"cannot be read \(not UTF-8 text\)$"),
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "#" * 1_000_001},
     "is 1000001 bytes; a config is at most 1000000 bytes$"),
    ({"c.yaml": "base: 'd\\0.yaml'\n"}, "cannot be read"),
    ({"c.yaml": f"base: {'d' * 300}.yaml\n"}, r"cannot be read \(File name too long\)$"),
    # a key the merged config refuses: the message names the chain it came through
    ({"c.yaml": "base: d.yaml\n", "d.yaml": "base: ppo.yaml\ntraining:\n  evalfreq: 3\n"},
     r"unknown key 'training.evalfreq'.* \(config .*c.yaml, with its bases .*d.yaml -> "
     r".*ppo.yaml\)$"),
    ({"c.yaml": "base: sac.yaml\nalgo: ppo\n"},
     r"'algorithm.buffer_size'.*\(config .*c.yaml, with its bases .*sac.yaml\)$")])
def test_a_bad_base_is_refused_naming_it(tmp_path, files, message):
    for name, text in files.items():
        path = tmp_path / name
        path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(tmp_path / "c.yaml")


@pytest.mark.parametrize("kind", ["folder", "fifo", "device", "symlink loop"])
def test_a_config_that_is_no_regular_file_is_refused_at_once(tmp_path, kind):
    """Neither read forever (/dev/zero), nor blocked on (a FIFO), nor a traceback."""
    import os

    target = tmp_path / "d.yaml"
    if kind == "folder":
        target.mkdir()
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        target.symlink_to("/dev/zero")
    else:
        target.symlink_to(tmp_path / "e.yaml")
        (tmp_path / "e.yaml").symlink_to(target)
    (tmp_path / "c.yaml").write_text("base: d.yaml\n")
    reason = "a loop of symbolic links" if kind == "symlink loop" else "not a regular file"
    for config in (tmp_path / "c.yaml", target):  # as a base, and as --config itself
        with pytest.raises(ConfigError, match=r"d.yaml.*: cannot be read \(" + reason + r"\)$"):
            load_config(config)


def test_an_empty_section_changes_nothing_of_the_base(tmp_path):
    """``env:`` with its keys commented out is null in YAML: the base's env stays, and --set
    still reaches it."""
    (tmp_path / "c.yaml").write_text("base: ppo.yaml\nenv:\n  # miss: 3.0\nalgorithm:\n")
    ppo = load_config("ppo.yaml")
    c = load_config(tmp_path / "c.yaml", ["env.num_envs=4"])
    assert c.algorithm == ppo.algorithm and c.env.control_rate_hz == ppo.env.control_rate_hz
    assert c.env.num_envs == 4


def test_a_long_base_chain_is_refused(tmp_path):
    for k in range(12):
        (tmp_path / f"c{k}.yaml").write_text(f"base: c{k + 1}.yaml\n")
    (tmp_path / "c12.yaml").write_text("algo: ppo\n")
    with pytest.raises(ConfigError, match="more than 8 bases in a chain"):
        load_config(tmp_path / "c0.yaml")
    assert load_config(tmp_path / "c5.yaml").algo == "ppo"  # 7 bases


@pytest.mark.parametrize("name", list(learned_configurations()))
def test_the_plain_config_trains_the_shipped_agent(name):
    """The shipped folder's config.yaml (the resolved config it was trained with) is what its
    config file gives, bases included: the plain command trains that agent.  A setting added
    since it was trained is absent from it and read at its default, as the agent loads it."""
    folder = learned_configurations()[name].folder
    shipped = parse_config(yaml.safe_load((folder / "config.yaml").read_text())).to_dict()
    # SB3's SAC wrote its own use_sde=False into the policy_kwargs it was given, and sac_small's
    # config.yaml was written after that (train.run now hands SB3 a copy): the same network
    policy_kwargs = shipped["algorithm"].get("policy_kwargs", {})
    if name == "sac_small" and policy_kwargs.get("use_sde") is False:
        del policy_kwargs["use_sde"]
    assert load_config(f"{name}.yaml").to_dict() == shipped


def test_command_line_errors_are_clear(capsys):
    with pytest.raises(SystemExit):
        main(["--algo", "ppo", "--out", "x", "--set", "algorithm.gamma"])
    assert "section.key=value" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--algo", "sac", "--config", "ppo.yaml", "--out", "x"])
    assert "does not match" in capsys.readouterr().err


def test_an_agent_with_a_state_warns_once_when_it_is_dropped():
    """recurrent_ppo called again and again with no state starts afresh at each call: a
    warning, once; passing the state back, or a memoryless agent, is silent."""
    import warnings

    obs, _ = gym.make("MarsParachute-v0").reset(seed=0)
    for name, calls, passes_state, warns in (("recurrent_ppo", 5, False, 1),
                                             ("recurrent_ppo", 5, True, 0), ("ppo", 5, False, 0)):
        agent, state = pretrained(name), None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(calls):
                _, returned = agent.predict(obs, state)
                state = returned if passes_state else None
        dropped = [w for w in caught if "carries a state between calls" in str(w.message)]
        assert len(dropped) == warns, (name, passes_state, [str(w.message) for w in caught])


@pytest.mark.parametrize("name", list(learned_configurations()))
def test_shipped_agents_load_and_fly_one_episode(name):
    folder = learned_configurations()[name].folder
    assert folder.is_dir(), f"agent {name} is missing at {folder}"
    agent = pretrained(name)
    env = gym.make("MarsParachute-v0", **agent.env_kwargs)
    obs, _ = env.reset(seed=0, options={"nominal": True, "offset_m": 300.0, "wind_m_s": 5.0})
    terminated = truncated = False
    state, episode_start = None, np.ones(1, dtype=bool)  # SB3's convention: a recurrent state
    while not (terminated or truncated):
        action, state = agent.predict(obs, state, episode_start)
        episode_start[:] = False
        obs, _, terminated, truncated, info = env.step(action)
    assert terminated and info["is_success"]
    assert (folder / "learning_curve.png").exists()
    assert sum(f.stat().st_size for f in folder.rglob("*")) < 5e6


# --- agents with a history: frame stacking, RecurrentPPO (sb3-contrib), and TQC ------------------
def test_stack_frames_matches_vec_frame_stack():
    """agents.learned.stack_frames keeps the history SB3's VecFrameStack trains on, episode
    ends (autoreset) included: the same stacked observation at every step."""
    from stable_baselines3.common.vec_env import VecFrameStack

    from agents.learned import stack_frames

    env = VecFrameStack(NativeVecEnv(3, seed=4, randomization="train", control_rate_hz=1.0), 3)
    stacked = env.reset()
    raw = stacked[:, -env.venv.observation_space.shape[0]:]
    history = stack_frames(None, raw, np.ones(3, dtype=bool), 3)
    np.testing.assert_array_equal(history, stacked)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(150):  # 1 Hz: ~60 steps a descent, so every slot restarts at least twice
        stacked, _, dones, _ = env.step(rng.uniform(-1, 1, (3, 1)).astype(np.float32))
        raw = stacked[:, -env.venv.observation_space.shape[0]:]
        history = stack_frames(history, raw, dones, 3)
        np.testing.assert_array_equal(history, stacked)
        ends += int(dones.sum())
    assert ends >= 6


@pytest.mark.parametrize("algo, extra", [
    ("recurrent_ppo", []), ("tqc", []), ("ppo", ["--set", "training.frame_stack=3"])])
def test_history_agents_train_load_and_fly(tmp_path, algo, extra):
    """A tiny run of each wind-inferring variant loads as a LearnedAgent and flies the
    evaluation's rollout loop: its state (history, LSTM) carried and reset at episode starts,
    the same episode results from one batch width as from another."""
    out = tiny_run(tmp_path, algo, timesteps=256, extra=extra)
    agent = LearnedAgent(out)
    frames = agent.config["training"]["frame_stack"]
    single = gym.make("MarsParachute-v0", **agent.env_kwargs).observation_space.shape[0]
    assert agent.model.observation_space.shape == (single * frames,)
    obs = np.zeros((2, single), dtype=np.float32)
    action, state = agent.predict(obs, episode_start=np.ones(2, dtype=bool))
    assert action.shape == (2, 1) and np.all(np.abs(action) <= 1)
    assert (state is None) == (algo == "tqc")  # TQC without frames has no state to carry

    episodes = [(i, {"offset_m": 100.0 * i, "wind_m_s": 3.0}) for i in range(3)]
    results = []
    for width in (1, 3):
        env = MarsParachuteVectorEnv(num_envs=width, **{**agent.env_kwargs,
                                                        "randomization": "nominal"})
        start, _ = env.reset(seed=0)
        results.append(fly(agent, env, start, episodes)[0])
        env.close()
    for a, b in zip(*results):
        assert a["miss_distance_m"] == pytest.approx(b["miss_distance_m"], rel=1e-4, abs=1e-3)


def test_a_history_run_folder_without_its_frames_is_refused(tmp_path):
    out = tiny_run(tmp_path, "ppo", timesteps=256, extra=["--set", "training.frame_stack=2"])
    config = yaml.safe_load((out / "config.yaml").read_text())
    config["training"]["frame_stack"] = 1
    _rewrite_config(out, yaml.safe_dump(config))
    with pytest.raises(RunFolderError, match="frame_stack"):
        LearnedAgent(out)


# --- residual learning: the agent's action added to a classical law's (agents.residual) --------
class ZeroModel:
    """A stand-in SB3 model that always acts 0 (a freshly initialised residual's mean)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(obs.shape[:-1] + (1,), dtype=np.float32), state


def test_a_zero_residual_flies_exactly_its_law():
    """ModelPolicy with residual_on=PID and a model that acts 0 flies the evaluation's episodes
    bit for bit as the PID itself: the law sees the raw observation, keeps its integrator in
    the carried state and resets it at each episode start."""
    from agents.baselines import PID
    from agents.learned import ModelPolicy

    episodes = [(i, {"offset_m": 150.0 * i - 200.0, "wind_m_s": 4.0 - 2.0 * i})
                for i in range(5)]
    results = []
    for policy in (PID(), ModelPolicy(ZeroModel(), residual_on=PID())):
        env = MarsParachuteVectorEnv(num_envs=2, randomization="train")  # slots are reused
        start, _ = env.reset(seed=1)
        results.append(fly(policy, env, start, episodes)[0])
        env.close()
    assert [r["miss_distance_m"] for r in results[0]] == [r["miss_distance_m"]
                                                          for r in results[1]]
    assert [r["fuel_kg"] for r in results[0]] == [r["fuel_kg"] for r in results[1]]


def test_residual_vec_env_adds_the_law_and_resets_it_at_each_episode():
    """ResidualVecEnv with zero actions steps the env exactly as the PID driven by hand (the
    law's state reset where an episode ended, through the autoresets)."""
    from agents.baselines import PID
    from agents.residual import ResidualVecEnv

    kwargs = {"randomization": "train", "control_rate_hz": 2.0}
    residual = ResidualVecEnv(NativeVecEnv(3, seed=7, **kwargs), "pid", kwargs)
    by_hand, law = NativeVecEnv(3, seed=7, **kwargs), PID(control_period_s=0.5)
    obs, ref = residual.reset(), by_hand.reset()
    starts, state, ends = np.ones(3, dtype=bool), None, 0
    for _ in range(200):  # 2 Hz: ~120 steps a descent, so every slot restarts
        action, state = law.predict(ref, state, starts)
        ref, ref_rewards, starts, _ = by_hand.step(action)
        obs, rewards, dones, _ = residual.step(np.zeros((3, 1), dtype=np.float32))
        np.testing.assert_array_equal(obs, ref)
        np.testing.assert_array_equal(rewards, ref_rewards)
        ends += int(dones.sum())
    assert ends >= 3


def test_a_residual_on_flight_law_flies_the_law_built_for_the_envs_hardware():
    """training.residual: flight_law is built for the env the agent trains on (its pulsed
    thrusters, its navigation's fixes: agents.catalogue.baseline_for), as the trained agent's
    law is: with zero actions the residual env flies exactly that law."""
    from agents.catalogue import baseline_for
    from agents.residual import ResidualVecEnv

    kwargs = {"randomization": "flight-v2", "thrusters": "pulsed", "navigation": "flight-v2",
              "vehicle": {"thrusters": {"isp_s": 217.5}}}
    residual = ResidualVecEnv(NativeVecEnv(2, seed=5, **kwargs), "flight_law", kwargs)
    assert residual.law.pulse_density and residual.law.fix_altitude_m < 1e4  # not truth's inf
    by_hand, law = NativeVecEnv(2, seed=5, **kwargs), baseline_for("flight_law", kwargs)
    obs, ref = residual.reset(), by_hand.reset()
    starts, state = np.ones(2, dtype=bool), None
    for _ in range(120):
        action, state = law.predict(ref, state, starts)
        ref, _, starts, _ = by_hand.step(action)
        obs, _, _, _ = residual.step(np.zeros((2, 1), dtype=np.float32))
        np.testing.assert_array_equal(obs, ref)


@pytest.mark.parametrize("config, algo", [("ppo_flight_mission.yaml", "ppo"),
                                          ("recurrent_ppo_flight_mission.yaml",
                                           "recurrent_ppo")])
def test_the_flight_mission_configs_train_and_fly_on_flight_law(tmp_path, config, algo):
    """The flight-v2 mission configs: a residual on flight_law built for flight-v2's hardware
    (its thrusters' Isp from env.vehicle, pulses, its navigation's fixes), on the mission
    reward; the trained agent loads with the same law."""
    out = tiny_run(tmp_path, algo, timesteps=256, extra=["--config", config])
    rows = list(csv.DictReader(open(out / "evaluations.csv")))
    assert rows and 0.0 <= float(rows[0]["mission_success_rate"]) <= 1.0  # chosen on it
    agent = LearnedAgent(out)
    assert agent.env_kwargs["reward"] == "mission"
    assert agent.env_kwargs["vehicle"] == {"thrusters": {"isp_s": 217.5}}
    law = agent.residual_on
    assert type(law).__name__ == "FlightLaw" and law.pulse_density and law.isp_s > 0
    assert law.fix_altitude_m < 1e4 and agent.residual_bound == 0.25
    env = gym.make("MarsParachute-v0", **agent.env_kwargs)
    obs, _ = env.reset(seed=3)
    action, _ = agent.predict(obs, None, np.ones(1, dtype=bool), deterministic=True)
    assert -1.0 <= float(np.ravel(action)[0]) <= 1.0


def test_a_bounded_residual_corrects_its_law_by_at_most_its_bound():
    """training.residual_bound: the agent's part of the sum is clipped to ±bound before the sum
    is clipped to [-1, 1], in add_residual and in ResidualVecEnv, whose action space it is (at
    the default bound 1, the action space of an agent that commands the thrust itself)."""
    from agents.catalogue import baseline_for
    from agents.residual import ResidualVecEnv, add_residual

    law = np.array([[0.9], [0.0], [-1.0], [0.1]], dtype=np.float32)
    agent = np.array([[0.5], [0.5], [-0.5], [-0.2]], dtype=np.float32)
    np.testing.assert_allclose(add_residual(law, agent, 0.25), [[1.0], [0.25], [-1.0], [-0.1]],
                               atol=1e-7)
    np.testing.assert_allclose(add_residual(law, 4 * agent), [[1.0], [1.0], [-1.0], [-0.7]],
                               atol=1e-7)
    kwargs = {"randomization": "train", "control_rate_hz": 2.0}
    bounded = ResidualVecEnv(NativeVecEnv(2, seed=3, **kwargs), "pd", kwargs, bound=0.25)
    assert bounded.action_space.high[0] == np.float32(0.25)
    assert bounded.action_space.low[0] == np.float32(-0.25)
    by_hand, pd = NativeVecEnv(2, seed=3, **kwargs), baseline_for("pd", kwargs)
    obs, ref = bounded.reset(), by_hand.reset()
    starts, state = np.ones(2, dtype=bool), None
    for _ in range(30):
        action, state = pd.predict(ref, state, starts)
        ref, _, starts, _ = by_hand.step(np.clip(action + 0.25, -1.0, 1.0))
        obs, _, _, _ = bounded.step(np.full((2, 1), 2.0, np.float32))
        np.testing.assert_array_equal(obs, ref)


def test_a_gain_residual_scales_its_law_from_a_coast_to_twice_its_command():
    """training.residual_mode scale: the env flies clip((1 + a) law, -1, 1), a clipped to ±1
    (scale_law, residual_command, ResidualVecEnv): a -1 cuts the law's thrust (the env flies
    exactly the unguided descent), 0 flies the law bit for bit; add stays the default."""
    from agents.catalogue import baseline_for
    from agents.residual import ResidualVecEnv, residual_command, scale_law

    law = np.array([[0.9], [0.4], [-0.6], [0.3]], dtype=np.float32)
    agent = np.array([[0.5], [-1.0], [3.0], [-0.5]], dtype=np.float32)
    np.testing.assert_allclose(scale_law(law, agent), [[1.0], [0.0], [-1.0], [0.15]], atol=1e-7)
    np.testing.assert_array_equal(residual_command(law, agent, mode="scale"),
                                  scale_law(law, agent))
    np.testing.assert_allclose(residual_command(law, agent), [[1.0], [-0.6], [0.4], [-0.2]],
                               atol=1e-7)
    kwargs = {"randomization": "train", "control_rate_hz": 2.0}
    for gain_action, by_hand_action in ((-1.0, lambda law_action: 0.0 * law_action),
                                        (0.0, lambda law_action: law_action)):
        scaled = ResidualVecEnv(NativeVecEnv(2, seed=3, **kwargs), "pd", kwargs, mode="scale")
        assert scaled.action_space.high[0] == np.float32(1.0)
        by_hand, pd = NativeVecEnv(2, seed=3, **kwargs), baseline_for("pd", kwargs)
        obs, ref = scaled.reset(), by_hand.reset()
        starts, state, thrusts = np.ones(2, dtype=bool), None, []
        for _ in range(30):
            action, state = pd.predict(ref, state, starts)
            thrusts.append(np.abs(action).max())
            ref, _, starts, _ = by_hand.step(np.clip(by_hand_action(action), -1.0, 1.0))
            obs, _, _, _ = scaled.step(np.full((2, 1), gain_action, np.float32))
            np.testing.assert_array_equal(obs, ref)
        assert max(thrusts) > 0.1  # the law did command thrust: the gain mattered
    with pytest.raises(ValueError, match="takes no bound"):
        ResidualVecEnv(NativeVecEnv(2, seed=3, **kwargs), "pd", kwargs, bound=0.5, mode="scale")
    with pytest.raises(ValueError, match=r"residual_mode must be one of \['add', 'scale'\]"):
        ResidualVecEnv(NativeVecEnv(2, seed=3, **kwargs), "pd", kwargs, mode="multiply")


@pytest.mark.parametrize("training, message", [
    ({"residual": "zem", "residual_bound": 0.0}, r"residual_bound must be in \[0.05, 1\]"),
    ({"residual": "zem", "residual_bound": 0.01}, r"residual_bound must be in \[0.05, 1\]"),
    ({"residual": "zem", "residual_bound": 1.5}, r"residual_bound must be in \[0.05, 1\]"),
    ({"residual": "zem", "residual_bound": -0.25}, r"residual_bound must be in \[0.05, 1\]"),
    ({"residual": "zem", "residual_bound": "a quarter"}, "training.residual_bound"),
    ({"residual_bound": 0.25}, "needs a training.residual law"),
    ({"residual": "zem", "residual_bound": 0.25, "action_bound": 1.25}, "action_bound 1"),
    ({"residual": "zem", "residual_mode": "multiply"}, r"residual_mode must be one of"),
    ({"residual": "zem", "residual_mode": 1}, "training.residual_mode"),
    ({"residual_mode": "scale"}, "needs a training.residual law"),
    ({"residual": "zem", "residual_mode": "scale", "residual_bound": 0.25},
     r"training.residual_bound 1 \(got 0.25\)"),
    ({"residual": "zem", "residual_mode": "scale", "action_bound": 1.25},
     r"training.action_bound 1 \(got 1.25\)"),
])
def test_a_bad_residual_bound_is_refused_naming_it(training, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({"algo": "ppo", "training": training})


@pytest.mark.parametrize("training, message", [
    ({"residual": "zem", "residual_parameters": {"gian": 2.0}},
     r"training.residual_parameters.*zem: unknown argument\(s\) \['gian'\]; it takes"),
    ({"residual": "zem", "residual_parameters": {"control_period_s": 0.2}},
     "'control_period_s' is set from the env settings"),
    ({"residual": "zem", "residual_parameters": {"vehicle": {"mass_kg": 1.0}}},
     "argument 'vehicle' must be a number, a flag or text, got dict"),
    ({"residual": "zem", "residual_parameters": {"gain": -2.0}}, "residual_parameters.*gain"),
    ({"residual": "zem", "residual_parameters": {1: 2.0}}, "an argument's name must be text"),
    ({"residual_parameters": {"gain": 2.0}}, "but training.residual is 'none'"),
    ({"residual": "zem", "residual_parameters": [2.0]}, "training.residual_parameters"),
])
def test_a_bad_residual_law_argument_is_refused_naming_it(training, message):
    """training.residual_parameters: the residual law is built once when the config is read, so
    an unknown argument, one the env sets, a value that is no scalar or out of the law's range,
    a name that is no text, arguments without a law and a section that is no mapping are each
    refused naming the setting, before anything trains."""
    with pytest.raises(ConfigError, match=message):
        parse_config({"algo": "ppo", "env": {"control_rate_hz": 5.0}, "training": training})


@pytest.mark.parametrize("law", ["mpc_wind", "ff_pid", "PID", "", 3])
def test_a_residual_law_outside_the_list_is_refused(law):
    """Only the non-privileged laws (agents.residual.RESIDUAL_LAWS), by their exact names."""
    expected = "training.residual" if isinstance(law, str) else "type str"
    with pytest.raises(ConfigError, match=expected):
        parse_config({"algo": "ppo", "training": {"residual": law}})


def test_a_residual_agent_trains_loads_and_flies_on_its_law(tmp_path):
    """A tiny residual run: the folder's agent adds the PID at its control rate (the config's
    5 Hz), and the RL Zoo file of such a config names the same wrapper."""
    from agents.baselines import PID
    from train import zoo

    out = tiny_run(tmp_path, "ppo", timesteps=256,
                   extra=["--set", "training.residual=pid", "--set", "env.control_rate_hz=5.0"])
    agent = LearnedAgent(out)
    assert isinstance(agent.residual_on, PID) and agent.residual_on.control_period_s == 0.2
    width = gym.make("MarsParachute-v0", **agent.env_kwargs).observation_space.shape[0]
    obs = np.zeros((2, width), dtype=np.float32)
    obs[:, 0] = 0.5  # an offset: the PID commands thrust, the untrained residual little
    action, state = agent.predict(obs, episode_start=np.ones(2, dtype=bool))
    law_action, _ = PID(control_period_s=0.2).predict(obs, None, np.ones(2, dtype=bool))
    assert state is not None and np.all(np.abs(action - law_action) < 0.5)
    from eval.policies import resolve_policy

    assert "PPO agent (a residual on pid)" in resolve_policy(str(out)).description
    config = load_config(out / "config.yaml")
    assert zoo.vec_env_wrappers(config)[0] == {
        zoo.RESIDUAL: {"law": "pid", "env_kwargs": config.env_kwargs()}}
    assert zoo.hyperparams(config)["vec_env_wrapper"] == zoo.vec_env_wrappers(config)


def test_a_bounded_residual_agent_acts_within_its_bound(tmp_path):
    """training.residual_bound 0.25: the model's action space, the agent's actions (within 0.25
    of its law's), its description and RL Zoo wrapper say so; a config that disagrees with the
    model is refused naming the setting."""
    from agents.catalogue import baseline_for
    from eval.policies import resolve_policy
    from train import zoo

    out = tiny_run(tmp_path, "ppo", timesteps=256,
                   extra=["--set", "training.residual=zem", "--set", "env.control_rate_hz=5.0",
                          "--set", "training.residual_bound=0.25",
                          "--set", "algorithm.policy_kwargs={log_std_init: 1.0}"])
    agent = LearnedAgent(out)
    assert agent.residual_bound == 0.25 and agent.model.action_space.high[0] == np.float32(0.25)
    env = gym.make("MarsParachute-v0", **agent.env_kwargs)
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    starts = np.ones(8, dtype=bool)
    action, _ = agent.predict(obs, episode_start=starts, deterministic=False)
    law_action, _ = baseline_for("zem", agent.env_kwargs).predict(obs, None, starts)
    assert np.all(np.abs(action - np.clip(law_action, -1, 1)) <= 0.25 + 1e-6)
    assert "a residual on zem, within ±0.25 T_max" in resolve_policy(str(out)).description
    config = load_config(out / "config.yaml")
    assert zoo.vec_env_wrappers(config)[0] == {
        zoo.RESIDUAL: {"law": "zem", "env_kwargs": config.env_kwargs(), "bound": 0.25}}
    raw = yaml.safe_load((out / "config.yaml").read_text())
    raw["training"]["residual_bound"] = 0.5
    _rewrite_config(out, yaml.safe_dump(raw))
    with pytest.raises(RunFolderError, match="training.residual_bound 0.5"):
        LearnedAgent(out)


def test_a_gain_residual_agent_trains_loads_and_flies_a_gain_on_its_law(tmp_path):
    """training.residual_mode scale: the folder's agent flies its law times its gain (within 0
    and 2 of the law's command, 0 where the law commands none), and its description, its RL Zoo
    wrapper and its reloaded config say so."""
    from agents.catalogue import baseline_for
    from eval.policies import resolve_policy
    from train import zoo

    out = tiny_run(tmp_path, "ppo", timesteps=256,
                   extra=["--set", "training.residual=zem", "--set", "env.control_rate_hz=5.0",
                          "--set", "training.residual_mode=scale",
                          "--set", "algorithm.policy_kwargs={log_std_init: 1.0}"])
    agent = LearnedAgent(out)
    assert agent.residual_mode == "scale"
    env = gym.make("MarsParachute-v0", **agent.env_kwargs)
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    obs[:4, 0] = 0.0  # no offset: ZEM's command is the velocity's alone
    starts = np.ones(8, dtype=bool)
    action, _ = agent.predict(obs, episode_start=starts, deterministic=False)
    law_action, _ = baseline_for("zem", agent.env_kwargs).predict(obs, None, starts)
    law_action = np.clip(law_action, -1, 1)
    assert np.all(action * law_action >= 0.0)  # a gain never turns the law's thrust around
    assert np.all(np.abs(action) <= np.minimum(2 * np.abs(law_action), 1.0) + 1e-6)
    assert "PPO agent (a gain on zem)" in resolve_policy(str(out)).description
    config = load_config(out / "config.yaml")
    assert zoo.vec_env_wrappers(config)[0] == {
        zoo.RESIDUAL: {"law": "zem", "env_kwargs": config.env_kwargs(), "mode": "scale"}}


def test_a_residual_agent_flies_its_law_with_the_arguments_it_trained_on(tmp_path):
    """training.residual_parameters: the law the agent trains on, the law its folder loads with
    (agents.learned.LearnedAgent), its description and its RL Zoo wrapper take
    the arguments in place of the law's defaults (a run keeps its law when a default moves)."""
    from agents.catalogue import make_baseline
    from agents.residual import law_text
    from eval.policies import resolve_policy
    from train import zoo

    out = tiny_run(tmp_path, "ppo", timesteps=256,
                   extra=["--set", "training.residual=zem", "--set", "env.control_rate_hz=5.0",
                          "--set", "training.residual_parameters={gain: 2.5}"])
    agent = LearnedAgent(out)
    assert agent.residual_on.gain == 2.5 and make_baseline("zem").gain != 2.5
    assert "PPO agent (a residual on zem (gain 2.5))" in resolve_policy(str(out)).description
    config = load_config(out / "config.yaml")
    assert config.training.residual_parameters == {"gain": 2.5}
    wrapper = zoo.vec_env_wrappers(config)[0][zoo.RESIDUAL]
    assert wrapper["arguments"] == {"gain": 2.5}
    assert zoo.ResidualVecEnv(NativeVecEnv(1, seed=0, **config.env_kwargs()),
                              **wrapper).law.gain == 2.5
    assert law_text("flight_law_mission", {"coast_s": 6.0, "taper_s": 10}) == (
        "flight_law_mission (coast_s 6, taper_s 10)")


def test_ctrl_c_says_what_is_kept_as_it_is(tmp_path, monkeypatch, capsys):
    """Before the run folder holds a checkpoint, Ctrl-C advises no --resume of a folder that has
    none; after, it advises --resume."""
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "run"
    real = train_run.train
    monkeypatch.setattr(train_run, "train", interrupted)
    with pytest.raises(SystemExit) as exit_:
        main(["--algo", "ppo", "--timesteps", "256", "--out", str(out), *TINY, *TINY_ALGO["ppo"]])
    err = capsys.readouterr().err
    assert exit_.value.code == 130 and "no checkpoint was written" in err and "--resume" in err
    assert "without --resume" in err
    monkeypatch.setattr(train_run, "train", real)
    tiny_run(tmp_path, "ppo", timesteps=256)  # a run with its checkpoint at 256 steps
    monkeypatch.setattr(train_run, "train", interrupted)
    with pytest.raises(SystemExit):
        main(["--algo", "ppo", "--timesteps", "512", "--out", str(tmp_path / "ppo_0"),
              "--resume", *TINY, *TINY_ALGO["ppo"]])
    assert "keeps its checkpoints: continue it with the same command and --resume" in \
        capsys.readouterr().err


def test_a_resumed_run_evaluates_the_checkpoint_step_it_missed(tmp_path):
    out = tiny_run(tmp_path, "ppo", timesteps=256)
    path = out / "evaluations.csv"
    rows = path.read_text().splitlines()
    assert rows[-1].startswith("256,")
    path.write_text("\n".join(rows[:-1]) + "\n")  # stopped between the checkpoint and its eval
    main(["--algo", "ppo", "--timesteps", "512", "--out", str(out), "--resume", "--no-progress"])
    steps = [int(float(r["timesteps"])) for r in csv.DictReader(open(path))]
    assert steps.count(256) == 1 and steps[-1] == 512


def test_an_edited_config_of_a_run_folder_is_refused(tmp_path, capsys):
    from agents.learned import LearnedAgent, RunFolderError
    from eval.cli import main as eval_main

    out = tiny_run(tmp_path, "ppo", timesteps=256)
    assert len(json.loads((out / "run.json").read_text())["config_sha256"]) == 64
    LearnedAgent(out)  # as trained
    config = out / "config.yaml"
    edited = config.read_text().replace("eval_episodes: 2", "eval_episodes: 3")
    assert edited != config.read_text()
    config.write_text(edited)
    with pytest.raises(RunFolderError, match="changed since the run was trained"):
        LearnedAgent(out)
    with pytest.raises(SystemExit) as exit_:
        eval_main(["--policies", str(out), "--suite", "paper", "--episodes", "1",
                   "--out", str(tmp_path / "report"), "--no-progress"])
    assert exit_.value.code == 2 and "changed since the run was trained" in \
        capsys.readouterr().err


def test_a_config_that_cannot_fit_in_memory_is_refused(tmp_path, capsys):
    from agents import run_config

    small = load_config("ppo.yaml", ["env.num_envs=8"])
    assert 0 < run_config.memory_estimate_bytes(small) < 2**30
    with pytest.raises(ConfigError, match=r"env.num_envs = 1000000 needs about [\d.]+ GiB"):
        load_config("ppo.yaml", ["env.num_envs=1000000"])
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["--algo", "sac", "--out", str(out), "--set", "env.num_envs=10000000"])
    assert exit_.value.code == 2 and "env.num_envs" in capsys.readouterr().err
    assert not out.exists()


# --- adversarial pass: what --resume refuses or passes over -------------------------------------
RESUME = ["--algo", "ppo", "--timesteps", "512", "--resume", "--no-progress"]


def test_resume_refuses_a_config_edited_since_training(tmp_path, refused):
    out = tiny_run(tmp_path, "ppo", timesteps=256)
    record = (out / "run.json").read_text()
    config = out / "config.yaml"
    config.write_text(config.read_text().replace("gamma: 0.995", "gamma: 0.9"))
    err = refused(main, [*RESUME, "--out", str(out)])
    assert f"{config} changed since the run was trained" in err and "restore it" in err
    assert (out / "run.json").read_text() == record  # still tells the edit


def _fake_run(tmp_path: Path, **record) -> Path:
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.yaml").write_text(yaml.safe_dump(load_config("ppo.yaml").to_dict()))
    (out / "run.json").write_text(json.dumps({"command": "python -m train --algo ppo",
                                              "seed": 4, **record}))
    return out


@pytest.mark.parametrize("record, message", [
    ({"seed": "zero"}, "seed must be an integer in [0, 4294967295], got 'zero'"),
    ({"seed": None}, "seed must be an integer"),
    ({"seed": 2**40}, "seed must be an integer in [0, 4294967295]"),
    ({"wall_s": float("nan")}, "wall_s must be a finite number >= 0, got nan"),
    ({"resumed_from": "256"}, "resumed_from must be a list"),
    ({"resumed_from": [256, -1]}, "resumed_from must be an integer"),
    ({"config_sha256": 7}, "config_sha256 must be 64 hexadecimal digits, got 7")])
def test_resume_refuses_a_run_record_not_as_written(tmp_path, refused, record, message):
    out = _fake_run(tmp_path, **record)
    _fake_checkpoint(out, "model_256_steps")
    err = refused(main, [*RESUME, "--out", str(out)])
    assert f"{out / 'run.json'} is not a run record as python -m train writes it" in err
    assert message in err


def _planted_pickle(marker: Path) -> bytes:
    import pickle

    class Planted:
        def __reduce__(self):
            return (Path.touch, (marker,))

    return pickle.dumps(Planted())


@pytest.mark.parametrize("damage", ["truncated model", "garbage statistics", "foreign pickle",
                                    "planted pickle"])
def test_resume_passes_over_a_checkpoint_not_as_written(tmp_path, monkeypatch, capsys, damage):
    import pickle

    out = _fake_run(tmp_path)
    for steps in (256, 512):
        _fake_checkpoint(out, f"model_{steps}_steps")
    newest = out / "checkpoints" / "model_512_steps"
    marker = tmp_path / "executed"
    if damage == "truncated model":
        (newest / "model.zip").write_bytes(b"PK\x03")
    else:
        (newest / "vecnormalize.pkl").write_bytes({
            "garbage statistics": b"garbage\n", "foreign pickle": pickle.dumps(7),
            "planted pickle": _planted_pickle(marker)}[damage])
    chosen = {}
    monkeypatch.setattr(train_run, "train", lambda config, seed, out, checkpoint, **_:
                        chosen.update(checkpoint=checkpoint))
    main([*RESUME, "--out", str(out)])
    assert chosen["checkpoint"].steps == 256 and not marker.exists()  # never unpickled
    file = "model.zip" if damage == "truncated model" else "vecnormalize.pkl"
    assert "resuming from model_256_steps, the newest complete checkpoint; passed over files " \
        f"changed since they were written: model_512_steps ({file})" in capsys.readouterr().err


def test_resume_refuses_a_checkpoint_it_cannot_read_or_of_another_step(tmp_path, refused):
    out = tiny_run(tmp_path, "ppo", timesteps=256)
    checkpoint = out / "checkpoints" / "model_256_steps"
    copy = out / "checkpoints" / "model_512_steps"  # as written, but of the 256th step
    shutil.copytree(checkpoint, copy)
    err = refused(main, [*RESUME, "--timesteps", "768", "--out", str(out)])
    assert f"checkpoint {copy} holds a model of 256 steps, not the 512 its name says" in err
    shutil.rmtree(copy)
    (checkpoint / "model.zip").write_bytes(b"not a zip file")
    write_checksums(checkpoint)  # the record rewritten too: read, and refused in one line
    err = refused(main, [*RESUME, "--out", str(out)])
    assert f"checkpoint {checkpoint} cannot be read (ValueError" in err


def test_resume_refuses_a_symbolic_link_among_the_checkpoints(tmp_path, refused):
    out = _fake_run(tmp_path)
    _fake_checkpoint(out, "model_512_steps")
    link = out / "checkpoints" / "model_2048_steps"
    link.symlink_to(out / "checkpoints" / "model_512_steps")
    err = refused(main, [*RESUME, "--timesteps", "3072", "--out", str(out)])
    assert f"{link} is a symbolic link" in err and "left as it is" in err
    assert link.is_symlink() and (out / "checkpoints" / "model_512_steps" / "model.zip").is_file()
    link.unlink()
    inside = out / "checkpoints" / "model_512_steps" / "model.zip"
    inside.unlink()
    inside.symlink_to(tmp_path / "elsewhere.zip")
    err = refused(main, [*RESUME, "--out", str(out)])
    assert f"{inside} is a symbolic link" in err and inside.is_symlink()


def test_a_run_terminated_before_its_first_checkpoint_starts_afresh(tmp_path, monkeypatch,
                                                                     capsys, refused):
    """SIGTERM before the first checkpoint advises running the command again without --resume,
    and that works: the same command starts the run afresh in its own folder (replacing the
    interrupted session's files); --resume says so; a folder holding anything else, or a run
    with a checkpoint or a final model, is refused and left as it is."""
    import os
    import signal

    from train import checkpoints

    def terminated(*args, **kwargs):  # SIGTERM at the first checkpoint, before it is written
        os.kill(os.getpid(), signal.SIGTERM)

    def interrupt(out: Path) -> list[str]:
        monkeypatch.setattr(checkpoints, "save_checkpoint", terminated)
        with pytest.raises(SystemExit) as exit_:
            main(argv(out))
        monkeypatch.undo()
        err = capsys.readouterr().err
        assert exit_.value.code == 143 and "run the command again without --resume" in err, err
        return sorted(str(p.relative_to(out)) for p in out.rglob("*"))

    def argv(out: Path) -> list[str]:
        return ["--algo", "ppo", "--timesteps", "512", "--out", str(out), *TINY,
                *TINY_ALGO["ppo"], "--set", "training.eval_freq=128"]

    out = tmp_path / "run"
    left = interrupt(out)
    assert {"run.json", "config.yaml", "evaluations.csv", "best_model.zip"} <= set(left)
    assert not find_checkpoints(out, "ppo")[0]
    err = refused(main, [*argv(out), "--resume"])
    assert "nothing to resume" in err and "without --resume to start it afresh" in err
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == left
    main(argv(out))  # the advice: the command again, without --resume
    assert "starting it afresh" in capsys.readouterr().err
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps_done"] == 512 and record["resumed_from"] == []
    steps = [row["timesteps"] for row in csv.DictReader(open(out / "evaluations.csv"))]
    assert steps == sorted(set(steps), key=int)  # this session's evaluations only
    assert (out / "final_model.zip").is_file() and find_checkpoints(out, "ppo")[0]
    assert "continue it with --resume" in refused(main, argv(out))  # a run with checkpoints

    other = tmp_path / "other"
    interrupt(other)
    (other / "notes.txt").write_text("mine")
    (other / "tensorboard" / "mine.txt").write_text("mine too")
    before = sorted(other.rglob("*"))
    err = refused(main, argv(other))
    assert "interrupted before its first checkpoint, but " in err and "is not a file " in err
    assert sorted(other.rglob("*")) == before and (other / "notes.txt").read_text() == "mine"
    (other / "notes.txt").unlink()
    (other / "tensorboard" / "mine.txt").unlink()
    config = (other / "config.yaml").read_text()
    (other / "config.yaml").write_text(config.replace("num_envs: 2", "num_envs: 3"))
    assert config != (other / "config.yaml").read_text()
    assert "continue it with --resume, or choose a new folder" in refused(main, argv(other))
    assert (other / "run.json").is_file()


def test_every_shipped_run_records_its_configs_sha256(tmp_path):
    """Each shipped run folder's run.json records the sha256 of its config.yaml (as
    agents.learned.check_unedited computes it), so an edited config.yaml in a copy of a shipped
    agent is told, not flown as trained."""
    import hashlib

    from agents.learned import check_unedited

    root = Path(__file__).resolve().parent.parent / "agents"
    records = sorted((root / "pretrained").rglob("run.json")) + sorted(
        (root / "experiments").rglob("run.json"))
    assert len(records) >= 20
    for path in records:
        config = (path.parent / "config.yaml").read_text()
        recorded = json.loads(path.read_text()).get("config_sha256")
        assert recorded == hashlib.sha256(config.encode()).hexdigest(), path
        check_unedited(path.parent, config)
    copy = tmp_path / "ppo"
    shipped = root / "pretrained" / "ppo"
    copy.mkdir()
    for name in ("run.json", "config.yaml"):
        shutil.copy(shipped / name, copy / name)
    edited = (copy / "config.yaml").read_text() + "# edited\n"
    with pytest.raises(RunFolderError, match="config.yaml changed since the run was trained"):
        check_unedited(copy, edited)


def test_a_run_interrupted_while_it_builds_its_model_starts_afresh(tmp_path, monkeypatch, capsys):
    """Interrupted before anything trained (the episode monitor already open, the model being
    built): the folder is already the run's (its run.json comes first), and the same command
    starts it afresh."""
    real = train_run.training_env

    def interrupted(base, config, monitor_file=None):
        env = real(base, config, monitor_file)
        if monitor_file is not None:  # train()'s, not the trial build's: the monitor is open
            raise KeyboardInterrupt
        return env

    out = tmp_path / "run"
    argv = ["--algo", "ppo", "--timesteps", "256", "--out", str(out), *TINY, *TINY_ALGO["ppo"]]
    monkeypatch.setattr(train_run, "training_env", interrupted)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 130 and "without --resume" in capsys.readouterr().err
    assert (out / "monitor.monitor.csv").is_file() and (out / "run.json").is_file()
    monkeypatch.undo()
    main(argv)
    assert "starting it afresh" in capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["timesteps_done"] == 256


# --- the fourth adversarial pass: train's refusals ---------------------------------------------
def test_a_config_of_another_algorithm_is_named_first(tmp_path, refused):
    """A SAC config under --algo ppo fails on its algorithm, not on a check of its own values
    (a small --timesteps below SAC's learning_starts)."""
    err = refused(main, ["--algo", "ppo", "--config", "sac.yaml", "--timesteps", "64",
                         "--out", str(tmp_path / "x")])
    assert "--algo ppo does not match the config's algo 'sac'" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("setting, named", [
    (["--set", "training.eval_seed=2000000"], "training.eval_seed = 2000000"),
    (["--set", "training.eval_seed=1999999"], "training.eval_seed = 1999999"),  # its 2nd slot
    (["--set", "training.eval_seed=6000500"], "flight-heldout"),
    (["--seed", "7000000"], "--seed = 7000000"),
    (["--seed", "1999999"], "--seed = 1999999"),  # sub-env 1 on train-heldout's first
])
def test_training_and_its_evaluation_stay_off_the_frozen_suites_seeds(setting, named, tmp_path,
                                                                     refused):
    err = refused(main, ["--algo", "ppo", "--timesteps", "64", "--out", str(tmp_path / "x"),
                         *TINY, *TINY_ALGO["ppo"], *setting])
    assert named in err and "frozen suite" in err and "validation seeds" in err
    assert not (tmp_path / "x").exists()


def test_a_base_that_is_not_a_config_is_not_echoed(tmp_path, refused):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:the contents of a file:/root\n")
    config = tmp_path / "c.yaml"
    config.write_text(f"base: {secret}\n")
    err = refused(main, ["--algo", "ppo", "--config", str(config), "--out", str(tmp_path / "x")])
    assert "is not a config mapping (a YAML str)" in err and "root:x" not in err


def test_resume_names_a_truncated_run_record(tmp_path, refused):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text('{"command": "python -m train --al')
    err = refused(main, ["--algo", "ppo", "--resume", "--out", str(out)])
    assert "its run.json is not a readable run record" in err


def test_the_best_model_is_chosen_on_what_the_config_says():
    """training.select_on: the success rate then the reward, or the mission success rate then
    the success rate then the reward (the CSV's text rows score as the live summary does)."""
    from train.run import evaluation_fields, selection_score

    success, mission = (parse_config({"algo": "ppo", "training": {"select_on": on}})
                        for on in ("success", "mission"))
    a = {"success_rate": 0.9, "mean_reward": 1.0, "mission_success_rate": 0.5}
    b = {"success_rate": "0.8", "mean_reward": "2.0", "mission_success_rate": "0.6"}
    assert selection_score(success, a) > selection_score(success, b)
    assert selection_score(mission, b) > selection_score(mission, a)
    assert "mission_success_rate" not in evaluation_fields(success)
    assert evaluation_fields(mission)[-1] == "mission_success_rate"


@pytest.mark.parametrize("value, message", [
    ("missions", "'training.select_on' must be one of \\['success', 'mission'\\]"),
    (3, "training.select_on"),
])
def test_select_on_is_checked(value, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({"algo": "ppo", "training": {"select_on": value}})


def test_a_mission_choice_keeps_its_validation_episodes_off_the_frozen_seeds(tmp_path, refused):
    """Chosen on the mission, episode k of the evaluation is drawn from eval_seed + k: all of
    them must miss the frozen suites' seeds."""
    err = refused(main, ["--algo", "ppo", "--timesteps", "64", "--out", str(tmp_path / "x"),
                         *TINY, *TINY_ALGO["ppo"], "--set", "training.select_on=mission",
                         "--set", "training.eval_episodes=100",
                         "--set", "training.eval_seed=1999950"])
    assert "training.eval_seed = 1999950 seeds 100 streams" in err

