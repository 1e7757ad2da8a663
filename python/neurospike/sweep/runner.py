"""Running the rows of a sweep: chunks on the engine's batch runner, locally or on Dask workers."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import engine
from ..errors import InvalidInputError
from ..plant import Plant
from ..simulation import check_model
from .grid import build_signal, pairs_of_spec

__all__ = ["ENGINE_COLUMNS", "run_chunk", "slice_task", "empty_outcome", "local_client", "connect_client", "dask_threads"]


def _engine_system(spec: dict) -> engine.System:
    plant = Plant(spec["A"], spec["B"], spec["C"])
    pairs = pairs_of_spec(spec)
    dist = build_signal(spec["disturbance"])
    E, noise = check_model(plant, pairs, dist, spec["E"] if dist is not None else None, build_signal(spec["noise"]))
    return engine.build_system(plant, pairs, disturbance_matrix=E, disturbance=dist, noise=noise)


def run_chunk(task: dict, progress: Callable[[int, int], None] | None = None) -> dict:
    """Run one chunk of rows: plain data in, plain data out (module level, so Dask can ship it)."""
    systems: list[engine.System | None] = []
    sys_err: list[str | None] = []
    for spec in task["systems"]:
        try:
            systems.append(_engine_system(spec))
            sys_err.append(None)
        except (ValueError, TypeError, RuntimeError) as e:
            systems.append(None)
            sys_err.append(" ".join(str(e).split()) or type(e).__name__)
    idx = np.asarray(task["sys_index"], dtype=np.int64)
    R = idx.size
    n = int(task["x0"].shape[1])
    ok = np.array([systems[i] is not None for i in idx], dtype=bool)
    run_rows = np.flatnonzero(ok)
    out = empty_outcome(R, n, None)
    out["error"] = [None if ok[r] else sys_err[idx[r]] for r in range(R)]
    if run_rows.size == 0:
        return out
    keep_local = {int(k) for k in task.get("keep", ())}
    keep = sorted(int(np.searchsorted(run_rows, k)) for k in keep_local if ok[k]) if keep_local else []
    xi0 = task.get("xi0")
    res = engine.run_batch(
        [systems[i] for i in idx[run_rows]], task["x0"][run_rows],
        initial_potentials=None if xi0 is None else xi0[run_rows], t_final=task["t_final"][run_rows],
        max_jumps=int(task["max_jumps"]), state_bound=float(task["state_bound"]),
        window_start=task["window_start"][run_rows], workers=int(task["workers"]), keep_events=keep,
        progress=progress, flow=task.get("flow", "auto"))
    for k in ENGINE_COLUMNS:
        out[k][run_rows] = getattr(res, k)
    out["flow"][run_rows] = engine.flow_names(res.flow)
    errors = res.error
    for q, r in enumerate(run_rows):
        if errors[q] is None:
            out["final_state"][r] = res[q].final_state
        else:  # the engine could not make this run (t_final <= 0, ...)
            out["error"][r] = errors[q]
            out["termination"][r] = -1
            for k in ENGINE_COLUMNS[3:]:
                out[k][r] = np.nan
    for q in res.kept:
        o = res[q]
        out["events"][int(run_rows[q])] = {"time": o.spike_times, "pair": o.spike_pairs, "neuron": o.spike_neurons}
    out["interrupted"] = bool(res.interrupted)
    return out


# ----------------------------------------------------------------------------------------------- dask
def local_client(n_workers: int = 2, threads_per_worker: int = 1, processes: bool = True, **kwargs):
    """A ``dask.distributed.Client`` on a new ``LocalCluster`` (closed with the client's ``close()``)."""
    from distributed import Client

    # ":0", a free port: the scheduler serves HTTP (its health and metrics routes) even without
    # a dashboard, on 8787 by default, and warns when another cluster holds that port.
    kwargs.setdefault("dashboard_address", ":0")
    return Client(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=processes, **kwargs)


def connect_client(client: Any) -> tuple[Any, bool]:
    """(a Dask client or None, whether it was made here and must be closed)."""
    if client is None:
        return None, False
    if isinstance(client, str):
        if client == "local":
            return local_client(), True
        from distributed import Client

        try:
            return Client(client, timeout="10s"), True
        except (OSError, TimeoutError) as e:
            raise InvalidInputError(f"cannot connect to the Dask scheduler at {client!r}: {e}") from None
    if not hasattr(client, "map") or not hasattr(client, "gather"):
        raise InvalidInputError(f"client must be a dask.distributed.Client, 'local' or a scheduler address, "
                         f"got {type(client).__name__}")
    return client, False


def dask_threads(client: Any) -> int:
    """Threads of a Dask cluster (1 if it does not say)."""
    try:
        return max(1, sum(int(v) for v in client.nthreads().values()))
    except Exception:  # pragma: no cover - exotic clients
        return 1


def slice_task(common: dict, res: dict, specs: list, sys_index: np.ndarray, lo: int, hi: int,
               keep: Sequence[int]) -> dict:
    """The task of rows ``lo:hi``: plain data only, with the system specs those rows use."""
    idx = sys_index[lo:hi]
    used, local = np.unique(idx, return_inverse=True)
    return dict(common, systems=[specs[i] for i in used], sys_index=np.asarray(local).reshape(-1),
                x0=res["x0"][lo:hi], xi0=None if common["xi0"] is None else common["xi0"][lo:hi],
                t_final=res["t_final"][lo:hi], window_start=res["window"][lo:hi],
                keep=[k - lo for k in keep if lo <= k < hi])


# The engine's per-run figures, as BatchResult columns; from "t_end" on, NaN for a run not made.
ENGINE_COLUMNS = ("termination", "spikes", "steps", "t_end", "last_spike_time", "min_isi", "min_isi_window",
            "max_abs_x_window", "max_abs_y_window")


def empty_outcome(R: int, n: int, msg: str | None) -> dict:
    """The outcome of ``R`` rows not run (yet): termination -1, no spikes, NaN figures, error ``msg``."""
    return dict(termination=np.full(R, -1, np.int64), spikes=np.zeros(R, np.int64), steps=np.zeros(R, np.int64),
                t_end=np.full(R, np.nan), last_spike_time=np.full(R, np.nan), min_isi=np.full(R, np.nan),
                min_isi_window=np.full(R, np.nan), max_abs_x_window=np.full(R, np.nan),
                max_abs_y_window=np.full(R, np.nan), final_state=np.full((R, n), np.nan), error=[msg] * R,
                flow=np.full(R, "", dtype=object), events={}, interrupted=False)
