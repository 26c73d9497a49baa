r"""Sensor models sampled from a simulated trajectory: IMU (accelerometer, gyro) and motion capture.

Randomness comes from the run's seeded streams (:class:`~quadsim.sim.setup.SensorSetup`), drawn here,
outside the compiled loop, so a run is reproducible from its ``seed``.

IMU (docs/physics.md, "Sensors"): at the mounting point :math:`\mathbf r` (body axes) the
accelerometer measures the specific force
:math:`\mathbf f=\mathbf a_B-g R^T\mathbf e_3+\dot{\boldsymbol\omega}\times\mathbf r+\boldsymbol\omega\times(\boldsymbol\omega\times\mathbf r)`
with :math:`\mathbf a_B=\dot{\mathbf v}_B+\boldsymbol\omega\times\mathbf v_B` (:math:`\dot{\mathbf v}_B`, :math:`\dot{\boldsymbol\omega}`
from the plant's right-hand side, :func:`quadsim.model.dynamics.effects_rhs`); a vehicle at rest
reads :math:`-g` along body z (FRD). The gyro measures :math:`\boldsymbol\omega`. Both are
rotated into the sensor axes, and get a bias (initial value plus a random walk,
:math:`b_{k+1}=b_k+\sigma_b\sqrt{\Delta t}\,\xi_k`) and white noise of density :math:`N`
(:math:`\sigma=N/\sqrt{\Delta t}` per sample), as in the Kalibr / PX4 IMU noise model.

Motion capture: position plus Gaussian noise (per axis), attitude rotated by a small random
rotation vector (per-axis standard deviation), at its own rate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from quadsim.model.dynamics import effects_rhs, effects_work
from quadsim.model.effects import Effects
from quadsim.model.frames import Frame, body_vectors, quaternions, world_vectors
from quadsim.model.params import PV_G
from quadsim.model.plant import Command, effects_plant_inputs
from quadsim.model.rotation import perturb_quat, quats_from_eulers, rot_from_euler
from quadsim.model.state import EULER, I_Q, I_V, I_W_EULER, I_W_QUAT, P_W, Q_WB, QUAT_CODE, AttitudeModel
from quadsim.sim.columns import euler_rows
from quadsim.sim.result import SensorTable
from quadsim.sim.setup import IMU_STREAM, MOCAP_STREAM, ImuSetup, MocapSetup, Setup

IMU_COLUMNS = ("t", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
IMU_UNITS = {"t": "s", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2", "gyro_x": "rad/s", "gyro_y": "rad/s",
             "gyro_z": "rad/s"}
MOCAP_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz", "roll", "pitch", "yaw")
MOCAP_UNITS = {"t": "s", "x": "m", "y": "m", "z": "m", "qw": "1", "qx": "1", "qy": "1", "qz": "1", "roll": "rad",
               "pitch": "rad", "yaw": "rad"}


def sample_every(rate_hz: float, dt: float) -> int:
    """Physics steps of ``dt`` [s] between two samples of a sensor at ``rate_hz`` [Hz]: samples
    are taken at the grid rows 0, every, 2 every, ..."""
    return int(round(1.0 / (rate_hz * dt)))


def _rows(n_rows: int, rate_hz: float, dt: float) -> np.ndarray:
    return np.arange(0, n_rows, sample_every(rate_hz, dt))


class RowCommands(NamedTuple):
    """The rotor command in force at trajectory rows: one table for all rows (open loop, ``values``
    (1, K, N)) or one held row per row (closed loop, stepper: ``values`` (k, 1, N), ``times`` (1,))."""

    times: np.ndarray  # (K,) [s]
    values: np.ndarray  # (1, K, N) or (k, 1, N): rotor speeds [rad/s] or thrusts [N]
    kind: int  # quadsim.model.inputs.InputKind code

    def at(self, rows: np.ndarray) -> RowCommands:
        """The commands of ``rows`` (the shared table stays as it is)."""
        return self if self.values.shape[0] == 1 else self._replace(values=np.ascontiguousarray(self.values[rows]))


@njit(cache=True, error_model="numpy")
def _cross(a, b, k: int) -> float:
    # component k of a x b, NumPy's formula (numpy.cross)
    if k == 0:
        return a[1] * b[2] - a[2] * b[1]
    if k == 1:
        return a[2] * b[0] - a[0] * b[2]
    return a[0] * b[1] - a[1] * b[0]


@njit(cache=True, error_model="numpy")
def _specific_force_rows(model: int, T: np.ndarray, X: np.ndarray, times: np.ndarray, values: np.ndarray, kind: int,
                         plant, work, g: float, r_B: np.ndarray, F: np.ndarray, W: np.ndarray) -> None:
    xdot = np.empty(X.shape[1])
    R = np.empty((3, 3))
    wr = np.empty(3)
    a_B = np.empty(3)
    ws = I_W_QUAT if model == QUAT_CODE else I_W_EULER
    for j in range(T.shape[0]):
        x = X[j]
        effects_rhs(T[j], x, Command(times, values[min(j, values.shape[0] - 1)], kind), plant, work, xdot)
        if model == QUAT_CODE:
            q0, q1, q2, q3 = x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3]
            R[2, 0] = 2 * (q1 * q3 - q0 * q2)
            R[2, 1] = 2 * (q2 * q3 + q0 * q1)
            R[2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        else:
            rot_from_euler(x[EULER], R)
        w = x[ws:ws + 3]
        w_dot = xdot[ws:ws + 3]
        for k in range(3):
            a_B[k] = xdot[I_V + k] + _cross(w, x[I_V:I_V + 3], k)
            wr[k] = _cross(w, r_B, k)
        for k in range(3):
            F[j, k] = a_B[k] - g * R[2, k] + _cross(w_dot, r_B, k) + _cross(w, wr, k)
            W[j, k] = w[k]


def specific_force_rows(model: AttitudeModel, T: np.ndarray, X: np.ndarray, commands: RowCommands, plant,
                        g: float, r_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free specific force (k, 3) [m/s^2] at the mounting point ``r_B`` [m] and body rates
    (k, 3) [rad/s], body FRD, of the states ``X`` (k, nx) at times ``T`` [s] under ``commands``
    (their rows; module docstring), compiled.

    ``plant``: the :class:`~quadsim.model.plant.EffectsPlant` (:func:`~quadsim.model.plant.effects_plant_inputs`),
    ``g`` [m/s^2]. The stepper's read-back (:mod:`quadsim.sim.step_sensors`) and the single run's
    table (:func:`imu_truth`) both come here.
    """
    F = np.empty((len(T), 3))
    W = np.empty((len(T), 3))
    work = effects_work(plant.rotors.k_F.shape[0])
    _specific_force_rows(int(model), np.ascontiguousarray(T, dtype=float), np.ascontiguousarray(X), commands.times,
                         commands.values, int(commands.kind), plant, work, float(g),
                         np.ascontiguousarray(r_B, dtype=float), F, W)
    return F, W


def imu_truth(model: AttitudeModel, t: np.ndarray, X: np.ndarray, rows: np.ndarray, params, effects: Effects,
              commands: RowCommands, r_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free specific force (n, 3) [m/s^2] and body rates (n, 3) [rad/s] at ``rows``, body FRD
    (:func:`specific_force_rows` with ``params`` flown with ``effects``)."""
    plant = effects_plant_inputs(params, model, effects)
    return specific_force_rows(model, t[rows], X[rows], commands.at(rows), plant, params.pvec[PV_G], r_B)


class ImuNoise(NamedTuple):
    """The noise of ``n`` IMU samples, sensor axes, (n, 3) each: biases (random walk) and white noise."""

    accel_bias: np.ndarray  # [m/s^2]
    gyro_bias: np.ndarray  # [rad/s]
    accel_white: np.ndarray  # [m/s^2]
    gyro_white: np.ndarray  # [rad/s]


def imu_noise(rng: np.random.Generator, imu: ImuSetup, n: int,
              bias: tuple[np.ndarray, np.ndarray] | None = None) -> ImuNoise:
    """The noise of ``n`` IMU samples (module docstring), drawn from ``rng`` in this order:
    accelerometer bias steps, gyro bias steps, accelerometer white noise, gyro white noise.

    ``bias=None``: the walks start at the initial biases (the first sample has them; ``n - 1``
    steps); else they go on from ``bias`` = (accelerometer, gyro) of the sample before (``n`` steps).
    """
    h = 1.0 / imu.rate_hz
    k = n - 1 if bias is None else n
    acc0, gyr0 = (imu.accel_bias, imu.gyro_bias) if bias is None else bias

    def walk(b0: np.ndarray, sigma: float) -> np.ndarray:
        steps = sigma * math.sqrt(h) * rng.standard_normal((k, 3))
        return b0 + np.cumsum(np.vstack([np.zeros(3), steps]) if bias is None else steps, axis=0)

    acc_bias = walk(acc0, imu.accel_bias_random_walk)
    gyr_bias = walk(gyr0, imu.gyro_bias_random_walk)
    acc_white = imu.accel_noise_density / math.sqrt(h) * rng.standard_normal((n, 3))
    gyr_white = imu.gyro_noise_density / math.sqrt(h) * rng.standard_normal((n, 3))
    return ImuNoise(acc_bias, gyr_bias, acc_white, gyr_white)


def _in_sensor_axes(V: np.ndarray, R_BS: np.ndarray) -> np.ndarray:
    # A one-row product goes through another BLAS routine than a matrix one and rounds differently:
    # compute with two rows or more, so a row's numbers do not depend on how many rows come together.
    if V.shape[0] == 1:
        return (np.vstack([V, V]) @ R_BS)[:1]
    return V @ R_BS


def imu_readings(t: np.ndarray, F: np.ndarray, W: np.ndarray, imu: ImuSetup, noise: ImuNoise,
                 frame: Frame) -> np.ndarray:
    """IMU rows (n, 7) in :data:`IMU_COLUMNS` of the true specific force ``F`` and rates ``W``
    (n, 3, body FRD) at times ``t`` [s]: rotated into the sensor axes, ``noise`` added, then
    written in the body convention of ``frame``."""
    # biases and noise live in the sensor axes; the output is in the scenario's body convention
    acc = _in_sensor_axes(F, imu.R_BS) + noise.accel_bias + noise.accel_white
    gyr = _in_sensor_axes(W, imu.R_BS) + noise.gyro_bias + noise.gyro_white
    return np.column_stack([t, body_vectors(acc, frame), body_vectors(gyr, frame)])


def mocap_noise(rng: np.random.Generator, mocap: MocapSetup, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` motion-capture noise samples: position [m] (NED) and body rotation vectors [rad], (n, 3) each.

    Drawn in this order (positions, then rotation vectors) by both the sensor table and the
    controller fed by the mocap (:mod:`quadsim.assemble.control`), so the two see the same samples.
    """
    p = mocap.position_noise * rng.standard_normal((n, 3))
    rv = mocap.attitude_noise * rng.standard_normal((n, 3))
    return p, rv


def mocap_readings(t: np.ndarray, X: np.ndarray, model: AttitudeModel, dp: np.ndarray, rv: np.ndarray,
                   frame: Frame) -> np.ndarray:
    """Motion-capture rows (n, 11) in :data:`MOCAP_COLUMNS` of the states ``X`` (n, nx) at times
    ``t`` [s] with the noise ``dp`` [m], ``rv`` [rad] (:func:`mocap_noise`), in ``frame``."""
    n = len(t)
    p = X[:, P_W] + dp
    if model is AttitudeModel.QUATERNION:
        Q = np.ascontiguousarray(X[:, Q_WB])
    else:
        Q = quats_from_eulers(np.ascontiguousarray(X[:, EULER]))
    Qm = np.empty_like(Q)
    for j in range(n):
        perturb_quat(Q[j], rv[j], float(np.linalg.norm(rv[j])), Qm[j])
    Qo = quaternions(Qm, frame)
    return np.column_stack([t, world_vectors(p, frame), Qo, euler_rows(Qo)])


def sample_sensors(setup: Setup, t: np.ndarray, X: np.ndarray, commands: RowCommands) -> dict[str, SensorTable]:
    """The sensor tables of a run: ``{"imu": ..., "mocap": ...}`` (only those configured);
    ``commands`` in force at the rows of ``X``."""
    sn = setup.sensors
    out: dict[str, SensorTable] = {}
    if sn is None or len(t) == 0:
        return out
    frame, model, dt = setup.frame, setup.model, setup.dt
    if sn.imu is not None:
        imu = sn.imu
        rows = _rows(len(t), imu.rate_hz, dt)
        F, W = imu_truth(model, t, X, rows, setup.plant, setup.effects, commands, imu.r_B)
        noise = imu_noise(np.random.default_rng([sn.seed, IMU_STREAM]), imu, len(rows))
        data = imu_readings(t[rows], F, W, imu, noise, frame)
        out["imu"] = SensorTable(columns=IMU_COLUMNS, units=dict(IMU_UNITS), data=data)
    if sn.mocap is not None:
        mc = sn.mocap
        rows = _rows(len(t), mc.rate_hz, dt)
        dp, rv = mocap_noise(np.random.default_rng([sn.seed, MOCAP_STREAM]), mc, len(rows))
        data = mocap_readings(t[rows], X[rows], model, dp, rv, frame)
        out["mocap"] = SensorTable(columns=MOCAP_COLUMNS, units=dict(MOCAP_UNITS), data=data)
    return out
