"""Command line of the training pipeline.

Everything is checked before the run folder is touched (``eval.commandline``: a refusal exits
with status 2 and one line): the arguments, the config (``train.config``, then one trial build of
the algorithm) and the run folder.  A new run needs a missing or empty ``--out``, or one holding
only a run interrupted before its first checkpoint (nothing to resume: its own files, by
:func:`_interrupted_run`, which the new run replaces, starting it afresh); ``--resume``
needs a run folder with its run.json as written (``train.run_record``), its config.yaml as trained
(the sha256 run.json records) and a complete checkpoint as written (the newest such is taken,
and the command says which it passed over; a symbolic link among the checkpoints is refused),
continues with the run's own config and seed, and refuses a ``--config`` / ``--set`` /
``--seed`` that would change the run, except the budget and the evaluation and checkpoint
frequencies (:data:`RESUMABLE`), which apply to the rest of the run.
"""

from __future__ import annotations

import argparse
import sys
from fnmatch import fnmatchcase
from pathlib import Path, PurePath

from agents.run_config import ALGORITHMS, MAX_TIMESTEPS, Config
from eval.commandline import (
    OutputKind,
    UsageError,
    changed_files,
    check_output,
    check_range,
    claim_output,
    holds_marker,
    run_main,
)
from eval.options import whole_number
from train.config import CONFIG_DIR, check_seed_streams, load_config
from train.run_record import SEED_RANGE, run_record

PROG = "python -m train"
RUN = OutputKind(PROG, "run.json", ())  # the marker of a run folder (never replaced)
# what --resume may change: read afresh by every session
RESUMABLE = ("training.total_timesteps", "training.eval_freq", "training.checkpoint_freq")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Train a PPO, SAC, RecurrentPPO or TQC agent on MarsParachute-v0 into a "
                    "self-describing run folder (config, monitor and evaluation CSVs, best and "
                    "final model, normalisation statistics, checkpoints, TensorBoard logs, "
                    "learning curve).")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), required=True,
                        help="algorithm; must match the config's 'algo'")
    parser.add_argument("--config", default=None,
                        help=f"YAML config (default: {CONFIG_DIR}/<algo>.yaml, or with --resume "
                             "the run's config.yaml); a bare file name is also looked up in "
                             "that folder")
    parser.add_argument("--seed", type=whole_number, default=None,
                        help=f"seed of the policy initialisation and the training episodes, in "
                             f"[{SEED_RANGE[0]}, {SEED_RANGE[1]}] (default: 0, or with --resume "
                             "the run's)")
    parser.add_argument("--timesteps", type=whole_number, default=None,
                        help="total environment steps (overrides training.total_timesteps)")
    parser.add_argument("--out", type=Path, required=True,
                        help="run folder to write: missing or empty (or with --resume, the run "
                             "to continue)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one config value (YAML syntax), e.g. "
                             "--set algorithm.learning_rate=1.0e-4; repeatable")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its newest complete checkpoint "
                             "(after an interruption); only " + ", ".join(RESUMABLE) + " may "
                             "change")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: list[str] | None = None) -> Path:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    return run_main(PROG, lambda: _train(args, argv), lambda: _what_is_kept(args.out))


def _what_is_kept(out: Path) -> str:
    """What an interrupted run leaves, said as it is: a checkpoint to resume, or nothing."""
    from train.checkpoints import find_checkpoints

    try:
        algo = load_config(out / "config.yaml").algo if holds_marker(out, RUN) else None
    except (UsageError, OSError):  # a ConfigError is a UsageError
        algo = None
    if algo is not None and find_checkpoints(out, algo)[0]:
        return (f"the run folder {out} keeps its checkpoints: continue it with the same "
                "command and --resume")
    return (f"no checkpoint was written (the run folder {out} has none to resume): run the "
            "command again without --resume")


def _train(args: argparse.Namespace, argv: list[str]) -> Path:
    from train.run import check_buildable, train

    if args.seed is not None:
        check_range("--seed", args.seed, *SEED_RANGE)
    overrides = list(args.set)
    if args.timesteps is not None:
        check_range("--timesteps", args.timesteps, 1, MAX_TIMESTEPS)
        overrides.append(f"training.total_timesteps={args.timesteps}")
    restart = None
    if args.resume:
        config, seed, checkpoint = _resumable(args, overrides)
    else:
        restart = _interrupted_run(args.out) if holds_marker(args.out, RUN) else None
        if restart is None:
            check_output(args.out, None)
        config = load_config(f"{args.algo}.yaml" if args.config is None else args.config,
                             overrides, algo=args.algo)
        seed, checkpoint = 0 if args.seed is None else args.seed, None
    if config.algo != args.algo:
        raise UsageError(f"--algo {args.algo} does not match the config's algo '{config.algo}'")
    check_seed_streams(config, seed)
    steps = check_buildable(config)
    if checkpoint is not None and steps < checkpoint.steps:
        raise UsageError(f"training.total_timesteps must train at least {checkpoint.steps} steps "
                         f"(the checkpoint to resume, {checkpoint.path.name}), got "
                         f"{config.training.total_timesteps} (it trains {steps})")
    if steps != config.training.total_timesteps:
        print(f"{PROG}: note: training.total_timesteps = {config.training.total_timesteps} "
              f"trains {steps} steps (whole collections of the algorithm's rollout; run.json "
              "records both)", file=sys.stderr)
    claim_output(args.out)
    if restart is not None:  # checked again now that no other command can write it
        _start_afresh(args.out, _interrupted_run(args.out))
    out = train(config, seed, args.out, checkpoint=checkpoint, progress=not args.no_progress,
                argv=argv)
    print(f"run folder: {out}")
    return out


def _resumable(args: argparse.Namespace, overrides: list[str]) -> tuple:
    """(config, seed, checkpoint) of the run in ``--out`` to continue (see the module doc)."""
    from agents.learned import RunFolderError, check_unedited
    from train.checkpoints import find_checkpoints, symbolic_links

    out = args.out
    if not holds_marker(out, RUN):
        what = ("its run.json is not a readable run record of this command"
                if (Path(out) / "run.json").exists() else "no run.json")
        raise UsageError(f"--resume: --out {out} is not a run folder of {PROG} ({what})")
    run_seed = run_record(out)["seed"]
    saved = load_config(out / "config.yaml")
    try:
        check_unedited(out, (out / "config.yaml").read_text())
    except RunFolderError as error:
        raise UsageError(f"--resume: {error}") from None
    config = load_config(out / "config.yaml" if args.config is None else args.config, overrides)
    changed = _differences(saved, config)
    if changed:
        raise UsageError("--resume cannot change " + "; ".join(changed) + ": the checkpoints "
                         "were trained with the run's values; start a new run instead (only "
                         + ", ".join(RESUMABLE) + " may change)")
    if args.seed is not None and args.seed != run_seed:
        raise UsageError(f"--resume cannot change the seed: the run has --seed {run_seed}, "
                         f"got {args.seed}")
    links = symbolic_links(out)
    if links:
        raise UsageError(f"--resume: {links[0]} is a symbolic link ({PROG} writes none among "
                         "its checkpoints, and follows or removes none); it is left as it is: "
                         "remove it to resume, or start a new run")
    complete, incomplete = find_checkpoints(out, saved.algo)
    edited = []  # complete checkpoints newer than the one taken, whose files changed
    while complete and (files := changed_files(complete[0].path)):
        edited.append(f"{complete.pop(0).path.name} ({', '.join(files)})")
    newest = complete[0].steps if complete else -1
    unfinished = ", ".join(c.path.name for c in incomplete if c.steps >= newest)
    passed_over = "; ".join(
        ([f"the incomplete {unfinished}"] if unfinished else [])
        + ([f"files changed since they were written: {', '.join(edited)}"] if edited else []))
    if not complete:
        afresh = ""
        try:
            _interrupted_run(out)
            afresh = (": the run was interrupted before its first checkpoint; run the command "
                      "again without --resume to start it afresh")
        except UsageError:
            pass
        raise UsageError(f"--resume: no complete checkpoint as written in {out / 'checkpoints'}"
                         + (f" (passed over {passed_over})" if passed_over else "")
                         + "; nothing to resume" + afresh)
    if passed_over:
        print(f"{PROG}: resuming from {complete[0].path.name}, the newest complete checkpoint; "
              f"passed over {passed_over}", file=sys.stderr)
    return config, run_seed, complete[0]


# Everything a run interrupted before its first checkpoint can hold, all of it written by
# train.run in that one session (as path components: fnmatch patterns, "/" never matched)
INTERRUPTED_RUN = (
    "run.json", "config.yaml", "monitor.monitor.csv", "evaluations.csv", "best_model.zip",
    "best_vecnormalize.pkl", ".run.json.partial-*", ".config.yaml.partial-*",
    ".best_vecnormalize.pkl.partial", ".best_model.partial.zip",
    "tensorboard", "tensorboard/run_*", "tensorboard/run_*/events.out.tfevents.*",
    "checkpoints", "checkpoints/.partial-model_*_steps-*",
    *(f"checkpoints/.partial-model_*_steps-*/{name}" for name in (
        "model.zip", "vecnormalize.pkl", "replay_buffer.pkl", "SHA256SUMS",
        ".SHA256SUMS.partial-*")))


def _layout(relative: PurePath) -> bool:
    return any(len(pattern.split("/")) == len(relative.parts) and all(
        fnmatchcase(part, piece) for part, piece in zip(relative.parts, pattern.split("/")))
        for pattern in INTERRUPTED_RUN)


def _interrupted_run(out: Path) -> list[Path]:
    """The files of the run in ``out`` when it was interrupted before its first checkpoint, so
    that the command may start it afresh: its run.json as written says it trained no step in no
    earlier session (``timesteps_done`` 0, no ``resumed_from``), its config.yaml is the one that
    record hashes, it holds no checkpoint and no final model, and every entry is one
    ``train.run`` writes then (:data:`INTERRUPTED_RUN`; no symbolic link).  Anything else is a
    run to continue with --resume, or a folder that is not only the run's: :class:`UsageError`,
    and the folder is left as it is."""
    from agents.learned import RunFolderError, check_unedited

    refused = f"--out {out} already holds a run (run.json)"
    try:
        record = run_record(out)
        check_unedited(out, (out / "config.yaml").read_text())
    except (UsageError, RunFolderError, OSError, ValueError):
        raise UsageError(f"{refused}: continue it with --resume, or choose a new folder"
                         ) from None
    done, sessions = record.get("timesteps_done"), record.get("resumed_from", [])
    if done != 0 or sessions or not record.get("config_sha256") or (out / "final_model.zip"
                                                                     ).exists():
        raise UsageError(f"{refused}: continue it with --resume, or choose a new folder")
    found = sorted(out.rglob("*"))
    for path in found:
        relative = path.relative_to(out)
        if path.is_symlink() or not _layout(relative):
            raise UsageError(f"{refused}, interrupted before its first checkpoint, but "
                             f"{relative} is not a file {PROG} writes there; the folder is left "
                             "as it is: remove it or choose another --out")
    return found


def _start_afresh(out: Path, files: list[Path]) -> None:
    """Remove the files of a run interrupted before its first checkpoint (those
    :func:`_interrupted_run` found: the run's own), to train it again from the start."""
    print(f"{PROG}: note: --out {out} holds a run interrupted before its first checkpoint "
          "(nothing to resume): starting it afresh", file=sys.stderr)
    for path in sorted(files, key=lambda p: len(p.parts), reverse=True):
        if path.is_dir() and not path.is_symlink():
            path.rmdir()  # emptied first: deepest paths go first
        else:
            path.unlink(missing_ok=True)


def _differences(saved: Config, config: Config) -> list[str]:
    """``section.key: old -> new`` for each setting that differs, outside :data:`RESUMABLE`."""
    before, after = _flat(saved.to_dict()), _flat(config.to_dict())
    return [f"{key}: {before.get(key)!r} -> {after.get(key)!r}"
            for key in sorted(set(before) | set(after))
            if key not in RESUMABLE and before.get(key) != after.get(key)]


def _flat(config: dict) -> dict:
    flat = {"algo": config["algo"]}
    for section in ("env", "training", "algorithm"):
        flat.update({f"{section}.{key}": value for key, value in config[section].items()})
    return flat
