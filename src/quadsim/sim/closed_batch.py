"""Batched closed-loop flight: N vehicles, each its own plant, controller gains, reference and
initial state, parallel over cores (``numba.prange``).

:func:`run_packed` (used by :func:`quadsim.run.simulate_closed_batch`) flies the papers' plant with the
vectorised kernel :func:`quadsim.sim.closed_soa.fly_closed_soa` (structure of arrays, figures on the
fly, nothing logged). :func:`fly_closed_batch` runs one vehicle per thread through the single-run
kernel :func:`quadsim.sim.closedloop.fly_closed_kernel` with a log that lives while that vehicle flies.
Both give each vehicle the numbers of its single run (tested to the bit), and the tracking figures
(RMS and max position error, max tilt) as time-ordered sums over its rows.

A vehicle that completes its run but leaves the envelope of a single run (:func:`quadsim.sim.fly.envelope_reason`:
position error above ``ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR`` x the reference's extent) ends
``DIVERGED`` here too, so a batch row has the status its single run has.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from quadsim.control.allocation import AllocationInputs
from quadsim.control.base import controller_arrays, controller_row
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.plant import plant_arrays, plant_row
from quadsim.model.state import I_EULER, I_P, I_PITCH, I_Q, QUAT_CODE
from quadsim.sim.closedloop import ClosedLoopLog, MocapFeed, Timing, fly_closed_kernel
from quadsim.sim.closed_soa import SOA_FIGURES, fly_closed_soa
from quadsim.sim.columns import trajectory_table
from quadsim.sim.fly import ENVELOPE_ERROR_MIN, ENVELOPE_EXTENT_FACTOR
from quadsim.sim.result import column_names
from quadsim.sim.setup import Setup
from quadsim.traj.reference import reference_arrays, reference_row

_COMPLETED, _DIVERGED = int(RunStatus.COMPLETED), int(RunStatus.DIVERGED)

#: Per-vehicle figures of :func:`fly_closed_batch`, in column order of ``FIG``.
BATCH_METRICS = ("rms_position_error", "max_position_error", "max_tilt_deg")


class BatchOutputs(NamedTuple):
    """What :func:`fly_closed_batch` keeps per vehicle (row i: vehicle i)."""

    XF: np.ndarray  # (N, nx) final states
    OMF: np.ndarray  # (N, n_rot) last rotor speeds [rad/s]
    status: np.ndarray  # (N,) RunStatus codes
    last: np.ndarray  # (N,) last valid rows
    FIG: np.ndarray  # (N, 4) BATCH_METRICS (RMS and max position error [m], max tilt [deg]), then the
    #                  single run's envelope bound on the position error [m]


@njit(cache=True, parallel=True)
def fly_closed_batch(plants, X0, timing, ctrls, refs, allocs, out) -> None:
    """Fly N vehicles closed loop with :func:`~quadsim.sim.closedloop.fly_closed_kernel`.

    ``plants`` (:class:`~quadsim.model.plant.Plant` with ``P`` (N, PV_SIZE) and ``mixer``
    (N, 4, n_rot)), ``ctrls``, ``refs``, ``allocs`` are the single-vehicle inputs with every array
    stacked over the vehicles (row i: vehicle i); ``X0`` (N, nx) initial states; ``timing`` shared.
    Fills ``out`` (:class:`BatchOutputs`) over each vehicle's valid rows.
    """
    XF, OMF, status, last, FIG = out
    n_veh = X0.shape[0]
    nx = X0.shape[1]
    n = timing.t_grid.shape[0] - 1
    n_rot = allocs.P.shape[1]
    for i in prange(n_veh):
        log = ClosedLoopLog(np.empty((n + 1, nx)), np.empty((n + 1, 4)), np.empty((n + 1, n_rot)), np.empty(n + 1),
                            np.empty((0, n_rot)))
        X, REF, OMEGA = log.X, log.REF, log.OMEGA
        for k in range(nx):
            X[0, k] = X0[i, k]
        plant = plant_row(plants, i)
        code, l = fly_closed_kernel(plant, timing, controller_row(ctrls, i), reference_row(refs, i),
                                    AllocationInputs(allocs.scheme, allocs.P[i], allocs.w2_min[i], allocs.w2_max[i]),
                                    MocapFeed(np.zeros((0, 6)), 1), log)
        status[i] = code
        last[i] = l
        for k in range(nx):
            XF[i, k] = X[l, k]
        for k in range(n_rot):
            OMF[i, k] = OMEGA[l, k]
        sq = 0.0
        emax = 0.0
        tilt = 0.0
        extent = 0.0  # max_t |p_ref(t) - p(0)| [m], for the envelope bound
        for r in range(l + 1):
            e2 = 0.0
            x2 = 0.0
            for k in range(3):
                d = X[r, I_P + k] - REF[r, k]
                e2 += d * d
                d = REF[r, k] - X[0, I_P + k]
                x2 += d * d
            extent = max(extent, math.sqrt(x2))
            sq += e2
            emax = max(emax, math.sqrt(e2))
            if plants.model == QUAT_CODE:  # tilt from the quaternion: R33 = q0^2 - q1^2 - q2^2 + q3^2
                r33 = X[r, I_Q] ** 2 - X[r, I_Q + 1] ** 2 - X[r, I_Q + 2] ** 2 + X[r, I_Q + 3] ** 2
            else:
                r33 = math.cos(X[r, I_EULER]) * math.cos(X[r, I_PITCH])
            tilt = max(tilt, math.degrees(math.acos(min(1.0, max(-1.0, r33)))))
        FIG[i, 0] = math.sqrt(sq / (l + 1))
        FIG[i, 1] = emax
        FIG[i, 2] = tilt
        FIG[i, 3] = ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR * extent  # quadsim.sim.fly.envelope_reason


@dataclass(frozen=True, kw_only=True)
class ClosedBatchResult:
    """Final states and tracking figures of N closed-loop vehicles (columns as a trajectory)."""

    columns: tuple[str, ...]
    final: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    stop_time: np.ndarray = field(repr=False)
    metrics: dict[str, np.ndarray] = field(repr=False)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.final.shape[0]


def pack_setups(setups: Sequence[Setup]) -> dict[str, np.ndarray]:
    """Stack N closed-loop :class:`~quadsim.sim.setup.Setup` (same kinds and grid) into batch arrays."""
    s0, c0 = setups[0], setups[0].control
    cs = [s.control for s in setups]
    return {
        "X0": np.stack([s.x0 for s in setups]),
        "PV": np.stack([s.plant.pvec for s in setups]),
        "MIX": np.stack([np.ascontiguousarray(s.plant.rotors.mixer) for s in setups]),
        "GAINS": np.stack([c.controller.vector for c in cs]),
        "REFP": np.stack([c.reference.params for c in cs]),
        "PALLOC": np.stack([np.ascontiguousarray(c.P_alloc) for c in cs]),
        "W2MIN": np.stack([c.omega_min ** 2 for c in cs]),
        "W2MAX": np.stack([c.omega_max ** 2 for c in cs]),
        "CS0": np.stack([c.controller.init() for c in cs]),
        "kinds": (int(s0.model), int(c0.controller.kind), int(c0.reference.kind), c0.alloc_scheme, c0.n_sub),
    }


def run_packed(arrays: dict[str, np.ndarray], t_grid: np.ndarray, integrator: str = "rk4") -> BatchOutputs:
    """Fly packed arrays with the vectorised kernel :func:`quadsim.sim.closed_soa.fly_closed_soa`; returns
    :class:`BatchOutputs`, with the status of a completed vehicle whose largest position error is beyond
    its envelope bound set to DIVERGED (as :func:`quadsim.sim.fly.fly` does for a single run)."""
    model, ctrl_kind, ref_kind, alloc, n_sub = arrays["kinds"]
    n, nx = arrays["X0"].shape
    n_rot = arrays["PALLOC"].shape[1]
    X = np.ascontiguousarray(arrays["X0"].T)
    FIG = np.empty((n, len(SOA_FIGURES)))
    status, last, OMF = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty((n, n_rot))
    fly_closed_soa(kernel_stages(FIXED_STEP[integrator]), model, np.ascontiguousarray(arrays["PV"].T),
                   np.ascontiguousarray(arrays["MIX"]), X, t_grid, n_sub,
                   controller_arrays(ctrl_kind, arrays["GAINS"], arrays["CS0"].copy()),
                   reference_arrays(ref_kind, arrays["REFP"]), bool(np.all(arrays["REFP"] == arrays["REFP"][0])),
                   AllocationInputs(alloc, arrays["PALLOC"], arrays["W2MIN"], arrays["W2MAX"]),
                   (np.empty((4, n)), OMF, status, last, FIG))
    status[(status == _COMPLETED) & (FIG[:, 1] > FIG[:, 3])] = _DIVERGED
    return BatchOutputs(np.ascontiguousarray(X.T), OMF, status, last, FIG)


def run_packed_per_vehicle(arrays: dict[str, np.ndarray], t_grid: np.ndarray, integrator: str = "rk4") -> BatchOutputs:
    """:func:`run_packed` with one vehicle per thread (:func:`fly_closed_batch`): the same numbers;
    the baseline of the vectorised kernel in ``quadsim bench``."""
    model, ctrl_kind, ref_kind, alloc, n_sub = arrays["kinds"]
    n, nx = arrays["X0"].shape
    n_rot = arrays["PALLOC"].shape[1]
    out = BatchOutputs(np.empty((n, nx)), np.empty((n, n_rot)), np.empty(n, dtype=np.int64),
                       np.empty(n, dtype=np.int64), np.empty((n, len(BATCH_METRICS) + 1)))
    fly_closed_batch(plant_arrays(model, arrays["PV"], arrays["MIX"]), arrays["X0"],
                     Timing(kernel_stages(FIXED_STEP[integrator]), t_grid, n_sub),
                     controller_arrays(ctrl_kind, arrays["GAINS"], arrays["CS0"]),
                     reference_arrays(ref_kind, arrays["REFP"]),
                     AllocationInputs(alloc, arrays["PALLOC"], arrays["W2MIN"], arrays["W2MAX"]), out)
    out.status[(out.status == _COMPLETED) & (out.FIG[:, 1] > out.FIG[:, 3])] = _DIVERGED
    return out


def fly_closed_setups(setups: Sequence[Setup]) -> ClosedBatchResult:
    """Fly N closed-loop setups as one batch (same grid, kinds and rotor count; the papers' plant:
    :func:`quadsim.run.simulate_closed_batch` checks this and names the offending scenario)."""
    s0 = setups[0]
    XF, OMF, status, last, FIG = run_packed(pack_setups(setups), s0.t_grid, s0.integrator)
    stop_time = s0.t_grid[last]
    final = trajectory_table(stop_time, XF, s0.model, OMF, s0.frame)
    return ClosedBatchResult(columns=column_names(OMF.shape[1]), final=final, status=status, stop_time=stop_time,
                             metrics={k: FIG[:, j] for j, k in enumerate(BATCH_METRICS)})
