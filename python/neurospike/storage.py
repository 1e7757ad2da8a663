"""Saving a run to a file and loading it back, exactly: ``ns.save(result, path)``, ``ns.load(path)``.

The file is a NumPy ``.npz`` archive (``numpy.load`` reads it without neurospike), version 1:

==========================  ==================================================================
array                       content
==========================  ==================================================================
``header``                  JSON text: ``format`` ("neurospike-run"), ``version`` (1),
                            ``termination`` (its name), ``t_final``, ``t_end``, ``metrics``
                            (the engine's figures, in ``Metrics`` field order), ``flow`` (the
                            flow method the run took, "taylor", "modal" or "block"; a file without it
                            loads with the method ``flow="auto"`` takes for its plant) and,
                            for each signal, its ``after`` rule; ``names``: the plant's state,
                            input and output names that were given (``Plant.named()``)
``A``, ``B``, ``C``         the plant
``alpha``, ``mu``,          (K, 2) each: the pairs' parameters, neuron 1 then neuron 2
``delta``
``output``, ``input``       (K,) each: the row of C and the column of B of each pair
``initial_state``, ...      ``initial_state``, ``final_state`` (n,); ``initial_potentials``,
                            ``final_potentials`` (K, 2)
``spike_time``,             (N,) each: the spikes, with ``spike_z`` (N, dim), the engine's
``spike_pair``,             augmented state ``[x; xi; c]`` just before each jump
``spike_neuron``,
``spike_jump``
``segment_time``,           the flow segments (runs recorded with ``record_events=True``):
``segment_z``,              start times, augmented states and signs of the watched outputs,
``segment_sign``            from which every value of the arc is recomputed exactly
``disturbance_times``,      the signals and ``disturbance_matrix``, when the run had them
``disturbance_values``,
``noise_times``,
``noise_values``
==========================  ==================================================================

Every number is stored in binary, so a loaded run equals the saved one bit for bit: its spikes,
states, metrics and samples (``sample`` recomputes them from the same segments).
"""

from __future__ import annotations

import contextlib
import json
import os
from typing import Any

import numpy as np

from .engine import FlowRecord, SpikeLog, Termination, auto_flow, build_system, metrics_from_state
from .errors import InvalidInputError, InvalidTypeError
from .neurons import NeuronPair
from .plant import Plant
from .result import SimulationResult, SpikeTrain
from .signals import PiecewiseLinear

__all__ = ["save", "load", "FORMAT", "VERSION"]

FORMAT, VERSION = "neurospike-run", 1


def save(result: SimulationResult, path: str | os.PathLike) -> None:
    """Write ``result`` to ``path`` (``.npz``; see the module documentation for the layout).

    Raises
    ------
    TypeError
        If ``result`` is not a :class:`~neurospike.SimulationResult`.
    """
    if not isinstance(result, SimulationResult):
        raise InvalidTypeError(f"save() takes a SimulationResult, got {type(result).__name__}")
    pairs = result.pairs
    header: dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "termination": result.termination.name,
        "t_final": float(result.t_final), "t_end": float(result.t_end),
        "metrics": list(result.metrics.__getstate__()), "recorded": result.recorded,
        "names": {k: list(v) for k, v in result.plant.named().items()},  # the plant's state/input/output names
        "flow": result.flow if result.flow_record is None else result.flow_record.flow,
    }
    time, pair, neuron, jump, z, _, _ = result.spikes.engine_log.__getstate__()
    arrays: dict[str, np.ndarray] = {
        "A": result.plant.A, "B": result.plant.B, "C": result.plant.C,
        "alpha": np.array([p.alpha for p in pairs], float).reshape(len(pairs), 2),
        "mu": np.array([p.mu for p in pairs], float).reshape(len(pairs), 2),
        "delta": np.array([p.delta for p in pairs], float).reshape(len(pairs), 2),
        "output": np.array([p.output for p in pairs], np.int64),
        "input": np.array([p.input for p in pairs], np.int64),
        "initial_state": result.initial_state, "final_state": result.final_state,
        "initial_potentials": result.initial_potentials, "final_potentials": result.final_potentials,
        "spike_time": time, "spike_pair": pair, "spike_neuron": neuron, "spike_jump": jump, "spike_z": z,
    }
    if result.flow_record is not None:
        _, seg_t, seg_z, seg_s, _ = result.flow_record.__getstate__()
        arrays.update(segment_time=seg_t, segment_z=seg_z, segment_sign=seg_s)
    for name in ("disturbance", "noise"):
        sig = getattr(result, name)
        if sig is not None:
            arrays[f"{name}_times"], arrays[f"{name}_values"] = sig.times, sig.values
            header[f"{name}_after"] = sig.after
    if result.disturbance_matrix is not None:
        arrays["disturbance_matrix"] = result.disturbance_matrix
    arrays["header"] = np.array(json.dumps(header))
    # Written beside the target and renamed over it: an interrupted write never leaves a
    # truncated file under the name (the rename is atomic on one file system).
    target = os.fspath(path)
    tmp = f"{target}.partial"
    try:
        with open(tmp, "wb") as f:  # np.savez would append ".npz" to other names
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def load(path: str | os.PathLike) -> SimulationResult:
    """Read a run written by :func:`save`.

    Raises
    ------
    ValueError
        If the file is not a neurospike run of a version this release reads.
    """
    with np.load(os.fspath(path), allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    try:
        header = json.loads(str(data.pop("header")))
    except (KeyError, ValueError):
        raise InvalidInputError(f"{os.fspath(path)}: not a neurospike run (no header)") from None
    if header.get("format") != FORMAT or header.get("version") != VERSION:
        raise InvalidInputError(f"{os.fspath(path)}: format {header.get('format')!r} version {header.get('version')!r}; "
                         f"this release reads {FORMAT!r} version {VERSION}")
    plant = Plant(data["A"], data["B"], data["C"], **header.get("names", {}))
    K = int(data["output"].size)
    pairs = tuple(NeuronPair(alpha=tuple(data["alpha"][k]), mu=tuple(data["mu"][k]), delta=tuple(data["delta"][k]),
                             output=int(data["output"][k]), input=int(data["input"][k])) for k in range(K))
    signals = {name: PiecewiseLinear(data[f"{name}_times"], data[f"{name}_values"], after=header[f"{name}_after"])
               if f"{name}_times" in data else None for name in ("disturbance", "noise")}
    E = data.get("disturbance_matrix")
    n = int(data["A"].shape[0])
    log = SpikeLog(_ro(data["spike_time"]), _ro(data["spike_pair"]), _ro(data["spike_neuron"]),
                   _ro(data["spike_jump"]), _ro(data["spike_z"]), n, K)
    system = build_system(plant, pairs, disturbance_matrix=E, disturbance=signals["disturbance"],
                          noise=signals["noise"])
    flows = None
    flow = header.get("flow") or ""
    if "segment_time" in data:
        if not flow:  # written before runs recorded their method: the one Auto takes
            flow = auto_flow(system)[0]
        flows = FlowRecord(system, _ro(data["segment_time"]), _ro(data["segment_z"]), _ro(data["segment_sign"]),
                           flow)
    alpha = np.array([p.alpha for p in pairs], float).reshape(K, 2)
    return SimulationResult.from_fields({
        "plant": plant, "pairs": pairs, "spikes": SpikeTrain(log, system, alpha),
        "termination": Termination[header["termination"]], "t_final": header["t_final"], "t_end": header["t_end"],
        "initial_state": _ro(data["initial_state"]), "final_state": _ro(data["final_state"]),
        "initial_potentials": _ro(data["initial_potentials"]), "final_potentials": _ro(data["final_potentials"]),
        "metrics": metrics_from_state(header["metrics"]), "disturbance": signals["disturbance"],
        "noise": signals["noise"], "disturbance_matrix": E, "flow_record": flows, "flow": flow})


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a
