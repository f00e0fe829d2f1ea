"""The benchmark's manifest: the training runs of each configuration (``agents/catalogue.json`` by
default), validated."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from agents.catalogue import CATALOGUE_FILE
from eval.benchmark import MODEL_FILE
from eval.commandline import (
    parse_json,
)

DEFAULT_MANIFEST = CATALOGUE_FILE


# --- the manifest -------------------------------------------------------------------------------
class ManifestError(ValueError):
    """A manifest entry that cannot be benchmarked (the message names the entry)."""


@dataclass(frozen=True)
class Run:
    """One training run of a configuration: its folder (as the manifest names it and resolved),
    its seed and command (``run.json``), its model's sha256, and whether it is shipped."""

    configuration: str
    folder: str
    path: Path
    seed: int
    command: str
    timesteps: int | None
    model_sha256: str
    shipped: bool


@dataclass(frozen=True)
class Configuration:
    name: str
    runs: tuple[Run, ...]
    selection: str

    @property
    def shipped(self) -> Run:
        return next(r for r in self.runs if r.shipped)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _run(manifest: Path, configuration: str, folder, shipped: bool) -> Run:
    where = f"{manifest}: configuration {configuration!r}: run {folder!r}"
    if not isinstance(folder, str) or not folder.strip():
        raise ManifestError(f"{manifest}: configuration {configuration!r}: each run must be a "
                            f"folder name (a non-empty string), got {folder!r}")
    if Path(folder).is_absolute():
        raise ManifestError(f"{where}: give the folder relative to {manifest.parent}")
    path = manifest.parent / folder
    if not path.is_dir():
        raise ManifestError(f"{where}: no such folder ({path})")
    for name in ("run.json", "config.yaml", MODEL_FILE):
        if not (path / name).is_file():
            raise ManifestError(f"{where}: no {name} in {path} (a run folder of python -m "
                                "train holds run.json, config.yaml and best_model.zip)")
    try:
        record = parse_json((path / "run.json").read_text())
    except (OSError, ValueError) as error:
        raise ManifestError(f"{where}: run.json is not readable JSON: {error}") from None
    seed = record.get("seed") if isinstance(record, dict) else None
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ManifestError(f"{where}: run.json has no integer 'seed' (got {seed!r})")
    command = record.get("command")
    if not isinstance(command, str):
        raise ManifestError(f"{where}: run.json has no 'command' string")
    timesteps = record.get("timesteps_done")
    return Run(configuration, folder, path, seed, command,
               timesteps if isinstance(timesteps, int) else None,
               file_sha256(path / MODEL_FILE), shipped)


def _algo(path: Path) -> str | None:
    from agents.run_config import ConfigError, load_yaml

    try:
        config = load_yaml((path / "config.yaml").read_text(), str(path / "config.yaml"))
    except (OSError, UnicodeDecodeError, ConfigError):
        return None
    return config.get("algo") if isinstance(config, dict) else None


# a manifest's keys; the catalogue (agents/catalogue.json, the default manifest) also lists the
# classical laws and says of each configuration what agents.catalogue reads
MANIFEST_KEYS = ("description", "configurations", "classical")
CONFIGURATION_KEYS = ("runs", "shipped", "selection", "area", "setting", "summary", "question",
                      "aliases")


def load_manifest(path: str | Path) -> list[Configuration]:
    """The configurations of a manifest, validated: a JSON object with ``configurations``
    (name -> ``runs``: a non-empty list of run folders relative to the manifest's folder,
    ``shipped``: one of them, optional ``selection``: how the shipped run was chosen) and an
    optional ``description``.  :class:`ManifestError` (naming the entry) for a missing folder or
    run file, a folder listed twice (in any configuration), two runs of the same model or the
    same seed in a configuration, runs of different algorithms in one configuration, or a
    shipped run not in its list."""
    path = Path(path)
    try:
        data = parse_json(path.read_text())
    except OSError as error:
        raise ManifestError(f"cannot read the manifest {path}: {error}") from None
    except ValueError as error:
        raise ManifestError(f"{path}: not valid JSON: {error}") from None
    if not isinstance(data, dict) or not isinstance(data.get("configurations"), dict):
        raise ManifestError(f"{path}: the manifest must be an object with 'configurations' "
                            "(name -> {'runs': [...], 'shipped': ...})")
    unknown = [k for k in data if k not in MANIFEST_KEYS]
    if unknown:
        raise ManifestError(f"{path}: unknown key {unknown[0]!r} (allowed: "
                            f"{list(MANIFEST_KEYS)})")
    if not data["configurations"]:
        raise ManifestError(f"{path}: 'configurations' is empty")
    seen: dict[Path, str] = {}
    models: dict[str, str] = {}
    out = []
    for name, entry in data["configurations"].items():
        where = f"{path}: configuration {name!r}"
        if not name.strip() or not isinstance(entry, dict):
            raise ManifestError(f"{where}: must be a non-empty name with an object "
                                "{'runs': [...], 'shipped': ...}")
        unknown = [k for k in entry if k not in CONFIGURATION_KEYS]
        if unknown:
            raise ManifestError(f"{where}: unknown key {unknown[0]!r} (allowed: "
                                f"{list(CONFIGURATION_KEYS)})")
        folders, shipped = entry.get("runs"), entry.get("shipped")
        if not isinstance(folders, list) or not folders:
            raise ManifestError(f"{where}: 'runs' must be a non-empty list of run folders")
        if shipped not in folders:
            raise ManifestError(f"{where}: shipped {shipped!r} is not in its runs {folders}")
        selection = entry.get("selection", "")
        if not isinstance(selection, str):
            raise ManifestError(f"{where}: 'selection' must be a string")
        runs: list[Run] = []
        for folder in folders:
            run = _run(path, name, folder, folder == shipped)
            key = run.path.resolve()
            if key in seen:
                raise ManifestError(f"{where}: run {folder!r} is listed twice (also in "
                                    f"configuration {seen[key]!r})")
            seen[key] = name
            if run.model_sha256 in models:
                raise ManifestError(f"{where}: run {folder!r} holds the same {MODEL_FILE} as "
                                    f"run {models[run.model_sha256]!r}: not another seed")
            models[run.model_sha256] = folder
            same_seed = [r.folder for r in runs if r.seed == run.seed]
            if same_seed:
                raise ManifestError(f"{where}: run {folder!r} has seed {run.seed}, as run "
                                    f"{same_seed[0]!r}: each run of a configuration is a seed")
            runs.append(run)
        algos = {r.folder: _algo(r.path) for r in runs}
        if len(set(algos.values())) > 1:
            raise ManifestError(f"{where}: its runs train different algorithms ({algos})")
        out.append(Configuration(name, tuple(runs), selection))
    return out
