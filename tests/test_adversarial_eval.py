"""The adversarial pass on the evaluation (Issue 31): each input below once gave a wrong figure,
a traceback or a hang; now a one-line refusal (exit 2) or a ValueError naming the argument."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from eval import api, policies
from eval.benchmark.cli import main as benchmark_main
from eval.cli import main as eval_main
from eval.oracle.cli import main as oracle_main
from eval.paper import main as paper_main
from eval.suites import SuiteError, load_suite, write_suite

ROOT = Path(__file__).resolve().parent.parent
HERE = __name__  # the user policies below are importable by this name
FLY = ["--suite", "paper", "--episodes", "1", "--workers", "1", "--no-report", "--no-progress"]


# --- S1: a run folder may not take a catalogue name ----------------------------------------------
@pytest.mark.parametrize("name", ["zero", "pd", "PD", "sac"])
def test_a_run_folder_may_not_take_a_catalogue_name(name, tmp_path, refused):
    """A run folder named zero (or pd) once took the unguided row's (the reference's) place, so
    the unguided descent never flew."""
    folder = tmp_path / name
    shutil.copytree(ROOT / "agents" / "pretrained" / "ppo", folder)
    err = refused(eval_main, ["--policies", str(folder), *FLY, "--out", str(tmp_path / "o")])
    assert f"the catalogue's policy {name.lower()!r}, which it is not" in err


@pytest.mark.parametrize("name, row", [
    ("hindsight", "python -m eval.crossover's hindsight envelope"),
    ("oracle", "the clairvoyant oracle's row"), ("Oracle", "the clairvoyant oracle's row")])
def test_a_run_folder_may_not_take_a_reference_rows_name(name, row, tmp_path, refused):
    """A run folder named hindsight was flown by eval.crossover and its column replaced by the
    envelope; one named oracle stood beside the oracle's row under the same name."""
    from eval.crossover import main as crossover_main

    folder = tmp_path / name
    shutil.copytree(ROOT / "agents" / "pretrained" / "ppo", folder)
    said = f"policy {str(folder)!r} would be named {name!r}, the name of {row}; rename it"
    for main in (eval_main, crossover_main):
        assert said in refused(main, ["--policies", f"pd,{folder}", *FLY[:6], "--no-progress",
                                      "--out", str(tmp_path / "o")])
    with pytest.raises(ValueError, match="^" + re.escape(said)):
        api.evaluate(["pd", str(folder)], "paper", episodes=1)


def test_the_shipped_folder_keeps_its_catalogue_name():
    spec = policies.resolve_policy(str(ROOT / "agents" / "pretrained" / "ppo"))
    assert spec.name == "ppo"


def test_a_policy_spec_may_not_take_a_catalogue_name():
    impostor = replace(policies.resolve_policy("pd"), name="zero")
    with pytest.raises(ValueError, match="catalogue's policy 'zero', which it is not"):
        api.evaluate([impostor], "paper", episodes=1)


# --- S3, S4, T9: what evaluate() is given is checked as the command line checks it ---------------
def test_evaluate_checks_a_suite_object_as_a_suite_file():
    paper = load_suite("paper")
    cases = [
        (replace(paper, name="train-heldout", version=2), r"a frozen suite's \(train-heldout\)"),
        (replace(paper, name="../../evil", source=""), "'name' must be 1-100 letters"),
        (replace(paper, labels=paper.labels[:3]), "'labels' must be a list of 11 strings"),
        (replace(paper, name="mine"), "source 'named' is a frozen suite's"),
        (replace(paper, name="mine", source=5), "'source' must be a string, got int"),
        (replace(paper, name="mine", source="", episodes=None),
         "'episodes' must be a list of conditions, got NoneType"),
        (replace(paper, name="mine", source="", episodes=[{"offset_m": 0.0}] * 11),
         "non-empty list of chute_env.conditions.Conditions"),
        (replace(paper, name="mine", source="", description=5),
         "'description' must be a string, got int"),
        (replace(paper, name="mine", source="", generator=[1]),
         "'generator' must be an object, got list"),
        (replace(paper, name="mine", source="", version="1"), "'version' must be an integer"),
    ]
    for suite, message in cases:
        with pytest.raises(ValueError, match=message):
            api.evaluate(["pd"], suite, episodes=1)


@pytest.mark.parametrize("suite", ["paper", "suite object"])
def test_evaluate_refuses_more_episodes_than_the_suite_holds(suite):
    given = load_suite("paper") if suite == "suite object" else suite
    with pytest.raises(ValueError, match=r"episodes must be <= 11 \(the size of suite paper\), "
                                         "got 12"):
        api.evaluate(["pd"], given, episodes=12)


def test_evaluate_names_a_bad_reference():
    with pytest.raises(ValueError, match="reference must be policy names or "
                                         "eval.policies.PolicySpec, got NoneType"):
        api.evaluate(["pd"], "paper", episodes=1, reference=None)


def test_a_frozen_suite_name_in_other_case_is_refused(tmp_path):
    suite = load_suite("paper")
    path = tmp_path / "mine.json"
    write_suite(replace(suite, name="Paper"), path)
    with pytest.raises(SuiteError, match=r"'Paper' is a frozen suite's \(paper\)"):
        load_suite(str(path))


# --- T1: an output that cannot be written is refused before any work -----------------------------
@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="Linux /proc")
@pytest.mark.parametrize("command", ["eval", "paper", "oracle", "benchmark"])
@pytest.mark.parametrize("out", ["/proc/x", "/sys/x"])
def test_an_output_that_cannot_be_written_is_refused(command, out, refused):
    main, argv = {
        "eval": (eval_main, ["--policies", "pd", *FLY]),
        "paper": (paper_main, ["--no-figures"]),
        "oracle": (oracle_main, ["--suite", "paper", "--episodes", "1", "--full-sample", "0"]),
        "benchmark": (benchmark_main, ["--suites", "paper", "--classical", "pd",
                                       "--episodes", "1", "--workers", "1"]),
    }[command]
    start = time.perf_counter()
    err = refused(main, [*argv, "--out", out + (".md" if command == "benchmark" else "")])
    assert f"--out {out}" in err and "cannot be written" in err
    assert time.perf_counter() - start < 20.0  # before the work, not after it


# --- T4, T5, T6, H3: user code that raises anything, or blocks, while the policy is built ---------
class HoldStill:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(np.atleast_2d(observation)), 1), dtype=np.float32), state


class Stop(BaseException):
    """Not an Exception: an except Exception clause lets it through."""


class EnvKwargsRaise(HoldStill):
    @property
    def env_kwargs(self):
        raise RuntimeError("no settings")


class TrainedOnDict(HoldStill):
    trained_on = {"offset_m": [0, 1]}


class PredictStops(HoldStill):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise Stop("stop")


class StopsLater(HoldStill):
    calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        StopsLater.calls += 1
        if StopsLater.calls > 3:
            raise Stop("late stop")
        return super().predict(observation, state, episode_start, deterministic)


def make_generator_exit():
    raise GeneratorExit("closed")


def make_slowly():
    time.sleep(3.0)
    return HoldStill()


env_kwargs_raise, trained_on_dict = EnvKwargsRaise(), TrainedOnDict()
predict_stops, stops_later = PredictStops(), StopsLater()


@pytest.mark.parametrize("attribute, message", [
    ("env_kwargs_raise", "reading its env_kwargs failed: RuntimeError: no settings"),
    ("trained_on_dict", "trained_on must name its training distribution: a preset name or a "
                        "Randomization, got dict"),
    ("predict_stops", r"predict\(\) failed on a batch of 16 observations .*: Stop: stop"),
    ("make_generator_exit", r"make_generator_exit\(\) failed: GeneratorExit: closed"),
])
def test_user_code_that_raises_anything_is_refused_by_name(attribute, message):
    with pytest.raises(ValueError, match=message) as caught:
        policies.resolve_policy(f"{HERE}:{attribute}")
    assert f"{HERE}:{attribute}" in str(caught.value)


def test_a_base_exception_while_flying_stops_the_run_naming_it(tmp_path, refused):
    err = refused(eval_main, ["--policies", f"{HERE}:stops_later", *FLY, "--out",
                              str(tmp_path / "o")])
    assert f"policy '{HERE}:stops_later' failed while flying episodes 0 to 0: Stop: late " \
           "stop" in err


def test_building_a_policy_is_held_to_the_timeout(tmp_path, monkeypatch, refused):
    (tmp_path / "blocks_at_import.py").write_text("import time\ntime.sleep(3.0)\n"
                                                   "policy = None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for target in (f"{HERE}:make_slowly", "blocks_at_import:policy"):
        start = time.perf_counter()
        err = refused(eval_main, ["--policies", target, *FLY, "--policy-timeout-s", "0.5",
                                  "--out", str(tmp_path / "o")])
        assert target in err and "building the policy (its import and factory) took more " \
                                 "than 0.5 s (--policy-timeout-s)" in err
        assert time.perf_counter() - start < 2.5


# --- H1, H2: a worker that dies, or whose policy raises anything, ends the run -------------------
WORKER_POLICY = """
import multiprocessing, os
import numpy as np

class Policy:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if multiprocessing.parent_process() is not None:  # in a worker, not at the probe
            {action}
        return np.zeros((len(observation), 1), dtype=np.float32), state

class Stop(BaseException):
    pass

policy = Policy()
"""


@pytest.mark.parametrize("action, message", [
    # the exit code when the pool still holds the ended process, else "?"
    ("os._exit(3)", r"a worker process ended without its result \(exit code (3|\?)"),
    ("raise Stop('in a worker')", "failed while flying episodes .*: Stop: in a worker")])
def test_a_failing_worker_ends_the_run_naming_the_policy(action, message, tmp_path):
    (tmp_path / "worker_policy.py").write_text(
        textwrap.dedent(WORKER_POLICY).replace("{action}", action))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run(
        [sys.executable, "-m", "eval", "--policies", "pd,worker_policy:policy", "--suite",
         "train-heldout", "--episodes", "40", "--workers", "2", "--no-report", "--no-progress",
         "--out", str(tmp_path / "o")], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=300)
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("python -m eval: error: ") and "worker_policy:policy" in last
    assert "Traceback" not in done.stderr
    assert re.search(message, last), last


EXITS_AT_ONCE = """
import json
import os

class Policy:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        os._exit(7)

policy = Policy()
"""


def test_a_policy_that_ends_the_interpreter_ends_the_command_as_documented(tmp_path, capsys):
    """--policy-timeout-s's help (and docs/evaluation.md) say it: a user policy calling
    os._exit in the command's own process (its first check) ends the command with its own exit
    status, as one ignoring SIGALRM is not held to the timeout."""
    with pytest.raises(SystemExit):
        eval_main(["--help"])
    assert "ends the interpreter itself with os._exit ends the command with its own exit " \
           "status" in " ".join(capsys.readouterr().out.split())
    assert "ends the interpreter itself (`os._exit`)" in " ".join(
        (ROOT / "docs" / "evaluation.md").read_text().split())
    (tmp_path / "exits_at_once.py").write_text(EXITS_AT_ONCE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-m", "eval", "--policies", "exits_at_once:policy",
                           *FLY, "--out", str(tmp_path / "o")], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 7, done.stderr
    assert not (tmp_path / "o").exists()


# --- the flight agent's alias ----------------------------------------------------------------
def test_flight_agent_names_the_shipped_flight_agent_whatever_it_is_called(tmp_path, refused):
    from agents.catalogue import learned_configurations

    answer = next(c for c in learned_configurations().values() if "flight_agent" in c.aliases)
    assert answer.is_shipped and answer.setting == "flight-v2"
    for token in ("flight_agent", "FLIGHT_AGENT", " flight_agent "):
        spec = policies.resolve_policy(token)
        assert spec.name == answer.name and Path(spec.target) == answer.folder
    # a run folder may not take the alias either
    folder = tmp_path / "flight_agent"
    shutil.copytree(ROOT / "agents" / "pretrained" / "ppo", folder)
    err = refused(eval_main, ["--policies", str(folder), *FLY, "--out", str(tmp_path / "o")])
    assert f"the catalogue's policy {answer.name!r}, which it is not" in err


@pytest.mark.parametrize("entry, message", [
    ({"aliases": "flight_agent"}, "aliases must be a list of names"),
    ({"aliases": [3]}, "aliases must be a list of names"),
    ({"aliases": ["x"], "area": "experiments"}, "only a shipped agent"),
    ({"aliases": ["pid"]}, "names given twice"),
])
def test_a_configurations_aliases_are_checked(entry, message, tmp_path, monkeypatch):
    import json

    from agents import catalogue

    raw = json.loads(catalogue.CATALOGUE_FILE.read_text())
    configuration = raw["configurations"]["ppo_flight_mission_full"]
    configuration.update(entry)
    if configuration["area"] == "experiments":
        configuration.pop("question")
        configuration["runs"] = ["experiments/x"]
        configuration["shipped"] = "experiments/x"
    path = tmp_path / "catalogue.json"
    path.write_text(json.dumps(raw))
    monkeypatch.setattr(catalogue, "CATALOGUE_FILE", path)
    catalogue._catalogue.cache_clear()
    try:
        with pytest.raises(catalogue.CatalogueError, match=message):
            catalogue._catalogue()
    finally:
        catalogue._catalogue.cache_clear()


@pytest.mark.parametrize("key, value, message", [
    ("description", 5, "'description' must be a string, got int"),
    ("generator", [1], "'generator' must be an object, got list"),
])
def test_a_suite_files_fields_have_their_kinds(tmp_path, key, value, message):
    import json

    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "mine", key: value, "episodes": [{"offset_m": 0.0}]}))
    with pytest.raises(SuiteError, match=message):
        load_suite(str(path))


def test_a_numpy_seed_is_taken_as_its_number():
    """evaluate(seed=np.int8(2)): the bootstrap seeds derived from it overflowed int8."""
    by_numpy = api.evaluate(["zero"], "paper", episodes=np.int16(1), seed=np.int8(2),
                            workers=np.int64(1))
    assert by_numpy.summary["timing"]["workers"] == 1
    json.dumps(by_numpy.summary)  # python numbers only
    by_int = api.evaluate(["zero"], "paper", episodes=1, seed=2, workers=1)
    assert by_numpy.rows == by_int.rows
    assert by_numpy.summary["policies"] == by_int.summary["policies"]
