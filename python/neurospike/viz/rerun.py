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
``x/<i>``                      state i (SeriesLines, named as the plant's state i)
``norm/x``                     with more than 16 states: their norm ``max_i |x_i|`` (SeriesLines)
``y/<i>``                      measured output i, noise included (SeriesLines, named
                               as the plant's output i)
``u/<i>``                      spiking input i (named as the plant's): one point per spike at
                               (t_j, signed amplitude -alpha_1 / +alpha_2), coloured
                               by neuron, size ~ amplitude (SeriesPoints)
``u/<i>/stem``                 the same spikes drawn as stems 0 -> u -> 0 (SeriesLines)
``u/<i>/pair/<k>``             with several pairs: the spikes of pair k on input i,
                               in the pair's colour, legend "pair k" (SeriesPoints)
``xi/<k>/<n>``                 potential of neuron n (1 or 2) of pair k (SeriesLines)
``xi/<k>/<n>/threshold``       its threshold delta as a constant line (SeriesLines)
``v/<c>``, ``w/<i>``           disturbance and measurement noise, when present
``spikes``                     one TextLog line per spike
=============================  ====================================================

``<i>`` is the index, or the plant's name of the state, input or output where it has one (python-control's
``states=``, ``inputs=``, ``outputs=``), escaped by Rerun's ``escape_entity_path_part``: ``x/position``,
``u/pump``, ``y/level\\ sensor`` (:func:`~neurospike.viz.rerun_layout.entity_parts`).

Both sides of every jump are logged: the row before the jump has ``jump = j - 1``, the row after
it ``jump = j``, both at the same ``time`` and in consecutive rows (a vertical segment in the plot).
Simultaneous jumps share their middle sides, so every (t, j) of the hybrid arc appears exactly once.
Between jumps the flow is sampled exactly (``result.sample`` or the engine's sampler): see
:class:`SamplingOptions`; the breakpoints of piecewise-linear disturbance/noise are sampled too.
The default blueprint (:func:`default_blueprint`) shows the states with a zoom on the steady
state, the outputs, the spikes in a panel of their own (y range +-1.25 max alpha), the potentials
with their thresholds and the spike log; the states of a plant of more than 16 as ``ns.plot_run`` draws
them, the norm ``norm/x`` and a few chosen states. It opens on the ``time`` timeline, or on ``jump`` with
``timeline="jump"`` (``neurospike run --timeline jump``); the zoom shows the steady-state window on
both: t in [t0, t1] on ``time``, the jumps of the spikes in that window on ``jump``.

Colours: neuron 1 (negative spikes) red, neuron 2 (positive) green, everywhere; states and
outputs take :data:`PALETTE` (matplotlib's tab10 without its red and green), pairs
:data:`PAIR_COLORS` (with one pair the spikes keep the neuron colours; with several, each
pair's spikes and potentials take the pair's colour, neuron 2 a lighter shade).
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from ..arc_sampling import (ArcRows, ArcSampler, SamplingOptions, SpikeBlock, as_pairs, record_sampler,
                            result_sampler, signal_breakpoints)
from ..engine import FlowRecord
from ..errors import InvalidInputError, InvalidTypeError
from .rerun_layout import (NEURON_COLORS, NORM_COLOR, NORM_ENTITY, PAIR_COLORS, PALETTE, STEM_COLOR, TIMELINES,
                           blueprint_layout, default_blueprint, entity_parts, jump_window, lighten, pair_color,
                           seconds_to_ns, shown_states)

__all__ = ["RerunStreamer", "log_to_rerun", "default_blueprint", "seconds_to_ns", "jump_window", "flush_recording",
           "PALETTE", "NEURON_COLORS", "PAIR_COLORS", "STEM_COLOR", "TIMELINES"]


def flush_recording(recording) -> str | None:
    """``recording.flush()``; if a viewer (gRPC) sink failed -- the viewer went away -- return its error
    instead of raising, so that the run and the other sinks (a file) go on. Other errors are raised."""
    try:
        recording.flush()
    except RuntimeError as e:
        msg = " ".join(str(e).split())
        if "grpc" in msg.lower():
            return msg
        raise
    return None


def _duration_column(timeline: str, t_seconds: np.ndarray):
    import rerun as rr

    # Pass timedelta64[ns] explicitly: rerun converts float seconds by truncation.
    return rr.TimeColumn(timeline, duration=seconds_to_ns(t_seconds).astype("timedelta64[ns]"))


class RerunStreamer:
    """Incremental Rerun logger for one simulation.

    Two ways to feed it, both ending with :meth:`finish`:

    * from a result that grows (or a finished one)::

          streamer = RerunStreamer(recording, plant, pairs, t_final=T, initial_state=x0)
          streamer.send_chunk(result_so_far)   # any number of times: sends what is new
          streamer.finish(result)

      ``result_so_far`` needs ``spikes`` (all spikes so far), ``sample(times)`` and ``t_end``.

    * from the chunks of a run as it is computed (what :func:`neurospike.simulate` does with
      ``recording=``): the spikes of the chunk (a :class:`~neurospike.SpikeTrain`), its flow
      record and the time reached::

          streamer.send_chunk(spikes=new_spikes, flows=new_flows, t_end=t_reached)
          streamer.finish(result)

      Only the previous chunk's last flow segment is kept, so memory stays bounded.

    Each chunk is logged up to the time reached (the open flow after the last spike included), so a live
    viewer follows the run.  ``chunk_spikes`` bounds how many spikes go into one ``send_columns`` batch.
    Optional ``disturbance`` / ``noise`` (:class:`~neurospike.PiecewiseLinear`) are logged as ``v/<c>``
    and ``w/<i>`` on the same rows.

    ``states`` (indices, at most 5) are the states a plant of more than 16 is drawn with beside their norm
    (:func:`~neurospike.viz.rerun_layout.shown_states`).

    ``timeline`` is the timeline the blueprint opens on; ``zoom_jumps`` the zoom window on ``jump``
    (when the spikes are known up front, as in :func:`log_to_rerun`); otherwise it is counted while
    the spikes stream and the blueprint is sent again, with it, by :meth:`finish`.

    A viewer that goes away mid-run (its gRPC sink fails) does not stop the run: the other sinks
    (a file) keep receiving everything, :attr:`viewer_lost` holds the sink's error (also in
    ``stats["viewer_lost"]``) and a :class:`RuntimeWarning` says so once.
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
        zoom_jumps: tuple[int, int] | None = None,
        timeline: str = "time",
        text_log: bool = True,
        max_text_log: int | None = 100_000,
        flush_rows: int = 20_000,
        flush_interval: float = 0.5,
        max_rows: int | None = 1_000_000,
        stats: dict | None = None,
        states: Sequence[int] | None = None,
    ) -> None:
        import rerun as rr

        if not isinstance(recording, rr.RecordingStream):
            raise InvalidTypeError(
                f"recording must be a rerun.RecordingStream (never the global recording), got {type(recording).__name__}"
            )
        self.rec = recording
        self.plant = plant
        self.pairs = as_pairs(pairs)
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
        if timeline not in TIMELINES:
            raise InvalidInputError(f"timeline must be one of {', '.join(TIMELINES)}, got {timeline!r}")
        self.timeline = timeline
        self.zoom_jumps = None if zoom_jumps is None else (int(zoom_jumps[0]), int(zoom_jumps[1]))
        self._jumps_counted = [0, 0]  # spikes sent with t < t0, with t <= t1: the zoom window on `jump`
        self._blueprint_sent = False
        self.amax = max(max(abs(float(a)) for p in self.pairs for a in p.alpha), 1e-300)
        # what the blueprint is made of (and what a recording's application id names: application_id)
        self.layout = blueprint_layout(plant, self.pairs, t_final=self.t_final, zoom=self.zoom, timeline=timeline,
                                       signals=disturbance is not None or noise is not None, states=states)
        self.shown = shown_states(plant, states)  # None: every state is drawn, no norm is logged
        parts = entity_parts(plant)  # the entity paths x/<part>, u/<part>, y/<part>: the names where given
        self._x = [f"x/{q}" for q in parts["x"]]
        self._y = [f"y/{q}" for q in parts["y"]]
        self._u = {i: f"u/{parts['u'][i]}" for i in range(self.m)}
        self.viewer_lost: str | None = None
        self._arc = ArcSampler(plant, self.pairs, t_final=self.t_final, initial_state=initial_state,
                               initial_potentials=initial_potentials, sampling=self.sampling,
                               breakpoints=signal_breakpoints(disturbance, noise) if self.sampling.samples_per_flow else None)
        self._finished = False
        self._flows: FlowRecord | None = None  # chunk mode: the flows from the last chunk's last segment on
        # batching: rows and spikes are buffered and sent together (fewer, larger Rerun chunks) when
        # flush_rows rows are pending or flush_interval seconds passed since the last send
        self.flush_rows = max(1, int(flush_rows))
        self.flush_interval = float(flush_interval)
        self._pending_rows: list[ArcRows] = []
        self._pending_spikes: list[tuple[SpikeBlock, ArcRows]] = []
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
        npal = len(PALETTE)
        xl, ul, yl = self._labels()
        # the states drawn beside the norm of a large plant take the first colours, so that they differ
        colour = {i: q for q, i in enumerate(self.shown or [])}
        for i in range(self.n):
            rec.log(self._x[i], rr.SeriesLines(colors=[PALETTE[colour.get(i, i) % npal]], names=[xl[i]], widths=[2.0],
                                             aggregation_policy="MinMax"), static=True)
        if self.shown is not None:
            rec.log(NORM_ENTITY, rr.SeriesLines(colors=[NORM_COLOR], names=[f"max |x_i| ({self.n} states)"],
                                                widths=[2.0], aggregation_policy="MinMax"), static=True)
        for i in range(self.p):
            rec.log(self._y[i], rr.SeriesLines(colors=[PALETTE[i % npal]], names=[yl[i]], widths=[2.0],
                                             aggregation_policy="MinMax"), static=True)
        for i in self.inputs_used:
            # colours and marker sizes of the spike points are sent per spike (neuron colour, size ~ |u|)
            rec.log(self._u[i], rr.SeriesPoints(names=[f"{ul[i]} spikes"], markers=["circle"]), static=True)
            # stems: no aggregation, so the (t,0) -> (t,u) -> (t,0) order is kept when zoomed out
            rec.log(f"{self._u[i]}/stem", rr.SeriesLines(colors=[STEM_COLOR], names=[ul[i]], widths=[1.0],
                                                  aggregation_policy="Off"), static=True)
            if self.K > 1:  # one series per pair: its colour and its legend entry
                for k in self._pairs_on(i):
                    rec.log(f"{self._u[i]}/pair/{k}", rr.SeriesPoints(names=[f"pair {k}" + (f" → {ul[i]}" if self.m > 1 else "")],
                                                               markers=["circle"]), static=True)
        for k in range(self.K):
            for nrn in (1, 2):
                col = NEURON_COLORS[nrn] if self.K == 1 else pair_color(k, nrn)
                suffix = "" if self.K == 1 else f" (pair {k})"
                rec.log(f"xi/{k}/{nrn}", rr.SeriesLines(colors=[col], names=[f"ξ{nrn}{suffix}"], widths=[1.5],
                                                        aggregation_policy="MinMax"), static=True)
                rec.log(f"xi/{k}/{nrn}/threshold",
                        rr.SeriesLines(colors=[lighten(col)], names=[f"Δ{nrn}{suffix}"], widths=[1.0]), static=True)
        for c in range(self._channels(self.disturbance)):
            rec.log(f"v/{c}", rr.SeriesLines(colors=[PALETTE[(c + 4) % npal]], names=[f"v{c}"], widths=[1.0],
                                             aggregation_policy="MinMax"), static=True)
        for c in range(self._channels(self.noise)):
            rec.log(f"w/{c}", rr.SeriesLines(colors=[PALETTE[(c + 7) % npal]], names=[f"w{c}"], widths=[1.0],
                                             aggregation_policy="MinMax"), static=True)
        if send_blueprint:
            self._send_blueprint()

    def _labels(self) -> tuple[Sequence[str], Sequence[str], Sequence[str]]:
        """The plant's state, input and output names (python-control's), the defaults for bare matrices."""
        p = self.plant
        return (getattr(p, "state_labels", None) or [f"x{i}" for i in range(self.n)],
                getattr(p, "input_labels", None) or [f"u{i}" for i in range(self.m)],
                getattr(p, "output_labels", None) or [f"y{i}" for i in range(self.p)])

    def _send_blueprint(self) -> None:
        self.rec.send_blueprint(default_blueprint(**self.layout, zoom_jumps=self.zoom_jumps),
                                make_active=True, make_default=True)
        self._blueprint_sent = True

    def _pairs_on(self, i: int) -> list[int]:
        return [k for k, p in enumerate(self.pairs) if int(p.input) == i]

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
            self._send_series(self._x[i], t, j, r, rows.states[i])
        if self.shown is not None:
            self._send_series(NORM_ENTITY, t, j, r, np.abs(rows.states).max(axis=0))
        for i in range(self.p):
            self._send_series(self._y[i], t, j, r, rows.outputs[i])
        for k in range(self.K):
            for nrn in (1, 2):
                self._send_series(f"xi/{k}/{nrn}", t, j, r, rows.potentials[k, nrn - 1])
        for name, sig in (("v", self.disturbance), ("w", self.noise)):
            if sig is not None:
                vals = np.asarray(sig(t), float).reshape(len(t), -1)
                for c in range(vals.shape[1]):
                    self._send_series(f"{name}/{c}", t, j, r, vals[:, c])
        self.rows_sent += len(rows)

    def _send_spikes(self, blk: SpikeBlock, rows: ArcRows) -> None:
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
        amax = self.amax
        self._jumps_counted[0] += int(np.sum(ts < self.zoom[0]))
        self._jumps_counted[1] += int(np.sum(ts <= self.zoom[1]))
        for i in self.inputs_used:
            sel = inputs == i
            if not sel.any():
                continue
            # points at (t_j, u_j): colour = neuron, marker size ~ |u_j|
            colors = np.array([NEURON_COLORS[int(q)] for q in neuron[sel]], np.uint8).reshape(-1, 3)
            sizes = (2.0 + 3.0 * np.abs(u[sel]) / amax).astype(np.float32)
            self.rec.send_columns(
                self._u[i], indexes=self._indexes(ts[sel], jj[sel], rr_[sel]),
                columns=[*rr.Scalars.columns(scalars=u[sel]), *rr.SeriesPoints.columns(colors=colors, marker_sizes=sizes)],
            )
            # stems (t, 0) -> (t, u) -> (t, 0)
            us = u[sel]
            v3 = np.stack([np.zeros_like(us), us, np.zeros_like(us)], axis=1).reshape(-1)
            self._send_series(f"{self._u[i]}/stem", np.repeat(ts[sel], 3), np.repeat(jj[sel], 3), np.repeat(rr_[sel], 3), v3)
            if self.K > 1:
                for k in self._pairs_on(i):
                    sk = sel & (pair == k)
                    if sk.any():
                        self.rec.send_columns(
                            f"{self._u[i]}/pair/{k}", indexes=self._indexes(ts[sk], jj[sk], rr_[sk]),
                            columns=[*rr.Scalars.columns(scalars=u[sk]),
                                     *rr.SeriesPoints.columns(colors=np.array([pair_color(k)] * int(sk.sum()), np.uint8),
                                                              marker_sizes=(2.0 + 3.0 * np.abs(u[sk]) / amax
                                                                            ).astype(np.float32))])

        if self.text_log and (self.max_text_log is None or k0 < self.max_text_log):
            lim = B if self.max_text_log is None else min(B, self.max_text_log - k0)
            xb, xa = blk.state_before, blk.state_after
            ul = self._labels()[1]
            # the jump counter leads the line: a timeline column is too narrow for j >= 1000 and cuts it
            texts = [
                f"#{jj[q]} t={ts[q]:.6f} pair {pair[q]} neuron {neuron[q]}: {ul[int(self.pairs[pair[q]].input)]} {u[q]:+.6g}"
                + (f", x {xb[q, 0]:.6g} -> {xa[q, 0]:.6g}" if self.n == 1 else "")
                for q in range(lim)
            ]
            levels = ["SPIKE+" if neuron[q] == 2 else "SPIKE-" for q in range(lim)]
            colors = np.array([NEURON_COLORS[int(neuron[q])] if self.K == 1 else pair_color(int(pair[q]), int(neuron[q]))
                               for q in range(lim)], np.uint8).reshape(-1, 3)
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
            first = SpikeBlock(spikes, 0, min(1, n_total - offset), self.n, self.K) if n_total > offset else None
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
            blk = SpikeBlock(spikes, arc.spikes_done - offset, k1 - offset, self.n, self.K)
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

    def _queue(self, rows: ArcRows, blk: SpikeBlock | None = None) -> None:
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
            blk = SpikeBlock.concatenate([b for b, _ in self._pending_spikes])
            rows = ArcRows.concatenate([r for _, r in self._pending_spikes])
            self._send_spikes(blk, rows)
        self._pending_rows, self._pending_spikes, self._pending_count = [], [], 0
        self._last_flush = time.monotonic()

    # ------------------------------------------------------------------ public
    def send_chunk(self, result: Any = None, *, spikes: Any = None, flows: FlowRecord | None = None,
                   t_end: float | None = None, partial: bool = True) -> int:
        """Send what is new: either ``send_chunk(result_so_far)`` or a run's chunk
        ``send_chunk(spikes=, flows=, t_end=)``. Returns the number of new spikes sent.

        ``partial`` (result form): the run goes on after ``result.t_end``.
        """
        if self._finished:
            raise RuntimeError("RerunStreamer.finish() was already called")
        if result is not None:
            sample = result_sampler(result, self.n, self.p, self.K)
            t_reached = float(getattr(result, "t_end", np.nan))
            return self._advance(sample, result.spikes, len(result.spikes),
                                 t_reached if np.isfinite(t_reached) else None, partial=partial)
        if spikes is None or flows is None or t_end is None:
            raise InvalidTypeError("send_chunk needs a result, or spikes=, flows= and t_end=")
        return self._send_run_chunk(spikes, flows, float(t_end))

    def _send_run_chunk(self, spikes: Any, flows: FlowRecord, t_end: float) -> int:
        if self.truncated_at is not None:
            return 0
        if len(flows):  # keep the previous chunk's last segment: it covers the start of this chunk
            self._flows = flows if self._flows is None else FlowRecord.concatenate([self._flows, flows])
        if self._flows is None:
            return 0  # nothing recorded yet
        sample = record_sampler(self._flows, t_end)
        offset = self._arc.spikes_done
        sent = self._advance(sample, spikes, offset + len(spikes), t_end, offset=offset, partial=True)
        self._flows = self._flows.last()  # only the last segment is needed to continue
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
        if self._blueprint_sent and self.zoom_jumps is None and arc.started:
            # streamed: the zoom window on `jump` is known only now
            self.zoom_jumps = (self._jumps_counted[0], self._jumps_counted[1])
            self._send_blueprint()
        self.flush_recording()
        self._finished = True
        if self.stats is not None:
            self.stats.update(rows=self.rows_sent, spikes_logged=self.spikes_sent, max_rows=self.max_rows,
                              degraded_at=self.degraded_at, truncated_at=self.truncated_at,
                              viewer_lost=self.viewer_lost)

    def flush_recording(self) -> None:
        """Flush the recording; a viewer that went away is noted (:attr:`viewer_lost`), not raised."""
        err = flush_recording(self.rec)
        if err is not None and self.viewer_lost is None:
            self.viewer_lost = err
            import warnings

            warnings.warn(f"the Rerun viewer went away ({err}); the run went on and the other sinks got everything",
                          RuntimeWarning, stacklevel=3)


def log_to_rerun(
    result,
    recording,
    *,
    samples_per_flow: int = 16,
    sampling: SamplingOptions | None = None,
    chunk_spikes: int = 4096,
    send_blueprint: bool = True,
    zoom: tuple[float, float] | None = None,
    timeline: str = "time",
    text_log: bool = True,
    max_rows: int | None = 1_000_000,
    stats: dict | None = None,
    states: Sequence[int] | None = None,
) -> RerunStreamer:
    """Log a finished simulation ``result`` to the Rerun ``recording`` (a :class:`rerun.RecordingStream`).

    The data is sent with ``send_columns`` in blocks of ``chunk_spikes`` spikes.  ``zoom = (t0, t1)``
    is the steady-state window of the zoomed state plot (default: the second half of the run), on the
    ``time`` timeline and, through the spikes in it, on ``jump``; ``timeline`` the one the recording
    opens on (``time``, ``jump`` or ``row``).
    ``max_rows`` bounds the rows of every series (None: unbounded): past half of it only the jump sides
    are logged, at the budget logging stops; see the streamer's ``degraded_at`` / ``truncated_at``.
    A plant of more than 16 states opens on the norm ``max_i |x_i|`` (``norm/x``) and a few states: the
    ``states`` asked for (at most 5 indices), else the one each output reads most; every state is logged.
    Returns the (finished) :class:`RerunStreamer`; its ``rows_sent`` is the
    number of rows of every state/output/potential entity.
    """
    if getattr(result, "recorded", True) is False:
        raise InvalidInputError("log_to_rerun needs the event log: simulate with record_events=True")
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
        zoom_jumps=jump_window(result.spikes.time, zoom if zoom is not None else (0.5 * float(result.t_final),
                                                                                  float(result.t_final))),
        timeline=timeline,
        text_log=text_log,
        max_rows=max_rows,
        stats=stats,
        states=states,
    )
    streamer.finish(result)
    return streamer
