"""The look of neurospike's Rerun recordings: colours, the default blueprint, the zoom window on the
``jump`` timeline. See :mod:`neurospike.viz.rerun` for the entities."""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InvalidInputError


__all__ = ["application_id", "blueprint_layout", "default_blueprint", "entity_parts", "jump_window", "pair_color",
           "seconds_to_ns", "shown_states", "unique_parts", "MAX_STATE_LINES", "NORM_ENTITY", "NORM_COLOR", "PALETTE", "NEURON_COLORS", "PAIR_COLORS", "STEM_COLOR", "TIMELINES"]

TIMELINES = ("time", "jump", "row")

# Neuron colours: neuron 1 (negative spike) red, neuron 2 (positive) green -- tab10's red and green,
# as in the figures.
NEURON_COLORS = {1: (214, 39, 40), 2: (44, 160, 44)}
# States and outputs (RGB): matplotlib's tab10 without the neuron colours, so that no state or output
# line can be mistaken for a neuron.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),   # blue
    (255, 127, 14),   # orange
    (148, 103, 189),  # purple
    (23, 190, 207),   # cyan
    (227, 119, 194),  # pink
    (188, 189, 34),   # olive
    (140, 86, 75),    # brown
    (127, 127, 127),  # grey
)
# Pairs (spikes and potentials when there are several): bright colours far from red, green and the
# state colours, readable on the viewer's dark background.
PAIR_COLORS: tuple[tuple[int, int, int], ...] = (
    (255, 215, 0),    # gold
    (255, 64, 255),   # magenta
    (240, 240, 240),  # white
    (120, 140, 255),  # periwinkle
    (255, 160, 122),  # salmon
    (0, 229, 255),    # aqua
)
STEM_COLOR = (150, 150, 150)  # thin grey stems under the coloured spike points
# A plant with more states than this is drawn as ns.plot_run draws a large plant: the norm max_i |x_i|
# (logged at NORM_ENTITY) and a few chosen states; every state is still logged, for the user to add.
MAX_STATE_LINES = 16
NORM_ENTITY = "norm/x"
NORM_COLOR = (235, 235, 235)  # near white on the viewer's dark background, apart from every state colour


def unique_parts(parts: Sequence[str]) -> list[str]:
    """``parts`` made distinct, in order: a part equal to an earlier one gets ``_<index>`` (its position),
    then ``_<index>_2``, ... until it is new, so that no two series ever share an entity path."""
    out: list[str] = []
    used: set[str] = set()
    for i, part in enumerate(parts):
        cand, extra = part, 1
        while cand in used:
            cand = f"{part}_{i}" if extra == 1 else f"{part}_{i}_{extra}"
            extra += 1
        used.add(cand)
        out.append(cand)
    return out


def entity_parts(plant: Any) -> dict[str, list[str]]:
    """The last entity-path part of each state (``"x"``), input (``"u"``) and output (``"y"``) of ``plant``.

    Where the plant's names were given (python-control's ``states=``, ``inputs=``, ``outputs=``, kept by
    :class:`~neurospike.Plant`) a series is named after them, escaped by Rerun's own
    ``escape_entity_path_part`` (``"tank level"`` -> ``x/tank\\ level``): a user finds ``x/position``, not
    ``x/0``. Names that are not given keep the index (``x/0``, ``u/1``), as for bare matrices.
    Every part is distinct (:func:`unique_parts`).
    """
    shape = {"x": int(np.asarray(plant.A).shape[0]), "u": int(np.asarray(plant.B).shape[1]),
             "y": int(np.asarray(plant.C).shape[0])}
    named_fn = getattr(plant, "named", None)
    given = named_fn() if callable(named_fn) else {}
    out: dict[str, list[str]] = {}
    for key, kind in (("x", "states"), ("u", "inputs"), ("y", "outputs")):
        names = given.get(kind)
        if names is None or len(names) != shape[key]:
            out[key] = [str(i) for i in range(shape[key])]
            continue
        import rerun as rr

        out[key] = unique_parts([rr.escape_entity_path_part(str(name)) for name in names])
    return out


def shown_states(plant: Any, states: Sequence[int] | None = None) -> list[int] | None:
    """The states the default layout draws beside the norm ``max_i |x_i|``, or None when it draws every one.

    A plant of at most :data:`MAX_STATE_LINES` states is drawn whole, unless ``states`` are asked for.
    A larger one is drawn as :func:`~neurospike.plot_run` draws it (:mod:`neurospike.viz.figure_large`):
    the norm and at most ``MAX_LINES - 1`` states, those asked for with ``states`` (indices) or else the
    state each output reads most (the largest ``|C[i, j]|`` of output i), in the order of the outputs.
    """
    from .figure_large import MAX_LINES

    C = np.asarray(plant.C, float)
    n = C.shape[1]
    if states is None and n <= MAX_STATE_LINES:
        return None
    if states is not None:
        chosen = [int(i) for i in states]
        bad = [i for i in chosen if not 0 <= i < n]
        if bad:
            raise InvalidInputError(f"states {bad} out of range for a plant with {n} states")
        if len(chosen) > MAX_LINES - 1:
            raise InvalidInputError(f"at most {MAX_LINES - 1} states beside their norm, got {len(chosen)}")
        return list(dict.fromkeys(chosen))
    read = [int(np.argmax(np.abs(row))) for row in C if np.any(row)]
    return list(dict.fromkeys(read))[:MAX_LINES - 1]


def application_id(name: str, layout: Mapping[str, Any] | None = None) -> str:
    """The Rerun application id of a recording named ``name`` whose layout is ``layout``.

    The viewer keeps one blueprint (layout) per application id: a recording whose id is that of one
    already open is shown in the first one's layout (a 300 s tank's zoom on a 20 s run, or a 100 s run's
    axes on a 20 s run of the same scenario). So the id names the layout, not only the scenario:
    ``neurospike_<name>_<digest>``, the digest that of ``layout`` (the arguments of
    :func:`default_blueprint`, from :func:`blueprint_layout`). Runs that would be drawn alike share an
    id (and whatever the user arranged in the viewer for them); any change of the plant's shape, the
    pairs, the horizon, the zoom window or the timeline gives a new one. Without ``layout`` the id is
    ``neurospike_<name>``. Characters of ``name`` other than letters, digits, ``_``, ``-`` and ``.``
    become ``_``.
    """
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("_") or "run"
    if layout is None:
        return f"neurospike_{slug}"
    # repr of every float (json's): two layouts share a digest only when their numbers are equal
    digest = hashlib.sha256(json.dumps(dict(layout), sort_keys=True).encode()).hexdigest()[:8]
    return f"neurospike_{slug}_{digest}"


def blueprint_layout(plant: Any, pairs: Sequence[Any], *, t_final: float, zoom: tuple[float, float] | None = None,
                     timeline: str = "time", signals: bool = False, states: Sequence[int] | None = None
                     ) -> dict[str, Any]:
    """The arguments of :func:`default_blueprint` for a run of ``plant`` (A, B, C) with ``pairs``
    (:class:`~neurospike.NeuronPair`) on [0, ``t_final``]: its shape, the inputs the pairs kick, the
    zoom window (default the second half of the run), the spike panel's range (``max |alpha|``), the
    timeline it opens on and whether a panel of signals is drawn; the entity-path parts of the inputs
    used (:func:`entity_parts`: the plant's names where it has them); for a large plant the parts of the
    states drawn beside their norm (:func:`shown_states` of ``states``). Known before the run, so that the
    recording's :func:`application_id` can be chosen when it is created.
    """
    t_final = float(t_final)
    z = (0.5 * t_final, t_final) if zoom is None else (float(zoom[0]), float(zoom[1]))
    inputs_used = sorted({int(p.input) for p in pairs})
    parts = entity_parts(plant)
    shown = shown_states(plant, states)
    return {
        "nstates": int(np.asarray(plant.A).shape[0]),
        "noutputs": int(np.asarray(plant.C).shape[0]),
        "ninputs": int(np.asarray(plant.B).shape[1]),
        "npairs": len(pairs),
        "inputs_used": inputs_used,
        "input_parts": [parts["u"][i] for i in inputs_used],
        "state_parts": None if shown is None else [parts["x"][i] for i in shown],
        "signals": bool(signals),
        "zoom": z,
        "spike_range": max(max(abs(float(a)) for p in pairs for a in p.alpha), 1e-300),
        "timeline": str(timeline),
        "t_final": t_final,
    }


def lighten(rgb: tuple[int, int, int], amount: float = 0.55) -> tuple[int, int, int]:
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)  # type: ignore[return-value]


def pair_color(k: int, neuron: int | None = None) -> tuple[int, int, int]:
    """Colour of pair ``k`` (neuron 2 a lighter shade of it)."""
    rgb = PAIR_COLORS[k % len(PAIR_COLORS)]
    return lighten(rgb, 0.45) if neuron == 2 else rgb


MAX_LEGEND = 8  # legend entries a plot of the default layout's height shows in full


def _legend(rrb: Any, entries: int) -> Any:
    """The legend of a plot with ``entries`` series: hidden when it would be cut (names stay on hover)."""
    return None if entries <= MAX_LEGEND else rrb.PlotLegend(visible=False)


def jump_window(spike_times: Any, window: tuple[float, float]) -> tuple[int, int]:
    """The ``jump`` range of a time window: (jump counter at t0, jump counter at t1).

    The rows of ``t in [t0, t1]`` have ``jump`` in this range (spike j, at time t_j, takes the arc from
    ``jump = j - 1`` to ``jump = j``).
    """
    ts = np.asarray(spike_times, float)
    return int(np.sum(ts < float(window[0]))), int(np.sum(ts <= float(window[1])))


def seconds_to_ns(t: Any) -> np.ndarray:
    """Seconds -> integer nanoseconds (int64), rounded to nearest (``np.round(t * 1e9)``)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def default_blueprint(nstates: int, noutputs: int, ninputs: int, npairs: int, *, inputs_used: Sequence[int] | None = None,
                      input_parts: Sequence[str] | None = None, state_parts: Sequence[str] | None = None, signals: bool = False, zoom: tuple[float, float] | None = None,
                      zoom_jumps: tuple[int, int] | None = None, spike_range: float | None = None,
                      timeline: str = "time", t_final: float | None = None):
    """The default Rerun blueprint: states (and a zoom on ``zoom = (t0, t1)``, the steady state) |
    outputs | spiking inputs | potentials with thresholds | spike log.

    ``zoom_jumps = (j0, j1)`` is the zoom window on the ``jump`` timeline (:func:`jump_window` of the
    spike times; without it the zoom shows the whole run there). ``input_parts`` are the entity-path parts
    of the inputs in ``inputs_used`` (``u/<part>``, :func:`entity_parts`; default their indices).
    ``state_parts`` (a large plant, :func:`shown_states`): the states plots draw the norm
    :data:`NORM_ENTITY` and only these states (``x/<part>``), not every state line. ``spike_range`` (``max |alpha|``) fixes
    the y range of the spike panel to +-1.25 of it. ``timeline`` is the timeline the recording opens
    on (``time``, ``jump`` or ``row``). With ``signals`` a further plot shows the disturbance v and
    the measurement noise w. ``t_final`` makes every plot on ``time`` open on the whole run [0, t_final]
    (left to itself the viewer shows the last tens of seconds around the time cursor, and each plot
    fits its own data, so a spike panel whose last spike is early would not line up with the others).
    With several pairs each pair's potentials get a plot of their own (side by side, or tabs past
    four pairs), so that every legend fits; a legend of more than :data:`MAX_LEGEND` entries is hidden.
    """
    import rerun.blueprint as rrb
    import rerun.blueprint.encodings as rrbe

    if timeline not in TIMELINES:
        raise InvalidInputError(f"timeline must be one of {', '.join(TIMELINES)}, got {timeline!r}")
    inputs = sorted(set(range(ninputs) if inputs_used is None else inputs_used))
    if input_parts is None:
        input_parts = [str(i) for i in inputs]
    elif inputs_used is None or len(input_parts) != len(inputs_used):
        raise InvalidInputError(f"input_parts must name each of inputs_used, got {list(input_parts)} for {inputs_used}")
    else:  # in the order of `inputs`
        part_of = dict(zip((int(i) for i in inputs_used), input_parts))
        input_parts = [part_of[i] for i in inputs]
    whole_run = None
    if t_final is not None and timeline == "time":
        whole_run = rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(nanos=0),
                                  end=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(float(t_final)))))
    # Independent axes: linked ones ("LinkToGlobal") scroll to the last tens of seconds around the time
    # cursor whenever the viewer follows the data (a live run, or a file once at its end), whatever
    # their view range.
    link = rrb.TimeAxis(link="Independent" if whole_run is not None else "LinkToGlobal", view_range=whole_run)
    if state_parts is None:
        state_view: dict[str, Any] = dict(origin="/x", name="States x")
        state_lines = nstates
    else:  # the norm and a few states, as ns.plot_run draws a large plant; the others are a click away
        state_view = dict(origin="/", contents=[f"+ /{NORM_ENTITY}", *(f"+ /x/{q}" for q in state_parts)],
                          name=f"States: max |x_i| and {len(state_parts)} of {nstates}")
        state_lines = 1 + len(state_parts)
    states: Any = rrb.TimeSeriesView(**state_view, axis_x=link, plot_legend=_legend(rrb, state_lines))
    if zoom is not None:
        t0, t1 = float(zoom[0]), float(zoom[1])
        ranges = [rrb.VisibleTimeRange("time", start=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t0))),
                                       end=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t1))))]
        if zoom_jumps is not None:
            ranges.append(rrb.VisibleTimeRange("jump", start=rrb.TimeRangeBoundary.absolute(seq=int(zoom_jumps[0])),
                                               end=rrb.TimeRangeBoundary.absolute(seq=int(zoom_jumps[1]))))
        # short enough for a third of the width: the jump range only when the recording opens on `jump`
        title = (f"Steady state, jumps {zoom_jumps[0]}–{zoom_jumps[1]}" if zoom_jumps and timeline == "jump"
                 else f"Steady state, t ≥ {t0:g} s")
        zoom_axis = rrb.TimeAxis(link="Independent", view_range=None if timeline != "time" else rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t0))),
            end=rrb.TimeRangeBoundary.absolute(nanos=int(seconds_to_ns(t1)))))
        zoom_view = rrb.TimeSeriesView(**{**state_view, "name": title}, axis_x=zoom_axis,
                                       time_ranges=ranges, plot_legend=rrb.PlotLegend(visible=False))
        states = rrb.Horizontal(states, zoom_view, column_shares=[2.0, 1.0])
    outputs = rrb.TimeSeriesView(origin="/y", name="Outputs y", axis_x=link, plot_legend=_legend(rrb, noutputs))
    # Spikes in a panel of their own: next to y(0) (20 in the paper) they would be flattened to a line.
    contents = ([f"+ /u/{u}" if npairs == 1 else f"+ /u/{u}/pair/**" for u in input_parts]
                + [f"+ /u/{u}/stem" for u in input_parts])
    axis_y = None if not spike_range else rrb.ScalarAxis(range=(-1.25 * spike_range, 1.25 * spike_range))
    spikes = rrb.TimeSeriesView(origin="/", contents=contents, axis_x=link, axis_y=axis_y,
                                plot_legend=_legend(rrb, len(inputs) * (1 if npairs == 1 else 1 + npairs)),
                                name="Spiking input u" + ("" if npairs == 1 else f" ({npairs} pairs)"))
    potentials: Any
    if npairs == 1:
        potentials = rrb.TimeSeriesView(origin="/xi", name="Potentials ξ and thresholds Δ", axis_x=link)
    else:  # 4 series per pair: one legend for all of them would not fit
        # side by side past two pairs their legends would cover the plots: the title names the pair
        # and the colours are the pair's (neuron 2 lighter), as in the spike panel
        legend = None if npairs <= 2 else rrb.PlotLegend(visible=False)
        per_pair = [rrb.TimeSeriesView(origin=f"/xi/{k}", name=f"ξ, Δ pair {k}", axis_x=link, plot_legend=legend)
                    for k in range(npairs)]
        potentials = rrb.Horizontal(*per_pair) if npairs <= 4 else rrb.Tabs(*per_pair)
    log = rrb.TextLogView(
        origin="/spikes",
        name="Spike log",
        columns=rrb.TextLogColumns(
            # the jump counter and the time are in the message body: the viewer sizes a timeline column
            # for a few characters, and cuts j >= 1000 and every time
            timeline_columns=[rrbe.TimelineColumn("jump", visible=False)],
            text_log_columns=[rrbe.TextLogColumn("LogLevel"), rrbe.TextLogColumn("Body")],
        ),
        format_options=rrb.TextLogFormat(monospace_body=True),
    )
    plots = [states, outputs, spikes, potentials]
    shares = [1.2, 1.0, 1.0, 1.0]
    if signals:
        plots.append(rrb.TimeSeriesView(origin="/", contents=["+ /v/**", "+ /w/**"], name="Disturbance v, noise w",
                                        axis_x=link))
        shares.append(0.8)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*plots, row_shares=shares),
            log,
            column_shares=[2.4, 1.6],
        ),
        # no play state: Rerun <= 0.44 takes one in the blueprint, 0.45 on refuses it
        rrb.TimePanel(timeline=timeline, state="collapsed"),
        collapse_panels=True,
    )
