"""Compile options in one place.  ``NUMBA_DISABLE_JIT=1`` turns every kernel into plain Python."""

import math
from fractions import Fraction

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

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
