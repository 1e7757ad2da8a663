"""The engine adapter: the only module that imports :mod:`neurospike_cpp`.

It turns model objects (plant, pairs, signals) into the engine's ``System``, drives the
engine, and wraps what comes back. It is also the only code that knows the engine's layouts:
the augmented state ``z = [x; xi (pair-major, neuron 1 then 2); c]`` of its logs, and the flow
segments from which the arc is sampled exactly. Everything above it sees :class:`SpikeLog`
(spikes with their pre-jump states and potentials) and :class:`FlowRecord` (an opaque record
of the flows, with a ``sample`` method).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

import neurospike_cpp as _cpp
from neurospike_cpp import BatchResult, Metrics, RandomSignal, System, Termination

from .errors import InvalidInputError

if TYPE_CHECKING:
    from .neurons import NeuronPair
    from .plant import Plant
    from .signals import PiecewiseLinear

__all__ = ["BatchResult", "FlowRecord", "Metrics", "RandomSignal", "Samples", "SpikeLog", "Stepper", "System",
           "Termination", "build_system", "metrics_from_state", "run", "run_batch", "run_sweep", "termination", "auto_flow",
           "flow_names"]

# Termination by its int code, as the engine returns it: a tuple lookup instead of the enum's call.
_TERMINATIONS = tuple(sorted(Termination, key=lambda t: t.value))


def metrics_from_state(state: Sequence) -> Metrics:
    """Metrics from the tuple ``Metrics.__getstate__`` gives (a saved run's)."""
    m = Metrics.__new__(Metrics)
    m.__setstate__(tuple(state))
    return m


def termination(code: int) -> Termination:
    """The :class:`Termination` of an engine int code."""
    return _TERMINATIONS[code]


def build_system(plant: Plant, pairs: Sequence[NeuronPair], *, disturbance_matrix: np.ndarray | None = None,
                 disturbance: PiecewiseLinear | None = None, noise: PiecewiseLinear | None = None) -> System:
    """The engine's ``System`` of checked model objects (the engine validates it again)."""
    cpairs = [_cpp.NeuronPair(alpha=p.alpha, mu=p.mu, delta=p.delta, output=p.output, input=p.input) for p in pairs]
    return System(A=plant.A, B=plant.B, C=plant.C, pairs=cpairs, E=disturbance_matrix,
                  disturbance=_signal(disturbance), noise=_signal(noise))


def _signal(sig: PiecewiseLinear | None) -> _cpp.PiecewiseLinear | None:
    if sig is None:
        return None
    return _cpp.PiecewiseLinear(times=sig.times, values=sig.values, zero_after=sig.after == "zero")


class SpikeLog:
    """Spikes as the engine logged them: time, pair, neuron, jump (read-only arrays, int64
    indices) and the augmented state just before each jump, decoded on request."""

    __slots__ = ("time", "pair", "neuron", "jump", "_z", "_n", "_K")

    def __init__(self, time: np.ndarray, pair: np.ndarray, neuron: np.ndarray, jump: np.ndarray, z: np.ndarray,
                 n: int, K: int) -> None:
        self.time, self.pair, self.neuron, self.jump, self._z, self._n, self._K = time, pair, neuron, jump, z, n, K

    def __len__(self) -> int:
        return int(self.time.size)

    def state_before(self) -> np.ndarray:
        """x(t_j, j-1), shape (N, n): a fresh array."""
        return np.array(self._z[:, :self._n])

    def potentials_before(self) -> np.ndarray:
        """The potentials just before each jump, shape (N, K, 2): a fresh array."""
        n, K = self._n, self._K
        return np.array(self._z[:, n:n + 2 * K]).reshape(len(self), K, 2)

    def after(self, system: System) -> tuple[np.ndarray, np.ndarray]:
        """(x(t_j, j) (N, n), potentials just after each jump (N, K, 2)): the engine's own jump
        map (``neurospike_cpp.apply_jumps``) applied to the states logged before each jump."""
        n, K = self._n, self._K
        z = _cpp.apply_jumps(system, self._z, self.pair, self.neuron)
        return z[:, :n], z[:, n:n + 2 * K].reshape(len(self), K, 2)

    def __getstate__(self) -> tuple:
        return (self.time, self.pair, self.neuron, self.jump, self._z, self._n, self._K)

    def __setstate__(self, state: tuple) -> None:
        self.time, self.pair, self.neuron, self.jump, self._z, self._n, self._K = state

    @classmethod
    def concatenate(cls, logs: Sequence[SpikeLog], n: int, K: int, dim: int) -> SpikeLog:
        """The logs one after the other."""
        if len(logs) == 1:
            return logs[0]
        if not logs:
            e = np.zeros(0, np.int64)
            return cls(np.zeros(0), e, e, e, np.zeros((0, dim)), n, K)
        time, pair, neuron, jump = (np.concatenate([getattr(g, k) for g in logs]) for k in ("time", "pair", "neuron", "jump"))
        return cls(time, pair, neuron, jump, np.concatenate([g._z for g in logs], axis=0), n, K)


class Samples(NamedTuple):
    """Exact values of the arc at sorted times (post-jump values at a jump instant)."""

    states: np.ndarray  # (n, T)
    outputs: np.ndarray  # (p, T), measured: C x + w
    true_outputs: np.ndarray  # (p, T), C x
    potentials: np.ndarray  # (K, 2, T)


class FlowRecord:
    """The engine's record of a run's flows: the start of every flow segment (after each jump
    instant, output sign switch and signal breakpoint). Between consecutive starts the flow is
    one fixed linear flow, so the arc is known exactly everywhere from it.

    ``segment_times`` and ``output_signs`` are the segments' start times and the signs of the
    watched outputs on each; ``flow`` is the flow method every segment took ("taylor",
    "modal" or "block"), with which :meth:`sample` gives exact values: the run's own flow, never a new
    choice of ``flow="auto"``.
    """

    __slots__ = ("system", "_time", "_z", "_sign", "flow")

    def __init__(self, system: System, time: np.ndarray, z: np.ndarray, sign: np.ndarray, flow: Any) -> None:
        self.system, self._time, self._z, self._sign = system, time, z, sign
        self.flow = flow if isinstance(flow, str) else _FLOW_NAMES[flow]
        if self.flow not in _FLOW_METHODS or self.flow == "auto":
            raise InvalidInputError(f"a flow record's flow must be a method a run takes, got {flow!r}")

    def __getstate__(self) -> tuple:
        return (self.system, self._time, self._z, self._sign, self.flow)

    def __setstate__(self, state: tuple) -> None:
        self.system, self._time, self._z, self._sign, self.flow = state

    def __len__(self) -> int:
        return int(self._time.size)

    @property
    def nbytes(self) -> int:
        """Memory held by the record's arrays."""
        return int(self._time.nbytes + self._z.nbytes + self._sign.nbytes)

    @property
    def segment_times(self) -> np.ndarray:
        """Start time of every flow segment, shape (S,)."""
        return self._time

    @property
    def output_signs(self) -> np.ndarray:
        """Sign (-1, 0, +1) of every watched output on every segment, shape (S, watched)."""
        return self._sign

    def sample(self, times: np.ndarray, t_end: float) -> Samples:
        """Exact values at the sorted ``times`` within [segment_times[0], t_end]."""
        T = len(times)
        system = self.system
        n, K, p = system.nstates, system.npairs, system.C.shape[0]
        if T == 0:
            return Samples(np.empty((n, 0)), np.empty((p, 0)), np.empty((p, 0)), np.empty((K, 2, 0)))
        out = _cpp.sample_arc(system, self._time, self._z, self._sign, t_end, times, flow=_FLOW_METHODS[self.flow])
        return Samples(np.ascontiguousarray(out["states"].T), np.ascontiguousarray(out["outputs"].T),
                       np.ascontiguousarray(out["true_outputs"].T), out["potentials"].T.reshape(K, 2, T))

    def covering(self, t0: float, t1: float) -> FlowRecord:
        """The segments that cover [t0, t1] (what sampling there needs; cheap to pass on)."""
        i0 = max(int(np.searchsorted(self._time, t0, side="right")) - 1, 0)
        i1 = max(int(np.searchsorted(self._time, t1, side="right")), i0 + 1)
        return FlowRecord(self.system, self._time[i0:i1], self._z[i0:i1], self._sign[i0:i1], self.flow)

    def last(self) -> FlowRecord:
        """The last segment only: what continues the arc after the time reached."""
        return FlowRecord(self.system, self._time[-1:], self._z[-1:], self._sign[-1:], self.flow)

    @classmethod
    def concatenate(cls, records: Sequence[FlowRecord]) -> FlowRecord:
        """The records one after the other (of one run, in order)."""
        if len(records) == 1:
            return records[0]
        flows = {r.flow for r in records}
        if len(flows) != 1:
            raise InvalidInputError(f"records of one run take one flow method, got {sorted(flows)}")
        return cls(records[0].system, np.concatenate([r._time for r in records]),
                   np.ascontiguousarray(np.concatenate([r._z for r in records], axis=0)),
                   np.ascontiguousarray(np.concatenate([r._sign for r in records], axis=0)), records[0].flow)


# The engine's methods by name, from its enum (itself built from the engine's METHODS table).
_FLOW_METHODS = {m.name.lower(): m for m in _cpp.FlowMethod}
_FLOW_NAMES = {m: name for name, m in _FLOW_METHODS.items()}


def flow_method(name: Any) -> str:
    """``name`` checked as one of the engine's flow methods (:class:`~neurospike.errors.InvalidInputError`
    otherwise)."""
    if not isinstance(name, str) or name not in _FLOW_METHODS:
        raise InvalidInputError(f"flow must be one of {sorted(_FLOW_METHODS)}, got {name!r}")
    return name


def _refusal(e: ValueError) -> Exception:
    """A forced flow method's refusal of the plant (the engine words it "flow='modal' refuses this
    plant (...)", flow.cpp) as the bad input it is; any other error as it came."""
    return InvalidInputError(str(e)) if str(e).startswith("flow='") else e


def run(system: System, initial_state: np.ndarray, initial_potentials: np.ndarray, t_final: float, max_jumps: int,
        state_bound: float, record: bool, window_start: float, flow: str = "auto", stop_diverged: bool = True
        ) -> tuple[Termination, float, np.ndarray, np.ndarray, Metrics, SpikeLog, FlowRecord | None, str]:
    """A whole run in one engine call: (termination, t_end, state, potentials, metrics, spikes,
    flow record or None without ``record``, the flow method the run took)."""
    # Positional: keyword matching costs a microsecond here.
    try:
        code, t_end, state, potentials, metrics, sp, seg, method = _cpp.run(
            system, initial_state, initial_potentials, t_final, max_jumps, state_bound, record, window_start,
            _FLOW_METHODS[flow], stop_diverged)
    except ValueError as e:
        raise _refusal(e) from None
    spikes = SpikeLog(sp[0], sp[1], sp[2], sp[3], sp[4], system.nstates, system.npairs)
    return (_TERMINATIONS[code], t_end, state, potentials, metrics, spikes,
            None if seg is None else FlowRecord(system, *seg), _FLOW_NAMES[method])


def auto_flow(system: System) -> tuple[str, str]:
    """The flow method ``flow="auto"`` takes for ``system`` and why it declined the other
    ("" if it declined none): what a run records, for a record saved without it."""
    method, reason = _cpp.auto_flow(system)
    return _FLOW_NAMES[method], reason


class Stepper:
    """The engine's incremental simulator: advance, then take the spikes and flows logged since."""

    def __init__(self, system: System, initial_state: np.ndarray, initial_potentials: np.ndarray, *,
                 t_final: float, max_jumps: int, state_bound: float, record: bool, window_start: float,
                 flow: str = "auto", stop_diverged: bool = True) -> None:
        self.system = system
        try:
            self._sim = _cpp.Simulator(system, initial_state, initial_potentials, t_final=t_final,
                                       max_jumps=max_jumps, state_bound=state_bound, record=record,
                                       window_start=window_start, flow=_FLOW_METHODS[flow],
                                       stop_diverged=stop_diverged)
        except ValueError as e:
            raise _refusal(e) from None
        self._n, self._K = system.nstates, system.npairs

    def advance_to(self, t: float) -> Termination:
        """Advance to ``min(t, t_final)`` with the GIL released (Ctrl-C stops with INTERRUPTED)."""
        return self._sim.advance_to(t)

    def take(self) -> tuple[SpikeLog, FlowRecord]:
        """The spikes and flow segments logged since the last call (cleared from the engine)."""
        sim = self._sim
        t, pair, neuron, jump, z = sim.take_spikes()
        return SpikeLog(t, pair, neuron, jump, z, self._n, self._K), FlowRecord(self.system, *sim.take_segments())

    @property
    def dim(self) -> int:
        """Length of the engine's augmented state."""
        return self._sim.dim

    @property
    def flow(self) -> str:
        """The flow method the run takes: "taylor", "modal" or "block"."""
        return _FLOW_NAMES[self._sim.flow]

    @property
    def flow_declined(self) -> str:
        """With ``flow="auto"``: why the method not taken was declined ("" otherwise)."""
        return self._sim.flow_declined

    @property
    def time(self) -> float:
        return self._sim.time

    @property
    def jumps(self) -> int:
        return self._sim.jumps

    @property
    def steps(self) -> int:
        return self._sim.steps

    @property
    def termination(self) -> Termination:
        return self._sim.termination

    @property
    def state(self) -> np.ndarray:
        return np.array(self._sim.state)

    @property
    def potentials(self) -> np.ndarray:
        return np.array(self._sim.potentials)

    @property
    def metrics(self) -> Metrics:
        return self._sim.metrics


def run_batch(systems: Sequence[System], initial_states: np.ndarray, *, initial_potentials: np.ndarray | None,
              t_final: np.ndarray, max_jumps: int, state_bound: float, window_start: np.ndarray, workers: int,
              keep_events: Sequence[int], progress: Callable[[int, int], None] | None,
              flow: str = "auto") -> BatchResult:
    """Many runs on C++ threads with the GIL released (see ``neurospike_cpp.run_batch``);
    ``flow`` (checked by :func:`flow_method`) for every run, each run's method in
    ``BatchResult.flow`` (read with :func:`flow_names`)."""
    return _cpp.run_batch(list(systems), np.asfortranarray(initial_states, dtype=float),
                          initial_potentials=None if initial_potentials is None
                          else np.ascontiguousarray(initial_potentials, dtype=float),
                          t_final=np.ascontiguousarray(t_final, dtype=float), max_jumps=max_jumps,
                          state_bound=state_bound, window_start=np.ascontiguousarray(window_start, dtype=float),
                          workers=workers, keep_events=list(keep_events), progress=progress,
                          flow=_FLOW_METHODS[flow_method(flow)])


def flow_names(codes: np.ndarray) -> np.ndarray:
    """``BatchResult.flow`` (int codes) as method names ("taylor", "modal", "block"; "" for a run that
    could not be made)."""
    names = {int(m.value): ("" if m == _cpp.FlowMethod.AUTO else name) for name, m in _FLOW_METHODS.items()}
    return np.array([names[int(c)] for c in np.asarray(codes)], dtype=object)


def run_sweep(base: System, initial_states: np.ndarray, *, t_final: np.ndarray, window_start: np.ndarray,
              max_jumps: int, state_bound: float, alpha: np.ndarray | None = None, mu: np.ndarray | None = None,
              delta: np.ndarray | None = None, initial_potentials: np.ndarray | None = None,
              matrix_entries: Sequence[tuple[str, int, int]] = (), matrix_values: np.ndarray | None = None,
              noise: RandomSignal | None = None, disturbance: RandomSignal | None = None, workers: int = 0,
              keep_events: Sequence[int] = (), progress: Callable[[int, int], None] | None = None,
              flow: str = "auto") -> BatchResult:
    """The rows of a sweep as columns: each row's System is ``base`` with its values, made by the
    engine on its worker thread (see ``neurospike_cpp.run_sweep``); no Python object per row.
    ``flow`` as in :func:`run_batch`."""
    def col(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else np.ascontiguousarray(a, dtype=float)

    return _cpp.run_sweep(base, np.ascontiguousarray(initial_states, dtype=float), t_final=col(t_final),
                          window_start=col(window_start), max_jumps=max_jumps, state_bound=state_bound,
                          alpha=col(alpha), mu=col(mu), delta=col(delta), initial_potentials=col(initial_potentials),
                          matrix_entries=list(matrix_entries), matrix_values=col(matrix_values), noise=noise,
                          disturbance=disturbance, workers=workers, keep_events=list(keep_events), progress=progress,
                          flow=_FLOW_METHODS[flow_method(flow)])
