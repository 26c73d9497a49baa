"""quadsim: modeling, simulation, linearization and control design of quadrotors and multirotors.

Public API::

    import quadsim
    scenario = quadsim.load_scenario("medke-6")          # a built-in name or a TOML path
    result = quadsim.simulate(scenario)                  # a typed SimResult
    result["x"], result.to_pandas()
    quadsim.write_results(result, "out/medke-6")         # trajectory, summary (figures: quadsim.viz)
    again = quadsim.read_results("out/medke-6")          # the same SimResult back from the files

Names are imported on first use, so that ``import quadsim`` (and every CLI start) stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from quadsim._version import __version__

#: Public name -> (module, attribute): the documented workflows, so docs never name internal files.
_EXPORTS = {
    # scenarios
    "Scenario": ("quadsim.io.scenario", "Scenario"),
    "ScenarioError": ("quadsim.io.errors", "ScenarioError"),
    "builtin_names": ("quadsim.io.scenario", "builtin_names"),
    "load_scenario": ("quadsim.io.scenario", "load_scenario"),
    # assembling and flying
    "Setup": ("quadsim.sim.setup", "Setup"),
    "assemble": ("quadsim.assemble", "assemble"),
    "vehicle_params": ("quadsim.assemble.plant", "build_params"),
    "fly": ("quadsim.sim.fly", "fly"),
    "simulate": ("quadsim.run", "simulate"),
    "simulate_batch": ("quadsim.run", "simulate_batch"),
    "simulate_closed_batch": ("quadsim.run", "simulate_closed_batch"),
    # stepping (quadsim.gym.simulators: the scenario constructors; Gymnasium not needed)
    "Simulator": ("quadsim.gym.simulators", "Simulator"),
    "BatchSimulator": ("quadsim.gym.simulators", "BatchSimulator"),
    # results
    "RunStatus": ("quadsim.integrate.status", "RunStatus"),
    "SimResult": ("quadsim.sim.result", "SimResult"),
    "BatchResult": ("quadsim.sim.batch", "BatchResult"),
    "ClosedBatchResult": ("quadsim.sim.closed_batch", "ClosedBatchResult"),
    "closed_loop_violations": ("quadsim.sim.metrics", "closed_loop_violations"),
    "read_results": ("quadsim.io.results", "read_results"),
    "write_results": ("quadsim.io.results", "write_results"),
    # control
    "Controller": ("quadsim.control", "Controller"),
    "BuiltinController": ("quadsim.control", "BuiltinController"),
    # analysis
    "TrimCondition": ("quadsim.analysis.trim", "TrimCondition"),
    "OperatingPoint": ("quadsim.analysis.trim", "OperatingPoint"),
    "trim": ("quadsim.analysis.trim", "trim"),
    "hover": ("quadsim.analysis.trim", "hover"),
    "LinearModel": ("quadsim.analysis.linearize", "LinearModel"),
    "linearize": ("quadsim.analysis.linearize", "linearize"),
    "TransferFunction": ("quadsim.analysis.transfer", "TransferFunction"),
    "transfer_function": ("quadsim.analysis.transfer", "transfer_function"),
}

if TYPE_CHECKING:  # the same names for type checkers and IDEs; at run time they load on first use
    from quadsim.analysis.linearize import LinearModel, linearize
    from quadsim.analysis.transfer import TransferFunction, transfer_function
    from quadsim.analysis.trim import OperatingPoint, TrimCondition, hover, trim
    from quadsim.assemble import assemble
    from quadsim.assemble.plant import build_params as vehicle_params
    from quadsim.control import BuiltinController, Controller
    from quadsim.gym.simulators import BatchSimulator, Simulator
    from quadsim.integrate.status import RunStatus
    from quadsim.io.errors import ScenarioError
    from quadsim.io.results import read_results, write_results
    from quadsim.io.scenario import Scenario, builtin_names, load_scenario
    from quadsim.run import simulate, simulate_batch, simulate_closed_batch
    from quadsim.sim.batch import BatchResult
    from quadsim.sim.closed_batch import ClosedBatchResult
    from quadsim.sim.fly import fly
    from quadsim.sim.metrics import closed_loop_violations
    from quadsim.sim.result import SimResult
    from quadsim.sim.setup import Setup

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module, attr = _EXPORTS[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quadsim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
