"""Paths of the real logs in ``../shared/data`` (beside the repository); tests skip where absent.

``QUADSIM_SHARED_DATA`` overrides the folder (for a checkout that does not sit beside shared/).
The files are read in place and never copied into the repository.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

DATA = Path(os.environ.get("QUADSIM_SHARED_DATA", Path(__file__).parents[2] / ".." / "shared" / "data"))
CF_DIR = DATA / "crazyflie21-brushed"
ULOG_DIR = DATA / "px4-ulog"
CF_FLIGHTS = ("jana00", "jana02", "jana03", "jana05", "jana06")
FIGURE_EIGHT = ("jana00", "jana02", "jana03")


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"real flight data not found at {path.resolve()} (shared/data beside the repository, "
                    "or set QUADSIM_SHARED_DATA)")
    return path


@pytest.fixture
def cf_log():
    """``cf_log("jana00")`` -> path of that Crazyflie log (skips when the shared data is absent)."""
    return lambda name: _need(CF_DIR / name)


@pytest.fixture
def ulog_file():
    """``ulog_file("sample.ulg")`` -> path of that PX4 sample log (skips when absent)."""
    return lambda name: _need(ULOG_DIR / name)
