"""Ctrl-C, as a real SIGINT to a real process: ``ns.simulate`` and ``ns.sweep`` raise
``KeyboardInterrupt`` (what was computed on its ``result``), ``ns.Simulator`` returns
``INTERRUPTED``, and ``neurospike run`` writes every file up to the last spike and exits 130.

No test here measures time: promptness is measured in progress (how far the run got, whether
the next run of a loop started); the subprocess timeouts only guard against a hang.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc  # a dependency of neurospike: no guard that could only skip

import neurospike as ns

PY = sys.executable
HANG_GUARD = 120.0  # seconds: only a hang guard, never an assertion

# A loop of long runs: ~1e6 spikes per second of wall time, 1e9 s of simulated time each.
LOOP = r'''
import json, sys
import neurospike as ns
mode = sys.argv[1]
plant, pair = ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
kw = dict(max_jumps=10**15, record_events=mode == "recorded")
if mode == "recorded":
    kw["max_jumps"] = 10**8
for i in range(3):
    print("run", i, flush=True)
    if mode == "simulator":
        sim = ns.Simulator(plant, pair, 1e9, [20.0], **kw)
        term = sim.advance_to(1e9)
        print(json.dumps(dict(i=i, termination=term.name, t=sim.time, jumps=sim.jumps)), flush=True)
        break
    try:
        res = ns.simulate(plant, pair, 1e9, [20.0], **kw)
    except KeyboardInterrupt as stop:
        r = stop.result
        print(json.dumps(dict(i=i, caught=type(stop) is KeyboardInterrupt, termination=r.termination.name,
                              t_end=r.t_end, spikes=int(r.metrics["spikes"]), recorded=len(r.spikes))), flush=True)
        raise
    print("finished", i, flush=True)
'''


def _interrupt(args, *, ready, env=None, settle=1.0):
    """Start ``args``, wait for ``ready()`` (on the first line of output), let it run ``settle``
    seconds, send SIGINT; returns (returncode, stdout, stderr)."""
    with subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as p:
        try:
            ready(p)
            time.sleep(settle)
            p.send_signal(signal.SIGINT)
            so, se = p.communicate(timeout=HANG_GUARD)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    return p.returncode, so, se


def _first_line(p):
    assert p.stdout.readline().strip() == "run 0"


@pytest.mark.parametrize("mode", ["metrics", "recorded"])
def test_ctrl_c_stops_a_script_with_keyboard_interrupt(mode):
    rc, so, se = _interrupt([PY, "-c", LOOP, mode], ready=_first_line)
    # Python's convention: an uncaught KeyboardInterrupt ends the script (killed by SIGINT)
    assert rc == -signal.SIGINT, (rc, so, se[-2000:])
    assert "KeyboardInterrupt: interrupted at t = " in se, se[-2000:]
    lines = so.strip().splitlines()
    # promptly: the first run stopped far from its end and no later run started
    assert "finished 0" not in lines and "run 1" not in lines, lines
    r = json.loads(lines[-1])
    assert r["i"] == 0 and r["caught"] and r["termination"] == "INTERRUPTED"
    # a tenth of the 1e9 s horizon is minutes of spiking even on a fast machine; the signal came
    # after about a second (the fraction reached in that second depends on the machine)
    assert 0 < r["spikes"] and r["t_end"] < 0.1 * 1e9
    if mode == "recorded":  # the partial result is whole: every spike up to the stop
        assert r["recorded"] == r["spikes"]


def test_ctrl_c_makes_the_incremental_simulator_return_interrupted():
    rc, so, se = _interrupt([PY, "-c", LOOP, "simulator"], ready=_first_line)
    assert rc == 0, se[-2000:]  # advance_to returned: the script went on and ended normally
    r = json.loads(so.strip().splitlines()[-1])
    assert r["termination"] == "INTERRUPTED" and 0 < r["jumps"] and r["t"] < 0.1 * 1e9


SWEEP = r'''
import json, sys
import numpy as np
import neurospike as ns
base = ns.SweepBase(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), [20.0],
                    t_final=1e9, max_jumps=10**15)
print("run 0", flush=True)
try:
    ns.sweep(base, {"delta": np.linspace(0.05, 0.2, 4)}, workers=int(sys.argv[1]))
except KeyboardInterrupt as stop:
    df = stop.result
    print(json.dumps(dict(interrupted=bool(df.attrs["interrupted"]), rows=len(df),
                          terminations=sorted(set(df["termination"].astype(str))),
                          t_end=float(df["t_end"].max()))), flush=True)
    raise
print("finished", flush=True)
'''


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_a_sweep_with_keyboard_interrupt_and_keeps_its_table(workers):
    rc, so, se = _interrupt([PY, "-c", SWEEP, str(workers)], ready=_first_line)
    assert rc == -signal.SIGINT, (rc, so, se[-2000:])
    lines = so.strip().splitlines()
    assert "finished" not in lines
    r = json.loads(lines[-1])
    assert r["interrupted"] and r["rows"] == 4 and r["terminations"] == ["INTERRUPTED"]
    assert r["t_end"] < 0.1 * 1e9  # far from the end, as above


# The paper's x' = x beside an undamped oscillator at 1e6 rad/s that the output sees: no flow
# method can step over a mode that neither decays nor leaves the output, so steps are about
# 1e-6 s (about 0.7 us each), the run is far from its end at the stop and its files are small.
SLOW_TOML = """
name = "slow"
t_final = 1e6
initial_state = [20.0, 1.0, 0.0]
max_jumps = 1000000000

[plant]
A = [[1.0, 0.0, 0.0], [0.0, 0.0, 1e6], [0.0, -1e6, 0.0]]
B = [[1.0], [0.0], [0.0]]
C = [[1.0, 1e-3, 0.0]]

[[pairs]]
alpha = 0.5
mu = 0.5
delta = 0.1
"""


def test_ctrl_c_in_the_cli_leaves_valid_files_and_exits_130(tmp_path):
    scenario = tmp_path / "slow.toml"
    scenario.write_text(SLOW_TOML)
    rrd, npz = tmp_path / "slow.rrd", tmp_path / "slow.npz"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(Path(ns.__file__).parents[1]),
                                                                   os.environ.get("PYTHONPATH")) if p))

    def ready(p):  # the recording file is opened before the run starts
        for _ in range(int(HANG_GUARD / 0.05)):
            if rrd.exists() or p.poll() is not None:
                break
            time.sleep(0.05)
        assert p.poll() is None and rrd.exists(), p.stderr.read()

    rc, so, se = _interrupt([PY, "-m", "neurospike.cli", "run", str(scenario), "--out", str(rrd), "--save", str(npz),
                             "--no-progress", "--json"], ready=ready, env=env, settle=3.0)
    assert rc == 130, (rc, so[-2000:], se[-2000:])
    assert "interrupted" in se
    summary = json.loads(so)
    res = ns.load(npz)
    assert res.termination == ns.Termination.INTERRUPTED and res.t_end < 1e6
    assert len(res.spikes) == res.metrics["spikes"] == summary["spikes"] > 0
    s = res.sample(np.linspace(0.0, res.t_end, 5))  # the flows are there up to the stop
    assert np.all(np.isfinite(s.states))
    # the recording: read back by Rerun's own reader, one spike-log row per spike of the run
    texts, u_times, x_times = [], [], []
    for ch in rrc.RrdReader(str(rrd)).store().stream():
        if ch.is_static:
            continue
        rb = ch.to_record_batch()
        if ch.entity_path == "/spikes":
            texts.extend(rb.column("TextLog:text").to_pylist())
        if ch.entity_path == "/x/0":
            x_times.extend(rb.column("time").cast("int64").to_pylist())
        if ch.entity_path == "/u/0":
            u_times.extend(rb.column("time").cast("int64").to_pylist())
    assert len(texts) == len(res.spikes)
    assert max(u_times) == round(float(res.spikes.time[-1]) * 1e9)
    assert max(x_times) == round(res.t_end * 1e9)
