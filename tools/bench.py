"""Engine throughput: spikes per second on the paper's scalar example and on a 4-state plant
with 2 neuron pairs (events per second), median of several runs, single thread.

    python tools/bench.py [--spikes 1000000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import neurospike as ns


def paper():
    return ns.Plant([[1.0]], [[1.0]], [[1.0]]), [ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)], [20.0]


def four_state():
    # Two unstable real modes, each held by one pair, coupled through a lightly damped
    # oscillator that both outputs see: outputs change sign during flows.
    A = np.array([[0.5, 0.0, 0.0, 0.1],
                  [1.0, -0.5, 3.0, 0.0],
                  [0.0, -3.0, -0.5, 0.0],
                  [0.0, 0.0, 0.2, 0.3]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    C = np.array([[1.0, 0.4, 0.0, 0.0], [0.0, 0.0, 0.4, 1.0]])
    pairs = [ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.05, output=0, input=0),
             ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.05, output=1, input=1)]
    return ns.Plant(A, B, C), pairs, [2.0, 0.0, 0.0, -1.0]


def run(problem, spikes: int, record: bool):
    plant, pairs, x0 = problem()
    t0 = time.perf_counter()
    res = ns.simulate(plant, pairs, t_final=1e12, initial_state=x0, max_jumps=spikes,
                      record_events=record)
    dt = time.perf_counter() - t0
    n = res.metrics["spikes"]
    return n / dt, n, res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spikes", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"{'problem':<28}{'record':>8}{'spikes':>10}{'median spikes/s':>18}{'min':>12}{'max':>12}")
    for name, problem in (("paper scalar (n=1, K=1)", paper), ("4-state MIMO (n=4, K=2)", four_state)):
        for record in (False, True):
            rates = []
            for _ in range(args.repeat):
                rate, n, res = run(problem, args.spikes, record)
                rates.append(rate)
            print(f"{name:<28}{str(record):>8}{n:>10}{statistics.median(rates):>18.3e}{min(rates):>12.3e}{max(rates):>12.3e}")
            if record is False:
                print(f"{'':<28}  reached t = {res.t_end:.6g}, termination {res.termination.name}")


if __name__ == "__main__":
    main()
