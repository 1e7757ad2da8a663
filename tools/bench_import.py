"""Start-up cost: `import neurospike`, the first simulation and `neurospike --version`, each in a
fresh interpreter, side by side with an empty interpreter and `import numpy` (medians of
interleaved repeats, so that a machine under load slows every row alike; read the ratios).

    python tools/bench_import.py [--repeat 15]

`import neurospike` loads no numpy and no engine (tests/python/test_import.py checks which
modules it loads); the first `ns.simulate` pays for numpy, the engine and the run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

FIRST_RUN = ("import neurospike as ns; r = ns.simulate(ns.Plant(1.0, 1.0, 1.0), ns.NeuronPair(0.5, 0.5, 0.1), "
             "t_final=20.0, initial_state=[20.0]); assert len(r.spikes) == 84")


def commands() -> dict[str, list[str]]:
    """What is timed: label -> argv (this interpreter; the installed `neurospike` script when it is there)."""
    py = sys.executable
    cmds = {
        "python -c pass": [py, "-c", "pass"],
        "import numpy": [py, "-c", "import numpy"],
        "import neurospike": [py, "-c", "import neurospike"],
        "first ns.simulate (paper)": [py, "-c", FIRST_RUN],
        "neurospike --version": [py, "-m", "neurospike.cli", "--version"],
    }
    script = Path(py).with_name("neurospike")
    if script.exists() and not os.environ.get("PYTHONPATH"):  # the script would not see a PYTHONPATH tree
        cmds["neurospike --version"] = [str(script), "--version"]
    return cmds


def measure(repeat: int) -> dict[str, list[float]]:
    cmds = commands()
    times: dict[str, list[float]] = {k: [] for k in cmds}
    env = dict(os.environ, NEUROSPIKE_NO_PROGRESS="1")
    for _ in range(repeat):
        for label, argv in cmds.items():
            t0 = time.perf_counter()
            subprocess.run(argv, env=env, check=True, capture_output=True)
            times[label].append(time.perf_counter() - t0)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="interleaved repeats of every command (default 15)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    times = measure(args.repeat)
    base = statistics.median(times["python -c pass"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"medians of {args.repeat} interleaved repeats, each in a fresh process (load average {load:.1f}); "
          f"--version as {' '.join(commands()['neurospike --version'][-3:])}")
    print(f"| {'command':28s} | median ms | min ms | x python -c pass |")
    print(f"|{'-' * 30}|----------:|-------:|-----------------:|")
    for label, ts in times.items():
        med = statistics.median(ts)
        print(f"| {label:28s} | {med * 1e3:9.1f} | {min(ts) * 1e3:6.1f} | {med / base:16.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
