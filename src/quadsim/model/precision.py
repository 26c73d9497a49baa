"""Floating-point precision of the batch kernels: float64 (default) or float32.

The compiled model and step functions are generic over the float type of their inputs: they are
compiled once per type from the same source (the one implementation of the equations). What keeps
a float32 specialisation in float32 is :func:`cast_like`: Numba types a Python float literal as
float64, and float32 times float64 is float64, so ``0.5 * x`` with a float32 ``x`` would compute in
float64 and lose the doubled SIMD width (measured: float32 arrays through the float64-literal
kernels ran at 0.85x the float64 batch). Every literal and every float64 scalar (the step length)
that meets a state in these functions goes through :func:`cast_like`, which is the identity for
float64, so the float64 code, and its numbers, are those of the literal form to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

#: The precisions a batch accepts (``simulation.precision``) and their NumPy float types.
PRECISIONS = {"float64": np.float64, "float32": np.float32}
DEFAULT_PRECISION = "float64"


def cast_like(value, like):
    """``value`` (a float or an array of floats) as the float type of ``like`` (a float or an array of floats).

    Python form (NumPy scalars); the compiled form is the overload below, the identity when
    ``like`` is float64 and a conversion folded at compile time for a literal ``value``.
    """
    return np.asarray(like).dtype.type(value)


@overload(cast_like, inline="always")
def _cast_like(value, like):
    kind = like.dtype if isinstance(like, types.Array) else like
    if kind == types.float32:
        if isinstance(value, types.Array):  # one value per vehicle (the stepper's per-vehicle step lengths)
            return lambda value, like: value.astype(np.float32)
        return lambda value, like: np.float32(value)
    return lambda value, like: value  # float64 (and anything else): unchanged
