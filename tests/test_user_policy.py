"""Any user's policy: ``python -m eval --policies pd,module:attribute`` flies an object with SB3's
predict (or a zero-argument factory returning one) on a frozen suite, with its declared env
settings; a bad policy is refused, naming it, before any episode flies."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from eval import policies
from eval.cli import main

HERE = __name__  # this module, importable by name: the policies below are the user's


class HoldStill:
    """A user's policy: a PD on the scaled observation (obs[0], obs[1])."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        action = np.clip(-4.0 * obs[:, :1] - 2.0 * obs[:, 1:2], -1.0, 1.0)
        return action.astype(np.float32), state


class WindAware(HoldStill):
    env_kwargs = {"observe_wind": True}  # declares a privileged setting


def make_policy():
    return HoldStill()


policy_object = HoldStill()
wind_aware = WindAware()


class WrongShape(HoldStill):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(len(np.atleast_2d(observation))), state  # (n,), not (n, 1)


class NoTuple(HoldStill):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(np.atleast_2d(observation)), 1))


class Raises(HoldStill):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise RuntimeError("boom")


def make_nothing():
    return 42


def make_and_exit():
    raise SystemExit(3)  # a factory that ends the interpreter


class FailsLater(HoldStill):
    """Passes the startup probe, then raises in the middle of the episodes."""

    calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        FailsLater.calls += 1
        if FailsLater.calls > 5:
            raise RuntimeError("late boom")
        return super().predict(observation, state, episode_start, deterministic)


def fails_later():
    return FailsLater()


class HangsLater(HoldStill):
    """Passes the startup probe, then one predict() never returns (2 s here)."""

    calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        HangsLater.calls += 1
        if HangsLater.calls > 3:
            import time

            time.sleep(2.0)
        return super().predict(observation, state, episode_start, deterministic)


class HangsAtOnce(HoldStill):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import time

        time.sleep(2.0)
        return super().predict(observation, state, episode_start, deterministic)


hangs_later, hangs_at_once = HangsLater(), HangsAtOnce()


wrong_shape, no_tuple, raises = WrongShape(), NoTuple(), Raises()
bad_env_kwargs = HoldStill()
bad_env_kwargs.env_kwargs = {"control_rate_hz": -1.0}
unknown_env_kwargs = HoldStill()
unknown_env_kwargs.env_kwargs = {"bogus": 1}


class ActsIn:
    """Actions of the right shape and the wrong kind."""

    def __init__(self, dtype) -> None:
        self.dtype = dtype

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 1), dtype=self.dtype), state


text_actions, complex_actions, bool_actions, object_actions = (
    ActsIn(str), ActsIn(complex), ActsIn(bool), ActsIn(object))
TASK_SETTINGS = {"success_radius_m": 10000.0, "handover_altitude_m": 2000.0,
                 "canopy_altitude_m": 3000.0, "descent_speed_m_s": 0.0, "vehicle": None,
                 "time_limit_s": 10.0, "thrusters": "pulsed", "navigation": "flight",
                 "navigation_noise": {"position_m": 0.0}, "reward": "mission"}
for _name, _value in TASK_SETTINGS.items():  # one policy per setting of the task
    globals()[f"sets_{_name}"] = _policy = HoldStill()
    _policy.env_kwargs = {"control_rate_hz": 5.0, _name: _value}
not_callable = 3.0


class NeedsArguments(HoldStill):
    def __init__(self, gain):
        self.gain = gain


class NoPredict:
    pass


def test_user_policy_evaluated_like_a_baseline(tmp_path):
    out = tmp_path / "eval"
    summary = main(["--policies", f"pd,{HERE}:make_policy,{HERE}:policy_object", "--suite",
                    "paper", "--episodes", "4", "--workers", "1", "--no-report",
                    "--no-progress", "--out", str(out)])
    factory, instance = summary["policies"][f"{HERE}:make_policy"], \
        summary["policies"][f"{HERE}:policy_object"]
    assert factory["kind"] == "user" and factory["episodes"] == 4
    assert factory["miss_mean_m"] == instance["miss_mean_m"]  # same law, same episodes
    assert "privileged" not in factory["description"]
    assert (out / "episodes.csv").is_file()


def test_declared_env_settings_and_privilege():
    spec = policies.resolve_policy(f"{HERE}:wind_aware")
    assert spec.env_kwargs == {"observe_wind": True}
    assert "privileged" in spec.description
    assert pickle.loads(pickle.dumps(spec)) == spec  # workers receive the spec, not the object
    built = spec.build()  # held to the per-call time limit
    assert isinstance(built, policies.TimedPolicy) and isinstance(built.policy, WindAware)
    assert built.limit_s == spec.predict_limit_s == policies.PREDICT_LIMIT_S


@pytest.mark.parametrize("attribute, message", [
    ("wrong_shape", r"shape \(16, 1\)"),
    ("no_tuple", r"\(actions, state\)"),
    ("raises", "predict\\(\\) failed.*boom"),
    ("make_nothing", "returned int"),
    ("make_and_exit", r"make_and_exit\(\) failed: SystemExit: 3"),
    ("not_callable", "no predict"),
    ("missing", "no attribute 'missing'"),
    ("bad_env_kwargs", "env_kwargs"),
    ("unknown_env_kwargs", r"env_kwargs \['bogus'\] are not MarsParachute-v0 settings"),
    ("text_actions", "must return real numbers .*got actions of dtype <U1"),
    ("complex_actions", "must return real numbers .*dtype complex128"),
    ("bool_actions", "must return real numbers .*dtype bool"),
    ("object_actions", "must return real numbers .*dtype object"),
    ("NeedsArguments", r"the class NeedsArguments could not be instantiated with no arguments "
                       r"\(NeedsArguments\(\)\): TypeError: .*gain"),
    ("NoPredict", "the class NoPredict has no predict"),
])
def test_bad_user_policies_are_refused_by_name(attribute, message):
    with pytest.raises(ValueError, match=message) as caught:
        policies.resolve_policy(f"{HERE}:{attribute}")
    assert f"{HERE}:{attribute}" in str(caught.value)


@pytest.mark.parametrize("setting", sorted(TASK_SETTINGS))
def test_a_policy_may_not_set_the_task(setting):
    """A zero-thrust policy with success_radius_m=10000 would score 100 %: env_kwargs may set
    the control rate and the observation options only."""
    with pytest.raises(ValueError, match=f"env_kwargs may set only .*'{setting}'"):
        policies.resolve_policy(f"{HERE}:sets_{setting}")


@pytest.mark.parametrize("attribute, where", [
    ("hangs_later", "failed while flying episodes 0 to 1: PredictTooLong: one predict() call"),
    ("hangs_at_once", "predict() failed on a batch of 16 observations")])
def test_a_policy_that_hangs_stops_the_run_naming_it(attribute, where, tmp_path, refused):
    """--policy-timeout-s: a predict() past it ends the run in one line (exit 2), at the
    probe or while flying; no output folder."""
    out = tmp_path / "eval"
    err = refused(main, ["--policies", f"{HERE}:{attribute}", "--suite", "paper",
                         "--episodes", "2", "--workers", "1", "--no-report", "--no-progress",
                         "--policy-timeout-s", "0.5", "--out", str(out)])
    assert where in err and "took more than 0.5 s (--policy-timeout-s)" in err
    assert not out.exists()


def test_failed_import_is_refused_before_anything_flies(tmp_path, capsys):
    out = tmp_path / "eval"
    with pytest.raises(SystemExit):
        main(["--policies", "pd,no_such_package.policies:make_policy", "--suite", "paper",
              "--episodes", "2", "--workers", "1", "--no-report", "--out", str(out)])
    err = capsys.readouterr().err
    assert "no_such_package.policies:make_policy" in err and "cannot import" in err
    assert not out.exists()


def test_a_policy_that_fails_while_flying_stops_the_run_naming_it(tmp_path, capsys):
    """A user's predict() that raises after the startup check: one line naming the policy, the
    episodes and the error, exit 2, no output folder (never a traceback)."""
    out = tmp_path / "eval"
    with pytest.raises(SystemExit) as stop:
        main(["--policies", f"pd,{HERE}:fails_later", "--suite", "paper", "--episodes", "2",
              "--workers", "1", "--no-report", "--no-progress", "--out", str(out)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"policy '{HERE}:fails_later' failed while flying episodes 0 to 1: RuntimeError: " \
           "late boom" in err and "Traceback" not in err
    assert not out.exists()



def test_a_learned_agent_flies_the_suites_task_with_its_own_rate_and_observations():
    """ppo_flight was trained on the pulsed thrusters and the navigation solution: on an ideal
    suite it flies the suite's ideal thrusters and the true state, at its own 5 Hz; on the
    flight suite, the suite's hardware."""
    spec = policies.resolve_policy("ppo_flight")
    assert spec.env_kwargs["thrusters"] == "pulsed"  # what it was trained with
    ideal = spec.flown_on({}).env_kwargs
    assert ideal == {k: spec.env_kwargs[k] for k in policies.POLICY_SETTINGS}
    flight = {"thrusters": "pulsed", "navigation": "flight"}
    assert spec.flown_on(flight).env_kwargs == {**ideal, **flight}
    assert policies.flies_alike({"reward": "mission", "control_rate_hz": 5.0},
                                {"control_rate_hz": 5.0})
    assert not policies.flies_alike({"thrusters": "pulsed"}, {})


README_POLICY = """
import numpy as np

class MyPolicy:
    env_kwargs = {"control_rate_hz": 5.0}  # optional: the control rate and observation options

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)  # scaled: chute_env/envs/spec.py
        return np.clip(-4.0 * obs[:, :1] - 2.0 * obs[:, 1:2], -1, 1).astype(np.float32), state
"""


def test_the_readmes_policy_class_flies(tmp_path, monkeypatch):
    """README's "Your own policy": ``module:MyPolicy`` names a class whose predict is an
    instance method; it is instantiated with no arguments and flies like its instance."""
    package = tmp_path / "readme_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "my_module.py").write_text(README_POLICY)
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = policies.resolve_policy("readme_pkg.my_module:MyPolicy")
    assert spec.kind == "user" and spec.env_kwargs == {"control_rate_hz": 5.0}
    assert type(spec.build().policy).__name__ == "MyPolicy"
    out = tmp_path / "eval"
    summary = main(["--policies", f"readme_pkg.my_module:MyPolicy,{HERE}:HoldStill,"
                    f"{HERE}:policy_object", "--suite", "paper", "--episodes", "2",
                    "--workers", "1", "--no-report", "--no-progress", "--out", str(out)])
    rows = summary["policies"]
    assert rows["readme_pkg.my_module:MyPolicy"]["episodes"] == 2
    assert rows[f"{HERE}:HoldStill"]["miss_mean_m"] == rows[f"{HERE}:policy_object"]["miss_mean_m"]


@pytest.mark.parametrize("blank", ["", " ", "\t"])
def test_an_empty_policy_is_refused_not_read_as_this_folder(blank, tmp_path, refused):
    """``--reference ''`` was read as the folder "." (a run folder's path): refused as empty,
    wherever a policy is resolved (the command line, eval.api.evaluate)."""
    from eval import api

    err = refused(main, ["--policies", "pd", "--reference", blank, "--suite", "paper",
                         "--episodes", "1", "--no-progress", "--out", str(tmp_path / "o")])
    assert f"--reference: policy {blank!r} is empty: give a policy name, a run folder or " \
           "module:attribute" in err and "run folder" in err and "is not" not in err
    for kwargs in ({"reference": blank}, {"policies": ["pd", blank]}):
        with pytest.raises(ValueError, match="is empty"):
            api.evaluate(**{"policies": ["pd"], "suite": "paper", "episodes": 1, **kwargs})
    with pytest.raises(ValueError, match="a policy must be a name, .* got int"):
        policies.resolve_policy(3)
    assert not (tmp_path / "o").exists()
