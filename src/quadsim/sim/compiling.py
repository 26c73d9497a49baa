"""Telling a caller when Numba compiles ("compiling, once"), from Numba's own compile events.

The kernels are compiled on first use and cached on disk (``cache=True``), so only a first run on
an empty cache (or after an upgrade, or for a new combination of types) compiles, for seconds,
before the simulation starts. :func:`compile_notices` reports exactly those compilations: it listens
to the ``"numba:compile"`` event of :mod:`numba.core.event`, which a dispatcher broadcasts around a
real compilation and never for a signature loaded from the cache or already in memory. Nested
compilations (a kernel typing its callees) count as one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from numba.core.event import Event, Listener, install_listener

#: Event kind of a dispatcher's compilation (numba.core.event).
COMPILE_EVENT = "numba:compile"


class _CompileListener(Listener):
    """Calls ``notify(True)`` when an outermost compilation starts and ``notify(False)`` when it ends."""

    def __init__(self, notify: Callable[[bool], None]) -> None:
        self.report = notify  # not 'notify': Listener.notify is numba's entry
        self.depth = 0  # compilations are serialised by Numba's compiler lock

    def on_start(self, event: Event) -> None:
        self.depth += 1
        if self.depth == 1:
            self.report(True)

    def on_end(self, event: Event) -> None:
        self.depth -= 1
        if self.depth == 0:
            self.report(False)


@contextmanager
def compile_notices(notify: Callable[[bool], None] | None) -> Iterator[None]:
    """Within the block, call ``notify(True)`` when Numba starts compiling and ``notify(False)``
    when it is done (once per outermost compilation); ``None``: nothing is listened to."""
    if notify is None:
        yield
        return
    with install_listener(COMPILE_EVENT, _CompileListener(notify)):
        yield
