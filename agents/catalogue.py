"""The one list of the policies a user can fly by name: ``agents/catalogue.json``.

It holds two kinds of entries:

* **classical laws** (``classical``): the name, the class (``law``: ``module:Class``), a one-line
  summary, the aliases the name may also be given as and, for a law tuned by a command, its
  ``tuning`` (the command, the validation episodes and the configurations tried);
* **learned configurations** (``configurations``): the training runs of each configuration
  (folders relative to ``agents/``), the shipped one (the folder the name loads), its ``area``
  (``pretrained``: a shipped agent, each the answer to a user's ``question``; ``experiments``: a
  variant, still flyable by name and still benchmarked), the family of its training distribution
  (``setting``: ``ideal``, ``wide``, ``flight`` or ``flight-v2``), how the shipped run was
  selected and, optionally, ``aliases``: the names a shipped agent answers to whatever its
  configuration is called (``flight_agent``: the agent for the flight setting).

Everything else reads it: the evaluation's policy names and their help text
(``eval.runner.resolve_policy``), the benchmark's manifest (``python -m eval.benchmark``), the
model cards (``python -m eval.cards``) and the tests.  A new agent is one entry here.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

AGENTS_DIR = Path(__file__).parent
CATALOGUE_FILE = AGENTS_DIR / "catalogue.json"
AREAS = ("pretrained", "experiments")
SETTINGS = ("ideal", "wide", "flight", "flight-v2")
UNGUIDED = "zero"  # no thrust on the parachute, then the lander's divert: the row to beat
HEADLINE = "headline"  # the --policies keyword of headline_policies()


@dataclass(frozen=True)
class ClassicalLaw:
    """A classical law of the catalogue."""

    name: str
    law: str  # "module:Class"
    summary: str
    aliases: tuple[str, ...]
    privileged: bool  # told what an onboard system would not know (e.g. the wind)
    tuning: str | None = None  # how its defaults were tuned: command, episodes, configurations

    def law_class(self) -> type:
        module, _, attribute = self.law.partition(":")
        return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True)
class LearnedConfiguration:
    """A learned configuration of the catalogue: its runs and the shipped one (paths relative to
    ``agents/``)."""

    name: str
    area: str
    setting: str
    summary: str
    question: str | None
    runs: tuple[str, ...]
    shipped: str
    selection: str
    aliases: tuple[str, ...] = ()

    @property
    def folder(self) -> Path:
        """The shipped run's folder: what the name loads."""
        return AGENTS_DIR / self.shipped

    @property
    def is_shipped(self) -> bool:
        return self.area == "pretrained"


class CatalogueError(ValueError):
    """agents/catalogue.json does not hold together (the message names the entry)."""


def _text(where: str, value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CatalogueError(f"{where} must be a non-empty text, got {value!r}")
    return value


def _classical(name: str, entry) -> ClassicalLaw:
    where = f"{CATALOGUE_FILE.name}: classical {name!r}"
    required = {"law", "summary", "aliases", "privileged"}
    if not isinstance(entry, dict) or not required <= set(entry) <= required | {"tuning"}:
        raise CatalogueError(f"{where} must have exactly law, summary, aliases and privileged "
                             f"(and optionally its tuning)")
    if not isinstance(entry["privileged"], bool):
        raise CatalogueError(f"{where}: privileged must be true or false")
    aliases = entry["aliases"]
    if not isinstance(aliases, list) or not all(isinstance(a, str) for a in aliases):
        raise CatalogueError(f"{where}: aliases must be a list of names")
    return ClassicalLaw(name, _text(f"{where}: law", entry["law"]),
                        _text(f"{where}: summary", entry["summary"]), tuple(aliases),
                        entry["privileged"],
                        _text(f"{where}: tuning", entry["tuning"]) if "tuning" in entry else None)


def _learned(name: str, entry) -> LearnedConfiguration:
    where = f"{CATALOGUE_FILE.name}: configuration {name!r}"
    required = {"area", "setting", "summary", "runs", "shipped", "selection"}
    if not isinstance(entry, dict) or not required <= set(entry) <= required | {"question",
                                                                                "aliases"}:
        raise CatalogueError(f"{where} must have {sorted(required)} (and a question if "
                             f"shipped; optionally aliases)")
    aliases = entry.get("aliases", [])
    if not isinstance(aliases, list) or not all(isinstance(a, str) for a in aliases):
        raise CatalogueError(f"{where}: aliases must be a list of names")
    if aliases and entry["area"] != "pretrained":
        raise CatalogueError(f"{where}: only a shipped agent (area pretrained) has aliases")
    if entry["area"] not in AREAS or entry["setting"] not in SETTINGS:
        raise CatalogueError(f"{where}: area must be one of {list(AREAS)} and setting one of "
                             f"{list(SETTINGS)}")
    if (entry["area"] == "pretrained") != ("question" in entry):
        raise CatalogueError(f"{where}: a shipped agent (area pretrained) answers a question; "
                             f"an experiment has none")
    runs = entry["runs"]
    if not isinstance(runs, list) or not runs or entry["shipped"] not in runs:
        raise CatalogueError(f"{where}: runs must be a non-empty list holding the shipped run")
    if not all(isinstance(r, str) and r.startswith(entry["area"] + "/") for r in runs):
        raise CatalogueError(f"{where}: every run lies in its area's folder agents/"
                             f"{entry['area']}/")
    question = entry.get("question")
    return LearnedConfiguration(name, entry["area"], entry["setting"],
                                _text(f"{where}: summary", entry["summary"]),
                                None if question is None else _text(f"{where}: question",
                                                                    question),
                                tuple(runs), entry["shipped"],
                                _text(f"{where}: selection", entry["selection"]), tuple(aliases))


@lru_cache(maxsize=1)
def _catalogue() -> tuple[dict[str, ClassicalLaw], dict[str, LearnedConfiguration]]:
    raw = json.loads(CATALOGUE_FILE.read_text())
    classical = {name: _classical(name, e) for name, e in raw["classical"].items()}
    learned = {name: _learned(name, e) for name, e in raw["configurations"].items()}
    names = [*classical, *learned, *(a for law in classical.values() for a in law.aliases),
             *(a for c in learned.values() for a in c.aliases)]
    clashes = sorted({n for n in names if names.count(n) > 1})
    if clashes:
        raise CatalogueError(f"{CATALOGUE_FILE.name}: names given twice: {clashes}")
    return classical, learned


def classical_laws() -> dict[str, ClassicalLaw]:
    """The classical laws by name, in the catalogue's order."""
    return dict(_catalogue()[0])


def learned_configurations() -> dict[str, LearnedConfiguration]:
    """The learned configurations by name, in the catalogue's order (shipped and experiments)."""
    return dict(_catalogue()[1])


def shipped_agents() -> dict[str, LearnedConfiguration]:
    """The shipped agents (area ``pretrained``) by name."""
    return {n: c for n, c in learned_configurations().items() if c.is_shipped}


def comparators() -> tuple[str, ...]:
    """The classical laws a learned agent is measured against: every law flown without
    privileged information, but ``zero`` (the unguided descent, the row to beat)."""
    return tuple(n for n, law in classical_laws().items()
                 if not law.privileged and n != UNGUIDED)


def headline_policies() -> tuple[str, ...]:
    """What the headline comparison flies: ``zero``, the comparators and the shipped agents."""
    return (UNGUIDED, *comparators(), *shipped_agents())


def canonical(name: str) -> str:
    """A policy name as the catalogue spells it: lower case, an alias replaced by its law's or
    its configuration's name."""
    key = name.strip().lower()
    entries: list[ClassicalLaw | LearnedConfiguration] = [
        *classical_laws().values(), *learned_configurations().values()]
    for entry in entries:
        if key in entry.aliases:
            return entry.name
    return key


def _check_law_name(name: object) -> None:
    if not isinstance(name, str):
        raise ValueError(f"a classical law's name must be a string, got {type(name).__name__}")


def make_baseline(name: str, **kw):
    """A classical law by name or alias (keyword arguments go to its constructor)."""
    _check_law_name(name)
    laws = classical_laws()
    key = canonical(name)
    if key not in laws:
        if key in learned_configurations():
            raise ValueError(f"{name!r} is a learned agent ({key}), not a classical law: load it "
                             f"with agents.pretrained({key!r})")
        aliases = sorted(a for law in laws.values() for a in law.aliases)
        raise ValueError(f"unknown baseline {name!r}; choose from {sorted(laws)} "
                         f"(aliases {aliases})")
    law_class = laws[key].law_class()
    accepted = inspect.signature(law_class).parameters
    unknown = sorted(map(str, set(kw) - set(accepted)))
    if unknown:  # the constructor itself raises Python's TypeError
        raise ValueError(f"{key}: unknown argument(s) {unknown}; it takes {sorted(accepted)}")
    return law_class(**kw)


# the constructor arguments baseline_for sets from the env settings a law flies with
ENV_SET_ARGUMENTS = ("control_period_s", "fix_altitude_m", "pulse_density", "max_thrust_n")


def baseline_for(name: str, env_kwargs: dict, arguments: dict | None = None):
    """A classical law by name (:func:`make_baseline`) built for the env settings it flies with,
    once the env's own validation (``chute_env.envs.core.env_settings``, with the law's own
    ``env_kwargs`` beneath them) has taken them, so that a law is never built for settings
    the env refuses (its message names the setting): a law with a control period takes their
    ``control_rate_hz`` (else the env default's); a law that knows where the terrain-relative
    fixes begin (``fix_altitude_m``) takes their ``navigation_sensors``'
    ``fix_below_altitude_m`` (infinity with ``navigation="truth"``: the position is known from
    the start); a law that can modulate its pulses (``pulse_density``) does so on the pulsed
    thrusters only; a law with a thrust level takes their ``vehicle``'s
    ``thrusters.max_thrust_n`` (the hardware its designers fly); and every law takes their
    observation size (its ``predict`` refuses another).  ``arguments``: constructor arguments
    (numbers, flags or text) in place of the law's defaults, e.g. a residual agent's law as it
    trained (``training.residual_parameters``); none of :data:`ENV_SET_ARGUMENTS`."""
    from chute_env.envs.core import env_settings

    _check_law_name(name)
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"env_kwargs must be a dict of MarsParachute-v0 settings, got "
                         f"{type(env_kwargs).__name__}")
    key = canonical(name)
    laws = classical_laws()
    if key not in laws:
        return make_baseline(name)  # its message names what was typed
    unknown = sorted(map(str, set(env_kwargs) - set(inspect.signature(env_settings).parameters)))
    if unknown:  # the env itself raises Python's TypeError for an unknown keyword
        raise ValueError(f"env_kwargs: unknown MarsParachute-v0 setting(s) {unknown}"[:300])
    arguments = check_law_arguments(key, arguments)
    law_class = laws[key].law_class()
    settings = env_settings(**{**getattr(law_class, "env_kwargs", {}), **env_kwargs})
    parameters = inspect.signature(law_class).parameters
    kw = {}
    if "control_rate_hz" in env_kwargs and "control_period_s" in parameters:
        kw["control_period_s"] = settings.control_period_s
    if "fix_altitude_m" in parameters:
        if settings.navigation == "truth":
            kw["fix_altitude_m"] = math.inf  # the position is known from the start
        elif env_kwargs.get("navigation_sensors") is not None:
            kw["fix_altitude_m"] = settings.navigation_sensors.fix_below_altitude_m
    if "pulse_density" in parameters:
        kw["pulse_density"] = settings.thrusters == "pulsed"
    if env_kwargs.get("vehicle") is not None and "max_thrust_n" in parameters:
        kw["max_thrust_n"] = settings.vehicle.thrusters.max_thrust_n
    law = make_baseline(key, **arguments, **kw)
    law.observation_size = settings.observation_size
    return law


def check_law_arguments(name: str, arguments: dict | None) -> dict:
    """``arguments`` for :func:`baseline_for`'s law ``name`` (a canonical name): a mapping of
    its constructor's argument names to numbers, flags or text, none set from the env
    (:data:`ENV_SET_ARGUMENTS`); ValueError naming the argument otherwise.  Unknown names are
    refused when the law is built (:func:`make_baseline` lists the accepted ones)."""
    if arguments is None:
        return {}
    if not isinstance(arguments, dict):
        raise ValueError(f"{name}'s arguments must be a mapping of its constructor's arguments "
                         f"to values, got {type(arguments).__name__}")
    for argument, value in arguments.items():
        if not isinstance(argument, str):
            raise ValueError(f"{name}: an argument's name must be text, got {argument!r}")
        if argument in ENV_SET_ARGUMENTS:
            raise ValueError(f"{name}: {argument!r} is set from the env settings it flies with, "
                             f"not an argument to give (those are {list(ENV_SET_ARGUMENTS)})")
        if not isinstance(value, (bool, int, float, str)):
            raise ValueError(f"{name}: argument {argument!r} must be a number, a flag or text, "
                             f"got {type(value).__name__} ({value!r})"[:300])
    return dict(arguments)


def law_parameters(law) -> dict:
    """What a built classical law flies with: its public number, flag and text attributes
    (its constructor's arguments and the class defaults it took, as ``vars(law)`` holds them),
    with its class; its running state is private (``_``) and left out."""
    values = {k: v for k, v in sorted(vars(law).items())
              if not k.startswith("_") and isinstance(v, (bool, int, float, str))}
    return {"law": f"{type(law).__module__}:{type(law).__qualname__}", **values}


def law_identity(name: str, env_kwargs: dict) -> str:
    """``NAME@DIGEST``: the classical law ``name`` and the sha256 (16 hex digits) of
    :func:`law_parameters` as :func:`baseline_for` builds it for ``env_kwargs``, so that results
    cached under it go stale when a default of the law changes (a change to its code that keeps
    its parameters is not seen)."""
    parameters = law_parameters(baseline_for(name, env_kwargs))
    text = json.dumps({k: repr(v) for k, v in parameters.items()}, sort_keys=True)
    return f"{canonical(name)}@{hashlib.sha256(text.encode()).hexdigest()[:16]}"


def policy_help() -> str:
    """The policy names for a command's help: every classical law and learned configuration
    with its summary."""
    laws = "; ".join(
        f"{law.name}" + (f" ({', '.join(law.aliases)})" if law.aliases else "")
        + f": {law.summary}" for law in classical_laws().values())
    agents = "; ".join(f"{c.name}" + (f" ({', '.join(c.aliases)})" if c.aliases else "")
                       + f": {c.summary}" + ("" if c.is_shipped else " (experiment)")
                       for c in learned_configurations().values())
    return f"classical laws: {laws}. Learned agents: {agents}"
