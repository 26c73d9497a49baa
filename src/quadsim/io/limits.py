"""Limits that bound what an input may cost: the size of a run, of the files read, of lists and strings.

A run keeps its whole state log and trajectory table in memory and writes them as CSV and Parquet,
so its memory and files grow with the rows ``duration / dt + 1``. :func:`run_size` estimates both
before the run starts, and :func:`check_run_size` refuses a scenario whose estimate is above
:func:`memory_limit` (4 GiB, or ``QUADSIM_MAX_MEMORY_GB``), naming ``simulation.duration`` and
``simulation.dt`` and the estimate. The estimate counts, per row, 8 bytes for every column of

* the state log (the integrator's states, twice for the adaptive solvers; closed loop: also the
  reference, rotor speeds and saturation it logs),
* the trajectory table three times (the table, its Arrow copy for the files, and the columns
  the figures and metrics derive),
* the sensor tables (rows at their own rates), twice;

and for the files about 19 characters per CSV value and 8 bytes per Parquet value. Measured
against it (``quadsim fly p000-hover --set simulation.duration=1000``, 1e6 rows x 24 columns):
582 MB of peak memory above the interpreter's (estimate 680 MB), 456 MB of CSV and 135 MB of
Parquet (estimate 456 MB and 192 MB); a figure-8 closed loop, 1e6 x 28: 785 MB (estimate 848 MB).

The same limits bound what a scenario may hold: :data:`MAX_ROTORS` rotors, :data:`MAX_TABLE_ROWS`
rows in a table, :data:`MAX_WAYPOINTS` minimum-snap waypoints (a dense solve), :data:`MAX_NAME`
characters in ``name``. Input files are read through :func:`quadsim._inputs.read_input_bytes`
(regular files only, of at most :data:`MAX_SCENARIO_BYTES` for TOML).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from quadsim._inputs import size_text as gib
from quadsim.io.errors import KeyedValueError

#: Largest scenario or preset file [bytes] (a TOML file expands about tenfold in memory when parsed).
MAX_SCENARIO_BYTES = 8 * 2**20
#: Default limit on the estimated memory of one run [bytes]; ``QUADSIM_MAX_MEMORY_GB`` changes it.
MEMORY_LIMIT = 4 * 2**30
MEMORY_ENV = "QUADSIM_MAX_MEMORY_GB"
#: Most rotors of a vehicle (``[[vehicle.rotors]]``, ``vehicle.spin``).
MAX_ROTORS = 64
#: Most waypoints of a minimum-snap reference: its time allocation repeats a dense solve whose cost
#: grows about as the cube (measured with ``speed``: 20 waypoints 6 s, 50 in 20 s, 100 in 180 s).
MAX_WAYPOINTS = 50
#: Most rows of a table in a scenario (``input.times``, reference waypoints and steps, wind steps, ...).
MAX_TABLE_ROWS = 100_000
#: Longest text value of a scenario (``name``, ``description``) [characters].
MAX_TEXT = 200
#: Longest ``name`` of a scenario [characters] (it names the output folder and titles figures).
MAX_NAME = 80

_CSV_CHARS = 19  # mean characters of a shortest round-trip float64 plus its separator (measured)
_STATE_LOG = 13  # states of the quaternion form (the larger of the two attitude forms)
_STATE_COLUMNS = 20  # trajectory columns before the rotor speeds (quadsim.sim.result.STATE_COLUMNS)
_SENSOR_COLUMNS = {"imu": 7, "mocap": 11}
ADAPTIVE = ("RK45", "DOP853", "LSODA")


@dataclass(frozen=True)
class RunSize:
    """What a run will need: trajectory rows and columns, peak memory and file sizes [bytes]."""

    rows: int
    columns: int
    memory: int
    files: int


def run_size(s: Any) -> RunSize:
    """The estimate for a :class:`~quadsim.io.scenario.Scenario` (see the module text)."""
    sim = s.simulation
    rows = int(sim.duration / sim.dt) + 1
    n = s.n_rotors
    motors = s.motors is not None and s.motors.dynamics
    log = _STATE_LOG + (n if motors else 0)
    columns = _STATE_COLUMNS + n
    if s.closed_loop:
        log += 4 + n + 1 + (n if motors else 0)  # reference, rotor speeds, saturation, commanded speeds
        columns += 4
    elif sim.integrator in ADAPTIVE:
        log *= 2  # solve_ivp's output and its transposed copy
    memory = 8 * rows * (log + 3 * columns)
    files = rows * columns * (_CSV_CHARS + 8)
    sensors = s.sensors
    for name, cols in _SENSOR_COLUMNS.items():
        table = getattr(sensors, name, None) if sensors is not None else None
        if table is not None:
            n_rows = int(sim.duration * table.rate_hz) + 1
            memory += 2 * 8 * n_rows * cols
            files += n_rows * cols * _CSV_CHARS
    return RunSize(rows=rows, columns=columns, memory=memory, files=files)


def memory_limit() -> int:
    """The limit on a run's estimated memory [bytes]: ``QUADSIM_MAX_MEMORY_GB`` (GiB) or 4 GiB."""
    text = os.environ.get(MEMORY_ENV, "").strip()
    if not text:
        return MEMORY_LIMIT
    try:
        gb = float(text)
    except ValueError:
        raise KeyedValueError(MEMORY_ENV, f"expected a number of GiB, got {text!r}") from None
    if not gb > 0 or gb == float("inf"):
        raise KeyedValueError(MEMORY_ENV, f"must be a positive number of GiB, got {text!r}")
    return int(gb * 2**30)


def check_run_size(s: Any) -> None:
    """Refuse a scenario whose estimated memory (:func:`run_size`) is above :func:`memory_limit`."""
    size = run_size(s)
    limit = memory_limit()
    if size.memory <= limit:
        return
    sim = s.simulation
    raise KeyedValueError("simulation.duration",
                          f"{sim.duration:g} s at simulation.dt = {sim.dt:g} s is {size.rows:,} rows x "
                          f"{size.columns} columns: about {gib(size.memory)} of memory and {gib(size.files)} of "
                          f"files, above the limit of {gib(limit)} (shorten simulation.duration, raise "
                          f"simulation.dt, or set {MEMORY_ENV})")
