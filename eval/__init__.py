"""The evaluation: ``python -m eval`` and its sibling commands (``eval.cli`` and the rest)."""

import signal
import sys

# Python is locating one of our modules to run it as a command, and Ctrl-C is not ignored (as
# it is for a job a script starts in the background)
if sys.argv[:1] == ["-m"] and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    from eval.loading import quiet_ctrl_c_while_loading

    quiet_ctrl_c_while_loading("eval")
