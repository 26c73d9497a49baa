"""A steppable simulator: reset, then advance one control period per ``step(action)``.

:class:`BatchSimulator` flies N vehicles of one :class:`~quadsim.sim.setup.Setup` (each its own
parameters, state and action) with one compiled call per step (:mod:`quadsim.sim.step_kernels`,
vehicles in parallel); :class:`Simulator` is one vehicle. The plant is the one the setup
enables: the papers' plant, or the plant with the optional effects (motor dynamics, drag, wind,
faults, payload drops, ground contact) when ``setup.effects.on``; the physics step is the closed
loop's own Runge-Kutta step under held rotor speeds. The setup's reference is not used: the
caller's loop decides where it flies.

**Sensors**: with ``[sensors]`` in the setup, :attr:`BatchSimulator.sensors` /
:attr:`Simulator.sensors` hold, after each step, the IMU and motion-capture samples that fell
within that control period (:mod:`quadsim.sim.step_sensors`: the single run's sensor models,
columns and units, NED/FRD, seeded per vehicle; ``reset(seed=...)``). The motion capture is read
back only: the closed-loop action modes see the true state.

**State** (:attr:`BatchSimulator.X`, columns :attr:`BatchSimulator.state_columns`), NED world,
FRD body, SI: ``x, y, z`` = :math:`\\mathbf p_W` [m]; ``u, v, w`` = :math:`\\mathbf v_B` [m/s];
``qw, qx, qy, qz`` = :math:`\\mathbf q_{WB}` (quaternion form) or ``phi, theta, psi`` [rad]
(Euler form); ``p, q, r`` = :math:`\\boldsymbol\\omega_B` [rad/s]; with motor dynamics
``omega_1 .. omega_N`` [rad/s] after them. :meth:`BatchSimulator.table` gives the result
table's columns (:func:`quadsim.sim.result.column_names`).

**Actions**: :class:`~quadsim.sim.step_kernels.ActionMode` (rotor speeds, rotor thrusts, CTBR,
collective thrust + attitude, velocity or position set point); the closed-loop modes use the
geometric controller's gains (the setup's own if its controller is geometric, else the default
pole-placement tuning of the nominal vehicle, :func:`quadsim.control.tuning.default_geometric`)
and the setup's allocation and rotor-speed limits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadsim.control.allocation import AllocScheme, allocation_inputs, allocation_matrices
from quadsim.control.layout import CS_SIZE, CtrlKind
from quadsim.control.tuning import authority, default_geometric, pack_geometric
from quadsim.integrate.batch import BLOCK
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.effects import EP_W_MAX, EP_W_MIN
from quadsim.model.frames import Frame
from quadsim.model.params import PV_SIZE, VehicleParams
from quadsim.model.plant import rotor_inputs
from quadsim.model.precision import DEFAULT_PRECISION, PRECISIONS
from quadsim.model.state import AttitudeModel, state_size
from quadsim.sim.columns import trajectory_table
from quadsim.sim.result import SensorTable, column_names
from quadsim.sim.setup import Setup
from quadsim.sim.step_kernels import (ActionMode, StepControl, StepPlants, StepState, block_parameters, reset_rows,
                                      scratch, step_effects, step_effects_batch, step_plain, step_plain_batch)
from quadsim.sim.step_sensors import SensorReadout

#: Rotor-speed ceiling of a setup that names none (open loop without motor limits): this multiple
#: of the hover speed (thrust-to-weight 4).
DEFAULT_SPEED_MAX_OVER_HOVER = 2.0

#: Fewer vehicles than this step one after the other even with ``parallel``: waking the thread
#: pool costs more than they do, and the papers' plant runs them as one block of
#: :data:`~quadsim.integrate.batch.BLOCK` anyway (the numbers are the same either way).
PARALLEL_MIN_VEHICLES = 2 * BLOCK

#: Action names accepted by the simulators (lower case of :class:`ActionMode`).
ACTION_NAMES = tuple(m.name.lower() for m in ActionMode)


def action_mode(action: str | ActionMode) -> ActionMode:
    """The :class:`ActionMode` of a name (``"rotor_speed"``, ``"ctbr"``, ...); ValueError naming the choices."""
    if isinstance(action, ActionMode):
        return action
    try:
        return ActionMode[str(action).upper()]
    except KeyError:
        raise ValueError(f"action: unknown '{action}' (choose one of {', '.join(ACTION_NAMES)})") from None


def state_columns(model: AttitudeModel, n_rotors: int, motor_states: bool) -> tuple[str, ...]:
    """Names of the plant-state columns (module docstring)."""
    att = ("qw", "qx", "qy", "qz") if model is AttitudeModel.QUATERNION else ("phi", "theta", "psi")
    motors = tuple(f"omega_{i + 1}" for i in range(n_rotors)) if motor_states else ()
    return ("x", "y", "z", "u", "v", "w", *att, "p", "q", "r", *motors)


def speed_limits(setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """Rotor-speed limits [rad/s] (N,): the closed loop's, else the motors', else 0 ..
    :data:`DEFAULT_SPEED_MAX_OVER_HOVER` x the hover speed."""
    n = setup.plant.rotors.n
    if setup.control is not None:
        return np.array(setup.control.omega_min, dtype=float), np.array(setup.control.omega_max, dtype=float)
    EP = setup.effects.EP
    lo = float(EP[EP_W_MIN]) if setup.effects.motor_states else 0.0
    hi = float(EP[EP_W_MAX]) if setup.effects.motor_states else np.inf
    if not np.isfinite(hi):
        w_h = np.sqrt(setup.plant.hover_thrust / float(np.sum(setup.plant.rotors.k_F)))
        hi = DEFAULT_SPEED_MAX_OVER_HOVER * w_h
    return np.full(n, lo), np.full(n, hi)


def _geometric_vector(setup: Setup, omega_min: np.ndarray, omega_max: np.ndarray, rate_hz: float) -> np.ndarray:
    c = setup.control
    nominal = c.nominal if c is not None else setup.plant
    auth = authority(nominal, omega_min, omega_max)
    if c is not None and c.controller.kind is CtrlKind.GEOMETRIC:
        gains = c.controller.gains
    else:
        gains = default_geometric(auth, nominal, rate_hz)
    return pack_geometric(gains, nominal, rate_hz, auth)


class BatchSimulator:
    """N vehicles of ``setup``, stepped together (module docstring).

    Parameters
    ----------
    setup : Setup
        From :func:`quadsim.assemble.assemble` (fixed-step integrator). Its ``precision``
        (``simulation.precision``) is the float type of the papers' plant's physics: ``"float32"``
        computes each step in float32 (:mod:`quadsim.sim.step_kernels`, "Precision"; the state
        :attr:`X` stays a float64 array holding float32 values); the plant with optional physics
        refuses it (ValueError).
    n : int
        Number of vehicles.
    action : str or ActionMode
        What an action row means (:data:`ACTION_NAMES`).
    control_hz : float, optional
        Rate of :meth:`step` [Hz]; a whole number of physics steps ``setup.dt``. Default: the
        setup's controller rate (closed loop), else one physics step per call.
    inner_every : int
        Physics steps per inner-loop update of the closed-loop modes (1: at the physics rate).
    params : sequence of VehicleParams, optional
        One simulated vehicle per row (default: the setup's plant for all); same rotor count.
    parallel : bool
        Run the vehicles in parallel (``numba.prange``; from :data:`PARALLEL_MIN_VEHICLES` vehicles);
        the numbers are the same either way.
    sensors : bool
        Read the setup's ``[sensors]`` back after each step (:attr:`sensors`); False skips them.
    sensor_block : int, optional
        Samples per noise block (:class:`~quadsim.sim.step_sensors.SensorReadout`; default the
        single run's count, which reproduces its noise; smaller: less memory, other noise).
    """

    def __init__(self, setup: Setup, n: int = 1, *, action: str | ActionMode = "rotor_speed",
                 control_hz: float | None = None, inner_every: int = 1,
                 params: Sequence[VehicleParams] | None = None, parallel: bool = True, sensors: bool = True,
                 sensor_block: int | None = None) -> None:
        if setup.integrator not in FIXED_STEP:
            raise ValueError(f"simulation.integrator: '{setup.integrator}' is adaptive; the stepper needs a fixed "
                             f"step ({', '.join(FIXED_STEP)})")
        if n < 1:
            raise ValueError(f"n: must be >= 1, got {n}")
        self.setup = setup
        self.n = int(n)
        self.mode = action_mode(action)
        self.dt = float(setup.dt)
        if control_hz is None:
            control_hz = setup.control.controller.rate_hz if setup.control is not None else 1.0 / self.dt
        ratio = 1.0 / (control_hz * self.dt)
        self.n_sub = int(round(ratio))
        if self.n_sub < 1 or abs(ratio - self.n_sub) > 1e-6:
            raise ValueError(f"control_hz: {control_hz:g} Hz is not a whole number of physics steps of {self.dt:g} s")
        if inner_every < 1:
            raise ValueError(f"inner_every: must be >= 1, got {inner_every}")
        self.inner_every = int(inner_every)
        self.stages = kernel_stages(FIXED_STEP[setup.integrator])
        self.model = setup.model
        self.n_rotors = setup.plant.rotors.n
        self.motor_states = setup.effects.motor_states
        self.effects_on = setup.effects.on
        if setup.precision not in PRECISIONS:
            raise ValueError(f"simulation.precision: unknown '{setup.precision}' (choose one of {', '.join(PRECISIONS)})")
        if setup.precision != DEFAULT_PRECISION and self.effects_on:
            raise ValueError(f"simulation.precision: \"{setup.precision}\" steps the papers' plant only; the plant with "
                             f"optional physics (motors, drag, wind, faults, ground) steps in float64")
        self.precision = setup.precision
        self._prec = np.empty(0, PRECISIONS[setup.precision])  # the physics' float type (step_kernels.plain_block)
        self.omega_min, self.omega_max = speed_limits(setup)
        c = setup.control
        nominal = c.nominal if c is not None else setup.plant
        scheme = c.alloc_scheme if c is not None else int(AllocScheme.PRIORITIZED)
        _, P = allocation_matrices(nominal.rotors)
        gains = _geometric_vector(setup, self.omega_min, self.omega_max, 1.0 / (self.inner_every * self.dt))
        self._ctl = StepControl(gains, allocation_inputs(scheme, P, self.omega_min, self.omega_max))
        self.action_size = self.n_rotors if self.mode <= ActionMode.ROTOR_THRUST else 4
        self.state_columns = state_columns(self.model, self.n_rotors, self.motor_states)
        nx = len(setup.x0)
        self._plants = self._stack(list(params) if params is not None else [setup.plant] * self.n)
        self._PB = block_parameters(self._plants.PV, self._prec)  # the papers' plant's parameters by block
        self._fx = setup.effects.arrays()
        self._st = StepState(np.empty((self.n, nx)), np.zeros(self.n, dtype=np.int64), np.zeros((self.n, CS_SIZE)),
                             np.zeros((self.n, self.n_rotors)), np.zeros(self.n, dtype=np.int64))
        if sensor_block is not None and sensor_block < 1:
            raise ValueError(f"sensor_block: must be >= 1, got {sensor_block}")
        self._readout = SensorReadout(setup, self.n, sensor_block) if sensors and setup.sensors is not None else None
        self._sc = scratch(self.n, nx, self.n_rotors, PV_SIZE, self.n_sub if self._readout is not None else 0)
        self._parallel = bool(parallel) and self.n >= PARALLEL_MIN_VEHICLES
        self._A = np.zeros((self.n, self.action_size))
        self._kernel, self._args = self._call()
        self.reset()

    def _call(self) -> tuple:
        """The compiled step of this plant and its argument tuple (the arrays are live: ``set_params``,
        ``reset`` and :attr:`action_buffer` write into them, so the tuple is built once)."""
        st, sc, ctl, pl = self._st, self._sc, self._ctl, self._plants
        common = (ctl.gains, ctl.alloc, int(self.mode), self.stages, self.dt, self.n_sub, self.inner_every, self._A, st, sc)
        if self.effects_on:
            return (step_effects_batch if self._parallel else step_effects), (pl, self._fx, *common)
        a = ctl.alloc
        return (step_plain_batch if self._parallel else step_plain), (
            self._prec, pl.model, self._PB, pl.MIX, pl.k_F, ctl.gains, a.scheme, a.P, a.w2_min, a.w2_max, int(self.mode), self.stages,
            self.dt, self.n_sub, self.inner_every, self._A, st.X, st.STEP, st.CS, st.W2, st.STATUS, sc.LX, sc.LW)

    def _stack(self, params: list[VehicleParams]) -> StepPlants:
        if len(params) != self.n:
            raise ValueError(f"params: {len(params)} vehicles given for n = {self.n}")
        for p in params:
            if p.rotors.n != self.n_rotors:
                raise ValueError(f"params: a vehicle has {p.rotors.n} rotors, the setup {self.n_rotors}")
        r = [p.rotors for p in params]
        return StepPlants(int(self.model), np.stack([p.pvec for p in params]),
                          np.stack([np.ascontiguousarray(x.mixer) for x in r]), np.stack([x.k_F for x in r]),
                          np.stack([np.asarray(x.spin, dtype=float) for x in r]),
                          np.stack([np.ascontiguousarray(x.effectiveness) for x in r]),
                          np.stack([np.ascontiguousarray(x.p_BRi_B) for x in r]),
                          np.stack([rotor_inputs(p).axis_B for p in params]))

    def set_params(self, i: int, params: VehicleParams) -> None:
        """Fly ``params`` as vehicle ``i`` from now on (domain randomisation between episodes)."""
        if params.rotors.n != self.n_rotors:
            raise ValueError(f"params: {params.rotors.n} rotors, the setup has {self.n_rotors}")
        pl, r = self._plants, params.rotors
        pl.PV[i] = params.pvec
        size = self._PB.shape[2]
        self._PB[i // size, :, i % size] = params.pvec
        pl.MIX[i] = r.mixer
        pl.k_F[i] = r.k_F
        pl.spin[i] = r.spin
        pl.E[i] = r.effectiveness
        pl.p_B[i] = r.p_BRi_B
        pl.axis_B[i] = rotor_inputs(params).axis_B

    def reset(self, state: np.ndarray | None = None, mask: np.ndarray | None = None,
              seed: int | Sequence[int] | None = None) -> None:
        """Put the vehicles (all, or those where ``mask`` is true) at ``state`` at time 0.

        ``state`` (nx,) or (N, nx) in the layout of :attr:`state_columns` (default: the setup's
        initial state); controller states are cleared, the held command set to zero. ``seed``
        (sensors only): an int ``s`` seeds vehicle i's noise streams with ``s + i`` (as Gymnasium
        seeds the sub-environments of a vector env), a sequence of N ints vehicle i with
        ``seed[i]``; None: the streams go on (at construction vehicle i has the scenario's seed + i).
        """
        st = self._st
        idx = np.arange(self.n) if mask is None else np.flatnonzero(mask)
        x = self.setup.x0 if state is None else np.asarray(state, dtype=float)
        if x.shape[-1] != st.X.shape[1]:
            raise ValueError(f"state: {x.shape[-1]} columns, the plant has {st.X.shape[1]} ({', '.join(self.state_columns)})")
        if x.ndim not in (1, 2) or (x.ndim == 2 and x.shape[0] != self.n):
            raise ValueError(f"state: shape {x.shape}; give (nx,) or ({self.n}, nx) for n = {self.n} vehicles")
        reset_rows(idx, np.ascontiguousarray(x.reshape(-1, x.shape[-1])), st.X, st.STEP, st.CS, st.W2, st.STATUS)
        ro = self._readout
        if ro is None:
            return
        if seed is not None:
            seeds = np.asarray(seed, dtype=np.int64)
            if seeds.ndim == 0:
                seeds = seeds + np.arange(self.n)
            if seeds.shape != (self.n,):
                raise ValueError(f"seed: give an int or {self.n} ints (one per vehicle), got shape {seeds.shape}")
            ro.seed(idx, seeds[idx])
        ro.restart(idx)
        ro.clear(idx)

    def step(self, action: np.ndarray) -> None:
        """Advance every running vehicle one control period under ``action`` (N, :attr:`action_size`)."""
        self._A[...] = action
        self.advance()

    @property
    def action_buffer(self) -> np.ndarray:
        """The held actions (N, :attr:`action_size`), live: write into it, then :meth:`advance`
        (what :meth:`step` does, without the copy)."""
        return self._A

    def advance(self) -> None:
        """Advance every running vehicle one control period under :attr:`action_buffer`."""
        ro = self._readout
        if ro is None:
            self._kernel(*self._args)
            return
        st = self._st
        k0, status0 = st.STEP.copy(), st.STATUS.copy()
        self._kernel(*self._args)
        ro.collect(k0, status0, st.STEP, st.STATUS, self._sc.LX, self._sc.LW, self._plants, self._fx)

    def sensor_rows(self, name: str) -> list[np.ndarray]:
        """Sensor ``name``'s samples of the last step per vehicle: (k_i, columns) arrays in the
        single run's columns (:attr:`sensors` without the ``vehicle`` column); KeyError if not read back."""
        if self._readout is None or name not in self._readout.names:
            raise KeyError(f"sensor {name!r} is not read back (the setup's [sensors] and sensors=True)")
        return self._readout.tables[name]

    @property
    def sensors(self) -> dict[str, SensorTable]:
        """The sensor samples of the last step, one table per sensor (``"imu"``, ``"mocap"``; empty
        without ``[sensors]`` or with ``sensors=False``): a ``vehicle`` column (index), then the
        single run's columns (:data:`~quadsim.sim.sensors.IMU_COLUMNS`,
        :data:`~quadsim.sim.sensors.MOCAP_COLUMNS`), NED/FRD; rows by vehicle, then time (module docstring)."""
        return {} if self._readout is None else self._readout.batch()

    @property
    def X(self) -> np.ndarray:
        """Plant states (N, nx), live (columns :attr:`state_columns`)."""
        return self._st.X

    @property
    def time(self) -> np.ndarray:
        """Time since each vehicle's reset [s] (N,)."""
        return self._st.STEP * self.dt

    @property
    def status(self) -> np.ndarray:
        """:class:`~quadsim.integrate.status.RunStatus` codes (N,); a vehicle that is not COMPLETED is frozen."""
        return self._st.STATUS

    @property
    def omega(self) -> np.ndarray:
        """Rotor speeds [rad/s] (N, n_rot): the motor states with motor dynamics, else the held command."""
        if self.motor_states:
            return self._st.X[:, state_size(self.model):].copy()
        return np.sqrt(self._st.W2)

    def table(self) -> np.ndarray:
        """The vehicles' rows in the result-table columns :attr:`table_columns` (NED)."""
        nb = state_size(self.model)
        return trajectory_table(self.time, np.ascontiguousarray(self._st.X[:, :nb]), self.model, self.omega, Frame.NED)

    @property
    def table_columns(self) -> tuple[str, ...]:
        """Columns of :meth:`table` (:func:`quadsim.sim.result.column_names`)."""
        return column_names(self.n_rotors)


class Simulator:
    """One vehicle of ``setup`` (arguments as :class:`BatchSimulator` without ``n``, ``parallel`` and ``sensors``).

    ``reset(seed=None, state=None)`` returns the state; ``step(action)`` advances one control
    period and returns the state (a copy, columns :attr:`state_columns`). ``rng`` is a
    ``numpy.random.Generator`` reseeded by ``reset(seed=...)`` for the caller's own draws.
    """

    def __init__(self, setup: Setup, *, action: str | ActionMode = "rotor_speed", control_hz: float | None = None,
                 inner_every: int = 1, params: VehicleParams | None = None, sensor_block: int | None = None) -> None:
        self.batch = BatchSimulator(setup, 1, action=action, control_hz=control_hz, inner_every=inner_every,
                                    params=None if params is None else [params], parallel=False,
                                    sensor_block=sensor_block)
        self.rng = np.random.default_rng()
        self.state_columns = self.batch.state_columns
        self.action_size = self.batch.action_size

    def reset(self, seed: int | None = None, state: np.ndarray | None = None) -> np.ndarray:
        """Back to time 0 at ``state`` (default: the setup's initial state); returns the state.

        ``seed`` also seeds the sensor noise (:mod:`quadsim.sim.step_sensors`): the scenario's seed
        gives the single run's noise; None goes on with the streams."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.batch.reset(state, seed=seed)
        return self.state

    @property
    def sensors(self) -> dict[str, SensorTable]:
        """The sensor samples of the last step (``"imu"``, ``"mocap"``; empty without ``[sensors]``),
        the single run's columns and units (:func:`quadsim.sim.sensors.sample_sensors`), NED/FRD."""
        ro = self.batch._readout
        return {} if ro is None else ro.vehicle(0)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Advance one control period under ``action`` (:attr:`action_size`,); returns the state."""
        self.batch.step(np.asarray(action, dtype=float).reshape(1, -1))
        return self.state

    @property
    def state(self) -> np.ndarray:
        """The plant state (nx,), a copy."""
        return self.batch.X[0].copy()

    @property
    def time(self) -> float:
        """Time since the reset [s]."""
        return float(self.batch.time[0])

    @property
    def status(self) -> RunStatus:
        """COMPLETED while flying; DIVERGED or SINGULAR once the state broke (then frozen)."""
        return RunStatus(int(self.batch.status[0]))

    @property
    def omega(self) -> np.ndarray:
        """Rotor speeds [rad/s] (N,)."""
        return self.batch.omega[0]

    def set_params(self, params: VehicleParams) -> None:
        """Fly ``params`` from now on."""
        self.batch.set_params(0, params)
