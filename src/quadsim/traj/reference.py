"""The :class:`Reference` value object: a reference kind plus its packed parameters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba.extending import overload

from quadsim.traj.flat import NREF, REF_POS, REF_YAW, RefKind, kind_evaluator, kind_sampler, reference_eval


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
        kind_evaluator(self.kind)(self.params, float(t), out)  # compiles this kind only (the kernel's evaluator)
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Rows of :meth:`at` for the times ``t`` [s], shape (len(t), NREF)."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        out = np.empty((len(t), NREF))
        kind_sampler(self.kind)(self.params, np.ascontiguousarray(t), out)  # one compiled call
        return out

    def start(self) -> tuple[np.ndarray, float]:
        """Position [m] (NED) and yaw [rad] at t = 0: where a vehicle should start to fly it from rest."""
        r = self.at(0.0)
        return r[REF_POS].copy(), float(r[REF_YAW])


class ReferenceInputs(NamedTuple):
    """A reference as the compiled closed loop reads it (stacked over vehicles in a batch).

    The kind is in the type as well (:class:`StepsInputs`, :class:`PolyInputs`,
    :class:`HarmonicInputs`, made by :func:`reference_arrays`), so a compiled loop compiles only its
    evaluator (:func:`reference_at`); this generic form dispatches on ``kind`` at run time.
    """

    kind: int  # RefKind code
    params: np.ndarray  # packed parameters


class StepsInputs(NamedTuple):
    """:class:`ReferenceInputs` of a STEPS reference."""

    kind: int
    params: np.ndarray


class PolyInputs(NamedTuple):
    """:class:`ReferenceInputs` of a POLY reference."""

    kind: int
    params: np.ndarray


class HarmonicInputs(NamedTuple):
    """:class:`ReferenceInputs` of a HARMONIC reference."""

    kind: int
    params: np.ndarray


_INPUTS = {RefKind.STEPS: StepsInputs, RefKind.POLY: PolyInputs, RefKind.HARMONIC: HarmonicInputs}
_KIND = {cls: kind for kind, cls in _INPUTS.items()}


def reference_arrays(kind: int, params: np.ndarray):
    """The kind's :class:`ReferenceInputs` class holding ``params`` (one vehicle or stacked)."""
    return _INPUTS[RefKind(kind)](int(kind), params)


def reference_inputs(reference: Reference):
    """The kernel input of ``reference`` (:func:`reference_arrays`)."""
    return reference_arrays(int(reference.kind), reference.params)


def reference_at(ref, t: float, out: np.ndarray) -> None:
    """:func:`~quadsim.traj.flat.reference_eval` of ``ref`` at ``t`` into ``out``; compiled, the
    evaluator is chosen by the type of ``ref`` (no other kind is compiled)."""
    reference_eval(ref.kind, ref.params, t, out)


@overload(reference_at)
def _reference_at(ref, t, out):
    kind = _KIND.get(getattr(ref, "instance_class", None))
    if kind is None:
        def generic(ref, t, out):
            reference_eval(ref.kind, ref.params, t, out)
        return generic
    evaluate = kind_evaluator(kind)

    def impl(ref, t, out):
        evaluate(ref.params, t, out)
    return impl


def reference_row(refs, i: int):
    """Vehicle ``i`` of stacked reference inputs."""
    return type(refs)(refs.kind, refs.params[i])


@overload(reference_row)
def _reference_row(refs, i):
    cls = refs.instance_class

    def impl(refs, i):
        return cls(refs.kind, refs.params[i])
    return impl
