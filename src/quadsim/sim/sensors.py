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
from collections.abc import Callable

import numpy as np

from quadsim.model.dynamics import effects_rhs, effects_work
from quadsim.model.effects import Effects
from quadsim.model.frames import body_vectors, quaternions, world_vectors
from quadsim.model.params import PV_G
from quadsim.model.plant import Command, effects_plant_inputs
from quadsim.model.rotation import eulers_from_quats, perturb_quat, rotation_matrix_from_euler
from quadsim.model.state import EULER, P_W, Q_WB, V_B, AttitudeModel, w_b_slice
from quadsim.sim.result import SensorTable
from quadsim.sim.setup import IMU_STREAM, MOCAP_STREAM, MocapSetup, Setup

IMU_COLUMNS = ("t", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
IMU_UNITS = {"t": "s", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2", "gyro_x": "rad/s", "gyro_y": "rad/s",
             "gyro_z": "rad/s"}
MOCAP_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz", "roll", "pitch", "yaw")
MOCAP_UNITS = {"t": "s", "x": "m", "y": "m", "z": "m", "qw": "1", "qx": "1", "qy": "1", "qz": "1", "roll": "rad",
               "pitch": "rad", "yaw": "rad"}


def _rows(n_rows: int, rate_hz: float, dt: float) -> np.ndarray:
    every = int(round(1.0 / (rate_hz * dt)))
    return np.arange(0, n_rows, every)


def imu_truth(model: AttitudeModel, t: np.ndarray, X: np.ndarray, rows: np.ndarray, params, effects: Effects,
              command_at: Callable[[int], tuple], r_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free specific force (n, 3) [m/s^2] and body rates (n, 3) [rad/s] at ``rows``, body FRD."""
    plant = effects_plant_inputs(params, model, effects)
    work = effects_work(params.rotors.n)
    w_sl = w_b_slice(model)
    g = params.pvec[PV_G]
    F = np.empty((len(rows), 3))
    W = np.empty((len(rows), 3))
    for j, i in enumerate(rows):
        x = np.ascontiguousarray(X[i])
        xdot = np.empty_like(x)
        times, values, kind = command_at(int(i))
        effects_rhs(float(t[i]), x, Command(times, values, kind), plant, work, xdot)
        if model is AttitudeModel.QUATERNION:
            q0, q1, q2, q3 = x[Q_WB]
            R3 = np.array([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3])
        else:
            R3 = rotation_matrix_from_euler(*x[EULER])[2]
        v, w = x[V_B], x[w_sl]
        w_dot = xdot[w_sl]
        a_B = xdot[V_B] + np.cross(w, v)
        F[j] = a_B - g * R3 + np.cross(w_dot, r_B) + np.cross(w, np.cross(w, r_B))
        W[j] = w
    return F, W


def mocap_noise(rng: np.random.Generator, mocap: MocapSetup, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` motion-capture noise samples: position [m] (NED) and body rotation vectors [rad], (n, 3) each.

    Drawn in this order (positions, then rotation vectors) by both the sensor table and the
    controller fed by the mocap (:mod:`quadsim.assemble.control`), so the two see the same samples.
    """
    p = mocap.position_noise * rng.standard_normal((n, 3))
    rv = mocap.attitude_noise * rng.standard_normal((n, 3))
    return p, rv


def sample_sensors(setup: Setup, t: np.ndarray, X: np.ndarray,
                   command_at: Callable[[int], tuple]) -> dict[str, SensorTable]:
    """The sensor tables of a run: ``{"imu": ..., "mocap": ...}`` (only those configured)."""
    sn = setup.sensors
    out: dict[str, SensorTable] = {}
    if sn is None or len(t) == 0:
        return out
    frame, model, dt = setup.frame, setup.model, setup.dt
    if sn.imu is not None:
        imu = sn.imu
        rows = _rows(len(t), imu.rate_hz, dt)
        h = 1.0 / imu.rate_hz
        F, W = imu_truth(model, t, X, rows, setup.plant, setup.effects, command_at, imu.r_B)
        R_BS = imu.R_BS
        rng = np.random.default_rng([sn.seed, IMU_STREAM])
        n = len(rows)
        acc_bias = imu.accel_bias + np.cumsum(
            np.vstack([np.zeros(3), imu.accel_bias_random_walk * math.sqrt(h) * rng.standard_normal((n - 1, 3))]), axis=0)
        gyr_bias = imu.gyro_bias + np.cumsum(
            np.vstack([np.zeros(3), imu.gyro_bias_random_walk * math.sqrt(h) * rng.standard_normal((n - 1, 3))]), axis=0)
        acc = F @ R_BS + acc_bias + imu.accel_noise_density / math.sqrt(h) * rng.standard_normal((n, 3))
        gyr = W @ R_BS + gyr_bias + imu.gyro_noise_density / math.sqrt(h) * rng.standard_normal((n, 3))
        # biases and noise live in the sensor axes; the output is in the scenario's body convention
        data = np.column_stack([t[rows], body_vectors(acc, frame), body_vectors(gyr, frame)])
        out["imu"] = SensorTable(columns=IMU_COLUMNS, units=dict(IMU_UNITS), data=data)
    if sn.mocap is not None:
        mc = sn.mocap
        rows = _rows(len(t), mc.rate_hz, dt)
        n = len(rows)
        dp, rv = mocap_noise(np.random.default_rng([sn.seed, MOCAP_STREAM]), mc, n)
        p = X[rows][:, P_W] + dp
        if model is AttitudeModel.QUATERNION:
            Q = np.ascontiguousarray(X[rows][:, Q_WB])
        else:
            from quadsim.model.rotation import quats_from_eulers

            Q = quats_from_eulers(np.ascontiguousarray(X[rows][:, EULER]))
        Qm = np.empty_like(Q)
        for j in range(n):
            perturb_quat(Q[j], rv[j], float(np.linalg.norm(rv[j])), Qm[j])
        Qo = quaternions(Qm, frame)
        data = np.column_stack([t[rows], world_vectors(p, frame), Qo, eulers_from_quats(np.ascontiguousarray(Qo))])
        out["mocap"] = SensorTable(columns=MOCAP_COLUMNS, units=dict(MOCAP_UNITS), data=data)
    return out
