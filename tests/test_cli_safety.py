"""The command lines refuse bad input before any work, never destroy what is not theirs, and stop
on Ctrl-C: eval, eval.paper and train, and their shared helpers (eval.commandline)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from processes import alive, children, terminate_when

from eval import paper, policies, runner
from eval.cli import main as eval_main
from eval.commandline import (
    CHECKSUMS,
    PROJECT_ROOT,
    OutputKind,
    UsageError,
    check_output,
    staged_output,
)
from train import run as train_run
from train.cli import main as train_main
from train.config import load_config


def _no_work(*args, **kwargs):
    raise AssertionError("the command started working before refusing its input")


@pytest.fixture
def places(tmp_path) -> dict:
    """Paths a careless user might give: a file, a folder of someone else's files, a run."""
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine too")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("algo: ppo\nalgorithm: {learning_rate: [\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump(load_config("ppo.yaml").to_dict()))
    (run / "run.json").write_text(json.dumps({"command": "python -m train --algo ppo",
                                              "seed": 0}))
    return {"FILE": afile, "UNDER_FILE": afile / "report", "FOREIGN": foreign,
            "BAD_YAML": bad_yaml, "RUN": run, "OUT": tmp_path / "out",
            "PACKAGE": PROJECT_ROOT / "eval", "ROOT": PROJECT_ROOT}


def _snapshot(tmp_path: Path) -> dict:
    return {str(p.relative_to(tmp_path)): p.read_bytes() if p.is_file() else None
            for p in sorted(tmp_path.rglob("*"))}


def _refused(main, argv: list[str], places: dict, tmp_path: Path, capsys, field: str) -> str:
    argv = [str(places.get(a, a)) for a in argv]
    before = _snapshot(tmp_path)
    capsys.readouterr()
    with pytest.raises(SystemExit) as caught:
        main(argv)
    err = capsys.readouterr().err
    assert caught.value.code == 2, err
    assert field in err and "Traceback" not in err, err
    assert _snapshot(tmp_path) == before  # nothing written, nothing removed
    return err


# --- python -m eval -----------------------------------------------------------------------------
EVAL_BASE = ["--policies", "pd", "--suite", "paper", "--no-progress", "--out", "OUT"]


@pytest.mark.parametrize("extra, field", [
    (["--episodes", "-3"], "--episodes"),
    (["--episodes", "0"], "--episodes"),
    (["--episodes", "five"], "--episodes"),
    (["--episodes", "5000"], "--episodes"),  # the paper suite has 11
    (["--workers", "0"], "--workers"),
    (["--workers", "100000"], "--workers"),
    (["--trajectories", "-1"], "--trajectories"),
    (["--trajectories", "1000000000"], "--trajectories"),
    (["--suite", "preset:train", "--episodes", "1000000000"], "--episodes"),
    (["--suite", "draw:ood", "--episodes", "1000000000"], "--episodes"),
    (["--suite", "draw:ood"], "--suite"),  # needs --episodes
    (["--suite", "draw:paper", "--episodes", "3"], "--suite"),  # not a drawn suite
    # an ad-hoc suite that would redraw a frozen suite's episodes
    (["--suite", "draw:stress", "--episodes", "10", "--seed", "4000000"], "--suite"),
    (["--suite", "preset:train", "--episodes", "10", "--seed", "2000990"], "--suite"),
    (["--seed", "-1"], "--seed"),
    (["--reference", "nonsense"], "--reference"),
    (["--policies", "pd,bogus"], "--policies"),
    (["--policies", ","], "--policies"),
    (["--suite", "no-such-suite"], "--suite"),
    (["--backend", "dask"], "--backend"),
    (["--ray-address", "127.0.0.1:6379"], "--ray-address"),  # without --backend ray
    (["--out", "FILE"], "--out"),
    (["--out", "UNDER_FILE"], "--out"),
    (["--out", "FOREIGN"], "--out"),
    (["--out", "PACKAGE"], "--out"),
    (["--out", "ROOT"], "--out"),
])
def test_eval_refuses_bad_arguments_before_work(monkeypatch, places, tmp_path, capsys, extra,
                                                field):
    monkeypatch.setattr(runner, "run_policies", _no_work)
    _refused(eval_main, EVAL_BASE + extra, places, tmp_path, capsys, field)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_ray_address_fails_fast(places, tmp_path, capsys):
    pytest.importorskip("ray", reason="Ray is not installed: pip install 'chute-env[ray]'")
    start = time.perf_counter()
    _refused(eval_main, EVAL_BASE + ["--backend", "ray", "--ray-address",
                                     f"127.0.0.1:{_free_port()}"], places, tmp_path, capsys,
             "--ray-address")
    assert time.perf_counter() - start < 60
    with pytest.raises(UsageError, match="HOST:PORT"):
        runner.run_policies([], [{}], backend="ray", ray_address="no-port")


def _eval_pd(out: Path, episodes: int) -> dict:
    return eval_main(["--policies", "pd", "--suite", "paper", "--episodes", str(episodes),
                      "--workers", "1", "--no-report", "--no-progress", "--out", str(out)])


def test_eval_replaces_only_its_own_output(tmp_path, capsys):
    out = tmp_path / "report"
    _eval_pd(out, 2)
    _eval_pd(out, 3)  # our own earlier output: replaced
    assert json.loads((out / "summary.json").read_text())["suite"]["episodes"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no staging left over
    (out / "thesis.tex").write_text("mine")  # now it holds a foreign file: refused
    with pytest.raises(SystemExit) as caught:
        _eval_pd(out, 2)
    assert caught.value.code == 2 and "thesis.tex" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "mine"
    assert json.loads((out / "summary.json").read_text())["suite"]["episodes"] == 3


def test_eval_interrupted_keeps_previous_output(monkeypatch, tmp_path, capsys):
    from eval import cli

    out = tmp_path / "report"
    _eval_pd(out, 2)
    before = _snapshot(tmp_path)

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "write_episodes", interrupted)
    with pytest.raises(SystemExit) as caught:
        _eval_pd(out, 3)
    assert caught.value.code == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    assert _snapshot(tmp_path) == before


def _in_a_terminal() -> None:
    """A child's SIGINT as a command typed in a terminal has it (not ignored, as a background
    job's is, which the test runner may be)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _ctrl_c(eval_args: list[str], delay_s: float, timeout_s: float, module: str = "eval"
            ) -> tuple[int, str, float]:
    """``python -m MODULE ARGS`` in its own process group, SIGINT to the group (what Ctrl-C
    does) after ``delay_s``: its exit status, its stderr and the seconds it took to exit."""
    process = subprocess.Popen(
        [sys.executable, "-m", module, *eval_args], cwd=PROJECT_ROOT, stderr=subprocess.PIPE,
        text=True, start_new_session=True, preexec_fn=_in_a_terminal)
    time.sleep(delay_s)
    start = time.perf_counter()
    os.killpg(process.pid, signal.SIGINT)
    try:
        _, err = process.communicate(timeout=timeout_s)
    finally:
        process.kill()
    return process.returncode, err, time.perf_counter() - start


def test_ctrl_c_stops_a_pool_of_workers_at_once(tmp_path):
    """SIGINT to the process group (what Ctrl-C does) during eval --workers 2."""
    out = tmp_path / "report"
    returncode, err, seconds = _ctrl_c(
        ["--policies", "pd", "--suite", "preset:train", "--episodes", "20000", "--seed",
         "5000000", "--workers", "2", "--no-report", "--no-progress", "--out", str(out)],
        8.0, 30)  # 8 s: the suite drawn, the workers started
    assert returncode == 130, err
    assert seconds < 5.0
    assert "interrupted" in err and "Traceback" not in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_ctrl_c_python_had_to_drop_still_interrupts(capsys):
    """A KeyboardInterrupt raised inside a weakref callback cannot propagate (Python prints
    "Exception ignored" and runs on); run_main delivers it again, so the command stops."""
    import weakref

    from eval.commandline import run_main

    class Thing:
        pass

    def body():
        thing = Thing()
        keep = weakref.ref(thing, lambda ref: (_ for _ in ()).throw(KeyboardInterrupt))
        del thing  # the callback raises: dropped by Python
        for _ in range(1000):  # the interrupt arrives at the next bytecode
            time.sleep(0.001)
        return keep

    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(SystemExit) as stopped:
            run_main("prog", body)
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert stopped.value.code == 130
    err = capsys.readouterr().err
    assert err == "prog: interrupted; nothing was written\n", err


def test_ctrl_c_while_a_command_loads_is_one_line(monkeypatch, capsys):
    """While ``python -m`` locates our module (argv[0] is "-m") the package makes Ctrl-C exit
    130 in one line; run_main then takes over; a plain import or an ignored SIGINT (a
    background job's) changes no handler."""
    import importlib

    import eval as package
    from eval import commandline, loading

    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        monkeypatch.setattr(sys, "argv", ["prog"])
        importlib.reload(package)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a background job's: left as it is
        monkeypatch.setattr(sys, "argv", ["-m"])
        importlib.reload(package)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        signal.signal(signal.SIGINT, signal.default_int_handler)
        importlib.reload(package)
        handler = signal.getsignal(signal.SIGINT)

        def exit_now(code):  # the handler's os._exit, without ending the test's process
            raise SystemExit(code)

        monkeypatch.setattr(loading.os, "_exit", exit_now)
        with pytest.raises(SystemExit) as stop:
            handler(signal.SIGINT, None)
        assert stop.value.code == 130
        assert capsys.readouterr().err == (
            "python -m eval: interrupted while loading; nothing was written\n")
        assert commandline.run_main("prog", lambda: 1) == 1
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, inherited)


@pytest.mark.parametrize("module, argv", [
    ("eval.oracle", ["--suite", "paper", "--out", "OUT"]),
    ("eval.benchmark", ["--suites", "paper", "--out", "OUT/b.md"]),
    ("train.seeds", ["--algo", "ppo", "--seeds", "1", "--out", "OUT"])])
def test_ctrl_c_while_loading_names_the_command(module, argv, tmp_path):
    """A run that would take long (not --help, which may end before the signal), interrupted
    0.3 s in, while its modules load: one line naming the command run, status 130."""
    argv = [str(tmp_path / "o") if a == "OUT" else a.replace("OUT", str(tmp_path))
            for a in argv]
    returncode, err, _ = _ctrl_c(argv, 0.3, 60, module)
    assert returncode == 130, err
    assert err.startswith(f"python -m {module}: interrupted") and "Traceback" not in err, err


def test_ctrl_c_early_in_a_command_is_never_a_traceback(tmp_path):
    """Ctrl-C half a second in (the modules still loading) and two seconds in, in one process
    (the pool's instant of starting its workers, which ignores Ctrl-C, is not this test's: a
    signal there would be lost and the command end normally)."""
    for delay in (0.5, 2.0):
        returncode, err, _ = _ctrl_c(["--policies", "pd", "--suite", "paper", "--no-progress",
                                      "--workers", "1", "--out", str(tmp_path / "report")],
                                     delay, 60)
        assert returncode == 130, err
        assert "interrupted" in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


# --- python -m eval.paper -----------------------------------------------------------------------
@pytest.mark.parametrize("extra, field", [
    (["--control-rate-hz", "nan"], "--control-rate-hz"),
    (["--control-rate-hz", "inf"], "--control-rate-hz"),
    (["--control-rate-hz", "0"], "--control-rate-hz"),
    (["--control-rate-hz", "-5"], "--control-rate-hz"),
    (["--control-rate-hz", "2"], "--control-rate-hz"),
    (["--control-rate-hz", "1e9"], "--control-rate-hz"),
    (["--control-rate-hz", "fast"], "--control-rate-hz"),
    (["--out", "FILE"], "--out"),
    (["--out", "FOREIGN"], "--out"),
    (["--out", "PACKAGE"], "--out"),
])
def test_paper_refuses_bad_arguments_before_work(monkeypatch, places, tmp_path, capsys, extra,
                                                 field):
    monkeypatch.setattr(paper, "reproduce", _no_work)
    _refused(paper.main, ["--out", "OUT"] + extra, places, tmp_path, capsys, field)


# --- python -m train ----------------------------------------------------------------------------
@pytest.mark.parametrize("extra, field", [
    (["--timesteps", "0"], "--timesteps"),
    (["--timesteps", "-5"], "--timesteps"),
    (["--seed", "-1"], "--seed"),
    (["--set", "training.eval_episodes=0"], "training.eval_episodes"),
    (["--set", "training.eval_freq=-1"], "training.eval_freq"),
    (["--set", "algorithm.n_steps=0"], "algorithm.n_steps"),
    (["--set", "algorithm.learning_rate=-1.0"], "algorithm.learning_rate"),
    (["--set", "algorithm.learning_rate=.nan"], "algorithm.learning_rate"),
    (["--set", "algorithm.gamma=1.5"], "algorithm.gamma"),
    (["--set", "algorithm.batch_size=100000"], "algorithm.batch_size"),
    (["--set", "algorithm.policy_kwargs={net_arch: 5}"], "algorithm"),
    (["--set", "algorithm.gamma=["], "--set"),
    (["--set", "env.num_envs=0"], "env.num_envs"),
    (["--set", "env.control_rate_hz=0.0"], "control_rate_hz"),
    (["--config", "BAD_YAML"], "not valid YAML"),
    (["--config", "missing.yaml"], "missing.yaml"),
    (["--algo", "sac", "--config", "ppo.yaml"], "does not match"),
    (["--algo", "sac", "--timesteps", "100"], "algorithm.learning_starts"),
    (["--out", "FILE"], "--out"),
    (["--out", "FOREIGN"], "--out"),
    (["--out", "PACKAGE"], "--out"),
    (["--out", "RUN"], "--resume"),  # an existing run without --resume
    (["--out", "FOREIGN", "--resume"], "not a run folder"),
    (["--out", "RUN", "--resume"], "no complete checkpoint"),
    (["--out", "RUN", "--resume", "--set", "algorithm.learning_rate=1.0e-4"],
     "algorithm.learning_rate"),
    (["--out", "RUN", "--resume", "--set", "env.control_rate_hz=2.5"], "env.control_rate_hz"),
    (["--out", "RUN", "--resume", "--seed", "3"], "seed"),
])
def test_train_refuses_bad_arguments_before_work(monkeypatch, places, tmp_path, capsys, extra,
                                                 field):
    monkeypatch.setattr(train_run, "train", _no_work)
    _refused(train_main, ["--algo", "ppo", "--out", "OUT", "--no-progress"] + extra, places,
             tmp_path, capsys, field)


# --- the output-folder rule ---------------------------------------------------------------------
KIND = OutputKind("python -m tool", "record.json", ("record.json", "table.csv", "figures",
                                                    "figures/*.png"))


def _own_output(out: Path) -> None:
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "a.png").write_bytes(b"png")
    (out / "record.json").write_text(json.dumps({"command": "python -m tool --x 1"}))


def test_output_rule_replaces_only_our_own_earlier_output(tmp_path):
    out = tmp_path / "out"
    check_output(out, KIND)  # missing: fine
    out.mkdir()
    check_output(out, KIND)  # empty: fine
    out.rmdir()
    _staged_own_output(out)
    with staged_output(out, KIND) as staging:
        (staging / "record.json").write_text(json.dumps({"command": "python -m tool --x 2"}))
    assert json.loads((out / "record.json").read_text())["command"].endswith("2")
    assert not (out / "figures").exists()  # the earlier output was replaced as a whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("spoil", ["foreign file", "foreign subfolder", "not our marker",
                                   "no marker"])
def test_output_rule_keeps_anything_else(tmp_path, spoil):
    out = tmp_path / "out"
    _own_output(out)
    if spoil == "foreign file":
        (out / "notes.txt").write_text("mine")
    elif spoil == "foreign subfolder":
        (out / "figures" / "raw").mkdir()
    elif spoil == "not our marker":
        (out / "record.json").write_text(json.dumps({"command": "make thesis"}))
    else:
        (out / "record.json").unlink()
    before = _snapshot(tmp_path)
    with pytest.raises(UsageError, match="--out"):
        check_output(out, KIND)
    assert _snapshot(tmp_path) == before


def test_output_rule_refuses_files_links_and_the_source_tree(tmp_path):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(tmp_path)
    for path, message in ((afile, "is a file"), (afile / "sub", "cannot be created"),
                          (link, "symbolic link"), (PROJECT_ROOT / "train", "source"),
                          (PROJECT_ROOT / "eval" / "new", "source"), (PROJECT_ROOT, "own")):
        with pytest.raises(UsageError, match=message):
            check_output(path, KIND)
    assert afile.read_text() == "mine"
    with pytest.raises(UsageError, match="is not empty"):
        check_output(tmp_path, None)  # a command that never replaces: only missing or empty


def _staged_own_output(out: Path) -> None:
    with staged_output(out, KIND) as staging:
        _own_output(staging)
        (staging / "table.csv").write_text("a,b\n1,2\n")


def test_staged_output_records_each_file_as_sha256sum_checks_it(tmp_path):
    out = tmp_path / "out"
    _staged_own_output(out)
    listed = [line.split("  ")[1] for line in (out / CHECKSUMS).read_text().splitlines()]
    assert listed == ["figures/a.png", "record.json", "table.csv"]
    check = subprocess.run(["sha256sum", "-c", "--quiet", CHECKSUMS], cwd=out,
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    _staged_own_output(out)  # unchanged: replaced


@pytest.mark.parametrize("edit", ["edited", "removed", "added", "added link", "added pipe",
                                  "made a link", "record edited", "record unreadable",
                                  "record blank line", "record duplicate", "record dangling link",
                                  "record pipe"])
def test_output_edited_by_hand_is_kept(tmp_path, edit):
    out = tmp_path / "out"
    _staged_own_output(out)
    if edit == "edited":
        (out / "table.csv").write_text("a,b\n1,3\n")  # the user's own correction
    elif edit == "removed":
        (out / "figures" / "a.png").unlink()
    elif edit == "added":
        (out / "figures" / "b.png").write_bytes(b"a name the command writes, not its file")
    elif edit == "added link":
        (out / "figures" / "b.png").symlink_to(tmp_path / "nowhere")
    elif edit == "added pipe":
        os.mkfifo(out / "figures" / "b.png")
    elif edit == "made a link":  # to a copy outside with the same bytes
        (tmp_path / "copy.csv").write_bytes((out / "table.csv").read_bytes())
        (out / "table.csv").unlink()
        (out / "table.csv").symlink_to(tmp_path / "copy.csv")
    elif edit == "record blank line":
        (out / CHECKSUMS).write_text((out / CHECKSUMS).read_text() + "\n")
    elif edit == "record duplicate":  # sha256sum -c would fail on the first line
        (out / CHECKSUMS).write_text(f"{'0' * 64}  table.csv\n" + (out / CHECKSUMS).read_text())
    elif edit in ("record dangling link", "record pipe"):  # a pipe would hang a reader
        (out / CHECKSUMS).unlink()
        if edit == "record pipe":
            os.mkfifo(out / CHECKSUMS)
        else:
            (out / CHECKSUMS).symlink_to(tmp_path / "nowhere")
    elif edit == "record edited":
        (out / CHECKSUMS).write_text((out / CHECKSUMS).read_text().replace("a", "b", 1))
    else:
        (out / CHECKSUMS).write_bytes(b"\xff\xfe")
    expected = {"edited": "table.csv", "removed": "figures/a.png", "added": "figures/b.png",
                "added link": "figures/b.png", "added pipe": "figures/b.png",
                "made a link": "table.csv", "record blank line": CHECKSUMS,
                "record duplicate": CHECKSUMS, "record dangling link": CHECKSUMS,
                "record pipe": CHECKSUMS,
                "record edited": "figures/a.png", "record unreadable": CHECKSUMS}[edit]
    before = _snapshot(tmp_path)
    with pytest.raises(UsageError, match=f"changed since this command wrote them \\({expected}"):
        check_output(out, KIND)
    assert _snapshot(tmp_path) == before


def test_a_pipe_as_the_marker_is_not_read(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "record.json")  # reading it would wait for a writer forever
    with pytest.raises(UsageError, match="is not an earlier output of this command"):
        check_output(out, KIND)


def test_an_output_folder_has_the_permissions_of_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        _staged_own_output(tmp_path / "out")
    finally:
        os.umask(previous)
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o755  # not mkdtemp's private 0o700


def test_output_changed_during_the_run_is_kept(tmp_path):
    out = tmp_path / "out"
    _own_output(out)
    with pytest.raises(UsageError, match="changed during the run") as caught:
        with staged_output(out, KIND) as staging:
            (staging / "record.json").write_text(json.dumps({"command": "python -m tool"}))
            (out / "notes.txt").write_text("written meanwhile")
    assert (out / "notes.txt").read_text() == "written meanwhile"
    assert str(staging) in str(caught.value) and (staging / "record.json").exists()


def test_staged_output_error_leaves_previous_output(tmp_path):
    out = tmp_path / "out"
    _own_output(out)
    before = _snapshot(tmp_path)
    with pytest.raises(RuntimeError):
        with staged_output(out, KIND) as staging:
            (staging / "record.json").write_text("{}")
            raise RuntimeError("a worker failed")
    assert _snapshot(tmp_path) == before


# --- --help --------------------------------------------------------------------------------------
COMMANDS = {"python -m eval": "eval.cli", "python -m eval.oracle": "eval.oracle.cli",
            "python -m eval.oracle_cost": "eval.oracle_cost",
            "python -m eval.benchmark": "eval.benchmark.cli",
            "python -m eval.crossover": "eval.crossover",
            "python -m eval.reachable": "eval.reachable",
            "python -m eval.reports.publish": "eval.reports.publish",
            "python -m eval.model_error": "eval.model_error", "python -m eval.paper": "eval.paper",
            "python -m eval.suites": "eval.suites", "python -m train": "train.cli",
            "python -m train.seeds": "train.seeds", "python -m train.zoo": "train.zoo",
            "python -m chute_env.bench": "chute_env.bench"}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_answers_help_with_whole_sentences(command, capsys):
    """``--help`` prints the usage and a description whose first paragraph ends its sentence
    (argparse %-formats every help text: a bare "%" in one is a traceback), and exits 0."""
    import importlib

    with pytest.raises(SystemExit) as stop:
        importlib.import_module(COMMANDS[command]).main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage:")
    paragraphs = out.split("\n\n")
    assert paragraphs[1].strip().endswith("."), paragraphs[1]


# --- files that are not text, outputs in the project, empty options -----------------------------
@pytest.fixture
def binary(tmp_path) -> Path:
    path = tmp_path / "garbage.json"
    path.write_bytes(bytes(range(128, 256)) * 2)  # not UTF-8
    return path


def test_files_that_are_not_text_are_refused_naming_them(tmp_path, binary, capsys):
    """A suite file, a training config and a run folder's config.yaml that are not UTF-8."""
    with pytest.raises(SystemExit) as stop:
        eval_main(["--policies", "pd", "--suite", str(binary), "--episodes", "1",
                   "--out", str(tmp_path / "o"), "--no-progress"])
    assert stop.value.code == 2 and "not UTF-8" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        train_main(["--algo", "ppo", "--config", str(binary), "--out", str(tmp_path / "t")])
    assert stop.value.code == 2 and f"config {binary}: cannot be read (not UTF-8 text)" in \
        capsys.readouterr().err
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_bytes(binary.read_bytes())
    with pytest.raises(ValueError, match="config.yaml: not UTF-8 text"):
        policies.resolve_policy(str(run))
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()


def test_an_empty_config_option_is_refused(tmp_path, capsys):
    from train import seeds

    for main, extra in ((train_main, []), (seeds.main, ["--seeds", "1"])):
        with pytest.raises(SystemExit) as stop:
            main(["--algo", "ppo", "--config", "", "--out", str(tmp_path / "t"), *extra])
        assert stop.value.code == 2 and "--config is empty" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("out", ["", ".", "eval"])
def test_seed_runs_are_never_written_into_the_project(out, capsys, monkeypatch):
    from train import seeds

    monkeypatch.setattr(seeds, "run", _no_work)
    with pytest.raises(SystemExit) as stop:
        seeds.main(["--algo", "ppo", "--seeds", "1", "--out", out])
    assert stop.value.code == 2 and "the project's own folder" in capsys.readouterr().err


def test_sigterm_ends_the_workers_and_exits_143(tmp_path):
    """SIGTERM to the command alone (a scheduler's stop): its pool workers end with it."""
    out = tmp_path / "report"
    process = subprocess.Popen(
        [sys.executable, "-m", "eval", "--policies", "pd", "--suite", "preset:train",
         "--episodes", "20000", "--seed", "5000000", "--workers", "2", "--no-report",
         "--no-progress", "--out", str(out)], cwd=PROJECT_ROOT, stderr=subprocess.PIPE,
        text=True, start_new_session=True)
    workers, err = terminate_when(process, lambda: len(children(process.pid)) >= 2, 60,
                                  settle_s=3.0)  # the workers started flying
    assert process.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err, err
    time.sleep(1.0)
    assert not [pid for pid in workers if alive(pid)]
    assert not out.exists()


def _dead_pid() -> int:
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


@pytest.mark.parametrize("command", ["eval", "crossover", "train"])
def test_one_writer_per_output(command, tmp_path, capsys):
    """A second writer of an output is refused at once, naming the holder; a lock whose process
    has ended is taken over; a file in the lock's place that is not a lock is left alone."""
    from eval import crossover
    from eval.cli import main as eval_main
    from train.cli import main as train_main

    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    argv = {"eval": ["--policies", "pd", "--suite", "paper", "--episodes", "1", "--workers",
                     "1", "--no-report", "--no-progress", "--out", str(out)],
            "crossover": ["--policies", "pd", "--suite", "paper", "--episodes", "1",
                          "--authorities", "1", "--radii", "100", "--workers", "1",
                          "--no-progress", "--out", str(out)],
            "train": ["--algo", "ppo", "--timesteps", "128", "--out", str(out), "--no-progress",
                      "--set", "env.num_envs=2", "--set", "algorithm.n_steps=64",
                      "--set", "algorithm.batch_size=64", "--set", "training.eval_freq=128",
                      "--set", "training.eval_episodes=1",
                      "--set", "training.checkpoint_freq=128"]}[command]
    main = {"eval": eval_main, "crossover": crossover.main, "train": train_main}[command]
    lock.write_text(json.dumps({"pid": os.getppid(), "command": "python -m eval --out out"}))
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and f"pid {os.getppid()}" in err and "being written" in err
    assert not out.exists() and lock.exists()
    dead = _dead_pid()
    for foreign in ("not a lock", '{"pid": 99999999999}', '{"pid": -1}', '{"pid": 0}',
                    '{"pid": "123"}', '{"pid": 1.5}', '{"pid": true}', "[1, 2]",
                    # a dead pid in another tool's JSON is not our stale lock: kept, not deleted
                    json.dumps({"pid": dead, "tool": "my other tool"}) + "\n",
                    json.dumps({"pid": dead}),
                    json.dumps({"pid": dead, "command": "x", "tool": "my other tool"}),
                    json.dumps({"pid": dead, "command": ["python", "-m", "eval"]})):
        lock.write_text(foreign)
        with pytest.raises(SystemExit):
            main(argv)
        err = capsys.readouterr().err
        assert "is not a lock of these commands" in err and "Traceback" not in err
        assert lock.read_text() == foreign
    lock.write_text(json.dumps({"pid": _dead_pid(), "command": "killed"}))
    main(argv)  # stale: taken over, and released at the end
    assert out.exists() and not lock.exists()


def test_an_output_without_its_checksums_is_kept(tmp_path):
    """Our marker alone does not make a folder ours: without SHA256SUMS its files cannot be told
    the command's own (a hand-written report beside an old marker stays)."""
    out = tmp_path / "out"
    _staged_own_output(out)
    (out / CHECKSUMS).unlink()
    (out / "table.csv").write_text("the user's own table\n")
    before = _snapshot(tmp_path)
    with pytest.raises(UsageError, match=f"changed since this command wrote them \\({CHECKSUMS}"):
        check_output(out, KIND)
    assert _snapshot(tmp_path) == before


def test_a_pipe_in_place_of_the_lock_is_not_read(tmp_path, capsys):
    from eval import crossover

    os.mkfifo(tmp_path / ".out.lock")  # reading it would wait for a writer forever
    with pytest.raises(SystemExit) as exit_:
        crossover.main(["--policies", "pd", "--suite", "paper", "--episodes", "1",
                        "--out", str(tmp_path / "out"), "--no-progress"])
    assert exit_.value.code == 2 and "is not a lock" in capsys.readouterr().err


def test_the_shipped_benchmark_is_guarded_through_links_and_dots(tmp_path, capsys):
    from eval import benchmark
    from eval.benchmark import cli as benchmark_cli

    link = tmp_path / "link"
    link.symlink_to(benchmark.PRETRAINED_DIR)
    dotted = benchmark.PRETRAINED_DIR / ".." / benchmark.PRETRAINED_DIR.name / "BENCHMARK.md"
    for argv in (["--out", str(link / "BENCHMARK.md")], ["--out", str(dotted)],
                 ["--out", str(tmp_path / "b.md"), "--cache", str(link / "benchmark.json")]):
        with pytest.raises(SystemExit) as exit_:
            benchmark_cli.main(["--suites", "paper", "--classical", "pd", "--episodes", "1", *argv])
        assert exit_.value.code == 2 and "--shipped" in capsys.readouterr().err


def test_an_out_that_climbs_out_of_a_missing_folder_is_refused_first(tmp_path):
    """--out a/missing/../b: nothing to climb out of, refused before any work, nothing made;
    a '..' after folders that exist is taken."""
    with pytest.raises(UsageError, match="does not exist, so '..' after it leads nowhere"):
        check_output(tmp_path / "a" / "missing" / ".." / "b", None)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "a").mkdir()
    check_output(tmp_path / "a" / ".." / "b", None)


LONG = "y" * 5000


@pytest.mark.parametrize("module, argv", [
    ("eval.cli", ["--suite", LONG]), ("eval.cli", ["--policies", LONG, "--suite", "paper"]),
    ("eval.cli", ["--suite", "paper", "--policies", "pd", "--out", LONG]),
    ("eval.oracle.cli", ["--suite", LONG]), ("eval.crossover", ["--suite", LONG]),
    ("eval.reachable", ["--suite", LONG]), ("train.cli", ["--algo", "ppo", "--out", LONG]),
    ("train.cli", ["--algo", "ppo", "--config", LONG, "--out", "x"])])
def test_a_5000_character_value_is_one_short_line(module, argv, refused, tmp_path,
                                                   monkeypatch):
    """Never a traceback (a path too long for the system) nor a screenful of the value."""
    import importlib

    monkeypatch.chdir(tmp_path)
    err = refused(importlib.import_module(module).main, argv)
    assert err.count("\n") == 1 and len(err) <= 1100
