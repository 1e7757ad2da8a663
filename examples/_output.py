"""What every example script does at the end: a Rerun recording and a figure of its run."""

from __future__ import annotations

import sys
from pathlib import Path

import rerun as rr

import neurospike as ns
from neurospike.viz.rerun_layout import application_id


def out_dir() -> Path:
    """The directory given as the script's first argument (default: the current directory)."""
    d = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd()
    d.mkdir(parents=True, exist_ok=True)
    return d


def save(res: ns.SimulationResult, name: str, zoom: tuple[float, float], outdir: Path) -> tuple[Path, Path]:
    """Write ``NAME.rrd`` (open with ``rerun NAME.rrd``) and ``NAME.png``; return both paths."""
    rrd, png = outdir / f"{name}.rrd", outdir / f"{name}.png"
    rec = rr.RecordingStream(application_id(name), recording_id=name)  # its own id: its own layout
    rec.save(str(rrd))
    ns.log_to_rerun(res, rec, zoom=zoom)
    rec.flush()
    if res.plant.A.shape[0] <= 8:
        ns.plot_run(res, png, zoom=zoom, title=name)
    else:  # ns.plot_run draws every state, which is unreadable for a structure's 20 or 40
        plot_outputs(res, png, title=name)
    return rrd, png


def plot_outputs(res: ns.SimulationResult, path: Path, title: str) -> None:
    """The measured outputs y(t) (exact samples) above the spikes of each pair."""
    import numpy as np
    from matplotlib.figure import Figure

    t = np.linspace(0.0, res.t_end, 4000)
    y = res.sample(t).outputs
    fig = Figure(figsize=(11.0, 5.5), dpi=120, layout="constrained")
    ax_y, ax_u = fig.subplots(2, 1, sharex=True, height_ratios=[1.6, 1.0])
    for i, row in enumerate(y):
        ax_y.plot(t, row, lw=0.8, label=f"y{i}")
    ax_y.set_ylabel("output y")
    ax_y.legend(loc="upper right")
    ax_y.grid(alpha=0.3)
    sp = res.spikes
    sign = np.where(sp.neuron == 1, -1.0, 1.0)
    for k in range(len(res.pairs)):
        sel = sp.pair == k
        ax_u.vlines(sp.time[sel], 0, sign[sel] * (k + 1), lw=0.8, color=f"C{k}", label=f"pair {k}")
    ax_u.set_ylabel("spikes (pair k at height k+1)")
    ax_u.set_xlabel("t [s]")
    ax_u.legend(loc="upper right")
    ax_u.grid(alpha=0.3)
    fig.suptitle(f"{title}: {len(sp.time)} spikes")
    fig.savefig(path)
