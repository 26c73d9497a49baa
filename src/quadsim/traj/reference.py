"""The :class:`Reference` value object: a reference kind plus its packed parameters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from quadsim.traj.flat import NREF, REF_POS, REF_YAW, RefKind, reference_eval


@dataclass(frozen=True, kw_only=True)
class Reference:
    """A flat-output reference, evaluable in compiled code (``reference_eval(kind, params, t, out)``).

    Attributes
    ----------
    kind : RefKind
        Which evaluator reads ``params``.
    params : ndarray
        Packed parameter vector (float64, read-only).
    duration : float
        Time [s] after which the reference is at rest (inf for periodic references).
    label : str
        Short description for tables and figures.
    """

    kind: RefKind
    params: np.ndarray = field(repr=False)
    duration: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        p = np.array(self.params, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(p)):
            raise ValueError("reference parameters must be finite")
        p.setflags(write=False)
        object.__setattr__(self, "params", p)

    def at(self, t: float) -> np.ndarray:
        """The :data:`~quadsim.traj.flat.NREF`-vector at time ``t`` [s] (layout ``REF_*``)."""
        out = np.empty(NREF)
        reference_eval(int(self.kind), self.params, float(t), out)
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Rows of :meth:`at` for the times ``t`` [s], shape (len(t), NREF)."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        out = np.empty((len(t), NREF))
        for i, ti in enumerate(t):
            reference_eval(int(self.kind), self.params, float(ti), out[i])
        return out

    def start(self) -> tuple[np.ndarray, float]:
        """Position [m] (NED) and yaw [rad] at t = 0: where a vehicle should start to fly it from rest."""
        r = self.at(0.0)
        return r[REF_POS].copy(), float(r[REF_YAW])


class ReferenceInputs(NamedTuple):
    """A reference as the compiled closed loop reads it (``reference_eval(kind, params, t, out)``)."""

    kind: int  # RefKind code
    params: np.ndarray  # packed parameters (stacked over vehicles in a batch)


def reference_inputs(reference: Reference) -> ReferenceInputs:
    """The :class:`ReferenceInputs` of ``reference``."""
    return ReferenceInputs(int(reference.kind), reference.params)
