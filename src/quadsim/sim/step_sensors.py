"""Sensor read-back of the steppable simulator: the single run's sensor models, sampled per control period.

When the setup has ``[sensors]``, the step kernels log every physics step of a call (state at its
start and the squared rotor speeds held over it, :class:`~quadsim.sim.step_kernels.Scratch`
``LX``/``LW``), and :class:`SensorReadout` turns the logged rows that fall on a sensor's sample
grid (rows 0, every, 2 every, ... since the vehicle's reset, every = :func:`~quadsim.sim.sensors.sample_every`)
into readings with the single run's functions (:mod:`quadsim.sim.sensors`:
:func:`~quadsim.sim.sensors.specific_force_rows`, :func:`~quadsim.sim.sensors.imu_readings`,
:func:`~quadsim.sim.sensors.mocap_readings`; docs/physics.md, "Sensors"). Readings are in the
NED/FRD conventions of the simulator's state (the IMU in its sensor axes, FRD convention), in
the single run's columns and units.

**Noise streams.** Vehicle i seeded with ``s`` draws its IMU noise from
``numpy.random.default_rng([s, 2])`` and its mocap noise from ``default_rng([s, 3])``, the
single run's streams (:data:`~quadsim.sim.setup.IMU_STREAM`, :data:`~quadsim.sim.setup.MOCAP_STREAM`),
in blocks of as many samples as the single run takes over the setup's grid, each block drawn as
the single run draws its whole table (:func:`~quadsim.sim.sensors.imu_noise`,
:func:`~quadsim.sim.sensors.mocap_noise`); a later block goes on with the bias walk. So a vehicle
seeded with the scenario's seed, flown as the single run, reads the single run's sensor rows.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadsim.integrate.status import RunStatus
from quadsim.model.frames import Frame
from quadsim.model.inputs import InputKind
from quadsim.model.params import PV_G
from quadsim.model.plant import EffectsPlant, Rotors, plant_arrays
from quadsim.sim.result import SensorTable
from quadsim.sim.sensors import (IMU_COLUMNS, IMU_UNITS, MOCAP_COLUMNS, MOCAP_UNITS, ImuNoise, RowCommands,
                                 imu_noise, imu_readings, mocap_noise, mocap_readings, sample_every,
                                 specific_force_rows)
from quadsim.sim.setup import IMU_STREAM, MOCAP_STREAM, ImuSetup, MocapSetup, Setup

_COMPLETED = int(RunStatus.COMPLETED)


class BlockStream:
    """The noise of one sensor of one vehicle: ``draw(rng, n, before)`` gives the next ``n``
    samples as a tuple of (n, 3) arrays (``before``: the previous block, None at a start)."""

    def __init__(self, rng: np.random.Generator, block: int, draw: Callable) -> None:
        self.rng, self.block, self.draw = rng, block, draw
        self.restart()

    def restart(self) -> None:
        """Begin a new episode: the next sample starts a fresh block (the bias walk starts again)."""
        self._cur: tuple | None = None
        self._next = 0

    def take(self, m: int) -> tuple[np.ndarray, ...]:
        """The noise of the next ``m`` samples."""
        parts = []
        while m > 0:
            if self._cur is None or self._next == self.block:
                self._cur = self.draw(self.rng, self.block, self._cur)
                self._next = 0
            j = min(m, self.block - self._next)
            parts.append(tuple(a[self._next:self._next + j] for a in self._cur))
            self._next += j
            m -= j
        if len(parts) == 1:
            return parts[0]
        return tuple(np.concatenate(c) for c in zip(*parts)) if parts else ()


def imu_draw(imu: ImuSetup) -> Callable:
    """The :class:`BlockStream` draw of an IMU: :func:`~quadsim.sim.sensors.imu_noise`, a later
    block's bias walk going on from the last biases of the block before."""
    def draw(rng: np.random.Generator, n: int, before: tuple | None) -> tuple[np.ndarray, ...]:
        return tuple(imu_noise(rng, imu, n, None if before is None else (before[0][-1], before[1][-1])))
    return draw


def mocap_draw(mocap: MocapSetup) -> Callable:
    """The :class:`BlockStream` draw of a motion capture: :func:`~quadsim.sim.sensors.mocap_noise`."""
    return lambda rng, n, before: mocap_noise(rng, mocap, n)


class SensorReadout:
    """The sensor tables of N stepped vehicles of ``setup`` (module docstring); ``seed`` per vehicle.

    ``block``: samples per noise block (default: the single run's count over the setup's grid,
    which gives the single run's noise); a smaller block bounds the memory (12 doubles per IMU
    sample, 6 per mocap sample, one block per vehicle and sensor) and gives other, equally
    distributed noise.
    """

    def __init__(self, setup: Setup, n: int, block: int | None = None) -> None:
        sn = setup.sensors
        self.setup, self.n, self.dt = setup, n, setup.dt
        self.imu, self.mocap = sn.imu, sn.mocap
        n_grid = len(setup.t_grid)
        self._every = {}
        self._block = {}
        for name, s in (("imu", self.imu), ("mocap", self.mocap)):
            if s is not None:
                self._every[name] = every = sample_every(s.rate_hz, self.dt)
                self._block[name] = -(-n_grid // every) if block is None else int(block)  # the single run's count
        self.streams: list[dict[str, BlockStream]] = [{} for _ in range(n)]
        self.seed(np.arange(n), sn.seed + np.arange(n))
        self.tables = self._empty()  # name -> one (k, columns) array per vehicle

    @property
    def names(self) -> tuple[str, ...]:
        """The sensors read back (``"imu"``, ``"mocap"``)."""
        return tuple(self._every)

    def seed(self, idx: np.ndarray, seeds: np.ndarray) -> None:
        """New noise streams for the vehicles ``idx``, vehicle ``idx[j]`` from seed ``seeds[j]``."""
        for i, s in zip(idx, seeds):
            st = {}
            if self.imu is not None:
                st["imu"] = BlockStream(np.random.default_rng([int(s), IMU_STREAM]), self._block["imu"],
                                        imu_draw(self.imu))
            if self.mocap is not None:
                st["mocap"] = BlockStream(np.random.default_rng([int(s), MOCAP_STREAM]), self._block["mocap"],
                                          mocap_draw(self.mocap))
            self.streams[i] = st

    def restart(self, idx: np.ndarray) -> None:
        """The vehicles ``idx`` start a new episode on their current streams."""
        for i in idx:
            for s in self.streams[i].values():
                s.restart()

    def _empty(self) -> dict[str, list[np.ndarray]]:
        return {name: [np.empty((0, len(_COLUMNS[name])))] * self.n for name in self.names}

    def clear(self, idx: np.ndarray) -> None:
        """No readings for the vehicles ``idx`` (just reset)."""
        for name in self.names:
            for i in idx:
                self.tables[name][i] = np.empty((0, len(_COLUMNS[name])))

    def collect(self, k0: np.ndarray, status0: np.ndarray, STEP: np.ndarray, STATUS: np.ndarray, LX: np.ndarray,
                LW: np.ndarray, plants, fx) -> None:
        """The readings of the call just made: vehicle i ran physics rows ``k0[i]`` .. ``STEP[i] - 1``
        (and row ``STEP[i]`` if it broke during the call: its last valid state), logged in ``LX``, ``LW``.

        ``plants`` (:class:`~quadsim.sim.step_kernels.StepPlants`) and ``fx`` (effects arrays) are
        the simulated vehicles, for the specific force.
        """
        out = {name: [] for name in self.names}
        for i in range(self.n):
            m = int(STEP[i] - k0[i]) + int(status0[i] == _COMPLETED and STATUS[i] != _COMPLETED)
            ks = k0[i] + np.arange(m)
            for name in self.names:
                s = np.flatnonzero(ks % self._every[name] == 0)
                if len(s) == 0:
                    out[name].append(np.empty((0, len(_COLUMNS[name]))))
                    continue
                t = ks[s] * self.dt
                noise = self.streams[i][name].take(len(s))
                if name == "imu":
                    out[name].append(self._imu(i, t, LX[i, s], LW[i, s], plants, fx, ImuNoise(*noise)))
                else:
                    out[name].append(mocap_readings(t, LX[i, s], self.setup.model, *noise, Frame.NED))
        self.tables = out

    def _imu(self, i: int, t: np.ndarray, X: np.ndarray, W2: np.ndarray, plants, fx, noise: ImuNoise) -> np.ndarray:
        model = self.setup.model
        plant = EffectsPlant(plant_arrays(model, plants.PV[i].reshape((plants.PV.shape[1], 1)), plants.MIX[i]),
                             Rotors(plants.k_F[i], plants.spin[i], plants.E[i], plants.p_B[i], plants.axis_B[i]), fx)
        # the held speeds, as the effects plant steps them (quadsim.sim.closedloop.effects_held_step)
        speeds = RowCommands(np.zeros(1), np.sqrt(W2)[:, None, :], int(InputKind.ROTOR_SPEED))
        F, W = specific_force_rows(model, t, X, speeds, plant, float(plants.PV[i, PV_G]), self.imu.r_B)
        return imu_readings(t, F, W, self.imu, noise, Frame.NED)

    def vehicle(self, i: int) -> dict[str, SensorTable]:
        """Vehicle ``i``'s readings of the last step, the single run's columns and units (NED/FRD)."""
        return {name: SensorTable(columns=_COLUMNS[name], units=dict(_UNITS[name]), data=self.tables[name][i])
                for name in self.names}

    def batch(self) -> dict[str, SensorTable]:
        """Every vehicle's readings of the last step, one table per sensor: a ``vehicle`` column
        (its index) before the single run's columns; rows by vehicle, then time."""
        out = {}
        for name in self.names:
            rows = self.tables[name]
            idx = np.concatenate([np.full(len(r), float(i)) for i, r in enumerate(rows)])
            out[name] = SensorTable(columns=("vehicle", *_COLUMNS[name]), units={"vehicle": "1", **_UNITS[name]},
                                    data=np.column_stack([idx, np.vstack(rows)]))
        return out


_COLUMNS = {"imu": IMU_COLUMNS, "mocap": MOCAP_COLUMNS}
_UNITS = {"imu": IMU_UNITS, "mocap": MOCAP_UNITS}
