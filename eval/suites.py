"""Scenario suites: frozen, versioned lists of per-episode conditions.

A *suite* is a list of complete condition dicts (the keys of ``env.reset(options=...)``, see
``chute_env.conditions``), one per episode.  Every policy evaluated on a suite flies exactly these
episodes: each reset passes the full dict, so no condition (gust, turbulence seed, dispersion) is
drawn from the env's own stream and the episodes are identical whatever the env's seed.

Named suites are generated deterministically by :func:`generate_suite` and shipped frozen as
``eval/suites/NAME.json``.  A file holds ``name``, ``version``, ``description``, ``generator`` (how
it was made), ``sha256`` (of the canonical JSON of ``episodes``, :func:`suite_hash`), ``labels``
(one short string per episode) and ``episodes``.  A test asserts that each shipped file equals what
the generator produces, so a suite cannot drift silently; change a suite only together with its
``version``.

========================= ===================================================================
suite                     episodes
========================= ===================================================================
``paper``                 the paper's cases (Sec. V-B): offsets 100-900 m in still air, the
                          26 m/s wind with a 500 m offset (Fig. 7), the 20 m/s gust between
                          3900 and 4000 m (Sec. II-D); everything else nominal
``nominal``               the ``train`` distribution with the wind and the gusts capped at
                          8 m/s (measured Mars descent winds, NOTES)
``train-heldout``         the ``train`` preset on seeds never used in training
``stress``                the ``stress`` preset: strong winds, shear, gusts, wide dispersions
``ood``                   out of distribution: even episodes winds of 15-22 m/s, odd
                          episodes offsets of 900-1500 m (each beyond the ``train`` ranges)
========================= ===================================================================

Drawn episode ``i`` of a suite with base seed ``b`` is ``draw_conditions(default_rng(b + i),
randomization)``: exactly what ``MarsParachute-v0`` with that randomization draws at its first
``reset(seed=b + i)``.  Base seeds are >= 2,000,000: training seeds its sub-envs 0, 1, ... and
the training-time evaluation 1,000,000 + i, so no suite episode is a training episode.

User suites are JSON files: a list of condition dicts, or an object with ``episodes`` (and
optionally ``name``, ``labels``).  A missing key takes its nominal value (as with
``{"nominal": true}``); ``"nominal": false`` is rejected, since the missing keys would then be drawn
differently by every env.  :func:`load_suite` validates every episode before anything runs and
raises :class:`SuiteError` naming the episode index and the offending key.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from chute_env.conditions import (
    PRESETS,
    Randomization,
    draw_conditions,
    nominal_conditions,
    validate_conditions,
    wind_field,
)

SUITES_DIR = Path(__file__).parent / "suites"
HANDOVER_ALTITUDE_M = 1000.0  # the env default (the shear profile is referenced to it)
CONDITION_KEYS = tuple(nominal_conditions())  # offset_m, wind_m_s, ..., noise_seed
PAPER_GUST = {"speed_m_s": 20.0, "top_m": 4000.0, "bottom_m": 3900.0, "ramp_m": 10.0}  # Sec. II-D


class SuiteError(ValueError):
    """An invalid suite: ``index`` is the bad episode (None for the file), ``key`` the key."""

    def __init__(self, message: str, index: int | None = None, key: str | None = None) -> None:
        super().__init__(message)
        self.index = index
        self.key = key


@dataclass(frozen=True)
class Suite:
    """A list of complete condition dicts with its identity (name, version, hash)."""

    name: str
    episodes: list[dict]
    labels: list[str]
    version: int = 1
    description: str = ""
    generator: dict = field(default_factory=dict)
    source: str = ""  # "named", a file path, or "preset:NAME"

    @property
    def sha256(self) -> str:
        return suite_hash(self.episodes)

    def head(self, n: int | None) -> Suite:
        """The first ``n`` episodes (all when None); the identity records the subset."""
        if n is None or n >= len(self.episodes):
            return self
        if n < 1:
            raise ValueError(f"episodes must be >= 1, got {n}")
        return replace(self, episodes=self.episodes[:n], labels=self.labels[:n])

    def to_json(self) -> dict:
        return {"name": self.name, "version": self.version, "description": self.description,
                "generator": self.generator, "sha256": self.sha256, "labels": self.labels,
                "episodes": self.episodes}


@dataclass(frozen=True)
class DrawnSuite:
    """A suite drawn from randomizations: episode i uses ``randomizations[i % len]``."""

    description: str
    randomizations: tuple[tuple[str, Randomization], ...]
    base_seed: int
    count: int
    version: int = 1


def _capped(preset: str, **ranges) -> Randomization:
    return replace(PRESETS[preset], **ranges)


DRAWN_SUITES: dict[str, DrawnSuite] = {
    "nominal": DrawnSuite(
        "train distribution with winds and gusts up to 8 m/s",
        (("nominal", _capped("train", wind_m_s=(0.0, 8.0), gust_speed_m_s=(0.0, 8.0))),),
        base_seed=3_000_000, count=500),
    "train-heldout": DrawnSuite(
        "train preset on seeds never used in training (training: 0..num_envs-1; "
        "training-time evaluation: 1,000,000 + i)",
        (("train", PRESETS["train"]),), base_seed=2_000_000, count=1000),
    # version 2: the full stress preset (version 1 capped the shear at 3 m/s/km, the limit of the
    # env's wind profile before the env fix of its shear layer)
    "stress": DrawnSuite(
        "stress preset: strong winds, shear, gusts, turbulence and wide dispersions",
        (("stress", PRESETS["stress"]),), base_seed=4_000_000, count=500, version=2),
    "ood": DrawnSuite(
        "out of distribution: even episodes winds 15-22 m/s, odd episodes offsets 900-1500 m "
        "(train preset otherwise)",
        (("ood-wind", _capped("train", wind_m_s=(15.0, 22.0))),
         ("ood-offset", _capped("train", offset_m=(900.0, 1500.0)))),
        base_seed=5_000_000, count=500),
}
PAPER_DESCRIPTION = ("the paper's cases (Sec. V-B): offsets 100-900 m in still air, 26 m/s wind "
                     "with 500 m offset, 20 m/s gust at 3900-4000 m; otherwise nominal")
SUITE_NAMES = ("paper", *DRAWN_SUITES)


def canonical_json(value) -> str:
    """The JSON text that is hashed: sorted keys, no whitespace, shortest float repr, no NaN."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def suite_hash(episodes: list[dict]) -> str:
    return hashlib.sha256(canonical_json(episodes).encode()).hexdigest()


def _label(c: dict, prefix: str = "") -> str:
    parts = [f"offset {c['offset_m']:+.0f} m", f"wind {c['wind_m_s']:+.1f} m/s"]
    if c["shear_m_s_per_km"]:
        parts.append(f"shear {c['shear_m_s_per_km']:+.1f} m/s/km")
    if c["gust"]:
        parts.append(f"gust {c['gust']['speed_m_s']:+.1f} m/s")
    t = c["turbulence"]
    if t:
        parts.append(f"Dryden {t['intensity_m_s']:.1f} m/s" if "intensity_m_s" in t
                     else f"sine {t['amplitude_m_s']:.1f} m/s")
    return (prefix + ": " if prefix else "") + ", ".join(parts)


def paper_suite() -> Suite:
    episodes, labels = [], []
    for offset in range(100, 1000, 100):
        episodes.append(validate_conditions({**nominal_conditions(), "offset_m": float(offset)}))
        labels.append(f"paper: offset {offset} m, still air (Fig. 6)")
    episodes.append(validate_conditions({**nominal_conditions(), "offset_m": 500.0,
                                         "wind_m_s": 26.0}))
    labels.append("paper: offset 500 m, wind 26 m/s (Fig. 7)")
    episodes.append(validate_conditions({**nominal_conditions(), "gust": dict(PAPER_GUST)}))
    labels.append("paper: gust 20 m/s at 3900-4000 m, offset 0 m (Sec. II-D)")
    return Suite("paper", episodes, labels, 1, PAPER_DESCRIPTION,
                 {"kind": "explicit", "cases": "Sec. V-B and II-D"}, "named")


def draw_suite(name: str, spec: DrawnSuite) -> Suite:
    episodes, labels = [], []
    for i in range(spec.count):
        tag, randomization = spec.randomizations[i % len(spec.randomizations)]
        c = validate_conditions(draw_conditions(np.random.default_rng(spec.base_seed + i),
                                                randomization))
        check_flyable(c, i)
        episodes.append(c)
        labels.append(_label(c, tag))
    generator = {"kind": "draw_conditions", "base_seed": spec.base_seed, "count": spec.count,
                 "episode_i": "draw_conditions(default_rng(base_seed + i), randomizations[i % n])",
                 "randomizations": {tag: r.to_dict() for tag, r in spec.randomizations}}
    generator = json.loads(json.dumps(generator))  # tuples as lists, as read back from a file
    return Suite(name, episodes, labels, spec.version, spec.description, generator, "named")


def generate_suite(name: str) -> Suite:
    """A named suite, generated from its definition (what the shipped file must equal)."""
    if name == "paper":
        return paper_suite()
    if name not in DRAWN_SUITES:
        raise SuiteError(f"unknown suite {name!r}; named suites: {list(SUITE_NAMES)}")
    return draw_suite(name, DRAWN_SUITES[name])


def preset_suite(preset: str, count: int, base_seed: int) -> Suite:
    """An ad-hoc suite of ``count`` episodes from a randomization preset (``preset:NAME``)."""
    if preset not in PRESETS:
        raise SuiteError(f"unknown preset {preset!r} in 'preset:{preset}'; presets: "
                         f"{sorted(PRESETS)}")
    spec = DrawnSuite(f"{count} episodes of the {preset} preset from base seed {base_seed}",
                      ((preset, PRESETS[preset]),), base_seed, count)
    return replace(draw_suite(f"preset:{preset}", spec), source=f"preset:{preset}")


def write_suite(suite: Suite, path: Path) -> None:
    """Write a suite file: header fields, then one episode per line (diff-friendly)."""
    header = suite.to_json()
    episodes, labels = header.pop("episodes"), header.pop("labels")
    lines = ["{"]
    lines += [f"  {json.dumps(k)}: {json.dumps(v, sort_keys=True)}," for k, v in header.items()]
    lines.append('  "labels": [')
    lines += [f"    {json.dumps(s)}{',' if i < len(labels) - 1 else ''}"
              for i, s in enumerate(labels)]
    lines.append("  ],")
    lines.append('  "episodes": [')
    lines += [f"    {canonical_json(c)}{',' if i < len(episodes) - 1 else ''}"
              for i, c in enumerate(episodes)]
    lines += ["  ]", "}"]
    Path(path).write_text("\n".join(lines) + "\n")


# --- loading and validation ---------------------------------------------------------------------
def complete_conditions(entry, index: int) -> dict:
    """A user's (possibly partial) condition dict, completed with nominal values and validated.

    Raises :class:`SuiteError` with the episode index and the offending key."""
    if not isinstance(entry, dict):
        raise SuiteError(f"episode {index}: must be a dict of conditions, got "
                         f"{type(entry).__name__}", index)
    for key in entry:
        if key not in (*CONDITION_KEYS, "nominal"):
            raise SuiteError(f"episode {index}: unknown condition key {key!r}; allowed: "
                             f"{list(CONDITION_KEYS)}", index, key)
    if entry.get("nominal", True) is not True:
        raise SuiteError(f"episode {index}: 'nominal' must be true or absent (missing keys take "
                         f"their nominal values), got {entry['nominal']!r}", index, "nominal")
    base = nominal_conditions()
    for key in CONDITION_KEYS:  # one key at a time, so the error names the key
        if key in entry:
            try:
                validate_conditions({**base, key: entry[key]})
            except (ValueError, TypeError, KeyError) as error:
                raise SuiteError(f"episode {index}: key {key!r}: {error}", index, key) from None
    merged = {**base, **{k: v for k, v in entry.items() if k != "nominal"}}
    try:
        conditions = validate_conditions(merged)
    except (ValueError, TypeError, KeyError) as error:  # pragma: no cover - per key above
        raise SuiteError(f"episode {index}: {error}", index) from None
    check_flyable(conditions, index)
    return conditions


def check_flyable(c: dict, index: int) -> None:
    """The env must be able to build the episode's wind field (some limits live only there)."""
    for key in ("shear_m_s_per_km", "gust", "turbulence"):
        try:
            wind_field({**nominal_conditions(), key: c[key]}, HANDOVER_ALTITUDE_M)
        except ValueError as error:
            raise SuiteError(f"episode {index}: key {key!r}: the env cannot fly it: {error}",
                             index, key) from None


def parse_suite(data, name: str, source: str) -> Suite:
    """A suite from parsed JSON (a list of condition dicts or an object with ``episodes``)."""
    meta: dict = {}
    if isinstance(data, dict):
        if "episodes" not in data:
            raise SuiteError(f"{source}: a suite object needs an 'episodes' list")
        meta, data = data, data["episodes"]
    if not isinstance(data, list) or not data:
        raise SuiteError(f"{source}: 'episodes' must be a non-empty list of condition dicts")
    episodes = []
    for i, entry in enumerate(data):
        try:
            episodes.append(complete_conditions(entry, i))
        except SuiteError as error:
            raise SuiteError(f"{source}: {error}", error.index, error.key) from None
    labels = meta.get("labels") or [_label(c) for c in episodes]
    if not (isinstance(labels, list) and len(labels) == len(episodes)
            and all(isinstance(s, str) for s in labels)):
        raise SuiteError(f"{source}: 'labels' must be a list of {len(episodes)} strings")
    version = meta.get("version", 1)
    if isinstance(version, bool) or not isinstance(version, int):
        raise SuiteError(f"{source}: 'version' must be an integer, got {version!r}")
    suite = Suite(str(meta.get("name", name)), episodes, labels, version,
                  str(meta.get("description", "")), meta.get("generator") or {}, source)
    stated = meta.get("sha256")
    if stated is not None and stated != suite.sha256:
        raise SuiteError(f"{source}: sha256 {stated} does not match the episodes "
                         f"({suite.sha256}); the file was edited without updating its hash")
    return suite


def load_suite_file(path: str | Path) -> Suite:
    path = Path(path)
    try:
        data = json.loads(path.read_text(), parse_constant=_reject_constant)
    except OSError as error:
        raise SuiteError(f"cannot read suite file {path}: {error}") from None
    except json.JSONDecodeError as error:
        raise SuiteError(f"{path}: not valid JSON: {error}") from None
    return parse_suite(data, path.stem, str(path))


def _reject_constant(name: str):
    raise SuiteError(f"non-finite number {name} in the suite file")


def load_suite(name_or_file: str, episodes: int | None = None, seed: int = 0) -> Suite:
    """A named suite (from its shipped file), ``preset:NAME`` (``episodes`` drawn from base seed
    ``seed``) or a JSON file; the first ``episodes`` episodes when given."""
    if name_or_file.startswith("preset:"):
        if episodes is None:
            raise SuiteError("a 'preset:NAME' suite needs --episodes")
        return preset_suite(name_or_file.split(":", 1)[1], episodes, seed)
    if name_or_file in SUITE_NAMES:
        path = SUITES_DIR / f"{name_or_file}.json"
        suite = replace(load_suite_file(path), source="named")
    elif Path(name_or_file).is_file():
        suite = load_suite_file(name_or_file)
    else:
        raise SuiteError(f"--suite {name_or_file!r} is neither a named suite "
                         f"{list(SUITE_NAMES)}, 'preset:NAME', nor an existing JSON file")
    return suite.head(episodes)


def main(argv: list[str] | None = None) -> None:
    """``python -m eval.suites [NAME ...]``: regenerate the shipped suite files."""
    import argparse

    parser = argparse.ArgumentParser(description="Regenerate the frozen suite files in "
                                     "eval/suites/ from their definitions.")
    parser.add_argument("names", nargs="*", default=list(SUITE_NAMES),
                        help=f"suites to write (default: all of {list(SUITE_NAMES)})")
    args = parser.parse_args(argv)
    SUITES_DIR.mkdir(exist_ok=True)
    for name in args.names:
        suite = generate_suite(name)
        write_suite(suite, SUITES_DIR / f"{name}.json")
        print(f"{name}: {len(suite.episodes)} episodes, sha256 {suite.sha256}")


if __name__ == "__main__":
    main()
