"""Compile options in one place.  ``NUMBA_DISABLE_JIT=1`` turns every kernel into plain Python.

The compiled kernels are cached on disk in a folder named by a hash of every source file of
this package: numba's own cache checks only the file that defines a function, so a kernel that
inlines a function of another file (the episode step inlines the dynamics, the thrusters and the
navigation) would otherwise keep running the old code of that file after it changed.
"""

import hashlib
import math
import os
from fractions import Fraction
from pathlib import Path

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
_PACKAGE = Path(__file__).parent
SOURCE_HASH = hashlib.sha256(b"".join(
    path.name.encode() + path.read_bytes() for path in sorted(_PACKAGE.glob("*.py")))).hexdigest()
_CACHE_ROOT = (_PACKAGE / "__pycache__" if os.access(_PACKAGE, os.W_OK)
               else Path.home() / ".cache" / "chute_env")  # an installed, read-only package
CACHE_DIR = _CACHE_ROOT / f"numba-{SOURCE_HASH[:16]}"


def _njit(function, **options):
    """numba.njit with the cache in CACHE_DIR (numba reads its cache folder when a function is
    decorated; the setting is restored at once, so other numba code keeps its own)."""
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(CACHE_DIR)
    try:
        return numba.njit(**options, **JIT_OPTIONS)(function)
    finally:
        numba.config.CACHE_DIR = saved


def jit(function):
    return _njit(function)


def jit_inline(function):
    """For the right-hand sides: inlined at Numba IR level into the integrator, so that the
    model dispatch does not block LLVM's optimisation (measured: +50 % substeps/s)."""
    return _njit(function, inline="always")


def jit_parallel(function):
    """Loops over vehicles with ``numba.prange`` run on all threads (:func:`set_num_threads`)."""
    return _njit(function, parallel=True)


def set_num_threads(count: int) -> None:
    """numba.set_num_threads(count), the first call in a process starting numba's thread pool
    with OpenMP's passive wait policy (unless ``OMP_WAIT_POLICY`` is set): GNU OpenMP's threads
    otherwise spin for milliseconds after each parallel loop, and 64 envs on 2 threads beside
    two busy processes on 2 cores ran at 0.2 x one thread.  A pool started before (by other
    numba code) keeps its policy."""
    try:
        numba.threading_layer()
    except ValueError:  # no pool yet: OpenMP reads its policy once, as it loads
        policy = os.environ.get("OMP_WAIT_POLICY")
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE" if policy is None else policy
        try:
            numba.get_num_threads()  # starts the pool
        finally:
            if policy is None:  # nothing left in the environment of child processes
                del os.environ["OMP_WAIT_POLICY"]
    if numba.get_num_threads() != count:
        numba.set_num_threads(count)


def fma(a, b, c):
    """a * b + c rounded once (IEEE 754 fused multiply-add), in Python and compiled alike."""
    if not all(map(math.isfinite, (a, b, c))):
        return a * b + c
    return float(Fraction(a) * Fraction(b) + Fraction(c))


@intrinsic
def _llvm_fma(typingctx, a, b, c):
    """LLVM's fma intrinsic: correctly rounded on every target (in hardware where there is one)."""
    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        return builder.call(function, args)

    return types.float64(types.float64, types.float64, types.float64), codegen


@overload(fma)
def _fma_compiled(a, b, c):
    return lambda a, b, c: _llvm_fma(a, b, c)
