"""Both ends of the supported Rerun range (neurospike.viz.rerun_compat): a recording made by each
release's SDK, rendered by that release's own headless viewer, shows the layout with its spikes.

The release installed in the venv is used as it is; the other end is installed with pip into
build/rerun-sdk/<version> (kept there, so later runs reuse it) and put first on the path of the
processes that record and render. Under CI=true a release that cannot be installed fails the test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rerun as rr  # a dependency of neurospike: no guard that could only skip
from conftest import missing_tool
from viewers import near, rgb

from neurospike.viz.rerun_compat import RERUN_NEWEST, RERUN_OLDEST  # noqa: E402
from neurospike.viz.rerun_layout import PAIR_COLORS, PALETTE  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

# Load a recording in a headless viewer (viewers.headless_viewer), wait until it is loaded, shoot it
# and print the views the viewer reports: run in a process whose `rerun` is the release under test.
RENDER = """
import json, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from viewers import headless_viewer
rrd, png, ends = Path(sys.argv[2]), Path(sys.argv[3]), json.loads(sys.argv[4])
with headless_viewer(png.parent) as viewer:
    st = viewer.load(rrd, ends)
    viewer.screenshot(png, max_frames=12)
import rerun
print(json.dumps({"version": rerun.__version__, "views": sorted(v.name for v in st.views)}))
"""


def _release_env(version: str) -> dict[str, str]:
    """The environment of a process that imports (and runs the viewer of) Rerun ``version``."""
    env = dict(os.environ, NEUROSPIKE_NO_PROGRESS="1")
    # absolute: the processes run elsewhere (a PYTHONPATH=python of a work tree would otherwise be lost)
    env["PYTHONPATH"] = os.pathsep.join(str(Path(p).resolve()) for p in env.get("PYTHONPATH", "").split(os.pathsep) if p)
    if version == rr.__version__:
        return env
    target = ROOT / "build" / "rerun-sdk" / version
    if not (target / "rerun_sdk-{}.dist-info".format(version)).is_dir():
        # --no-deps: its dependencies (numpy, pyarrow, attrs, pillow) are the venv's
        done = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                               f"rerun-sdk=={version}"], capture_output=True, text=True)
        if done.returncode != 0:
            missing_tool(f"cannot install rerun-sdk=={version}: {done.stderr.strip()[-300:]}")
    env["PYTHONPATH"] = os.pathsep.join([str(target), *filter(None, [env.get("PYTHONPATH")])])
    env["PATH"] = os.pathsep.join([str(target / "bin"), env.get("PATH", "")])  # its `rerun` viewer
    return env


@pytest.mark.parametrize("version", sorted({RERUN_OLDEST, RERUN_NEWEST}))
def test_release_records_and_renders_the_layout(tmp_path, version):
    """The quadruple tank (300 s, 2 pairs, last spike at 255 s) recorded and rendered with ``version``:
    the spikes of both pairs are on screen in their colours, which they were not when the plots opened
    on the last 50 s of the run, and every panel of the layout is there."""
    env = _release_env(version)
    rrd, png = tmp_path / "quadruple_tank.rrd", tmp_path / f"quadruple_tank-{version}.png"
    run = subprocess.run([sys.executable, "-m", "neurospike.cli", "run", str(ROOT / "examples" / "quadruple_tank.toml"),
                          "--out", str(rrd), "--no-progress", "--json"], env=env, capture_output=True, text=True,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    spikes = json.loads(run.stdout)["spikes"]
    shot = subprocess.run([sys.executable, "-c", RENDER, str(HERE), str(rrd), str(png), json.dumps({"jump": spikes})],
                          env=env, capture_output=True, text=True, cwd=tmp_path)
    if shot.returncode != 0 and "did not start" in shot.stderr:
        missing_tool(f"the headless viewer of Rerun {version} did not start: {shot.stderr[-500:]}")
    assert shot.returncode == 0, shot.stderr[-3000:]
    report = json.loads(shot.stdout.strip().splitlines()[-1])
    assert report["version"] == version
    assert {"States x", "Steady state, t ≥ 150 s", "Outputs y", "Spiking input u (2 pairs)", "ξ, Δ pair 0",
            "ξ, Δ pair 1", "Spike log"} <= set(report["views"])
    img = rgb(png)
    assert img.shape[:2] == (900, 1400) and img.std() > 10
    h, w = img.shape[:2]
    spike_panel = img[int(0.54 * h):int(0.72 * h), :int(0.58 * w)]
    assert near(spike_panel, PAIR_COLORS[0]) > 150 and near(spike_panel, PAIR_COLORS[1]) > 150
    assert near(img[:int(0.54 * h), :int(0.58 * w)], PALETTE[0]) > 1000  # the state and output lines
