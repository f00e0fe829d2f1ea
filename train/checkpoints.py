"""Checkpoints of a run: the model, its VecNormalize statistics and (SAC, TQC) its replay buffer as
one.

Layout: ``checkpoints/model_<steps>_steps/`` holding :func:`checkpoint_files`, the last the
sha256 of the others (:data:`eval.commandline.CHECKSUMS`).  A checkpoint is written into a
temporary ``checkpoints/.partial-model_<steps>_steps-*`` folder and renamed into place once every
file is in it, so an interrupted save never becomes a checkpoint; :func:`find_checkpoints` also
passes over a checkpoint folder that lacks one of its files (or is a symbolic link); --resume
passes over one whose files are not as the run wrote them (``eval.commandline.changed_files``):
none of them is unpickled then (a pickle runs code).
"""

from __future__ import annotations

import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from agents.run_config import OFF_POLICY
from chute_env.extras import requires_extra
from eval.commandline import CHECKSUMS, write_checksums

with requires_extra("train"):
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback

CHECKPOINTS = "checkpoints"
NAME = re.compile(r"model_(\d+)_steps")


def checkpoint_files(algo: str) -> tuple[str, ...]:
    """What a complete checkpoint holds (the replay buffer only for the off-policy algorithms)."""
    return ("model.zip", "vecnormalize.pkl") + (
        ("replay_buffer.pkl",) if algo in OFF_POLICY else ()) + (CHECKSUMS,)


@dataclass(frozen=True)
class Checkpoint:
    path: Path  # the checkpoint folder
    steps: int


def find_checkpoints(out: Path, algo: str) -> tuple[list[Checkpoint], list[Checkpoint]]:
    """The complete checkpoints of a run folder, newest first, and the folders passed over
    (interrupted saves, checkpoints missing a file), newest first."""
    complete, incomplete = [], []
    root = Path(out) / CHECKPOINTS
    for path in root.glob("*model_*_steps*") if root.is_dir() else ():
        match = NAME.search(path.name)
        if not (match and path.is_dir()) or path.is_symlink():
            continue
        whole = NAME.fullmatch(path.name) and all(
            _regular(path / name) and (path / name).stat().st_size > 0
            for name in checkpoint_files(algo))
        (complete if whole else incomplete).append(Checkpoint(path, int(match.group(1))))
    for found in (complete, incomplete):
        found.sort(key=lambda c: (c.steps, c.path.name), reverse=True)
    return complete, incomplete


def _regular(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def symbolic_links(out: Path) -> list[Path]:
    """The symbolic links among a run's checkpoints (the folder, its entries and theirs): the
    run writes none, and follows or removes none."""
    root = Path(out) / CHECKPOINTS
    if root.is_symlink():
        return [root]
    links = []
    for entry in sorted(root.iterdir()) if root.is_dir() else ():
        inside = sorted(entry.iterdir()) if entry.is_dir() and not entry.is_symlink() else []
        links += [path for path in [entry, *inside] if path.is_symlink()]
    return links


def save_checkpoint(model: BaseAlgorithm, out: Path, algo: str) -> Checkpoint:
    """Write the model, its normalisation and (SAC, TQC) replay buffer as one checkpoint."""
    root = Path(out) / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    name = f"model_{model.num_timesteps}_steps"
    staging = Path(tempfile.mkdtemp(prefix=f".partial-{name}-", dir=root))
    try:
        model.save(staging / "model.zip")
        model.get_vec_normalize_env().save(str(staging / "vecnormalize.pkl"))
        if algo in OFF_POLICY:
            model.save_replay_buffer(staging / "replay_buffer.pkl")
        write_checksums(staging)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    target = root / name
    if target.exists():  # an incomplete checkpoint of the same step, passed over on resume
        shutil.rmtree(target)
    staging.rename(target)
    return Checkpoint(target, model.num_timesteps)


class CheckpointCallback(BaseCallback):
    """Every ``every`` timesteps: :func:`save_checkpoint`, then ``after(timesteps)``."""

    def __init__(self, out: Path, algo: str, every: int, after) -> None:
        super().__init__()
        self.out, self.algo, self.every, self.after = Path(out), algo, every, after
        self.next_save = 0

    def _on_training_start(self) -> None:
        self.next_save = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_save:
            self._on_training_start()  # the next multiple of ``every``
            save_checkpoint(self.model, self.out, self.algo)
            self.after(self.num_timesteps)
        return True
