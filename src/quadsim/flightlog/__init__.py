"""Real flight logs as one typed table, SI units, world NED / body FRD (``docs/flightlog.md``).

    from quadsim.flightlog import read_flight
    fd = read_flight("jana00")            # Crazyflie SD log, PX4 .ulg or CSV layout
    fd.channels(), fd.t, fd.f_B, fd.omega, fd.window(2.0, 4.0), fd.to_pandas()
"""

from quadsim.flightlog.crazyflie import read_crazyflie_sd
from quadsim.flightlog.csvlog import read_csv, write_csv
from quadsim.flightlog.data import FlightData
from quadsim.flightlog.errors import FlightLogError, FlightLogWarning
from quadsim.flightlog.read import log_format, read_flight
from quadsim.flightlog.ulog import read_ulog

__all__ = ["FlightData", "FlightLogError", "FlightLogWarning", "log_format", "read_crazyflie_sd",
           "read_csv", "read_flight", "read_ulog", "write_csv"]
