"""The real viewers: the headless native viewer and the web viewer (in headless Chromium) render
recordings whose pixels are checked, and a viewer that goes away mid-run stops neither the run nor
its file. The viewer comes with rerun-sdk, a dependency: one that fails to start fails the test. Under
CI=true a missing renderer or browser fails them too (conftest.missing_tool).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from viewers import chromium_until, free_port, headless_viewer, near, rerun_exe, rgb, stop, wait_port

import rerun as rr  # noqa: E402  (a dependency of neurospike: no guard that could only skip)
import rerun.chunk as rrc  # noqa: E402

import neurospike as ns  # noqa: E402
from neurospike.scenarios import load_scenario  # noqa: E402
from neurospike.viz.rerun import NEURON_COLORS, PAIR_COLORS, PALETTE  # noqa: E402


def write_rrd(path: Path, fn):
    rec = rr.RecordingStream(f"neurospike_{path.stem}", recording_id=path.stem)  # own app id: own blueprint
    rec.save(str(path))
    try:
        return fn(rec)
    finally:
        rec.flush()
        rec.disconnect()


def spike_panel(img: np.ndarray) -> np.ndarray:
    """The spiking-input panel of the default layout (third of four plots, left of the spike log)."""
    h, w = img.shape[:2]
    return img[int(0.54 * h):int(0.72 * h), :int(0.58 * w)]


def two_pair_run():
    plant = ns.Plant([[0.5, 0.0, 0.0, 0.1], [1.0, -0.5, 3.0, 0.0], [0.0, -3.0, -0.5, 0.0], [0.0, 0.0, 0.2, 0.3]],
                     [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [[1.0, 0.4, 0.0, 0.0], [0.0, 0.0, 0.4, 1.0]])
    pairs = [ns.NeuronPair(0.2, 0.5, 0.05, output=0, input=0), ns.NeuronPair(0.2, 0.5, 0.05, output=1, input=1)]
    return ns.simulate(plant, pairs, 10.0, [2.0, 0.0, 0.0, -1.0])


# ----------------------------------------------------------------------------------------------- native
def test_headless_native_viewer_draws_spikes_and_pairs(tmp_path):
    """One headless viewer, two recordings: the paper's (spikes visible in their panel, neuron colours)
    and a 2-pair MIMO run (each pair's spikes in its colour); loaded fully, then shot once settled."""
    paper = load_scenario("paper").simulate()
    mimo = two_pair_run()
    write_rrd(tmp_path / "paper.rrd", lambda rec: ns.log_to_rerun(paper, rec))
    write_rrd(tmp_path / "mimo.rrd", lambda rec: ns.log_to_rerun(mimo, rec, zoom=(5.0, 10.0)))
    with headless_viewer(tmp_path) as viewer:
        st = viewer.load(tmp_path / "paper.rrd", {"jump": len(paper.spikes), "time": round(paper.t_end * 1e9)})
        assert {"States x", "Outputs y", "Spiking input u", "Spike log"} <= {v.name for v in st.views}
        assert all(not v.reports for v in st.views), [v.reports for v in st.views]
        img = viewer.screenshot(tmp_path / "paper.png")
        viewer.client.close("all")
        viewer.load(tmp_path / "mimo.rrd", {"jump": len(mimo.spikes)})
        img2 = viewer.screenshot(tmp_path / "mimo.png")
    assert img.shape[:2] == (900, 1400) and img.std() > 10
    assert near(img, PALETTE[0]) > 2000  # the state and output lines
    sp = spike_panel(img)
    # the 84 spikes as points in their own panel: red below zero, green above
    assert near(sp, NEURON_COLORS[1]) > 300 and near(sp, NEURON_COLORS[2]) > 300
    sp2 = spike_panel(img2)
    assert near(sp2, PAIR_COLORS[0]) > 200 and near(sp2, PAIR_COLORS[1]) > 200  # pair 0 gold, pair 1 magenta
    assert near(sp2, NEURON_COLORS[1]) < 50  # with several pairs the spikes take the pair colours


def test_named_plant_is_drawn_under_its_entity_paths(tmp_path):
    """A plant named in python-control's way, with names Rerun must escape (a space, a slash): its series
    sit at x/tank\\ level, u/pump\\ valve, ... and the layout's spike panel, which lists those paths,
    draws the spikes of both pairs in their colours (a path the layout got wrong would leave it empty)."""
    import control as ct

    base = two_pair_run()
    plant = ns.Plant(base.plant.A, base.plant.B, base.plant.C, states=["tank level", "a/b", "θ", "x[3]"],
                     inputs=["pump valve", "heater/fan"], outputs=["level sensor", "thermometer"])
    assert ns.as_plant(ct.ss(plant.A, plant.B, plant.C, 0, states=list(plant.state_labels),
                             inputs=list(plant.input_labels), outputs=list(plant.output_labels))).named() == plant.named()
    res = ns.simulate(plant, base.pairs, 10.0, [2.0, 0.0, 0.0, -1.0])
    write_rrd(tmp_path / "named.rrd", lambda rec: ns.log_to_rerun(res, rec, zoom=(5.0, 10.0)))
    entities = {ch.entity_path for ch in rrc.RrdReader(str(tmp_path / "named.rrd")).store().stream()}
    assert {"/x/tank\\ level", "/u/pump\\ valve/pair/0", "/u/heater\\/fan/pair/1", "/u/heater\\/fan/stem"} <= entities
    with headless_viewer(tmp_path) as viewer:
        st = viewer.load(tmp_path / "named.rrd", {"jump": len(res.spikes)})
        assert all(not v.reports for v in st.views), [v.reports for v in st.views]
        img = viewer.screenshot(tmp_path / "named.png")
    assert near(img, PALETTE[0]) > 2000  # the state and output lines
    sp = spike_panel(img)
    assert near(sp, PAIR_COLORS[0]) > 200 and near(sp, PAIR_COLORS[1]) > 200  # pair 0 gold, pair 1 magenta


def test_a_large_plant_is_drawn_as_its_norm_and_a_few_states(tmp_path):
    """40 states: the states plot shows the norm max_i |x_i| (near white) and the one state the output
    reads (blue), not 40 lines: none of the other state colours is in it, though every state is logged."""
    from test_rerun import chain_plant

    from neurospike.viz.rerun_layout import NORM_COLOR

    res = ns.simulate(chain_plant(40), ns.NeuronPair(0.5, 0.5, 0.1), t_final=10.0,
                      initial_state=np.linspace(1.0, -1.0, 40))
    write_rrd(tmp_path / "chain40.rrd", lambda rec: ns.log_to_rerun(res, rec))
    with headless_viewer(tmp_path) as viewer:
        st = viewer.load(tmp_path / "chain40.rrd", {"jump": len(res.spikes), "time": round(res.t_end * 1e9)})
        assert all(not v.reports for v in st.views), [v.reports for v in st.views]
        assert any(v.name == "States: max |x_i| and 1 of 40" for v in st.views), [v.name for v in st.views]
        img = viewer.screenshot(tmp_path / "chain40.png")
    h, w = img.shape[:2]
    states = img[int(0.04 * h):int(0.25 * h), :int(0.58 * w)]
    assert near(states, NORM_COLOR, tol=12) > 300 and near(states, PALETTE[0]) > 300
    others = PALETTE[1:-1]  # not the last, grey: the colour of the viewer's own frames
    assert sum(near(states, c) for c in others) < 50, [near(states, c) for c in others]


def test_a_second_run_of_one_scenario_opens_in_its_own_layout(tmp_path):
    """`neurospike run paper --t-final 100`, then `neurospike run paper` (20 s), both opened in one viewer:
    the 20 s run is drawn on its own 0-20 s axes, so its spikes reach the right half of the spike panel.
    In the 100 s run's layout (one application id for both) they would all sit in its left fifth."""
    from neurospike.cli import main

    long, short = tmp_path / "paper_100s.rrd", tmp_path / "paper_20s.rrd"
    assert main(["run", "paper", "--t-final", "100", "--out", str(long), "--no-progress"]) == 0
    assert main(["run", "paper", "--out", str(short), "--no-progress"]) == 0
    ids = {rrc.RrdReader(str(f)).recordings()[0].application_id for f in (long, short)}
    assert len(ids) == 2, ids
    with headless_viewer(tmp_path) as viewer:
        viewer.load(long, {"time": 100 * 10**9})
        viewer.screenshot(tmp_path / "paper_100s.png")
        viewer.load(short, {"time": 20 * 10**9, "jump": 84})  # the viewer now shows both; the second is active
        img = viewer.screenshot(tmp_path / "paper_20s.png")
    right = spike_panel(img)[:, spike_panel(img).shape[1] // 2:]
    assert near(right, NEURON_COLORS[1]) > 300 and near(right, NEURON_COLORS[2]) > 300


# ----------------------------------------------------------------------------------------------- web
def test_served_web_viewer_renders_in_chromium(tmp_path):
    """`neurospike run --serve`, loaded in headless Chromium (software WebGL): the plots are drawn."""
    grpc_port, web_port = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "neurospike.cli", "run", "paper", "--serve", "--grpc-port",
                             str(grpc_port), "--web-port", str(web_port), "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            start_new_session=True)

    def drawn(img: np.ndarray) -> bool:
        # The state line (blue) and both neurons' spikes (red below, green above) are on screen.
        sp = spike_panel(img)
        return near(img, PALETTE[0]) > 2000 and near(sp, NEURON_COLORS[1]) > 300 and near(sp, NEURON_COLORS[2]) > 300

    try:
        assert wait_port(web_port, 60) and wait_port(grpc_port, 10)
        deadline = time.monotonic() + 60
        while "Serving the recording" not in (err := _peek(proc)) and time.monotonic() < deadline:
            time.sleep(0.2)  # the run is over and all of it sits in the gRPC server
        assert "Serving the recording" in err, err[-2000:]
        url = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy"
        img = chromium_until(url, drawn, timeout=150)
    finally:
        stop(proc)
        assert proc.stderr is not None
        proc.stderr.close()
    assert img.std() > 10, "blank page"


def _peek(proc: subprocess.Popen) -> str:
    """What the process wrote to stderr so far (non-blocking)."""
    import os
    import select

    buf = getattr(proc, "_peeked", "")
    while select.select([proc.stderr], [], [], 0)[0]:
        chunk = os.read(proc.stderr.fileno(), 65536).decode(errors="replace")
        if not chunk:
            break
        buf += chunk
    proc._peeked = buf  # type: ignore[attr-defined]
    return buf


# ----------------------------------------------------------------------------------------------- viewer gone
def _receiver(tmp_path: Path):
    """A `rerun --save` gRPC receiver on a free port: (process, URL, the file it writes)."""
    port = free_port()
    received = tmp_path / "received.rrd"
    proc = subprocess.Popen([rerun_exe(), "--save", str(received), "--port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    if not wait_port(port, 30):
        stop(proc)
        pytest.fail("the rerun --save receiver did not start")  # the SDK's own viewer: no tool to miss
    return proc, f"rerun+http://127.0.0.1:{port}/proxy", received


def _rows(path: Path, entity: str = "/x/0") -> tuple[int, int, int]:
    """(rows, last time in ns, last jump) of an entity in an .rrd (a killed receiver leaves no footer)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        n, t, j = 0, -1, -1
        for ch in rrc.RrdReader(str(path)).stream():
            if ch.entity_path == entity and not ch.is_static:
                rb = ch.to_record_batch()
                n += rb.num_rows
                t = max(t, int(np.asarray(rb.column("time").cast("int64")).max()))
                j = max(j, int(np.asarray(rb.column("jump")).max()))
    return n, t, j


def test_simulate_survives_a_viewer_killed_mid_run(tmp_path):
    """ns.simulate(recording=rec) with a viewer and a file: the viewer is killed a fifth into the run."""
    sc = load_scenario("paper").replace(t_final=200.0)
    recv, url, received = _receiver(tmp_path)
    out = tmp_path / "run.rrd"
    rec = rr.RecordingStream("neurospike_gone", recording_id="gone")
    rec.set_sinks(rr.GrpcSink(url), rr.FileSink(str(out)))
    killed_at = []

    def progress(t, total, spikes):
        if not killed_at and t >= 0.2 * total:
            rec.flush()  # the first fifth is at the viewer ...
            deadline = time.monotonic() + 30
            while not (received.exists() and received.stat().st_size > 4096) and time.monotonic() < deadline:
                time.sleep(0.02)
            stop(recv, signal_kill())  # ... which now goes away
            killed_at.append(t)

    stats: dict = {}
    try:
        with pytest.warns(RuntimeWarning, match="the Rerun viewer went away"):
            res = sc.simulate(recording=rec, progress=progress, rerun_options={"stats": stats})
        rec.disconnect()
    finally:
        stop(recv)
    assert killed_at and killed_at[0] < 0.5 * sc.t_final
    assert res.t_end == 200.0 and len(res.spikes) > 400
    assert stats["viewer_lost"] and "grpc" in stats["viewer_lost"].lower()
    n, t, j = _rows(out)  # the file has the whole run
    assert (n, t, j) == (stats["rows"], round(res.t_end * 1e9), len(res.spikes))
    n_recv, t_recv, _ = _rows(received)  # the viewer got the start only
    assert n_recv < n and t_recv < round(0.5 * res.t_end * 1e9)  # the viewer got the start only


def signal_kill() -> int:
    import signal

    return signal.SIGKILL


def test_cli_run_survives_a_viewer_killed_mid_stream(tmp_path):
    """`neurospike run --connect URL --out FILE`: the receiver is killed once the first data arrived;
    the run completes, the summary prints, the file is whole, and one stderr line says what happened."""
    recv, url, received = _receiver(tmp_path)
    out = tmp_path / "run.rrd"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "neurospike.cli", "run", "paper", "--t-final", "3000",
                                 "--connect", url, "--out", str(out), "--json", "--no-progress"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
        deadline = time.monotonic() + 60
        while not (received.exists() and received.stat().st_size > 4096):  # the first data arrived
            assert proc.poll() is None, "the run ended before the viewer got any data"
            assert time.monotonic() < deadline, "the viewer got no data"
            time.sleep(0.02)
        stop(recv, signal_kill())
        assert proc.poll() is None, "the run was over before the viewer went away: make it longer"
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        stop(recv)
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["spikes"] > 6000 and summary["t_end"] == 3000.0
    ours = [line for line in stderr.splitlines() if line.startswith("neurospike:")]
    assert len(ours) == 1 and "the Rerun viewer went away" in ours[0] and f"{out} is complete" in ours[0], stderr
    n, t, j = _rows(out)
    assert (t, j) == (round(3000.0 * 1e9), summary["rerun"]["spikes_logged"])
    assert n == summary["rerun"]["rows"]
    n_recv, _, _ = _rows(received)
    assert n_recv < n  # killed mid-stream
