"""Published benchmark plants, each regulated by neuron pairs (n = 4 .. 270).

The plants of ``tools/plants.py`` whose matrices come from their sources (each docstring says
which paper, file and licence): the batch reactor of the event-triggered-control literature,
SLICOT's motor control, building and space-station models, and ARCH-COMP's vehicle platoon,
spacecraft rendezvous, filtered oscillator and powertrain with backlash. Each is started from
its benchmark's initial state and regulated by the pairs designed there (an LQR gain realised
by one pair per input, or output feedback on the space station).

    python examples/published_plants.py [OUTDIR] [NAME ...]   # writes NAME.rrd and NAME.png
"""

import sys
from pathlib import Path

import numpy as np
from scipy.linalg import expm

import neurospike as ns
from _output import out_dir, save

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import plants  # noqa: E402  (the gallery lives with the benchmarks that also run it)

names = [a for a in sys.argv[2:] if a in plants.PUBLISHED] or list(plants.PUBLISHED)
results, free_final = {}, {}
for name in names:
    plant, pairs, x0, t_final = plants.PUBLISHED[name]()
    results[name] = ns.simulate(plant, pairs, t_final, x0, max_jumps=100_000)
    free_final[name] = expm(plant.A * t_final) @ x0     # the same start without control
res = results[names[-1]]

if __name__ == "__main__":
    outdir = out_dir()
    for name, r in results.items():
        print(f"{name}: n = {r.plant.nstates}, {len(r.spikes.time)} spikes, "
              f"max |x(T)| = {np.max(np.abs(r.final_state)):.3g} "
              f"(uncontrolled {np.max(np.abs(free_final[name])):.3g})")
        save(r, name, (0.5 * r.t_end, r.t_end), outdir)
