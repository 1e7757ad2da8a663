"""neurospike itself, called as a user calls it (``ns.simulate``)."""

from __future__ import annotations

import numpy as np

from .problems import Spikes


def neurospike_model(A, B, C, pairs) -> tuple:
    """The plant and pairs as neurospike objects (built once per problem, like the peers' ClosedLoop)."""
    import neurospike as ns

    plant = ns.Plant(A, B, C)
    npairs = [ns.NeuronPair(p["alpha"], p["mu"], p["delta"], output=p["output"], input=p["input"]) for p in pairs]
    return plant, npairs


def simulate_neurospike(A, B, C, pairs, x0, t_end, *, xi0=None, model: tuple | None = None) -> Spikes:
    import neurospike as ns

    plant, npairs = model or neurospike_model(A, B, C, pairs)
    res = ns.simulate(plant, npairs, t_end, x0, initial_potentials=xi0)
    return Spikes(np.asarray(res.spikes.time, dtype=float), np.asarray(res.spikes.pair, dtype=int),
                  np.asarray(res.spikes.neuron, dtype=int))
