"""The README's calls, for mypy to check against the package's annotations and the stubs of
neurospike_cpp (tools/test.sh runs mypy on this file and on python/neurospike). Not run."""

from __future__ import annotations

import numpy as np

import neurospike as ns
import neurospike_cpp
from neurospike.sweep import sweep

plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
pair = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
asym = ns.NeuronPair(alpha=(0.3, 0.5), mu=(0.2, 0.5), delta=(0.1, 0.2), output=0, input=0)
noise = ns.PiecewiseLinear.uniform_random(t_final=20, step=0.01, amplitude=0.1, seed=1)
res: ns.SimulationResult = ns.simulate(plant, [pair], t_final=20.0, initial_state=[20.0], noise=noise)
times: np.ndarray = res.spikes.time
term: ns.Termination = res.termination
spikes: int = res.metrics["spikes"]
bound: float = res.summary(window_start=10.0)["ultimate_bound"]
arc: ns.HybridArc = res.hybrid_arc()
resp: ns.TimeResponse = res.sample(np.linspace(0.0, 20.0, 11))
g = ns.guarantee(1.0, 0.5, 0.5, 0.1, 0.5)
holds: bool = g.holds
cert = ns.certify(res, ns.guarantee_for(plant, [pair], x0=20.0))
base = ns.SweepBase(plant, pair, initial_state=[20.0], t_final=20.0)
df = sweep(base, {"delta": [0.05, 0.1]})
system = neurospike_cpp.System(A=plant.A, B=plant.B, C=plant.C,
                               pairs=[neurospike_cpp.NeuronPair(alpha=(0.5, 0.5), mu=(0.5, 0.5), delta=(0.1, 0.1))])
metrics: neurospike_cpp.Metrics = neurospike_cpp.Simulator(system, np.array([20.0]), np.zeros((1, 2)), t_final=1.0,
                                                           max_jumps=100).metrics

# the README's sweeps of a million rows, and on Dask
written = sweep(base, {"delta": [0.05, 0.1]}, out="million.parquet", progress=True)
remote = sweep(base, {"delta": [0.05, 0.1]}, client="tcp://host:8786")
rate: float = res.summary()["spike_rate"]
budget: ns.RateDesign = ns.rate_design(plant, 0.5, initial_state=[20.0], t_final=20.0)
certified_rate: float = ns.theory.rate_bound(budget.bound, budget.window).total_window
curve = ns.tradeoff(plant, [0.5, 1.0], initial_state=[20.0])
rates_df = sweep(base, {"delta": [0.05, 0.1]}, spike_rates=True)
