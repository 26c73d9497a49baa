"""Outcome codes shared by the compiled loops and the simulation results."""

from __future__ import annotations

from enum import IntEnum


class RunStatus(IntEnum):
    """How a run ended (``summary.json`` ``status`` is the lower-case name)."""

    COMPLETED = 0  # reached the requested duration
    DIVERGED = 1  # the state became non-finite
    SINGULAR = 2  # Euler form: |cos(pitch)| fell below the limit (spec section 2)

    @property
    def label(self) -> str:
        """The name written to results files."""
        return self.name.lower()


def singular_reason(t: float, cos_min: float) -> str:
    """Reason text of a SINGULAR run (Euler form) at time ``t`` [s]."""
    return (f"Euler-angle singularity at t = {t:.6g} s: |cos(pitch)| < {cos_min:g}; "
            'use simulation.attitude_model = "quaternion"')


def diverged_reason(t: float) -> str:
    """Reason text of a DIVERGED run at time ``t`` [s]."""
    return f"state became non-finite at t = {t:.6g} s"


def stop_reason(status: RunStatus, t: float, cos_min: float) -> str:
    """Reason text of a run that ended with ``status`` at time ``t`` [s] (empty when completed);
    ``cos_min`` is the Euler form's singularity bound."""
    if status is RunStatus.COMPLETED:
        return ""
    return diverged_reason(t) if status is RunStatus.DIVERGED else singular_reason(t, cos_min)
