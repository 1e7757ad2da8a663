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


@pytest.mark.parametrize("key", ["batch_reactor", "motor_control", "spacecraft_rendezvous", "filtered_oscillator_4"])
def test_published_plant_spikes_match_the_reference(bench, key):
    """The published plants small enough for an mpmath oracle: their first spikes as the oracle's."""
    row = bench.measure(key, bench.plants.PUBLISHED[key], with_peers=False, with_reference=True, repeats=1,
                        with_taylor=False)
    assert row["spikes"] > 10
    assert row.get("ref") in ("grid", "modal"), row
    assert row["ns_err"] <= 1e-12, row
