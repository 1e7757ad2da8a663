"""Results of a simulation: the spike train, exact samples of the arc and the hybrid arc."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SpikeTrain", "TimeResponse", "HybridArc", "SimulationResult"]


def _readonly(*arrays):
    for a in arrays:
        a.setflags(write=False)


class SpikeTrain:
    """Every spike of a run, in order of occurrence (one entry per jump).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Spike times t_j.
    pair : ndarray of int, shape (N,)
        Index of the neuron pair that fired.
    neuron : ndarray of int, shape (N,)
        1 (listens to +y, negative spike) or 2 (listens to -y, positive spike).
    jump : ndarray of int, shape (N,)
        Hybrid jump counter j after the spike (1 for the first).
    input : ndarray, shape (N,)
        Signed amplitude of the spike: -alpha_1 or +alpha_2.
    state_before, state_after : ndarray, shape (N, n)
        x(t_j, j-1) and x(t_j, j).
    potentials_before, potentials_after : ndarray, shape (N, K, 2)

    All arrays are read-only; the derived ones are computed on first access, so that short
    runs pay only for what they read.
    """

    def __init__(self, time, pair, neuron, jump, z_before, *, B, alpha, inputs, nstates):
        self.time = _ro(time)
        self.pair = _ro(_int64(pair))
        self.neuron = _ro(_int64(neuron))
        self.jump = _ro(_int64(jump))
        self._z = z_before
        self._B, self._alpha, self._inputs, self._n = B, alpha, inputs, nstates
        self._cache = {}

    @classmethod
    def _from_engine(cls, time, pair, neuron, jump, z_before, B, alpha, inputs, nstates) -> "SpikeTrain":
        # neurospike_cpp.run's arrays are already read-only with int64 indices.
        obj = object.__new__(cls)
        obj.time, obj.pair, obj.neuron, obj.jump, obj._z = time, pair, neuron, jump, z_before
        obj._B, obj._alpha, obj._inputs, obj._n = B, alpha, inputs, nstates
        obj._cache = {}
        return obj

    def __len__(self) -> int:
        return int(self.time.size)

    def __repr__(self) -> str:
        return f"SpikeTrain({len(self)} spikes)"

    def _get(self, key, make):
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
        return self._get("xb", lambda: np.array(self._z[:, :self._n]))

    @property
    def state_after(self) -> np.ndarray:
        def make():
            kick = self._B[:, self._inputs[self.pair]].T * self.input[:, None]
            return self.state_before + kick
        return self._get("xa", make)

    @property
    def potentials_before(self) -> np.ndarray:
        K = self._alpha.shape[0]
        return self._get("pb", lambda: np.array(self._z[:, self._n:self._n + 2 * K]).reshape(len(self), K, 2))

    @property
    def potentials_after(self) -> np.ndarray:
        def make():
            p = self.potentials_before.copy()
            p[np.arange(len(self)), self.pair, self.neuron - 1] = 0.0
            return p
        return self._get("pa", make)

    def inter_spike_times(self) -> np.ndarray:
        """Differences of consecutive spike times, shape (N - 1,)."""
        return np.diff(self.time)


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


_INT64 = np.dtype(np.int64)


def _int64(a: np.ndarray) -> np.ndarray:
    return a if a.dtype is _INT64 or a.dtype == _INT64 else a.astype(np.int64)


@dataclass(frozen=True, eq=False)
class TimeResponse:
    """Exact values of the arc at given times, in python-control's (channels, times) layout.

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

    def to_control(self):
        """This response as a :class:`control.TimeResponseData` (states and measured outputs)."""
        import control as ct

        # The spiking input is a train of impulses, which has no sampled values: inputs=None.
        return ct.TimeResponseData(self.time, self.outputs, self.states, None,
                                   issiso=self.outputs.shape[0] == 1, title="neurospike arc",
                                   sysname="neurospike")


@dataclass(frozen=True, eq=False)
class HybridArc:
    """The arc on its hybrid time domain: start, both sides of every jump, end.

    Rows are ordered by (t, j); each jump contributes (t_j, j-1) then (t_j, j).

    Attributes
    ----------
    time : ndarray, shape (M,)
    jump : ndarray of int, shape (M,)
    states : ndarray, shape (n, M)
    outputs : ndarray, shape (p, M)
        Measured outputs (noise included).
    potentials : ndarray, shape (K, 2, M)
    """

    time: np.ndarray
    jump: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    potentials: np.ndarray


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Outcome of :func:`neurospike.simulate`.

    Attributes
    ----------
    plant : Plant
    pairs : tuple of NeuronPair
    spikes : SpikeTrain
    termination : Termination
        Why the run stopped (``T_FINAL``, ``MAX_JUMPS``, ``STATE_BOUND``, ``NON_FINITE``,
        ``INTERRUPTED``).
    t_final : float
        The requested horizon.
    t_end : float
        The time reached.
    initial_state, final_state : ndarray, shape (n,)
    initial_potentials, final_potentials : ndarray, shape (K, 2)
    metrics : dict
        Summaries computed by the engine: spikes, min_isi, min_isi_window, max_abs_x_window,
        max_abs_y_window (over t >= window_start; maxima at jump sides and step ends),
        last_spike_time, window_start.
    disturbance, noise : PiecewiseLinear or None
    disturbance_matrix : ndarray or None
    """

    plant: object
    pairs: tuple
    spikes: SpikeTrain
    termination: object
    t_final: float
    t_end: float
    initial_state: np.ndarray
    final_state: np.ndarray
    initial_potentials: np.ndarray
    final_potentials: np.ndarray
    metrics: dict
    disturbance: object = None
    noise: object = None
    disturbance_matrix: np.ndarray | None = None
    _system: object = field(default=None, repr=False)
    _segments: dict | None = field(default=None, repr=False)

    @classmethod
    def _make(cls, fields: dict) -> "SimulationResult":
        # The engine's own results, already checked: installing the field dict directly skips
        # the frozen dataclass's per-field object.__setattr__ calls, a visible share of a short
        # run. `fields` must name every field.
        obj = object.__new__(cls)
        object.__setattr__(obj, "__dict__", fields)
        return obj

    @property
    def recorded(self) -> bool:
        """False for runs made with ``record_events=False`` (only metrics were kept)."""
        return self._segments is not None

    def _require_record(self, what: str):
        if not self.recorded:
            raise ValueError(f"{what} needs the event log; simulate with record_events=True")

    def sample(self, timepts) -> TimeResponse:
        """Exact x, y, and potentials at ``timepts`` (within [0, t_end]).

        At a jump instant the post-jump values are returned (the hybrid arc's last value at
        that t). Values are computed from the closed-form flow of the segment containing each
        time, not interpolated.

        Raises
        ------
        ValueError
            For times outside [0, t_end], non-finite times, or a run without an event log.
        """
        import neurospike_cpp as cpp

        self._require_record("sample()")
        try:
            t = np.asarray(timepts, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"timepts must be real numbers, got {np.asarray(timepts).dtype}") from None
        if t.ndim == 0:
            t = t.reshape(1)
        if t.ndim != 1:
            raise ValueError(f"timepts must be 1-D, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("timepts must be finite")
        if t.size and (t.min() < 0 or t.max() > self.t_end):
            raise ValueError(f"timepts must lie in [0, t_end = {self.t_end}], got [{t.min()}, {t.max()}]")
        seg = self._segments
        out = cpp.sample_arc(self._system, seg["time"], seg["z"], seg["sign"], self.t_end, t)
        K = len(self.pairs)
        pot = out["potentials"].T.reshape(K, 2, t.size)
        dist = self.disturbance(t).T if self.disturbance is not None else None
        noise = self.noise(t).T if self.noise is not None else None
        resp = TimeResponse(time=t, states=np.ascontiguousarray(out["states"].T),
                            outputs=np.ascontiguousarray(out["outputs"].T),
                            true_outputs=np.ascontiguousarray(out["true_outputs"].T),
                            potentials=pot, disturbance=dist, noise=noise)
        return resp

    def _measured(self, t: np.ndarray, states: np.ndarray) -> np.ndarray:
        y = self.plant.C @ states
        if self.noise is not None:
            y = y + self.noise(t).T
        return y

    def hybrid_arc(self) -> HybridArc:
        """The arc at its start, on both sides of every jump and at its end."""
        self._require_record("hybrid_arc()")
        s = self.spikes
        N = len(s)
        n = self.plant.nstates
        K = len(self.pairs)
        time = np.empty(2 * N + 2)
        jump = np.empty(2 * N + 2, dtype=np.int64)
        states = np.empty((n, 2 * N + 2))
        pots = np.empty((K, 2, 2 * N + 2))
        time[0], jump[0] = 0.0, 0
        states[:, 0] = self.initial_state
        pots[:, :, 0] = self.initial_potentials
        time[1:-1:2] = s.time
        time[2:-1:2] = s.time
        jump[1:-1:2] = s.jump - 1
        jump[2:-1:2] = s.jump
        states[:, 1:-1:2] = s.state_before.T
        states[:, 2:-1:2] = s.state_after.T
        pots[:, :, 1:-1:2] = np.moveaxis(s.potentials_before, 0, -1)
        pots[:, :, 2:-1:2] = np.moveaxis(s.potentials_after, 0, -1)
        time[-1] = self.t_end
        jump[-1] = N
        states[:, -1] = self.final_state
        pots[:, :, -1] = self.final_potentials
        return HybridArc(time=time, jump=jump, states=states, outputs=self._measured(time, states),
                         potentials=pots)

    def to_control(self, timepts=None):
        """Sampled response as a :class:`control.TimeResponseData` (default: 2001 points)."""
        if timepts is None:
            timepts = np.linspace(0.0, self.t_end, 2001)
        return self.sample(timepts).to_control()

    def summary(self, window_start: float | None = None) -> dict:
        """Headline figures: spikes, termination, ultimate bound and minimum inter-spike times.

        ``ultimate_bound`` is max |x| over t >= window_start on the hybrid arc's jump sides and
        its end point (for scalar plants without disturbance |x| is monotone on each flow, so
        this is the exact maximum). Defaults to the window of the run's metrics.
        """
        ws = self.metrics["window_start"] if window_start is None else float(window_start)
        t = self.spikes.time
        isi = np.diff(t)
        in_win = t[1:] >= ws if t.size > 1 else np.zeros(0, bool)
        out = {
            "spikes": len(self.spikes),
            "termination": self.termination.name.lower(),
            "t_end": self.t_end,
            "window_start": ws,
            "min_isi": float(isi.min()) if isi.size else float("nan"),
            "min_isi_window": float(isi[in_win].min()) if np.any(in_win) else float("nan"),
        }
        if self.recorded:
            arc = self.hybrid_arc()
            sel = arc.time >= ws
            out["ultimate_bound"] = float(np.abs(arc.states[:, sel]).max()) if np.any(sel) else float("nan")
        else:
            out["ultimate_bound"] = self.metrics["max_abs_x_window"]
        return out
