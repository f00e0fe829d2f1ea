"""Training: ``python -m train`` (``train.cli``) and ``python -m train.seeds``."""

import signal
import sys

# Python is locating one of our modules to run it as a command, Ctrl-C not ignored (eval's)
if sys.argv[:1] == ["-m"] and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    from eval.loading import quiet_ctrl_c_while_loading

    quiet_ctrl_c_while_loading("train")
