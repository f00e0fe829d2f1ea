"""``python -m train.seeds``: one configuration trained on several seeds, as independent jobs.

Example (two seeds at once on this machine, then the same on a Ray cluster)::

    python -m train.seeds --algo ppo --config ppo.yaml --seeds 2,3 --workers 2 --out runs
    python -m train.seeds --algo sac --seeds 8,9,10 --backend ray --ray-address HOST:PORT

Each seed is one ``python -m train`` run (``train.cli.main``) into ``OUT/<config>_seed<N>``, with
the same ``--config``, ``--timesteps`` and ``--set`` values; its run folder describes itself as
any other (command, seed, revision, timing, learning curve).  Everything is checked before the
first seed starts: the seeds (whole numbers in the seed range, no repeats), the config with its
overrides (built once, as ``python -m train`` builds it), each run folder (missing or empty; with
``--resume``, a run of this configuration to continue).  ``--backend local`` runs ``--workers``
seeds at a time in spawned single-threaded processes (``eval.workers.spawn_pool``), ``ray`` as
Ray tasks of one CPU each (``eval.workers.run_ray``: a local Ray, or the cluster at
``--ray-address``, whose nodes need the checkout).  A seed's result does not depend on how many
run beside it (each run is seeded and single-threaded; its wall time does).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from eval.commandline import (
    UsageError,
    check_backend,
    check_not_project,
    check_output,
    check_range,
    command_main,
    description,
    holds_marker,
)
from eval.options import add_backend, add_workers, whole_number

PROG = "python -m train.seeds"
MAX_SEEDS = 64


def build_parser() -> argparse.ArgumentParser:
    from agents.run_config import ALGORITHMS
    from train.cli import SEED_RANGE
    from train.config import CONFIG_DIR

    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__))
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), required=True,
                        help="algorithm; must match the config's 'algo'")
    parser.add_argument("--config", default=None,
                        help=f"YAML config (default: {CONFIG_DIR}/<algo>.yaml); a bare file "
                             "name is also looked up there")
    parser.add_argument("--seeds", required=True,
                        help=f"comma-separated seeds, whole numbers in [{SEED_RANGE[0]}, "
                             f"{SEED_RANGE[1]}], at most {MAX_SEEDS}, e.g. 1,2,3")
    parser.add_argument("--timesteps", type=whole_number, default=None,
                        help="total environment steps of each run (overrides "
                             "training.total_timesteps)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one config value in every run (YAML syntax); repeatable")
    parser.add_argument("--out", type=Path, default=Path("runs"),
                        help="folder of the run folders <config>_seed<N>. Default: runs")
    add_workers(parser, 1, default=1, note="seeds trained at once")
    add_backend(parser)
    parser.add_argument("--resume", action="store_true",
                        help="continue each seed's run folder from its newest complete "
                             "checkpoint (a seed with no run folder yet starts afresh)")
    return parser


def parse_seeds(text: str) -> list[int]:
    from train.cli import SEED_RANGE

    tokens = [t.strip() for t in text.split(",") if t.strip()]
    if not tokens:
        raise UsageError(f"--seeds must list seeds, e.g. 1,2,3; got {text!r}")
    seeds = []
    for token in tokens:
        try:
            seed = int(token)
        except ValueError:
            raise UsageError(f"--seeds: {token!r} is not a whole number") from None
        check_range("--seeds", seed, *SEED_RANGE)
        seeds.append(seed)
    if len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds must not repeat a seed, got {text!r}")
    check_range("number of --seeds", len(seeds), 1, MAX_SEEDS)
    return seeds


def run_argv(args: argparse.Namespace, seed: int, out: Path, resume: bool) -> list[str]:
    """The ``python -m train`` arguments of one seed (``resume``: continue its run folder)."""
    argv = ["--algo", args.algo, "--seed", str(seed), "--out", str(out), "--no-progress"]
    if args.config is not None:
        argv += ["--config", args.config]
    if args.timesteps is not None:
        argv += ["--timesteps", str(args.timesteps)]
    for item in args.set:
        argv += ["--set", item]
    return argv + (["--resume"] if resume else [])


def validate(args: argparse.Namespace) -> tuple:
    """The (seed, run folder, train argv) jobs; :class:`UsageError` for anything refused."""
    from agents.run_config import MAX_TIMESTEPS
    from train.cli import RUN
    from train.config import check_seed_streams, load_config
    from train.run import check_buildable
    from train.run_record import run_finished

    seeds = parse_seeds(args.seeds)
    check_backend(args, 1)  # one training per core
    overrides = list(args.set)
    if args.timesteps is not None:
        check_range("--timesteps", args.timesteps, 1, MAX_TIMESTEPS)
        overrides.append(f"training.total_timesteps={args.timesteps}")
    config_name = f"{args.algo}.yaml" if args.config is None else args.config
    config = load_config(config_name, overrides, algo=args.algo)
    for seed in seeds:
        check_seed_streams(config, seed)
    check_not_project(Path(args.out))
    check_seed_folders(Path(args.out))
    jobs = []
    folders = {seed: Path(args.out) / f"{Path(config_name).stem}_seed{seed}" for seed in seeds}
    if args.resume and not any(holds_marker(out, RUN) for out in folders.values()):
        raise UsageError(f"--resume: no seed has a run folder of python -m train under "
                         f"{args.out} ({', '.join(p.name for p in folders.values())}): run "
                         "them without --resume")
    complete = []
    for seed, out in folders.items():
        resume = args.resume and holds_marker(out, RUN)  # a seed not begun starts afresh
        if resume and run_finished(out):  # nothing left to train: not a job
            print(f"{PROG}: seed {seed}: its run has trained its whole budget: {out}",
                  file=sys.stderr)
            complete.append(str(out))
            continue
        if not args.resume and holds_marker(out, RUN):
            raise UsageError(f"{out} already holds a run (run.json): continue the seeds with "
                             "--resume, or choose another --out")
        if not resume:
            check_output(out, None, option=f"seed {seed}'s run folder")
        jobs.append((seed, str(out), run_argv(args, seed, out, resume)))
    check_buildable(config)
    return jobs, complete


SEED_FOLDER = re.compile(r"\.?.+_seed\d+(\.lock)?")  # a seed's run folder or its lock


def check_seed_folders(out: Path) -> None:
    """``--out`` holds seeds' run folders (``CONFIG_seedN``, and their locks while they train)
    and nothing else: another command's output is refused, left as it is."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise UsageError(f"--out {out} must be a folder (it is a file or a link)")
    if not out.is_dir():
        return
    for entry in sorted(out.iterdir()):
        folder = entry.is_dir() and not entry.is_symlink() and not entry.name.startswith(".")
        lock = entry.is_file() and entry.name.startswith(".") and entry.name.endswith(".lock")
        if not (SEED_FOLDER.fullmatch(entry.name) and (folder or lock)):
            raise UsageError(f"--out {out} holds {entry.name!r}, which is not a seed's run folder "
                             f"of {PROG} (CONFIG_seedN); it is left as it is: choose another "
                             "--out")


def train_seed(job: tuple) -> tuple[int, str]:
    """Worker entry point: one seed's ``python -m train`` -> (seed, run folder)."""
    from train.cli import main

    seed, out, argv = job
    main(argv)
    return seed, out


def run(jobs: list[tuple], complete: list[str], args: argparse.Namespace,
        command: str) -> list[str]:
    done: list[str] = list(complete)

    def collect(seed: int, out: str) -> None:
        done.append(out)
        print(f"{PROG}: seed {seed} done: {out}", file=sys.stderr)

    from eval.workers import run_tasks

    run_tasks(train_seed, jobs, args.workers, collect, args.backend, args.ray_address)
    return sorted(done)


def main(argv: list[str] | None = None) -> list[str]:
    """Train every seed; returns the run folders (tests call this directly)."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: "each seed's run folder keeps its checkpoints: the same "
                                     "command with --resume continues them and starts the "
                                     "seeds not begun")


if __name__ == "__main__":
    main()
