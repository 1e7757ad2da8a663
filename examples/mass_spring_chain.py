"""A chain of 10 masses, springs and dampers (n = 20 states), damped by one spiking pair.

Mass i is tied to mass i - 1 (mass 0 to a wall) by a spring k and a damper c; the force acts on
the free end, where a velocity sensor is collocated with it. The pair realises direct velocity
feedback, the classic way to damp a structure: it always removes energy.

    python examples/mass_spring_chain.py [OUTDIR]   # writes mass_spring_chain.rrd and .png
"""

import numpy as np
from scipy.linalg import expm

import neurospike as ns
from _output import out_dir, save

N, k, c, mass = 10, 1.0, 0.05, 1.0
stiffness = 2 * k * np.eye(N) - k * np.eye(N, k=1) - k * np.eye(N, k=-1)
stiffness[-1, -1] = k                              # the last mass has one neighbour
A = np.block([[np.zeros((N, N)), np.eye(N)],
              [-stiffness / mass, -(c / k) * stiffness / mass]])
B = np.zeros((2 * N, 1)); B[-1, 0] = 1 / mass      # force on the last mass
C = np.zeros((1, 2 * N)); C[0, -1] = 1.0           # its velocity
plant = ns.Plant(A, B, C, states=[f"p{i}" for i in range(N)] + [f"v{i}" for i in range(N)],
                 inputs=["force on mass 9"], outputs=["velocity of mass 9"])
x0 = np.concatenate([np.linspace(0.1, 1.0, N), np.zeros(N)])   # the chain pulled out, at rest

pair = ns.NeuronPair(alpha=0.02, mu=0.0, delta=0.02)
res = ns.simulate(plant, [pair], t_final=60.0, initial_state=x0)
free_final = expm(A * 60.0) @ x0                    # the same start without control

if __name__ == "__main__":
    print(res.summary(window_start=30.0))
    save(res, "mass_spring_chain", (30.0, 60.0), out_dir(), states=[N - 1, 2 * N - 1])  # the last mass
