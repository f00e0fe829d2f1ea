"""What the tests share: the one-line refusal of a command, and its processes (``processes``)."""

from __future__ import annotations

from collections.abc import Callable

import pytest


@pytest.fixture
def refused(capsys) -> Callable[..., str]:
    """``refused(main, argv)``: ``main(argv)`` exits with status 2 and one line on stderr,
    ``PROG: error: ...`` with no traceback; returns that stderr."""

    def run(main: Callable, argv: list[str]) -> str:
        capsys.readouterr()
        with pytest.raises(SystemExit) as stop:
            main(argv)
        err = capsys.readouterr().err
        assert stop.value.code == 2, err
        assert ": error: " in err and "Traceback" not in err, err
        return err

    return run
