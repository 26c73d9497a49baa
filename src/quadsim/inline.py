"""Inlined twins of compiled functions, for the kernels' per-vehicle loops.

A call from one compiled function to another costs two atomic reference-count updates per array
argument (one at the call, one at the callee's entry, both undone on return). In a parallel kernel
the threads share those counters (the stacked inputs' buffers), so every such call also moves a
cache line between the cores. The vectorised closed-loop batch calls the controller and the
allocation once per vehicle and control update: there these updates were more than half of the
time (``perf``: 41-56 % in ``NRT_incref``/``NRT_decref``), and two threads ran at the speed of
1.2. Inlined into the kernel's IR, the calls and their updates go away.

Only the kernels that need it use a twin: inlining a large function costs compile time in every
caller, so the single-run kernels keep the compiled function.
"""

from __future__ import annotations

from numba import njit


def inlined(f):
    """A twin of the compiled function ``f`` (the same Python source, so the same arithmetic) that
    Numba inlines into the IR of the compiled functions calling it."""
    return njit(inline="always", error_model="numpy")(getattr(f, "py_func", f))
