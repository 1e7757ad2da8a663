"""Rerun logging of neurospike simulations.

Two entry points, both taking an explicit :class:`rerun.RecordingStream` (never the global one):

* :func:`log_to_rerun` logs a finished :class:`~neurospike.SimulationResult`, processed in blocks of
  spikes so the sampled data never has to be materialised at once.
* :class:`RerunStreamer` is the incremental logger behind it (and behind ``ns.simulate(...,
  recording=rec)``): create it once (it sends the static styling and the default blueprint), call
  :meth:`RerunStreamer.send_chunk` with the result-so-far or with the engine's raw chunk as often as
  you like (it sends only what is new), then :meth:`RerunStreamer.finish`.

Recording layout (every data row carries the three timelines ``time`` (duration, integer
nanoseconds ``round(t * 1e9)``), ``jump`` (hybrid jump counter j) and ``row`` (row counter of the
sampled hybrid arc)):

=============================  ====================================================
``x/<i>``                      state i (SeriesLines)
``y/<i>``                      measured output i, noise included (SeriesLines)
``u/<i>``                      spiking input i: one point per spike at
                               (t_j, signed amplitude -alpha_1 / +alpha_2), coloured
                               by neuron, size ~ amplitude (SeriesPoints)
``u/<i>/stem``                 the same spikes drawn as stems 0 -> u -> 0 (SeriesLines)
``xi/<k>/<n>``                 potential of neuron n (1 or 2) of pair k (SeriesLines)
``xi/<k>/<n>/threshold``       its threshold delta as a constant line (SeriesLines)
``v/<c>``, ``w/<i>``           disturbance and measurement noise, when present
``spikes``                     one TextLog line per spike
=============================  ====================================================

Both sides of every jump are logged: the row before the jump has ``jump = j - 1``, the row after
it ``jump = j``, both at the same ``time`` and in consecutive rows (a vertical segment in the plot).
Simultaneous jumps share their middle sides, so every (t, j) of the hybrid arc appears exactly once.
Between jumps the flow is sampled exactly (``result.sample`` or the engine's sampler): see
:class:`SamplingOptions`; the breakpoints of piecewise-linear disturbance/noise are sampled too.
The default blueprint (:func:`default_blueprint`) shows the states with a zoom on the steady
state, the outputs with the spikes, the potentials with their thresholds and the spike log.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Sequence

import numpy as np

__all__ = [
    "signal_breakpoints",
    "ArcRows",
    "ArcSampler",
    "sample_arc",
    "SamplingOptions",
    "RerunStreamer",
    "log_to_rerun",
    "default_blueprint",
    "seconds_to_ns",
]

# Colour palette (RGB) -- matplotlib "tab10", so the Rerun view and plot.py agree.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
NEURON_COLORS = {1: (214, 39, 40), 2: (44, 160, 44)}  # neuron 1 (negative spike) red, neuron 2 (positive) green
STEM_COLOR = (230, 159, 0)
THRESHOLD_GREY = (150, 150, 150)


def _lighten(rgb: tuple[int, int, int], amount: float = 0.55) -> tuple[int, int, int]:
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)  # type: ignore[return-value]


def seconds_to_ns(t: Any) -> np.ndarray:
    """Seconds -> integer nanoseconds (int64), rounded to nearest (``np.round(t * 1e9)``)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def _duration_column(timeline: str, t_seconds: np.ndarray):
    import rerun as rr

    # Pass timedelta64[ns] explicitly: rerun converts float seconds by truncation.
    return rr.TimeColumn(timeline, duration=seconds_to_ns(t_seconds).astype("timedelta64[ns]"))


@dataclasses.dataclass(frozen=True)
class SamplingOptions:
    """How densely flows (intervals between consecutive jump instants) are sampled.

    Every flow interval ``(a, b)`` gets ``n = clip(max(samples_per_flow,
    ceil((b - a) / max_spacing) - 1), 0, max_samples_per_flow)`` points strictly
    inside it, evenly spaced, plus its two end points (the jump sides), which
    are always logged.  ``max_spacing`` defaults to ``t_final / 500`` so that a
    long quiet flow is still drawn as a smooth curve.  ``samples_per_flow = 0``
    logs only the hybrid arc (start point, both sides of every jump, end point),
    whatever ``max_spacing``.
    """

    samples_per_flow: int = 16
    max_samples_per_flow: int = 4096
    max_spacing: float | None = None

    def __post_init__(self) -> None:
        if int(self.samples_per_flow) != self.samples_per_flow or self.samples_per_flow < 0:
            raise ValueError(f"samples_per_flow must be a non-negative integer, got {self.samples_per_flow!r}")
        if self.max_samples_per_flow < self.samples_per_flow:
            raise ValueError("max_samples_per_flow must be >= samples_per_flow")
        if self.max_spacing is not None and not self.max_spacing > 0:
            raise ValueError(f"max_spacing must be > 0, got {self.max_spacing!r}")

    def interior_times(self, a: np.ndarray, b: np.ndarray, t_final: float, *, partial: bool = False,
                       breakpoints: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Interior sample times of the flow intervals (a[i], b[i]).

        ``partial``: the intervals are pieces of a flow still in progress (streaming), sampled by
        ``max_spacing`` only.  ``breakpoints`` (sorted): extra times sampled whenever they fall inside an
        interval (signal breakpoints, so that piecewise-linear noise is drawn exactly).
        Returns ``(times, owner)`` where ``owner[k]`` is the interval index of
        ``times[k]``; times are sorted and strictly inside their interval.
        """
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        length = b - a
        if self.samples_per_flow == 0:
            return np.empty(0), np.empty(0, np.int64)
        spacing = self.max_spacing
        if spacing is None:
            spacing = (t_final / 500.0) if (t_final and math.isfinite(t_final) and t_final > 0) else np.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            by_spacing = np.where(np.isfinite(spacing), np.ceil(length / spacing) - 1, 0)
        n = np.maximum(0 if partial else self.samples_per_flow, np.nan_to_num(by_spacing, nan=0.0, posinf=0.0))
        n = np.clip(n, 0, self.max_samples_per_flow).astype(np.int64)
        n[length <= 0] = 0
        total = int(n.sum())
        owner = np.repeat(np.arange(len(a)), n)
        start = np.cumsum(n) - n
        k = np.arange(total) - np.repeat(start, n) + 1  # 1..n within each interval
        frac = k / (np.repeat(n, n) + 1.0)
        times = a[owner] + length[owner] * frac
        keep = (times > a[owner]) & (times < b[owner])  # guard against rounding on tiny intervals
        times, owner = times[keep], owner[keep]
        if breakpoints is not None and len(breakpoints) and len(a):
            lo = np.searchsorted(breakpoints, a, side="right")
            hi = np.searchsorted(breakpoints, b, side="left")
            cnt = np.maximum(hi - lo, 0)
            if cnt.sum():
                ob = np.repeat(np.arange(len(a)), cnt)
                kb = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
                tb = breakpoints[np.repeat(lo, cnt) + kb]
                times = np.concatenate([times, tb])
                owner = np.concatenate([owner, ob])
                order = np.lexsort((times, owner))
                times, owner = times[order], owner[order]
                dup = np.zeros(len(times), bool)
                dup[1:] = (times[1:] == times[:-1]) & (owner[1:] == owner[:-1])
                times, owner = times[~dup], owner[~dup]
        return times, owner


def default_blueprint(nstates: int, noutputs: int, ninputs: int, npairs: int, *, inputs_used: Sequence[int] | None = None,
                      signals: bool = False, zoom: tuple[float, float] | None = None):
    """The default Rerun blueprint: states (and a zoom on ``zoom = (t0, t1)``, the steady state) |
    outputs with spikes | potentials with thresholds | spike log.

    With ``signals`` a further plot shows the disturbance v and the measurement noise w.
    """
    import rerun.blueprint as rrb

    inputs = sorted(set(range(ninputs) if inputs_used is None else inputs_used))
    link = rrb.TimeAxis(link="LinkToGlobal")
    states = rrb.TimeSeriesView(origin="/x", name="States x", axis_x=link)
    if zoom is not None:
        t0, t1 = float(zoom[0]), float(zoom[1])
        zoom_view = rrb.TimeSeriesView(
            origin="/x",
            name=f"Steady state, t ≥ {t0:g} s",
            axis_x=rrb.TimeAxis(link="Independent"),
            time_ranges=rrb.VisibleTimeRange(
                "time",
                start=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t0))),
                end=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t1))),
            ),
            plot_legend=rrb.PlotLegend(visible=False),
        )
        states = rrb.Horizontal(states, zoom_view, column_shares=[2.0, 1.0])
    outputs = rrb.TimeSeriesView(
        origin="/",
        contents=["+ /y/**"] + [f"+ /u/{i}/**" for i in inputs],
        name="Outputs y and spiking input u",
        axis_x=link,
    )
    potentials = rrb.TimeSeriesView(origin="/xi", name="Potentials ξ and thresholds Δ", axis_x=link)
    import rerun.blueprint.encodings as rrbe

    log = rrb.TextLogView(
        origin="/spikes",
        name="Spike log",
        columns=rrb.TextLogColumns(
            # the time is in the message body (the time column is too narrow to read)
            timeline_columns=[rrbe.TimelineColumn("jump")],
            text_log_columns=[rrbe.TextLogColumn("LogLevel"), rrbe.TextLogColumn("Body")],
        ),
        format_options=rrb.TextLogFormat(monospace_body=True),
    )
    plots = [states, outputs, potentials]
    if signals:
        plots.append(rrb.TimeSeriesView(origin="/", contents=["+ /v/**", "+ /w/**"], name="Disturbance v, noise w",
                                        axis_x=link))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*plots, row_shares=[1.0] * len(plots)),
            log,
            column_shares=[2.4, 1.6],
        ),
        # "following" keeps the time cursor at the newest data: the whole run for a file, live data when streaming
        rrb.TimePanel(timeline="time", state="collapsed", play_state="following"),
        collapse_panels=True,
    )


def _as_pairs(pairs) -> tuple:
    if isinstance(pairs, (list, tuple)):
        return tuple(pairs)
    return (pairs,)


@dataclasses.dataclass
class ArcRows:
    """A block of consecutive rows of the sampled hybrid arc.

    ``time`` (R,) seconds, ``jump`` (R,) hybrid jump counter, ``row`` (R,) row counter,
    ``states`` (n, R), ``outputs`` (p, R) measured outputs, ``potentials`` (K, 2, R).
    For a block of spikes, ``spike_row`` (N,) is the row of the post-jump side of each spike
    (``jump`` there is the spike's 1-based index j) and ``spike_index`` (N,) its 0-based index.
    """

    time: np.ndarray
    jump: np.ndarray
    row: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    potentials: np.ndarray
    spike_row: np.ndarray
    spike_index: np.ndarray

    def __len__(self) -> int:
        return len(self.time)

    @staticmethod
    def concatenate(blocks: Sequence["ArcRows"]) -> "ArcRows":
        return ArcRows(
            time=np.concatenate([b.time for b in blocks]),
            jump=np.concatenate([b.jump for b in blocks]),
            row=np.concatenate([b.row for b in blocks]),
            states=np.concatenate([b.states for b in blocks], axis=-1),
            outputs=np.concatenate([b.outputs for b in blocks], axis=-1),
            potentials=np.concatenate([b.potentials for b in blocks], axis=-1),
            spike_row=np.concatenate([b.spike_row for b in blocks]),
            spike_index=np.concatenate([b.spike_index for b in blocks]),
        )


class _SpikeBlock:
    """Arrays of consecutive spikes (a slice of a SpikeTrain)."""

    __slots__ = ("time", "pair", "neuron", "input", "state_before", "state_after", "potentials_before",
                 "potentials_after")

    def __init__(self, spikes, k0: int, k1: int, n: int, K: int) -> None:
        B = k1 - k0
        self.time = np.asarray(spikes.time[k0:k1], float)
        self.pair = np.asarray(spikes.pair[k0:k1], np.int64)
        self.neuron = np.asarray(spikes.neuron[k0:k1], np.int64)
        self.input = np.asarray(spikes.input[k0:k1], float)
        self.state_before = np.asarray(spikes.state_before[k0:k1], float).reshape(B, n)
        self.state_after = np.asarray(spikes.state_after[k0:k1], float).reshape(B, n)
        self.potentials_before = np.asarray(spikes.potentials_before[k0:k1], float).reshape(B, K, 2)
        self.potentials_after = np.asarray(spikes.potentials_after[k0:k1], float).reshape(B, K, 2)

    def __len__(self) -> int:
        return len(self.time)

    @classmethod
    def concatenate(cls, blocks: Sequence["_SpikeBlock"]) -> "_SpikeBlock":
        out = cls.__new__(cls)
        for name in cls.__slots__:
            setattr(out, name, np.concatenate([getattr(b, name) for b in blocks], axis=0))
        return out


def _window_sampler(system, seg_time: np.ndarray, seg_z: np.ndarray, seg_sign: np.ndarray, t_end: float,
                    n: int, p: int, K: int):
    """sample(times) from the engine's flow segments, passing only the segments that cover the times."""
    import neurospike_cpp as cpp

    def sample(times: np.ndarray):
        times = np.asarray(times, float)
        T = len(times)
        if T == 0:
            return np.empty((n, 0)), np.empty((p, 0)), np.empty((K, 2, 0))
        i0 = max(int(np.searchsorted(seg_time, times.min(), side="right")) - 1, 0)
        i1 = max(int(np.searchsorted(seg_time, times.max(), side="right")), i0 + 1)
        out = cpp.sample_arc(system, seg_time[i0:i1].tolist(), seg_z[i0:i1], seg_sign[i0:i1], t_end, times)
        return (np.asarray(out["states"], float).T.reshape(n, T), np.asarray(out["outputs"], float).T.reshape(p, T),
                np.asarray(out["potentials"], float).T.reshape(K, 2, T))

    return sample


def _result_sampler(result, n: int, p: int, K: int):
    """sample(times) -> (X (n,T), Y (p,T), XI (K,2,T)), exact post-jump values.

    For a neurospike result the engine is called on the segments covering the times only (result.sample
    hands it the whole event log each call); otherwise ``result.sample`` is used.
    """
    seg = getattr(result, "_segments", None)
    system = getattr(result, "_system", None)
    if isinstance(seg, dict) and system is not None and {"time", "z", "sign"} <= set(seg):
        try:
            import neurospike_cpp  # noqa: F401

            st = np.asarray(seg["time"], float)
            z = np.ascontiguousarray(np.asarray(seg["z"], float).reshape(len(st), -1))
            sg = np.ascontiguousarray(np.asarray(seg["sign"], np.int8).reshape(len(st), -1))
            if len(st):
                return _window_sampler(system, st, z, sg, float(result.t_end), n, p, K)
        except ImportError:  # pragma: no cover
            pass

    def sample(times: np.ndarray):
        T = len(times)
        s = result.sample(times)
        return (np.asarray(s.states, float).reshape(n, T), np.asarray(s.outputs, float).reshape(p, T),
                np.asarray(s.potentials, float).reshape(K, 2, T))

    return sample


class ArcSampler:
    """Builds the sampled hybrid arc block by block (no Rerun dependency).

    Rows, in order: the start point (t = 0, j = 0); then for every spike j = 1, 2, ...:
    the interior samples of the flow leading to it, its pre-jump side (jump = j - 1; omitted when
    there was no flow since the previous row -- simultaneous jumps, jumps at t = 0 -- where it would
    duplicate the previous row), its post-jump side (jump = j); and, whenever the arc is known further
    than the last spike, interior samples of the open flow and a row at the time reached (``tail``).

    ``sample(times)`` (sorted times within the known arc) must return exact post-jump values
    ``(X (n, T), Y (p, T) measured outputs, XI (K, 2, T))``.
    """

    def __init__(self, plant, pairs, *, t_final: float, initial_state=None, initial_potentials=None,
                 sampling: SamplingOptions | None = None, breakpoints=None) -> None:
        self.pairs = _as_pairs(pairs)
        self.breakpoints = None if breakpoints is None else np.unique(np.asarray(breakpoints, float))
        self.t_final = float(t_final)
        self.C = np.asarray(plant.C, float)
        self.n = int(np.asarray(plant.A).shape[0])
        self.p = int(self.C.shape[0])
        self.K = len(self.pairs)
        self.sampling = sampling if sampling is not None else SamplingOptions()
        self.initial_state = None if initial_state is None else np.asarray(initial_state, float).reshape(self.n)
        self.initial_potentials = (None if initial_potentials is None
                                   else np.asarray(initial_potentials, float).reshape(self.K, 2))
        self.spikes_done = 0  # spikes whose jump rows were produced
        self.next_row = 0  # next row counter value
        self.t_last = 0.0  # time of the last produced row (start of the open flow interval)
        self.j = 0  # jump counter of the last produced row
        self.started = False

    def _rows(self, t, j, X, Y, XI, spike_row=None, spike_index=None) -> ArcRows:
        R = len(t)
        row = self.next_row + np.arange(R, dtype=np.int64)
        self.next_row += R
        e = np.empty(0, np.int64)
        return ArcRows(np.asarray(t, float), np.asarray(j, np.int64), row, X, Y, XI,
                       e if spike_row is None else spike_row, e if spike_index is None else spike_index)

    def _empty(self) -> ArcRows:
        return self._rows(np.empty(0), np.empty(0, np.int64), np.empty((self.n, 0)), np.empty((self.p, 0)),
                          np.empty((self.K, 2, 0)))

    def start(self, sample, first_spikes: _SpikeBlock | None = None) -> ArcRows:
        """The start row (t = 0, j = 0).

        Without an explicit initial state, it is the pre-jump state of a spike at t = 0 if there is one
        (``first_spikes``), else the sample at t = 0.
        """
        if self.started:
            raise RuntimeError("start() already called")
        X, Y, XI = sample(np.array([0.0]))
        w0 = Y[:, 0] - self.C @ X[:, 0]  # measurement noise w(0) (continuous, so jumps at 0 do not matter)
        at0 = first_spikes is not None and len(first_spikes) and first_spikes.time[0] == 0.0
        x0 = self.initial_state
        if x0 is None:
            x0 = first_spikes.state_before[0] if at0 else X[:, 0]
            self.initial_state = x0
        xi0 = self.initial_potentials
        if xi0 is None:
            xi0 = first_spikes.potentials_before[0] if at0 else XI[:, :, 0]
            self.initial_potentials = xi0
        self.started = True
        self.t_last, self.j = 0.0, 0
        return self._rows(np.array([0.0]), np.array([0]), x0[:, None], (self.C @ x0 + w0)[:, None], xi0[:, :, None])

    def spikes(self, sample, blk: _SpikeBlock) -> ArcRows:
        """Rows for the next ``len(blk)`` spikes (global indices ``spikes_done ...``) and the flows before them."""
        k0 = self.spikes_done
        ts = blk.time
        B = len(ts)
        if B == 0:
            return self._empty()
        prev = np.concatenate([[self.t_last], ts[:-1]])
        has_flow = ts > prev
        ti, owner = self.sampling.interior_times(prev, ts, self.t_final, breakpoints=self.breakpoints)
        nI = len(ti)

        # one sample() call: interior times, then the distinct jump instants (for the noise w there)
        uniq_t, inv = np.unique(ts, return_inverse=True)
        query = np.concatenate([ti, uniq_t])
        order = np.argsort(query, kind="stable")
        Xs, Ys, XIs = sample(query[order])
        undo = np.empty_like(order)
        undo[order] = np.arange(len(order))
        Xq, Yq, XIq = Xs[:, undo], Ys[:, undo], XIs[:, :, undo]
        w_jump = (Yq[:, nI:] - self.C @ Xq[:, nI:])[:, inv]  # (p, B)

        j_before = self.j + np.arange(B, dtype=np.int64)
        n_int = np.bincount(owner, minlength=B).astype(np.int64) if nI else np.zeros(B, np.int64)
        per = n_int + has_flow.astype(np.int64) + 1
        R = int(per.sum())
        t = np.empty(R)
        j = np.empty(R, np.int64)
        X = np.empty((self.n, R))
        Y = np.empty((self.p, R))
        XI = np.empty((self.K, 2, R))
        start = np.cumsum(per) - per
        if nI:
            pos = start[owner] + (np.arange(nI) - (np.cumsum(n_int) - n_int)[owner])
            t[pos], j[pos] = ti, j_before[owner]
            X[:, pos], Y[:, pos], XI[:, :, pos] = Xq[:, :nI], Yq[:, :nI], XIq[:, :, :nI]
        idx = np.nonzero(has_flow)[0]
        pos = start[idx] + n_int[idx]
        t[pos], j[pos] = ts[idx], j_before[idx]
        X[:, pos] = blk.state_before[idx].T
        Y[:, pos] = self.C @ blk.state_before[idx].T + w_jump[:, idx]
        XI[:, :, pos] = np.moveaxis(blk.potentials_before[idx], 0, -1)
        post = start + per - 1
        t[post], j[post] = ts, j_before + 1
        X[:, post] = blk.state_after.T
        Y[:, post] = self.C @ blk.state_after.T + w_jump
        XI[:, :, post] = np.moveaxis(blk.potentials_after, 0, -1)

        row0 = self.next_row
        rows = self._rows(t, j, X, Y, XI, spike_row=row0 + post, spike_index=np.arange(k0, k0 + B, dtype=np.int64))
        self.t_last = float(ts[-1])
        self.j += B
        self.spikes_done = k0 + B
        return rows

    def tail(self, sample, t_reached: float, *, partial: bool = False) -> ArcRows:
        """Interior samples of the open flow after the last row and a row at ``t_reached`` (if later).

        ``partial``: the flow goes on (streaming); sampled by spacing only, so that many small chunks do
        not multiply the samples.
        """
        t_reached = float(t_reached)
        if not t_reached > self.t_last:
            return self._empty()
        ti, _ = self.sampling.interior_times(np.array([self.t_last]), np.array([t_reached]), self.t_final,
                                             partial=partial, breakpoints=self.breakpoints)
        times = np.concatenate([ti, [t_reached]])
        X, Y, XI = sample(times)
        self.t_last = t_reached
        return self._rows(times, np.full(len(times), self.j), X, Y, XI)


def signal_breakpoints(*signals, limit: int = 1_000_000) -> np.ndarray | None:
    """Union of the breakpoint times of piecewise-linear signals (None if none, or more than ``limit``)."""
    ts = [np.asarray(sig.times, float) for sig in signals if sig is not None and hasattr(sig, "times")]
    if not ts or sum(len(t) for t in ts) > limit:
        return None
    return np.unique(np.concatenate(ts))


def sample_arc(result, *, samples_per_flow: int = 16, sampling: SamplingOptions | None = None,
               signal_breaks: bool = True) -> ArcRows:
    """The whole sampled hybrid arc of a finished ``result`` as one :class:`ArcRows` (used by plot.py).

    With ``signal_breaks`` the breakpoints of the run's disturbance and noise are sampled too.
    """
    bps = signal_breakpoints(getattr(result, "disturbance", None), getattr(result, "noise", None)) if signal_breaks else None
    s = ArcSampler(result.plant, result.pairs, t_final=float(result.t_final), initial_state=result.initial_state,
                   initial_potentials=result.initial_potentials, breakpoints=bps,
                   sampling=sampling if sampling is not None else SamplingOptions(samples_per_flow=samples_per_flow))
    sample = _result_sampler(result, s.n, s.p, s.K)
    blk = _SpikeBlock(result.spikes, 0, len(result.spikes), s.n, s.K)
    return ArcRows.concatenate([s.start(sample, blk), s.spikes(sample, blk), s.tail(sample, result.t_end)])


class RerunStreamer:
    """Incremental Rerun logger for one simulation.

    Two ways to feed it, both ending with :meth:`finish`:

    * from a result that grows (or a finished one)::

          streamer = RerunStreamer(recording, plant, pairs, t_final=T, initial_state=x0)
          streamer.send_chunk(result_so_far)   # any number of times: sends what is new
          streamer.finish(result)

      ``result_so_far`` needs ``spikes`` (all spikes so far), ``sample(times)`` and ``t_end``.

    * from the engine's raw chunks (what :func:`neurospike.simulate` does with ``recording=``)::

          streamer.send_chunk(system=system, spikes=sim.take_spikes(), segments=sim.take_segments(),
                              t_end=sim.time, state=sim.augmented_state)
          streamer.finish(result)

      Only the previous chunk's last flow segment is kept, so memory stays bounded.

    Each chunk is logged up to the time reached (the open flow after the last spike included), so a live
    viewer follows the run.  ``chunk_spikes`` bounds how many spikes go into one ``send_columns`` batch.
    Optional ``disturbance`` / ``noise`` (:class:`~neurospike.PiecewiseLinear`) are logged as ``v/<c>``
    and ``w/<i>`` on the same rows.
    """

    def __init__(
        self,
        recording,
        plant,
        pairs,
        *,
        t_final: float,
        initial_state=None,
        initial_potentials=None,
        disturbance=None,
        noise=None,
        samples_per_flow: int = 16,
        sampling: SamplingOptions | None = None,
        chunk_spikes: int = 4096,
        send_blueprint: bool = True,
        zoom: tuple[float, float] | None = None,
        text_log: bool = True,
        max_text_log: int | None = 100_000,
        flush_rows: int = 20_000,
        flush_interval: float = 0.5,
        max_rows: int | None = 1_000_000,
        stats: dict | None = None,
    ) -> None:
        import rerun as rr

        if not isinstance(recording, rr.RecordingStream):
            raise TypeError(
                f"recording must be a rerun.RecordingStream (never the global recording), got {type(recording).__name__}"
            )
        self.rec = recording
        self.plant = plant
        self.pairs = _as_pairs(pairs)
        self.t_final = float(t_final)
        self.n = int(np.asarray(plant.A).shape[0])
        self.p = int(np.asarray(plant.C).shape[0])
        self.m = int(np.asarray(plant.B).shape[1])
        self.K = len(self.pairs)
        self.B = np.asarray(plant.B, float)
        self.sampling = sampling if sampling is not None else SamplingOptions(samples_per_flow=int(samples_per_flow))
        self.chunk_spikes = max(1, int(chunk_spikes))
        self.text_log = text_log
        self.max_text_log = max_text_log
        self.disturbance = disturbance
        self.noise = noise
        self.inputs_used = sorted({int(p.input) for p in self.pairs})
        self.zoom = (0.5 * self.t_final, self.t_final) if zoom is None else (float(zoom[0]), float(zoom[1]))
        self._arc = ArcSampler(plant, self.pairs, t_final=self.t_final, initial_state=initial_state,
                               initial_potentials=initial_potentials, sampling=self.sampling,
                               breakpoints=signal_breakpoints(disturbance, noise) if self.sampling.samples_per_flow else None)
        self._finished = False
        self._segs = None  # engine mode: (times list, z (S, dim), sign (S, w)) from the last segment on
        # batching: rows and spikes are buffered and sent together (fewer, larger Rerun chunks) when
        # flush_rows rows are pending or flush_interval seconds passed since the last send
        self.flush_rows = max(1, int(flush_rows))
        self.flush_interval = float(flush_interval)
        self._pending_rows: list[ArcRows] = []
        self._pending_spikes: list[tuple[_SpikeBlock, ArcRows]] = []
        self._pending_count = 0
        self._last_flush = time.monotonic()
        # row budget (rows of every x/y/xi series): past half of it only the jump sides are logged, at the
        # budget logging stops (with a warning in the spike log) -- huge runs stay viewable and files bounded
        self.max_rows = None if max_rows is None else max(4, int(max_rows))
        self.degraded_at: float | None = None
        self.truncated_at: float | None = None
        self.stats = stats
        self.rows_sent = 0  # rows of every x/y/xi entity
        self.spikes_sent = 0
        self._send_static(send_blueprint)

    # ------------------------------------------------------------------ static
    def _send_static(self, send_blueprint: bool) -> None:
        import rerun as rr

        rec = self.rec
        for i in range(self.n):
            rec.log(f"x/{i}", rr.SeriesLines(colors=[PALETTE[i % 10]], names=[f"x{i}"], widths=[2.0],
                                             aggregation_policy="MinMax"), static=True)
        for i in range(self.p):
            rec.log(f"y/{i}", rr.SeriesLines(colors=[PALETTE[i % 10]], names=[f"y{i}"], widths=[2.0],
                                             aggregation_policy="MinMax"), static=True)
        for i in self.inputs_used:
            # colours and marker sizes of the spike points are sent per spike (neuron colour, size ~ |u|)
            rec.log(f"u/{i}", rr.SeriesPoints(names=[f"u{i} spikes"], markers=["circle"]), static=True)
            # stems: no aggregation, so the (t,0) -> (t,u) -> (t,0) order is kept when zoomed out
            rec.log(f"u/{i}/stem", rr.SeriesLines(colors=[STEM_COLOR], names=[f"u{i}"], widths=[1.0],
                                                  aggregation_policy="Off"), static=True)
        for k in range(self.K):
            for nrn in (1, 2):
                col = NEURON_COLORS[nrn]
                suffix = "" if self.K == 1 else f" (pair {k})"
                rec.log(f"xi/{k}/{nrn}", rr.SeriesLines(colors=[col], names=[f"ξ{nrn}{suffix}"], widths=[1.5],
                                                        aggregation_policy="MinMax"), static=True)
                rec.log(f"xi/{k}/{nrn}/threshold",
                        rr.SeriesLines(colors=[_lighten(col)], names=[f"Δ{nrn}{suffix}"], widths=[1.0]), static=True)
        for c in range(self._channels(self.disturbance)):
            rec.log(f"v/{c}", rr.SeriesLines(colors=[PALETTE[(c + 4) % 10]], names=[f"v{c}"], widths=[1.0],
                                             aggregation_policy="MinMax"), static=True)
        for c in range(self._channels(self.noise)):
            rec.log(f"w/{c}", rr.SeriesLines(colors=[PALETTE[(c + 7) % 10]], names=[f"w{c}"], widths=[1.0],
                                             aggregation_policy="MinMax"), static=True)
        if send_blueprint:
            rec.send_blueprint(default_blueprint(self.n, self.p, self.m, self.K, inputs_used=self.inputs_used,
                                                 signals=self.disturbance is not None or self.noise is not None,
                                                 zoom=self.zoom),
                               make_active=True, make_default=True)

    @staticmethod
    def _channels(sig) -> int:
        if sig is None:
            return 0
        ch = getattr(sig, "channels", None)
        if ch is None:
            ch = np.asarray(sig(np.array([0.0]))).reshape(1, -1).shape[1]
        return int(ch)

    # ------------------------------------------------------------------ sending
    @staticmethod
    def _indexes(t, j, row):
        import rerun as rr

        return [
            _duration_column("time", t),
            rr.TimeColumn("jump", sequence=np.asarray(j, np.int64)),
            rr.TimeColumn("row", sequence=np.asarray(row, np.int64)),
        ]

    def _send_series(self, entity: str, t, j, row, values) -> None:
        import rerun as rr

        if len(t):
            self.rec.send_columns(entity, indexes=self._indexes(t, j, row),
                                  columns=rr.Scalars.columns(scalars=np.asarray(values, float)))

    def _send_rows(self, rows: ArcRows) -> None:
        if not len(rows):
            return
        t, j, r = rows.time, rows.jump, rows.row
        for i in range(self.n):
            self._send_series(f"x/{i}", t, j, r, rows.states[i])
        for i in range(self.p):
            self._send_series(f"y/{i}", t, j, r, rows.outputs[i])
        for k in range(self.K):
            for nrn in (1, 2):
                self._send_series(f"xi/{k}/{nrn}", t, j, r, rows.potentials[k, nrn - 1])
        for name, sig in (("v", self.disturbance), ("w", self.noise)):
            if sig is not None:
                vals = np.asarray(sig(t), float).reshape(len(t), -1)
                for c in range(vals.shape[1]):
                    self._send_series(f"{name}/{c}", t, j, r, vals[:, c])
        self.rows_sent += len(rows)

    def _send_spikes(self, blk: _SpikeBlock, rows: ArcRows) -> None:
        import rerun as rr

        idx = rows.spike_index
        B = len(idx)
        if not B:
            return
        k0 = int(idx[0])
        ts, pair, neuron, u = blk.time, blk.pair, blk.neuron, blk.input
        jj = idx + 1
        rr_ = rows.spike_row
        inputs = np.array([int(self.pairs[k].input) for k in pair], np.int64)
        amax = max(max(abs(float(a)) for p in self.pairs for a in p.alpha), 1e-300)
        for i in self.inputs_used:
            sel = inputs == i
            if not sel.any():
                continue
            # points at (t_j, u_j): colour = neuron, marker size ~ |u_j|
            colors = np.array([NEURON_COLORS[int(q)] for q in neuron[sel]], np.uint8).reshape(-1, 3)
            sizes = (2.0 + 3.0 * np.abs(u[sel]) / amax).astype(np.float32)
            self.rec.send_columns(
                f"u/{i}", indexes=self._indexes(ts[sel], jj[sel], rr_[sel]),
                columns=[*rr.Scalars.columns(scalars=u[sel]), *rr.SeriesPoints.columns(colors=colors, marker_sizes=sizes)],
            )
            # stems (t, 0) -> (t, u) -> (t, 0)
            us = u[sel]
            v3 = np.stack([np.zeros_like(us), us, np.zeros_like(us)], axis=1).reshape(-1)
            self._send_series(f"u/{i}/stem", np.repeat(ts[sel], 3), np.repeat(jj[sel], 3), np.repeat(rr_[sel], 3), v3)

        if self.text_log and (self.max_text_log is None or k0 < self.max_text_log):
            lim = B if self.max_text_log is None else min(B, self.max_text_log - k0)
            xb, xa = blk.state_before, blk.state_after
            texts = [
                f"t={ts[q]:.6f} pair {pair[q]} neuron {neuron[q]}: u{int(self.pairs[pair[q]].input)} {u[q]:+.6g}"
                + (f", x {xb[q, 0]:.6g} -> {xa[q, 0]:.6g}" if self.n == 1 else "")
                for q in range(lim)
            ]
            levels = ["SPIKE+" if neuron[q] == 2 else "SPIKE-" for q in range(lim)]
            colors = np.array([NEURON_COLORS[int(neuron[q])] for q in range(lim)], np.uint8).reshape(-1, 3)
            self.rec.send_columns("spikes", indexes=self._indexes(ts[:lim], jj[:lim], rr_[:lim]),
                                  columns=rr.TextLog.columns(text=texts, level=levels, color=colors))
        self.spikes_sent += B

    def _advance(self, sample, spikes, n_total: int, t_reached: float | None, offset: int = 0,
                 partial: bool = False) -> int:
        """Send spikes ``spikes_done .. n_total - 1`` (``spikes`` indexed from ``offset``), then the tail."""
        if self.truncated_at is not None:
            return 0
        arc = self._arc
        if not arc.started:
            first = _SpikeBlock(spikes, 0, min(1, n_total - offset), self.n, self.K) if n_total > offset else None
            self._queue(arc.start(sample, first))
        sent0 = arc.spikes_done
        while arc.spikes_done < n_total:
            k1 = min(n_total, arc.spikes_done + self.chunk_spikes)
            if self.max_rows is not None:
                used = self.rows_sent + self._pending_count
                if self.degraded_at is None and used >= self.max_rows // 2:
                    self._degrade()
                if self.degraded_at is not None:  # at most 2 rows per spike now; keep 2 rows for a tail
                    k1 = min(k1, arc.spikes_done + max(0, (self.max_rows - used - 2) // 2))
                    if k1 <= arc.spikes_done:
                        self._truncate()
                        return arc.spikes_done - sent0
            blk = _SpikeBlock(spikes, arc.spikes_done - offset, k1 - offset, self.n, self.K)
            rows = arc.spikes(sample, blk)
            self._queue(rows, blk)
        if t_reached is not None:
            self._queue(arc.tail(sample, t_reached, partial=partial))
        if self._pending_count >= self.flush_rows or time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()
        return arc.spikes_done - sent0

    def _log_note(self, t: float, text: str, level: str = "WARN") -> None:
        import rerun as rr

        self.rec.send_columns("spikes", indexes=self._indexes([t], [self._arc.j], [max(self._arc.next_row - 1, 0)]),
                              columns=rr.TextLog.columns(text=[text], level=[level]))

    def _degrade(self) -> None:
        arc = self._arc
        self.degraded_at = arc.t_last
        arc.sampling = SamplingOptions(samples_per_flow=0)
        arc.breakpoints = None
        self.flush()
        self._log_note(arc.t_last, f"from t={arc.t_last:.6f}: only the jump sides are logged (half of the row budget "
                                   f"of {self.max_rows} rows per series used)", level="INFO")

    def _truncate(self) -> None:
        self.flush()
        self.truncated_at = self._arc.t_last
        self._log_note(self.truncated_at, f"log truncated at t={self.truncated_at:.6f} after {self._arc.spikes_done} "
                                          f"spikes: row budget of {self.max_rows} rows per series reached "
                                          f"(raise max_rows / --max-rows)")

    def _queue(self, rows: ArcRows, blk: _SpikeBlock | None = None) -> None:
        if len(rows):
            self._pending_rows.append(rows)
            self._pending_count += len(rows)
        if blk is not None and len(blk):
            self._pending_spikes.append((blk, rows))
        if self._pending_count >= self.flush_rows:
            self.flush()

    def flush(self) -> None:
        """Send the buffered rows and spikes now."""
        if self._pending_rows:
            rows = self._pending_rows[0] if len(self._pending_rows) == 1 else ArcRows.concatenate(self._pending_rows)
            self._send_rows(rows)
        if self._pending_spikes:
            blk = _SpikeBlock.concatenate([b for b, _ in self._pending_spikes])
            rows = ArcRows.concatenate([r for _, r in self._pending_spikes])
            self._send_spikes(blk, rows)
        self._pending_rows, self._pending_spikes, self._pending_count = [], [], 0
        self._last_flush = time.monotonic()

    # ------------------------------------------------------------------ public
    def send_chunk(self, result=None, *, system=None, spikes=None, segments=None, t_end=None, state=None,
                   partial: bool = True) -> int:
        """Send what is new: either ``send_chunk(result_so_far)`` or the engine's raw chunk
        ``send_chunk(system=, spikes=, segments=, t_end=, state=)``. Returns the number of new spikes sent.

        ``partial`` (result form): the run goes on after ``result.t_end``.
        """
        if self._finished:
            raise RuntimeError("RerunStreamer.finish() was already called")
        if result is not None:
            sample = _result_sampler(result, self.n, self.p, self.K)
            t_reached = float(getattr(result, "t_end", np.nan))
            return self._advance(sample, result.spikes, len(result.spikes),
                                 t_reached if np.isfinite(t_reached) else None, partial=partial)
        if system is None or spikes is None or segments is None or t_end is None:
            raise TypeError("send_chunk needs a result, or system=, spikes=, segments= and t_end=")
        return self._send_engine_chunk(system, spikes, segments, float(t_end))

    def _send_engine_chunk(self, system, spikes: dict, segments: dict, t_end: float) -> int:
        from .simulate import _spike_train

        if self.truncated_at is not None:
            return 0
        seg_t = np.asarray(segments["time"], float)
        if len(seg_t):
            dim = np.asarray(segments["z"]).reshape(len(seg_t), -1).shape[1]
            new = (seg_t, np.asarray(segments["z"], float).reshape(len(seg_t), dim),
                   np.asarray(segments["sign"], np.int8).reshape(len(seg_t), -1))
            if self._segs is None:
                self._segs = new
            else:  # keep the previous chunk's last segment: it covers the start of this chunk
                old = self._segs
                self._segs = tuple(np.concatenate([o[-1:], nw]) for o, nw in zip(old, new))
        if self._segs is None:
            return 0  # nothing recorded yet (record_events=False?)
        segs = self._segs
        sample = _window_sampler(system, segs[0], segs[1], segs[2], t_end, self.n, self.p, self.K)

        train = _spike_train(spikes, self.plant, self.pairs, self.n)
        offset = self._arc.spikes_done
        sent = self._advance(sample, train, offset + len(train), t_end, offset=offset, partial=True)
        # only the last segment is needed to continue
        self._segs = tuple(a[-1:] for a in segs)
        return sent

    def finish(self, result=None) -> None:
        """Send what is left (from ``result`` if given), the threshold lines, and flush."""
        if self._finished:
            return
        if result is not None:
            if getattr(result, "recorded", True) is not False:  # record_events=False: nothing to sample
                self.send_chunk(result, partial=False)
        self.flush()
        arc = self._arc
        if arc.started:
            t_line = np.array([0.0, arc.t_last])
            j_line = np.array([0, arc.j])
            r_line = np.array([0, max(arc.next_row - 1, 0)])
            for k, pair in enumerate(self.pairs):
                for nrn in (1, 2):
                    d = float(pair.delta[nrn - 1])
                    self._send_series(f"xi/{k}/{nrn}/threshold", t_line, j_line, r_line, np.array([d, d]))
        self.rec.flush()
        self._finished = True
        if self.stats is not None:
            self.stats.update(rows=self.rows_sent, spikes_logged=self.spikes_sent, max_rows=self.max_rows,
                              degraded_at=self.degraded_at, truncated_at=self.truncated_at)


def log_to_rerun(
    result,
    recording,
    *,
    samples_per_flow: int = 16,
    sampling: SamplingOptions | None = None,
    chunk_spikes: int = 4096,
    send_blueprint: bool = True,
    zoom: tuple[float, float] | None = None,
    text_log: bool = True,
    max_rows: int | None = 1_000_000,
    stats: dict | None = None,
) -> RerunStreamer:
    """Log a finished simulation ``result`` to the Rerun ``recording`` (a :class:`rerun.RecordingStream`).

    The data is sent with ``send_columns`` in blocks of ``chunk_spikes`` spikes.  ``zoom = (t0, t1)``
    is the steady-state window of the zoomed state plot (default: the second half of the run).
    ``max_rows`` bounds the rows of every series (None: unbounded): past half of it only the jump sides
    are logged, at the budget logging stops; see the streamer's ``degraded_at`` / ``truncated_at``.
    Returns the (finished) :class:`RerunStreamer`; its ``rows_sent`` is the
    number of rows of every state/output/potential entity.
    """
    if getattr(result, "recorded", True) is False:
        raise ValueError("log_to_rerun needs the event log: simulate with record_events=True")
    streamer = RerunStreamer(
        recording,
        result.plant,
        result.pairs,
        t_final=float(result.t_final),
        initial_state=result.initial_state,
        initial_potentials=result.initial_potentials,
        disturbance=getattr(result, "disturbance", None),
        noise=getattr(result, "noise", None),
        samples_per_flow=samples_per_flow,
        sampling=sampling,
        chunk_spikes=chunk_spikes,
        send_blueprint=send_blueprint,
        zoom=zoom,
        text_log=text_log,
        max_rows=max_rows,
        stats=stats,
    )
    streamer.finish(result)
    return streamer
