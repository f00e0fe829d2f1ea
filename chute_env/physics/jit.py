"""Compile options in one place.  ``NUMBA_DISABLE_JIT=1`` turns every kernel into plain Python."""

import numba

JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


def jit(function):
    return numba.njit(**JIT_OPTIONS)(function)
