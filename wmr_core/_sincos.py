"""``sincos(x) -> (sin x, cos x)`` in one libm call inside numba-compiled code.

Why: the simulation step is bound by trigonometry (four angles per RK4 stage). C compilers fuse
``sin(x)`` and ``cos(x)`` into one ``sincos`` call; numba emits two separate calls, which costs
about twice as much. This module gives compiled code the fused call and plain Python (and
``NUMBA_DISABLE_JIT=1``) the obvious two-call version; both are libm's.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic, overload

from ._jit import JIT_OPTIONS

__all__ = ["sincos"]


def sincos(x: float) -> tuple[float, float]:
    """Return ``(sin(x), cos(x))``."""
    return math.sin(x), math.cos(x)


@intrinsic
def _libm_sincos(typingctx, x):
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        (value,) = args
        value = context.cast(builder, value, signature.args[0], types.float64)
        double = ir.DoubleType()
        fnty = ir.FunctionType(ir.VoidType(), [double, double.as_pointer(), double.as_pointer()])
        fn = builder.module.globals.get("sincos") or ir.Function(builder.module, fnty, name="sincos")
        # entry-block allocas, so that LLVM keeps the results in registers
        sin_ptr = cgutils.alloca_once(builder, double)
        cos_ptr = cgutils.alloca_once(builder, double)
        builder.call(fn, [value, sin_ptr, cos_ptr])
        return context.make_tuple(builder, signature.return_type, [builder.load(sin_ptr), builder.load(cos_ptr)])

    return types.UniTuple(types.float64, 2)(x), codegen


@overload(sincos, jit_options=JIT_OPTIONS)  # type: ignore[arg-type]  # numba's stub types the options narrowly
def _sincos_overload(x):
    if isinstance(x, types.Float):
        return lambda x: _libm_sincos(x)  # type: ignore[call-arg]  # an intrinsic: numba supplies the typing context
    return None
