"""A pinned-pinned flexible beam, 20 bending modes (n = 40), damped by two spiking pairs.

Modal model: mode i has frequency w_i = i^2 w_1 (w_1 = 2 Hz) and damping ratio 0.5 %, and
shape sin(i pi s) along the beam (s in [0, 1]). Two force actuators with collocated velocity
sensors sit at s = 0.3 and s = 0.7; pair k watches sensor k and drives actuator k. The highest
mode is at 800 Hz, so the loop is stiff: the exact event timing needs no step size for it.

    python examples/flexible_beam.py [OUTDIR]       # writes flexible_beam.rrd and .png
"""

import numpy as np
from scipy.linalg import expm

import neurospike as ns
from _output import out_dir, save

modes, w1, zeta = 20, 2 * np.pi * 2.0, 0.005
w = w1 * np.arange(1, modes + 1) ** 2
positions = [0.3, 0.7]
Phi = np.array([[np.sin(i * np.pi * s) for s in positions] for i in range(1, modes + 1)])
A = np.block([[np.zeros((modes, modes)), np.eye(modes)],
              [-np.diag(w ** 2), -np.diag(2 * zeta * w)]])
B = np.vstack([np.zeros((modes, 2)), Phi])         # forces at the two positions
C = B.T                                            # collocated velocity sensors
plant = ns.Plant(A, B, C, states=[f"q{i}" for i in range(1, modes + 1)] + [f"q{i}'" for i in range(1, modes + 1)],
                 inputs=[f"force at s = {s}" for s in positions], outputs=[f"velocity at s = {s}" for s in positions])
x0 = np.concatenate([np.zeros(modes), Phi[:, 0]])  # a unit hammer blow at s = 0.3

pairs = [ns.NeuronPair(alpha=0.02, mu=0.0, delta=0.002, output=k, input=k) for k in range(2)]
res = ns.simulate(plant, pairs, t_final=5.0, initial_state=x0)
free_final = expm(A * 5.0) @ x0                    # the same start without control

if __name__ == "__main__":
    print(res.summary(window_start=2.5))
    save(res, "flexible_beam", (2.5, 5.0), out_dir(), states=[0, modes])  # mode 1: displacement and rate
