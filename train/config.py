"""Training configuration files: one YAML per configuration, read before anything runs.

The config itself (its four sections ``algo``, ``env``, ``training`` and ``algorithm``, their
types and ranges) is :mod:`agents.run_config`, which a run folder's ``config.yaml`` also obeys.
Here: reading a config file.  Single values can be overridden from the command line with
``--set section.key=value`` (YAML syntax for the value).

A config file may start from another: ``base: ppo.yaml`` (looked up beside the file, then in
``train/configs``) takes that file's config, then this file's ``algo`` and each key of its
sections in place of the base's (a key's value replaces the base's whole, as ``--set`` does).
A run folder's ``config.yaml`` is always the resolved config, with no ``base``.
"""

from __future__ import annotations

import copy
import errno
import stat
from pathlib import Path
from typing import Any

from agents.run_config import Config, ConfigError, load_yaml, parse_config

CONFIG_DIR = Path(__file__).parent / "configs"


def apply_overrides(raw: dict, overrides: list[str]) -> dict:
    """``section.key=value`` assignments (value parsed as YAML) onto a raw config mapping."""
    if not isinstance(raw, dict):
        return raw  # not a config: parse_config says so
    raw = copy.deepcopy(raw)
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"override must look like section.key=value, got {item!r}")
        path, value = item.split("=", 1)
        section, key = path.split(".", 1)
        if raw.get(section) is None:  # absent, or "env:" with nothing under it
            raw[section] = {}
        if not isinstance(raw[section], dict):
            raise ConfigError(f"cannot override '{path}': '{section}' is not a section")
        shown = item if len(item) <= 80 else f"{item[:77]}..."
        raw[section][key] = load_yaml(value, f"--set {shown}: the value")
    return raw


def load_config(path: str | Path, overrides: list[str] | None = None,
                algo: str | None = None) -> Config:
    """The config at ``path`` (or of that name in ``train/configs``) with its bases and the
    ``--set`` ``overrides``; ``algo``: the command's ``--algo``, checked against the config's
    before anything else (a config of another algorithm fails its own checks otherwise)."""
    if not str(path).strip():
        raise ConfigError("--config is empty: give a config file (e.g. ppo.yaml)")
    path = _located(Path(path))
    raw, bases = _resolved(path, f"config {path}")
    if algo is not None and isinstance(raw, dict) and raw.get("algo", algo) != algo:
        raise ConfigError(f"--algo {algo} does not match the config's algo {raw['algo']!r}")
    try:
        return parse_config(apply_overrides(raw, overrides or []))
    except ConfigError as error:
        if not bases:
            raise
        chain = " -> ".join(str(base) for base in bases)
        raise ConfigError(f"{error} (config {path}, with its bases {chain})") from None


EVALUATION_SLOTS = 16  # train.run.run_episodes: the evaluation env's slots, seeds eval_seed + i


def check_seed_streams(config: Config, seed: int) -> None:
    """Training (sub-env i seeded ``seed + i``) and its evaluation (slot i seeded
    ``training.eval_seed + i``; chosen on the mission, episode k drawn from ``eval_seed + k``)
    stay off the frozen suites' seeds (``eval.suites``: their
    episodes are drawn from base seed + k), so no model is trained or chosen on a test episode:
    :class:`ConfigError` naming the setting otherwise."""
    from eval.suites import DRAWN_SUITES, VALIDATION_SEED

    slots = (config.training.eval_episodes if config.training.select_on == "mission"  # its
             else min(EVALUATION_SLOTS, config.training.eval_episodes))  # episodes' own seeds
    for what, first, count in (("--seed", seed, config.env.num_envs),
                               ("training.eval_seed", config.training.eval_seed, slots)):
        last = first + count - 1
        for name, frozen in DRAWN_SUITES.items():
            frozen_last = frozen.base_seed + frozen.count - 1
            if first <= frozen_last and frozen.base_seed <= last:
                raise ConfigError(
                    f"{what} = {first} seeds {count} streams ({first:,}-{last:,}), which draw "
                    f"episodes of the frozen suite {name} (seeds {frozen.base_seed:,}-"
                    f"{frozen_last:,}): a model is never trained or chosen on test episodes; "
                    f"use validation seeds ({VALIDATION_SEED:,} and above) or seeds below "
                    f"{min(f.base_seed for f in DRAWN_SUITES.values()) - count + 1:,}")


MAX_BASES = 8  # base: chains longer than this are refused (a loop in all likelihood)
MAX_CONFIG_BYTES = 1_000_000  # a config is a page of YAML; refuse before reading more


def _located(path: Path, beside: Path | None = None) -> Path:
    """A config file as given (relative to the folder ``beside``, if given), else the one of that
    name in CONFIG_DIR."""
    given = path if beside is None else beside / path
    return given if _exists(given) or not _exists(CONFIG_DIR / path) else CONFIG_DIR / path


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long, a NUL byte, a folder we may not search
        return False


def _config_text(path: Path, what: str) -> str:
    """The text of a config file; a folder, a device, a FIFO (it would block), a file over
    MAX_CONFIG_BYTES or an unreadable one is a one-line :class:`ConfigError` starting ``WHAT``."""
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{what}: cannot be read (not a regular file)")
        if info.st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{what}: is {info.st_size} bytes; a config is at most "
                              f"{MAX_CONFIG_BYTES} bytes")
        return path.read_text()
    except OSError as error:
        reason = ("a loop of symbolic links" if error.errno == errno.ELOOP
                  else error.strerror or error)
        raise ConfigError(f"{what}: cannot be read ({reason})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what}: cannot be read (not UTF-8 text)") from None
    except ValueError:  # a NUL byte in the name
        raise ConfigError(f"{what}: cannot be read (the name holds a NUL character)") from None


def _resolved(path: Path, what: str, chain: tuple[Path, ...] = ()) -> tuple[Any, list[Path]]:
    """The raw mapping of the config file at ``path`` with its ``base`` chain merged in, and the
    bases that went into it (nearest first).  An empty file is an empty mapping.  ``chain``:
    the files that led here (resolved), to refuse a loop and an overlong chain."""
    raw = load_yaml(_config_text(path, what), what)  # read first: a symlink loop fails here
    raw = {} if raw is None else raw
    if path.resolve() in chain:
        loop = " -> ".join(p.name for p in (*chain, path))
        raise ConfigError(f"{what}: its base chain comes back to a file: {loop}")
    if not isinstance(raw, dict) or "base" not in raw:
        return raw, []
    chain = (*chain, path.resolve())
    raw = dict(raw)
    base = raw.pop("base")
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"config {path}: 'base' must name a config file (e.g. ppo.yaml), "
                          f"got {base!r}")
    base_path = _located(Path(base), path.parent)
    if len(chain) > MAX_BASES:
        raise ConfigError(f"config {chain[0]}: more than {MAX_BASES} bases in a chain "
                          f"({chain[0].name} -> ... -> {path.name} -> {base_path.name})")
    base_what = (f"config {path}: its base {base!r} (looked for as {base_path}"
                 + ("" if base_path.parent == CONFIG_DIR else f" and in {CONFIG_DIR}") + ")")
    merged, bases = _resolved(base_path, base_what, chain)
    if not isinstance(merged, dict) or not merged:
        kind = "an empty mapping" if isinstance(merged, dict) else (
            f"a YAML {type(merged).__name__}")
        raise ConfigError(f"{base_what}: is not a config mapping ({kind})")
    merged = copy.deepcopy(merged)
    for section, value in raw.items():
        if value is None and isinstance(merged.get(section), dict):
            continue  # an empty section ("env:" with its keys commented out) changes nothing
        if isinstance(value, dict) and isinstance(merged.get(section), dict):
            merged[section].update(value)
        else:
            merged[section] = value
    return merged, [base_path, *bases]
