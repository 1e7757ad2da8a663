"""Inverted pendulum on a cart, linearised about upright (n = 4), balanced by spiking neurons.

States: cart position p (m), cart velocity, pole angle theta (rad, 0 = upright), angular rate.
Point-mass pole of mass m on a massless rod of length l, cart of mass M with viscous friction b:

    p'' = (u - b p' - m g theta) / M,     theta'' = ((M + m) g theta - u + b p') / (M l)

An LQR state feedback is turned into neuron pairs with ``ns.design(plant, gain=K, ...)``: every
nonzero gain entry becomes one pair, and negative entries watch a negated copy of the output.
The design comes with a guaranteed ultimate bound, which the run is checked against.

    python examples/cart_pendulum.py [OUTDIR]      # writes cart_pendulum.rrd and .png
"""

import control as ct
import numpy as np

import neurospike as ns
from _output import out_dir, save

M, m, l, b, g = 1.0, 0.1, 0.5, 0.1, 9.81
A = np.array([[0, 1, 0, 0],
              [0, -b / M, -m * g / M, 0],
              [0, 0, 0, 1],
              [0, b / (M * l), (M + m) * g / (M * l), 0]])
B = np.array([[0], [1 / M], [0], [-1 / (M * l)]])
plant = ns.Plant(A, B, np.eye(4))                  # every state measured
K, _, _ = ct.lqr(A, B, np.diag([1.0, 1.0, 10.0, 1.0]), [[1.0]])
x0 = [0.0, 0.0, 0.1, 0.0]                          # pole 0.1 rad (5.7 degrees) off upright

design = ns.design(plant, gain=K, ultimate_bound=0.2, initial_state=x0)
t_final = float(np.ceil(design.bound.settling_time)) + 1.0   # long enough to check the ultimate bound too
res = ns.simulate(design.plant, list(design.pairs), t_final=t_final, initial_state=x0)
check = design.bound.check(res)                    # the run against the guaranteed bounds, on the whole arc

if __name__ == "__main__":
    print(design)
    print(res.summary(window_start=t_final / 2))
    print(check)
    save(res, "cart_pendulum", (t_final / 2, t_final), out_dir())
