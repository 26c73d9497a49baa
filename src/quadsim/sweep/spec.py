"""Sweep files (TOML): schema, validation, the base scenario, the run design and the sweep hash.

A sweep is a base scenario plus variations of scenario keys::

    base = "scenario.toml"        # a path (relative to the sweep file) or a built-in name
    seed = 7
    n_runs = 500                  # random draws (per grid point)
    [set]                         # fixed overrides of the base, applied to every run
    "simulation.duration" = 2.0
    [[vary]]                      # one random variable per key
    key = "vehicle.mass"
    distribution = "uniform"      # uniform | normal | truncnormal | loguniform | choice
    low = 0.55
    high = 0.75
    [[grid]]                      # a grid axis; crossed with the other axes and the random draws
    key = "vehicle.arm_length"
    values = [0.20, 0.23]         # or linspace = {start = 0.2, stop = 0.3, num = 5}
    group = "g"                   # optional: grid axes of one group are zipped (equal lengths)

Runs: the grid points (the product of the groups, each group zipped) crossed with ``n_runs``
random draws; ``run_id = grid_point * n_runs + draw``; at most :data:`MAX_RUNS` in all (checked
when the file is read, without building the grid). Run ``i`` draws its random values from
``numpy.random.default_rng(seed_i)`` with ``seed_i = SeedSequence(seed, spawn_key=(i,))``
(the ``i``-th child of ``SeedSequence(seed).spawn``) reduced to a 63-bit integer: it depends on
``(seed, i)`` only, so every run is reproducible on its own and the ``seed`` column is enough to
redraw it. Each run also sets the scenario's ``seed`` key (random streams such as turbulence or
sensor noise) to that seed, unless the sweep sets or varies ``seed`` itself. Every problem is a :class:`SweepError` naming the key path and the reason.
"""

from __future__ import annotations

import copy
import datetime
import functools
import hashlib
import json
import math
import shlex
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from quadsim.io.errors import KeyedValueError, ScenarioError, error_from_validation, suggest
from quadsim.io.scenario import (Scenario, builtin_folder, builtin_names, load_scenario, read_scenario_data,
                                 resolve_files)
from quadsim.io.schema import StrictModel

#: Distributions of ``[[vary]]``, with the parameters each one needs.
DISTRIBUTION_PARAMS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
    "loguniform": ("low", "high"),
    "choice": ("values",),
}
_OPTIONAL_PARAMS = {"choice": ("weights",)}
#: Largest sweep accepted: runs in all (draws per grid point times grid points).
MAX_RUNS = 10_000_000
#: Mask of the 63-bit per-run seeds (they fit a signed 64-bit Parquet column).
SEED_MASK = (1 << 63) - 1

#: The scenario key of the seed of its random streams; each run sets it to its own seed.
SCENARIO_SEED_KEY = "seed"


class SweepError(ScenarioError):
    """Bad sweep input: ``str(error)`` is ``"<key>: <reason>"`` on one line."""


class Linspace(StrictModel):
    """``linspace = {start, stop, num}``: ``num`` evenly spaced values, both ends included."""

    start: float
    stop: float
    num: Annotated[int, Field(ge=1, le=1_000_000)]


class GridSpec(StrictModel):
    """One ``[[grid]]`` axis: ``values`` or ``linspace``; axes sharing a ``group`` are zipped."""

    key: str
    values: Annotated[list[Any], Field(min_length=1)] | None = None
    linspace: Linspace | None = None
    group: str | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> GridSpec:
        if (self.values is None) == (self.linspace is None):
            raise KeyedValueError("values", "give exactly one of values = [...] or linspace = {start, stop, num}")
        return self

    @property
    def size(self) -> int:
        """Number of values on the axis (without building them)."""
        return len(self.values) if self.values is not None else self.linspace.num

    def points(self) -> list[Any]:
        """The axis values, in order."""
        if self.values is not None:
            return list(self.values)
        ls = self.linspace
        return [float(v) for v in np.linspace(ls.start, ls.stop, ls.num)]


class VarySpec(StrictModel):
    """One ``[[vary]]`` random variable (see :data:`DISTRIBUTION_PARAMS`)."""

    key: str
    distribution: Literal["uniform", "normal", "truncnormal", "loguniform", "choice"]
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: Annotated[float, Field(gt=0)] | None = None
    values: Annotated[list[Any], Field(min_length=1)] | None = None
    weights: list[Annotated[float, Field(ge=0)]] | None = None

    @model_validator(mode="after")
    def _params(self) -> VarySpec:
        d = self.distribution
        need = DISTRIBUTION_PARAMS[d]
        allowed = need + _OPTIONAL_PARAMS.get(d, ())
        for name in ("low", "high", "mean", "std", "values", "weights"):
            given = getattr(self, name) is not None
            if name in need and not given:
                raise KeyedValueError(name, f"missing (required with distribution = '{d}': {', '.join(need)})")
            if given and name not in allowed:
                raise KeyedValueError(name, f"not used with distribution = '{d}' (it takes {', '.join(allowed)})")
        if d in ("uniform", "truncnormal", "loguniform") and not self.low < self.high:
            raise KeyedValueError("high", f"must be > low ({self.low:g}), got {self.high:g}")
        if d == "loguniform" and self.low <= 0:
            raise KeyedValueError("low", f"must be > 0 for a log-uniform distribution, got {self.low:g}")
        if d == "choice" and self.weights is not None:
            if len(self.weights) != len(self.values):
                raise KeyedValueError("weights", f"has {len(self.weights)} entries, values has {len(self.values)}")
            if not sum(self.weights) > 0:
                raise KeyedValueError("weights", "must not all be zero")
        return self

    def draw(self, rng: np.random.Generator) -> Any:
        """One value drawn from ``rng`` (a float, or one of ``values``)."""
        d = self.distribution
        if d == "uniform":
            return float(rng.uniform(self.low, self.high))
        if d == "normal":
            return float(rng.normal(self.mean, self.std))
        if d == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        if d == "truncnormal":
            x = truncnormal_ppf(float(rng.uniform()), self.mean, self.std, self.low, self.high)
            return float(min(max(x, self.low), self.high))
        p = None
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=float)
            p = w / w.sum()
        return copy.deepcopy(self.values[int(rng.choice(len(self.values), p=p))])


def truncnormal_ppf(u: float, mean: float, std: float, low: float, high: float) -> float:
    """Inverse CDF at ``u`` in [0, 1) of N(mean, std^2) restricted to [low, high], accurate in either tail.

    With the standardised bounds a = (low - mean)/std, b = (high - mean)/std the inverse CDF is
    x = mean + std * Phi^-1(Phi(a) + u (Phi(b) - Phi(a))) (inverse transform sampling, e.g.
    Devroye 1986, ch. II.2). Phi is accurate in relative terms only below its median: above it,
    Phi is within 1e-16 of 1 from a = 8.3 on and the difference cancels (every draw would become
    ``high``). An interval with a > 0 is therefore drawn as the mirror image of [-b, -a] at 1 - u,
    which is the same quantile. Where Phi(b) underflows (b < -37.5) the formula is evaluated in log
    space (``log_ndtr``, ``ndtri_exp``): log(Phi(a) + u (Phi(b) - Phi(a))) =
    log Phi(b) + log(u + (1 - u) exp(log Phi(a) - log Phi(b))).
    """
    a, b = (low - mean) / std, (high - mean) / std
    if a > 0:
        return mean - std * _std_truncnormal_ppf(1.0 - u, -b, -a)
    return mean + std * _std_truncnormal_ppf(u, a, b)


def _std_truncnormal_ppf(u: float, a: float, b: float) -> float:
    """The standard normal's inverse CDF on [a, b] at ``u``, for a <= 0 (Phi(a) <= 1/2: no cancellation)."""
    from scipy.special import log_ndtr, ndtr, ndtri, ndtri_exp

    pa, pb = float(ndtr(a)), float(ndtr(b))
    if pb > _PHI_TINY:
        return float(ndtri(pa + u * (pb - pa)))
    la, lb = float(log_ndtr(a)), float(log_ndtr(b))
    log_u = math.log(u) if u > 0 else -math.inf
    return float(ndtri_exp(lb + float(np.logaddexp(log_u, math.log1p(-u) + la - lb))))


#: Below this Phi(b) the truncated normal is sampled in log space (see :func:`truncnormal_ppf`).
_PHI_TINY = 1e-300


def toml_problem(value: Any) -> str | None:
    """Why ``value`` cannot be a scenario value written back as TOML (a date or time), or None."""
    if isinstance(value, (datetime.date, datetime.time)):
        return (f"a TOML date or time ({value.isoformat()}) is not a scenario value; "
                "give a number, a string, a boolean or a list")
    if isinstance(value, (list, tuple)):
        return next((p for p in map(toml_problem, value) if p), None)
    if isinstance(value, dict):
        return next((p for p in map(toml_problem, value.values()) if p), None)
    return None


class SweepSpec(StrictModel):
    """A validated sweep file (the keys of the module docstring)."""

    base: str
    name: str | None = None
    description: str | None = None
    seed: Annotated[int, Field(ge=0)] = 0
    n_runs: Annotated[int, Field(ge=1, le=MAX_RUNS)] | None = None
    exact: bool = False
    set: dict[str, Any] = {}
    vary: list[VarySpec] = []
    grid: list[GridSpec] = []

    @model_validator(mode="after")
    def _check(self) -> SweepSpec:
        if self.vary and self.n_runs is None:
            raise KeyedValueError("n_runs", "missing (required with [[vary]]: the number of random draws)")
        seen: dict[str, str] = {}
        entries = [(f"set.\"{k}\"", k) for k in self.set]
        entries += [(f"vary[{i}].key", v.key) for i, v in enumerate(self.vary)]
        entries += [(f"grid[{i}].key", g.key) for i, g in enumerate(self.grid)]
        for where, key in entries:
            if key in seen:
                raise KeyedValueError(where, f"'{key}' is already varied or set at {seen[key]}")
            seen[key] = where
        values = [(f"set.\"{k}\"", v) for k, v in self.set.items()]
        values += [(f"grid[{i}].values", g.values) for i, g in enumerate(self.grid) if g.values is not None]
        values += [(f"vary[{i}].values", v.values) for i, v in enumerate(self.vary) if v.values is not None]
        for where, value in values:
            problem = toml_problem(value)
            if problem:
                raise KeyedValueError(where, problem)
        sizes: dict[str, tuple[int, int]] = {}
        for i, g in enumerate(self.grid):
            if g.group is None:
                continue
            n = g.size
            if g.group in sizes and sizes[g.group][1] != n:
                j, m = sizes[g.group]
                raise KeyedValueError(f"grid[{i}]", f"group '{g.group}' zips axes of equal length: grid[{j}] "
                                                    f"has {m} values, this one {n}")
            sizes.setdefault(g.group, (i, n))
        total = total_runs(self)
        if total > MAX_RUNS:
            shape = " x ".join(str(n) for n in [self.n_runs or 1] + _group_sizes(self.grid))
            raise KeyedValueError("n_runs" if not self.grid else "grid",
                                  f"{total:,} runs ({shape}: draws x grid points) exceed the limit of "
                                  f"{MAX_RUNS:,} runs per sweep; split it into smaller sweeps")
        return self


# ----------------------------------------------------------------------------------------------
# The loaded sweep


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """A loaded sweep: the spec, the base scenario data and where they came from.

    ``base_data`` is the raw base scenario (before the ``[set]`` overrides); ``base_ref`` is
    what ``quadsim fly`` takes to fly it (an absolute path or a built-in name);
    ``closed_loop`` is true when the base has a ``[controller]`` table.
    """

    spec: SweepSpec
    source: str
    base_ref: str
    base_data: dict[str, Any] = field(repr=False)
    base_folder: str | None
    closed_loop: bool

    @property
    def varied_keys(self) -> tuple[str, ...]:
        """Key paths varied per run (grid axes, then random variables): the dataset columns."""
        return tuple(g.key for g in self.spec.grid) + tuple(v.key for v in self.spec.vary)

    @property
    def n_draws(self) -> int:
        """Random draws per grid point."""
        return self.spec.n_runs or 1

    @property
    def grid_points(self) -> list[dict[str, Any]]:
        """Every grid point as ``{key: value}`` (groups zipped, then crossed, first axis slowest)."""
        return [self.grid_point(g) for g in range(math.prod(_group_sizes(self.spec.grid)))] if self.spec.grid else []

    def grid_point(self, index: int) -> dict[str, Any]:
        """Grid point ``index`` of :attr:`grid_points`, computed alone (mixed radix, the last group fastest)."""
        merged: dict[str, Any] = {}
        for keys, columns in reversed(self._groups):
            index, k = divmod(index, len(columns[0]))
            merged.update(zip(keys, (c[k] for c in columns)))
        return {g.key: merged[g.key] for g in self.spec.grid}

    @functools.cached_property
    def _groups(self) -> list[tuple[tuple[str, ...], list[list[Any]]]]:
        """The grid's groups in order of first appearance: (their keys, each key's values)."""
        groups: dict[str, list[GridSpec]] = {}
        for i, g in enumerate(self.spec.grid):
            groups.setdefault(g.group if g.group is not None else f"\0{i}", []).append(g)
        return [(tuple(m.key for m in members), [m.points() for m in members]) for members in groups.values()]

    @property
    def n_total(self) -> int:
        """Number of runs."""
        return total_runs(self.spec)

    @property
    def fixed_overrides(self) -> tuple[str, ...]:
        """``[set]`` as ``key=value`` override strings (applied to every run, before the varied keys)."""
        return tuple(f"{k}={toml_literal(v)}" for k, v in self.spec.set.items())

    def hash(self) -> str:
        """SHA-256 (16 hex digits) of the spec, the base scenario data and the quadsim version."""
        from quadsim._version import __version__

        blob = json.dumps({"spec": self.spec.model_dump(mode="json"), "base": self.base_data,
                           "version": __version__}, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def to_json(self) -> dict[str, Any]:
        """What ``sweep.json`` stores to rebuild the sweep (see :func:`sweep_from_json`)."""
        return {"spec": self.spec.model_dump(mode="json", exclude_none=True), "source": self.source,
                "base_ref": self.base_ref, "base_data": self.base_data, "base_folder": self.base_folder,
                "closed_loop": self.closed_loop}


def _group_sizes(grid: list[GridSpec]) -> list[int]:
    sizes: dict[str, int] = {}
    for i, g in enumerate(grid):
        sizes.setdefault(g.group if g.group is not None else f"\0{i}", g.size)
    return list(sizes.values())


def total_runs(spec: SweepSpec) -> int:
    """Runs of a sweep: the draws per grid point times the grid points (the product of the group sizes)."""
    return math.prod(_group_sizes(spec.grid), start=spec.n_runs or 1)


def run_seed(root_seed: int, run_id: int) -> int:
    """The 63-bit seed of run ``run_id``: from ``SeedSequence(root_seed, spawn_key=(run_id,))`` only."""
    ss = np.random.SeedSequence(root_seed, spawn_key=(run_id,))
    return int(ss.generate_state(1, np.uint64)[0]) & SEED_MASK


def run_values(sweep: Sweep, run_id: int, points: list[dict[str, Any]] | None = None) -> tuple[int, dict[str, Any]]:
    """``(seed, {key: value})`` of one run: its grid point, then its random draws (in ``[[vary]]`` order)."""
    if not 0 <= run_id < sweep.n_total:
        raise ValueError(f"run_id {run_id} outside 0..{sweep.n_total - 1}")
    g, _ = divmod(run_id, sweep.n_draws)
    seed = run_seed(sweep.spec.seed, run_id)
    values = dict(points[g]) if points else sweep.grid_point(g) if sweep.spec.grid else {}
    if sweep.spec.vary:
        rng = np.random.default_rng(seed)
        for v in sweep.spec.vary:
            values[v.key] = v.draw(rng)
    return seed, values


def run_overrides(sweep: Sweep, values: dict[str, Any], seed: int) -> tuple[str, ...]:
    """Every ``key=value`` override of a run: exactly the ``quadsim fly --set`` items.

    ``[set]`` first, then the varied keys, then ``seed=<the run's seed>`` (the scenario's seed of
    its random streams: turbulence, sensor noise) unless the sweep sets or varies ``seed`` itself.
    """
    items = sweep.fixed_overrides + tuple(f"{k}={toml_literal(values[k])}" for k in sweep.varied_keys)
    if sweeps_scenario_seed(sweep):
        items += (f"seed={int(seed)}",)
    return items


def sweeps_scenario_seed(sweep: Sweep) -> bool:
    """True when each run sets the scenario's ``seed`` key to its run seed."""
    return SCENARIO_SEED_KEY not in sweep.spec.set and SCENARIO_SEED_KEY not in sweep.varied_keys


def fly_command(sweep: Sweep, values: dict[str, Any], seed: int) -> list[str]:
    """``quadsim fly BASE --set KEY=VALUE ...`` reproducing one run (as an argument list)."""
    args = ["quadsim", "fly", sweep.base_ref]
    for item in run_overrides(sweep, values, seed):
        args += ["--set", item]
    return args


def fly_command_line(sweep: Sweep, values: dict[str, Any], seed: int) -> str:
    """:func:`fly_command` as one shell command line, every argument quoted (``shlex.join``)."""
    return shlex.join(fly_command(sweep, values, seed))


def fly_template(sweep: Sweep) -> str:
    """The shell command line of any run: the ``[set]`` items, then ``KEY={KEY}`` per varied key.

    Every argument is quoted for a POSIX shell (``shlex.quote``), so a list value or a string
    such as ``$(...)`` reaches ``quadsim fly`` unchanged; a ``{KEY}`` placeholder stands inside
    its quoted argument. :func:`fly_command_line` gives the finished line of one row.
    """
    args = ["quadsim", "fly", sweep.base_ref] + [a for item in sweep.fixed_overrides for a in ("--set", item)]
    args += [a for k in sweep.varied_keys for a in ("--set", f"{k}={{{k}}}")]
    if sweeps_scenario_seed(sweep):
        args += ["--set", "seed={seed}"]
    return shlex.join(args)


def toml_literal(value: Any) -> str:
    """A value as a TOML literal that parses back to the same value (floats: shortest round trip)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        text = repr(x)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_literal(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


# ----------------------------------------------------------------------------------------------
# Loading


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; the base scenario and every varied key are checked too.

    Raises
    ------
    SweepError
        Naming the offending key (``vary[0].distribution``, ``base``, ...) and the reason.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(str(path), f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SweepError(str(path), "not a UTF-8 text file; a sweep is a TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(str(path), f"invalid TOML: {' '.join(str(exc).split())}") from None
    spec = spec_from_data(data)
    base_ref, base_data, folder = _read_base(spec.base, path.resolve().parent)
    sweep = Sweep(spec=spec, source=str(path.resolve()), base_ref=base_ref, base_data=base_data,
                  base_folder=folder, closed_loop="controller" in base_data)
    check_keys(sweep)
    return sweep


def sweep_from_json(data: dict[str, Any]) -> Sweep:
    """Rebuild a :class:`Sweep` from :meth:`Sweep.to_json` (what ``OUT/sweep.json`` holds)."""
    return Sweep(spec=spec_from_data(data["spec"]), source=data["source"], base_ref=data["base_ref"],
                 base_data=data["base_data"], base_folder=data["base_folder"], closed_loop=data["closed_loop"])


def spec_from_data(data: dict[str, Any]) -> SweepSpec:
    """Validate raw sweep data (pydantic strict; unknown keys are errors with a suggestion)."""
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise error_from_validation(exc, SweepSpec, _reason, error=SweepError, empty="sweep",
                                    fold_case=False) from None


def _read_base(base: str, folder: Path) -> tuple[str, dict[str, Any], str | None]:
    """``(what quadsim fly takes, raw scenario data, folder of its relative files)`` of ``base``.

    ``reference.file`` is made absolute (relative to the base's folder), so runs need no folder.
    """
    path = Path(base) if Path(base).is_absolute() else folder / base
    try:
        if path.is_file():
            return str(path.resolve()), resolve_files(read_scenario_data(path), path.resolve().parent), \
                str(path.resolve().parent)
        if base in builtin_names():
            folder_b = builtin_folder()
            return base, resolve_files(read_scenario_data(base), folder_b), str(folder_b)
    except ScenarioError as exc:
        raise SweepError("base", str(exc)) from None
    raise SweepError("base", f"'{base}': no such file (relative to {folder}) or built-in scenario"
                             f"{suggest(base, builtin_names(), fold_case=False)}")


def load_run(sweep: Sweep, overrides: Sequence[str]) -> Scenario:
    """The :class:`~quadsim.io.scenario.Scenario` of the sweep's base with ``overrides`` applied.

    The same loader as ``quadsim fly BASE --set ...``: raises :class:`ScenarioError`.
    """
    return load_scenario(sweep.base_data, list(overrides))


def check_keys(sweep: Sweep) -> None:
    """The base with ``[set]`` must be valid, and each varied key must name a scenario key.

    A value that makes a run invalid is not an error here (that run becomes an ``invalid`` row);
    a key that does not exist, or an index out of range, is.
    """
    try:
        load_run(sweep, sweep.fixed_overrides)
    except ScenarioError as exc:
        where = f"set.\"{exc.key}\"" if exc.key in sweep.spec.set else "base"
        raise SweepError(where, f"{exc} (in {sweep.base_ref})") from None
    probes = [(f"grid[{i}].key", g.key, g.points()[0]) for i, g in enumerate(sweep.spec.grid)]
    for i, v in enumerate(sweep.spec.vary):
        probe = v.values[0] if v.values is not None else (v.mean if v.mean is not None else v.low)
        probes.append((f"vary[{i}].key", v.key, probe))
    for where, key, value in probes:
        try:
            load_run(sweep, sweep.fixed_overrides + (f"{key}={toml_literal(value)}",))
        except ScenarioError as exc:
            structural = exc.key == key and any(s in exc.reason for s in _STRUCTURAL)
            if structural or exc.reason.startswith("unknown key"):
                hint = ""
                if "is not set" in exc.reason:
                    hint = f"; give the whole list in [set] first, e.g. \"{key.rsplit('[', 1)[0]}\" = [...]"
                raise SweepError(where, f"'{key}': {exc.reason}{hint}" if structural else
                                 f"'{key}': {exc.key}: {exc.reason}") from None
            # any other error is a bad value: such runs become "invalid" rows


#: Reasons of :func:`quadsim.io.overrides.set_key` that mean the key path itself is wrong.
_STRUCTURAL = ("out of range", "cannot be indexed", "has no key", "has no entry", "not a key path", "missing key")


# ----------------------------------------------------------------------------------------------
# Errors: the scenario's machinery (quadsim.io.errors), with the sweep's wording of value errors


def _reason(err: dict[str, Any], loc: list[Any]) -> str:
    """A sweep's value errors: the choices of ``distribution``, else pydantic's words and the value given."""
    given = err.get("input")
    if err["type"] == "literal_error":
        options = list(DISTRIBUTION_PARAMS) if loc[-1] == "distribution" else []
        hint = suggest(given, options, fold_case=False) if isinstance(given, str) else ""
        return f"expected one of {', '.join(options) or err['msg']}, got {given!r}{hint}"
    msg = err["msg"]
    return f"{msg[0].lower()}{msg[1:]}, got {_show(given)}"


def _show(value: Any) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."
