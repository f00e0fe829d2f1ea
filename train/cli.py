"""Command line of the training pipeline.

Everything is checked before the run folder is touched (``eval.commandline``: a refusal exits
with status 2 and one line): the arguments, the config (``train.config``, then one trial build of
the algorithm) and the run folder.  A new run needs a missing or empty ``--out``; ``--resume``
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
from pathlib import Path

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
from train.config import CONFIG_DIR, load_config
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
    if args.resume:
        config, seed, checkpoint = _resumable(args, overrides)
    else:
        if holds_marker(args.out, RUN):
            raise UsageError(f"--out {args.out} already holds a run (run.json): continue it "
                             "with --resume, or choose a new folder")
        check_output(args.out, None)
        config = load_config(f"{args.algo}.yaml" if args.config is None else args.config,
                             overrides)
        seed, checkpoint = 0 if args.seed is None else args.seed, None
    if config.algo != args.algo:
        raise UsageError(f"--algo {args.algo} does not match the config's algo '{config.algo}'")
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
        raise UsageError(f"--resume: --out {out} is not a run folder of {PROG} (no run.json)")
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
        raise UsageError(f"--resume: no complete checkpoint as written in {out / 'checkpoints'}"
                         + (f" (passed over {passed_over})" if passed_over else "")
                         + "; nothing to resume")
    if passed_over:
        print(f"{PROG}: resuming from {complete[0].path.name}, the newest complete checkpoint; "
              f"passed over {passed_over}", file=sys.stderr)
    return config, run_seed, complete[0]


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
