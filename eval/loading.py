"""Ctrl-C while a command's modules load (seconds: torch, numba, scipy): one line and status 130,
never a traceback from whichever module was loading.  This module imports nothing of the
project, so that ``eval`` and ``train`` can install the handler before anything heavy loads."""

from __future__ import annotations

import _thread
import os
import signal
import sys


class _InterruptedWhileLoading:
    """The SIGINT handler of :func:`quiet_ctrl_c_while_loading`."""

    def __init__(self, package: str):
        self.package = package

    def __call__(self, signum, frame) -> None:
        print(f"python -m {_command(self.package)}: interrupted while loading; nothing was "
              "written", file=sys.stderr, flush=True)
        # exits here: a SystemExit raised into whatever was loading could be caught there (an
        # import's own handler, a weakref callback) and the command ran on; while loading
        # nothing is written yet and no worker runs, so there is nothing to clean up
        os._exit(130)


def _command(package: str) -> str:
    """The module ``python -m`` runs (``eval.oracle``, not only ``eval``), from the
    interpreter's own command line."""
    argv = getattr(sys, "orig_argv", [])
    if "-m" in argv[:-1]:
        module = argv[argv.index("-m") + 1]
        if module == package or module.startswith(package + "."):
            return module
    return package


def _interrupt_again(unraisable) -> None:
    """``sys.unraisablehook`` for our commands: a Ctrl-C whose exception Python had to drop (it
    was raised inside a weakref callback or a ``__del__``, where exceptions cannot propagate:
    the command would print "Exception ignored ... KeyboardInterrupt" and run on) is delivered
    again to the main thread, where it interrupts the command; anything else as Python's own."""
    ours = (KeyboardInterrupt, SystemExit) if isinstance(
        signal.getsignal(signal.SIGINT), _InterruptedWhileLoading) else KeyboardInterrupt
    if issubclass(unraisable.exc_type, ours):
        # from another thread: raised here, inside the hook, it would be dropped once more
        _thread.start_new_thread(_thread.interrupt_main, ())
        return
    sys.__unraisablehook__(unraisable)


def quiet_ctrl_c_while_loading(package: str) -> None:
    """Ctrl-C from now on exits 130 with one line, until :func:`run_main` takes over.  Only for
    a process that runs a command: a package calls it while ``python -m`` locates the module
    (``sys.argv[0] == "-m"`` then, as Python documents) and only where Ctrl-C is not ignored:
    never on a plain import, in a job started in the background, or in a spawned worker (those
    ignore SIGINT, :func:`eval.workers.spawn_pool`)."""
    signal.signal(signal.SIGINT, _InterruptedWhileLoading(package))
    sys.unraisablehook = _interrupt_again
