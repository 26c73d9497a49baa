"""Sweeps: Monte Carlo and parameter studies of scenarios on Dask (one Parquet row per run).

Public API::

    from quadsim.sweep import load_sweep, run_sweep, run_group
    sweep = load_sweep("mc.toml")
    outcome = run_sweep(sweep, "out/mc", workers=2)      # OUT/runs.parquet, summary.json, figures/

Dask is imported only when a sweep runs (``dask[distributed]``).
"""

from __future__ import annotations

from quadsim.sweep.montecarlo import Run, SweepTask, prepare, run_group, run_one, run_task
from quadsim.sweep.runner import SweepOutcome, run_sweep
from quadsim.sweep.spec import (Sweep, SweepError, SweepSpec, fly_command, fly_command_line, fly_template, load_sweep,
                                run_seed, run_values)

__all__ = ["Run", "Sweep", "SweepError", "SweepOutcome", "SweepSpec", "SweepTask", "fly_command", "fly_command_line",
           "fly_template", "load_sweep", "prepare", "run_group", "run_one", "run_seed", "run_sweep", "run_task",
           "run_values"]
