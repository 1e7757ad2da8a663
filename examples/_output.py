"""What every example script does at the end: a Rerun recording and a figure of its run."""

from __future__ import annotations

import sys
from pathlib import Path

import rerun as rr

import neurospike as ns
from neurospike.viz.rerun_layout import application_id, blueprint_layout


def out_dir() -> Path:
    """The directory given as the script's first argument (default: the current directory)."""
    d = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd()
    d.mkdir(parents=True, exist_ok=True)
    return d


def save(res: ns.SimulationResult, name: str, zoom: tuple[float, float], outdir: Path,
         states: list[int] | None = None) -> tuple[Path, Path]:
    """Write ``NAME.rrd`` (open with ``rerun NAME.rrd``) and ``NAME.png`` (``states``: the few states
    a large plant's figure and recording draw beside their norm); return both paths."""
    rrd, png = outdir / f"{name}.rrd", outdir / f"{name}.png"
    layout = blueprint_layout(res.plant, res.pairs, t_final=res.t_final, zoom=zoom,
                              signals=res.disturbance is not None or res.noise is not None, states=states)
    rec = rr.RecordingStream(application_id(name, layout), recording_id=name)  # its own id: its own layout
    rec.save(str(rrd))
    ns.log_to_rerun(res, rec, zoom=zoom, states=states)  # the states the figure draws, in the viewer too
    rec.flush()
    ns.plot_run(res, png, zoom=zoom, title=name, states=states)
    return rrd, png
