"""Rerun logging: write .rrd files, read them back with rerun.chunk.RrdReader, compare with the result.

Also renders a recording with the headless viewer (``rerun --headless --screenshot-to``) when a
renderer is available, and checks that the plots are actually drawn.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import missing_tool, need_module  # noqa: E402

import rerun as rr  # noqa: E402  (a dependency of neurospike: no guard that could only skip)
import rerun.chunk as rrc  # noqa: E402

pa = need_module("pyarrow")  # the test extra's

import neurospike as ns  # noqa: E402
from neurospike.arc_sampling import SamplingOptions, sample_arc  # noqa: E402
from neurospike.viz.rerun import RerunStreamer, log_to_rerun, seconds_to_ns  # noqa: E402
from neurospike.scenarios import load_scenario  # noqa: E402
from neurospike.viz.rerun_layout import application_id, blueprint_layout, default_blueprint  # noqa: E402


# ----------------------------------------------------------------------------------------------- helpers
def read_rrd(path):
    """({entity: {"time" (ns int64), "jump", "row", "value" (first scalar), other columns as lists}}, static).

    Rows are sorted by (time, row); a column missing from some chunks is None there.
    """
    chunks: dict[str, list] = {}
    static: dict[str, dict[str, list]] = {}
    for ch in rrc.RrdReader(str(path)).store().stream():
        rb = ch.to_record_batch()
        cols = {name: rb.column(name) for name in rb.schema.names if name != "rerun.controls.RowId"}
        if ch.is_static:
            st = static.setdefault(ch.entity_path, {})
            for name, col in cols.items():
                st.setdefault(name, []).extend(col.to_pylist())
        else:
            chunks.setdefault(ch.entity_path, []).append((rb.num_rows, cols))
    out = {}
    for ent, parts in chunks.items():
        names = sorted({n for _, cols in parts for n in cols})
        d = {}
        for name in names:
            vals: list = []
            for nrows, cols in parts:
                if name not in cols:
                    vals.extend([None] * nrows)
                elif name == "time":
                    vals.extend(np.asarray(cols[name].cast(pa.int64()).to_numpy(zero_copy_only=False)).tolist())
                else:
                    vals.extend(cols[name].to_pylist())
            d[name] = np.asarray(vals, np.int64) if name in ("time", "jump", "row") else vals
        if "Scalars:scalars" in d:
            d["value"] = np.array([v[0] for v in d["Scalars:scalars"]], float)
        order = np.lexsort((d.get("row", np.zeros(len(d["time"]))), d["time"]))
        out[ent] = {k: (v[order] if isinstance(v, np.ndarray) else [v[i] for i in order]) for k, v in d.items()}
    return out, static


def write_rrd(path, fn):
    rec = rr.RecordingStream("neurospike_test", recording_id=Path(path).stem)
    rec.save(str(path))
    try:
        return fn(rec)
    finally:
        rec.flush()
        rec.disconnect()


@pytest.fixture(scope="module")
def paper_result():
    return load_scenario("paper").simulate()


@pytest.fixture(scope="module")
def paper_rrd(tmp_path_factory, paper_result):
    path = tmp_path_factory.mktemp("rrd") / "paper.rrd"
    streamer = write_rrd(path, lambda rec: log_to_rerun(paper_result, rec))
    return path, streamer


# ----------------------------------------------------------------------------------------------- tests
def test_entities_and_row_counts(paper_rrd, paper_result):
    path, streamer = paper_rrd
    data, static = read_rrd(path)
    N = len(paper_result.spikes)
    assert N == 84
    expected = {"/x/0", "/y/0", "/xi/0/1", "/xi/0/2", "/xi/0/1/threshold", "/xi/0/2/threshold",
                "/u/0", "/u/0/stem", "/spikes"}
    assert expected <= set(data)
    R = streamer.rows_sent
    arc = sample_arc(paper_result)  # the same sampling, in memory
    assert R == len(arc)
    for ent in ("/x/0", "/y/0", "/xi/0/1", "/xi/0/2"):
        assert len(data[ent]["time"]) == R
        np.testing.assert_array_equal(data[ent]["row"], np.arange(R))
        assert set(data[ent]) >= {"time", "jump", "row", "value"}
    assert len(data["/u/0"]["time"]) == N
    assert len(data["/u/0/stem"]["time"]) == 3 * N
    assert len(data["/spikes"]["time"]) == N
    assert len(data["/xi/0/1/threshold"]["time"]) == 2
    # 16 interior samples per flow interval at least, plus both jump sides, start and end
    assert R >= 2 * N + 2 + 16 * (N + 1)


def test_time_column_is_rounded_nanoseconds(paper_rrd, paper_result):
    path, _ = paper_rrd
    data, _ = read_rrd(path)
    arc = sample_arc(paper_result)
    x = data["/x/0"]
    np.testing.assert_array_equal(x["time"], np.round(arc.time * 1e9).astype(np.int64))
    np.testing.assert_array_equal(x["time"], seconds_to_ns(arc.time))
    np.testing.assert_array_equal(x["jump"], arc.jump)
    np.testing.assert_allclose(x["value"], arc.states[0], rtol=0, atol=0)
    np.testing.assert_allclose(data["/xi/0/1"]["value"], arc.potentials[0, 0], rtol=0, atol=0)
    np.testing.assert_array_equal(data["/u/0"]["time"], np.round(paper_result.spikes.time * 1e9).astype(np.int64))
    assert x["time"][0] == 0 and x["time"][-1] == round(paper_result.t_end * 1e9)


def test_both_sides_of_every_jump(paper_rrd, paper_result):
    path, _ = paper_rrd
    data, _ = read_rrd(path)
    sp = paper_result.spikes
    for ent, before, after in (("/x/0", sp.state_before[:, 0], sp.state_after[:, 0]),
                               ("/xi/0/1", sp.potentials_before[:, 0, 0], sp.potentials_after[:, 0, 0]),
                               ("/xi/0/2", sp.potentials_before[:, 0, 1], sp.potentials_after[:, 0, 1])):
        d = data[ent]
        for k in range(len(sp)):
            tns = round(float(sp.time[k]) * 1e9)
            j = k + 1
            pre = np.nonzero((d["time"] == tns) & (d["jump"] == j - 1))[0]
            post = np.nonzero((d["time"] == tns) & (d["jump"] == j))[0]
            assert len(pre) == 1 and len(post) == 1, (ent, k)
            assert post[0] == pre[0] + 1  # consecutive rows: a vertical segment in the plot
            assert d["value"][pre[0]] == before[k]
            assert d["value"][post[0]] == after[k]
    # the spike points carry the signed amplitude, on the post-jump row
    u = data["/u/0"]
    np.testing.assert_array_equal(u["value"], sp.input)
    np.testing.assert_array_equal(u["jump"], np.arange(1, len(sp) + 1))
    assert set(np.unique(u["value"])) == {-0.5, 0.5}
    # stems go 0 -> u -> 0 at the spike time
    stem = data["/u/0/stem"]["value"].reshape(-1, 3)
    np.testing.assert_array_equal(stem[:, 1], sp.input)
    assert np.all(stem[:, [0, 2]] == 0)
    # threshold lines at delta over the whole run
    th = data["/xi/0/1/threshold"]
    np.testing.assert_array_equal(th["value"], [0.1, 0.1])
    assert th["time"][0] == 0 and th["time"][-1] == round(paper_result.t_end * 1e9)


def test_values_match_exact_samples(paper_rrd, paper_result):
    path, _ = paper_rrd
    data, _ = read_rrd(path)
    x, y = data["/x/0"], data["/y/0"]
    interior = np.r_[False, (x["jump"][1:] == x["jump"][:-1]) & (x["jump"][:-1] == np.r_[x["jump"][2:], -1])]
    t = x["time"][interior] / 1e9
    ref = paper_result.sample(t)
    # stored times are rounded to 1 ns; |x'| <= 21 so values agree to ~1e-8
    np.testing.assert_allclose(x["value"][interior], ref.states[0], rtol=0, atol=1e-7)
    np.testing.assert_allclose(y["value"], x["value"], rtol=0, atol=0)  # C = 1, no noise


def test_static_styling_and_spike_log(paper_rrd, paper_result):
    path, _ = paper_rrd
    data, static = read_rrd(path)
    assert static["/x/0"]["SeriesLines:names"] == [["x0"]]
    assert "SeriesLines:colors" in static["/x/0"]
    assert static["/xi/0/1"]["SeriesLines:names"] == [["ξ1"]]
    assert static["/xi/0/2/threshold"]["SeriesLines:names"] == [["Δ2"]]
    assert static["/u/0"]["SeriesPoints:names"] == [["u0 spikes"]]
    log = data["/spikes"]
    texts = [t[0] for t in log["TextLog:text"]]
    assert texts[0].startswith(f"#1 t={paper_result.spikes.time[0]:.6f} pair 0 neuron 1: u0 -0.5, x ")
    # the jump counter leads every line (a timeline column would cut j >= 1000)
    assert [t.split(" ", 1)[0] for t in texts] == [f"#{j}" for j in range(1, len(texts) + 1)]
    levels = {lv[0] for lv in log["TextLog:level"]}
    assert levels == {"SPIKE-", "SPIKE+"}
    # colours and sizes are per spike
    assert len(data["/u/0"]["SeriesPoints:colors"]) == len(paper_result.spikes)


def test_default_blueprint_is_in_the_file(paper_rrd):
    path, _ = paper_rrd
    reader = rrc.RrdReader(str(path))
    bps = reader.blueprints()
    assert len(bps) == 1
    names = set()
    for ch in reader.store(store=bps[0]).stream():
        rb = ch.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            names.update(v[0] for v in rb.column("ViewBlueprint:display_name").to_pylist() if v)
    assert {"States x", "Outputs y", "Spiking input u", "Potentials ξ and thresholds Δ", "Spike log"} <= names
    # the zoom's title fits a third of the plot width (the jump range only when opening on `jump`)
    assert "Steady state, t ≥ 10 s" in names and not any("jumps" in n for n in names)


def test_streamed_by_simulate_matches_result(tmp_path):
    """ns.simulate(recording=...) streams chunk by chunk (raw engine chunks); the file must describe the same arc."""
    sc = load_scenario("paper-noisy")
    path = tmp_path / "noisy.rrd"
    res = write_rrd(path, lambda rec: sc.simulate(recording=rec))
    data, _ = read_rrd(path)
    sp = res.spikes
    N = len(sp)
    assert N > 50
    assert {"/x/0", "/y/0", "/xi/0/1", "/xi/0/2", "/u/0", "/spikes", "/v/0", "/w/0"} <= set(data)
    x, y, w = data["/x/0"], data["/y/0"], data["/w/0"]
    R = len(x["time"])
    for ent in ("/y/0", "/xi/0/1", "/xi/0/2", "/v/0", "/w/0"):
        assert len(data[ent]["time"]) == R
    np.testing.assert_array_equal(x["row"], np.arange(R))
    assert np.all(np.diff(x["time"]) >= 0) and np.all(np.diff(x["jump"]) >= 0)
    # start and end
    assert x["time"][0] == 0 and x["jump"][0] == 0 and x["value"][0] == 20.0
    assert x["time"][-1] == round(res.t_end * 1e9) and x["jump"][-1] == N
    # both sides of every jump
    for k in range(N):
        tns = round(float(sp.time[k]) * 1e9)
        pre = np.nonzero((x["time"] == tns) & (x["jump"] == k))[0]
        post = np.nonzero((x["time"] == tns) & (x["jump"] == k + 1))[0]
        assert len(pre) == 1 and len(post) == 1
        assert x["value"][pre[0]] == sp.state_before[k, 0]
        assert x["value"][post[0]] == sp.state_after[k, 0]
        # measured output on both sides: C x + w(t)
        wk = float(res.noise(sp.time[k])[0])
        assert y["value"][pre[0]] == pytest.approx(sp.state_before[k, 0] + wk, abs=1e-12)
        assert y["value"][post[0]] == pytest.approx(sp.state_after[k, 0] + wk, abs=1e-12)
    # flow samples agree with the exact samples (times rounded to 1 ns)
    flow = np.ones(R, bool)
    flow[np.r_[np.diff(x["jump"]) != 0, False] | np.r_[False, np.diff(x["jump"]) != 0]] = False
    ref = res.sample(x["time"][flow] / 1e9)
    np.testing.assert_allclose(x["value"][flow], ref.states[0], atol=1e-6)
    np.testing.assert_allclose(y["value"][flow], ref.outputs[0], atol=1e-6)
    np.testing.assert_allclose(w["value"], y["value"] - x["value"], atol=1e-9)
    # noise breakpoints (every 0.01 s) are sampled, so the piecewise-linear noise is drawn exactly
    assert R > 2000
    np.testing.assert_array_equal(data["/u/0"]["value"], sp.input)


def test_post_hoc_and_streamed_sampling_agree(tmp_path, paper_result):
    """Feeding a growing result chunk by chunk gives the same jump rows as one call."""
    class Partial:
        def __init__(self, res, k):
            self._res, self.t_end = res, float(res.spikes.time[k - 1])
            self.spikes = type("S", (), {f: getattr(res.spikes, f)[:k] for f in
                                         ("time", "pair", "neuron", "input", "state_before", "state_after",
                                          "potentials_before", "potentials_after")})()
            self.spikes.__class__.__len__ = lambda s: len(s.time)

        def sample(self, t):
            return self._res.sample(t)

    path = tmp_path / "chunks.rrd"

    def run(rec):
        s = RerunStreamer(rec, paper_result.plant, paper_result.pairs, t_final=20.0, initial_state=[20.0],
                          samples_per_flow=4, chunk_spikes=7)
        for k in (10, 11, 40, 84):
            s.send_chunk(Partial(paper_result, k))
        s.finish(paper_result)
        return s

    s = write_rrd(path, run)
    data, _ = read_rrd(path)
    x = data["/x/0"]
    assert len(x["time"]) == s.rows_sent
    arc = sample_arc(paper_result, samples_per_flow=0)  # the hybrid arc rows are all there
    for t, j, v in zip(arc.time, arc.jump, arc.states[0]):
        idx = np.nonzero((x["time"] == round(t * 1e9)) & (x["jump"] == j))[0]
        assert len(idx) >= 1 and x["value"][idx[-1 if j == 0 else 0]] == pytest.approx(v, abs=1e-12)


def test_sampling_options():
    so = SamplingOptions(samples_per_flow=3, max_spacing=1.0)
    t, owner = so.interior_times(np.array([0.0, 1.0, 1.0]), np.array([1.0, 1.0, 5.0]), 10.0)
    # 3 points in (0, 1), none in the empty interval, 3 by spacing in (1, 5)
    np.testing.assert_allclose(t, [0.25, 0.5, 0.75, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(owner, [0, 0, 0, 2, 2, 2])
    t, _ = SamplingOptions(samples_per_flow=0).interior_times(np.array([0.0]), np.array([100.0]), 100.0)
    assert t.size == 0
    t, owner = so.interior_times(np.array([0.0]), np.array([1.0]), 10.0, breakpoints=np.array([0.0, 0.3, 0.5, 2.0]))
    np.testing.assert_allclose(t, [0.25, 0.3, 0.5, 0.75])
    with pytest.raises(ValueError):
        SamplingOptions(samples_per_flow=-1)


def test_recording_argument_is_required(paper_result):
    with pytest.raises(TypeError, match="RecordingStream"):
        log_to_rerun(paper_result, None)


def test_multi_state_plant_entities(tmp_path):
    plant = ns.Plant([[0.0, 1.0], [-1.0, 0.2]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]])
    pairs = [ns.NeuronPair(0.2, 0.5, 0.05, output=0, input=0), ns.NeuronPair((0.1, 0.2), 0.5, 0.05, output=1, input=0)]
    res = ns.simulate(plant, pairs, 5.0, [1.0, 0.0])
    path = tmp_path / "two.rrd"
    write_rrd(path, lambda rec: log_to_rerun(res, rec, samples_per_flow=2))
    data, static = read_rrd(path)
    assert {"/x/0", "/x/1", "/y/0", "/y/1", "/xi/0/1", "/xi/1/2", "/u/0"} <= set(data)
    assert static["/xi/1/2"]["SeriesLines:names"] == [["ξ2 (pair 1)"]]
    assert len(data["/u/0"]["time"]) == len(res.spikes)
    # several pairs: one spike series per pair, with its name (legend) and colour
    from neurospike.viz.rerun import PAIR_COLORS

    for k in (0, 1):
        assert static[f"/u/0/pair/{k}"]["SeriesPoints:names"] == [[f"pair {k}"]]
        assert len(data[f"/u/0/pair/{k}"]["time"]) == int(np.sum(res.spikes.pair == k))
        assert {tuple(c) for c in data[f"/u/0/pair/{k}"]["SeriesPoints:colors"]} == {
            (int.from_bytes(bytes([*PAIR_COLORS[k], 255]), "big"),)}


# the real viewers (headless native, web in Chromium, one that goes away): test_viewer.py


def test_blueprint_zoom_on_the_jump_timeline_and_timeline_option(tmp_path, paper_result):
    from neurospike.viz.rerun import default_blueprint, jump_window

    j0, j1 = jump_window(paper_result.spikes.time, (10.0, 20.0))
    assert (j0, j1) == (int(np.sum(paper_result.spikes.time < 10.0)), 84)
    default_blueprint(1, 1, 1, 1, zoom=(10.0, 20.0), zoom_jumps=(j0, j1), timeline="jump")
    with pytest.raises(ValueError, match="timeline"):
        default_blueprint(1, 1, 1, 1, timeline="frame")


@pytest.mark.parametrize("mode", ["post", "stream"])
@pytest.mark.parametrize("case", ["fire_at_t0", "simultaneous", "state_bound"])
def test_every_hybrid_arc_row_is_logged(tmp_path, mode, case):
    """Jumps at t = 0 and simultaneous jumps (same t, consecutive j) are logged once per (t, j) side."""
    plant = ns.Plant(1.0, 1.0, 1.0)
    kw = {}
    if case == "fire_at_t0":
        pairs, kw = [ns.NeuronPair(0.5, 0.5, 0.1)], {"initial_potentials": [[0.2, 0.0]]}
    elif case == "simultaneous":
        pairs = [ns.NeuronPair(0.5, 0.5, 0.1), ns.NeuronPair(0.5, 0.5, 0.1)]
    else:
        pairs, kw = [ns.NeuronPair(0.01, 0.5, 0.1)], {"state_bound": 3.0, "stop_diverged": False}
    path = tmp_path / f"{case}.rrd"
    if mode == "post":
        res = ns.simulate(plant, pairs, 2.0, [1.0], **kw)
        write_rrd(path, lambda rec: log_to_rerun(res, rec, samples_per_flow=3))
    else:
        res = write_rrd(path, lambda rec: ns.simulate(plant, pairs, 2.0, [1.0], recording=rec, **kw))
    data, _ = read_rrd(path)
    x = data["/x/0"]
    arc = res.hybrid_arc()
    assert len(res.spikes) > 0
    keys = {(int(t), int(j)): v for t, j, v in zip(x["time"], x["jump"], x["value"])}
    for t, j, v in zip(arc.time, arc.jump, arc.states[0]):
        assert keys[(round(t * 1e9), int(j))] == pytest.approx(v, abs=1e-12)
    # no duplicated (t, j) rows: a side shared by two simultaneous jumps is logged once
    tj = list(zip(x["time"].tolist(), x["jump"].tolist()))
    assert len(tj) == len(set(tj))
    np.testing.assert_array_equal(x["row"], np.arange(len(tj)))
    assert x["time"][-1] == round(res.t_end * 1e9)
    assert len(data["/u/0"]["time"]) == len(res.spikes)


def test_row_budget_degrades_then_truncates(tmp_path):
    """max_rows: past half of it only jump sides, at the budget logging stops with a note in the spike log."""
    res = load_scenario("paper").replace(t_final=200.0).simulate()
    N = len(res.spikes)
    assert N > 400
    stats: dict = {}
    path = tmp_path / "budget.rrd"
    s = write_rrd(path, lambda rec: log_to_rerun(res, rec, max_rows=3000, chunk_spikes=64, stats=stats))
    data, _ = read_rrd(path)
    x = data["/x/0"]
    assert s.rows_sent == len(x["time"]) <= 3000
    assert stats["rows"] == s.rows_sent and stats["max_rows"] == 3000
    assert stats["degraded_at"] is not None and stats["truncated_at"] is not None
    assert 0 < stats["spikes_logged"] < N
    assert len(data["/u/0"]["time"]) == stats["spikes_logged"]
    # after degradation: no samples strictly inside flows, i.e. consecutive rows alternate jump sides
    late = x["time"] > round(stats["degraded_at"] * 1e9)
    jumps = x["jump"][late]
    assert np.all(np.diff(jumps) <= 1)
    texts = [t[0] for t in data["/spikes"]["TextLog:text"]]
    assert any(t.startswith("log truncated at t=") for t in texts)
    # values stay exact
    sp = res.spikes
    k = stats["spikes_logged"] - 1
    idx = np.nonzero((x["time"] == round(sp.time[k] * 1e9)) & (x["jump"] == k + 1))[0]
    assert x["value"][idx[0]] == sp.state_after[k, 0]


def test_each_scenario_and_layout_records_under_its_own_application_id(tmp_path):
    """The viewer keeps one layout per application id: `neurospike run` gives each scenario and each
    layout of it (horizon, timeline) its own, so a second recording does not open in the first one's
    layout; the same run made twice keeps its id (and what the user arranged for it)."""
    from neurospike.cli import main

    dc_motor = str(Path(__file__).resolve().parents[2] / "examples" / "dc_motor.toml")
    runs = {"paper": ["paper"], "paper again": ["paper"], "paper 30 s": ["paper", "--t-final", "30"],
            "paper on jump": ["paper", "--timeline", "jump"], "dc motor": [dc_motor]}
    ids = {}
    for label, args in runs.items():
        out = tmp_path / f"{label.replace(' ', '_')}.rrd"
        assert main(["run", *args, "--out", str(out), "--no-progress"]) == 0
        (entry,) = rrc.RrdReader(str(out)).recordings()
        (bp,) = rrc.RrdReader(str(out)).blueprints()
        assert bp.application_id == entry.application_id  # the layout is bound to the recording's id
        ids[label] = entry.application_id
    assert ids["paper"] == ids["paper again"]
    assert len({ids[k] for k in ("paper", "paper 30 s", "paper on jump", "dc motor")}) == 4, ids
    assert all(ids[k].startswith("neurospike_paper_") for k in ("paper", "paper 30 s", "paper on jump"))
    assert ids["dc motor"].startswith("neurospike_dc-motor_")
    assert application_id("my run/2") == "neurospike_my_run_2"


def test_application_id_names_the_layout():
    """Two runs share an id exactly when their layouts are equal: the digest reads every argument."""
    plant = ns.Plant([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]])
    pairs = [ns.NeuronPair(0.2, 0.5, 0.05)]
    base = blueprint_layout(plant, pairs, t_final=20.0)
    assert base["zoom"] == (10.0, 20.0) and base["spike_range"] == 0.2 and base["inputs_used"] == [0]
    assert application_id("p", base) == application_id("p", blueprint_layout(plant, list(pairs), t_final=20))
    changed = [blueprint_layout(plant, pairs, t_final=21.0), blueprint_layout(plant, pairs, t_final=20.0, zoom=(5, 20)),
               blueprint_layout(plant, pairs, t_final=20.0, timeline="jump"),
               blueprint_layout(plant, pairs, t_final=20.0, signals=True),
               blueprint_layout(plant, [ns.NeuronPair(0.3, 0.5, 0.05)], t_final=20.0),
               blueprint_layout(plant, pairs * 2, t_final=20.0)]
    assert len({application_id("p", lay) for lay in [base, *changed]}) == 7
    assert application_id("q", base) != application_id("p", base)
    default_blueprint(**base)  # the layout is exactly default_blueprint's arguments


def chain_plant(n: int = 40):
    """n states in a chain: an unstable first state, kicked and measured, that drives n - 1 stable ones."""
    A = -np.eye(n) + np.diag(np.full(n - 1, 0.8), -1)
    A[0, 0] = 0.5
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return ns.Plant(A, B, C)


def _queries(path):
    reader = rrc.RrdReader(str(path))
    out = {}
    for ch in reader.store(store=reader.blueprints()[0]).stream():
        rb = ch.to_record_batch()
        if "ViewContents:query" in rb.schema.names:
            out[ch.entity_path.split("/")[2]] = [q for row in rb.column("ViewContents:query").to_pylist() if row
                                                 for q in row]
    return out


def test_a_large_plant_opens_on_the_state_norm_and_a_few_states(tmp_path):
    """40 states: every state is logged, with their norm max_i |x_i| at norm/x on the same rows; the
    states plots (and their zoom) list the norm and the state the output reads, not 40 lines. With
    states=[...] those are drawn instead; 16 states are still drawn one line each."""
    res = ns.simulate(chain_plant(40), ns.NeuronPair(0.5, 0.5, 0.1), t_final=10.0,
                      initial_state=np.linspace(1.0, -1.0, 40))
    path = tmp_path / "chain40.rrd"
    write_rrd(path, lambda rec: log_to_rerun(res, rec))
    data, static = read_rrd(path)
    assert {f"/x/{i}" for i in range(40)} <= set(data)
    states = np.array([data[f"/x/{i}"]["value"] for i in range(40)])
    norm = data["/norm/x"]
    np.testing.assert_array_equal(norm["row"], data["/x/0"]["row"])
    np.testing.assert_array_equal(norm["value"], np.abs(states).max(axis=0))
    assert np.argmax(np.abs(states), axis=0).max() > 0  # the norm is not just |x_0|
    assert static["/norm/x"]["SeriesLines:names"] == [["max |x_i| (40 states)"]]
    drawn = [q for q in _queries(path).values() if "+ /norm/x" in q]
    assert len(drawn) == 2  # the states plot and its steady-state zoom
    assert all(sorted(q) == ["+ /norm/x", "+ /x/0"] for q in drawn)

    chosen = tmp_path / "chosen.rrd"
    write_rrd(chosen, lambda rec: log_to_rerun(res, rec, states=[39, 20]))
    drawn = [q for q in _queries(chosen).values() if "+ /norm/x" in q]
    assert drawn and all(sorted(q) == ["+ /norm/x", "+ /x/20", "+ /x/39"] for q in drawn)
    with pytest.raises(ValueError, match="at most 5 states"):
        write_rrd(tmp_path / "many.rrd", lambda rec: log_to_rerun(res, rec, states=range(6)))

    small = ns.simulate(chain_plant(16), ns.NeuronPair(0.5, 0.5, 0.1), t_final=2.0, initial_state=np.ones(16))
    write_rrd(tmp_path / "chain16.rrd", lambda rec: log_to_rerun(small, rec))
    data16, _ = read_rrd(tmp_path / "chain16.rrd")
    assert "/norm/x" not in data16 and not any("/norm/x" in " ".join(q) for q in _queries(tmp_path / "chain16.rrd").values())
