"""What the project's command lines share: one error for refused input, and safe output folders.

Refused input
-------------
Each ``main()`` checks its arguments, its config and its output folder before any long work and
raises :class:`UsageError` for what it refuses (the field, the value, what is allowed);
:func:`run_main` prints it as ``PROG: error: MESSAGE`` and exits with status 2, without a
traceback, and turns Ctrl-C into a one-line message and status 130.  Before that, while a
command's modules load (seconds: torch, numba, scipy), Ctrl-C also ends in one line and status
130 (``eval.loading.quiet_ctrl_c_while_loading``, set by the ``eval`` and ``train`` packages when
Python runs one of their modules), not in a traceback from whichever module was loading.

Output folders
--------------
An output folder (:func:`check_output`) may be replaced only when it is recognisably the
command's own earlier output (:class:`OutputKind`): it holds the command's marker, a JSON record
whose ``command`` names the command, nothing but names the command writes, and every file as the
command wrote it (:data:`CHECKSUMS`, the sha256 of each file, checked with ``sha256sum -c``:
a file edited by hand keeps the folder).  A missing or empty folder is used as it is; anything
else (a folder with other files, a file, a symbolic link, the project's source folders) is
refused.  :func:`staged_output` writes into a temporary sibling folder and moves it into place
only once everything is written: an interrupted or failed run leaves the previous output as it
was.
"""

from __future__ import annotations

import argparse
import errno
import hashlib
import json
import math
import numbers
import os
import shlex
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path, PurePath
from typing import TypeVar

from chute_env.validation import UsageError, check_range  # noqa: F401 (the commands' import)
from eval.loading import _interrupt_again, _InterruptedWhileLoading

T = TypeVar("T")
PROJECT_ROOT = Path(__file__).resolve().parent.parent
SOURCE_FOLDERS = ("chute_env", "agents", "eval", "train", "tests", ".git")
CHECKSUMS = "SHA256SUMS"  # in each staged output: "DIGEST  PATH" per file, as sha256sum writes


# the outputs this process holds (claim_output), released when the run_main that claimed them ends
_CLAIMED: list[Path] = []
_MADE: dict[Path, list[Path]] = {}  # per lock: the folders claim_output made for it


_LOCK_KEYS = {"pid", "command"}  # the keys of the record claim_output writes, and no others


def _lock_path(path: Path) -> Path:
    return path.absolute().parent / f".{path.name}.lock"


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    try:  # a zombie has ended
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def claim_output(path: Path, option: str = "--out") -> None:
    """Hold ``path`` (an output folder or file) for this command until the :func:`run_main`
    that runs it returns: a lock file beside it, ``.NAME.lock``, created atomically and holding
    this process's pid and command.  A lock of a live process refuses at once, naming its pid
    and command; one whose process has ended (a kill -9) is stale and taken over; a file of
    that name that is not such a lock (a JSON record with exactly the keys ``pid`` and
    ``command``, an integer and a string) is left as it is, and refused."""
    path = Path(path)
    lock = _lock_path(path)
    if lock in _CLAIMED:
        return
    record = json.dumps({"pid": os.getpid(), "command": shlex.join(sys.orig_argv)})
    for _ in range(3):
        try:  # the lock is also the check that the output's folder can be written
            made = [p for p in (lock.parent, *lock.parent.parents) if not p.exists()]
            lock.parent.mkdir(parents=True, exist_ok=True)
            _MADE[lock] = made
            handle = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                if not _regular(lock):  # a pipe would hang the read
                    raise ValueError("not a regular file")
                holder = json.loads(lock.read_text())
                # exactly what the record above holds: any other JSON is someone else's file
                if not isinstance(holder, dict) or set(holder) != _LOCK_KEYS \
                        or not isinstance(holder["command"], str):
                    raise ValueError("not a lock of these commands")
                pid = holder["pid"]
                if isinstance(pid, bool) or not isinstance(pid, int) or not 0 < pid < 2**31:
                    raise ValueError("not a process id")
            except (OSError, ValueError, KeyError, TypeError, OverflowError):
                raise UsageError(f"{option} {path}: {lock} exists and is not a lock of these "
                                 "commands; it is left as it is: remove it or choose another "
                                 f"{option}") from None
            if pid != os.getpid() and _pid_running(pid):
                raise UsageError(f"{option} {path} is being written by another command (pid "
                                 f"{pid}: {holder.get('command', '?')}); wait for it to end or "
                                 f"choose another {option}") from None
            lock.unlink(missing_ok=True)  # stale: its process has ended
            continue
        except OSError as error:
            if error.errno == errno.ENAMETOOLONG:
                raise
            raise UsageError(f"{option} {path} cannot be written: {error.strerror} "
                             f"({error.filename})") from None
        with os.fdopen(handle, "w") as out:
            out.write(record + "\n")
        _CLAIMED.append(lock)
        return
    raise UsageError(f"{option} {path}: could not take {lock}; try again")


def _release_claims(keep: int) -> None:
    """Remove the locks claimed after the first ``keep``, and the folders made for them that
    are still empty (a run interrupted before it wrote leaves no empty folder behind)."""
    while len(_CLAIMED) > keep:
        lock = _CLAIMED.pop()
        lock.unlink(missing_ok=True)
        for folder in _MADE.pop(lock, []):  # the deepest first
            try:
                folder.rmdir()  # only an empty folder: anything written in it stays
            except OSError:
                break


class Terminated(BaseException):
    """SIGTERM during a command: raised in its main thread, so that every ``with`` block on the
    way out runs (a worker pool terminates its workers) before the command exits 143."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def run_main(prog: str, body: Callable[[], T],
             interrupted: str | Callable[[], str] = "nothing was written") -> T:
    """``body()``; a :class:`UsageError` exits 2 with ``PROG: error: ...``, Ctrl-C exits 130,
    SIGTERM 143 (each with ``interrupted``, what is kept: a callable says it as it is at that
    moment), after the workers it started are ended."""
    def kept() -> str:
        return interrupted() if callable(interrupted) else interrupted

    if isinstance(signal.getsignal(signal.SIGINT), _InterruptedWhileLoading):
        signal.signal(signal.SIGINT, signal.default_int_handler)
    hook, sys.unraisablehook = sys.unraisablehook, _interrupt_again
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    claimed = len(_CLAIMED)
    try:
        return body()
    except UsageError as error:
        print(f"{prog}: error: {one_line(str(error))}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as error:
        if error.errno != errno.ENAMETOOLONG:
            raise
        # a path argument longer than the system takes, met by whichever check reads it first
        print(f"{prog}: error: {one_line(f'a path is too long for this system: {error.filename}')}",
              file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {kept()}", file=sys.stderr)
        raise SystemExit(130) from None
    except Terminated:
        print(f"{prog}: terminated; {kept()}", file=sys.stderr)
        raise SystemExit(143) from None
    finally:
        _release_claims(claimed)
        sys.unraisablehook = hook
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


MESSAGE_LIMIT = 1000  # characters of a refusal; a 5,000-character value is cut in its middle


def one_line(message: str, limit: int = MESSAGE_LIMIT) -> str:
    """A refusal as one line of at most ``limit`` characters: an over-long one keeps its start
    (the field and the value's beginning) and its end (what is allowed)."""
    message = " ".join(message.split("\n"))
    if len(message) <= limit:
        return message
    head, tail = limit * 7 // 10, limit * 3 // 10 - 5
    return f"{message[:head]} ... {message[-tail:]}"


def description(doc: str | None) -> str:
    """A module docstring's first paragraph as one line of a parser's description (without
    the reST literal quotes), so ``--help`` never cuts its first sentence short."""
    first = (doc or "").strip().split("\n\n")[0]
    return " ".join(first.split()).replace("``", "")


def command_main(prog: str, parser: argparse.ArgumentParser, argv: list[str] | None,
                 validate: Callable[[argparse.Namespace], tuple], run: Callable[..., T],
                 interrupted: Callable[[argparse.Namespace], str | Callable[[], str]]) -> T:
    """The shape of every command's ``main(argv)``: parse ``argv`` (the process's arguments when
    None), check everything (``validate(args)``: what ``run`` needs), then ``run(*checked,
    args, command)`` with ``command`` the line that reproduces it, under :func:`run_main`."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    command = f"{prog} {shlex.join(argv)}"
    return run_main(prog, lambda: run(*validate(args), args, command), interrupted(args))


CLI_WORKER_NAMES = {"workers": "--workers", "backend": "--backend",
                    "ray_address": "--ray-address"}


def check_workers(workers: object, backend: str, ray_address: object = None,
                  workers_per_cpu: int = 4, names: dict[str, str] | None = None) -> None:
    """The one rule of where an evaluation runs, for the command lines (``--workers``,
    ``--backend``, ``--ray-address``: :func:`check_backend`) and ``eval.api.evaluate``
    (``workers``, ``backend``, ``ray_address``) alike: a whole number of workers >= 1, locally at
    most ``workers_per_cpu`` per CPU of this machine; an address (a string) only with Ray; Ray
    installed for Ray.  ``backend`` is one the caller has already checked.  ValueError naming the
    argument (as ``names`` calls it), its value and what is allowed."""
    names = names or {}
    name = names.get("workers", "workers")
    local = backend == "local"
    cap = workers_per_cpu * (os.cpu_count() or 1)
    allowed = f"in [1, {cap}] (local: at most {workers_per_cpu} per CPU)" if local else ">= 1"
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral):
        raise ValueError(f"{name} must be a whole number {allowed}, got {workers!r}"[:300])
    if not 1 <= int(workers) <= (cap if local else math.inf):
        raise ValueError(f"{name} must be {allowed}, got {workers!r}"[:300])
    address, backend_name = names.get("ray_address", "ray_address"), names.get("backend",
                                                                               "backend")
    if ray_address is not None:
        if not isinstance(ray_address, str):
            raise ValueError(f"{address} must be a Ray address (a string, host:port) or None, "
                             f"got {type(ray_address).__name__}")
        if backend != "ray":
            raise ValueError(f"{address} needs {backend_name} ray, got {backend_name} "
                             f"{backend!r}")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError(f"{backend_name} ray needs Ray: pip install 'chute-env[ray]'"
                             ) from None


def check_backend(args: argparse.Namespace, workers_per_cpu: int) -> None:
    """``--workers``, ``--backend`` and ``--ray-address`` (when the command has it) together, by
    :func:`check_workers` (the rule ``eval.api.evaluate`` applies too): :class:`UsageError`."""
    try:
        check_workers(args.workers, args.backend, getattr(args, "ray_address", None),
                      workers_per_cpu, CLI_WORKER_NAMES)
    except ValueError as error:
        raise UsageError(str(error)) from None


@dataclass(frozen=True)
class OutputKind:
    """What a command writes into its output folder."""

    command: str  # the marker's "command" starts with it, e.g. "python -m eval"
    marker: str  # a JSON file the command writes, e.g. "summary.json"
    owned: tuple[str, ...]  # every path it writes, as glob patterns relative to the folder


def _regular(path: Path) -> bool:
    """A regular file, not a link, a pipe or a device (never read anything else: a pipe hangs)."""
    return path.is_file() and not path.is_symlink()


def holds_marker(out: Path, kind: OutputKind) -> bool:
    """Whether ``out`` holds ``kind``'s marker, written by ``kind.command``."""
    if not _regular(out / kind.marker):
        return False
    try:
        record = parse_json((out / kind.marker).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and str(record.get("command", "")).startswith(kind.command)


def _digest(path: Path) -> str | None:
    """The sha256 of a regular file's bytes; None for anything else (a link, a pipe: the
    commands write neither) and for a file that cannot be read."""
    if not _regular(path):
        return None
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _recorded_files(folder: Path) -> dict[str, Path]:
    """Every entry under ``folder`` but its folders and its own :data:`CHECKSUMS`, by its POSIX
    relative path."""
    files = {p.relative_to(folder).as_posix(): p for p in folder.rglob("*")
             if p.is_symlink() or not p.is_dir()}
    files.pop(CHECKSUMS, None)
    return dict(sorted(files.items()))


def write_checksums(folder: Path) -> None:
    """Record the sha256 of every file under ``folder`` in its :data:`CHECKSUMS`."""
    write_atomic(folder / CHECKSUMS, "".join(f"{_digest(path)}  {name}\n"
                                             for name, path in _recorded_files(folder).items()))


def changed_files(folder: Path) -> list[str]:
    """The files under ``folder`` that differ from its :data:`CHECKSUMS` (added, edited,
    removed or unreadable); the record itself when it is missing (every output of these
    commands has one: without it no file can be told the command's own)."""
    record = folder / CHECKSUMS
    if not (record.exists() or record.is_symlink()):
        return [CHECKSUMS]
    try:
        lines = record.read_text().splitlines() if _regular(record) else None
    except (OSError, UnicodeDecodeError):
        lines = None
    recorded: dict[str, str] = {}
    for line in lines or []:
        written, _, name = line.partition("  ")
        if len(written) != 64 or not name or name in recorded:
            return [CHECKSUMS]  # not a line this module writes: the record itself was edited
        recorded[name] = written
    if lines is None:
        return [CHECKSUMS]
    present = _recorded_files(folder)
    changed = []
    for name in sorted(set(recorded) | set(present)):
        digest = _digest(present[name]) if name in present else None
        if digest is None or digest != recorded.get(name):
            changed.append(name)
    return changed


def _owned(relative: PurePath, patterns: tuple[str, ...]) -> bool:
    parts = relative.parts
    for pattern in patterns:
        pattern_parts = PurePath(pattern).parts
        if len(pattern_parts) == len(parts) and all(map(fnmatchcase, parts, pattern_parts)):
            return True
    return False


def check_not_project(out: Path, option: str = "--out") -> None:
    """Refuse the project's own folder and anything inside its source folders as an output."""
    resolved = Path(out).resolve()
    sources = [PROJECT_ROOT / name for name in SOURCE_FOLDERS]
    if resolved == PROJECT_ROOT or any(s == resolved or s in resolved.parents for s in sources):
        raise UsageError(f"{option} {out} is the project's own folder or inside its source "
                         "folders; write outputs elsewhere (e.g. reports/ or runs/)")


def check_output(out: Path, kind: OutputKind | None, option: str = "--out") -> None:
    """Refuse (:class:`UsageError`) an output folder the command may not write: see the module
    docstring.  ``kind`` None: the folder must be missing or empty (never replaced)."""
    out = Path(out)
    where = f"{option} {out}"
    walked = Path(out.anchor)
    for part in out.parts[len(out.anchor and [out.anchor]):]:
        if part == ".." and not walked.is_dir():  # "a/missing/../b": no folder to climb out of
            raise UsageError(f"{where}: {walked} does not exist, so '..' after it leads nowhere; "
                             "give the folder without it")
        walked = walked / part
    check_not_project(out, option)
    if out.is_symlink():
        raise UsageError(f"{where} is a symbolic link; give the folder itself")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{where} is a file, not a folder; it is left as it is")
    existing = out if out.exists() else next(p for p in out.absolute().parents if p.exists())
    if not existing.is_dir():
        raise UsageError(f"{where} cannot be created: {existing} is a file")
    if not os.access(existing, os.W_OK | os.X_OK) or (
            out.exists() and not os.access(out.absolute().parent, os.W_OK | os.X_OK)):
        raise UsageError(f"{where} is not writable")
    if not out.exists() or next(out.iterdir(), None) is None:
        return
    if kind is None or not holds_marker(out, kind):
        raise UsageError(f"{where} is not empty and is not an earlier output of this command; "
                         "it is left as it is: choose a new or empty folder")
    entries = sorted(p.relative_to(out) for p in out.rglob("*"))
    foreign = [str(p) for p in entries if not _owned(p, kind.owned + (CHECKSUMS,))]
    if foreign:
        raise UsageError(f"{where} holds files this command does not write "
                         f"({_first(foreign)}); it is left as it is: move them or choose another "
                         "folder")
    changed = changed_files(out)
    if changed:
        raise UsageError(f"{where}: files changed since this command wrote them "
                         f"({_first(changed)}, against its {CHECKSUMS}); it is left as it is: "
                         "keep them elsewhere or choose another folder")


def _first(names: list[str]) -> str:
    return ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")


@contextmanager
def staged_output(out: Path, kind: OutputKind) -> Iterator[Path]:
    """A temporary folder beside ``out`` to write into; on a clean exit it replaces ``out``
    (checked again: a folder that meanwhile took foreign files is kept and the new output stays
    in the temporary folder), on an error or Ctrl-C it is removed and ``out`` is untouched."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)  # a folder as mkdir makes it (mkdtemp's is private)
    try:
        yield staging
        write_checksums(staging)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    try:
        check_output(out, kind)
    except UsageError as error:
        raise UsageError(f"{error} (it changed during the run); the new output is in "
                         f"{staging}") from None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        out.rename(old / out.name)
        staging.rename(out)
        shutil.rmtree(old)  # only our own earlier output (checked above)
    else:
        staging.rename(out)


def results_folder(shipped: bool, out: Path | str | None, shipped_dir: Path,
                   default_out: Path) -> Path:
    """The folder a results command (``eval.oracle``, ``eval.causal``) writes: ``shipped_dir``
    with ``--shipped`` (the only way to write there), else ``--out`` (default
    ``default_out``) outside the sources; a folder, not a file or a link.  UsageError
    otherwise."""
    if shipped and out is not None:
        raise UsageError(f"--shipped writes {shipped_dir.relative_to(PROJECT_ROOT)}: give it or "
                         "--out, not both")
    folder = shipped_dir if shipped else Path(out or default_out)
    if not shipped:
        if folder.resolve() == shipped_dir.resolve():
            raise UsageError(f"--out {folder} is the shipped results' folder: write it with "
                             "--shipped")
        check_not_project(folder)  # the shipped results are the only output in the sources
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise UsageError(f"--out {folder} must be a folder (it is a file or a link)")
    return folder


def record_results_file(args: argparse.Namespace, path: Path) -> None:
    """A results command's ``validate``: the results file it will write and its state now, for
    :func:`results_kept` to compare with at an interruption."""
    args.results_file = (path, modified_time(path))


def results_kept(args: argparse.Namespace, written: str) -> Callable[[], str]:
    """What an interruption of a results command keeps, said as it is at that moment:
    ``written`` where the file recorded by :func:`record_results_file` changed, else that nothing
    was written (also when the interruption came before ``validate`` recorded it) or that the
    file is as it was."""
    def kept() -> str:
        path, before = getattr(args, "results_file", (None, None))
        now = None if path is None else modified_time(path)
        if now is None:
            return "nothing was written"
        return "the results file is as it was" if now == before else written
    return kept


def modified_time(path: Path) -> float | None:
    """A file's modification time; None where there is no file (or a name the system
    refuses: the command's checks say so)."""
    try:
        return path.stat().st_mtime if path.is_file() else None
    except (OSError, ValueError):
        return None


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling: never a half-written file."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.partial-{os.getpid()}")
    temporary.write_text(text)
    os.replace(temporary, path)


POWERED_DESCENT_HELP = ("the lander after the hand-over, as JSON overrides of "
                        "chute_env.mission.PoweredDescent (e.g. '{\"divert_acceleration_m_s2\": "
                        "2.0, \"max_tilt_deg\": 15}'). Default: its sourced defaults")


def powered_descent_option(text: str | None):
    """``--powered-descent``: a JSON object of PoweredDescent overrides, checked (a refusal
    names the field, its value and the allowed range)."""
    from chute_env.mission import PoweredDescent, powered_descent

    if text is None:
        return PoweredDescent()
    shown = repr(text if len(text) <= 80 else text[:77] + "...")
    try:
        value = parse_json(text)
    except ValueError as error:
        raise UsageError(f"--powered-descent must be a JSON object, got {shown} ({error})"
                         ) from None
    if not isinstance(value, dict):
        raise UsageError(f"--powered-descent must be a JSON object of PoweredDescent fields, "
                         f"got {shown}")
    try:
        return powered_descent(value)
    except (ValueError, TypeError) as error:
        raise UsageError(f"--powered-descent: {error}") from None


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        keys = [k for k, _ in pairs]
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"duplicate key(s) {repeated} in one JSON object (which is meant?)")
    return out


def parse_json(text: str, **kwargs):
    """``json.loads(text)`` for what users give the commands: an object with a key twice raises
    ValueError (JSON parsers keep one of them in silence), and so does a document nested too
    deeply for the parser (not RecursionError)."""
    try:
        return json.loads(text, object_pairs_hook=_unique_keys, **kwargs)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None
