"""The fast path of a sweep: its rows go to the engine as columns (``engine.run_sweep``).

The engine makes each row's System from a base System and the row's values on its worker
thread, and draws each row's random noise and disturbance there (bit for bit as
:meth:`neurospike.PiecewiseLinear.uniform_random` with ``seed=[s, 1]`` / ``[s, 0]``), so no
Python object is built per row. :func:`applies` says when the path covers a base and grid;
otherwise the general path (:mod:`.runner`'s :func:`run_chunk`, one System per distinct row)
runs, and the two are tested equal. Setting the environment variable
``NEUROSPIKE_SWEEP_PATH=general`` forces the general path (so the suite can run both ways).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
import numpy as np

from .. import engine
from ..signals import PiecewiseLinear
from ..simulation import check_model
from .base import NEURON_KEYS, SIGNALS, SweepBase
from .runner import ENGINE_COLUMNS, empty_outcome, run_chunk

__all__ = ["applies", "base_system", "column_task", "run_columns", "run_task", "warm_up"]

_STREAM = {"disturbance": 0, "noise": 1}  # the second seed word of each signal (module docstring of sweep)


def _channels(b: SweepBase, name: str) -> int:
    if name == "noise":
        return b.plant.noutputs
    return b.disturbance_matrix.shape[1] if b.disturbance_matrix is not None else b.plant.ninputs


def applies(b: SweepBase, res: dict) -> bool:
    """True if the column path runs these rows (else the general path does)."""
    if os.environ.get("NEUROSPIKE_SWEEP_PATH", "") == "general":
        return False
    for name in SIGNALS:
        sig = getattr(b, name)
        if isinstance(sig, Mapping):
            if res["seed"] is None:  # the base's own seed (or none): drawn in Python, per distinct row
                return False
            if int(sig.get("channels", _channels(b, name))) != _channels(b, name):
                return False  # check_model repeats or rejects it: the general path says which
            if sig.get("after", "hold") not in ("hold", "zero"):
                return False
            if name == "disturbance" and b.disturbance_matrix is None and "B" in res["mats"]:
                return False  # E = B of each row
    return True


def base_system(b: SweepBase) -> engine.System:
    """The engine System every row modifies (random signals are drawn per row, not here)."""
    fixed = {name: getattr(b, name) if isinstance(getattr(b, name), PiecewiseLinear) else None for name in SIGNALS}
    E, noise = check_model(b.plant, b.pairs, fixed["disturbance"],
                           b.disturbance_matrix if fixed["disturbance"] is not None else None, fixed["noise"])
    if isinstance(b.disturbance, Mapping):
        E = b.disturbance_matrix if b.disturbance_matrix is not None else b.plant.B
    return engine.build_system(b.plant, b.pairs, disturbance_matrix=E, disturbance=fixed["disturbance"], noise=noise)


def _signal_task(b: SweepBase, name: str, res: dict, lo: int, hi: int) -> dict | None:
    sig = getattr(b, name)
    if not isinstance(sig, Mapping):
        return None
    over = {q: v[lo:hi] for (s, q), v in res["sig_over"].items() if s == name}
    return dict(step=float(sig["step"]), amplitude=float(sig["amplitude"]), channels=_channels(b, name),
                seed=res["seed"][lo:hi], stream=_STREAM[name], t_start=float(sig.get("t_start", 0.0)),
                t_final=None if sig.get("t_final") is None else float(sig["t_final"]),
                zero_after=sig.get("after", "hold") == "zero", step_rows=over.get("step"),
                amplitude_rows=over.get("amplitude"))


def column_task(b: SweepBase, system: engine.System | None, res: dict, lo: int, hi: int, keep: Sequence[int],
                workers: int, flow: str = "auto") -> dict:
    """Rows ``lo:hi`` of a resolved grid as plain data. With ``system`` None the task carries the
    base instead, and the worker builds the System (what a Dask task does: small to ship)."""
    entries = list(res["entries"])
    values = (np.column_stack([res["mats"][M][lo:hi, i, j] for M, i, j in entries]) if entries else None)
    neuron = {q: (res["neuron"][q][lo:hi] if q in res["swept_neuron"] else None) for q in NEURON_KEYS}
    xi0 = None if b.initial_potentials is None else np.broadcast_to(b.initial_potentials, (hi - lo,) +
                                                                    np.shape(b.initial_potentials))
    return dict(base=b if system is None else None, system=system, x0=res["x0"][lo:hi], t_final=res["t_final"][lo:hi], window=res["window"][lo:hi],
                xi0=xi0, entries=entries, entry_values=values, max_jumps=int(b.max_jumps),
                state_bound=float(b.state_bound), workers=int(workers), keep=[k - lo for k in keep if lo <= k < hi],
                noise=_signal_task(b, "noise", res, lo, hi), disturbance=_signal_task(b, "disturbance", res, lo, hi),
                flow=flow, **neuron)


def _neuron_errors(task: dict) -> dict[int, str]:
    """The message ``NeuronPair`` gives for every row with a bad value (the general path's words)."""
    bad: dict[int, str] = {}
    for q, positive in (("alpha", True), ("mu", False), ("delta", True)):
        v = task[q]
        if v is None:
            continue
        wrong = ~(v > 0) if positive else ~(v >= 0)
        for r in np.flatnonzero(wrong.any(axis=(1, 2))):
            k, l = (int(i) for i in np.argwhere(wrong[r])[0])
            bad.setdefault(int(r), f"pair {k}: {q} for neuron {l + 1} must be {'>' if positive else '>='} 0, "
                                   f"got {float(v[r, k, l])}")
    return dict(sorted(bad.items()))


def run_columns(task: dict, progress: Callable[[int, int], None] | None = None) -> dict:
    """Run one chunk of rows given as columns: plain data in, plain data out (as :func:`run_chunk`)."""
    R, n = task["x0"].shape
    signals = {name: None if task[name] is None else engine.RandomSignal(**task[name]) for name in SIGNALS}
    system = task["system"] if task["system"] is not None else base_system(task["base"])
    res = engine.run_sweep(system, task["x0"], t_final=task["t_final"], window_start=task["window"],
                           max_jumps=task["max_jumps"], state_bound=task["state_bound"], alpha=task["alpha"],
                           mu=task["mu"], delta=task["delta"], initial_potentials=task["xi0"],
                           matrix_entries=task["entries"], matrix_values=task["entry_values"],
                           workers=task["workers"], keep_events=task["keep"], progress=progress,
                           flow=task.get("flow", "auto"), **signals)
    out = empty_outcome(R, n, None)
    for k in ENGINE_COLUMNS:
        out[k] = getattr(res, k)
    out["flow"] = engine.flow_names(res.flow)
    fs = res.final_states
    if fs.shape[1] == n:  # else no row could be made (the columns are all empty)
        out["final_state"] = fs
    failed = res.failed
    errors = res.error if failed.any() else [None] * R
    for r, msg in _neuron_errors(task).items():
        errors[r] = msg
    if failed.any():
        out["termination"][failed] = -1
        for k in ENGINE_COLUMNS[3:]:
            out[k][failed] = np.nan
    out["error"] = errors
    for q in res.kept:
        o = res[q]
        out["events"][int(q)] = {"time": o.spike_times, "pair": o.spike_pairs, "neuron": o.spike_neurons}
    out["interrupted"] = bool(res.interrupted)
    return out


def warm_up() -> None:
    """Nothing: run on a Dask worker (``client.run(warm_up)``), unpickling it imports the engine
    there, which is set-up rather than part of the sweep's time."""


def run_task(task: dict, progress: Callable[[int, int], None] | None = None) -> dict:
    """Run a task of either path (module level, so Dask can ship it)."""
    return (run_columns if "entries" in task else run_chunk)(task, progress)
