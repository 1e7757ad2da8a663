"""Run the closed loop: validate the inputs, drive the engine chunk by chunk, gather the result."""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import engine
from .engine import FlowRecord, SpikeLog, Termination
from .errors import InvalidInputError, keyboard_interrupt
from .neurons import NeuronPair, as_pairs
from .plant import Plant, as_plant
from .progress import progress_bar
from .result import SimulationResult, SpikeTrain
from .signals import PiecewiseLinear
from .validation import (finite_real, non_negative_int, positive_bound, positive_int, positive_real, potential_array,
                         real_vector, rows_matrix)
from .viz.rerun import RerunStreamer

__all__ = ["Simulator", "simulate", "check_model"]


def check_model(plant: Plant, pairs: Sequence[NeuronPair], disturbance: Any, disturbance_matrix: Any,
                 noise: Any) -> tuple[np.ndarray | None, PiecewiseLinear | None]:
    """Check a plant, its pairs and signals against each other: (E or None, noise on every output).

    Raises
    ------
    ValueError
        If an index is out of range or a signal has the wrong number of channels.
    """
    for k, p in enumerate(pairs):
        if p.output >= plant.noutputs:
            raise InvalidInputError(f"pairs[{k}].output = {p.output} is out of range: the plant has {plant.noutputs} output(s)")
        if p.input >= plant.ninputs:
            raise InvalidInputError(f"pairs[{k}].input = {p.input} is out of range: the plant has {plant.ninputs} input(s)")
    E = None
    if disturbance is not None:
        if not isinstance(disturbance, PiecewiseLinear):
            raise InvalidInputError(f"disturbance must be a neurospike.PiecewiseLinear, got {type(disturbance).__name__}")
        E = plant.B if disturbance_matrix is None else rows_matrix(disturbance_matrix, plant.nstates,
                                                                    "disturbance_matrix")
        if E.shape[1] != disturbance.channels:
            raise InvalidInputError(f"disturbance has {disturbance.channels} channel(s) but the disturbance matrix has "
                             f"{E.shape[1]} column(s)")
    elif disturbance_matrix is not None:
        raise InvalidInputError("disturbance_matrix given without a disturbance")
    if noise is not None:
        if not isinstance(noise, PiecewiseLinear):
            raise InvalidInputError(f"noise must be a neurospike.PiecewiseLinear, got {type(noise).__name__}")
        if noise.channels == 1 and plant.noutputs > 1:
            noise = PiecewiseLinear(noise.times, np.repeat(noise.values, plant.noutputs, axis=1), noise.after)
        if noise.channels != plant.noutputs:
            raise InvalidInputError(f"noise has {noise.channels} channel(s) but the plant has {plant.noutputs} output(s)")
    return E, noise


def _pair_arrays(pairs: Sequence[NeuronPair]) -> tuple[np.ndarray, np.ndarray]:
    """(alpha (K, 2), inputs (K,)) of the pairs, read-only: what the jump map needs."""
    alpha = np.array([p.alpha for p in pairs], dtype=float).reshape(len(pairs), 2)
    inputs = np.array([p.input for p in pairs], dtype=np.int64)
    alpha.setflags(write=False)
    inputs.setflags(write=False)
    return alpha, inputs


# Engine systems of signal-free runs, per plant and pairs: a System is immutable once built,
# and building and validating it is a large share of a short run's cost. Weak keys, so that a
# cached System lives no longer than its plant.
_SYSTEMS: "weakref.WeakKeyDictionary[Plant, dict]" = weakref.WeakKeyDictionary()


def _cached_system(plant: Plant, pairs: tuple) -> tuple[engine.System, np.ndarray, np.ndarray]:
    per_plant = _SYSTEMS.get(plant)
    if per_plant is None:
        per_plant = _SYSTEMS[plant] = {}
    entry = per_plant.get(pairs)
    if entry is None:
        if len(per_plant) >= 64:  # a sweep over pairs on one plant: keep the cache small
            per_plant.clear()
        check_model(plant, pairs, None, None, None)
        entry = per_plant[pairs] = (engine.build_system(plant, pairs), *_pair_arrays(pairs))
    return entry


class _Run:
    """The validated arguments of one run, shared by :class:`Simulator` and :func:`simulate`."""

    __slots__ = ("plant", "pairs", "t_final", "x0", "xi0", "max_jumps", "state_bound", "window_start",
                 "disturbance", "noise", "E", "record", "flow", "stop_diverged", "system", "alpha", "inputs")
    plant: Plant
    pairs: tuple[NeuronPair, ...]
    t_final: float
    x0: np.ndarray
    xi0: np.ndarray
    max_jumps: int
    state_bound: float
    window_start: float
    disturbance: PiecewiseLinear | None
    noise: PiecewiseLinear | None
    E: np.ndarray | None
    record: bool
    flow: str
    stop_diverged: bool
    system: engine.System
    alpha: np.ndarray
    inputs: np.ndarray

    def spikes(self, log: SpikeLog) -> SpikeTrain:
        return SpikeTrain(log, self.system, self.alpha)

    def result(self, termination: Termination, t_end: float, state: np.ndarray, potentials: np.ndarray,
               metrics: engine.Metrics, log: SpikeLog, flows: FlowRecord | None, flow: str) -> SimulationResult:
        return SimulationResult.from_fields({
            "plant": self.plant, "pairs": self.pairs, "spikes": SpikeTrain(log, self.system, self.alpha),
            "termination": termination,
            "t_final": self.t_final, "t_end": t_end, "initial_state": self.x0, "final_state": state,
            "initial_potentials": self.xi0, "final_potentials": potentials, "metrics": metrics,
            "disturbance": self.disturbance, "noise": self.noise, "disturbance_matrix": self.E,
            "flow_record": flows, "flow": flow})


def _validate(plant: Any, pairs: Any, t_final: Any, initial_state: Any, initial_potentials: Any, max_jumps: Any,
              state_bound: Any, disturbance: Any, disturbance_matrix: Any, noise: Any, record_events: Any,
              window_start: Any, flow: Any = "auto", stop_diverged: Any = True) -> _Run:
    run = _Run()
    run.plant = plant = as_plant(plant)
    run.pairs = pairs = as_pairs(pairs)
    run.t_final = t_final = positive_real(t_final, "t_final")
    run.x0 = real_vector(initial_state, plant.nstates, "initial_state")
    run.xi0 = potential_array(initial_potentials, len(pairs))
    run.max_jumps = min(non_negative_int(max_jumps, "max_jumps"), 2**63 - 1)  # beyond 64 bits: no limit in practice
    run.state_bound = positive_bound(state_bound, "state_bound")
    run.window_start = t_final / 2 if window_start is None else finite_real(window_start, "window_start")
    if disturbance is None and disturbance_matrix is None and noise is None:
        run.system, run.alpha, run.inputs = _cached_system(plant, pairs)
        run.E = None
    else:
        run.E, noise = check_model(plant, pairs, disturbance, disturbance_matrix, noise)
        run.system = engine.build_system(plant, pairs, disturbance_matrix=run.E, disturbance=disturbance, noise=noise)
        run.alpha, run.inputs = _pair_arrays(pairs)
    run.disturbance, run.noise = disturbance, noise
    run.record = bool(record_events)
    run.flow = engine.flow_method(flow)
    if not isinstance(stop_diverged, (bool, np.bool_)):
        raise InvalidInputError(f"stop_diverged must be True or False, got {stop_diverged!r}")
    run.stop_diverged = bool(stop_diverged)
    return run


class Simulator:
    """A hybrid arc advanced incrementally, keeping its state between calls.

    Takes the same arguments as :func:`simulate` (without the chunking, progress and
    recording options). ``advance_to(t)`` runs the engine with the GIL released; Ctrl-C stops
    it promptly and it *returns* ``Termination.INTERRUPTED``, keeping the events so far, instead
    of raising: this is the incremental API, whose caller decides what an interrupt means (stop,
    save, or call ``advance_to`` again to go on from where the run stopped). :func:`simulate`
    raises a :class:`KeyboardInterrupt` instead.

    Examples
    --------
    >>> import neurospike as ns
    >>> sim = ns.Simulator(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
    ...                    t_final=20.0, initial_state=[20.0])
    >>> sim.advance_to(10.0).name, sim.time
    ('RUNNING', 10.0)
    >>> sim.advance_to(20.0).name, len(sim.result().spikes)
    ('T_FINAL', 84)
    """

    def __init__(self, plant: Any, pairs: NeuronPair | Sequence[NeuronPair], t_final: float, initial_state: Any, *,
                 initial_potentials: Any = None, max_jumps: int = 10**7, state_bound: float = 1e150,
                 disturbance: PiecewiseLinear | None = None, disturbance_matrix: Any = None,
                 noise: PiecewiseLinear | None = None, record_events: bool = True,
                 window_start: float | None = None, flow: str = "auto", stop_diverged: bool = True) -> None:
        run = _validate(plant, pairs, t_final, initial_state, initial_potentials, max_jumps, state_bound,
                        disturbance, disturbance_matrix, noise, record_events, window_start, flow, stop_diverged)
        self._run = run
        self.plant, self.pairs, self.t_final = run.plant, run.pairs, run.t_final
        self.initial_state, self.initial_potentials = run.x0, run.xi0
        self.disturbance, self.noise, self.disturbance_matrix = run.disturbance, run.noise, run.E
        self.record_events = run.record
        self._stepper = engine.Stepper(run.system, run.x0, run.xi0, t_final=run.t_final, max_jumps=run.max_jumps,
                                       state_bound=run.state_bound, record=run.record,
                                       window_start=run.window_start, flow=run.flow,
                                       stop_diverged=run.stop_diverged)
        self._spikes: list[SpikeLog] = []
        self._flows: list[FlowRecord] = []
        self.last_chunk: tuple[SpikeTrain, FlowRecord] | None = None

    @property
    def time(self) -> float:
        """Time reached."""
        return float(self._stepper.time)

    @property
    def flow(self) -> str:
        """How this run computes its flows: "taylor", "modal" or "block" (``flow="auto"``
        resolved)."""
        return self._stepper.flow

    @property
    def flow_declined(self) -> str:
        """With ``flow="auto"``: why the method not taken was declined, e.g. ``"defective: ..."``
        for a plant whose A has a Jordan block (then "block" or "taylor" taken; "" when the method
        was forced or "modal" taken)."""
        return self._stepper.flow_declined

    @property
    def jumps(self) -> int:
        """Jumps (spikes) so far."""
        return int(self._stepper.jumps)

    @property
    def steps(self) -> int:
        """Flow steps taken so far (each one expansion of the flow and one event search)."""
        return int(self._stepper.steps)

    @property
    def termination(self) -> Termination:
        """Why the run stopped, or ``Termination.RUNNING``."""
        return self._stepper.termination

    def advance_to(self, t: float) -> Termination:
        """Advance to ``min(t, t_final)`` or until the run terminates; return the termination.

        ``last_chunk`` is then (the new spikes, the new flows).

        Raises
        ------
        ValueError
            If ``t`` is NaN.
        """
        t = float(t)
        if math.isnan(t):
            raise InvalidInputError("advance_to: t is NaN")
        term = self._stepper.advance_to(t)
        log, flows = self._stepper.take()
        if self.record_events:
            self._spikes.append(log)
            self._flows.append(flows)
        self.last_chunk = (self._run.spikes(log), flows)
        return term

    def result(self) -> SimulationResult:
        """The arc so far as a :class:`SimulationResult`."""
        st = self._stepper
        run = self._run
        log = SpikeLog.concatenate(self._spikes, run.plant.nstates, len(run.pairs), st.dim)
        flows = FlowRecord.concatenate(self._flows) if self.record_events and self._flows else None
        return run.result(st.termination, float(st.time), st.state, st.potentials, st.metrics, log, flows, st.flow)


def simulate(plant: Any, pairs: NeuronPair | Sequence[NeuronPair], t_final: float, initial_state: Any, *,
             initial_potentials: Any = None, max_jumps: int = 10**7, state_bound: float = 1e150,
             disturbance: PiecewiseLinear | None = None, disturbance_matrix: Any = None,
             noise: PiecewiseLinear | None = None, record_events: bool = True, window_start: float | None = None,
             progress: bool | Callable[[float, float, int], None] = False, recording: Any = None,
             samples_per_flow: int = 16, rerun_options: dict | None = None,
             chunks: int | None = None, flow: str = "auto", stop_diverged: bool = True) -> SimulationResult:
    """Simulate a plant in closed loop with spiking neuron pairs, with exact event timing.

    Flows are computed in closed form and every threshold crossing and output sign switch is
    located to machine precision; there is no step size to choose.

    Parameters
    ----------
    plant : Plant or control.StateSpace or control.TransferFunction
        Continuous-time plant with zero feedthrough.
    pairs : NeuronPair or sequence of NeuronPair
    t_final : float
        Horizon (> 0).
    initial_state : array_like, shape (n,)
    initial_potentials : array_like, shape (K, 2), optional
        Initial potentials (>= 0; default zero). Potentials at or above their threshold fire
        at t = 0.
    max_jumps : int, default 10**7
        Stop after this many spikes (termination ``MAX_JUMPS``). A recorded spike costs about
        300 bytes in the result, so the default caps a recorded run near 3 GB; runs with
        ``record_events=False`` keep constant memory whatever the count.
    state_bound : float, default 1e150
        Stop when max ``|x_i|`` exceeds it (termination ``STATE_BOUND``). The default stops a
        diverging run long before its spikes, ever more frequent, would overflow; with
        ``math.inf`` a run is stopped when its state overflows (``NON_FINITE``).
    stop_diverged : bool, default True
        Stop with termination ``DIVERGED`` as soon as the state provably outgrows what the
        kicks can pull back: between jumps ``||x||' >= m ||x||`` with ``m`` the smallest
        eigenvalue of ``(A + A^T) / 2``, while a neuron fires at most once per ``delta`` of the
        output it integrates, so the kicks pull ``||x||`` back at a rate of at most
        ``r ||x||`` with ``r = sum_k ||B_k|| ||C_k|| max(alpha / delta)``; once ``m > r`` and
        ``||x||`` exceeds what the potentials already hold
        (``sum alpha ||B_k|| xi / delta``), ``||x||`` grows at least like ``e^{(m - r) t}``
        whatever the neurons do. Exact for a scalar plant (``m = a``); for larger plants a
        sufficient condition (runs it cannot prove are left to ``state_bound``); not applied
        with a disturbance or noise. False runs on to ``t_final``, ``max_jumps`` or
        ``state_bound`` whatever it costs.
    disturbance : PiecewiseLinear, optional
        Process disturbance v(t) entering as ``x' = A x + E v``.
    disturbance_matrix : array_like, shape (n, channels), optional
        E; defaults to B (a matched disturbance).
    noise : PiecewiseLinear, optional
        Measurement noise w(t): the neurons integrate ``y = C x + w``. One channel is
        broadcast to every output.
    record_events : bool, default True
        Keep every spike and flow segment (needed by ``sample`` and ``hybrid_arc``). With
        False only the engine's metrics are kept, in bounded memory.
    window_start : float, optional
        Start of the steady-state window of the metrics (default t_final / 2).
    progress : bool or callable, default False
        True shows a progress bar; a callable is called as ``progress(t, t_final, spikes)``
        after every chunk.
    recording : rerun.RecordingStream, optional
        Stream the run to Rerun chunk by chunk while it is computed (see
        :mod:`neurospike.viz.rerun`).
    samples_per_flow : int, default 16
        With ``recording``: samples logged strictly inside every flow interval.
    rerun_options : dict, optional
        With ``recording``: further keyword arguments of
        :class:`neurospike.RerunStreamer` (``zoom``, ``max_rows``, ``stats``, ...).
    chunks : int, optional
        Number of chunks the horizon is cut into (default 1, or 200 with progress or
        recording). The result does not depend on it.
    flow : {"auto", "taylor", "modal", "block"}, default "auto"
        How flows between events are computed; every choice is exact to machine precision.
        "taylor": a Taylor model of the whole state, steps of at most ``1 / ||M||_inf`` (M the
        closed loop's matrix). "modal": in the plant's eigenvector basis, every mode in closed
        form, steps set by the slow modes and the leaks only; fast decaying modes (stiffness)
        cost nothing, and a step costs O(n) per output and order instead of O(n^2). It needs a
        diagonalisable A whose (balanced) eigenvector basis V has a condition number below 1e4,
        and below 1e3 where close eigenvalues cause it and the block basis is 10x better:
        otherwise :class:`~neurospike.errors.InvalidInputError` (a ValueError), saying why
        ("defective", "ill-conditioned ... cond(V) = ..."). Its results are exact to about
        cond(V) ulps, the Taylor path's to a few. "block": in the
        plant's block-diagonal basis (Jordan blocks and clusters of close eigenvalues kept
        whole, no eigenvector basis needed), slow blocks as Taylor series of their own
        matrices, fast real and complex modes in closed form as on the modal path; exact on
        every plant whose block basis is conditioned below 1e4 (InvalidInputError otherwise). A fast
        Jordan block or cluster takes short steps after each kick until it has decayed below
        the rounding of the event functions (with a disturbance, every step). Disturbance and
        noise are taken on every path. "auto" takes "modal" where it applies and pays
        (n >= 32, or fast modes that make the steps 4x longer), "block" where the modal path
        refuses the plant and "block" pays, else "taylor";
        :attr:`Simulator.flow` and ``SimulationResult.flow`` tell which (the result's
        ``sample`` uses that same method), :attr:`Simulator.flow_declined` why not the other.

    Returns
    -------
    SimulationResult
        Its arrays follow the array convention of :mod:`neurospike.result`: time series
        (channels, T), the spike train one row per spike.

    Raises
    ------
    ValueError
        On any invalid input, before any work is done.
    KeyboardInterrupt
        On Ctrl-C (a :class:`KeyboardInterrupt`, so that a script stops as Python's convention
        has it): its ``result`` is the run up to the stop, termination ``INTERRUPTED``, every
        spike and flow kept.

    Examples
    --------
    >>> import control as ct, neurospike as ns
    >>> res = ns.simulate(ct.ss(1.0, 1.0, 1.0, 0.0), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
    ...                   t_final=20.0, initial_state=[20.0])
    >>> round(float(res.spikes.time[0]), 12)
    0.004993750032
    """
    if chunks is None:
        chunks = 200 if (progress or recording is not None) else 1
    chunks = positive_int(chunks, "chunks")
    if recording is not None and not record_events:
        raise InvalidInputError("recording= needs the flow segments: use record_events=True")
    if rerun_options is not None and recording is None:
        raise InvalidInputError("rerun_options given without a recording")
    if chunks == 1 and not progress and recording is None:
        # One engine call for the whole run: on short runs each crossing into the engine
        # costs about as much as a hundred spikes.
        run = _validate(plant, pairs, t_final, initial_state, initial_potentials, max_jumps, state_bound,
                        disturbance, disturbance_matrix, noise, record_events, window_start, flow, stop_diverged)
        res = run.result(*engine.run(run.system, run.x0, run.xi0, run.t_final, run.max_jumps, run.state_bound,
                                     run.record, run.window_start, run.flow, run.stop_diverged))
        if res.termination is Termination.INTERRUPTED:
            raise keyboard_interrupt(res, f"interrupted at t = {res.t_end:.6g} after {res.metrics.spikes} spikes")
        return res
    sim = Simulator(plant, pairs, t_final, initial_state, initial_potentials=initial_potentials,
                    max_jumps=max_jumps, state_bound=state_bound, disturbance=disturbance,
                    disturbance_matrix=disturbance_matrix, noise=noise, record_events=record_events,
                    window_start=window_start, flow=flow, stop_diverged=stop_diverged)
    streamer = None
    if recording is not None:
        streamer = RerunStreamer(recording, sim.plant, sim.pairs, t_final=sim.t_final,
                                 initial_state=sim.initial_state, initial_potentials=sim.initial_potentials,
                                 disturbance=sim.disturbance, noise=sim.noise, samples_per_flow=samples_per_flow,
                                 **(rerun_options or {}))
    report, bar = _progress(progress, sim.t_final)
    interrupted = False
    try:
        for c in range(1, chunks + 1):
            term = sim.advance_to(sim.t_final if c == chunks else sim.t_final * c / chunks)
            if streamer is not None and sim.last_chunk is not None:
                spikes, flows = sim.last_chunk
                streamer.send_chunk(spikes=spikes, flows=flows, t_end=sim.time)
            if report is not None:
                report(sim.time, sim.t_final, sim.jumps)
            if term != Termination.RUNNING:
                break
    except KeyboardInterrupt:  # between two engine calls: in a progress report or the streamer
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    result = sim.result()
    if streamer is not None:
        streamer.finish(result)
    if interrupted or result.termination is Termination.INTERRUPTED:
        raise keyboard_interrupt(result, f"interrupted at t = {result.t_end:.6g} after {result.metrics.spikes} spikes")
    return result


def _progress(progress: bool | Callable[[float, float, int], None], t_final: float) -> tuple[Any, Any]:
    """(report(t, t_final, spikes) or None, the bar to close or None)."""
    if not progress:
        return None, None
    if callable(progress):
        return progress, None
    bar = progress_bar("simulating", t_final, unit="s")
    return (lambda t, total, spikes: bar.update(t, spikes=spikes)), bar
