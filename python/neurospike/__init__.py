"""neurospike: exact event-timing simulation of neuromorphic (spiking) control of LTI plants.

A neuron pair integrates the positive and negative parts of a plant output with leaky
integrate-and-fire dynamics; when a potential reaches its threshold the neuron resets and
kicks the plant state by a fixed amplitude along an input direction. Between spikes the plant
runs open loop. neurospike computes these hybrid arcs with flows in closed form and every event
located to machine precision.

>>> import control as ct, neurospike as ns
>>> plant = ct.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]])
>>> res = ns.simulate(plant, [ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)], t_final=20.0,
...                   initial_state=[20.0])
>>> res.termination.name
'T_FINAL'

This module only re-exports; ARCHITECTURE.md says where each name lives. ``ns.sweep`` is the
module :mod:`neurospike.sweep`, which runs a sweep when called.
"""

import importlib
from typing import TYPE_CHECKING, Any

from .version import __version__

# Where each public name lives. Nothing is imported until a name is first used (PEP 562), so that
# `import neurospike` and `neurospike --version` cost nothing: the engine, numpy, python-control,
# matplotlib, Rerun and pandas load with the first name that needs them.
_LAZY = {
    "HybridArc": ".result", "SimulationResult": ".result", "SpikeTrain": ".result", "TimeResponse": ".result",
    "Termination": ".engine",
    "ScenarioError": ".errors",
    "NeuronPair": ".neurons",
    "Plant": ".plant", "as_plant": ".plant",
    "Scenario": ".scenarios", "load_scenario": ".scenarios",
    "PiecewiseLinear": ".signals",
    "Simulator": ".simulation", "simulate": ".simulation",
    "load": ".storage", "save": ".storage",
    "certify": ".theory", "guarantee": ".theory", "guarantee_for": ".theory",
    "design": ".budget", "rate_design": ".budget", "tradeoff": ".budget", "RateDesign": ".budget",
    "RerunStreamer": ".viz", "log_to_rerun": ".viz", "plot_run": ".viz", "plot_tradeoff": ".viz",
    "SweepBase": ".sweep",
}
_SUBMODULES = ("theory", "sweep", "viz", "budget")

if TYPE_CHECKING:
    from . import budget, sweep, theory, viz
    from .budget import RateDesign, design, rate_design, tradeoff
    from .engine import Termination
    from .errors import ScenarioError
    from .neurons import NeuronPair
    from .plant import Plant, as_plant
    from .result import HybridArc, SimulationResult, SpikeTrain, TimeResponse
    from .scenarios import Scenario, load_scenario
    from .signals import PiecewiseLinear
    from .simulation import Simulator, simulate
    from .storage import load, save
    from .sweep import SweepBase
    from .theory import certify, guarantee, guarantee_for
    from .viz import RerunStreamer, log_to_rerun, plot_run, plot_tradeoff


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "HybridArc",
    "RerunStreamer",
    "Scenario",
    "ScenarioError",
    "NeuronPair",
    "PiecewiseLinear",
    "Plant",
    "RateDesign",
    "SimulationResult",
    "SweepBase",
    "Simulator",
    "SpikeTrain",
    "Termination",
    "TimeResponse",
    "as_plant",
    "certify",
    "design",
    "guarantee",
    "guarantee_for",
    "load",
    "load_scenario",
    "log_to_rerun",
    "plot_run",
    "plot_tradeoff",
    "rate_design",
    "save",
    "simulate",
    "sweep",
    "theory",
    "tradeoff",
    "budget",
]
