"""Every example in examples/ runs, writes its recording and figure, and does what it claims."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

from neurospike.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCENARIOS = sorted(EXAMPLES.glob("*.toml"))
SCRIPTS = sorted(p for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))
# neurospike guarantee's exit status for each scenario: 0 guaranteed and satisfied (paper_noisy:
# under its disturbance and noise), 4 not checked (the 300 s quadruple-tank run ends before the
# bound's settling time, 535 s)
GUARANTEE_STATUS = {"paper": 0, "dc_motor": 0, "quadruple_tank": 4, "paper_noisy": 0}


def test_every_example_is_tested():
    assert {p.stem for p in SCENARIOS} == set(GUARANTEE_STATUS)
    assert {p.stem for p in SCRIPTS} == {"cart_pendulum", "mass_spring_chain", "flexible_beam", "published_plants"}


@pytest.mark.parametrize("data", sorted(p for p in (EXAMPLES / "data").glob("*.txt") if not p.name.startswith("LICENSE")),
                         ids=lambda p: p.stem)
def test_shipped_matrices_carry_their_source_and_licence_notice(data):
    """A model taken from another repository names it (owner/name@commit), and the notice of its licence
    ships beside it: the MIT licence asks that its copyright and permission notice go with every copy."""
    import re

    header = "\n".join(line for line in data.read_text(encoding="utf-8").splitlines() if line.startswith("#"))
    assert re.search(r"[\w-]+/[\w.-]+@[0-9a-f]{40} \(MIT licence\)", header), header
    notice = re.search(r"notice is (\S+\.txt) beside this file", header)
    assert notice, header
    text = (data.parent / notice.group(1)).read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "Copyright (c) 2017 JuliaReach" in text
    assert "The above copyright notice and this permission notice shall be included" in text


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_runs_and_writes_files(toml, tmp_path, capsys):
    rrd, png = tmp_path / f"{toml.stem}.rrd", tmp_path / f"{toml.stem}.png"
    rc = main(["run", str(toml), "--out", str(rrd), "--plot", str(png), "--json", "--no-progress"])
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert summary["termination"] == "T_FINAL"
    assert summary["spikes"] > 0 and summary["spikes_neuron1"] > 0
    assert summary["rerun"]["spikes_logged"] == summary["spikes"]
    assert rrd.stat().st_size > 1000 and png.stat().st_size > 10_000
    # the loop regulates: the state ends far below where it started
    x0 = max(abs(v) for v in _initial_state(toml))
    assert max(abs(v) for v in summary["final_state"]) < 0.1 * x0


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_guarantee_status(toml, capsys):
    rc = main(["guarantee", str(toml)])
    out = capsys.readouterr().out
    assert rc == GUARANTEE_STATUS[toml.stem], out
    if rc == 0:
        assert "guaranteed: the run satisfies every guarantee that applies" in out


def _initial_state(toml: Path) -> list[float]:
    import neurospike as ns

    return list(ns.load_scenario(toml).x0())


def _run_script(script: Path, outdir: Path, monkeypatch) -> dict:
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.setattr(sys, "argv", [str(script), str(outdir)])
    return runpy.run_path(str(script), run_name="__main__")


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_script_runs_and_writes_files(script, tmp_path, monkeypatch, capsys):
    g = _run_script(script, tmp_path, monkeypatch)
    capsys.readouterr()
    if script.stem == "published_plants":
        _check_published_plants(g, tmp_path)
        return
    res = g["res"]
    assert res.termination.name == "T_FINAL"
    assert len(res.spikes.time) > 0
    assert (tmp_path / f"{script.stem}.rrd").stat().st_size > 1000
    assert (tmp_path / f"{script.stem}.png").stat().st_size > 10_000
    final = np.max(np.abs(res.final_state))
    if script.stem == "cart_pendulum":
        # the design's guarantee holds on the whole arc (the run outlasts the settling time), and
        # the pole is back upright
        assert g["check"].ok and g["check"].ultimate_checked and res.t_end >= g["design"].bound.settling_time
        assert g["design"].bound.covered
        assert abs(res.final_state[2]) < 0.01
    else:
        # the spiking damper removes most of what the uncontrolled structure keeps
        free = np.max(np.abs(g["free_final"]))
        assert final < 0.1 * free


def _check_published_plants(g: dict, outdir: Path) -> None:
    """Every published plant runs to its end with spikes, writes its files, and the loop keeps it
    bounded: the state ends far below where it started (the space station, stable but with modes
    slower than the run, ends below its uncontrolled response instead)."""
    assert len(g["results"]) == 9
    for name, res in g["results"].items():
        assert res.termination.name == "T_FINAL", name
        assert len(res.spikes.time) > 10, name
        assert (outdir / f"{name}.rrd").stat().st_size > 1000, name
        assert (outdir / f"{name}.png").stat().st_size > 10_000, name
        final, x0 = np.max(np.abs(res.final_state)), np.max(np.abs(res.sample([0.0]).states))
        if name == "space_station":
            assert np.linalg.norm(res.final_state) < 0.95 * np.linalg.norm(g["free_final"][name]), name
        else:
            assert final < 0.1 * x0, (name, final, x0)
