"""python -m train.seeds: several seeds of one configuration as independent jobs."""

from __future__ import annotations

import csv
import json

import pytest

from train import cli as train_cli
from train import seeds

TINY = ["--timesteps", "256", "--set", "env.num_envs=2", "--set", "algorithm.batch_size=64",
        "--set", "algorithm.n_steps=128", "--set", "training.eval_freq=256",
        "--set", "training.eval_episodes=2", "--set", "training.checkpoint_freq=256"]


def _first_evaluation(out) -> dict:
    return list(csv.DictReader(open(out / "evaluations.csv")))[0]


@pytest.mark.slow
def test_two_seeds_in_parallel_equal_the_same_runs_alone(tmp_path):
    """Two spawned workers train seeds 4 and 5; each run equals python -m train with that seed
    (same first evaluation), and records its own seed."""
    folders = seeds.main(["--algo", "ppo", "--seeds", "4,5", "--workers", "2",
                          "--out", str(tmp_path / "runs"), *TINY])
    assert [p.rsplit("/", 1)[1] for p in folders] == ["ppo_seed4", "ppo_seed5"]
    alone = tmp_path / "alone"
    train_cli.main(["--algo", "ppo", "--seed", "5", "--out", str(alone), "--no-progress",
                    *TINY])
    parallel = tmp_path / "runs" / "ppo_seed5"
    assert _first_evaluation(parallel) == _first_evaluation(alone)
    assert _first_evaluation(tmp_path / "runs" / "ppo_seed4") != _first_evaluation(alone)
    for seed in (4, 5):
        run = json.loads((tmp_path / "runs" / f"ppo_seed{seed}" / "run.json").read_text())
        assert run["seed"] == seed and f"--seed {seed}" in run["command"]
    # again with --resume: both runs are at their budget, so each resumes and ends at once;
    # seed 6, not begun, starts afresh
    again = seeds.main(["--algo", "ppo", "--seeds", "4,5,6", "--out", str(tmp_path / "runs"),
                        "--resume", *TINY])
    assert again == [*folders, str(tmp_path / "runs" / "ppo_seed6")]
    run = json.loads((tmp_path / "runs" / "ppo_seed6" / "run.json").read_text())
    assert run["seed"] == 6 and "--resume" not in run["command"]


def test_resume_passes_over_a_finished_seed_and_trains_the_new_one(tmp_path, capsys):
    """A run shorter than its checkpoint period finishes with no checkpoint: --resume takes it
    as complete (its files untouched) and trains the seed not begun."""
    once = [t if t != "training.checkpoint_freq=256" else "training.checkpoint_freq=100000"
            for t in TINY]
    runs = tmp_path / "runs"
    seeds.main(["--algo", "ppo", "--seeds", "1", "--out", str(runs), *once])
    record = (runs / "ppo_seed1" / "run.json").read_bytes()
    assert not list((runs / "ppo_seed1").glob("checkpoints/*"))
    capsys.readouterr()
    again = seeds.main(["--algo", "ppo", "--seeds", "1,2", "--out", str(runs), "--resume",
                        *once])
    assert again == [str(runs / "ppo_seed1"), str(runs / "ppo_seed2")]
    assert (runs / "ppo_seed1" / "run.json").read_bytes() == record
    assert (runs / "ppo_seed2" / "final_model.zip").is_file()
    assert (f"python -m train.seeds: seed 1: its run has trained its whole budget: "
            f"{runs / 'ppo_seed1'}") in capsys.readouterr().err


@pytest.mark.parametrize("foreign", ["report.md", "figures/", "ppo_seed1.txt", ".hidden_seed1/"])
def test_an_out_holding_another_commands_files_is_refused_and_left(tmp_path, capsys, foreign):
    out = tmp_path / "out"
    path = out / foreign.rstrip("/")
    if foreign.endswith("/"):
        path.mkdir(parents=True)
    else:
        out.mkdir()
        path.write_text("not ours")
    with pytest.raises(SystemExit) as stop:
        seeds.main(["--algo", "ppo", "--seeds", "1", "--out", str(out), *TINY])
    assert stop.value.code == 2
    assert (f"--out {out} holds {path.name!r}, which is not a seed's run folder of python -m "
            "train.seeds") in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [path.name]


@pytest.mark.parametrize("args, named", [
    (["--seeds", "1,1"], "must not repeat"),
    (["--seeds", "1,x"], "'x' is not a whole number"),
    (["--seeds", "-1"], "--seeds"),
    (["--seeds", ","], "--seeds must list seeds"),
    (["--seeds", "1", "--workers", "0"], "--workers"),
    (["--seeds", "1", "--timesteps", "0"], "--timesteps"),
    (["--seeds", "1", "--set", "algorithm.gamma=2.0"], "algorithm.gamma"),
    (["--seeds", "1", "--config", "sac.yaml"], "does not match the config's algo"),
    (["--seeds", "1", "--ray-address", "localhost:1"], "--ray-address needs --backend ray"),
    (["--seeds", "1", "--resume"], "--resume"),
])
def test_bad_arguments_exit_2_before_anything_runs(tmp_path, capsys, args, named):
    out = tmp_path / "runs"
    with pytest.raises(SystemExit) as exit_:
        seeds.main(["--algo", "ppo", "--out", str(out), *args])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert not out.exists()


def test_a_seed_folder_with_a_run_or_foreign_files_is_refused(tmp_path, capsys):
    runs = tmp_path / "runs"
    (runs / "ppo_seed2").mkdir(parents=True)
    (runs / "ppo_seed2" / "run.json").write_text(json.dumps({"command": "python -m train x"}))
    (runs / "ppo_seed3").mkdir()
    (runs / "ppo_seed3" / "notes.txt").write_text("mine")
    for seed, text in (("1,2", "already holds a run"), ("3", "not empty")):
        with pytest.raises(SystemExit):
            seeds.main(["--algo", "ppo", "--seeds", seed, "--out", str(runs)])
        assert text in capsys.readouterr().err
    assert (runs / "ppo_seed3" / "notes.txt").read_text() == "mine"
    assert not (runs / "ppo_seed1").exists()  # nothing started: seed 2 was refused first


def test_sigterm_ends_both_training_workers(tmp_path):
    """SIGTERM to python -m train.seeds --workers 2 ends both trainings (no orphan runs on),
    exits 143 and says what is kept."""
    import os
    import subprocess
    import sys
    import time

    from processes import alive, terminate_when

    from eval.commandline import PROJECT_ROOT

    long = [t if t != "256" else "5000000" for t in TINY]  # far longer than the test waits
    process = subprocess.Popen(
        [sys.executable, "-m", "train.seeds", "--algo", "ppo", "--seeds", "1,2", "--workers",
         "2", "--out", str(tmp_path / "runs"), *long], cwd=PROJECT_ROOT,
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, start_new_session=True)
    workers, err = terminate_when(process, lambda: all(
        (tmp_path / "runs" / f"ppo_seed{s}" / "run.json").exists() for s in (1, 2)), 120)
    assert process.returncode == 143, err
    assert "terminated" in err and "--resume" in err and "Traceback" not in err, err
    time.sleep(2.0)
    assert not [pid for pid in workers if alive(pid)], os.listdir(tmp_path / "runs")
