"""Parameter sweeps and Monte Carlo runs on the C++ batch runner (threads, or Dask workers).

``neurospike.sweep`` is this package, and calling it runs :func:`sweep`: ``ns.sweep(base, grid)``
and ``from neurospike.sweep import sweep`` both work, and ``import neurospike.sweep as m`` gives
the module (the package's class is callable; see ``_CallableModule``).

>>> import neurospike as ns
>>> from neurospike.sweep import SweepBase, sweep
>>> base = SweepBase(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1),
...                  initial_state=[20.0], t_final=20.0)
>>> df = sweep(base, {"delta": [0.05, 0.1], "alpha": [0.5, 1.0]})
>>> df[["delta", "alpha", "spikes", "termination"]].shape
(4, 4)

Grid
----
``grid`` is either

* a mapping ``name -> values`` (a scalar counts as one value): the full Cartesian product,
  in the order of ``itertools.product`` (the *last* name varies fastest), or
* a :class:`pandas.DataFrame` or a list of dicts: one run per row (Monte Carlo; e.g.
  ``[{"seed": s, "x0": x} for ...]``). A dict without some name takes the base's value of it.

Parameter names (every value must be a finite real number):

============================  ====================================================================
``alpha``, ``mu``, ``delta``  both neurons of every pair
``alpha1`` ... ``delta2``     neuron 1 or neuron 2 of every pair
``pair{k}.alpha`` ...         both neurons of pair ``k`` (``pair{k}.alpha1`` etc.: one neuron)
``x0``, ``x0_{i}``            every component of the initial state / component ``i``
``t_final``                   horizon of the run
``window_start``              start of the metrics window (default ``t_final / 2``)
``seed``                      seed of the random noise / disturbance (needs a ``dict`` signal in the
                              base): the disturbance is drawn with ``seed=[s, 0]`` and the noise with
                              ``seed=[s, 1]`` (:meth:`PiecewiseLinear.uniform_random`), so the two
                              are independent and no two rows share a realisation
``noise.amplitude``, ...      ``noise.step``, ``disturbance.amplitude``, ``disturbance.step``
``a``, ``b``, ``c``           the entry of a 1x1 ``A`` (``B``, ``C``)
``A[i,j]``, ``B[i,j]``        one matrix entry (``C[i,j]`` too)
============================  ====================================================================

When several names touch the same value, the more specific one wins
(``alpha`` < ``alpha1`` < ``pair0.alpha`` < ``pair0.alpha1``; ``x0`` < ``x0_0``; ``a`` < ``A[0,0]``).

Results
-------
One row per run, in grid order: the swept values, then

``spikes``, ``steps``, ``termination`` (a :class:`neurospike.Termination` name, or ``"ERROR"``),
``flow`` (the flow method the run took, ``"taylor"``, ``"modal"`` or ``"block"``; ``""`` for a row not run),
``t_end``, ``last_spike_time``, ``min_isi``, ``min_isi_window``, ``ultimate_bound`` (the sup of ``|x_i|``
over the window ``[window_start, t_end]`` of the exact arc, NaN if the run stopped before the window),
``max_abs_y_window`` (at jump sides and step ends),
``x_final_0 ...``, ``diverged``, ``error`` (missing, or why the run could not be made), and the
Theorem 1 figures (:mod:`neurospike.theory`) ``rho_min``, ``rho``, ``delta_bound``, ``delta_max``,
``psi``, ``region``, ``guaranteed_bound``, ``tau``, ``theorem_holds``.

``spikes``, ``termination``, ``t_end``, ``min_isi``, ``min_isi_window`` and ``ultimate_bound`` hold
the values :func:`neurospike.arc.figures` (``SimulationResult.summary``) gives for the same run
(NaN for "no data": no interval, an empty window). A row whose state provably outgrows what
its kicks can pull back stops early with ``DIVERGED`` (see ``stop_diverged`` of
:func:`neurospike.simulate`).

The Theorem 1 columns are filled for scalar plants (1 state, input, output) with one symmetric
pair, ``a > 0``, ``c b > 0``, zero initial potentials and no noise or disturbance, and are NaN
(``theorem_holds``: ``<NA>``) otherwise. ``rho`` is the ``rho`` argument of :func:`sweep`, or by
default the best one (:func:`neurospike.theory.best_rho`, the largest region of attraction);
``delta_bound = rho c b alpha / (mu + a)`` (at the best rho it equals ``delta``),
``delta_max = c b alpha / (mu + a)`` (the limit rho -> 1), ``psi`` = Psi(rho), ``region`` = sigma Psi
with the smallest admissible sigma covering ``|x0|``, or ``sigma_min`` if none does
(:func:`neurospike.theory.guarantee`),
``guaranteed_bound = 2 |b| alpha``, ``tau`` the dwell time, and ``theorem_holds`` whether every
hypothesis holds for this run (including ``|x0| <= sigma Psi``). With no admissible rho
(``rho_min >= 1``) the rho-dependent figures are NaN and ``theorem_holds`` is False.

``diverged`` is a heuristic (max-norms; ``kick`` = largest spike amplitude times its column of ``B``):
the run stopped on ``STATE_BOUND``, ``NON_FINITE`` or ``DIVERGED``, or its ultimate bound or final state exceeds
``10 * max(|x0|, kick)``, or its final state exceeds both ``|x0|`` and ``10 * kick`` (it grew and
is far above the spike scale).

``df.attrs`` holds ``"events"`` (``{row: {"time", "pair", "neuron"}}`` for the rows in ``keep_events``),
``"interrupted"`` (Ctrl-C stopped the runs not yet finished: the table is then on the
a :class:`KeyboardInterrupt` that :func:`sweep` raises), ``"elapsed"`` (seconds, the whole
call), ``"run_elapsed"`` (the runs alone: not parsing the grid, starting a cluster or writing the rows) and
``"theory_params"`` (the base's scalar a, b, c, alpha, mu, delta, x0 used by
:func:`neurospike.viz.plot_sweep_map`, or None).

Engine paths and output
-----------------------
The rows go to the engine as columns (:mod:`.columns`): it builds each row's system and draws
its random signals on its worker threads. A base whose random signals are not re-seeded by a
``seed`` column (or whose disturbance matrix is a swept ``B``) takes the general path, one
engine System per distinct row built in Python; both give the same rows.

With ``out="file.parquet"`` the rows are written chunk by chunk (bounded memory; a ``row`` column
holds each row's grid position) and :func:`sweep` returns a :class:`SweepOutput` instead of the
table; on Ctrl-C every finished row is in the file (then :func:`sweep` raises
a :class:`KeyboardInterrupt`, as :func:`neurospike.simulate` does).
"""


from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
import types
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..engine import Termination, flow_method
from ..errors import InvalidInputError, keyboard_interrupt
from ..progress import progress_bar
from ..validation import finite_real, non_negative_int, positive_int
from .base import SweepBase, as_base
from .file import SweepSpec, load_sweep
from . import columns
from .grid import grid_columns, parameter_names, resolve, row_arguments, system_specs
from .runner import connect_client, dask_threads, empty_outcome, local_client, slice_task
from .stream import ParquetSink, SweepOutput
from .table import THEORY_COLUMNS, assemble, rate_columns, theory_columns, theory_params

__all__ = ["SweepBase", "SweepSpec", "SweepOutput", "sweep", "row_arguments", "local_client", "parameter_names", "load_sweep",
           "THEORY_COLUMNS"]


def _progress(progress: bool | Callable[[int, int], None], total: int) -> tuple[Any, Any]:
    """(report(done, total) or None, the bar to close or None)."""
    if not progress:
        return None, None
    if callable(progress):
        return progress, None
    bar = progress_bar("sweep", total, unit="rows")
    return (lambda done, tot: bar.update(done, total=tot)), bar


class _Plan:
    """The rows of a sweep cut into chunks: each chunk's task (plain data) and its table."""

    def __init__(self, b: SweepBase, names: list[str], cols: dict[str, np.ndarray], index: Any,
                 rho: float | None, keep: list[int], workers: int, size: int, remote: bool = False,
                 flow: str = "auto", rates: bool = False) -> None:
        self.remote, self.flow, self.rates = remote, flow, rates
        self.b, self.names, self.cols, self.index, self.rho, self.keep = b, names, cols, index, rho, keep
        self.R = len(next(iter(cols.values())))
        self.workers = workers
        self.bounds = [(lo, min(self.R, lo + size)) for lo in range(0, self.R, size)]
        probe = resolve(b, names, {k: v[:1] for k, v in cols.items()})
        self.columns = columns.applies(b, probe)
        self.system = columns.base_system(b) if self.columns else None

    def _resolved(self, lo: int, hi: int) -> dict:
        return resolve(self.b, self.names, {k: v[lo:hi] for k, v in self.cols.items()})

    def task(self, q: int) -> dict:
        lo, hi = self.bounds[q]
        res = self._resolved(lo, hi)
        # spike rates count each row's spikes in its window: the engine keeps every row's train
        keep = list(range(lo, hi)) if self.rates else self.keep
        if self.columns:
            return columns.column_task(self.b, None if self.remote else self.system, res, 0, hi - lo, [k - lo for k in keep],
                                       self.workers, self.flow)
        specs, sys_index = system_specs(self.b, res)
        xi0 = None if self.b.initial_potentials is None else np.tile(self.b.initial_potentials, (hi - lo, 1, 1))
        common = dict(max_jumps=int(self.b.max_jumps), state_bound=float(self.b.state_bound), xi0=xi0,
                      workers=self.workers)
        return dict(slice_task(common, res, specs, sys_index, 0, hi - lo, [k - lo for k in keep]), flow=self.flow)

    def table(self, q: int, outcome: dict) -> Any:
        """The DataFrame of chunk ``q`` (events keyed by grid position)."""
        lo, hi = self.bounds[q]
        res = self._resolved(lo, hi)
        index = range(lo, hi) if isinstance(self.index, range) else self.index[lo:hi]
        if self.rates:
            outcome = dict(outcome, rates=rate_columns(len(self.b.pairs), res["window"], outcome))
            outcome["events"] = {r: ev for r, ev in outcome["events"].items() if lo + int(r) in self.keep}
        df = assemble(self.b, self.names, {k: v[lo:hi] for k, v in self.cols.items()}, index, res, [outcome],
                      [(lo, hi)], theory_columns(self.b, res, self.rho))
        if isinstance(self.index, range):
            df.index = pd.RangeIndex(lo, hi)
        return df

    def not_run(self, q: int) -> dict:
        lo, hi = self.bounds[q]
        o = empty_outcome(hi - lo, self.b.plant.nstates, "interrupted")
        o["termination"][:] = Termination.INTERRUPTED.value
        o["error"] = [None] * (hi - lo)
        o["interrupted"] = True
        return o


def _run_local(plan: _Plan, report: Any, emit: Callable[[int, dict], None], clock: list[float]) -> bool:
    """Run the chunks in order on this machine; True if Ctrl-C stopped them. ``clock[0]``
    accumulates the seconds spent running rows (not tabulating or writing them)."""
    done = 0
    for q, (lo, hi) in enumerate(plan.bounds):
        cb = None if report is None else (lambda d, t, _off=done: report(_off + int(d), plan.R))
        t0 = time.perf_counter()
        try:
            outcome = columns.run_task(plan.task(q), cb)
        except KeyboardInterrupt:  # between two engine calls (the engine itself catches Ctrl-C)
            outcome = plan.not_run(q)
        clock[0] += time.perf_counter() - t0
        emit(q, outcome)
        done = hi
        if outcome["interrupted"]:
            for q2 in range(q + 1, len(plan.bounds)):
                emit(q2, plan.not_run(q2))
            return True
    return False


def _run_dask(plan: _Plan, cl: Any, report: Any, emit: Callable[[int, dict], None]) -> bool:
    """Run the chunks on Dask workers, emitting them in order; True if Ctrl-C stopped them.

    The tasks travel inside the graph (not scattered), so that when a worker dies the scheduler
    still holds every input and reschedules the lost chunks elsewhere.
    """
    from distributed import as_completed

    futures = [cl.submit(columns.run_task, plan.task(q), pure=False, retries=2) for q in range(len(plan.bounds))]
    where = {f.key: q for q, f in enumerate(futures)}
    ready: dict[int, dict] = {}
    nxt = done = 0
    try:
        for fut in as_completed(futures):
            q = where[fut.key]
            lo, hi = plan.bounds[q]
            try:
                ready[q] = fut.result()
            except Exception as e:  # the chunk raised on the worker: its rows get the message
                ready[q] = empty_outcome(hi - lo, plan.b.plant.nstates, f"chunk failed on the Dask worker: "
                                         f"{' '.join(str(e).split()) or type(e).__name__}")
            done += hi - lo
            if report is not None:
                report(done, plan.R)
            while nxt in ready:
                emit(nxt, ready.pop(nxt))
                nxt += 1
    except KeyboardInterrupt:
        for f in futures:
            f.cancel()
        for q in range(nxt, len(plan.bounds)):
            emit(q, ready.pop(q) if q in ready else plan.not_run(q))
        return True
    return False


def sweep(base: Any, grid: Any, *, workers: int | None = None, client: Any = None, chunk_size: int | None = None,
          progress: bool | Callable[[int, int], None] = False, keep_events: Sequence[int] = (),
          window_start: float | None = None, rho: float | None = None, out: str | os.PathLike | None = None,
          flow: str = "auto", spike_rates: bool = False) -> Any:
    """Run a parameter sweep or Monte Carlo set of runs and tabulate their metrics.

    Parameters
    ----------
    base : SweepBase or neurospike.scenarios.Scenario
        The run every row modifies.
    grid : mapping, pandas.DataFrame or list of dicts
        Mapping of names to value lists (full Cartesian product, last name fastest), or one row
        per run. See the module docstring for the names.
    workers : int, optional
        C++ threads per engine call (None or 0: all cores; with a Dask client: 1 per chunk).
    client : dask.distributed.Client, "local" or str, optional
        Run the chunks on Dask workers: a client, ``"local"`` (a new 2-worker ``LocalCluster``,
        closed afterwards) or a scheduler address (connected to, and disconnected afterwards).
    chunk_size : int, optional
        Rows per engine call (default: all rows locally, 20000 with ``out``; about 4 chunks per
        Dask thread).
    progress : bool or callable
        True: a progress bar (rows done, rows/s); a callable is called as ``progress(done, total)``.
    keep_events : sequence of int
        Row positions whose spike trains are kept in ``df.attrs["events"]`` (not with ``out``).
    window_start : float, optional
        Overrides the base's metrics window start (a ``window_start`` column overrides both).
    rho : float, optional
        rho for the Theorem 1 columns (default: the best rho of each row).
    out : path, optional
        Stream the rows to this Parquet file chunk by chunk instead of returning them (bounded
        memory); a column ``row`` holds each row's grid position. On Ctrl-C every finished row
        is on disk before a :class:`KeyboardInterrupt` is raised.
    flow : {"auto", "taylor", "modal", "block"}, default "auto"
        How every row computes its flows, as in :func:`neurospike.simulate`; the method each
        row took is its ``flow`` column. A row whose plant refuses a forced ``"modal"`` (a
        defective or ill-conditioned ``A``) or ``"block"`` is not run: the reason is in its
        ``error`` column.
    spike_rates : bool, default False
        Also tabulate ``spikes_window``, ``spike_rate`` and ``pair{k}.spike_rate1`` /
        ``pair{k}.spike_rate2``: the steady-state spike rates of :func:`neurospike.arc.spike_rates`
        over each row's window (the values ``summary()`` gives for the same run). The engine
        then keeps every row's spike train to count it, which costs about as much again as
        the runs of a short scalar sweep: hence off by default.

    Returns
    -------
    pandas.DataFrame or SweepOutput
        One row per run in grid order (module docstring); with ``out``, a :class:`SweepOutput`.

    Raises
    ------
    ValueError
        Before any run, for an unknown name, an empty grid, a non-numeric or non-finite value,
        or bad options. A row that cannot be run (``delta <= 0``, say) is not an error: its
        message goes in the ``error`` column and the other rows run.
    KeyboardInterrupt
        On Ctrl-C, as :func:`neurospike.simulate` (a :class:`KeyboardInterrupt`): once the
        runs have stopped and every finished row is tabulated (and written, with ``out``). Its
        ``result`` is the table, whose unfinished rows are marked ``INTERRUPTED`` and
        ``attrs["interrupted"]`` True, or the :class:`SweepOutput` of the file.
    """
    t_start = time.perf_counter()
    b = as_base(base)
    if window_start is not None:
        b = dataclasses.replace(b, window_start=finite_real(window_start, "window_start"))
    if rho is not None:
        rho = finite_real(rho, "rho")
        if not 0 < rho < 1:
            raise InvalidInputError(f"rho must be in (0, 1), got {rho}")
    if workers is not None:
        workers = non_negative_int(workers, "workers")
    flow = flow_method(flow)
    if chunk_size is not None:
        chunk_size = positive_int(chunk_size, "chunk_size")
    names, cols, index = grid_columns(grid, b)
    R = len(next(iter(cols.values())))
    keep = sorted({int(k) for k in keep_events})
    if any(k < 0 or k >= R for k in keep):
        raise InvalidInputError(f"keep_events must be row positions in [0, {R}), got {list(keep_events)}")
    if out is not None and keep:
        raise InvalidInputError("keep_events cannot be used with out= (spike trains are not written to the file)")
    sink = None if out is None else ParquetSink(out)
    resolve(b, names, {k: v[:1] for k, v in cols.items()})  # unknown names raise before any client starts

    cl, owned = connect_client(client)
    try:
        if cl is None:
            size = chunk_size or (R if out is None else _STREAM_CHUNK)
            plan = _Plan(b, names, cols, index, rho, keep, 0 if workers is None else int(workers), size,
                         flow=flow, rates=bool(spike_rates))
        else:
            size = chunk_size or max(1, math.ceil(R / (4 * dask_threads(cl))))
            plan = _Plan(b, names, cols, index, rho, keep, 1 if workers is None else int(workers), size,
                         remote=True, flow=flow, rates=bool(spike_rates))
    except BaseException:
        if owned:
            cl.close()
        raise
    tables: list[Any] = []
    events: dict[int, dict] = {}
    finished = 0

    def emit(q: int, outcome: dict) -> None:
        nonlocal finished
        df = plan.table(q, outcome)
        if sink is None:
            events.update(df.attrs.pop("events"))
            tables.append(df)
            return
        rows = np.arange(*plan.bounds[q])
        if outcome["interrupted"]:  # keep the finished rows only
            mask = (df["termination"] != Termination.INTERRUPTED.name).to_numpy()
            df, rows = df[mask], rows[mask]
        df.insert(len(df.columns), "row", rows)
        sink.write(df)
        finished += len(df)

    report, bar = _progress(progress, R)
    t_run = time.perf_counter()
    clock = [0.0]
    try:
        if cl is not None:
            cl.run(columns.warm_up)  # the workers import the engine now, not in the first chunk's time
            t_run = time.perf_counter()
        interrupted = _run_local(plan, report, emit, clock) if cl is None else _run_dask(plan, cl, report, emit)
    finally:
        # the runs: locally the engine calls, on Dask the wall clock from the first submit to the last row
        run_elapsed = clock[0] if cl is None else time.perf_counter() - t_run
        if bar is not None:
            bar.close()
        if owned:
            cl.close()
        if sink is not None:
            sink.close()
    result: Any
    if sink is not None:
        result = SweepOutput(path=sink.path, rows=R, rows_written=sink.rows, interrupted=interrupted,
                             elapsed=time.perf_counter() - t_start, run_elapsed=run_elapsed,
                             terminations=dict(sink.terminations), theory_params=theory_params(b))
    else:
        result = tables[0] if len(tables) == 1 else pd.concat(tables)
        result.attrs = {"events": events, "interrupted": interrupted, "elapsed": time.perf_counter() - t_start,
                        "run_elapsed": run_elapsed, "theory_params": theory_params(b)}
    if interrupted:  # as simulate does: the script stops, what was finished is on the exception
        raise keyboard_interrupt(result, "sweep interrupted: the finished rows are on .result"
                          + (f" and in {sink.path}" if sink is not None else ""))
    return result


_STREAM_CHUNK = 20_000  # rows per engine call and Parquet row group with out=


class _CallableModule(types.ModuleType):
    """``neurospike.sweep`` is this package and, called, its :func:`sweep` function: so that
    ``import neurospike.sweep as m`` gives the module while ``ns.sweep(base, grid)`` runs one."""

    def __call__(self, base: Any, grid: Any, **options: Any) -> Any:
        return sweep(base, grid, **options)


sys.modules[__name__].__class__ = _CallableModule
