"""``quadsim bench``: speed figures measured on this machine, with ratios against baselines
run in the same invocation (a C reference of the same RK4 model, and RotorPy when installed).

Every case runs in its own subprocess (:func:`child`) so that its peak resident memory is its own; timings are the median of repeated runs after a warm-up run that
triggers (cached) compilation. Figures are vehicle-steps per second.
"""

from __future__ import annotations

import atexit
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

C_SOURCE = Path(__file__).resolve().parents[2] / "bench" / "ref_rk4.c"


@dataclass
class Row:
    """One benchmark row (the JSON contract of ``--json``)."""

    case: str
    n_vehicles: int
    steps: int
    seconds: float
    vehicle_steps_per_s: float
    peak_rss_mb: float
    note: str = ""


# ---------------------------------------------------------------------------------------------
# Cases, each run inside a fresh subprocess


def _hover_arrays(n: int):
    import quadsim
    from quadsim.assemble.plant import build_command, build_params, initial_state
    from quadsim.model.state import AttitudeModel

    s = quadsim.load_scenario("p000-hover")
    p = build_params(s)
    c = build_command(s, p)
    x0 = initial_state(s, AttitudeModel.QUATERNION)
    rng = np.random.default_rng(0)
    X0 = np.repeat(x0[:, None], n, axis=1)
    X0[10:13] = rng.normal(scale=0.3, size=(3, n))  # tumbling, as the C reference
    w = p.rotors.mixer @ (c.values[0] ** 2)
    W = np.repeat(w[:, None], n, axis=1) + np.array([[0.0], [1e-4], [-1e-4], [1e-5]])
    return X0, W, np.repeat(p.pvec[:, None], n, axis=1), p, c


def _time(fn, repeats: int) -> float:
    fn()  # warm-up: compilation (cached on disk) and first touch
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def case_open_loop_rk4(n: int, steps: int, repeats: int) -> tuple[float, str]:
    from quadsim.integrate.fixed import integrate_fixed
    from quadsim.integrate.rk import kernel_stages
    from quadsim.integrate.tableau import RK4
    from quadsim.model.plant import command_inputs, plant_inputs
    from quadsim.sim.batch import integrate_batch_arrays
    from quadsim.model.state import AttitudeModel

    X0, W, P, p, c = _hover_arrays(n)
    if n == 1:
        t = np.arange(steps + 1) * 1e-3
        X = np.empty((steps + 1, 13))
        X[0] = X0[:, 0]
        args = (kernel_stages(RK4), plant_inputs(p, AttitudeModel.QUATERNION), p.rotors.k_F, command_inputs(c), t, X)
        return _time(lambda: integrate_fixed(*args, 0, steps), repeats), "single-vehicle kernel, full log"
    t_grid = np.arange(steps + 1) * 1e-3
    return _time(lambda: integrate_batch_arrays(AttitudeModel.QUATERNION, "rk4", X0, W, P, t_grid), repeats), \
        "batch kernel, final states only"


def case_open_loop_rk4_float32(n: int, steps: int, repeats: int) -> tuple[float, str]:
    """The batch of :func:`case_open_loop_rk4` in float32 (``simulation.precision = "float32"``).

    Its row's ratio is against the float64 row (another process, same invocation); the note adds
    the ratio of the two timed alternately in this process (the median of per-pair ratios), which
    a loaded machine disturbs less.
    """
    from quadsim.model.state import AttitudeModel
    from quadsim.sim.batch import integrate_batch_arrays

    X0, W, P, _, _ = _hover_arrays(n)
    t_grid = np.arange(steps + 1) * 1e-3
    runs = {p: (lambda p=p: integrate_batch_arrays(AttitudeModel.QUATERNION, "rk4", X0, W, P, t_grid, 0, p))
            for p in ("float64", "float32")}
    times = {p: [] for p in runs}
    for p, fn in runs.items():
        fn()  # warm-up: compilation (cached on disk) and first touch
    for _ in range(repeats):
        for p, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[p].append(time.perf_counter() - t0)
    paired = statistics.median(a / b for a, b in zip(times["float64"], times["float32"]))
    return statistics.median(times["float32"]), (f"float32 batch kernel, final states only; {paired:.2f}x float64 "
                                                 "timed alternately in this process")


#: Closed-loop cases: the Crazyflie figure-8 scenarios (1 kHz physics, 500 Hz control).
CLOSED_LOOP_SCENARIO = {"pid": "figure8-pid", "geometric": "figure8-geometric"}
#: The effects of the closed-loop effects case: first-order motors, a 2 m/s wind with a step and a
#: 1-cosine gust, rotor drag (the Crazyflie K_aero of Foerster 2015: 9.1785e-7, 10.311e-7 kg/rad).
CLOSED_LOOP_EFFECTS = {
    "motors": {"time_constant": 0.03},
    "aero": {"rotor_drag": [9.1785e-7, 9.1785e-7, 10.311e-7]},
    "wind": {"velocity": [2.0, 0.0, 0.0], "steps": [{"time": 0.03, "velocity": [1.0, 0.0, 0.0]}],
             "gusts": [{"start": 0.02, "duration": 0.05, "amplitude": [0.0, 1.5, 0.0]}]},
}


def case_closed_loop(kind: str, n: int, steps: int, repeats: int, effects: bool = False,
                     per_vehicle: bool = False) -> tuple[float, str]:
    import tomllib

    import quadsim
    from quadsim.assemble import assemble
    from quadsim.io.scenario import builtin_text
    from quadsim.sim.closed_batch import pack_setups, run_packed, run_packed_per_vehicle
    from quadsim.sim.closedloop import run_setup

    name = CLOSED_LOOP_SCENARIO[kind]
    data = tomllib.loads(builtin_text(name))
    data["simulation"]["duration"] = steps * 1e-3
    if effects:
        data.update(CLOSED_LOOP_EFFECTS)
    setup = assemble(quadsim.load_scenario(data))
    what = f"{name}{' + motors, wind step and gust, rotor drag' if effects else ''}"
    if n == 1:
        return _time(lambda: run_setup(setup), repeats), f"{what}, compiled kernel, full log"
    arrays = pack_setups([setup])
    arrays = {k: (v if k == "kinds" else np.ascontiguousarray(np.repeat(v, n, axis=0))) for k, v in arrays.items()}
    if per_vehicle:
        return (_time(lambda: run_packed_per_vehicle(arrays, setup.t_grid), repeats),
                f"{what}, one vehicle per thread (the baseline)")
    kernel = "one vehicle per thread (effects)" if effects else "vectorised batch kernel"
    return _time(lambda: run_packed(arrays, setup.t_grid), repeats), f"{what}, {kernel}"


#: A sweep of ``base``: mass ~ U(m_lo, m_hi) [kg], initial roll ~ N(0, 0.1) rad, a flight of ``duration``
#: [s]; ``exact`` true sends every run through the single path (the closed-loop sweep case and
#: ``scripts/bench_sweep.py``).
SWEEP = """\
base = "{base}"
seed = 1
n_runs = {runs}
exact = {exact}
[set]
"simulation.duration" = {duration}
"initial.attitude" = [0.0, 0.0, 0.0]
[[vary]]
key = "vehicle.mass"
distribution = "uniform"
low = {m_lo}
high = {m_hi}
[[vary]]
key = "initial.attitude[0]"
distribution = "normal"
mean = 0.0
std = 0.1
"""


def sweep_text(base: str, runs: int, duration: float, exact: bool = False) -> str:
    """:data:`SWEEP` for ``base`` with the mass drawn within 10 % of the base vehicle's."""
    from quadsim.io.scenario import load_scenario

    m = load_scenario(base).vehicle.mass
    return SWEEP.format(base=base, runs=runs, duration=duration, m_lo=0.9 * m, m_hi=1.1 * m,
                        exact=str(exact).lower())


def case_sweep_closed_loop(n: int, steps: int, repeats: int, exact: bool = False) -> tuple[float, str]:
    """One sweep task of ``n`` closed-loop runs (:func:`quadsim.sweep.run_task`, one thread):
    the logged batch, or with ``exact`` every run through the single path."""
    from quadsim.sweep import SweepTask, load_sweep, run_task

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.toml"
        path.write_text(sweep_text("figure8-geometric", n, steps * 1e-3, exact))
        task = SweepTask(task_id=0, sweep=load_sweep(path), run_ids=range(n), numba_threads=1)
        seconds = _time(lambda: run_task(task), repeats)
    what = "every run through quadsim.simulate (exact = true)" if exact else "closed-loop runs on the logged batch"
    return seconds, f"figure8-geometric sweep task (mass, initial roll drawn; rows with every metric), {what}"


def _circle_scenario(duration: float):
    import quadsim
    from quadsim.io.scenario import builtin_text

    import tomllib

    data = tomllib.loads(builtin_text("figure8-geometric"))
    data["reference"] = {"type": "circle", "center": [0.0, 0.0, -1.0], "radius": 1.0, "speed": 1.0}
    data["simulation"]["duration"] = duration
    data.pop("limits", None)
    return quadsim.load_scenario(data)


def case_circle_quadsim(n: int, steps: int, repeats: int) -> tuple[float, str]:
    """The RotorPy comparison task in quadsim: Crazyflie, geometric control, 1 m circle at 1 m/s,
    1 kHz physics, 500 Hz control, the whole `simulate` call (build, kernel, result table)."""
    import quadsim

    scenario = _circle_scenario(steps * 1e-3)
    return _time(lambda: quadsim.simulate(scenario), repeats), "circle 1 m at 1 m/s, 1 kHz physics / 500 Hz control"


#: An extra site folder for the optional comparison packages (``pip install --target DIR crazyflow``
#: when the environment's own versions conflict with them), prepended to ``sys.path`` only in the
#: comparison cases' subprocesses.
BENCH_SITE_ENV = "QUADSIM_BENCH_SITE"


def _use_bench_site() -> None:
    """Put the folder named by :data:`BENCH_SITE_ENV` (if set) first on ``sys.path``."""
    extra = os.environ.get(BENCH_SITE_ENV)
    if extra:
        sys.path.insert(0, extra)


def case_circle_rotorpy(n: int, steps: int, repeats: int) -> tuple[float, str]:
    """RotorPy 3 (optional `bench` extra): Crazyflie, SE3 control, circle, its default 100 Hz."""
    _use_bench_site()
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    t_final = steps / 100.0

    def run() -> None:
        env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                          trajectory=ThreeDCircularTraj(radius=np.array([1.0, 1.0, 0.0]),
                                                        freq=np.array([1 / (2 * np.pi), 1 / (2 * np.pi), 0.0])),
                          sim_rate=100)
        env.run(t_final=t_final, plot=False, animate_bool=False, verbose=False)

    return _time(run, max(1, repeats // 2)), "RotorPy 3, SE3 control, circle, 100 Hz (solve_ivp per step)"


#: Physics steps per env step of the vector-env cases (agent 100 Hz over 1 kHz physics).
GYM_SUB_STEPS = 10


def case_gym_vector(action: str, n: int, steps: int, repeats: int, precision: str = "float64",
                    integrator: str = "rk4") -> tuple[float, str]:
    """The Gymnasium vector env (optional `gym` extra), hover task, ``steps`` physics steps =
    ``steps / 10`` env steps of the whole ``step`` (scaling, batch kernel, observation, reward, autoreset),
    its physics in ``precision`` with ``integrator``."""
    import copy

    import gymnasium as gym

    import quadsim.gym  # noqa: F401
    from quadsim.gym.core import DEFAULT_BASE

    base = copy.deepcopy(DEFAULT_BASE)
    base["simulation"]["integrator"] = integrator
    env = gym.make_vec("quadsim/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point", action=action,
                       max_steps=10 ** 9, max_distance=1e9, scenario=base, precision=precision)
    env.reset(seed=0)
    A = np.zeros(env.action_space.shape, dtype=np.float32)

    def run() -> None:
        for _ in range(steps // GYM_SUB_STEPS):
            env.step(A)

    return _time(run, repeats), (f"gym vector env, {action}, {integrator.upper()} in {precision}, 100 Hz agent / "
                                 f"1 kHz physics (env-steps/s = 1/10)")




def case_gym_crazyflow(n: int, steps: int, repeats: int, integrator: str = "default") -> tuple[float, str]:
    """crazyflow's vector env (optional `bench` extra) on the hover task of the gym rows: its
    ``ReachPosEnv`` with first-principles dynamics, 100 Hz env over 1 kHz physics (its simulator
    built at 1 kHz), JAX on the CPU (float32), hover thrust and level attitude (its vector env takes
    thrust + attitude or force-torque, no rotor speeds); ``steps`` physics steps = ``steps / 10`` env
    steps. ``integrator``: its default (explicit Euler) or ``"rk4"``."""
    _use_bench_site()
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import functools
    import importlib.metadata

    import jax
    import crazyflow.envs.drone_env as drone_env
    from crazyflow.envs import ReachPosEnv
    from crazyflow.sim import Sim

    options = {} if integrator == "default" else {"integrator": integrator}
    drone_env.Sim = functools.partial(Sim, freq=1000, **options)  # its env builds the simulator at its 500 Hz default
    scratch_dir = tempfile.mkdtemp(prefix="quadsim-bench-")  # MuJoCo writes MUJOCO_LOG.TXT into the working folder
    atexit.register(shutil.rmtree, scratch_dir, True)
    os.chdir(scratch_dir)
    env = ReachPosEnv(num_envs=n, freq=100, dynamics="first_principles", max_episode_time=1e9)
    assert env.n_substeps == GYM_SUB_STEPS
    env.reset(seed=0)
    A = np.zeros((n, 4), dtype=np.float32)
    A[:, 3] = float(np.asarray(env.sim.data.params.mass).ravel()[0]) * 9.81  # [roll, pitch, yaw, thrust]

    def run() -> None:
        for _ in range(steps // GYM_SUB_STEPS):
            out = env.step(A)
        jax.block_until_ready(out[0]["pos"])

    return _time(run, repeats), (f"crazyflow {importlib.metadata.version('crazyflow')} ReachPosEnv, JAX "
                                 f"{jax.__version__} CPU, attitude actions, {str(env.sim.integrator).upper()}, "
                                 "100 Hz env / 1 kHz physics")


CASES = {
    "gym_vector_rotor_speed": lambda n, s, r: case_gym_vector("rotor_speed", n, s, r),
    "gym_vector_ctbr": lambda n, s, r: case_gym_vector("ctbr", n, s, r),
    "gym_vector_rotor_speed_float32": lambda n, s, r: case_gym_vector("rotor_speed", n, s, r, "float32"),
    "gym_vector_rotor_speed_float32_euler": lambda n, s, r: case_gym_vector("rotor_speed", n, s, r, "float32", "euler"),
    "gym_crazyflow": case_gym_crazyflow,
    "gym_crazyflow_rk4": lambda n, s, r: case_gym_crazyflow(n, s, r, "rk4"),
    "circle_quadsim": case_circle_quadsim,
    "circle_rotorpy": case_circle_rotorpy,
    "open_loop_rk4": case_open_loop_rk4,
    "open_loop_rk4_float32": case_open_loop_rk4_float32,
    "closed_loop_pid": lambda n, s, r: case_closed_loop("pid", n, s, r),
    "closed_loop_geometric": lambda n, s, r: case_closed_loop("geometric", n, s, r),
    "closed_loop_pid_per_vehicle": lambda n, s, r: case_closed_loop("pid", n, s, r, per_vehicle=True),
    "closed_loop_geometric_per_vehicle": lambda n, s, r: case_closed_loop("geometric", n, s, r, per_vehicle=True),
    "closed_loop_pid_effects": lambda n, s, r: case_closed_loop("pid", n, s, r, effects=True),
    "sweep_closed_loop_single": lambda n, s, r: case_sweep_closed_loop(n, s, r, exact=True),
    "sweep_closed_loop": case_sweep_closed_loop,
}


def child(case: str, n: int, steps: int, repeats: int) -> None:
    """Run one case in this process and print its JSON line: ``{seconds, note, peak_rss_mb}`` or ``{error}``.

    What :func:`run` starts in a fresh subprocess for each case.
    """
    try:
        seconds, note = CASES[case](n, steps, repeats)
    except Exception as exc:  # noqa: BLE001 - reported as a row note, never a traceback
        print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
        return
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"seconds": seconds, "note": note, "peak_rss_mb": rss}))


def _run_child(case: str, n: int, steps: int, repeats: int) -> Row:
    code = f"from quadsim.benchmark import child; child({case!r}, {int(n)}, {int(steps)}, {int(repeats)})"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    try:
        out = json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        out = {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}
    if "error" in out:
        return Row(case, n, steps, float("nan"), float("nan"), float("nan"), f"not run: {out['error']}")
    s = out["seconds"]
    return Row(case, n, steps, s, n * steps / s, out["peak_rss_mb"], out["note"])


def _fly_process(repeats: int, figures: bool) -> Row:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "quadsim.cli", "fly", "p000-hover", "-o", str(Path(tmp) / "out"), "-q",
               "--set", "simulation.duration=10.0"] + ([] if figures else ["--no-figures"])
        subprocess.run(cmd, check=True, capture_output=True)  # warm-up: fills the compilation cache
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    s = statistics.median(times)
    what = "figures included" if figures else "--no-figures (CSV, Parquet, summary)"
    return Row("fly_process" if figures else "fly_process_no_figures", 1, 10_000, s, 10_000 / s, float("nan"),
               f"whole `quadsim fly` process, 10 s flight, {what}")


#: First-run goals (issue 11): whole `quadsim fly` process on an empty compilation cache, figures included [s].
FIRST_RUN_GOALS = {"medke-6": 5.0, "figure8-geometric": 10.0}


def compile_time(name: str = "medke-6") -> Row:
    """First-run cost: a whole `quadsim fly NAME` (figures included) with an empty compilation cache."""
    import quadsim

    scenario = quadsim.load_scenario(name)
    steps = int(round(scenario.simulation.duration / scenario.simulation.dt))
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "cache")}
        cmd = [sys.executable, "-m", "quadsim.cli", "fly", name, "-o", str(Path(tmp) / "out"), "-q"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        s = time.perf_counter() - t0
    goal = FIRST_RUN_GOALS.get(name)
    verdict = "" if goal is None else f"; goal < {goal:g} s: {'met' if s < goal else 'not met'}"
    return Row(f"fly_first_run {name}", 1, steps, s, steps / s, float("nan"),
               f"whole process with an empty compilation cache, figures included{verdict}")


def _c_reference(n_batch: int, steps_single: int, steps_batch: int) -> dict[str, Row]:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None or not C_SOURCE.exists():
        return {}
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "ref_rk4"
        subprocess.run([cc, "-O3", "-march=native", "-fopenmp", "-o", str(exe), str(C_SOURCE), "-lm"], check=True,
                       capture_output=True)
        env = {**os.environ, "OMP_NUM_THREADS": str(os.cpu_count() or 1)}
        rows = {}
        for key, args, n, steps in (("scalar", ["scalar", str(steps_single)], 1, steps_single),
                                    ("batch", ["batch", str(n_batch), str(steps_batch)], n_batch, steps_batch)):
            secs = []
            for _ in range(3):
                out = subprocess.run([str(exe), *args], check=True, capture_output=True, text=True, env=env).stdout.split()
                secs.append(float(out[1]))
            s = statistics.median(secs)
            vs = int(out[0])
            rows[key] = Row(f"c_reference_rk4_{key}", n, steps, s, vs / s, float("nan"),
                            f"gcc -O3 -march=native{' -fopenmp' if key == 'batch' else ''}, same model")
        return rows


def gym_plan(quick: bool = False) -> list[tuple[str, int, int]]:
    """The vector-env rows of :func:`run` (case, vehicles, physics steps), crazyflow's included."""
    plan = []
    for case in GYM_CASES:
        plan += [(case, 1, 2_000 if quick else 20_000)] if case in ("gym_vector_rotor_speed", "gym_vector_ctbr") else []
        plan += [(case, 1024, 200 if quick else 1_000), (case, 16_384, 100 if quick else 300)]
    return plan


#: The vector-env cases, quadsim's then crazyflow's.
GYM_CASES = ("gym_vector_rotor_speed", "gym_vector_ctbr", "gym_vector_rotor_speed_float32",
             "gym_vector_rotor_speed_float32_euler", "gym_crazyflow", "gym_crazyflow_rk4")


def crazyflow_ratio(row: Row, rows: list[Row]) -> str:
    """A quadsim vector-env row against crazyflow's rows at the same N: its default (explicit Euler,
    float32) and, for quadsim's RK4 rows, crazyflow with RK4 (the same integrator)."""
    speed = {(r.case, r.n_vehicles): r.vehicle_steps_per_s for r in rows
             if r.case.startswith("gym_crazyflow") and r.seconds == r.seconds}
    parts = []
    if ("gym_crazyflow", row.n_vehicles) in speed:
        both = " (both Euler)" if row.case.endswith("_euler") else " (its default: Euler)"
        parts.append(f"{row.vehicle_steps_per_s / speed['gym_crazyflow', row.n_vehicles]:.1f}x crazyflow{both}")
    if not row.case.endswith("_euler") and ("gym_crazyflow_rk4", row.n_vehicles) in speed:
        parts.append(f"{row.vehicle_steps_per_s / speed['gym_crazyflow_rk4', row.n_vehicles]:.1f}x crazyflow "
                     "with RK4")
    return "".join(p + "; " for p in parts)


def run(quick: bool = False, progress=None) -> list[Row]:
    """Run every case; returns the rows (the C reference rows included when gcc is present)."""
    big = 10_000 if quick else 100_000
    moderate = 2_000 if quick else 10_000  # the closed-loop batch with effects, beside the plain one
    repeats = 3 if quick else 5
    plan = [
        ("open_loop_rk4", 1, 200_000 if quick else 2_000_000),
        ("open_loop_rk4", big, 20 if quick else 100),
        ("open_loop_rk4_float32", big, 20 if quick else 100),
        ("closed_loop_pid", 1, 20_000 if quick else 200_000),
        ("closed_loop_pid_per_vehicle", big, 20 if quick else 100),
        ("closed_loop_pid", big, 20 if quick else 100),
        ("closed_loop_pid", moderate, 20 if quick else 100),
        ("closed_loop_pid_effects", moderate, 20 if quick else 100),
        ("closed_loop_geometric", 1, 20_000 if quick else 200_000),
        ("closed_loop_geometric_per_vehicle", big, 20 if quick else 100),
        ("closed_loop_geometric", big, 20 if quick else 100),
        ("sweep_closed_loop_single", 20 if quick else 100, 2_000 if quick else 10_000),
        ("sweep_closed_loop", 20 if quick else 100, 2_000 if quick else 10_000),
    ]
    plan += gym_plan(quick)
    rows = []
    for case, n, steps in plan:
        if progress:
            progress(f"{case} x {n}")
        rows.append(_run_child(case, n, steps, repeats))
    if progress:
        progress("circle tracking: quadsim and RotorPy")
    circle_s = 2.0 if quick else 10.0
    rows.append(_run_child("circle_quadsim", 1, int(circle_s * 1000), repeats))
    rows.append(_run_child("circle_rotorpy", 1, int(circle_s * 100), repeats))
    if progress:
        progress("fly_process")
    rows.append(_fly_process(repeats, figures=True))
    rows.append(_fly_process(repeats, figures=False))
    rows.extend(compile_time(name) for name in FIRST_RUN_GOALS)
    if progress:
        progress("C reference")
    c_rows = _c_reference(big, 200_000 if quick else 2_000_000, 20 if quick else 100)
    rows.extend(c_rows.values())
    return rows


def format_table(rows: list[Row]) -> str:
    """The table `quadsim bench` prints, with each open-loop row's fraction of the C reference and the
    float32 batch's ratio to the float64 batch."""
    ref = {r.n_vehicles: r.vehicle_steps_per_s for r in rows if r.case.startswith("c_reference")}
    float64 = {r.n_vehicles: r.vehicle_steps_per_s for r in rows if r.case == "open_loop_rk4"}
    plain = {r.n_vehicles: r.vehicle_steps_per_s for r in rows if r.case == "closed_loop_pid"}
    rtf = {r.case: r.steps * (1e-3 if r.case == "circle_quadsim" else 1e-2) / r.seconds
           for r in rows if r.case.startswith("circle_") and r.seconds == r.seconds}
    lines = [f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}",
             f"{'case':26s} {'vehicles':>9s} {'steps':>9s} {'seconds':>9s} {'vehicle-steps/s':>16s} {'peak RSS MB':>12s}  ratio / note"]
    for r in rows:
        ratio = ""
        if r.case == "open_loop_rk4" and r.n_vehicles in ref:
            ratio = f"{r.vehicle_steps_per_s / ref[r.n_vehicles]:.2f}x C reference; "
        if r.case == "open_loop_rk4_float32" and r.n_vehicles in float64:
            ratio = f"{r.vehicle_steps_per_s / float64[r.n_vehicles]:.2f}x the float64 batch (goal >= 1.7x); "
        base = next((b for b in rows if b.case == f"{r.case}_per_vehicle" and b.n_vehicles == r.n_vehicles), None)
        if base is not None and base.seconds == base.seconds and r.seconds == r.seconds:
            ratio = f"{base.seconds / r.seconds:.2f}x one vehicle per thread; "
        single = next((b for b in rows if b.case == f"{r.case}_single" and b.n_vehicles == r.n_vehicles), None)
        if single is not None and single.seconds == single.seconds and r.seconds == r.seconds:
            ratio = f"{single.seconds / r.seconds:.2f}x the single path; "
        if r.case == "closed_loop_pid_effects" and r.n_vehicles in plain:
            ratio = f"{r.vehicle_steps_per_s / plain[r.n_vehicles]:.2f}x the plain PID batch at this N; "
        if r.case.startswith("gym_vector"):
            ratio = crazyflow_ratio(r, rows)
        if r.case in rtf:
            ratio = f"real-time factor {rtf[r.case]:.4g}"
            if r.case == "circle_quadsim" and "circle_rotorpy" in rtf:
                ratio += f" = {rtf[r.case] / rtf['circle_rotorpy']:.0f}x RotorPy's"
            ratio += "; "
        lines.append(f"{r.case:26s} {r.n_vehicles:9d} {r.steps:9d} {r.seconds:9.4g} {r.vehicle_steps_per_s:16.4g} "
                     f"{r.peak_rss_mb:12.1f}  {ratio}{r.note}")
    return "\n".join(lines)


def rows_as_json(rows: list[Row]) -> list[dict]:
    """JSON rows ``{case, n_vehicles, steps, seconds, vehicle_steps_per_s, peak_rss_mb, note}``."""
    return [{k: (None if isinstance(v, float) and v != v else v) for k, v in asdict(r).items()} for r in rows]


def write_json(rows: list[Row], path: str | Path) -> Path:
    """Write :func:`rows_as_json` to ``path`` (indented JSON); returns the path."""
    path = Path(path)
    path.write_text(json.dumps(rows_as_json(rows), indent=2) + "\n")
    return path
