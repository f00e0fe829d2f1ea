"""Training: ``python -m train`` (``train.cli``) and ``python -m train.seeds``."""

import sys

if sys.argv[:1] == ["-m"]:  # Python is locating one of our modules to run it as a command
    from eval.commandline import quiet_ctrl_c_while_loading

    quiet_ctrl_c_while_loading("train")
