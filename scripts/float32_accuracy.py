"""Accuracy of the float32 open-loop batch against float64 on the built-in scenarios.

    PYTHONPATH=src .venv/bin/python scripts/float32_accuracy.py [--euler] [--random N]

Every built-in open-loop scenario that ``quadsim.simulate_batch`` accepts (no optional physics,
a constant rotor command) flies once with ``simulation.precision = "float32"`` and once in
float64 (equal to its single run to the bit), both logging every step. Printed per scenario
(a Markdown table): the final and the largest difference over the run of the position [m], the
velocity in world axes [m/s], the attitude (angle of the relative rotation, [rad]) and the body
rates [rad/s]. ``--euler`` flies them in the Euler form as well; ``--random N`` adds N random
tumbling flights (a Monte Carlo of :func:`random_scenario`; the largest difference over the
vehicles). ``docs/batch.md`` quotes the output.
"""

from __future__ import annotations

import argparse

import numpy as np

import quadsim
from quadsim.io.errors import ScenarioError
from quadsim.io.scenario import builtin_names

POS, VEL, QUAT, RATE = ("x", "y", "z"), ("vx", "vy", "vz"), ("qw", "qx", "qy", "qz"), ("p", "q", "r")


def batch_scenarios(overrides: tuple[str, ...] = ()) -> list[quadsim.Scenario]:
    """The built-in open-loop scenarios the batch accepts (with ``overrides``), in name order."""
    out = []
    for name in builtin_names():
        s = quadsim.load_scenario(name, list(overrides))
        if s.closed_loop or s.effects:
            continue
        try:
            quadsim.simulate_batch([quadsim.load_scenario(name, [*overrides, "simulation.duration=0.01"])])
        except ScenarioError:  # a command table: not the SoA kernel's constant command
            continue
        out.append(s)
    return out


def attitude_angle(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation between unit quaternions ``qa`` and ``qb`` (rows, scalar first)."""
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    dot = np.abs(np.sum(qa * qb, axis=-1))
    cross = np.linalg.norm(qa[..., :1] * qb[..., 1:] - qb[..., :1] * qa[..., 1:] - np.cross(qa[..., 1:], qb[..., 1:]),
                           axis=-1)
    return 2.0 * np.arctan2(cross, dot)


def random_scenario(rng: np.random.Generator, duration: float = 2.0, model: str = "quaternion") -> quadsim.Scenario:
    """A Crazyflie 2 flight from a random state (tilt ~0.4 rad, rates ~1 rad/s, speeds ~1 m/s) under a
    constant command within 2 % of hover on each rotor: the tumbling vehicles of a Monte Carlo."""
    base = quadsim.load_scenario({"vehicle": {"preset": "crazyflie2"}, "input": {"hover": True},
                                  "simulation": {"duration": duration}})
    wh = np.sqrt(base.vehicle.mass * base.vehicle.gravity / (4 * base.vehicle.thrust_coefficient))
    return quadsim.load_scenario({
        "name": "random", "vehicle": {"preset": "crazyflie2"},
        "initial": {"position": rng.normal(size=3).tolist(), "velocity": rng.normal(size=3).tolist(),
                    "attitude": (rng.normal(size=3) * [0.4, 0.4, 2.0]).tolist(),
                    "angular_velocity": rng.normal(size=3).tolist()},
        "input": {"rotor_speeds": (wh * rng.uniform(0.98, 1.02, 4)).tolist()},
        "simulation": {"duration": duration, "attitude_model": model}})


def differences(s64: list[quadsim.Scenario]) -> tuple[dict[str, tuple[float, float]], int]:
    """(final, max over the run) differences float32 - float64, by quantity, the largest over the scenarios
    whose status (completed, diverged, singular) is the same in both; and how many differ in status."""
    s32 = [quadsim.load_scenario(s.to_dict(), ['simulation.precision="float32"']) for s in s64]
    a, b = quadsim.simulate_batch(s64, log_every=1), quadsim.simulate_batch(s32, log_every=1)
    cols, same = a.columns, a.status == b.status

    def part(names):
        idx = [cols.index(c) for c in names]
        return a.log[:, same][..., idx], b.log[:, same][..., idx]

    out = {}
    for key, names in (("position [m]", POS), ("velocity [m/s]", VEL), ("body rates [rad/s]", RATE)):
        x, y = part(names)
        d = np.linalg.norm(x - y, axis=-1)  # (n_log, N)
        out[key] = (float(d[-1].max()), float(d.max()))
    qa, qb = part(QUAT)
    d = attitude_angle(qa, qb)
    out["attitude [rad]"] = (float(d[-1].max()), float(d.max()))
    return out, int((~same).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--euler", action="store_true", help="also fly the Euler form")
    parser.add_argument("--random", type=int, default=0, help="random tumbling flights (2 s) to add")
    args = parser.parse_args()
    forms = [()] + ([('simulation.attitude_model="euler"',)] if args.euler else [])
    keys = ("position [m]", "velocity [m/s]", "attitude [rad]", "body rates [rad/s]")
    print("| scenario | form | duration, dt | " + " | ".join(f"{k} final / max" for k in keys) + " |")
    print("|---|---|---|" + "---:|" * len(keys))
    rows = [(s.name, [s]) for overrides in forms for s in batch_scenarios(overrides)]
    if args.random:
        rng = np.random.default_rng(0)
        rows += [(f"{args.random} random tumbling flights", [random_scenario(rng, model=m) for _ in range(args.random)])
                 for m in ["quaternion"] + (["euler"] if args.euler else [])]
    for name, group in rows:
        d, other = differences(group)
        sim = group[0].simulation
        name += f" ({other} with another status left out)" if other else ""
        print(f"| {name} | {sim.attitude_model} | {sim.duration:g} s, {sim.dt:g} s | "
              + " | ".join(f"{d[k][0]:.2g} / {d[k][1]:.2g}" for k in keys) + " |")


if __name__ == "__main__":
    main()
