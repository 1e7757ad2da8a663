#!/usr/bin/env python3
"""How neurospike's cost grows with the state dimension and with stiffness.

For the plants of ``tools/plants.py`` (the gallery, random stable plants of dimension
n = 2 .. 256, random stiff plants with eigenvalue spreads 1e2 .. 1e6, the published
benchmark plants, and the structured plants: Jordan blocks, a near-defective pair), prints the wall time
per spike of ``ns.simulate`` and of the scipy method a user would pick -- ``solve_ivp`` with
terminal events for every threshold and output sign switch (the peer loop of
``tools/peers/scipy_ivp.py``), DOP853 for non-stiff plants and Radau for stiff ones, both at
rtol 1e-10 -- in one run, side by side. Where the mpmath reference (``tests/python/reference.py``)
can afford it (its grid step is 1/(4 ||M||)), the first spikes of both are compared with it.
A second table gives the one-off set-up of random plants of n = 32 .. 1000 against
``numpy.linalg.eig`` of the same matrix, measured interleaved.

``python tools/bench_scale.py`` (about 3 minutes on 2 cores), ``--quick`` (a smoke run for the
tests, well under a minute), ``--no-peers`` (neurospike alone: for comparing two builds of the
engine side by side, run alternately).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

# One BLAS thread for numpy and for the engine's LAPACK alike: on a loaded 2-core machine
# threaded BLAS measures contention (numpy.linalg.eig at n = 128 took 210 ms threaded and
# 17 ms on one thread in one run), and the set-up is compared with numpy's eig side by side.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import neurospike as ns  # noqa: E402

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))  # the peers package and the plant gallery beside this driver

import plants  # noqa: E402
from peers.comparison import compare, time_call  # noqa: E402
from peers.oracle import load_block_reference, load_modal_reference, load_reference  # noqa: E402
from peers.problems import ClosedLoop, Spikes, pair  # noqa: E402
from peers.scipy_ivp import simulate_solve_ivp  # noqa: E402

RTOL = 1e-10
REFERENCE_SPIKES = 10  # spikes compared with the reference
REFERENCE_BUDGET = 4e4  # reference grid steps allowed per row: ||M|| t / hfac
REFERENCE_MAX_STATES = 8  # mpmath's expm costs O(n^3) at 40 digits
MODAL_REFERENCE_MAX_STATES = 32  # the modal oracle (mpmath.eig, no grid): about 4 s at n = 32
MAX_PEER_STATES = 64  # scipy beyond this only with --full (minutes per run)


def _pairs_as_dicts(pairs) -> list:
    return [pair(p.alpha, p.mu, p.delta, output=p.output, input=p.input) for p in pairs]


def _stiffness(plant) -> float:
    lam = np.abs(np.linalg.eigvals(plant.A))
    lam = lam[lam > 0]
    return float(lam.max() / lam.min()) if lam.size else 1.0


def _median_time(fn, repeats: int) -> tuple[float, object]:
    """Median wall time of fn() over `repeats` samples; a call slower than 0.3 s is timed once."""
    t0 = time.perf_counter()
    result = fn()
    first = time.perf_counter() - t0
    if first > 0.3:
        return first, result
    samples, result = time_call(fn, repeats, min_sample=0.02)
    return statistics.median(samples), result


def _spikes_of(res) -> Spikes:
    return Spikes(np.asarray(res.spikes.time, float), np.asarray(res.spikes.pair, int),
                        np.asarray(res.spikes.neuron, int))


TAYLOR_BUDGET = 5.0  # seconds a Taylor-path run may take (stiff plants: ~30 ms per spike at 1e6)


def measure(key: str, build, *, with_peers: bool, with_reference: bool, repeats: int, full: bool = False,
            with_taylor: bool = True) -> dict:
    plant, pairs, x0, t_final = build()
    A, B, C = plant.A, plant.B, plant.C
    row = {"plant": key, "n": plant.nstates, "spread": _stiffness(plant)}
    # The first run of a plant also decomposes it (the modal basis is kept for its later runs).
    t0 = time.perf_counter()
    ns.simulate(plant, pairs, 1e-9 * t_final, x0)
    row["setup"] = time.perf_counter() - t0
    t_ns, res = _median_time(lambda: ns.simulate(plant, pairs, t_final, x0), repeats)
    got = _spikes_of(res)
    row["spikes"] = len(got)
    row["ns"] = t_ns / max(len(got), 1)
    sim = ns.Simulator(plant, pairs, t_final, x0)
    sim.advance_to(t_final)
    row["flow"] = sim.flow
    row["steps"] = sim.steps / max(len(got), 1)
    if with_taylor and row["flow"] == "modal":
        # The Taylor path on the same plant, where it finishes in reasonable time.
        # Its steps obey h ||A||_inf <= 1; about 0.3 us a step at n = 4, growing like n^2.
        steps = np.abs(A).sum(axis=1).max() * t_final + 5 * len(got)
        if steps * 2e-8 * max(16.0, plant.nstates ** 2 / 16) <= TAYLOR_BUDGET:
            t_tay, res_t = _median_time(lambda: ns.simulate(plant, pairs, t_final, x0, flow="taylor"), repeats)
            row["taylor"] = t_tay / max(len(res_t.spikes), 1)
    stiff = row["spread"] > 1e3
    row["method"] = "Radau" if stiff else "DOP853"
    dpairs = _pairs_as_dicts(pairs)
    scipy_spikes = None
    if with_peers and (plant.nstates <= MAX_PEER_STATES or full):
        loop = ClosedLoop(A, B, C, dpairs)
        t_sp, scipy_spikes = _median_time(
            lambda: simulate_solve_ivp(A, B, C, dpairs, x0, t_final, method=row["method"], rtol=RTOL,
                                             loop=loop), 3 if repeats > 1 else 1)
        row["scipy"] = t_sp / max(len(scipy_spikes), 1)
        row["scipy_spikes"] = len(scipy_spikes)
    if with_reference and len(got) > 0 and plant.nstates <= max(REFERENCE_MAX_STATES, MODAL_REFERENCE_MAX_STATES):
        k = min(REFERENCE_SPIKES, len(got))
        horizon = got.time[k - 1] if k == len(got) else 0.5 * (got.time[k - 1] + got.time[k])
        M = max(np.abs(A).sum(axis=1).max(), max(p.mu[0] + np.abs(C[p.output]).sum() for p in pairs))
        rows = None
        if plant.nstates <= REFERENCE_MAX_STATES and M * horizon / 0.25 <= REFERENCE_BUDGET:
            rows = load_reference()(A, B, C, dpairs, x0, horizon)
            row["ref"] = "grid"
        else:
            args = (A.tolist(), B.tolist(), C.tolist(), dpairs, list(map(float, x0)), horizon)
            try:
                rows = load_modal_reference()(*args)
                row["ref"] = "modal"
            except ValueError:  # defective or ill-conditioned: the block oracle takes Jordan blocks
                try:
                    rows = load_block_reference()(*args)
                    row["ref"] = "block"
                except ValueError:  # clusters it cannot decouple at its precision
                    rows = None
        if rows is not None:
            ref = Spikes.from_list([(float(t), int(p), int(l)) for t, p, l in rows])
            c = compare(ref, got.until(horizon))
            row["ns_err"] = c.max_error if c.sequence_ok else math.inf
            if scipy_spikes is not None:
                c = compare(ref, scipy_spikes.until(horizon))
                row["scipy_err"] = c.max_error if c.sequence_ok else math.inf
    return row


def rows_to_run(quick: bool) -> list:
    if quick:
        return [("dc_motor", plants.dc_motor), ("stiff_1e2", lambda: plants.stiff(1e2)),
                ("random n=8", lambda: plants.random_stable(8))]
    rows = [(k, f) for k, f in plants.GALLERY.items() if not k.startswith("stiff_")]
    rows += [(f"random n={n}", (lambda n=n: plants.random_stable(n))) for n in (2, 4, 8, 16, 32, 64, 128, 256)]
    rows += [(f"stiff {s:.0e}", (lambda s=s: plants.stiff(s))) for s in (1e2, 1e3, 1e4, 1e5, 1e6)]
    rows += list(plants.PUBLISHED.items())  # the published benchmark plants
    rows += list(plants.STRUCTURED.items())  # Jordan blocks and a near-defective pair
    return rows


def setup_cost(sizes, repeats: int) -> list:
    """The one-off set-up of a plant (the first ``ns.simulate`` of a new ``ns.Plant``, to a
    horizon of no spike: the decomposition, the flow, the call) against ``numpy.linalg.eig``
    of its A, interleaved so that load falls on both alike: medians in seconds."""
    rows = []
    for n in sizes:
        plant, pairs, x0, _ = plants.random_stable(n)
        A, B, C = plant.A, plant.B, plant.C
        eig, first = [], []
        for _ in range(repeats if n <= 256 else max(3, repeats // 3)):
            t0 = time.perf_counter()
            np.linalg.eig(A)
            eig.append(time.perf_counter() - t0)
            fresh = ns.Plant(A.copy(), B, C)
            t0 = time.perf_counter()
            res = ns.simulate(fresh, pairs, 1e-9, x0)
            first.append(time.perf_counter() - t0)
        rows.append({"n": n, "eig": statistics.median(eig), "setup": statistics.median(first), "flow": res.flow})
        print(f"  set-up n={n}: {_fmt_time(rows[-1]['setup'])}", file=sys.stderr, flush=True)
    return rows


def setup_table(rows: list) -> str:
    lines = ["| n | flow | numpy.linalg.eig | first ns.simulate (set-up) | ratio |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['flow']} | {_fmt_time(r['eig'])} | {_fmt_time(r['setup'])} | "
                     f"{r['setup'] / r['eig']:.2f}x |")
    return "\n".join(lines)


def _fmt_time(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "-"
    for unit, f in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if s >= f:
            return f"{s / f:.3g} {unit}"
    return f"{s * 1e9:.3g} ns"


def _fmt_err(e: float | None) -> str:
    if e is None:
        return "-"
    return "WRONG SPIKES" if not math.isfinite(e) else f"{e:.1e}"


def table(rows: list) -> str:
    head = ("| plant | n | spread | spikes | flow | steps /spike | neurospike /spike | taylor /spike | setup | err | "
            "scipy | scipy /spike | err | ratio |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        ratio = r["scipy"] / r["ns"] if "scipy" in r else None
        taylor = _fmt_time(r["ns"]) if r["flow"] == "taylor" else _fmt_time(r.get("taylor"))
        lines.append(f"| {r['plant']} | {r['n']} | {r['spread']:.0e} | {r['spikes']} | {r['flow']} | "
                     f"{r['steps']:.3g} | {_fmt_time(r['ns'])} | {taylor} | {_fmt_time(r['setup'])} | "
                     f"{_fmt_err(r.get('ns_err'))} | {r['method']} | {_fmt_time(r.get('scipy'))} | "
                     f"{_fmt_err(r.get('scipy_err'))} | {'-' if ratio is None else f'{ratio:.3g}x'} |")
    return "\n".join(lines)


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke run: three small plants")
    ap.add_argument("--no-peers", action="store_true", help="neurospike only")
    ap.add_argument("--no-reference", action="store_true", help="skip the mpmath comparison")
    ap.add_argument("--full", action="store_true", help=f"scipy also beyond n = {MAX_PEER_STATES}")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    ok = True
    for key, build in rows_to_run(args.quick):
        r = measure(key, build, with_peers=not args.no_peers, with_reference=not args.no_reference,
                    repeats=3 if args.quick else 7, full=args.full)
        rows.append(r)
        if r.get("ns_err", 0.0) > 1e-12:
            ok = False
        print(f"  {key}: {_fmt_time(r['ns'])}/spike", file=sys.stderr, flush=True)
    setup = setup_cost((32, 64) if args.quick else (32, 64, 128, 256, 1000), 3 if args.quick else 9)
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",)
    print(table(rows))
    print()
    print(setup_table(setup))
    print(f"\nrtol {RTOL:g}; errors: max |t - t_ref| over the first {REFERENCE_SPIKES} spikes against the "
          f"mpmath references (the grid oracle where affordable, else the modal one, or the block one for a "
          f"defective plant, up to n = {MODAL_REFERENCE_MAX_STATES}); load average {' '.join(f'{v:.2f}' for v in load)}; {time.perf_counter() - t0:.0f} s")
    if not ok:
        print("CORRECTNESS FAILURE: neurospike differs from the reference by more than 1e-12")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
