"""The neurospike command line and TOML scenarios.

Runs ``neurospike.cli.main([...])`` in-process and, for the exit-code / no-traceback checks, the
real entry point in a subprocess.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from viewers import free_port, rerun_exe, wait_port

import neurospike as ns
from neurospike.cli import main, summarize
from neurospike.scenarios import Scenario, ScenarioError, load_scenario

TF_TOML = """
name = "tf-unstable"
t_final = 20.0
initial_state = [20.0]

[plant]
num = [1.0]
den = [1.0, -1.0]       # 1/(s - 1): x' = x + u, y = x, the paper's plant

[[pairs]]
alpha = 0.5
mu = 0.5
delta = 0.1

[output]
samples_per_flow = 4
steady_state_start = 10.0
"""

OSC_TOML = """
t_final = 10.0
initial_state = [1.0, 0.0]
max_jumps = 100000

[plant]
num = [1.0]
den = [1.0, -0.2, 4.0]   # unstable oscillator

[[pairs]]
alpha = [0.2, 0.3]
mu = 0.5
delta = 0.05

[noise]
random = { step = 0.05, amplitude = 0.01, seed = 3 }
"""


def run_cli(args, capsys):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc, err):
    assert rc == 2
    assert "Traceback" not in err
    assert err.endswith("\n") and err.count("\n") == 1, err
    return err.strip()


# ----------------------------------------------------------------------------------------------- run
def test_run_paper_json_matches_the_paper(tmp_path, capsys):
    out_rrd = tmp_path / "p.rrd"
    rc, out, err = run_cli(["run", "paper", "--out", str(out_rrd), "--json", "--no-progress"], capsys)
    assert rc == 0, err
    s = json.loads(out)
    assert s["spikes"] == 84
    assert s["termination"] == "T_FINAL"
    assert s["window"] == [10.0, 20.0]
    # paper, section "Numerical example": ultimate bound 0.375, min inter-spike time 0.005 overall, 0.341 at steady state
    assert s["ultimate_bound"] == pytest.approx(0.375, abs=1e-3)
    assert s["min_isi"] == pytest.approx(0.005, abs=2e-4)
    assert s["min_isi_window"] == pytest.approx(0.341, abs=1e-3)
    assert out_rrd.exists() and out_rrd.stat().st_size > 10_000


def test_run_default_output_and_table(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(["run", "paper", "--plot", "fig.png"], capsys)
    assert rc == 0, err
    assert (tmp_path / "paper.rrd").exists()
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    for needle in ("neurospike run: paper", "T_FINAL", "84 (neuron 1", "ultimate bound", "0.374554",
                   "min inter-spike time", "0.34108", "paper.rrd"):
        assert needle in out, needle


def test_summary_agrees_with_result_summary():
    res = load_scenario("paper").simulate()
    s = summarize(res, (10.0, 20.0))
    ref = res.summary(10.0)
    assert s["spikes"] == ref["spikes"]
    assert s["min_isi"] == pytest.approx(ref["min_isi"], rel=1e-12)
    assert s["min_isi_window"] == pytest.approx(ref["min_isi_window"], rel=1e-12)
    assert s["ultimate_bound"] == pytest.approx(ref["ultimate_bound"], rel=1e-9)


def test_transfer_function_scenario(tmp_path, capsys):
    toml = tmp_path / "tf_plant.toml"
    toml.write_text(TF_TOML)
    sc = load_scenario(toml)
    assert sc.name == "tf-unstable"
    np.testing.assert_allclose(sc.plant.A, [[1.0]])
    assert float(sc.plant.B[0, 0] * sc.plant.C[0, 0]) == pytest.approx(1.0)
    assert sc.samples_per_flow == 4 and sc.steady_state == (10.0, 20.0)
    monkeypatch_cwd = tmp_path / "cwd"
    monkeypatch_cwd.mkdir()
    old = os.getcwd()
    os.chdir(monkeypatch_cwd)
    try:
        rc, out, err = run_cli(["run", str(toml), "--json", "--t-final", "12"], capsys)
    finally:
        os.chdir(old)
    assert rc == 0, err
    s = json.loads(out)
    assert s["t_end"] == 12.0 and s["window"] == [10.0, 12.0]
    # the default .rrd is named after the TOML file
    assert (monkeypatch_cwd / "tf_plant.rrd").exists()
    # same plant as the built-in paper scenario (if the realisation is x' = x + u, y = x)
    if float(sc.plant.B[0, 0]) == 1.0:
        paper = load_scenario("paper").replace(t_final=12.0).simulate()
        assert s["spikes"] == len(paper.spikes)


def test_second_order_tf_with_noise(tmp_path, capsys):
    toml = tmp_path / "osc.toml"
    toml.write_text(OSC_TOML)
    sc = load_scenario(toml)
    assert sc.plant.A.shape == (2, 2) and sc.noise is not None
    assert sc.pairs[0].alpha == (0.2, 0.3)
    rc, out, err = run_cli(["run", str(toml), "-o", str(tmp_path / "osc.rrd"), "--samples-per-flow", "2", "--json",
                            "--plot", str(tmp_path / "osc.png")], capsys)
    assert rc == 0, err
    s = json.loads(out)
    assert s["spikes"] > 0 and len(s["ultimate_bound_per_state"]) == 2
    assert (tmp_path / "osc.png").exists()


def test_plot_command(tmp_path, capsys):
    png = tmp_path / "fig2.png"
    rc, out, err = run_cli(["plot", "paper", "paper-noisy", "-o", str(png), "--zoom", "10", "20"], capsys)
    assert rc == 0, err
    assert out.strip() == str(png)
    import matplotlib.image as mpimg

    img = mpimg.imread(str(png))
    assert img.shape[0] > 500 and img.shape[1] > 1000
    assert img[..., :3].std() > 0.05


def test_list_and_help(capsys):
    rc, out, _ = run_cli(["list"], capsys)
    assert rc == 0 and "paper-noisy" in out
    for args in (["--help"], ["run", "--help"], ["plot", "--help"], ["list", "--help"], ["guarantee", "--help"]):
        rc, out, _ = run_cli(args, capsys)
        assert rc == 0 and "usage: neurospike" in out, args
    rc, out, _ = run_cli(["run", "--help"], capsys)
    for opt in ("--out", "--spawn", "--connect", "--serve", "--plot", "--samples-per-flow", "--t-final"):
        assert opt in out


def test_guarantee_hook(capsys):
    rc, out, err = run_cli(["guarantee", "paper"], capsys)
    assert rc == 0, err
    assert out.strip()  # the theory module's report
    # Theorem 1 fails from x0 = 20, but the analogue-equivalent bound covers the run.
    assert "practical bound" in out and "run vs practical bound" in out and "OK" in out
    assert out.strip().endswith("guaranteed: the run satisfies every guarantee that applies")
    # Asymmetric neurons with disturbance and noise: Theorem 1 does not apply; the bound covers
    # the run's signals (their sups) and is checked on the whole arc.
    rc, out, err = run_cli(["guarantee", "paper-noisy"], capsys)
    assert rc == 0, out + err
    assert "Theorem 1: not applicable" in out and "symmetric" in out and "|v| <= 0.09998" in out
    assert out.strip().endswith("guaranteed: the run satisfies every guarantee that applies")


MULTI = """t_final = 10.0
initial_state = [3.0, -1.0]
[plant]
A = [[0.0, 1.0], [2.0, -0.5]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0], [0.0, 1.0]]
[[pairs]]
alpha = {a0}
mu = 0.5
delta = 0.1
output = 0
input = 0
[[pairs]]
alpha = 0.2
mu = 0.5
delta = 0.1
output = 1
input = 0
"""


def test_guarantee_of_a_multi_state_scenario_and_its_exit_status(tmp_path, capsys):
    good = tmp_path / "good.toml"
    good.write_text(MULTI.format(a0=0.3).replace("t_final = 10.0", "t_final = 20.0"))  # A_cl Hurwitz
    rc, out, err = run_cli(["guarantee", str(good)], capsys)
    assert rc == 0, out + err  # the run outlasts the settling time (18.6 s)
    assert "A_cl Hurwitz" in out and "run vs practical bound" in out
    rc, out, _ = run_cli(["guarantee", str(good), "--json"], capsys)
    doc = json.loads(out)
    assert rc == 0 and doc["status"] == "guaranteed"
    assert doc["practical_bound"]["covered"] and doc["practical_check"]["ok"]
    assert "not_applicable" in doc["theorem1"]
    weak = tmp_path / "weak.toml"
    weak.write_text(MULTI.format(a0=0.1))  # gain 1 on x1 < 2: A_cl has an unstable eigenvalue
    rc, out, _ = run_cli(["guarantee", str(weak)], capsys)
    assert rc == 3
    assert "not covered" in out and "nothing is guaranteed" in out


# ----------------------------------------------------------------------------------------------- errors
BAD = {
    "unknown_key.toml": ("t_final = 5\nfoo = 1\n[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = 0.1\n",
                         "unknown key 'foo'"),
    "unknown_pair_key.toml": ("[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = 0.1\nbeta = 2\n",
                              "pairs[0]: unknown key 'beta'"),
    "wrong_shape.toml": ("[plant]\nA = [[1.0, 0.0], [0.0, 1.0]]\nB = [[1.0]]\nC = [[1.0, 0.0]]\n"
                         "[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = 0.1\n", "[plant].B: must have 2 rows"),
    "wrong_x0.toml": ("initial_state = [1.0, 2.0]\n[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\n"
                      "delta = 0.1\n", "initial_state: expected 1 value"),
    "alpha_list.toml": ("[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = [0.5, 0.5, 0.5]\nmu = 0.5\ndelta = 0.1\n",
                        "pairs[0].alpha: expected a number or a list of 2 numbers"),
    "improper_tf.toml": ("[plant]\nnum = [1.0, 0.0]\nden = [1.0, 1.0]\n[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = 0.1\n",
                         "strictly proper"),
    "no_pairs.toml": ("[plant]\nA = 1\nB = 1\nC = 1\n", "missing [[pairs]]"),
    "syntax.toml": ("[plant\nA = 1\n", "invalid TOML"),
    "negative_delta.toml": ("[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = -0.1\n",
                            "pairs[0].delta: must be > 0"),
    "unknown_flow.toml": ("flow = \"rk4\"\n[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\ndelta = 0.1\n",
                          "flow: must be one of 'auto', 'taylor', 'modal', 'block', got 'rk4'"),
    "string_value.toml": ("t_final = \"long\"\n[plant]\nA = 1\nB = 1\nC = 1\n[[pairs]]\nalpha = 0.5\nmu = 0.5\n"
                          "delta = 0.1\n", "t_final: expected a number"),
}


@pytest.mark.parametrize("fname", sorted(BAD))
def test_bad_scenarios_give_one_line_errors(tmp_path, capsys, fname):
    text, needle = BAD[fname]
    path = tmp_path / fname
    path.write_text(text)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path)
    assert isinstance(ei.value, ValueError)
    assert "\n" not in str(ei.value)
    rc, out, err = run_cli(["run", str(path), "-o", str(tmp_path / "x.rrd")], capsys)
    msg = one_line_error(rc, err)
    assert msg.startswith("neurospike run: error: ")
    assert str(path) in msg and needle in msg, msg
    assert not (tmp_path / "x.rrd").exists()


DOUBLE_INTEGRATOR = """
name = "double integrator"
t_final = 5.0
initial_state = [1.0, 0.0]
{flow}
[plant]
A = [[0.0, 1.0], [0.0, 0.0]]    # a Jordan block: the modal flow cannot be exact on it
B = [[0.0], [1.0]]
C = [[1.0, 1.0]]

[[pairs]]
alpha = 0.1
mu = 0.5
delta = 0.05
"""


def test_flow_method_from_the_scenario_or_the_command_line(tmp_path, capsys):
    path = tmp_path / "di.toml"
    path.write_text(DOUBLE_INTEGRATOR.format(flow='flow = "block"'))
    sc = load_scenario(path)
    assert sc.flow == "block"
    ref = {f: ns.simulate(sc.plant, list(sc.pairs), 5.0, [1.0, 0.0], flow=f) for f in ("block", "taylor")}
    for args, taken in (([], "block"), (["--flow", "taylor"], "taylor")):
        rc, out, err = run_cli(["run", str(path), "--json", "-o", str(tmp_path / "di.rrd")] + args, capsys)
        assert rc == 0, err
        s = json.loads(out)
        assert s["flow"] == taken  # the method the run took is part of what it reports
        assert s["spikes"] == len(ref[taken].spikes) > 10
    # the table says it too
    rc, out, err = run_cli(["run", str(path), "-o", str(tmp_path / "di.rrd")], capsys)
    assert rc == 0 and "flow method" in out and "block" in out


def test_a_refused_flow_is_bad_input_before_any_file(tmp_path, capsys):
    path = tmp_path / "di.toml"
    path.write_text(DOUBLE_INTEGRATOR.format(flow=""))
    rrd = tmp_path / "di.rrd"
    rc, out, err = run_cli(["run", str(path), "--flow", "modal", "-o", str(rrd)], capsys)
    msg = one_line_error(rc, err)
    assert "flow='modal' refuses this plant (defective)" in msg, msg
    assert not rrd.exists()


def test_missing_file(tmp_path, capsys):
    rc, out, err = run_cli(["run", str(tmp_path / "nope.toml")], capsys)
    msg = one_line_error(rc, err)
    assert "no such file" in msg
    rc, out, err = run_cli(["plot", "not-a-scenario"], capsys)
    msg = one_line_error(rc, err)
    assert "not a built-in scenario" in msg


def test_usage_errors_are_one_line(capsys, tmp_path):
    for args in (["run"], ["frobnicate"], ["run", "paper", "--samples-per-flow", "-3"],
                 ["run", "paper", "--spawn", "--serve"], ["plot", "paper", "--zoom", "1"],
                 ["run", "paper", "--plot", str(tmp_path / "no" / "dir" / "f.png")]):
        rc, out, err = run_cli(args, capsys)
        one_line_error(rc, err)


def test_entry_point_subprocess(tmp_path):
    """The installed console script (or python -m neurospike.cli): exit status 2, one line, no traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nA = [[1, 2]]\nB = 1\nC = 1\n[[pairs]]\nalpha = 1\nmu = 1\ndelta = 1\n")
    cmd = [sys.executable, "-m", "neurospike.cli"]
    proc = subprocess.run([*cmd, "run", str(bad)], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "[plant].A: must be square" in proc.stderr
    proc = subprocess.run([*cmd, "run", "paper", "--no-progress"], capture_output=True, text=True, cwd=tmp_path,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "ultimate bound" in proc.stdout and (tmp_path / "paper.rrd").exists()


# ----------------------------------------------------------------------------------------------- scenarios
def test_builtin_scenarios():
    p = load_scenario("paper")
    assert isinstance(p, Scenario)
    assert p.pairs[0].alpha == (0.5, 0.5) and p.pairs[0].mu == (0.5, 0.5) and p.pairs[0].delta == (0.1, 0.1)
    assert p.t_final == 20.0 and p.steady_state == (10.0, 20.0) and list(p.x0()) == [20.0]
    q = load_scenario("paper-noisy")
    assert q.pairs[0].alpha == (0.3, 0.5) and q.pairs[0].mu == (0.2, 0.5) and q.pairs[0].delta == (0.1, 0.2)
    for sig in (q.disturbance, q.noise):
        assert isinstance(sig, ns.PiecewiseLinear)
        assert np.allclose(np.diff(sig.times), 0.01) and sig.times[-1] >= 20.0 - 1e-12
        assert np.abs(sig.values).max() <= 0.1
    assert not np.array_equal(q.disturbance.values, q.noise.values)
    # deterministic
    np.testing.assert_array_equal(load_scenario("paper-noisy").noise.values, q.noise.values)


def test_explicit_signal_and_matrices(tmp_path):
    path = tmp_path / "sig.toml"
    path.write_text("""
t_final = 2.0
initial_state = [1.0, -1.0]
initial_potentials = [[0.0, 0.05]]
[plant]
A = [[0.0, 1.0], [0.5, 0.0]]
B = [0.0, 1.0]
C = [1.0, 0.0]
E = [[1.0], [0.0]]
[[pairs]]
alpha = 0.2
mu = [0.1, 0.2]
delta = 0.05
[disturbance]
times = [0.0, 1.0, 2.0]
values = [0.0, 0.1, 0.0]
after = "zero"
""")
    sc = load_scenario(path)
    assert sc.plant.B.shape == (2, 1) and sc.plant.C.shape == (1, 2)
    assert sc.disturbance.after == "zero" and sc.disturbance_matrix.shape == (2, 1)
    np.testing.assert_array_equal(sc.initial_potentials, [[0.0, 0.05]])
    res = sc.simulate()
    assert res.t_end == 2.0 and math.isfinite(res.final_state[0])


# ----------------------------------------------------------------------------------------------- viewer sinks
def test_connect_streams_to_a_running_server(tmp_path):
    """--connect URL: a `rerun --save` receiver gets the recording."""
    import time
    import warnings

    exe = rerun_exe()  # rerun-sdk's own: a dependency, so missing is a failure, not a skip
    port = free_port()
    received = tmp_path / "received.rrd"
    # own session: `rerun` may be a launcher that starts the real binary as a child; stop the whole group
    recv = subprocess.Popen([exe, "--save", str(received), "--port", str(port)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        if not wait_port(port, 20):
            pytest.fail("rerun --save receiver did not start")  # rerun-sdk's own viewer
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        proc = subprocess.run([sys.executable, "-m", "neurospike.cli", "run", "paper", "--connect", url, "--json",
                               "--no-progress"], capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["spikes"] == 84
        assert not (tmp_path / "paper.rrd").exists()  # a viewer sink replaces the default file
        time.sleep(1.0)
    finally:
        import signal

        try:
            os.killpg(recv.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            recv.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(recv.pid, signal.SIGKILL)
            recv.wait(timeout=30)
    import rerun.chunk as rrc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a receiver stopped by a signal leaves no footer
        entities = {ch.entity_path for ch in rrc.RrdReader(str(received)).stream()}
    assert {"/x/0", "/u/0", "/spikes"} <= entities


def test_connect_to_nothing_is_a_clean_error(capsys):
    port = free_port()
    rc, out, err = run_cli(["run", "paper", "--connect", f"rerun+http://127.0.0.1:{port}/proxy"], capsys)
    msg = one_line_error(rc, err)
    assert "no Rerun viewer or server is listening" in msg
    rc, out, err = run_cli(["run", "paper", "--connect", "http://example.invalid"], capsys)
    assert "expected a URL like" in one_line_error(rc, err)


def test_serve_hosts_a_web_viewer(tmp_path):
    """--serve: web viewer on localhost + gRPC server; stops cleanly on SIGTERM."""
    import signal
    import urllib.request

    grpc_port, web_port = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "neurospike.cli", "run", "paper", "--serve", "--grpc-port",
                             str(grpc_port), "--web-port", str(web_port), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        assert wait_port(web_port, 60), "web viewer port not open"
        assert wait_port(grpc_port, 10), "gRPC port not open"
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=10) as r:
            assert r.status == 200
        seen = []  # the run finished and the serving loop began: it says so on stderr
        while not any("press Ctrl-C to stop" in line for line in seen):
            line = proc.stderr.readline()
            assert line, "".join(seen)
            seen.append(line)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    err = "".join(seen) + err
    assert proc.returncode == 0, err
    assert f"http://localhost:{web_port}/?url=rerun+http://127.0.0.1:{grpc_port}/proxy" in err
    assert "ultimate bound" in out


def test_plot_run_api_small_and_huge(tmp_path):
    from neurospike.viz.figure import _ENVELOPE_SPIKES, plot_run

    res = load_scenario("paper").simulate()
    fig = plot_run(res, tmp_path / "small.png", zoom=(10.0, 20.0))
    assert len(fig.axes) == 4 and (tmp_path / "small.png").stat().st_size > 10_000
    assert fig.axes[1].get_xlim() == (10.0, 20.0)
    # a long run: x and u are drawn as min/max envelopes, the zoom falls back when the window is not reached
    big = load_scenario("paper").replace(t_final=70_000.0).simulate()
    assert len(big.spikes) > _ENVELOPE_SPIKES
    fig = plot_run(big, tmp_path / "big.png", zoom=(1e6, 2e6))
    assert (tmp_path / "big.png").stat().st_size > 10_000
    lo, hi = fig.axes[1].get_xlim()
    assert lo == pytest.approx(big.t_end / 2) and hi == pytest.approx(big.t_end)


# ----------------------------------------------------------------------------------------------- design
def test_design_json_meets_the_bound_and_beats_the_scenarios_pairs(capsys):
    rc, out, err = run_cli(["design", "paper", "--ultimate-bound", "0.9375", "--t-final", "40", "--rounds", "1",
                            "--json"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert d["certified_bound"] <= 0.9375 and d["window"] == [20.0, 40.0]
    assert d["spike_rate"] <= d["spike_rate_bound_window"]
    paper = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1), 40.0, [20.0])
    assert d["scenario_spike_rate"] == paper.summary()["spike_rate"] > 1  # the paper's pairs, over [20, 40]
    assert d["spike_rate"] < d["scenario_spike_rate"]  # a least-rate design spikes less than the paper's
    pair = d["pairs"][0]
    run = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(pair["alpha"], pair["mu"], pair["delta"]),
                      40.0, [20.0])
    assert run.summary()["spike_rate"] <= d["spike_rate"]  # the worst of x0 and its spread copies


def test_design_tradeoff_table_plot_and_infeasible_exit_status(tmp_path, capsys):
    fig = tmp_path / "budget.png"
    rc, out, err = run_cli(["design", "paper-noisy", "--bounds", "0.05,1.5", "--t-final", "20", "--rounds", "1",
                            "--plot", str(fig), "--json"], capsys)
    assert rc == 0, err
    rows = json.loads(out)
    assert [r["feasible"] for r in rows] == [False, True] and rows[1]["certified_bound"] <= 1.5
    assert fig.stat().st_size > 10_000
    rc, out, err = run_cli(["design", "paper-noisy", "--ultimate-bound", "0.05", "--t-final", "10", "--rounds", "1"],
                           capsys)
    assert rc == 3 and "no design" in out


@pytest.mark.parametrize("args,msg", [
    (["design", "paper", "--ultimate-bound", "-1"], "positive"),
    (["design", "paper", "--bounds", "1,x"], "comma-separated"),
    (["design", "paper", "--ultimate-bound", "1", "--plot", "f.png"], "--plot needs --bounds"),
    (["design", "paper"], "required"),
])
def test_design_bad_input_is_one_line_and_status_2(args, msg, capsys):
    rc, out, err = run_cli(args, capsys)
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("where, error", [
    # a plain ValueError deep in the Rerun logging: a bug, not the input's fault
    ("neurospike.arc_sampling.ArcSampler.start", ValueError("operands could not be broadcast together")),
    # a dependency whose API moved (Rerun 0.45 refused a keyword the layout passed)
    ("rerun.RecordingStream.send_blueprint", TypeError("__init__() got an unexpected keyword argument 'play_state'")),
])
def test_an_internal_error_is_not_reported_as_bad_input(monkeypatch, capsys, tmp_path, where, error):
    """Exit status 70 (EX_SOFTWARE) and one line that names the exception and asks for a report; 2 stays
    for bad input, and NEUROSPIKE_DEBUG=1 lets the exception through with its traceback."""
    from neurospike.cli.args import EXIT_INTERNAL, EXIT_USAGE

    module, _, attr = where.rpartition(".")
    owner_path, _, cls = module.rpartition(".")
    owner = getattr(__import__(owner_path, fromlist=[cls]), cls)

    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(owner, attr, broken)
    monkeypatch.delenv("NEUROSPIKE_DEBUG", raising=False)
    args = ["run", "paper", "--out", str(tmp_path / "paper.rrd"), "--no-progress"]
    rc, out, err = run_cli(args, capsys)
    assert rc == EXIT_INTERNAL == 70
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("neurospike run: internal error: ") and f"{type(error).__name__}: {error}" in err
    assert "report" in err and "NEUROSPIKE_DEBUG=1" in err
    monkeypatch.setenv("NEUROSPIKE_DEBUG", "1")
    with pytest.raises(type(error)) as raised:
        main(args)
    assert raised.value is error
    # bad input is still status 2, the same command otherwise
    monkeypatch.delenv("NEUROSPIKE_DEBUG")
    rc, out, err = run_cli(["run", "paper", "--t-final", "-1"], capsys)
    assert rc == EXIT_USAGE
