"""Sampling of the hybrid arc for display: the rows that Rerun recordings and figures draw.

The hybrid arc itself (start, both sides of every jump, end) is :mod:`neurospike.arc`; this
module adds exact samples inside the flows, block by block, so that a recording can be sent
while a run is computed. Nothing here needs Rerun or matplotlib.

Rows, in order: the start point (t = 0, j = 0); then for every spike j = 1, 2, ...: the
interior samples of the flow leading to it, its pre-jump side (jump = j - 1), its post-jump
side (jump = j); and, whenever the arc is known further than the last spike, interior samples
of the open flow and a row at the time reached. Simultaneous jumps share their middle sides,
so every (t, j) of the hybrid arc appears exactly once.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Sequence

import numpy as np

from .engine import FlowRecord
from .errors import InvalidInputError

__all__ = ["SamplingOptions", "ArcRows", "SpikeBlock", "ArcSampler", "Sampler", "record_sampler",
           "result_sampler", "signal_breakpoints", "sample_arc", "as_pairs"]


def as_pairs(pairs: Any) -> tuple:
    """A pair or a sequence of pairs, as a tuple."""
    if isinstance(pairs, (list, tuple)):
        return tuple(pairs)
    return (pairs,)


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
            raise InvalidInputError(f"samples_per_flow must be a non-negative integer, got {self.samples_per_flow!r}")
        if self.max_samples_per_flow < self.samples_per_flow:
            raise InvalidInputError("max_samples_per_flow must be >= samples_per_flow")
        if self.max_spacing is not None and not self.max_spacing > 0:
            raise InvalidInputError(f"max_spacing must be > 0, got {self.max_spacing!r}")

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


class SpikeBlock:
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
    def concatenate(cls, blocks: Sequence["SpikeBlock"]) -> "SpikeBlock":
        out = cls.__new__(cls)
        for name in cls.__slots__:
            setattr(out, name, np.concatenate([getattr(b, name) for b in blocks], axis=0))
        return out


Sampler = Callable[[np.ndarray], "tuple[np.ndarray, np.ndarray, np.ndarray]"]


def record_sampler(record: FlowRecord, t_end: float) -> Sampler:
    """sample(times) -> (X (n, T), Y (p, T), XI (K, 2, T)) from a flow record, passing the engine
    only the segments that cover the times (a long run has millions of them)."""
    def sample(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times = np.asarray(times, float)
        part = record.covering(float(times.min()), float(times.max())) if len(times) else record
        s = part.sample(times, t_end)
        return s.states, s.outputs, s.potentials

    return sample


def result_sampler(result: Any, n: int, p: int, K: int) -> Sampler:
    """sample(times) -> (X (n, T), Y (p, T), XI (K, 2, T)), exact post-jump values, of a result
    (or of any object with ``sample(times)`` returning states, outputs and potentials)."""
    record = getattr(result, "flow_record", None)
    if record is not None and len(record):
        return record_sampler(record, float(result.t_end))

    def sample(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        self.pairs = as_pairs(pairs)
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

    def start(self, sample, first_spikes: SpikeBlock | None = None) -> ArcRows:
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
            x0 = first_spikes.state_before[0] if at0 and first_spikes is not None else X[:, 0]
            self.initial_state = x0
        xi0 = self.initial_potentials
        if xi0 is None:
            xi0 = first_spikes.potentials_before[0] if at0 and first_spikes is not None else XI[:, :, 0]
            self.initial_potentials = xi0
        self.started = True
        self.t_last, self.j = 0.0, 0
        return self._rows(np.array([0.0]), np.array([0]), x0[:, None], (self.C @ x0 + w0)[:, None], xi0[:, :, None])

    def spikes(self, sample, blk: SpikeBlock) -> ArcRows:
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
    """The whole sampled hybrid arc of a finished ``result`` as one :class:`ArcRows`.

    With ``signal_breaks`` the breakpoints of the run's disturbance and noise are sampled too.
    """
    bps = signal_breakpoints(getattr(result, "disturbance", None), getattr(result, "noise", None)) if signal_breaks else None
    s = ArcSampler(result.plant, result.pairs, t_final=float(result.t_final), initial_state=result.initial_state,
                   initial_potentials=result.initial_potentials, breakpoints=bps,
                   sampling=sampling if sampling is not None else SamplingOptions(samples_per_flow=samples_per_flow))
    sample = result_sampler(result, s.n, s.p, s.K)
    blk = SpikeBlock(result.spikes, 0, len(result.spikes), s.n, s.K)
    return ArcRows.concatenate([s.start(sample, blk), s.spikes(sample, blk), s.tail(sample, result.t_end)])
