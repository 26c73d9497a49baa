"""Real flight logs as one typed table (see :class:`FlightData` and ``docs/flightlog.md``)."""

from quadsim.flightlog.crazyflie import read_crazyflie_sd
from quadsim.flightlog.data import FlightData
from quadsim.flightlog.errors import FlightLogError, FlightLogWarning

__all__ = ["FlightData", "FlightLogError", "FlightLogWarning", "read_crazyflie_sd"]
