"""Smoke test of the scale benchmark (tools/bench_scale.py).

Runs its ``--quick`` mode: every plant of the gallery builds and runs, neurospike matches the
mpmath reference to 1e-12 where that is compared, the scipy peer runs. No timing is asserted.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    yield _load("bench_scale")
    for name in ("bench_scale", "bench_peers", "plants"):
        sys.modules.pop(name, None)


def test_gallery_plants_spike(bench):
    import neurospike as ns

    for key, build in bench.plants.GALLERY.items():
        plant, pairs, x0, t_final = build()
        assert plant.nstates == len(x0)
        res = ns.simulate(plant, pairs, t_final, x0, max_jumps=500)
        assert 10 <= len(res.spikes.time) < 500, key


def test_badly_scaled_plant_spikes_like_its_balanced_version(bench):
    import neurospike as ns

    a = ns.simulate(*bench.plants.badly_scaled()[:2], 1.0, bench.plants.badly_scaled()[2])
    plant, pairs, x0, _ = bench.plants.stiff(1e2)
    b = ns.simulate(plant, pairs, 1.0, x0)
    np.testing.assert_allclose(a.spikes.time, b.spikes.time, rtol=0, atol=1e-12)


def test_quick_mode_is_correct(bench, capsys):
    rc = bench.main(["--quick"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "CORRECTNESS FAILURE" not in out
    for key in ("dc_motor", "stiff_1e2", "random n=8"):
        assert f"| {key} |" in out
    assert "WRONG SPIKES" not in out


@pytest.mark.parametrize("key, oracle", [("batch_reactor", "grid"), ("motor_control", "grid"),
                                         ("spacecraft_rendezvous", "grid"), ("filtered_oscillator_4", "grid"),
                                         # defective (double integrators, reference integrators), n = 9 > 8
                                         ("vehicle_platoon", "block"), ("powertrain_1", "block")])
def test_published_plant_spikes_match_the_reference(bench, key, oracle):
    """The published plants small enough for an mpmath oracle: their first spikes as the oracle's."""
    row = bench.measure(key, bench.plants.PUBLISHED[key], with_peers=False, with_reference=True, repeats=1,
                        with_taylor=False)
    assert row["spikes"] > 10
    assert row.get("ref") == oracle, row
    assert row["ns_err"] <= 1e-12, row


def test_oracles_load_outside_pytest():
    """`python tools/bench_scale.py` has tools/ on its path, not tests/python: the modal and block
    oracles still find the event rules they import."""
    import subprocess

    code = ("import sys; sys.path.insert(0, sys.argv[1])\n"
            "from peers.oracle import load_block_reference, load_modal_reference\n"
            "pairs = [dict(alpha=0.5, mu=0.5, delta=0.1, output=0, input=0)]\n"
            "for ref in (load_modal_reference(), load_block_reference()):\n"
            "    print(len(ref([[1.0]], [[1.0]], [[1.0]], pairs, [20.0], 20.0)))\n")
    done = subprocess.run([sys.executable, "-c", code, str(TOOLS)], capture_output=True, text=True, cwd=TOOLS.parent)
    assert done.returncode == 0, done.stderr[-1500:]
    assert done.stdout.split() == ["84", "84"]  # the paper's 84 spikes, from each oracle
