"""rotorlab — a Python lab for N-rotor vehicles.

The small top-level API::

    import rotorlab as rl
    scn = rl.load_scenario("beuchat-step")
    res = rl.simulate(scn)            # one SimulationResult
    res.dataset                        # xarray.Dataset with units
    rl.metrics(res)                    # {"status": ..., "metrics": {...}}
    rl.run_scenario("beuchat-course", "out/")  # any scenario (run, comparison, campaign)
                                               # into its folder, as `rotorlab run` does
"""

from __future__ import annotations

from typing import Any

from rotorlab._version import __version__

_LAZY = {
    "load_vehicle": ("rotorlab.vehicles.model", "load_vehicle"),
    "Vehicle": ("rotorlab.vehicles.model", "Vehicle"),
    "load_scenario": ("rotorlab.experiments.scenario", "load_scenario"),
    "Scenario": ("rotorlab.experiments.scenario", "Scenario"),
    "scenario_from_dict": ("rotorlab.experiments.scenario", "scenario_from_dict"),
    "simulate": ("rotorlab.experiments.runner", "simulate"),
    "run_scenario": ("rotorlab.api", "run_scenario"),
    "World": ("rotorlab.world", "World"),
    "load_result": ("rotorlab.sim.result", "load_result"),
    "SimulationResult": ("rotorlab.sim.result", "SimulationResult"),
    "Status": ("rotorlab.status", "Status"),
    "metrics": ("rotorlab.experiments.metrics", "summary"),
    "hover_thrusts": ("rotorlab.actuators.allocation", "hover_thrusts"),
}

__all__ = [*_LAZY, "__version__"]


def __getattr__(name: str) -> Any:
    """Import the public API lazily, so ``rotorlab --help`` starts fast."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'rotorlab' has no attribute {name!r}") from None
    import importlib

    return getattr(importlib.import_module(module), attr)
