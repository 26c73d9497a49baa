r"""Identify a vehicle's parameters from flight logs (linear least squares, equation error).

Given the measured rotor speeds, rates and velocities, the plant's force and moment equations
(model-spec sections 2-5; regressors in :mod:`quadsim.ident.regressors`) are linear in every
parameter fitted here, so each group is one weighted linear least-squares problem
(:func:`quadsim.ident.linear.fit_linear`) on the smoothed signals of all training flights:

1. **Thrust** (body z specific force): :math:`m f_z = k_F\,E_{F_z}\omega^2 - K_z(\sum\omega)v_z`.
2. **Rotor drag** (body x, y): :math:`m f_k = -K_k(\sum\omega)v_k + b_{k,j}` with one accelerometer
   offset :math:`b_{k,j}` per flight (mounting tilt, bias).
3. **Moments** (roll and pitch stacked, each weighted by its residual level; then yaw):
   :math:`J\dot\omega+\omega\times J\omega = E_\tau(\mathbf r-\mathbf c)\,k_F\omega^2 + k_M\sum s_i\omega_i^2\mathbf e_3
   + J_r(\Omega_rq,-\Omega_rp,\dot\Omega_r) + c_\beta\,\boldsymbol\tau_\beta`, unknowns
   :math:`J_x,J_y,J_z,c_x,c_y,k_M,J_r,c_\beta` and the yaw damping :math:`D_{r,z}` (``vehicle.angular_damping``:
   a spinning vehicle's hubs meet the air sideways, so a steady spin needs a steady yaw torque).
   The absolute scale comes from :math:`k_F` (step 1)
   and the arm length; the yaw equation alone only fixes ratios of :math:`J_z, k_M, J_r`, so
   :math:`J_z=\rho(J_x+J_y)` with :math:`\rho` of the base preset (the vehicle's shape; 10 % is added
   to its uncertainty), substituted into all three equations.
   The centre-of-mass offset (battery placement) is fitted per flight so that its flight-to-flight
   changes do not leak into the inertia; the vehicle gets their mean weighted by flight duration
   (what one offset fitted to all flights weighs; a new flight's battery placement is unknown) with
   the weighted spread as its uncertainty.

Sensor timing: the IMU channels of a real log may lag the rotor speeds (the gyro's low-pass
filter); on request, :func:`rotor_delay` picks the delay that leaves the smallest yaw residual from
a grid and the fits use the rotor speeds delayed by it (reported as
``imu_delay_behind_rotor_speeds_s``; 0 by default).

The mass is given; geometry (rotor positions, spins) comes from the base preset. Samples with any
rotor below ``min_speed_fraction`` of the median speed (spin-up, landing) are left out.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from quadsim.ident import regressors as rg
from quadsim.ident.linear import LinearFit, fit_linear
from quadsim.ident.signals import Signals, Smoothing, flight_signals
from quadsim.ident.vehicle import PARAMETERS, Estimate, IdentifiedVehicle

#: The motor time constant is reported only if its fit explains at least this share of the rotor
#: acceleration's variance (else the command -> speed map does not hold, e.g. per-motor differences).
MOTOR_R2_MIN = 0.5
#: Relative 1-sigma added for J_z / (J_x + J_y) taken from the base preset.
JZ_RATIO_PRIOR = 0.10


def preset_geometry(preset: str) -> tuple[dict[str, Any], rg.Geometry, Any]:
    """Base preset: its ``[vehicle]`` keys, rotor geometry (FRD, without a preset's own centre-of-mass
    offset) and its :class:`~quadsim.model.params.VehicleParams`."""
    from quadsim.assemble.plant import build_params
    from quadsim.io.scenario import load_scenario, preset_dict

    keys = preset_dict(preset)
    vehicle = {k: v for k, v in keys.items() if k != "com_offset"}
    s = load_scenario({"vehicle": vehicle, "input": {"hover": True}, "simulation": {"duration": 0.01}})
    params = build_params(s)
    rot = params.rotors
    return keys, rg.Geometry(p_B=np.array(rot.p_BRi_B), spin=np.array(rot.spin), axis_B=np.array(rot.axis_B)), params


def _stack(sigs: Sequence[Signals], min_speed_fraction: float, step: int = 1
           ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    keys = ("v_B", "w_B", "dw_B", "f_B", "omega", "domega")
    out = {k: np.concatenate([getattr(s, k)[::step] for s in sigs]) for k in keys}
    flight = np.concatenate([np.full(len(s.t[::step]), j) for j, s in enumerate(sigs)])
    om = out["omega"]
    good = np.all(om > min_speed_fraction * np.median(om), axis=1) & np.all(np.isfinite(np.hstack(
        [out[k] for k in keys])), axis=1)
    return {k: v[good] for k, v in out.items()}, flight[good]


def fit_thrust(S: dict, geo: rg.Geometry, mass: float) -> LinearFit:
    """Step 1: k_F and K_z from body-z specific force."""
    Fk, _ = rg.rotor_wrench_per_coefficient(geo, S["omega"])
    drag = rg.rotor_drag_columns(S["omega"], S["v_B"])
    return fit_linear(np.column_stack([Fk[:, 2], drag[:, 2]]), mass * S["f_B"][:, 2],
                      ("thrust_coefficient", "rotor_drag_z"))


def fit_drag(S: dict, flight: np.ndarray, geo: rg.Geometry, mass: float, k_F: float, n_flights: int) -> list[LinearFit]:
    """Step 2: K_x, K_y from body x/y specific force, one offset per flight and axis."""
    Fk, _ = rg.rotor_wrench_per_coefficient(geo, S["omega"])
    drag = rg.rotor_drag_columns(S["omega"], S["v_B"])
    onehot = (flight[:, None] == np.arange(n_flights)[None, :]).astype(float)
    fits = []
    for k, a in ((0, "x"), (1, "y")):
        y = mass * S["f_B"][:, k] - k_F * Fk[:, k]  # tilted rotors: known lateral thrust
        fits.append(fit_linear(np.column_stack([drag[:, k], onehot]), y,
                               (f"rotor_drag_{a}",) + tuple(f"accel_offset_{a}_{j}" for j in range(n_flights))))
    return fits


MOMENT_NAMES = ("inertia_x", "inertia_y", "inertia_z", "com_offset_x", "com_offset_y", "torque_coefficient",
                "rotor_inertia", "flapping_moment")


def moment_system(S: dict, flight: np.ndarray, n_flights: int, geo: rg.Geometry, k_F: float, flapping: bool
                  ) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Step 3 regressors: A (n, 3, p), y (n, 3) of the stacked moment equations, with one
    centre-of-mass offset (x, y) per flight (``com_offset_{x,y}_{j}``)."""
    om = S["omega"]
    Fk, Mk = rg.rotor_wrench_per_coefficient(geo, om)
    tau0 = k_F * Fk[:, 3:6]  # rotor moments about the geometry origin
    C = rg.com_offset_columns(geo, om, k_F, 0.0)
    cols = [rg.inertia_columns(S["w_B"], S["dw_B"])[:, :, j] for j in range(3)]
    cols += [-Mk[:, 3:6], -rg.rotor_inertia_column(geo, om, S["domega"], S["w_B"])]
    names = MOMENT_NAMES[:3] + MOMENT_NAMES[5:7]
    if flapping:
        cols.append(-rg.flapping_column(geo, om, S["v_B"], S["w_B"]))
        names = names + MOMENT_NAMES[7:]
    for a, k in (("x", 0), ("y", 1)):
        for j in range(n_flights):
            cols.append(-C[:, :, k] * (flight == j)[:, None])
            names = names + (f"com_offset_{a}_{j}",)
    return np.stack(cols, axis=2), tau0, names


def fit_moments(S: dict, flight: np.ndarray, n_flights: int, geo: rg.Geometry, k_F: float, jz_ratio: float,
                flapping: bool, rounds: int = 2) -> tuple[LinearFit, LinearFit]:
    """Step 3: (a) roll and pitch, stacked and weighted by their residual levels: J_x, J_y, the
    per-flight centre-of-mass offsets and the flapping moment, with J_z = rho (J_x + J_y); (b) yaw with
    that J_z: k_M and J_r. Two rounds, so that each stage uses the other's latest values."""
    A3, y3, names = moment_system(S, flight, n_flights, geo, k_F, flapping)
    A3 = A3.copy()
    A3[:, :, 0] += jz_ratio * A3[:, :, 2]  # J_z = rho (J_x + J_y) substituted
    A3[:, :, 1] += jz_ratio * A3[:, :, 2]
    iy = {nm: k for k, nm in enumerate(names)}
    yaw_cols = [iy["torque_coefficient"], iy["rotor_inertia"]]
    rp_cols = [k for k, nm in enumerate(names) if k not in yaw_cols and nm != "inertia_z"]
    n = len(y3)
    yaw = None
    for _ in range(rounds):
        y_rp = y3[:, :2].copy()
        if yaw is not None:  # rotor inertia's gyroscopic moment, known from the yaw stage
            y_rp -= yaw.value("rotor_inertia") * A3[:, :2, iy["rotor_inertia"]]
        A = A3[:, :2, :][:, :, rp_cols].transpose(1, 0, 2).reshape(2 * n, len(rp_cols))
        y = y_rp.T.reshape(2 * n)
        axis_rms = np.ones(2)
        for _ in range(rounds):
            rp = fit_linear(A, y, tuple(names[k] for k in rp_cols), weights=np.repeat(1.0 / axis_rms, n))
            axis_rms = np.sqrt(np.mean(rp.residual.reshape(2, n) ** 2, axis=1))
        theta = np.zeros(len(names))
        for k, v in zip(rp_cols, rp.theta):
            theta[k] = v
        y_z = y3[:, 2] - A3[:, 2, :] @ theta  # yaw: known rigid-body and offset terms moved to the left
        # yaw damping tau_z = -D_r,z r (vehicle.angular_damping, spec 5.1): the hubs' drag in a spin
        A_z = np.column_stack([A3[:, 2, yaw_cols], S["w_B"][:, 2]])
        yaw = fit_linear(A_z, y_z, tuple(names[k] for k in yaw_cols) + ("angular_damping_z",))
    return rp, yaw


def fit_motor(sigs: Sequence[Signals]) -> LinearFit | None:
    r"""First-order motor :math:`\dot\omega=(a u + b - \omega)/\tau` from commands and speeds (pooled rotors)."""
    if any(s.motor_cmd is None for s in sigs):
        return None
    u = np.concatenate([s.motor_cmd.ravel() for s in sigs])
    w = np.concatenate([s.omega.ravel() for s in sigs])
    dw = np.concatenate([s.domega.ravel() for s in sigs])
    return fit_linear(np.column_stack([u, np.ones_like(u), -w]), dw, ("a_over_tau", "b_over_tau", "inv_tau"))


def thrust_bias(sig: Signals, geo: rg.Geometry, mass: float, k_F: float, K_z: float) -> float:
    """Relative thrust bias of the model on one flight: LS scale of modelled vs measured f_z, minus 1."""
    Fk, _ = rg.rotor_wrench_per_coefficient(geo, sig.omega)
    model = (k_F * Fk[:, 2] + K_z * rg.rotor_drag_columns(sig.omega, sig.v_B)[:, 2]) / mass
    meas = sig.f_B[:, 2]
    return float(np.dot(model, meas) / np.dot(meas, meas) - 1.0)


def _moment_fit_quality(sigs: Sequence[Signals], geo: rg.Geometry, mass: float, min_speed_fraction: float,
                        flapping: bool, jz_ratio: float) -> float:
    """log(residual RMS) of the yaw moment fit (lower is better): the yaw equation holds the rotor
    acceleration torque, the term most sensitive to the timing of the rotor speeds. Infinite where
    the yaw fit needs a negative rotor inertia or torque coefficient."""
    S, flight = _stack(sigs, min_speed_fraction, SCAN_DECIMATION)
    k_F = fit_thrust(S, geo, mass).value("thrust_coefficient")
    rp, yaw = fit_moments(S, flight, len(sigs), geo, k_F, jz_ratio, flapping, rounds=1)
    if yaw.value("rotor_inertia") <= 0 or yaw.value("torque_coefficient") <= 0:
        return math.inf  # a delay that needs a negative rotor inertia or torque coefficient is not physical
    return float(np.log(yaw.rms))


def rotor_delay(sigs: Sequence[Signals], geo: rg.Geometry, mass: float, min_speed_fraction: float, flapping: bool,
                delays: Sequence[float], jz_ratio: float) -> tuple[float, dict[str, float]]:
    """Delay [s] of the IMU channels behind the rotor speeds (sensor filters): the candidate of
    ``delays`` whose moment fits leave the smallest residuals (grid search); 0 if ``delays`` is empty."""
    if not len(delays):
        return 0.0, {}
    grid = np.sort(np.asarray(delays, dtype=float))
    scan: dict[float, float] = {}

    def quality(d: float) -> float:
        if d not in scan:
            scan[d] = _moment_fit_quality([s.delayed_rotors(d) for s in sigs], geo, mass, min_speed_fraction, flapping,
                                          jz_ratio)
        return scan[d]

    coarse = grid[::2]  # every other candidate, then the neighbours of the best
    best = min(coarse, key=lambda d: quality(float(d)))
    k = int(np.searchsorted(grid, best))
    for j in (k - 1, k + 1):
        if 0 <= j < len(grid):
            quality(float(grid[j]))
    return min(scan, key=scan.get), dict(sorted(scan.items()))


#: Candidate delays [s] of the IMU behind the rotor speeds searched by :func:`identify`; the scan
#: fits every SCAN_DECIMATION-th sample (the smoothing window spans 25 samples at 500 Hz).
SCAN_DECIMATION = 4
DELAYS = tuple(np.round(np.arange(-0.02, 0.02001, 0.0025), 4))


def identify(flights: Sequence[Any], mass: float, preset: str = "crazyflie2", *, flapping: bool = True,
             smoothing: Smoothing = Smoothing(), min_speed_fraction: float = 0.3,
             thrust_stand: str | None = None, delays: Sequence[float] = ()) -> IdentifiedVehicle:
    """Fit a vehicle model to flights (:class:`~quadsim.flightlog.FlightData`); see the module docstring.

    Parameters
    ----------
    flights : sequence of FlightData
        Training flights with position, attitude, gyro, accelerometer and rotor speeds.
    mass : float
        Known take-off mass [kg].
    preset : str
        Base preset (name or preset file): rotor geometry, spins, and the J_z / (J_x + J_y) prior.
    flapping : bool
        Fit the flapping moment (``[aero] flapping_moment``).
    delays : sequence of float
        Candidate delays [s] of the IMU channels behind the rotor speeds (:func:`rotor_delay`, e.g.
        :data:`DELAYS`); empty (default): none. Opt-in: the scan needs strong yaw excitation (a fast
        yaw manoeuvre among the flights); without it its optimum wanders over the grid.
    thrust_stand : str, optional
        Thrust-stand CSV (:func:`quadsim.ident.thrust_stand.fit_thrust_stand`), fitted and reported
        next to the flight values.
    """
    if not flights:
        raise ValueError("identify: no flights given")
    if not mass > 0:
        raise ValueError(f"identify: mass must be > 0 kg, got {mass}")
    start = time.perf_counter()
    keys, geo, base = preset_geometry(preset)
    sigs = [flight_signals(f, smoothing) for f in flights]
    for s in sigs:
        if s.omega.shape[1] != geo.n:
            raise ValueError(f"flight {s.name}: {s.omega.shape[1]} rotor speeds, preset {preset} has {geo.n} rotors")
    J0 = np.diag(base.J_B)
    jz_ratio = float(J0[2] / (J0[0] + J0[1]))
    delay, delay_scan = rotor_delay(sigs, geo, mass, min_speed_fraction, flapping, delays, jz_ratio)
    sigs = [s.delayed_rotors(delay) for s in sigs]
    S, flight = _stack(sigs, min_speed_fraction)
    thrust = fit_thrust(S, geo, mass)
    k_F, K_z = thrust.value("thrust_coefficient"), thrust.value("rotor_drag_z")
    drag = fit_drag(S, flight, geo, mass, k_F, len(sigs))
    mom, yaw = fit_moments(S, flight, len(sigs), geo, k_F, jz_ratio, flapping)
    motor = fit_motor(sigs)

    values: dict[str, Estimate] = {}

    def put(name: str, fit: LinearFit, method: str) -> None:
        values[name] = Estimate(fit.value(name), fit.std(name), PARAMETERS[name][0], method)

    put("thrust_coefficient", thrust, "LS on body-z specific force")
    put("rotor_drag_z", thrust, "LS on body-z specific force")
    put("rotor_drag_x", drag[0], "LS on body-x specific force")
    put("rotor_drag_y", drag[1], "LS on body-y specific force")
    for name in mom.names:
        if not name.startswith("com_offset"):
            put(name, mom, "LS on roll and pitch acceleration")
    for name in yaw.names:
        put(name, yaw, "LS on yaw acceleration, J_z as below")
    jxy = mom.value("inertia_x") + mom.value("inertia_y")
    i, j = mom.names.index("inertia_x"), mom.names.index("inertia_y")
    s_jxy = float(np.sqrt(mom.cov[i, i] + mom.cov[j, j] + 2 * mom.cov[i, j]))
    values["inertia_z"] = Estimate(jz_ratio * jxy, jz_ratio * jxy * float(np.hypot(s_jxy / jxy, JZ_RATIO_PRIOR)),
                                   "kg m^2", f"J_z/(J_x+J_y) = {jz_ratio:.4g} of preset {preset} (+-10 %)")
    per_flight_com = {}
    w = np.bincount(flight, minlength=len(sigs)).astype(float)  # samples per flight: what one LS offset weighs
    for a in "xy":  # one offset for all flights: their mean; its uncertainty: the flight-to-flight spread
        c = np.array([mom.value(f"com_offset_{a}_{j}") for j in range(len(sigs))])
        mean = float(np.average(c, weights=w))
        spread = float(np.sqrt(np.average((c - mean) ** 2, weights=w))) if len(c) > 1 else float(
            mom.std(f"com_offset_{a}_0"))
        values[f"com_offset_{a}"] = Estimate(mean, spread, "m", "duration-weighted mean of per-flight LS offsets "
                                             "(angular acceleration); sigma: flight-to-flight spread")
        per_flight_com[a] = dict(zip((s.name for s in sigs), c.tolist()))
    if motor is not None and motor.value("inv_tau") > 0 and motor.r2 >= MOTOR_R2_MIN:
        inv, s_inv = motor.value("inv_tau"), motor.std("inv_tau")
        values["motor_time_constant"] = Estimate(1.0 / inv, s_inv / inv ** 2, "s", "LS on rotor acceleration")
    diag: dict[str, Any] = {
        "thrust_fit": thrust.as_dict(), "drag_fit": [d.as_dict() for d in drag], "moment_fit": mom.as_dict(),
        "yaw_fit": yaw.as_dict(), "smoothing": {"window_s": smoothing.window,
                                                                         "order": smoothing.order},
        "thrust_bias_per_flight": {s.name: thrust_bias(s, geo, mass, k_F, K_z) for s in sigs},
        "thrust_coefficient_per_flight": {}, "com_offset_per_flight": per_flight_com,
        "physical_checks": physical_checks(values, mass, geo, base),
        "imu_delay_behind_rotor_speeds_s": delay, "delay_scan_log_rms": delay_scan,
    }
    for j, s in enumerate(sigs):
        Sj, _ = _stack([s], min_speed_fraction)
        diag["thrust_coefficient_per_flight"][s.name] = fit_thrust(Sj, geo, mass).value("thrust_coefficient")
    if motor is not None:
        diag["motor_fit"] = motor.as_dict()
        if motor.value("inv_tau") > 0:
            diag["motor_speed_map"] = {"omega_per_command": motor.value("a_over_tau") / motor.value("inv_tau"),
                                       "omega_at_zero_command": motor.value("b_over_tau") / motor.value("inv_tau")}
    stand = None
    if thrust_stand is not None:
        from quadsim.ident.thrust_stand import fit_thrust_stand

        stand = fit_thrust_stand(thrust_stand)
        diag["thrust_coefficient_flight_over_stand"] = k_F / stand["thrust_coefficient"]["value"]
    diag["wall_time_s"] = time.perf_counter() - start
    base_keys = {k: v for k, v in keys.items() if k in ("layout", "arm_length", "rotors", "spin", "gravity",
                                                         "coax_spacing")}
    return IdentifiedVehicle(mass=float(mass), preset=str(preset), base=base_keys, values=values,
                             flights=tuple(s.name for s in sigs), diagnostics=diag, thrust_stand=stand)


def physical_checks(values: dict[str, Estimate], mass: float, geo: rg.Geometry, base) -> dict[str, Any]:
    r"""Bounds that the geometry allows, each with its reason (reported, not enforced).

    * Inertia: every principal moment is below :math:`m\,r_{\max}^2` with :math:`r_{\max}` the rotor
      tips' radius (1.5 arm lengths: no part of the vehicle lies further out), and the moments obey
      the triangle inequality :math:`J_z\le J_x+J_y` (any rigid body; equality for a flat one).
    * Centre-of-mass offset: well inside the rotor polygon (< 0.25 arm lengths), else the vehicle
      could not hover with similar rotor speeds.
    * Torque-to-thrust ratio :math:`k_M/k_F` within a factor 3 of the base preset's (same class of
      propeller); rotor inertia and coefficients positive.
    """
    arm = float(np.max(np.linalg.norm(geo.p_B[:, :2], axis=1)))
    J = np.array([values[f"inertia_{a}"].value for a in "xyz"])
    jmax = mass * (1.5 * arm) ** 2
    c = np.hypot(values["com_offset_x"].value, values["com_offset_y"].value)
    kappa = values["torque_coefficient"].value / values["thrust_coefficient"].value
    k0 = float(base.rotors.k_M[0] / base.rotors.k_F[0])
    checks = {
        "inertia_below_m_rmax2": {"ok": bool(np.all((J > 0) & (J < jmax))), "bound_kg_m2": jmax},
        "inertia_triangle": {"ok": bool(J[2] <= J[0] + J[1] and J[0] <= J[1] + J[2] and J[1] <= J[0] + J[2])},
        "inertia_over_preset": (J / np.diag(base.J_B)).tolist(),
        "com_offset_inside": {"ok": bool(c < 0.25 * arm), "offset_m": float(c), "bound_m": 0.25 * arm},
        "torque_to_thrust_ratio_m": {"value": kappa, "preset": k0, "ok": bool(k0 / 3 < kappa < 3 * k0)},
        "positive": {"ok": bool(all(values[k].value > 0 for k in ("thrust_coefficient", "torque_coefficient",
                                                                 "rotor_inertia")))},
    }
    checks["all_ok"] = all(v.get("ok", True) for v in checks.values() if isinstance(v, dict))
    return checks


def predicted(iv: IdentifiedVehicle, sig: Signals) -> dict[str, Any]:
    """Measured and model-predicted specific force [m/s^2] and angular acceleration [rad/s^2] of one
    flight with the identified values (same regressors as the fit; no per-flight offsets)."""
    _, geo, _ = preset_geometry(iv.preset)
    S = {k: getattr(sig, k) for k in ("v_B", "w_B", "dw_B", "f_B", "omega", "domega")}
    v = iv.value
    Fk, _ = rg.rotor_wrench_per_coefficient(geo, S["omega"])
    K = np.array([v("rotor_drag_x"), v("rotor_drag_y"), v("rotor_drag_z")])
    f_pred = (v("thrust_coefficient") * Fk[:, :3] + K * rg.rotor_drag_columns(S["omega"], S["v_B"])) / iv.mass
    A3, y3, names = moment_system(S, np.zeros(len(sig.t), dtype=int), 1, geo, v("thrust_coefficient"), True)
    theta = np.array([v(nm.replace("_0", "")) if nm.startswith("com_offset") else v(nm) for nm in names])
    J = np.array([v("inertia_x"), v("inertia_y"), v("inertia_z")])
    other = [k for k, nm in enumerate(names) if not nm.startswith("inertia")]
    tau_net = y3 - A3[:, :, other] @ theta[other]
    cross = rg.inertia_columns(S["w_B"], np.zeros_like(S["w_B"])) @ J  # omega x J omega
    return {"name": sig.name, "t": sig.t, "f_meas": S["f_B"], "f_pred": f_pred, "dw_meas": S["dw_B"],
            "dw_pred": (tau_net - cross) / J}
