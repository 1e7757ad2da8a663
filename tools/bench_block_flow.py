#!/usr/bin/env python3
"""Cost of a spike on the block flow against the Taylor flow (and the modal flow where it
applies), side by side in one run: steps per spike (exact counts) and time per spike (median
of interleaved repeats, so that load on the machine falls on every method alike).

Plants: the double integrator behind an actuator pole (a Jordan block: no modal path) or a
double pole (a fast Jordan block, folded once it has decayed), the
near-defective pair -1, -1 - 3e-4 behind a fast pole (the modal path exact to cond(V) ulps
only), the spring chain behind -1e6 and tools/plants.py's stiff_1e6 (diagonalisable: the
modal path's home), and the published plants with Jordan blocks (vehicle platoon, spacecraft
rendezvous). Each run stops at ``--spikes`` spikes or its horizon.

``python tools/bench_block_flow.py`` (``--repeats 5``, ``--spikes 40``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import neurospike as ns

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plants  # noqa: E402

CASES = {
    **plants.STRUCTURED,
    "stiff_1e6 (gallery)": plants.GALLERY["stiff_1e6"],
    "vehicle platoon": plants.PUBLISHED["vehicle_platoon"],
    "spacecraft rendezvous": plants.PUBLISHED["spacecraft_rendezvous"],
}


def run(case, flow: str, spikes: int):
    """One run: (steps, spikes, seconds), or None where the method refuses the plant."""
    plant, pairs, x0, t_final = case
    try:
        sim = ns.Simulator(plant, pairs, t_final, x0, flow=flow, max_jumps=spikes)
    except ValueError:
        return None
    t0 = time.perf_counter()
    sim.advance_to(t_final)
    return sim.steps, sim.jumps, time.perf_counter() - t0


def _us(t: float) -> str:
    return f"{t * 1e6:.3g} us"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--spikes", type=int, default=40, help="spikes per run (fewer if the horizon ends first)")
    args = p.parse_args()
    flows = ("taylor", "modal", "block")
    print(f"| plant | auto | {' | '.join(f'{f} steps/spike' for f in flows)} | "
          f"{' | '.join(f'{f} time/spike' for f in flows)} | taylor / block |")
    print("|" + "---|" * (3 + 2 * len(flows)))
    for name, make in CASES.items():
        case = make()
        plant, pairs, x0, t_final = case
        auto = ns.Simulator(plant, pairs, t_final, x0).flow
        # A Taylor run behind -1e6 takes ~1e4 steps per spike: fewer spikes keep it short.
        counts = {f: (min(args.spikes, 6) if f == "taylor" and "1e6" in name else args.spikes) for f in flows}
        times: dict[str, list[float]] = {f: [] for f in flows}
        steps: dict[str, float | None] = {}
        for _ in range(args.repeats):
            for f in flows:
                r = run(case, f, counts[f])
                if r is None:
                    steps[f] = None
                    continue
                s, j, t = r
                steps[f] = s / max(j, 1)
                times[f].append(t / max(j, 1))
        med = {f: statistics.median(times[f]) if times[f] else None for f in flows}
        cells_s = [f"{steps[f]:.3g}" if steps[f] is not None else "-" for f in flows]
        cells_t = [_us(med[f]) if med[f] is not None else "-" for f in flows]
        ratio = f"{med['taylor'] / med['block']:.3g}x" if med["taylor"] and med["block"] else "-"
        print(f"| {name} | {auto} | {' | '.join(cells_s)} | {' | '.join(cells_t)} | {ratio} |", flush=True)
    print(f"\nmedians of {args.repeats} interleaved repeats; numpy {np.__version__}")


if __name__ == "__main__":
    main()
