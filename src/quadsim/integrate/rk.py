r"""The one explicit Runge-Kutta step of every fixed-step path (plain, effects, batch).

A step of a :class:`~quadsim.integrate.tableau.Tableau` with nodes :math:`c`, matrix :math:`a` and
weights :math:`b`:

.. math::
    \mathbf k_s = f\big(t + c_s h,\ \mathbf x + h\textstyle\sum_{j<s} a_{sj}\mathbf k_j\big),\qquad
    \mathbf x' = \mathbf x + h\textstyle\sum_s b_s\mathbf k_s .

The stage arithmetic of the two fixed-step tableaux (:data:`~quadsim.integrate.tableau.EULER` and
:data:`~quadsim.integrate.tableau.RK4`) is written here for them, selected by the tableau's stage
count (:func:`kernel_stages`): both have only a subdiagonal :math:`a_{s,s-1}` (equal to
:math:`c_s`), read from the tableau, so one loop over the stages with one call of the right-hand
side serves both (a generic loop over all tableau entries ran 3x slower; one call site keeps the
compiled code a quarter of four written-out stages). The weights stay written out, so every path
does the floating-point operations of the original kernels in the same order (RK4's enter as
``(h / 6) (k1 + 2 k2 + 2 k3 + k4)``, not as the rounded ``b_s``).

The right-hand side is a compiled function ``deriv(ctx, stage, t, x, out)`` chosen by the caller
(a plant: the papers' one with a held wrench, the one with the optional effects, a block of batch
vehicles) through :func:`rk_stepper`; ``stage`` is the stage index (0-based) and ``t`` the stage
time :math:`t + c_s h`.
States are 1-D (one vehicle) or 2-D (state component, vehicle) arrays; the stage sums run
elementwise over either, in the states' float type: the step length and the weights enter
through :func:`~quadsim.model.precision.cast_like` (the identity for float64), so a float32
batch stays in float32.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import overload

from quadsim.integrate.tableau import EULER, RK4, Tableau
from quadsim.model.precision import cast_like

#: Stage counts of the tableaux whose stage arithmetic :func:`rk_stepper` has written out.
EULER_STAGES = EULER.stages
RK4_STAGES = RK4.stages
#: RK4's subdiagonal a_{s,s-1} (s = 2..4), its only nonzero entries, equal to its nodes c_s:
#: (1/2, 1/2, 1), read from the tableau. Multiplied by h they round exactly as the literals did.
RK4_SUBDIAGONAL = tuple(float(RK4.a[s, s - 1]) for s in range(1, RK4_STAGES))
assert np.array_equal(np.diag(RK4.a, -1), RK4.c[1:]) and not np.any(np.tril(RK4.a, -2))


def kernel_stages(tableau: Tableau) -> int:
    """The stage count the compiled step reads for ``tableau`` (EULER 1, RK4 4).

    Raises ValueError for any other tableau: its arithmetic is not written out in :func:`rk_step`.
    """
    for known in (EULER, RK4):
        if (np.array_equal(tableau.a, known.a) and np.array_equal(tableau.b, known.b)
                and np.array_equal(tableau.c, known.c)):
            return known.stages
    raise ValueError(f"tableau {tableau.name!r}: the compiled step knows only euler and rk4")


def stage_state(out: np.ndarray, x: np.ndarray, a: float, k: np.ndarray) -> None:
    """``out = x + a k`` elementwise (``a`` = h a_sj); Python form, compiled by the overload below."""
    out[...] = x + a * k


def rk4_update(out: np.ndarray, x: np.ndarray, h6: float, K: np.ndarray) -> None:
    """``out = x + (h/6) (k1 + 2 k2 + 2 k3 + k4)`` elementwise, ``K`` the stage rows."""
    out[...] = x + h6 * (K[0] + 2.0 * K[1] + 2.0 * K[2] + K[3])


@overload(stage_state, inline="always")
def _stage_state(out, x, a, k):
    if out.ndim == 1:
        def impl1(out, x, a, k):
            for j in range(out.shape[0]):
                out[j] = x[j] + a * k[j]
        return impl1

    def impl2(out, x, a, k):  # (component, vehicle): unit stride over the vehicles
        for c in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[c, j] = x[c, j] + a * k[c, j]
    return impl2


@overload(rk4_update, inline="always")
def _rk4_update(out, x, h6, K):
    if out.ndim == 1:
        def impl1(out, x, h6, K):
            k1, k2, k3, k4 = K[0], K[1], K[2], K[3]
            two = cast_like(2.0, x)
            for j in range(out.shape[0]):
                out[j] = x[j] + h6 * (k1[j] + two * k2[j] + two * k3[j] + k4[j])
        return impl1

    def impl2(out, x, h6, K):
        two = cast_like(2.0, x)
        for c in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[c, j] = x[c, j] + h6 * (K[0, c, j] + two * K[1, c, j] + two * K[2, c, j] + K[3, c, j])
    return impl2


def rk_stepper(deriv):
    """The compiled explicit Runge-Kutta step for the right-hand side ``deriv``.

    ``deriv(ctx, stage, t, x, out)`` is a compiled function: the right-hand side at stage
    ``stage`` (0-based), stage time ``t``. The returned function is not cached on its own: each
    cached kernel that calls it compiles it in (a right-hand side passed as a run-time argument
    would be a dynamic global, which Numba cannot cache).
    """

    @njit(inline="always", error_model="numpy")  # x/0 -> inf -> DIVERGED, no raise
    def rk_step(stages: int, ctx, t: float, h: float, x: np.ndarray, K: np.ndarray, xs: np.ndarray,
                x_out: np.ndarray) -> None:
        """One explicit Euler (``stages`` 1) or classical RK4 (``stages`` 4) step of length ``h`` [s].

        ``stages`` is :func:`kernel_stages` of the tableau; ``ctx`` what the right-hand side reads
        (plant, inputs, scratch); ``x`` (nx,) or (nx, n) the state at ``t`` [s]; ``K`` (4,) + x.shape
        the stage derivatives (scratch; Euler uses the first row); ``xs`` like ``x``, scratch for the
        stage states; ``x_out`` like ``x`` (may be ``x``), the state at ``t + h`` before any
        renormalization (the caller's).
        """
        for s in range(stages):  # one call site: the right-hand side compiles (and inlines) once
            if s == 0:  # c_1 = 0: the state itself
                x_s, t_s = x, t
            else:  # RK4 stages 2-4: x + (a_{s,s-1} h) k_{s-1} at t + c_s h, c_s = a_{s,s-1}
                a = RK4_SUBDIAGONAL[s - 1]
                stage_state(xs, x, cast_like(a * h, x), K[s - 1])
                x_s, t_s = xs, t + a * h
            deriv(ctx, s, t_s, x_s, K[s])
        if stages == EULER_STAGES:  # b = (1,)
            stage_state(x_out, x, cast_like(h, x), K[0])
        else:  # RK4: b = (1, 2, 2, 1)/6, written out (h/6 exactly, not the rounded b_s)
            rk4_update(x_out, x, cast_like(h / 6.0, x), K)

    return rk_step
