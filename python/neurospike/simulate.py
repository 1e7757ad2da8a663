"""Run the closed loop: validate the inputs, drive the engine chunk by chunk, gather the result."""

from __future__ import annotations

import math
import numbers
import weakref
from collections.abc import Callable, Sequence

import numpy as np

from .neurons import NeuronPair
from .plant import Plant, as_plant
from .result import SimulationResult, SpikeTrain
from .signals import PiecewiseLinear
import neurospike_cpp as _cpp
from neurospike_cpp import Termination

__all__ = ["Simulator", "simulate", "build_system"]

# Termination by its int code, as neurospike_cpp.run returns it: a tuple lookup instead of the
# enum's call.
_TERMINATIONS = tuple(sorted(Termination, key=lambda t: t.value))


def _pairs(pairs) -> tuple[NeuronPair, ...]:
    if isinstance(pairs, NeuronPair):
        return (pairs,)
    try:
        out = tuple(pairs)
    except TypeError:
        raise ValueError(f"pairs must be a NeuronPair or a sequence of them, got {type(pairs).__name__}") from None
    if not out:
        raise ValueError("at least one NeuronPair is required")
    for i, p in enumerate(out):
        if not isinstance(p, NeuronPair):
            raise ValueError(f"pairs[{i}] must be a NeuronPair, got {type(p).__name__}")
    return out


def _vector(value, n: int, name: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        # The common case, checked without the general conversion's copies (and, for the
        # short vectors of a state, without a ufunc and a reduction: a quarter of the cost).
        if not (all(map(math.isfinite, value.tolist())) if n <= 16 else np.isfinite(value).all()):
            raise ValueError(f"{name}[{int(np.argmax(~np.isfinite(value)))}] is not finite")
        return value.copy()
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real vector of length {n}, got {value!r}") from None
    if v.ndim == 0:
        v = v.reshape(1)
    v = v.reshape(-1) if v.ndim == 2 and 1 in v.shape else v
    if v.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {np.shape(value)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}[{int(np.argmax(~np.isfinite(v)))}] is not finite")
    return v


def _positive_time(value, name: str) -> float:
    if type(value) is float and math.isfinite(value) and value > 0:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {v}")
    return v


def build_system(plant: Plant, pairs: Sequence[NeuronPair], *, disturbance=None,
                 disturbance_matrix=None, noise=None):
    """Check a plant, its pairs and signals against each other and build the engine's System.

    Raises
    ------
    ValueError
        If an index is out of range or a signal has the wrong number of channels.
    """
    import neurospike_cpp as cpp

    for k, p in enumerate(pairs):
        if p.output >= plant.noutputs:
            raise ValueError(f"pairs[{k}].output = {p.output} is out of range: the plant has {plant.noutputs} output(s)")
        if p.input >= plant.ninputs:
            raise ValueError(f"pairs[{k}].input = {p.input} is out of range: the plant has {plant.ninputs} input(s)")
    E = None
    if disturbance is not None:
        if not isinstance(disturbance, PiecewiseLinear):
            raise ValueError(f"disturbance must be a neurospike.PiecewiseLinear, got {type(disturbance).__name__}")
        if disturbance_matrix is None:
            E = plant.B
        else:
            try:
                E = np.array(disturbance_matrix, dtype=float)
            except (TypeError, ValueError):
                raise ValueError("disturbance_matrix must be a real matrix") from None
            if E.ndim == 1 and plant.nstates == E.size:
                E = E.reshape(-1, 1)
            if E.ndim != 2 or E.shape[0] != plant.nstates:
                raise ValueError(f"disturbance_matrix must have {plant.nstates} rows, got shape {E.shape}")
            if not np.all(np.isfinite(E)):
                raise ValueError("disturbance_matrix must be finite")
        if E.shape[1] != disturbance.channels:
            raise ValueError(f"disturbance has {disturbance.channels} channel(s) but the disturbance matrix has "
                             f"{E.shape[1]} column(s)")
    elif disturbance_matrix is not None:
        raise ValueError("disturbance_matrix given without a disturbance")
    if noise is not None:
        if not isinstance(noise, PiecewiseLinear):
            raise ValueError(f"noise must be a neurospike.PiecewiseLinear, got {type(noise).__name__}")
        if noise.channels == 1 and plant.noutputs > 1:
            noise = PiecewiseLinear(noise.times, np.repeat(noise.values, plant.noutputs, axis=1), noise.after)
        if noise.channels != plant.noutputs:
            raise ValueError(f"noise has {noise.channels} channel(s) but the plant has {plant.noutputs} output(s)")
    cpairs = [cpp.NeuronPair(alpha=p.alpha, mu=p.mu, delta=p.delta, output=p.output, input=p.input) for p in pairs]
    system = cpp.System(A=plant.A, B=plant.B, C=plant.C, pairs=cpairs, E=E,
                        disturbance=disturbance._engine() if disturbance is not None else None,
                        noise=noise._engine() if noise is not None else None)
    return system, E, noise


# Engine systems of signal-free runs, per plant and pairs: a System is immutable once built,
# and building and validating it is a large share of a short run's cost. Weak keys, so that a
# cached System lives no longer than its plant.
_SYSTEMS: "weakref.WeakKeyDictionary[Plant, dict]" = weakref.WeakKeyDictionary()


def _cached_system(plant: Plant, pairs: tuple):
    per_plant = _SYSTEMS.get(plant)
    if per_plant is None:
        per_plant = _SYSTEMS[plant] = {}
    entry = per_plant.get(pairs)
    if entry is None:
        if len(per_plant) >= 64:  # a sweep over pairs on one plant: keep the cache small
            per_plant.clear()
        system, _, _ = build_system(plant, pairs)
        alpha = np.array([p.alpha for p in pairs], dtype=float).reshape(len(pairs), 2)
        inputs = np.array([p.input for p in pairs], dtype=np.int64)
        alpha.setflags(write=False)
        inputs.setflags(write=False)
        entry = per_plant[pairs] = (system, alpha, inputs)
    return entry


class Simulator:
    """A hybrid arc advanced incrementally, keeping its state between calls.

    Takes the same arguments as :func:`simulate` (without the chunking, progress and
    recording options). ``advance_to(t)`` runs the engine with the GIL released; Ctrl-C stops
    it promptly with termination ``INTERRUPTED``, keeping the events so far.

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

    def __init__(self, plant, pairs, t_final, initial_state, *, initial_potentials=None,
                 max_jumps: int = 10**7, state_bound: float = 1e150, disturbance=None,
                 disturbance_matrix=None, noise=None, record_events: bool = True,
                 window_start: float | None = None):
        import neurospike_cpp as cpp

        run = _validate(plant, pairs, t_final, initial_state, initial_potentials, max_jumps, state_bound,
                        disturbance, disturbance_matrix, noise, record_events, window_start)
        self._run = run
        self.plant, self.pairs, self.t_final = run.plant, run.pairs, run.t_final
        self.initial_state, self.initial_potentials = run.x0, run.xi0
        self.disturbance, self.noise, self.disturbance_matrix = run.disturbance, run.noise, run.E
        self.record_events = run.record
        self._system = run.system
        self._sim = cpp.Simulator(run.system, run.x0, run.xi0, **run.engine_options())
        self._spikes, self._segments = [], []
        self._new = None

    @property
    def time(self) -> float:
        """Time reached."""
        return float(self._sim.time)

    @property
    def jumps(self) -> int:
        """Jumps (spikes) so far."""
        return int(self._sim.jumps)

    @property
    def termination(self):
        """Why the run stopped, or ``Termination.RUNNING``."""
        return self._sim.termination

    def advance_to(self, t: float):
        """Advance to ``min(t, t_final)`` or until the run terminates; return the termination.

        Raises
        ------
        ValueError
            If ``t`` is NaN.
        """
        t = float(t)
        if math.isnan(t):
            raise ValueError("advance_to: t is NaN")
        term = self._sim.advance_to(t)
        sp, sg = self._sim.take_spikes(), self._sim.take_segments()
        if self.record_events:
            self._spikes.append(sp)
            self._segments.append(sg)
        self._new = (sp, sg)
        return term

    def result(self) -> SimulationResult:
        """The arc so far as a :class:`SimulationResult`."""
        sim = self._sim
        dim = sim.dim
        sp = _concat(self._spikes, dim)
        seg = _concat_segments(self._segments, dim, len(sim.watched)) if self.record_events and self._segments else None
        return _result(self._run, sim.termination, float(sim.time), np.array(sim.state), np.array(sim.potentials),
                       dict(sim.metrics), sp, seg)


class _Run:
    """The validated arguments of one run, shared by :class:`Simulator` and :func:`simulate`."""

    __slots__ = ("plant", "pairs", "t_final", "x0", "xi0", "max_jumps", "state_bound", "window_start",
                 "disturbance", "noise", "E", "record", "system", "alpha", "inputs")

    def engine_options(self) -> dict:
        return {"t_final": self.t_final, "max_jumps": self.max_jumps, "state_bound": self.state_bound,
                "record": self.record, "window_start": self.window_start}


def _validate(plant, pairs, t_final, initial_state, initial_potentials, max_jumps, state_bound,
              disturbance, disturbance_matrix, noise, record_events, window_start) -> _Run:
    run = _Run()
    run.plant = plant = as_plant(plant)
    run.pairs = pairs = _pairs(pairs)
    run.t_final = t_final = _positive_time(t_final, "t_final")
    run.x0 = _vector(initial_state, plant.nstates, "initial_state")
    K = len(pairs)
    if initial_potentials is None:
        xi0 = np.zeros((K, 2))
    else:
        try:
            xi0 = np.array(initial_potentials, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("initial_potentials must be a real (K, 2) array") from None
        if xi0.shape == (2,) and K == 1:
            xi0 = xi0.reshape(1, 2)
        if xi0.shape != (K, 2):
            raise ValueError(f"initial_potentials must have shape ({K}, 2), got {xi0.shape}")
        if not np.all(np.isfinite(xi0)) or np.any(xi0 < 0):
            raise ValueError("initial_potentials must be finite and >= 0")
    run.xi0 = xi0
    if type(max_jumps) is not int and (isinstance(max_jumps, bool) or not isinstance(max_jumps, numbers.Integral)) \
            or max_jumps < 0:
        raise ValueError(f"max_jumps must be a non-negative integer, got {max_jumps!r}")
    run.max_jumps = min(int(max_jumps), 2**63 - 1)  # beyond 64 bits: no limit in practice
    try:
        state_bound = float(state_bound)
    except (TypeError, ValueError):
        raise ValueError(f"state_bound must be a number, got {state_bound!r}") from None
    if not state_bound > 0:
        raise ValueError(f"state_bound must be > 0, got {state_bound}")
    run.state_bound = state_bound
    ws = t_final / 2 if window_start is None else float(window_start)
    if not math.isfinite(ws):
        raise ValueError(f"window_start must be finite, got {ws}")
    run.window_start = ws
    if disturbance is None and disturbance_matrix is None and noise is None:
        run.system, run.alpha, run.inputs = _cached_system(plant, pairs)
        run.E = None
    else:
        run.system, run.E, noise = build_system(plant, pairs, disturbance=disturbance,
                                                disturbance_matrix=disturbance_matrix, noise=noise)
        run.alpha = np.array([p.alpha for p in pairs], dtype=float).reshape(len(pairs), 2)
        run.inputs = np.array([p.input for p in pairs], dtype=np.int64)
    run.disturbance, run.noise = disturbance, noise
    run.record = bool(record_events)
    return run


def _result(run: _Run, termination, t_end: float, state, potentials, metrics: dict, sp,
            seg: dict | None) -> SimulationResult:
    plant = run.plant
    if type(sp) is tuple:  # from neurospike_cpp.run: read-only arrays, int64 indices
        spikes = SpikeTrain._from_engine(*sp, plant.B, run.alpha, run.inputs, plant.nstates)
        termination = _TERMINATIONS[termination]
    else:
        spikes = SpikeTrain(sp["time"], sp["pair"], sp["neuron"], sp["jump"], sp["z_before"], B=plant.B,
                            alpha=run.alpha, inputs=run.inputs, nstates=plant.nstates)
    return SimulationResult._make({
        "plant": plant, "pairs": run.pairs, "spikes": spikes, "termination": termination,
        "t_final": run.t_final, "t_end": t_end, "initial_state": run.x0, "final_state": state,
        "initial_potentials": run.xi0, "final_potentials": potentials, "metrics": metrics,
        "disturbance": run.disturbance, "noise": run.noise, "disturbance_matrix": run.E,
        "_system": run.system, "_segments": seg})


def simulate(plant, pairs, t_final, initial_state, *, initial_potentials=None,
             max_jumps: int = 10**7, state_bound: float = 1e150, disturbance=None,
             disturbance_matrix=None, noise=None, record_events: bool = True,
             window_start: float | None = None, progress: bool | Callable = False,
             recording=None, samples_per_flow: int = 16, rerun_options: dict | None = None,
             chunks: int | None = None) -> SimulationResult:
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
        Stop when max |x_i| exceeds it (termination ``STATE_BOUND``). The default stops a
        diverging run long before its spikes, ever more frequent, would overflow; with
        ``math.inf`` a run is stopped when its state overflows (``NON_FINITE``).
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
        :mod:`neurospike.rerun_log`).
    samples_per_flow : int, default 16
        With ``recording``: samples logged strictly inside every flow interval.
    rerun_options : dict, optional
        With ``recording``: further keyword arguments of
        :class:`neurospike.rerun_log.RerunStreamer` (``zoom``, ``max_rows``, ``stats``, ...).
    chunks : int, optional
        Number of chunks the horizon is cut into (default 1, or 200 with progress or
        recording). The result does not depend on it.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        On any invalid input, before any work is done.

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
    if type(chunks) is not int and (isinstance(chunks, bool) or not isinstance(chunks, numbers.Integral)) \
            or chunks < 1:
        raise ValueError(f"chunks must be a positive integer, got {chunks!r}")
    if recording is not None and not record_events:
        raise ValueError("recording= needs the flow segments: use record_events=True")
    if rerun_options is not None and recording is None:
        raise ValueError("rerun_options given without a recording")
    if chunks == 1 and not progress and recording is None:
        # One engine call for the whole run: on short runs each crossing into the engine
        # costs about as much as a hundred spikes.
        run = _validate(plant, pairs, t_final, initial_state, initial_potentials, max_jumps, state_bound,
                        disturbance, disturbance_matrix, noise, record_events, window_start)
        out = _cpp.run(run.system, run.x0, run.xi0, run.t_final, run.max_jumps, run.state_bound, run.record,
                      run.window_start)  # positional: keyword matching costs a microsecond here
        return _result(run, *out)
    sim = Simulator(plant, pairs, t_final, initial_state, initial_potentials=initial_potentials,
                    max_jumps=max_jumps, state_bound=state_bound, disturbance=disturbance,
                    disturbance_matrix=disturbance_matrix, noise=noise, record_events=record_events,
                    window_start=window_start)
    streamer = None
    if recording is not None:
        from .rerun_log import RerunStreamer

        streamer = RerunStreamer(recording, sim.plant, sim.pairs, t_final=sim.t_final,
                                 initial_state=sim.initial_state, initial_potentials=sim.initial_potentials,
                                 disturbance=sim.disturbance, noise=sim.noise, samples_per_flow=samples_per_flow,
                                 **(rerun_options or {}))
    bar = _progress(progress, sim.t_final)
    try:
        for c in range(1, int(chunks) + 1):
            target = sim.t_final if c == chunks else sim.t_final * c / chunks
            term = sim.advance_to(target)
            if streamer is not None:
                sp, sg = sim._new
                streamer.send_chunk(system=sim._system, spikes=sp, segments=sg, t_end=sim.time,
                                    state=np.asarray(sim._sim.augmented_state))
            if bar is not None:
                bar(sim.time, sim.t_final, sim.jumps)
            if term != Termination.RUNNING:
                break
    finally:
        if bar is not None and hasattr(bar, "close"):
            bar.close()
    result = sim.result()
    if streamer is not None:
        streamer.finish(result)
    return result


def _concat(parts, dim):
    if len(parts) == 1:
        return parts[0]
    if not parts:
        return {"time": np.zeros(0), "pair": np.zeros(0, np.int64), "neuron": np.zeros(0, np.int64),
                "jump": np.zeros(0, np.int64), "z_before": np.zeros((0, dim))}
    out = {k: np.concatenate([p[k] for p in parts]) for k in ("time", "pair", "neuron", "jump")}
    out["z_before"] = np.concatenate([p["z_before"].reshape(-1, dim) for p in parts], axis=0)
    return out


def _concat_segments(parts, dim, nw):
    if len(parts) == 1:
        return parts[0]
    return {"time": np.concatenate([p["time"] for p in parts]),
            "z": np.ascontiguousarray(np.concatenate([p["z"].reshape(-1, dim) for p in parts], axis=0)),
            "sign": np.ascontiguousarray(np.concatenate([p["sign"].reshape(-1, nw) for p in parts], axis=0))}


def _spike_train(sp, plant: Plant, pairs, n: int) -> SpikeTrain:
    alpha = np.array([p.alpha for p in pairs], dtype=float).reshape(len(pairs), 2)
    inputs = np.array([p.input for p in pairs], dtype=np.int64)
    return SpikeTrain(sp["time"], sp["pair"], sp["neuron"], sp["jump"], sp["z_before"],
                      B=plant.B, alpha=alpha, inputs=inputs, nstates=n)


def _progress(progress, t_final):
    if not progress:
        return None
    if callable(progress):
        return progress
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn("simulating"), BarColumn(), TextColumn("t = {task.completed:.3g} / {task.total:.3g}"),
                   TextColumn("{task.fields[spikes]} spikes"), TimeRemainingColumn(), transient=True)
    task = bar.add_task("run", total=t_final, spikes=0)
    bar.start()

    class _Bar:
        def __call__(self, t, total, spikes):
            bar.update(task, completed=t, spikes=spikes)

        def close(self):
            bar.stop()

    return _Bar()
