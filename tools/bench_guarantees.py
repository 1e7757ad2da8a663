"""The practical bound on random plants: violations, tightness, cost; with and without signals.

    python tools/bench_guarantees.py [--plants 200] [--seed 2025] [--signals | --no-signals] [--json OUT]

Each plant is built around a Hurwitz analogue loop (A = A_cl + B K C with K from random pairs,
a quarter of them asymmetric), started at |x0|_inf = 50, run until 1.2 x its settling time
(at most 300 s) and checked against its bound on the whole arc (``PracticalBound.check``:
exact samples and a proved sup between them). With ``--signals`` every run also has a random
piecewise-linear disturbance through a random E and measurement noise on every output, and the
bound is computed for their sups. Reported: violations (must be 0), runs the check could not
decide, the worst transient ratio (proved and sampled), and bound / observed after settling:
median and 90th percentile for the open-loop unstable plants (where spiking persists) and for
every plant whose ultimate bound was checked.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import neurospike as ns


def random_loop(rng, signals: bool):
    n, m = int(rng.integers(1, 7)), int(rng.integers(1, 4))
    ni, no = int(rng.integers(1, 4)), int(rng.integers(1, 4))
    B, C = rng.normal(size=(n, ni)), rng.normal(size=(no, n))
    links = [(int(rng.integers(ni)), int(rng.integers(no))) for _ in range(m)]
    g = np.exp(rng.uniform(np.log(0.3), np.log(3.0), size=m))
    K = np.zeros((ni, no))
    for k, (i, o) in enumerate(links):
        K[i, o] += g[k]
    M = rng.normal(size=(n, n)) / np.sqrt(n)
    M -= (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.2, 2.0)) * np.eye(n)
    symmetric = rng.random() < 0.75
    pairs = []
    for k, (i, o) in enumerate(links):
        d = float(rng.uniform(0.02, 0.2))
        if symmetric:
            pairs.append(ns.NeuronPair(alpha=g[k] * d, mu=float(rng.uniform(0, 2)), delta=d, output=o, input=i))
        else:
            dd, e = d * rng.uniform(0.5, 2.0, size=2), float(rng.uniform(-0.15, 0.15))
            pairs.append(ns.NeuronPair(alpha=tuple(g[k] * np.array([1 + e, 1 - e]) * dd),
                                       mu=tuple(rng.uniform(0, 2, size=2)), delta=tuple(dd), output=o, input=i))
    plant = ns.Plant(M + B @ K @ C, B, C)
    x0 = rng.normal(size=n)
    x0 *= 50.0 / np.abs(x0).max()
    sig: dict = {}
    if signals:
        q = int(rng.integers(1, 3))
        amp = float(rng.uniform(0.01, 0.3))
        sig = dict(disturbance=ns.PiecewiseLinear.uniform_random(300.0, float(rng.uniform(0.01, 0.5)), amp, channels=q,
                                                                 seed=int(rng.integers(1 << 30))),
                   disturbance_matrix=rng.normal(size=(n, q)),
                   noise=ns.PiecewiseLinear.uniform_random(300.0, 0.05, 0.3 * amp, channels=no,
                                                           seed=int(rng.integers(1 << 30))))
    return plant, tuple(pairs), x0, sig


def run(plants: int, seed: int, signals: bool) -> dict:
    rng = np.random.default_rng(seed)
    done, skipped, violations, undecided, short = 0, 0, 0, 0, 0
    ratios, sampled, tight, tight_all, t_bound, t_check, rigorous = [], [], [], [], [], [], 0
    missed = []  # multi-state runs: how far below the dense-arc peak the jump sides alone stay
    while done < plants:
        plant, pairs, x0, sig = random_loop(rng, signals)
        t0 = time.perf_counter()
        b = ns.theory.practical_bound(plant, pairs, x0, **sig)
        t_bound.append(time.perf_counter() - t0)
        if not b.covered:
            skipped += 1
            continue
        rigorous += b.rigorous
        t_final = float(min(1.2 * b.settling_time + 10.0 / b.decay_rate, 300.0))
        res = ns.simulate(plant, pairs, t_final, x0, max_jumps=50_000, **sig)
        t0 = time.perf_counter()
        c = b.check(res)
        t_check.append(time.perf_counter() - t0)
        done += 1
        violations += c.violated
        short += not c.ultimate_checked
        undecided += (c.status == "not checked") and c.ultimate_checked
        ratios.append(c.max_transient_ratio)
        sampled.append(c.max_transient_ratio_sampled)
        if c.ultimate_checked and np.isfinite(c.tightness):
            tight_all.append(c.tightness)
            if np.max(np.linalg.eigvals(plant.A).real) > 0:
                tight.append(c.tightness)
        if plant.nstates > 1 and c.ultimate_checked and np.max(c.observed_after) > 0:
            arc = res.hybrid_arc()
            sides = np.abs(arc.states[:, arc.time >= c.settling_time]).max()
            missed.append(1.0 - sides / float(np.max(c.observed_after)))
    t, ta = np.array(tight), np.array(tight_all)
    return {"plants": done, "signals": signals, "not_covered": skipped, "violations": violations,
            "undecided": undecided, "ended_before_settling": short, "rigorous": rigorous,
            "worst_transient_ratio_proved": float(max(ratios)), "worst_transient_ratio_sampled": float(max(sampled)),
            "tightness_unstable_count": int(t.size), "tightness_median": float(np.median(t)),
            "tightness_p90": float(np.percentile(t, 90)), "tightness_max": float(t.max()),
            "tightness_all_count": int(ta.size), "tightness_all_median": float(np.median(ta)),
            "tightness_all_p90": float(np.percentile(ta, 90)),
            "multi_state_runs": len(missed), "jump_sides_miss_over_1pct": int(np.sum(np.array(missed) > 0.01)),
            "jump_sides_miss_max": float(max(missed, default=0.0)),
            "bound_seconds_median": float(np.median(t_bound)), "check_seconds_median": float(np.median(t_check))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plants", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2025)
    ap.add_argument("--signals", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--json", metavar="OUT")
    a = ap.parse_args()
    out = run(a.plants, a.seed, a.signals)
    for k, v in out.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
