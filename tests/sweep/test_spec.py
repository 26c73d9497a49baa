"""Sweep files: the documented shape loads; bad files are one-line errors (exit 2, nothing written);
seeds depend on (seed, run id) only; distributions and grids give what they say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.io.overrides import parse_value
from quadsim.sweep import SweepError, load_sweep, run_seed, run_values
from quadsim.cli import main as quadsim_main
from quadsim.sweep.spec import toml_literal

from .conftest import write_sweep

BRIEF_SHAPE = """\
base = "base.toml"        # a path (relative to this file) or a built-in name
seed = 7
n_runs = 500
[[vary]]
key = "vehicle.mass"          # any scenario key path; vector keys take an index
distribution = "uniform"
low = 0.55
high = 0.75
[[grid]]
key = "vehicle.arm_length"
values = [0.20, 0.23]         # crossed with the random draws
"""


def _sweep(tmp_path, text):
    return load_sweep(write_sweep(tmp_path, text=text))


def test_documented_shape_loads_and_crosses_grid_with_draws(tmp_path):
    s = _sweep(tmp_path, BRIEF_SHAPE)
    assert s.n_total == 1000 and s.varied_keys == ("vehicle.arm_length", "vehicle.mass")
    seed0, v0 = run_values(s, 0)
    _, v999 = run_values(s, 999)
    assert v0["vehicle.arm_length"] == 0.20 and v999["vehicle.arm_length"] == 0.23
    assert 0.55 <= v0["vehicle.mass"] <= 0.75
    assert s.base_ref == str((tmp_path / "base.toml").resolve())


def test_builtin_base_by_name(tmp_path):
    s = _sweep(tmp_path, 'base = "p000-hover"\n[[grid]]\nkey = "vehicle.mass"\nvalues = [0.6, 0.7, 0.8]\n')
    assert s.n_total == 3 and s.base_ref == "p000-hover"


@pytest.mark.parametrize("text,key,reason", [
    (BRIEF_SHAPE.replace("n_runs", "n_run"), "n_run", "unknown key (did you mean 'n_runs'?)"),
    (BRIEF_SHAPE.replace("distribution", "distrib"), "vary[0].distrib", "unknown key (did you mean 'distribution'?)"),
    (BRIEF_SHAPE.replace('"uniform"', '"uniforn"'), "vary[0].distribution", "did you mean 'uniform'?"),
    (BRIEF_SHAPE.replace("high = 0.75", "hihg = 0.75"), "vary[0].hihg", "unknown key (did you mean 'high'?)"),
    (BRIEF_SHAPE.replace("high = 0.75", ""), "vary[0].high", "missing (required with distribution = 'uniform'"),
    (BRIEF_SHAPE.replace("high = 0.75", "high = 0.75\nmean = 1.0"), "vary[0].mean", "not used with"),
    (BRIEF_SHAPE.replace("high = 0.75", "high = 0.5"), "vary[0].high", "must be > low"),
    (BRIEF_SHAPE.replace("n_runs = 500\n", ""), "n_runs", "missing (required with [[vary]]"),
    (BRIEF_SHAPE.replace('"vehicle.mass"', '"vehicle.mas"'), "vary[0].key", "unknown key (did you mean 'mass'?)"),
    (BRIEF_SHAPE.replace('"vehicle.mass"', '"vehicle.arm_length"'), "grid[0].key", "already varied"),
    (BRIEF_SHAPE.replace('"vehicle.mass"', '"initial.position[5]"'), "vary[0].key", "out of range"),
    (BRIEF_SHAPE.replace('"vehicle.mass"', '"vehicle..mass"'), "vary[0].key", "not a key path"),
    (BRIEF_SHAPE.replace('"base.toml"', '"p000-hovr"'), "base", "did you mean 'p000-hover'?"),
    (BRIEF_SHAPE.replace("seed = 7", "seed = 7.5"), "seed", "integer"),
    (BRIEF_SHAPE + '[set]\n"description" = 2024-01-01\n', 'set."description"', "a TOML date or time (2024-01-01)"),
    (BRIEF_SHAPE + '[[grid]]\nkey = "description"\nvalues = ["a", 07:32:00]\n', "grid[1].values", "date or time"),
    (BRIEF_SHAPE.replace("n_runs = 500", "n_runs = 10000000"), "grid",
     "20,000,000 runs (10000000 x 2: draws x grid points) exceed the limit of 10,000,000"),
    (BRIEF_SHAPE.replace("n_runs = 500", "n_runs = 100") + '[[grid]]\nkey = "vehicle.gravity"\n'
     'linspace = {start = 9.0, stop = 10.0, num = 1000000}\n', "grid", "200,000,000 runs"),
    (BRIEF_SHAPE + '[[grid]]\nkey = "vehicle.gravity"\nvalues = [9.8]\nlinspace = {start = 1.0, stop = 2.0, num = 3}\n',
     "grid[1].values", "exactly one of"),
])
def test_bad_sweep_files_name_the_key(tmp_path, text, key, reason):
    with pytest.raises(SweepError) as info:
        _sweep(tmp_path, text)
    assert info.value.key == key and reason in info.value.reason, str(info.value)
    assert "\n" not in str(info.value)


def test_cli_bad_sweep_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    path = write_sweep(tmp_path, text=BRIEF_SHAPE.replace("distribution", "distrbution"))
    out = tmp_path / "out"
    assert quadsim_main(["sweep", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vary[0].distrbution: unknown key (did you mean 'distribution'?)" in err[0]
    assert not out.exists()


def test_run_seed_depends_on_seed_and_run_id_only(tmp_path):
    children = np.random.SeedSequence(7).spawn(5)
    for i, child in enumerate(children):  # the i-th spawned child, reduced to 63 bits
        assert run_seed(7, i) == int(child.generate_state(1, np.uint64)[0]) & ((1 << 63) - 1)
    small = _sweep(tmp_path / "a", BRIEF_SHAPE.replace("[[grid]]", "[[nogrid]]").split("[[nogrid]]")[0])
    big = _sweep(tmp_path / "b", BRIEF_SHAPE.replace("n_runs = 500", "n_runs = 5000").split("[[grid]]")[0])
    for i in (0, 17, 499):  # more runs do not change the first ones
        assert run_values(small, i) == run_values(big, i)
        seed, values = run_values(small, i)
        assert values["vehicle.mass"] == np.random.default_rng(seed).uniform(0.55, 0.75)  # the seed column suffices


def test_distributions_respect_their_bounds_and_moments(tmp_path):
    text = """base = "base.toml"
seed = 3
n_runs = 4000
[[vary]]
key = "vehicle.mass"
distribution = "truncnormal"
mean = 0.6
std = 0.2
low = 0.5
high = 0.9
[[vary]]
key = "vehicle.gravity"
distribution = "loguniform"
low = 1.0
high = 100.0
[[vary]]
key = "initial.position[0]"
distribution = "normal"
mean = 2.0
std = 0.5
[[vary]]
key = "simulation.integrator"
distribution = "choice"
values = ["rk4", "euler"]
weights = [3.0, 1.0]
"""
    s = _sweep(tmp_path, text)
    draws = [run_values(s, i)[1] for i in range(s.n_total)]
    m = np.array([d["vehicle.mass"] for d in draws])
    g = np.array([d["vehicle.gravity"] for d in draws])
    x = np.array([d["initial.position[0]"] for d in draws])
    rk4 = np.mean([d["simulation.integrator"] == "rk4" for d in draws])
    from scipy.stats import truncnorm

    oracle = truncnorm((0.5 - 0.6) / 0.2, (0.9 - 0.6) / 0.2, loc=0.6, scale=0.2)
    assert m.min() >= 0.5 and m.max() <= 0.9
    assert abs(m.mean() - oracle.mean()) < 0.005 and abs(m.std() - oracle.std()) < 0.005
    assert g.min() >= 1.0 and g.max() <= 100.0 and abs(np.mean(np.log10(g)) - 1.0) < 0.03
    assert abs(x.mean() - 2.0) < 0.03 and abs(x.std() - 0.5) < 0.03
    assert abs(rk4 - 0.75) < 0.03


@pytest.mark.parametrize("low,high", [(8.0, 9.0), (-9.0, -8.0), (40.0, 41.0), (-41.0, -40.0), (3.0, 1e9)])
def test_truncnormal_draws_deep_in_a_tail_follow_the_distribution(tmp_path, low, high):
    text = f"""base = "base.toml"
seed = 5
n_runs = 2000
[[vary]]
key = "initial.position[0]"
distribution = "truncnormal"
mean = 0.0
std = 1.0
low = {low}
high = {high}
"""
    s = _sweep(tmp_path, text)
    x = np.array([run_values(s, i)[1]["initial.position[0]"] for i in range(s.n_total)])
    from scipy.stats import kstest, truncnorm

    oracle = truncnorm(low, high)
    assert x.min() >= low and x.max() <= high
    assert np.count_nonzero((x == low) | (x == high)) <= 1, "draws are not piled on a bound"
    assert abs(x.mean() - oracle.mean()) < 4 * oracle.std() / np.sqrt(len(x)) + 1e-12
    assert kstest(x, oracle.cdf).pvalue > 1e-4


def test_grid_linspace_zip_groups_and_crossing(tmp_path):
    text = """base = "base.toml"
[[grid]]
key = "vehicle.mass"
linspace = {start = 0.5, stop = 0.7, num = 3}
[[grid]]
key = "initial.position[0]"
values = [1.0, 2.0, 3.0]
group = "z"
[[grid]]
key = "initial.position[1]"
values = [10.0, 20.0, 30.0]
group = "z"
"""
    s = _sweep(tmp_path, text)
    assert s.n_total == 9
    pts = s.grid_points
    assert pts[0] == {"vehicle.mass": 0.5, "initial.position[0]": 1.0, "initial.position[1]": 10.0}
    assert pts[5] == {"vehicle.mass": 0.6, "initial.position[0]": 3.0, "initial.position[1]": 30.0}
    with pytest.raises(SweepError, match="zips axes of equal length"):
        _sweep(tmp_path, text.replace("[10.0, 20.0, 30.0]", "[10.0, 20.0]"))


@pytest.mark.parametrize("value", [0.1, 1 / 3, -2.5e-300, 1e16, 6.02214076e23, 5e-324, 3, -7, True, "rk4",
                                   'a "quoted" \\ string', [0.1, 2, -0.0], math.inf])
def test_toml_literal_round_trips(value):
    back = parse_value(toml_literal(value))
    assert back == value and type(back) is type(value)
