"""Batched open-loop simulation: N vehicles, each with its own parameters, initial state and input.

The batch kernel (:func:`quadsim.integrate.batch.integrate_batch`) integrates every vehicle with
the same fixed step and horizon; parameters, initial states and rotor commands differ per
vehicle. A batch of N gives the same numbers as N single runs (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from quadsim.integrate.batch import integrate_batch
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.dynamics import body_wrench
from quadsim.model.inputs import InputKind
from quadsim.model.params import PV_SIZE
from quadsim.model.state import AttitudeModel, state_size
from quadsim.sim.columns import trajectory_table
from quadsim.sim.result import column_names
from quadsim.sim.setup import Setup


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """Final states (and optionally decimated trajectories) of N vehicles.

    ``final`` has one row per vehicle with the trajectory columns of
    :func:`quadsim.sim.result.column_names` at the vehicle's last good time; ``status`` holds
    :class:`~quadsim.integrate.status.RunStatus` codes; ``log`` (n_log, N, ncols) is present when
    a log interval was requested.
    """

    columns: tuple[str, ...]
    final: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    stop_time: np.ndarray = field(repr=False)
    log_t: np.ndarray | None = field(default=None, repr=False)
    log: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.final.shape[0]

    def final_column(self, name: str) -> np.ndarray:
        """One final-state column over all vehicles, e.g. ``final_column("z")``."""
        return self.final[:, self.columns.index(name)]


def integrate_batch_arrays(model: AttitudeModel, integrator: str, X0: np.ndarray, W: np.ndarray,
                           P: np.ndarray, t_grid: np.ndarray, log_every: int = 0):
    """Array-level batch run (NED/FRD): the kernel call with its buffers.

    Parameters
    ----------
    X0 : ndarray, shape (nx, N)
        Initial states.
    W : ndarray, shape (4, N)
        Constant body wrench of each vehicle [N, N m].
    P : ndarray, shape (PV_SIZE, N)
        Packed parameters, one column per vehicle.
    t_grid : ndarray, shape (n_steps + 1,)
        Step times [s] (:func:`quadsim.assemble.plant.time_grid`).

    Returns
    -------
    (X, status, stop_step, LOG)
        Final states (nx, N), status codes, stop steps (N,), decimated log (n_log, nx, N) or None.
    """
    X = np.ascontiguousarray(X0, dtype=np.float64).copy()
    n = X.shape[1]
    n_steps = len(t_grid) - 1
    n_log = n_steps // log_every + 1 if log_every > 0 else 1
    LOG = np.empty((n_log, X.shape[0], n if log_every > 0 else 1))
    status = np.empty(n, dtype=np.int64)
    stop = np.empty(n, dtype=np.int64)
    integrate_batch(kernel_stages(FIXED_STEP[integrator]), int(model), X, np.ascontiguousarray(W, dtype=np.float64),
                    np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(t_grid, dtype=np.float64), int(log_every), LOG,
                    status, stop)
    return X, status, stop, (LOG if log_every > 0 else None)


def fly_batch(setups: Sequence[Setup], log_every: int = 0) -> BatchResult:
    """Fly N open-loop setups as one batch (the SoA kernel, the papers' plant).

    The setups must share the grid, the fixed-step integrator, the attitude form, the frame and
    the rotor count, and have a constant rotor command and no optional physics
    (:func:`quadsim.run.simulate_batch` checks this and names the offending scenario).

    Parameters
    ----------
    setups : sequence of Setup
        The runs.
    log_every : int
        Keep every ``log_every``-th state (0: final states only).
    """
    first = setups[0]
    model = first.model
    n = len(setups)
    nx = state_size(model)
    n_rot = first.plant.rotors.n
    X0 = np.empty((nx, n))
    P = np.empty((PV_SIZE, n))
    W = np.empty((4, n))
    omega = np.empty((n, n_rot))
    for j, s in enumerate(setups):
        params, cmd = s.plant, s.command
        with np.errstate(over="ignore", invalid="ignore"):  # an absurd command diverges in the kernel
            w_sq = cmd.values[0] ** 2 if cmd.kind == InputKind.ROTOR_SPEED else cmd.values[0] / params.rotors.k_F
            body_wrench(w_sq, params.rotors.mixer, W[:, j])  # the compiled mixer product, as a single run
        X0[:, j] = s.x0
        P[:, j] = params.pvec
        omega[j] = np.sqrt(w_sq)
    t = first.t_grid
    X, status, stop, LOG = integrate_batch_arrays(model, first.integrator, X0, W, P, t, log_every)
    frame = first.frame
    stop_time = t[stop]
    final = trajectory_table(stop_time, np.ascontiguousarray(X.T), model, omega, frame)
    log_t = log = None
    if LOG is not None:
        log_t = t[np.arange(LOG.shape[0]) * log_every]
        log = np.stack([trajectory_table(np.full(n, log_t[r]), np.ascontiguousarray(LOG[r].T), model, omega, frame)
                        for r in range(LOG.shape[0])])
    return BatchResult(columns=column_names(n_rot), final=final, status=status, stop_time=stop_time,
                       log_t=log_t, log=log)
