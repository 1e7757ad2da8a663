"""Results of a simulation: the spike train, exact samples of the arc and the hybrid arc.

Array convention
----------------
One convention for every array neurospike returns, python-control's time-series convention
(``control.timeresp``): a series over time has time as its **last** axis. So
``TimeResponse.states`` is (n, T), ``outputs`` (p, T), ``potentials`` (K, 2, T), and
``HybridArc`` likewise over its M points; ``time`` is (T,). ``states[i]`` is state i over time,
``states[:, k]`` the whole state at ``time[k]``.

A :class:`SpikeTrain` is not a time series but a table of events, one **row** per spike
(deliberately, like the rows of a log or a DataFrame: ``state_before[j]`` is the state before
spike j): ``state_before`` and ``state_after`` are (N, n), ``potentials_before`` and
``potentials_after`` (N, K, 2); ``state_before.T`` is the (n, N) series of those points.
Every docstring that gives a shape refers to this section.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .arc import HybridArc, Regime, figures, hybrid_arc, regime
from .engine import FlowRecord, Metrics, SpikeLog, System, Termination
from .errors import InvalidInputError

__all__ = ["SpikeTrain", "TimeResponse", "HybridArc", "SimulationResult"]


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class SpikeTrain:
    """Every spike of a run, in order of occurrence (one row per jump: see the array
    convention of :mod:`neurospike.result`).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Spike times t_j.
    pair : ndarray of int64, shape (N,)
        Index of the neuron pair that fired.
    neuron : ndarray of int64, shape (N,)
        1 (listens to +y, negative spike) or 2 (listens to -y, positive spike).
    jump : ndarray of int64, shape (N,)
        Hybrid jump counter j after the spike (1 for the first).
    input : ndarray, shape (N,)
        Signed amplitude of the spike: -alpha_1 or +alpha_2.
    state_before, state_after : ndarray, shape (N, n)
        x(t_j, j-1) and x(t_j, j).
    potentials_before, potentials_after : ndarray, shape (N, K, 2)

    All arrays are read-only; the derived ones are computed on first access, so that short
    runs pay only for what they read.
    """

    def __init__(self, log: SpikeLog, system: System, alpha: np.ndarray) -> None:
        # The engine's arrays are already read-only with int64 indices.
        self.time, self.pair, self.neuron, self.jump = log.time, log.pair, log.neuron, log.jump
        self._log, self._system, self._alpha = log, system, alpha
        self._cache: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return int(self.time.size)

    def __repr__(self) -> str:
        return f"SpikeTrain({len(self)} spikes)"

    @property
    def engine_log(self) -> SpikeLog:
        """The engine's log these arrays come from (what :func:`neurospike.save` writes)."""
        return self._log

    def _get(self, key: str, make: Callable[[], np.ndarray]) -> np.ndarray:
        if key not in self._cache:
            self._cache[key] = _ro(make())
        return self._cache[key]

    @property
    def input(self) -> np.ndarray:
        a = self._alpha
        return self._get("input", lambda: np.where(self.neuron == 1, -a[self.pair, 0], a[self.pair, 1])
                         if len(self) else np.zeros(0))

    @property
    def state_before(self) -> np.ndarray:
        return self._get("xb", self._log.state_before)

    def _after(self) -> None:
        # The jump map (the paper's eq. (3)) is the engine's, applied to the logged states.
        xa, pa = self._log.after(self._system)
        self._cache["xa"], self._cache["pa"] = _ro(xa), _ro(pa)

    @property
    def state_after(self) -> np.ndarray:
        if "xa" not in self._cache:
            self._after()
        return self._cache["xa"]

    @property
    def potentials_before(self) -> np.ndarray:
        return self._get("pb", self._log.potentials_before)

    @property
    def potentials_after(self) -> np.ndarray:
        if "pa" not in self._cache:
            self._after()
        return self._cache["pa"]

    def inter_spike_times(self) -> np.ndarray:
        """Differences of consecutive spike times, shape (N - 1,)."""
        return np.diff(self.time)


@dataclass(frozen=True, eq=False)
class TimeResponse:
    """Exact values of the arc at given times, in python-control's (channels, times) layout
    (the array convention of :mod:`neurospike.result`).

    Attributes
    ----------
    time : ndarray, shape (T,)
    states : ndarray, shape (n, T)
    outputs : ndarray, shape (p, T)
        Measured outputs y = C x + w (what the neurons integrate).
    true_outputs : ndarray, shape (p, T)
        C x, without measurement noise.
    potentials : ndarray, shape (K, 2, T)
    disturbance : ndarray, shape (channels, T) or None
    noise : ndarray, shape (p, T) or None
    """

    time: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    true_outputs: np.ndarray
    potentials: np.ndarray
    disturbance: np.ndarray | None = None
    noise: np.ndarray | None = None

    def to_control(self, *, state_labels: Any = None, output_labels: Any = None) -> Any:
        """This response as a :class:`control.TimeResponseData` (states and measured outputs),
        its signals named ``state_labels`` / ``output_labels`` (default python-control's)."""
        import control as ct

        # The spiking input is a train of impulses, which has no sampled values: inputs=None.
        return ct.TimeResponseData(self.time, self.outputs, self.states, None,
                                   issiso=self.outputs.shape[0] == 1, title="neurospike arc",
                                   sysname="neurospike",
                                   state_labels=None if state_labels is None else list(state_labels),
                                   output_labels=None if output_labels is None else list(output_labels))


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Outcome of :func:`neurospike.simulate`. Picklable (the engine's record pickles by value).

    Attributes
    ----------
    plant : Plant
    pairs : tuple of NeuronPair
    spikes : SpikeTrain
    termination : Termination
        Why the run stopped (``T_FINAL``, ``MAX_JUMPS``, ``STATE_BOUND``, ``NON_FINITE``,
        ``INTERRUPTED``, ``DIVERGED``).
    t_final : float
        The requested horizon.
    t_end : float
        The time reached.
    initial_state, final_state : ndarray, shape (n,)
    initial_potentials, final_potentials : ndarray, shape (K, 2)
    metrics : neurospike_cpp.Metrics
        Summaries computed by the engine while it ran, read as a mapping or by attribute:
        spikes, min_isi, min_isi_window, max_abs_x_window (the sup of ``|x_i|`` over
        ``t >= window_start``: jump sides, step ends and the turning points between them),
        max_abs_y_window (jump sides and step ends), last_spike_time, window_start, max_abs_x
        (the same sup as max_abs_x_window over the whole run). The figures
        to show are :meth:`summary`'s (:func:`neurospike.arc.figures`), built from these.
    disturbance, noise : PiecewiseLinear or None
    disturbance_matrix : ndarray or None
    flow_record : FlowRecord or None
        The engine's record of the flows, from which ``sample`` computes exact values (by the
        run's own flow method, ``flow_record.flow``); None for runs made with
        ``record_events=False``.
    flow : str
        The flow method the run took, "taylor", "modal" or "block" (``flow="auto"`` resolved); "" for a
        result made by hand without one.
    """

    plant: Any
    pairs: tuple
    spikes: SpikeTrain
    termination: Termination
    t_final: float
    t_end: float
    initial_state: np.ndarray
    final_state: np.ndarray
    initial_potentials: np.ndarray
    final_potentials: np.ndarray
    metrics: Metrics
    disturbance: Any = None
    noise: Any = None
    disturbance_matrix: np.ndarray | None = None
    flow_record: FlowRecord | None = None
    flow: str = ""

    def __repr__(self) -> str:
        n, K = int(np.size(self.initial_state)), len(self.pairs)
        return (f"<SimulationResult: {len(self.spikes)} spikes, {self.termination.name} at t = {self.t_end:.6g}"
                f" (t_final {self.t_final:.6g}), {n} state{'s' * (n != 1)}, {K} pair{'s' * (K != 1)}"
                f"{'' if self.recorded else ', metrics only'}>")

    def _repr_html_(self) -> str:
        """A table of :meth:`summary` for Jupyter."""
        rows = self.summary() if self.recorded else {"spikes": len(self.spikes),
                                                     "termination": self.termination.name.lower(),
                                                     "t_end": self.t_end}
        cells = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(_fmt_cell(v))}</td></tr>"
                        for k, v in rows.items())
        return f"<table><caption>{html.escape(repr(self))}</caption>{cells}</table>"

    @classmethod
    def from_fields(cls, fields: dict) -> "SimulationResult":
        """A result from a dict naming every field, already checked (what the simulator builds).

        Installing the dict directly skips the frozen dataclass's per-field
        ``object.__setattr__`` calls, a visible share of a short run.
        """
        obj = object.__new__(cls)
        object.__setattr__(obj, "__dict__", fields)
        return obj

    @property
    def recorded(self) -> bool:
        """False for runs made with ``record_events=False`` (only metrics were kept)."""
        return self.flow_record is not None

    def _record(self, what: str) -> FlowRecord:
        if self.flow_record is None:
            raise InvalidInputError(f"{what} needs the event log; simulate with record_events=True")
        return self.flow_record

    def sample(self, timepts: Any) -> TimeResponse:
        """Exact x, y, and potentials at ``timepts`` (within [0, t_end]), as (channels, T)
        arrays (the array convention of :mod:`neurospike.result`).

        At a jump instant the post-jump values are returned (the hybrid arc's last value at
        that t). Values are computed from the closed-form flow of the segment containing each
        time, not interpolated, on the flow method the run took. A potential is never above
        its threshold: the run located every crossing, so a sample a rounding error above it
        (the sampler's propagation is not the event search's) is returned as the threshold.

        Raises
        ------
        ValueError
            For times outside [0, t_end], non-finite times, or a run without an event log.
        """
        record = self._record("sample()")
        try:
            t = np.asarray(timepts, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"timepts must be real numbers, got {np.asarray(timepts).dtype}") from None
        if t.ndim == 0:
            t = t.reshape(1)
        if t.ndim != 1:
            raise InvalidInputError(f"timepts must be 1-D, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise InvalidInputError("timepts must be finite")
        if t.size and (t.min() < 0 or t.max() > self.t_end):
            raise InvalidInputError(f"timepts must lie in [0, t_end = {self.t_end}], got [{t.min()}, {t.max()}]")
        s = record.sample(t, self.t_end)
        return TimeResponse(time=t, states=s.states, outputs=s.outputs, true_outputs=s.true_outputs,
                            potentials=s.potentials,
                            disturbance=self.disturbance(t).T if self.disturbance is not None else None,
                            noise=self.noise(t).T if self.noise is not None else None)

    def hybrid_arc(self) -> HybridArc:
        """The arc at its start, on both sides of every jump and at its end, as (channels, M)
        arrays (the array convention of :mod:`neurospike.result`)."""
        self._record("hybrid_arc()")
        return hybrid_arc(self)

    def to_control(self, timepts: Any = None) -> Any:
        """Sampled response as a :class:`control.TimeResponseData` (default: 2001 points), its
        states and outputs named as the plant's."""
        if timepts is None:
            timepts = np.linspace(0.0, self.t_end, 2001)
        return self.sample(timepts).to_control(state_labels=self.plant.state_labels,
                                               output_labels=self.plant.output_labels)

    def summary(self, window_start: float | None = None) -> dict:
        """Headline figures: spikes, termination, ultimate bound and minimum inter-spike times.

        :func:`neurospike.arc.figures` as a dict (the record ``neurospike run``,
        ``theory.empirical`` and a sweep's table share, one value per name). The window is
        ``[window_start, t_end]`` (default: the window of the run's metrics);
        ``ultimate_bound`` is the sup of ``|x_i|`` over it. ``regime`` says whether the run
        settled (:func:`neurospike.arc.regime`); for a diverging or chattering run the
        "ultimate bound" is only the largest state seen in the window, not a bound it settles
        in. NaN means "no data".
        """
        return figures(self, window_start).as_dict()

    @property
    def regime(self) -> Regime:
        """Whether the run settled, diverges or chatters (:func:`neurospike.arc.regime`)."""
        cached = self.__dict__.get("_regime")
        if cached is None:
            cached = regime(self)
            self.__dict__["_regime"] = cached  # frozen dataclass: cache by hand
        return cached


def _fmt_cell(v: object) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)
