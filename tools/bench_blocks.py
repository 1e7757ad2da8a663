#!/usr/bin/env python3
"""One-off set-up cost of the block-diagonal decomposition (``neurospike_cpp.block_decomposition``)
against ``numpy.linalg.eig`` and against today's modal set-up (the first ``ns.simulate`` of a
fresh random plant, which computes the modal basis), side by side in one run, interleaved
repeat by repeat so that load on the machine falls on all three alike; medians.

Plants: ``tools/plants.py``'s ``random_stable(n)`` (A = R / sqrt(n) - 1.2 I). The target is
blocks / eig <= 2 at every n from 32 to 256.

``python tools/bench_blocks.py`` (n = 32 .. 256 and 1000; the modal set-up is skipped above
``--modal-max``, 256 by default), ``--sizes 32 64``, ``--repeats 9``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import neurospike as ns
import neurospike_cpp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plants  # noqa: E402


def _time(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def _rotated(A: np.ndarray, seed: int = 1) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal(A.shape))
    q = q * np.sign(np.diag(r))
    return q @ A @ q.T


def structured(n: int) -> dict:
    """Plants of dimension n whose structure defeats an eigenvector basis, in rotated
    coordinates: one Jordan block (nilpotent), n / 3 double integrators each with an
    actuator pole at -1e6, the lightly damped beam, n / 2 copies of one oscillator."""
    di = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1e6]])
    beam, _, _, _ = plants.flexible_beam(n // 2)
    return {
        "nilpotent Jordan block": _rotated(np.eye(n, k=1)),
        "double integrators + actuators -1e6": _rotated(np.kron(np.eye(n // 3), di)),
        "flexible beam": _rotated(np.asarray(beam.A)),
        "repeated oscillator": _rotated(np.kron(np.eye(n // 2), [[-0.1, 2.0], [-2.0, -0.1]])),
    }


def measure(n: int, repeats: int, with_modal: bool, A: np.ndarray | None = None) -> dict:
    plant, pairs, x0, t_final = plants.random_stable(n)
    if A is not None:  # a structured plant: the random one only lends its B, C and neurons
        plant = ns.Plant(A, plant.B[: A.shape[0]], plant.C[:, : A.shape[0]])
    A = np.ascontiguousarray(plant.A)
    te, tb, tm = [], [], []
    d = None
    for _ in range(repeats):
        te.append(_time(lambda: np.linalg.eig(A)))
        tb.append(_time(lambda: neurospike_cpp.block_decomposition(A)))
        if with_modal:
            fresh = ns.Plant(A.copy(), plant.B, plant.C)  # a new plant: no basis kept from before
            tm.append(_time(lambda: ns.simulate(fresh, pairs, 1e-9 * t_final, x0)))
    d = neurospike_cpp.block_decomposition(A)
    return {
        "n": n,
        "eig": statistics.median(te),
        "blocks": statistics.median(tb),
        "modal": statistics.median(tm) if tm else float("nan"),
        "nblocks": len(d["blocks"]),
        "largest": max(b["size"] for b in d["blocks"]),
        "info": d["info"],
        "condition": d["condition"],
    }


def _ms(t: float) -> str:
    return "-" if t != t else f"{1e3 * t:.3g} ms"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="*", default=[32, 48, 64, 96, 128, 192, 256, 1000])
    p.add_argument("--repeats", type=int, default=0, help="repeats per size (default: by size)")
    p.add_argument("--modal-max", type=int, default=256, help="largest n at which the modal set-up is timed")
    p.add_argument("--structured", type=int, default=0, help="also the structured plants at this n")
    args = p.parse_args()
    print("| n | numpy.linalg.eig | blocks | blocks / eig | modal set-up | modal / eig | blocks (largest) | cond(X) |")
    print("|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        repeats = args.repeats or (15 if n <= 128 else 7 if n <= 256 else 3)
        r = measure(n, repeats, n <= args.modal_max)
        print(f"| {n} | {_ms(r['eig'])} | {_ms(r['blocks'])} | {r['blocks'] / r['eig']:.2f} | {_ms(r['modal'])} | "
              f"{r['modal'] / r['eig']:.2f} | {r['nblocks']} ({r['largest']}), {r['info']} | {r['condition']:.3g} |",
              flush=True)
    if args.structured:
        n = args.structured
        print(f"\n| plant (n = {n}) | numpy.linalg.eig | blocks | blocks / eig | blocks (largest) | cond(X) |")
        print("|---|---|---|---|---|---|")
        for name, A in structured(n).items():
            r = measure(A.shape[0], args.repeats or 7, False, A)
            print(f"| {name} | {_ms(r['eig'])} | {_ms(r['blocks'])} | {r['blocks'] / r['eig']:.2f} | "
                  f"{r['nblocks']} ({r['largest']}), {r['info']} | {r['condition']:.3g} |", flush=True)


if __name__ == "__main__":
    main()
