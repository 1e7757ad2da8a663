"""The hybrid arc of a run, and the figures read off it: one definition of each.

* :func:`hybrid_arc` -- the arc at its start, on both sides of every jump and at its end.
* :func:`steady_window` -- the steady-state window ``[t0, t1]`` of a run.
* :func:`inter_spike_times` -- inter-spike times, overall and in a window (an interval
  belongs to the window when its later spike does, as the paper reads its 0.341 s).
* :func:`ultimate_bound` -- max ``|x_i|`` over a window.
* :func:`spike_rates` -- spikes per second over a window, per neuron and in total.
* :func:`regime` -- whether the run settles, diverges or chatters (so that a diverging run is
  never reported with an "ultimate bound" as if it had settled).
* :class:`Figures` and :func:`figures` -- the record of a run's headline figures, built from
  the functions above: what ``SimulationResult.summary``, the CLI, ``theory.empirical`` and a
  sweep's table show, under the same names with the same values. "No data" (no spike, no
  interval, an empty window) is NaN everywhere, never inf; :func:`no_data` turns the
  engine's inf into it.

Everything that shows these figures (``SimulationResult.summary``, the CLI, the figures,
Theorem 1's checks) calls these functions, so that one name never has two values.

The functions take any run with the attributes of :class:`~neurospike.SimulationResult`
(:class:`Run`), so that this module sits below the result classes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .errors import InvalidInputError

__all__ = ["HybridArc", "Run", "jump_sides", "hybrid_arc", "steady_window", "inter_spike_times", "ultimate_bound",
           "bound_is_exact", "BOUND_SAMPLES", "Regime", "regime", "Figures", "figures", "no_data", "window_bound",
           "spike_rates"]

# Exact samples of the flow per window, for plants where |x| need not be monotone on a flow.
BOUND_SAMPLES = 2001


class Run(Protocol):
    """What these functions read from a run (a :class:`~neurospike.SimulationResult`)."""

    @property
    def plant(self) -> Any: ...
    @property
    def spikes(self) -> Any: ...
    @property
    def t_end(self) -> float: ...
    @property
    def initial_state(self) -> np.ndarray: ...
    @property
    def final_state(self) -> np.ndarray: ...
    @property
    def initial_potentials(self) -> np.ndarray: ...
    @property
    def final_potentials(self) -> np.ndarray: ...
    @property
    def metrics(self) -> Any: ...
    @property
    def termination(self) -> Any: ...
    @property
    def noise(self) -> Any: ...
    def sample(self, timepts: Any) -> Any: ...


@dataclass(frozen=True, eq=False)
class HybridArc:
    """The arc on its hybrid time domain: start, both sides of every jump, end.

    Points are ordered by (t, j); each jump contributes (t_j, j-1) then (t_j, j). Time is the
    last axis of every array (the array convention of :mod:`neurospike.result`).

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

    def __repr__(self) -> str:
        # The arrays can hold millions of points: say what they are, not what they hold.
        t = self.time
        span = f"t in [{t[0]:.6g}, {t[-1]:.6g}]" if t.size else "empty"
        return (f"HybridArc({t.size} points, {span}, j in [0, {int(self.jump.max(initial=0))}], "
                f"{self.states.shape[0]} states, {self.outputs.shape[0]} outputs, {self.potentials.shape[0]} pairs)")


def jump_sides(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time (M,), jump (M,), states (n, M)) of the arc's start, both sides of every jump, and
    its end: rows (0, 0), (t_1, 0), (t_1, 1), (t_2, 1), ..., (t_end, N)."""
    s = run.spikes
    N = len(s.time)
    n = int(np.size(run.initial_state))
    time = np.empty(2 * N + 2)
    jump = np.empty(2 * N + 2, dtype=np.int64)
    states = np.empty((n, 2 * N + 2))
    time[0], jump[0], time[-1], jump[-1] = 0.0, 0, run.t_end, N
    time[1:-1:2] = s.time
    time[2:-1:2] = s.time
    jump[1:-1:2] = np.arange(N)  # every spike is one jump: j - 1 before the k-th, k after it
    jump[2:-1:2] = np.arange(1, N + 1)
    states[:, 0] = np.reshape(run.initial_state, n)
    states[:, 1:-1:2] = np.reshape(s.state_before, (N, n)).T
    states[:, 2:-1:2] = np.reshape(s.state_after, (N, n)).T
    states[:, -1] = np.reshape(run.final_state, n)
    return time, jump, states


def hybrid_arc(run: Run) -> HybridArc:
    """The arc at its start, on both sides of every jump and at its end."""
    time, jump, states = jump_sides(run)
    s = run.spikes
    K = len(run.initial_potentials)
    pots = np.empty((K, 2, time.size))
    pots[:, :, 0] = run.initial_potentials
    pots[:, :, 1:-1:2] = np.moveaxis(s.potentials_before, 0, -1)
    pots[:, :, 2:-1:2] = np.moveaxis(s.potentials_after, 0, -1)
    pots[:, :, -1] = run.final_potentials
    outputs = run.plant.C @ states
    if run.noise is not None:
        outputs = outputs + run.noise(time).T
    return HybridArc(time=time, jump=jump, states=states, outputs=outputs, potentials=pots)


def steady_window(run: Run, start: float | None = None, end: float | None = None) -> tuple[float, float]:
    """The steady-state window ``(t0, t1)``: by default from the run's metrics window
    (``window_start``, itself ``t_final / 2`` unless set) to the time reached; ``t1`` never
    exceeds ``t_end``."""
    metrics = getattr(run, "metrics", None)
    if start is not None:
        t0 = float(start)
    elif metrics is not None:
        t0 = float(metrics["window_start"])
    else:  # an arc without the engine's metrics (an oracle's): the engine's default window
        t0 = 0.5 * float(getattr(run, "t_final", run.t_end))
    t1 = float(run.t_end) if end is None else min(float(end), float(run.t_end))
    return t0, t1


def inter_spike_times(spike_times: np.ndarray, window: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(all inter-spike times, those whose later spike lies in ``window``)."""
    t = np.asarray(spike_times, dtype=float)
    isi = np.diff(t)
    if t.size < 2:
        return isi, isi
    later = t[1:]
    return isi, isi[(later >= window[0]) & (later <= window[1])]


def spike_rates(spike_times: np.ndarray, pair: np.ndarray, neuron: np.ndarray, pairs: int,
                window: tuple[float, float]) -> tuple[float, np.ndarray, int]:
    """(total rate, per-neuron rates (pairs, 2), spikes counted): the spikes with
    ``window[0] <= t <= window[1]`` (those :attr:`Figures.spikes_window` counts) divided by the
    window's length, in spikes per second. NaN for an empty window (``t1 <= t0``).

    The steady-state spike rate of a run is this over :func:`steady_window`, the window its
    ultimate bound is taken over.
    """
    t0, t1 = float(window[0]), float(window[1])
    t = np.asarray(spike_times, dtype=float).reshape(-1)
    inside = (t >= t0) & (t <= t1)
    count = int(np.count_nonzero(inside))
    if not t1 > t0:
        return math.nan, np.full((pairs, 2), math.nan), count
    per = np.zeros((pairs, 2))
    np.add.at(per, (np.asarray(pair, dtype=np.int64).reshape(-1)[inside],
                    np.asarray(neuron, dtype=np.int64).reshape(-1)[inside] - 1), 1.0)
    length = t1 - t0
    return count / length, per / length, count


def bound_is_exact(run: Run) -> bool:
    """True when ``|x|`` is monotone on every flow (a scalar plant without disturbance), so that
    the arc's points give the exact maximum over them."""
    return int(np.size(run.initial_state)) == 1 and getattr(run, "disturbance", None) is None


def ultimate_bound(run: Run, window: tuple[float, float], *, turning_points: bool = True) -> np.ndarray:
    """max ``|x_i|`` over ``window`` (per state; NaN for an empty window): the steady-state
    "ultimate bound" of the paper.

    The maximum is taken over the hybrid arc's points in the window (the start, both sides of
    every jump, the end) and, where ``|x|`` need not be monotone on a flow
    (:func:`bound_is_exact` is False), over :data:`BOUND_SAMPLES` exact samples spread evenly
    over the window and the turning points of each state between them (where ``x_i'``
    changes sign), located on the exact arc: the sup over the window to rounding, for flows
    that turn at most once between two samples.

    ``turning_points=False`` skips the turning points: the maximum over the arc's points and the
    samples only, a lower bound of the sup that costs one call of the sampler (what
    :func:`regime` compares quarter to quarter).

    A run without an event log has only the engine's running maximum (jump sides and the
    ends of its steps), over ``t >= metrics["window_start"]``: that window, and no other,
    can be asked of it.
    """
    t0, t1 = float(window[0]), min(float(window[1]), float(run.t_end))
    n = int(np.size(run.initial_state))
    if not t1 >= t0:
        return np.full(n, math.nan)
    if not getattr(run, "recorded", True):
        if t0 != float(run.metrics["window_start"]) or t1 != float(run.t_end):
            raise InvalidInputError(f"a run without an event log has its bound over [{run.metrics['window_start']}, t_end] "
                             f"only, not over [{t0}, {t1}]; simulate with record_events=True")
        return np.full(n, float(run.metrics["max_abs_x_window"]))
    bound = _arc_points_max(run, t0, t1, n)
    if not bound_is_exact(run) and t1 > t0:
        grid = np.linspace(t0, t1, BOUND_SAMPLES)
        sampled = run.sample(grid).states
        bound = np.maximum(bound, np.abs(sampled).max(axis=1))
        if turning_points:
            bound = np.maximum(bound, _turning_points(run, grid, sampled, bound))
    return bound


def _arc_points_max(run: Run, t0: float, t1: float, n: int) -> np.ndarray:
    """max ``|x_i|`` over the arc's points in ``[t0, t1]`` (those of :func:`jump_sides`): only the
    spikes inside are read, so that a window of a long run costs its share of the run."""
    s = run.spikes
    t = np.asarray(s.time, dtype=float).reshape(-1)
    lo, hi = int(np.searchsorted(t, t0, side="left")), int(np.searchsorted(t, t1, side="right"))
    bound = np.zeros(n)
    if hi > lo:
        for side in (s.state_before, s.state_after):
            bound = np.maximum(bound, np.abs(np.reshape(side, (t.size, n))[lo:hi]).max(axis=0))
    for at, x in ((0.0, run.initial_state), (float(run.t_end), run.final_state)):
        if t0 <= at <= t1:
            bound = np.maximum(bound, np.abs(np.reshape(x, n)))
    return bound


# Bisections of a turning point: its bracket shrinks to 2^-26 of the sampling step h, so that the
# value there is the maximum to rounding: the error is quadratic in the distance to it, at most
# |x''| (2^-26 h)^2 / 2 = 2^-53 |x''| h^2, an ulp of the state's change over one sampling step.
_TURNING_STEPS = 26


def _rates(run: Run, t: np.ndarray, x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """x' = A x + E v(t) at the times ``t`` (n, T); with ``rows``, only ``x_rows[j]'`` at ``t[j]``
    (one state per time, (T,))."""
    A = run.plant.A
    d = A @ x if rows is None else np.einsum("ji,ij->j", A[rows], x)
    v = getattr(run, "disturbance", None)
    if v is None:
        return d
    E = getattr(run, "disturbance_matrix", None)
    E = run.plant.B if E is None else np.asarray(E)
    vt = np.asarray(v(t)).reshape(len(t), -1)  # (T, inputs)
    return d + (E @ vt.T if rows is None else np.einsum("ji,ji->j", E[rows], vt))


def _turning_points(run: Run, grid: np.ndarray, states: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """The largest ``|x_i|`` at the turning points of each state between consecutive samples
    (where ``x_i'`` changes sign with no jump between them), located by bisection on the exact
    arc: the same figure the engine keeps for its window (``FlowMaxima``), from the record.
    ``floor`` is the bound already known per state (from the arc's points and the samples).

    Every state's brackets are bisected together, so that each bisection step is one call of
    the sampler whatever the number of states."""
    n = states.shape[0]
    best = np.zeros(n)
    if grid.size < 2:
        return best
    d = _rates(run, grid, states)
    spikes = np.asarray(run.spikes.time, dtype=float)
    # no jump in (grid[k], grid[k + 1]]: the flow between the two samples is one flow
    jumps_between = np.searchsorted(spikes, grid[1:], side="right") - np.searchsorted(spikes, grid[:-1], side="right")
    state, k = np.nonzero((np.sign(d[:, :-1]) * np.sign(d[:, 1:]) < 0) & (jumps_between == 0))
    # Only a turning point that can exceed what the samples and the arc's points give its state
    # is located: a parabola through the bracket's ends with their slopes rises above the
    # higher end by at most h |d0| |d1| / (2 (|d0| + |d1|)); four times that is kept as the
    # bracket's reach, so that the curvature may change fourfold across it.
    d0, d1 = np.abs(d[state, k]), np.abs(d[state, k + 1])
    h = grid[k + 1] - grid[k]
    top = np.maximum(np.abs(states[state, k]), np.abs(states[state, k + 1]))
    reach = top + 2.0 * h * d0 * d1 / (d0 + d1)
    keep = reach >= np.maximum(floor, np.abs(states).max(axis=1))[state]
    state, k = state[keep], k[keep]
    if not k.size:
        return best
    lo, hi, s_lo = grid[k].copy(), grid[k + 1].copy(), np.sign(d[state, k])
    for _ in range(_TURNING_STEPS):
        mid = 0.5 * (lo + hi)
        order = np.argsort(mid, kind="stable")  # the sampler reads sorted times
        x = np.empty((n, mid.size))
        x[:, order] = run.sample(mid[order]).states
        np.maximum.at(best, state, np.abs(x[state, np.arange(mid.size)]))
        same = np.sign(_rates(run, mid, x, rows=state)) == s_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    return best


@dataclass(frozen=True)
class Regime:
    """How a run behaves at its end (:func:`regime`).

    Attributes
    ----------
    diverging : bool
        The state grew out of bounds (``STATE_BOUND``, ``NON_FINITE``) or provably would
        (``DIVERGED``), or its envelope rose
        over each of the last three quarters of the run.
    chattering : bool
        Spikes come ever faster: inter-spike times in the last quarter at least 1000 times
        shorter than in the second, or shorter than ``1e-9 t_end``.
    reason : str
        What was measured, in words.
    """

    diverging: bool
    chattering: bool
    reason: str

    @property
    def settled(self) -> bool:
        """Neither diverging nor chattering: an ultimate bound means something."""
        return not (self.diverging or self.chattering)

    def __str__(self) -> str:
        kind = ("diverging and chattering" if self.diverging and self.chattering else
                "diverging" if self.diverging else "chattering" if self.chattering else "settled")
        return f"{kind}: {self.reason}"


# The envelope must rise by this factor from quarter to quarter to count as diverging.
GROWTH = 1.2


def regime(run: Run) -> Regime:
    """Classify the end of a run as settled, diverging or chattering.

    The run is cut into four quarters of ``[0, t_end]``. It is *diverging* when the engine
    stopped it for its size (``STATE_BOUND``, ``NON_FINITE``, ``DIVERGED``) or when ``max |x|_inf`` over each
    of the last three quarters (over the arc's points and :data:`BOUND_SAMPLES` samples, see
    :func:`ultimate_bound`) exceeds the previous one's by :data:`GROWTH`; it is *chattering*
    when its spikes come ever faster (the last quarter's shortest inter-spike time 1000 times
    below the second quarter's, or below ``1e-9 t_end``). Uses the event log when there is
    one; a run without it is judged on its termination alone.
    """
    name = getattr(run.termination, "name", str(run.termination))
    if name in ("STATE_BOUND", "NON_FINITE", "DIVERGED"):
        return Regime(True, False, f"stopped by {name.lower()} at t = {run.t_end:.6g}")
    t_end = float(run.t_end)
    if not getattr(run, "recorded", True) or not t_end > 0:
        return Regime(False, False, "judged on termination only (no event log)")
    edges = np.linspace(0.0, t_end, 5)
    # growth by 1.2 per quarter does not need the turning points between samples
    env = [float(ultimate_bound(run, (edges[q], edges[q + 1]), turning_points=False).max()) for q in range(1, 4)]
    diverging = all(b > GROWTH * a for a, b in zip(env, env[1:]))
    t = np.asarray(run.spikes.time, dtype=float)
    _, late = inter_spike_times(t, (edges[3], t_end))
    _, mid = inter_spike_times(t, (edges[1], edges[2]))
    chattering = bool(late.size >= 10 and (late.min() < 1e-9 * t_end or (mid.size and late.min() < 1e-3 * mid.min())))
    parts = ["max |x| per quarter (2nd..4th) " + ", ".join(f"{b:.4g}" for b in env)]
    if late.size:
        parts.append(f"shortest inter-spike time in the last quarter {late.min():.3g}"
                     + (f" (second quarter {mid.min():.3g})" if mid.size else ""))
    return Regime(diverging, chattering, "; ".join(parts))


def no_data(value: Any) -> Any:
    """The engine's inf of "no interval yet" (a minimum over nothing) as NaN, the one "no
    data" value of every figure; works on floats and arrays."""
    if isinstance(value, np.ndarray):
        return np.where(np.isinf(value), np.nan, value)
    return math.nan if math.isinf(value) else value


def window_bound(max_abs_x_window: Any, final_abs: Any, t_end: Any, window_start: Any) -> Any:
    """The ultimate bound of the engine's window ``[window_start, t_end]`` from its running
    figures (floats or arrays of rows): the engine's sup of ``|x_i|`` over the window
    (``Metrics.max_abs_x_window``: jump sides, step ends and the turning points between them),
    with the state at ``t_end`` (a run paused inside a step has not reached that step's end
    yet); NaN where the run stopped before its window."""
    with np.errstate(invalid="ignore"):
        bound = np.where(np.asarray(t_end) >= np.asarray(window_start),
                         np.fmax(max_abs_x_window, final_abs), np.nan)
    return float(bound) if bound.ndim == 0 else bound


@dataclass(frozen=True)
class Figures:
    """A run's headline figures: one name, one value, wherever they are shown.

    ``SimulationResult.summary`` (as a dict), ``neurospike run`` (its table and ``--json``),
    :func:`neurospike.theory.empirical` and the columns of a sweep's table of the same names
    are built from this record. NaN means "no data" (never inf).

    Attributes
    ----------
    spikes : int
    termination : str
        The :class:`~neurospike.Termination` name ("T_FINAL", "DIVERGED", ...).
    t_end : float
    window_start, window_end : float
        The steady-state window (:func:`steady_window`); ``window_end`` is at most ``t_end``.
    spikes_window : int or None
        Spikes in the window (None without an event log: the engine does not count them).
    spike_rate : float
        The steady-state spike rate: ``spikes_window / (window_end - window_start)``, in
        spikes per second (:func:`spike_rates`; NaN without an event log or for an empty window).
    spike_rate_per_neuron : tuple of (float, float)
        The same per pair, (neuron 1, neuron 2): they sum to ``spike_rate``.
    ultimate_bound : float
        ``sup |x_i|`` of the exact arc over the window, maximised over the states
        (:func:`ultimate_bound`); NaN for an empty window. Only the largest state seen in it,
        not a bound the run settles in, unless ``regime`` is "settled".
    min_isi, min_isi_window : float
        Smallest inter-spike time over the run, and over the intervals whose later spike is in
        the window (NaN without such an interval).
    first_spike : float
        Time of the first spike (NaN without one, or without an event log).
    max_state : float
        ``sup |x_i|`` over the whole run: the engine's own (``metrics["max_abs_x"]``, taken as
        the window's: jump sides, step ends and each state's turning points inside every step),
        or, for a run saved before the engine kept it, :func:`ultimate_bound` over the run (NaN
        then without an event log).
    regime : str
        "settled", "diverging", "chattering" or "diverging and chattering" (:func:`regime`).
    diverging, chattering : bool
    """

    spikes: int
    termination: str
    t_end: float
    window_start: float
    window_end: float
    spikes_window: int | None
    spike_rate: float
    spike_rate_per_neuron: tuple[tuple[float, float], ...]
    ultimate_bound: float
    min_isi: float
    min_isi_window: float
    first_spike: float
    max_state: float
    regime: str
    diverging: bool
    chattering: bool

    def as_dict(self) -> dict[str, Any]:
        """The fields as a dict, in order."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _max_state(run: Run) -> float:
    """``sup |x_i|`` over the whole run: the engine's, which it keeps at every step's turning
    points at the cost of the window's search; from the event log for a run saved without it."""
    m = getattr(run, "metrics", None)
    kept = math.nan if m is None else float(m.get("max_abs_x", math.nan))
    if not math.isnan(kept) or not getattr(run, "recorded", True):
        return kept
    return float(ultimate_bound(run, (0.0, float(run.t_end))).max())


def figures(run: Run, window_start: float | None = None, window_end: float | None = None) -> Figures:
    """The :class:`Figures` of a run over ``[window_start, window_end]`` (default: the window of
    its metrics, :func:`steady_window`).

    Over the metrics' window every figure is the engine's own (the one a sweep's table shows
    for the same run); over another window, which needs the event log, they are computed from
    the arc by the functions of this module.
    """
    window = steady_window(run, window_start, window_end)
    t0, t1 = window
    m = getattr(run, "metrics", None)
    t_end = float(run.t_end)
    engine_window = m is not None and t0 == float(m["window_start"]) and t1 == t_end
    final_abs = float(np.max(np.abs(run.final_state), initial=0.0))
    reg = regime(run)
    kind = "settled" if reg.settled else str(reg).split(":")[0]
    name = getattr(run.termination, "name", str(run.termination))
    recorded = getattr(run, "recorded", True)
    if engine_window:
        assert m is not None
        ub = window_bound(float(m["max_abs_x_window"]), final_abs, t_end, t0)
    else:
        ub = float(ultimate_bound(run, window).max())
    K = len(run.initial_potentials)
    if not recorded and m is not None:
        return Figures(spikes=int(m["spikes"]), termination=name, t_end=t_end, window_start=t0, window_end=t1,
                       spikes_window=None, spike_rate=math.nan,
                       spike_rate_per_neuron=tuple((math.nan, math.nan) for _ in range(K)), ultimate_bound=ub,
                       min_isi=no_data(float(m["min_isi"])), min_isi_window=no_data(float(m["min_isi_window"])),
                       first_spike=math.nan, max_state=_max_state(run), regime=kind, diverging=reg.diverging,
                       chattering=reg.chattering)
    t = np.asarray(run.spikes.time, dtype=float)
    isi, isi_window = inter_spike_times(t, window)
    rate, per, count = spike_rates(t, run.spikes.pair, run.spikes.neuron, K, window)
    return Figures(spikes=int(t.size), termination=name, t_end=t_end, window_start=t0, window_end=t1,
                   spikes_window=count, spike_rate=rate,
                   spike_rate_per_neuron=tuple((float(a), float(b)) for a, b in per), ultimate_bound=ub,
                   min_isi=float(isi.min()) if isi.size else math.nan,
                   min_isi_window=float(isi_window.min()) if isi_window.size else math.nan,
                   first_spike=float(t[0]) if t.size else math.nan,
                   max_state=_max_state(run), regime=kind,
                   diverging=reg.diverging, chattering=reg.chattering)
