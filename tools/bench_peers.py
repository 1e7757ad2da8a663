#!/usr/bin/env python3
"""Work-precision benchmark of neurospike against the tools a user would otherwise pick.

Every tool simulates the same closed loops (the paper's hybrid system: a linear plant driven by
pairs of leaky integrate-and-fire neurons) over the same horizon (the first few hundred spikes);
its spike times are compared with an mpmath reference computed at run time
(``tests/python/reference.py``, 40 significant digits). The problems, the peers, the comparison
and the report live in the package ``tools/peers/``; this is its driver. Tools:

* ``neurospike``  -- ``ns.simulate``.
* ``heyoka``      -- Taylor integrator compiled by LLVM, event location by polynomial root
  isolation on each step, at several tolerances (``peers/heyoka_taylor.py``).
* ``solve_ivp``   -- scipy's RK45, DOP853 and LSODA with terminal events for every threshold
  and every watched output's sign switch, restarted after each event (``peers/scipy_ivp.py``).
* ``Euler`` / ``RK4`` -- clock-driven fixed-step loops, computed vectorised with the per-step
  loop's grid values (``peers/fixed_step.py``).

heyoka and solve_ivp run with the hybrid semantics of neurospike: between two events the field
is the smooth linear one of the current sign pattern of the outputs (max(0, y) resolved), the
jumps of every neuron at its threshold are applied in pair order and the integration restarts.

Brian2 (the clock-driven spiking simulator on PyPI) is not included: its last release for this
Python (2.9.0 for 3.11; 2.10+ needs Python >= 3.12) does not import with numpy 2
(``numpy.ndarray.ptp`` is gone). Where it runs it would express the loop only as a clock-driven
scheme (threshold tested on the grid) -- the method of the Euler/RK4 loops.

Run ``python tools/bench_peers.py`` (full, < 10 min on 2 cores) or ``--quick`` (smoke mode for
CI, < 60 s, asserts correctness only). heyoka is optional here (``--no-heyoka``, or reported as
missing when it is not installed); the smoke test requires it.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the peers package beside this driver

from peers.comparison import (Row, Setting, call_overhead_note, compare, fmt_time, loop_cost_note,  # noqa: E402
                              settings, time_call, why_insane)
from peers.fixed_step import validate_vectorisation  # noqa: E402
from peers.oracle import Reference, compute_reference, load_reference  # noqa: E402
from peers.problems import PROBLEMS, Problem, Spikes  # noqa: E402
from peers.report import METHOD_NOTE, check_targets, markdown_table, save_figure  # noqa: E402

DEFAULT_FIGURE = Path(__file__).resolve().parent / "out" / "work_precision.png"


def _row(problem: Problem, s: Setting, samples: list, got: Spikes, ref: Reference) -> Row:
    seconds = statistics.median(samples)
    cmp = compare(ref.spikes, got.until(ref.horizon))
    row = Row(problem.key, s.tool, s.label, s.param, seconds, seconds / len(ref.spikes), cmp)
    print(f"  {problem.key:10s} {s.tool:10s} {s.label:11s} {fmt_time(row.per_spike):>10s}/spike  "
          f"err {cmp.max_error:9.2e}  missed {cmp.missed:3d} extra {cmp.extra:3d}  "
          f"seq {'ok' if cmp.sequence_ok else 'WRONG'}  ({len(samples)} samples)", flush=True)
    return row


def run(quick: bool, figure: Path | None, markdown: Path | None, repeats: int, step_budget: float,
        with_neurospike: bool = True, with_heyoka: bool = True) -> int:
    reference_spikes = load_reference()
    refs = {}
    for problem in PROBLEMS:
        n = problem.n_compare_quick if quick else problem.n_compare
        refs[problem.key] = compute_reference(problem, n, reference_spikes)
        r = refs[problem.key]
        print(f"reference {problem.key}: {len(r.spikes)} spikes on [0, {r.horizon:.6g}] in {r.seconds:.1f} s",
              flush=True)
    horizons = {k: r.horizon for k, r in refs.items()}
    if quick:
        for problem in PROBLEMS:
            validate_vectorisation(problem, min(horizons[problem.key], 2.0))
    if with_heyoka and importlib.util.find_spec("heyoka") is None:
        print("heyoka is not installed (pip install heyoka): left out")
        with_heyoka = False
    all_settings = settings(quick, horizons, step_budget, with_heyoka=with_heyoka)
    builds = [f"{p.key} {s.label} {s.build_seconds:.2f} s" for p in PROBLEMS for s in all_settings[p.key]
              if s.tool == "heyoka"]
    if builds:
        print("heyoka integrators compiled (untimed): " + "; ".join(builds), flush=True)
    skipped = {}
    failures: list[str] = []
    rows: list[Row] = []
    for problem in PROBLEMS:
        ref = refs[problem.key]
        T = ref.horizon
        done = {(s.tool, s.label) for s in all_settings[problem.key]}
        skipped[problem.key] = [f"{n} dt={dt:.0e}" for n in ("Euler", "RK4")
                                for dt in ([1e-3, 1e-4] if quick else [10.0**-e for e in range(2, 7)])
                                if (n, f"dt={dt:.0e}") not in done]
        first_row = len(rows)
        ns_setting = all_settings[problem.key][0] if with_neurospike else None
        if ns_setting is not None:
            # neurospike is timed before and after the peers of the problem and the samples
            # pooled, so that a change of load on the shared machine hits both sides alike.
            ns_samples, ns_got = time_call(lambda: ns_setting.run(problem, T), repeats)
        for s in all_settings[problem.key][1:]:
            samples, got = time_call(lambda: s.run(problem, T), repeats)
            rows.append(_row(problem, s, samples, got, ref))
            why = why_insane(s.tool, s.param, got.until(T), ref, len(problem.pairs))
            if why:
                failures.append(f"{s.tool} {s.label} on {problem.key}: {why}")
        if ns_setting is not None:
            more, _ = time_call(lambda: ns_setting.run(problem, T), repeats)
            rows.insert(first_row, _row(problem, ns_setting, ns_samples + more, ns_got, ref))
    loop_note = "" if quick else loop_cost_note()
    if with_neurospike:
        loop_note = (loop_note + " " + call_overhead_note(rows)).strip()
    print(loop_note)
    header = (f"Measured with `tools/bench_peers.py{' --quick' if quick else ''}` on {os.cpu_count()} cores "
              f"({time.strftime('%Y-%m-%d')}). " + METHOD_NOTE)
    table = markdown_table(rows, refs, skipped, header + (" " + loop_note if loop_note else ""))
    print()
    print(table)
    if with_neurospike:
        for r in rows:
            if r.tool == "neurospike" and not (r.cmp.sequence_ok and r.cmp.max_error <= 1e-12):
                failures.append(f"neurospike on {r.problem}: error {r.cmp.max_error:.2e}, missed {r.cmp.missed}, "
                                f"extra {r.cmp.extra} (--quick requires 1e-12; over long horizons the loop's "
                                f"sensitivity amplifies float64 rounding past that)")
    targets = check_targets(rows) if with_neurospike else []
    print()
    for ok, text in targets:
        print(("PASS " if ok else "FAIL ") + text + (" [--quick: short horizon, not asserted]" if quick else ""))
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        body = ["| check | |", "|---|---|"] + [f"| {t} | {'PASS' if ok else 'FAIL'} |" for ok, t in targets]
        markdown.write_text(table + "\n" + "\n".join(body) + "\n", encoding="utf-8")
        print(f"markdown table written to {markdown}")
    if figure is not None:
        save_figure(rows, refs, figure, " (--quick)" if quick else "")
        print(f"figure written to {figure}")
    if quick:
        for f in failures:
            print("CORRECTNESS FAILURE: " + f)
        return 1 if failures else 0
    for f in failures:
        print("note: " + f)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke mode (< 60 s): few spikes and settings; asserts correctness only")
    parser.add_argument("--figure", type=Path, default=DEFAULT_FIGURE, help="work-precision PNG (default %(default)s)")
    parser.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    parser.add_argument("--markdown", type=Path, default=None, help="also write the markdown table to FILE")
    parser.add_argument("--repeats", type=int, default=None, help="timing samples per setting (median); default 5, "
                        "3 with --quick")
    parser.add_argument("--step-budget", type=float, default=2e7,
                        help="skip fixed-step settings needing more steps than this (default %(default)g)")
    parser.add_argument("--no-heyoka", action="store_true", help="leave heyoka out")
    parser.add_argument("--no-neurospike", action="store_true", help=argparse.SUPPRESS)  # peers only (development)
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    return run(args.quick, None if args.no_figure else args.figure, args.markdown, repeats, args.step_budget,
               with_neurospike=not args.no_neurospike,
               with_heyoka=not args.no_heyoka)


if __name__ == "__main__":
    sys.exit(main())
