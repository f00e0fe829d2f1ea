"""Compile options in one place.  ``NUMBA_DISABLE_JIT=1`` turns every kernel into plain Python."""

import numba

JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


def jit(function):
    return numba.njit(**JIT_OPTIONS)(function)


def jit_inline(function):
    """For the right-hand sides: inlined at Numba IR level into the integrator, so that the
    model dispatch does not block LLVM's optimisation (measured: +50 % substeps/s)."""
    return numba.njit(inline="always", **JIT_OPTIONS)(function)


def jit_parallel(function):
    """Loops over vehicles with ``numba.prange`` run on all threads (numba.set_num_threads)."""
    return numba.njit(parallel=True, **JIT_OPTIONS)(function)
