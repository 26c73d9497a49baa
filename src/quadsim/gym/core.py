"""The learning tasks on N vehicles: targets, action scaling, observations, reward, termination.

One :class:`TaskCore` serves the single-vehicle env (N = 1, serial kernels) and the vector env
(N vehicles, parallel kernels); every quantity is computed row by row, so vehicle i of a vector
env gets the numbers a single env with the same seed gets (tested to the bit). Everything is
NED/FRD, SI; docs/gym.md has the tables.

**Tasks** (``task``):

* ``hover``: reach and hold the fixed target ``target`` [m, NED] from a start drawn around it;
* ``track``: follow a ``figure8`` (lemniscate of Gerono, :math:`x = A\\sin\\Omega t`,
  :math:`y = A\\sin\\Omega t\\cos\\Omega t`) or a ``circle`` (:math:`x = A\\sin\\Omega t`,
  :math:`y = A(1-\\cos\\Omega t)`) of amplitude ``radius`` and period ``period`` about ``target``;
* ``recover``: a thrown start (velocity, attitude and body rates drawn wide) to be caught and
  brought back to ``target``.

**Reward** per step: :math:`r = 1 - \\lVert\\mathbf e_p\\rVert - w_v\\lVert\\mathbf e_v\\rVert
- w_\\omega\\lVert\\boldsymbol\\omega_B\\rVert - w_a\\lVert\\mathbf a-\\mathbf a_{prev}\\rVert^2`,
and ``-crash_penalty`` on the step that terminates. **Termination**: below the ground
(:math:`z > z_{ground}`, NED), farther than ``max_distance`` from the target, tilted more than
``max_tilt_deg``, or a broken state (the kernel's DIVERGED). **Truncation**: ``max_steps`` steps.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from quadsim.gym.kernels import (START_DRAWS, START_DRAWS_THROWN, moving_targets, observe, scale_actions,
                                 start_states, step_outputs, step_outputs_parallel)
from quadsim.gym.randomize import Randomizer
from quadsim.gym.simulators import scenario_setup
from quadsim.model.state import AttitudeModel
from quadsim.sim.step_kernels import ActionMode
from quadsim.sim.stepper import BatchSimulator, action_mode

TASKS = ("hover", "track", "recover")
SHAPES = ("figure8", "circle")

#: Samples per sensor-noise block of the ``imu`` option (:class:`~quadsim.sim.step_sensors.SensorReadout`):
#: 6 KB per vehicle instead of the single run's whole table.
IMU_NOISE_BLOCK = 64

#: From this many vehicles the vector env computes its observations and rewards in parallel
#: (:func:`~quadsim.gym.kernels.step_outputs_parallel`; the same numbers): below it a second
#: parallel region per step costs more than it saves.
PARALLEL_OUTPUTS_MIN = 4096

#: The default base scenario: the Crazyflie 2 with a geometric controller (its gains and limits
#: serve the closed-loop action modes), 1 kHz physics.
DEFAULT_BASE: dict[str, Any] = {
    "name": "gym-crazyflie2",
    "vehicle": {"preset": "crazyflie2"},
    "controller": {"type": "geometric"},
    "reference": {"type": "setpoint", "position": [0.0, 0.0, -1.0]},
    "simulation": {"duration": 10.0, "dt": 0.001},
}


@dataclass(frozen=True, kw_only=True)
class TaskConfig:
    """The options of a task (module docstring); every environment argument but ``scenario``."""

    task: str = "hover"
    action: str = "rotor_speed"
    attitude: str = "rotation"  # observation attitude: "rotation" (R_WB rows, 9) or "quaternion" (4)
    agent_hz: float = 100.0
    max_steps: int = 500
    target: tuple[float, float, float] = (0.0, 0.0, -1.0)  # m, NED
    shape: str = "figure8"
    radius: float = 1.0  # m
    period: float = 8.0  # s
    start_position: float = 0.5  # m, half-width of the uniform start box about the target (hover, track)
    start_velocity: float = 0.2  # m/s, per axis
    start_tilt_deg: float = 10.0  # roll and pitch, per axis
    start_rate: float = 0.5  # rad/s, per axis
    max_distance: float = 3.0  # m
    max_tilt_deg: float = 90.0  # deg (recover: 180, i.e. off)
    crash_penalty: float = 10.0
    w_vel: float = 0.1
    w_rate: float = 0.05
    w_action: float = 0.01
    body_rate_max: float = 6.0  # rad/s at |a| = 1 (CTBR)
    tilt_max_deg: float = 35.0  # roll, pitch at |a| = 1 (CT_ATTITUDE)
    speed_max: float = 2.0  # m/s at |a| = 1 (VELOCITY)
    offset_max: float = 1.0  # m from the target at |a| = 1 (POSITION)
    randomize: tuple[dict[str, Any], ...] = field(default_factory=tuple)  # [[vary]] tables of sweep files
    imu: bool = False  # append the IMU's last reading (acc, gyro, 6) to the observation; needs [sensors.imu]
    precision: str | None = None  # physics float type, "float64" or "float32"; None: the scenario's simulation.precision

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task: unknown '{self.task}' (choose one of {', '.join(TASKS)})")
        if self.shape not in SHAPES:
            raise ValueError(f"shape: unknown '{self.shape}' (choose one of {', '.join(SHAPES)})")
        if self.attitude not in ("rotation", "quaternion"):
            raise ValueError(f"attitude: unknown '{self.attitude}' (choose rotation or quaternion)")
        action_mode(self.action)
        if self.max_steps < 1:
            raise ValueError(f"max_steps: must be >= 1, got {self.max_steps}")


def task_config(**kwargs: Any) -> TaskConfig:
    """A :class:`TaskConfig`; the recover task turns the tilt termination off unless given."""
    if kwargs.get("task") == "recover":
        kwargs.setdefault("max_tilt_deg", 180.0)
    if "target" in kwargs:
        kwargs["target"] = tuple(float(v) for v in kwargs["target"])
    if "randomize" in kwargs:
        kwargs["randomize"] = tuple(kwargs["randomize"])
    return TaskConfig(**kwargs)


class TaskCore:
    """N vehicles flying one task over a scenario (see the module docstring).

    Parameters
    ----------
    n : int
        Vehicles.
    scenario : str, Path or dict, optional
        The base scenario (vehicle, effects, wind, controller gains and limits); default :data:`DEFAULT_BASE`.
    parallel : bool
        Parallel kernels (vector env) or serial (single env).
    **options
        :class:`TaskConfig` fields.
    """

    def __init__(self, n: int, scenario: Any = None, parallel: bool = False, **options: Any) -> None:
        self.cfg = cfg = task_config(**options)
        self.base = DEFAULT_BASE if scenario is None else scenario
        setup = scenario_setup(self.base)
        if cfg.precision is not None:
            setup = dataclasses.replace(setup, precision=cfg.precision)
        if setup.model is not AttitudeModel.QUATERNION:
            raise ValueError("scenario: simulation.attitude_model must be 'quaternion' for the environments")
        if cfg.imu and (setup.sensors is None or setup.sensors.imu is None):
            raise ValueError("imu: the base scenario has no [sensors.imu] (add it to the scenario)")
        self.sim = BatchSimulator(setup, n, action=cfg.action, control_hz=cfg.agent_hz, parallel=parallel,
                                  sensors=cfg.imu, sensor_block=IMU_NOISE_BLOCK)
        self.n = n
        self._parallel_outputs = parallel and n >= PARALLEL_OUTPUTS_MIN
        self.mode = self.sim.mode
        self.randomizer = Randomizer(self.base, cfg.randomize) if cfg.randomize else None
        nominal = setup.control.nominal if setup.control is not None else setup.plant
        self.n_rot = self.sim.n_rotors
        k_F = nominal.rotors.k_F
        self.w_lo, self.w_hi = self.sim.omega_min, self.sim.omega_max
        self.w_hover = np.sqrt(nominal.hover_thrust / float(np.sum(k_F)))
        self.T_hover = float(nominal.hover_thrust)
        self.k_F = k_F
        self.T_max = float(np.sum(k_F * self.w_hi ** 2))
        self.ground_z = setup.events.ground_z if setup.events.ground_z is not None else 0.0
        self.target = np.array(cfg.target, dtype=float)
        self.obs_size = 3 + 3 + (4 if cfg.attitude == "quaternion" else 9) + 3 + self.sim.action_size + 6 * cfg.imu
        self.imu_last = np.zeros((n, 6))  # the IMU's last reading per vehicle (imu option), zero after a reset
        self.action_size = self.sim.action_size
        self.steps = np.zeros(n, dtype=np.int64)
        self.prev = np.zeros((n, self.action_size))
        self.obs = np.zeros((n, self.obs_size), dtype=np.float32)
        self.err = np.zeros((n, 4))
        cos_tilt_min = math.cos(math.radians(cfg.max_tilt_deg)) if cfg.max_tilt_deg < 180.0 else -2.0
        self._limits = np.array([self.ground_z, cfg.max_distance, cos_tilt_min])
        self._weights = np.array([cfg.w_vel, cfg.w_rate, cfg.w_action, cfg.crash_penalty])
        self._LO, self._MID, self._HI = self._scales()
        self._phys = self.sim.action_buffer  # scaled actions go straight into the simulator's held actions
        self._da2 = np.zeros(n)
        self._all = np.arange(n)
        self._X0 = np.repeat(self.sim.setup.x0[None, :], n, axis=0)  # reset states (rows of the vehicles reset)
        self._moving = cfg.task == "track"
        self._quaternion = cfg.attitude == "quaternion"
        self.P_T, self.V_T = self.targets(np.zeros(n))
        P_T0, V_T0 = self.targets(np.zeros(1))
        self._P_T0, self._V_T0 = P_T0[0], V_T0[0]
        thrown = cfg.task == "recover"
        self._n_draws = START_DRAWS_THROWN if thrown else START_DRAWS
        self._start_widths = np.array([cfg.start_position, 2.0 if thrown else cfg.start_velocity,
                                       math.radians(60.0 if thrown else cfg.start_tilt_deg), math.pi,
                                       8.0 if thrown else cfg.start_rate])
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.info = self._info_arrays()
        self.n_done = 0

    # -- targets ---------------------------------------------------------------------------------
    def targets(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target position [m] and velocity [m/s] (N, 3) at times ``t`` [s] (N,), NED."""
        cfg = self.cfg
        P = np.broadcast_to(self.target, (t.shape[0], 3)).copy()
        V = np.zeros((t.shape[0], 3))
        if cfg.task != "track":
            return P, V
        W = 2.0 * math.pi / cfg.period
        s, c = np.sin(W * t), np.cos(W * t)
        A = cfg.radius
        P[:, 0] += A * s
        V[:, 0] = A * W * c
        if cfg.shape == "figure8":
            P[:, 1] += A * s * c
            V[:, 1] = A * W * (c * c - s * s)
        else:
            P[:, 1] += A * (1.0 - c)
            V[:, 1] = A * W * s
        return P, V

    # -- actions ---------------------------------------------------------------------------------
    def _scales(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per action column the physical values at a = -1, 0, +1 (docs/gym.md, action table)."""
        m, cfg = self.mode, self.cfg
        if m is ActionMode.ROTOR_SPEED:
            return self.w_lo.copy(), np.full(self.n_rot, self.w_hover), self.w_hi.copy()
        if m is ActionMode.ROTOR_THRUST:
            return self.k_F * self.w_lo ** 2, np.full(self.n_rot, self.T_hover / self.n_rot), self.k_F * self.w_hi ** 2
        if m is ActionMode.CTBR:
            hi = np.array([self.T_max, cfg.body_rate_max, cfg.body_rate_max, cfg.body_rate_max])
            return np.array([0.0, *-hi[1:]]), np.array([self.T_hover, 0.0, 0.0, 0.0]), hi
        if m is ActionMode.CT_ATTITUDE:
            t = math.radians(cfg.tilt_max_deg)
            return (np.array([0.0, -t, -t, -math.pi]), np.array([self.T_hover, 0.0, 0.0, 0.0]),
                    np.array([self.T_max, t, t, math.pi]))
        s = cfg.speed_max if m is ActionMode.VELOCITY else cfg.offset_max
        hi = np.array([s, s, s, math.pi])
        return -hi, np.zeros(4), hi

    def physical(self, a: np.ndarray) -> np.ndarray:
        """Normalised actions (N, na) in [-1, 1] -> the simulator's physical actions (docs/gym.md);
        the previous action becomes ``a`` (clipped)."""
        scale_actions(np.asarray(a).reshape(self.n, self.action_size), self._LO, self._MID, self._HI, self.P_T,
                      self.mode is ActionMode.POSITION, self.prev, self._da2, self._phys)
        return self._phys

    # -- episodes --------------------------------------------------------------------------------
    def reset(self, rngs: list[np.random.Generator], mask: np.ndarray | None = None) -> None:
        """Start new episodes for the vehicles of ``mask`` (all if None), vehicle i drawing from ``rngs[i]``.

        A full reset starts a new :attr:`obs`; a masked one rewrites the rows of ``mask`` in place.
        """
        cfg = self.cfg
        idx = self._all if mask is None else np.flatnonzero(mask)
        U = np.empty((len(idx), self._n_draws))
        for j, i in enumerate(idx):
            rng = rngs[i]
            if self.randomizer is not None:
                self.sim.set_params(int(i), self.randomizer.draw(rng))
            U[j] = rng.random(self._n_draws)
        start_states(U, idx, cfg.task == "recover", self._start_widths, self._P_T0, self._V_T0, self._X0, self.steps,
                     self.prev)
        seeds = None
        if cfg.imu:  # the episode's sensor noise seed, drawn after the start (the start draws do not change)
            seeds = np.zeros(self.n, dtype=np.int64)
            seeds[idx] = [rngs[i].integers(2 ** 63) for i in idx]
            self.imu_last[idx] = 0.0
        self.sim.reset(self._X0, mask=mask, seed=seeds)
        if mask is None:
            self.obs = np.empty((self.n, self.obs_size), dtype=np.float32)
        if self._moving:
            moving_targets(cfg.shape == "figure8", self.target, cfg.radius, 2.0 * math.pi / cfg.period,
                           self.sim._st.STEP, self.sim.dt, idx, self.P_T, self.V_T)
        observe(self.sim.X, self.P_T, self.V_T, self.prev, self._quaternion, self.obs, self.err, idx)
        if cfg.imu:
            self.obs[idx, -6:] = 0.0
        if mask is None:
            self.info = self._info_arrays()

    def _info_arrays(self) -> dict[str, np.ndarray]:
        c = self.sim
        return {"position_error": self.err[:, 0].copy(), "time": c.time, "status": c.status.copy()}

    def step(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every vehicle one agent step; returns (reward, terminated, truncated) (N,).

        Every step makes new arrays: :attr:`obs`, the three returned, and :attr:`info`
        (``position_error`` [m], ``time`` [s], ``status``); :attr:`n_done` counts the episodes
        that ended. Two compiled calls besides the physics: action scaling into the
        simulator's held actions, and :func:`~quadsim.gym.kernels.step_outputs` (serial below
        :data:`PARALLEL_OUTPUTS_MIN` vehicles: a second parallel region per step costs more than
        it saves when other work shares the cores; in parallel from there).
        """
        n = self.n
        scale_actions(np.asarray(a).reshape(n, self.action_size), self._LO, self._MID, self._HI, self.P_T,
                      self.mode is ActionMode.POSITION, self.prev, self._da2, self._phys)
        sim = self.sim
        sim.advance()
        st = sim._st
        if self._moving:
            cfg = self.cfg
            moving_targets(cfg.shape == "figure8", self.target, cfg.radius, 2.0 * math.pi / cfg.period, st.STEP,
                           sim.dt, self._all, self.P_T, self.V_T)
        self.obs = obs = np.empty((n, self.obs_size), dtype=np.float32)
        self.reward = reward = np.empty(n)
        self.terminated = terminated = np.empty(n, dtype=bool)
        self.truncated = truncated = np.empty(n, dtype=bool)
        info_err, info_time, info_status = np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
        self.info = {"position_error": info_err, "time": info_time, "status": info_status}
        args = (st.X, self.P_T, self.V_T, self.prev, self._quaternion, self._all, st.STEP, sim.dt, st.STATUS, self._da2,
                self._limits, self._weights, self.steps, self.cfg.max_steps, obs, self.err, reward, terminated,
                truncated, info_err, info_time, info_status)
        if self._parallel_outputs:
            self.n_done = step_outputs_parallel(*args, numba.get_num_threads())
        else:
            self.n_done = step_outputs(*args)
        if self.cfg.imu:
            self._imu_columns(obs)
        return reward, terminated, truncated

    def _imu_columns(self, obs: np.ndarray) -> None:
        """The IMU's last reading of each vehicle (held when a step has no sample) into ``obs[:, -6:]``."""
        for i, rows in enumerate(self.sim.sensor_rows("imu")):
            if len(rows):
                self.imu_last[i] = rows[-1, 1:7]
        obs[:, -6:] = self.imu_last
