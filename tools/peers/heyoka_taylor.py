"""Peer: heyoka, a Taylor integrator compiled by LLVM, with event location on every step.

heyoka (PyPI ``heyoka``, F. Biscani and D. Izzo) builds the Taylor coefficients of the flow by
automatic differentiation, compiles them to machine code at construction, and locates an event
as a root of the event function's Taylor polynomial on each step (polynomial root isolation), so
no crossing inside a step is missed. Its time is kept in double length.

The closed loop is written as a careful user would, with the hybrid semantics of neurospike:

* one terminal event per neuron, ``xi_j - delta_j`` crossing upwards;
* two terminal events per watched output, ``y_o`` crossing downwards and upwards: between
  them the right-hand side is the smooth linear field of the current sign pattern, selected
  by one runtime parameter per output (``par[o]`` = 1 while y_o > 0), so that no step
  integrates across the kink of max(0, y) and the integrator is compiled only once;
* after a threshold event every neuron at its threshold (within tol * delta) fires, in pair
  order (the contract's simultaneity rule), the jumps are applied to the state and the
  integration restarts from there; after a sign event the parameter of that output is set.
"""

from __future__ import annotations

import numpy as np

from .problems import ClosedLoop, Spikes


def _linear(coefficients: np.ndarray, variables: list):
    """sum_j c_j v_j over the nonzero coefficients, as a heyoka expression."""
    terms = [float(c) * v for c, v in zip(coefficients, variables) if c != 0.0]
    if not terms:
        return 0.0 * variables[0]
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


class HeyokaLoop:
    """The closed loop as one compiled heyoka integrator at tolerance ``tol``.

    Building it compiles the flow and the event functions (a fraction of a second to a few
    seconds); a user builds it once per model, so the benchmark does so outside the timed calls.
    """

    def __init__(self, A, B, C, pairs, *, tol: float = 1e-15, loop: ClosedLoop | None = None):
        import heyoka as hy

        self.loop = loop or ClosedLoop(A, B, C, pairs)
        lp = self.loop
        self.tol = float(tol)
        n, K = lp.n, lp.K
        z = list(hy.make_vars(*[f"z{i}" for i in range(lp.nz)]))
        x = z[:n]
        y = [_linear(row, x) for row in lp.C]
        eqs = [(x[i], _linear(lp.A[i], x)) for i in range(n)]
        for k in range(K):
            o = int(lp.out[k])
            s = hy.par[o]  # 1 while y_o > 0, else 0
            eqs.append((z[n + 2 * k], -float(lp.mu[2 * k]) * z[n + 2 * k] + s * y[o]))
            eqs.append((z[n + 2 * k + 1], -float(lp.mu[2 * k + 1]) * z[n + 2 * k + 1] - (1.0 - s) * y[o]))
        events = [hy.t_event(z[n + j] - float(lp.delta[j]), direction=hy.event_direction.positive)
                  for j in range(2 * K)]
        self._sign_event = {}  # event index -> (output, side after the crossing)
        for o in lp.watched:
            for side, direction in ((False, hy.event_direction.negative), (True, hy.event_direction.positive)):
                self._sign_event[len(events)] = (int(o), side)
                events.append(hy.t_event(y[int(o)], direction=direction))
        self.ta = hy.taylor_adaptive(eqs, np.zeros(lp.nz), pars=np.zeros(lp.C.shape[0]), tol=self.tol,
                                     t_events=events)
        self._time_limit = hy.taylor_outcome.time_limit
        self._success = hy.taylor_outcome.success

    def simulate(self, x0, t_end: float, *, xi0=None, max_restarts: int = 10**6) -> Spikes:
        lp, ta = self.loop, self.ta
        n, K = lp.n, lp.K
        z = lp.initial(x0, xi0)
        spikes: list = []
        at_threshold = z[n:] >= lp.delta
        if at_threshold.any():
            lp.fire(0.0, z, at_threshold, spikes)
        positive = list(lp.sign_pattern(z))
        ta.time = 0.0
        ta.state[:] = z
        ta.pars[:] = np.array(positive, dtype=float)
        ta.reset_cooldowns()
        fire_tol = self.tol * lp.delta
        for _ in range(max_restarts):
            outcome = ta.propagate_until(float(t_end))[0]
            if outcome == self._time_limit or outcome == self._success:
                break
            code = int(outcome)
            if code >= 0 or code < -(1 << 31):
                raise RuntimeError(f"heyoka stopped at t={ta.time} with {outcome!r}")
            j = -code - 1  # a terminal event without callback stops with outcome -(index + 1)
            if j < 2 * K:
                t = float(ta.time)
                z = np.array(ta.state)
                firing = z[n:] >= lp.delta - fire_tol
                firing[j] = True
                lp.fire(t, z, firing, spikes)
                ta.state[:] = z
                positive = list(lp.sign_pattern(z))
            else:
                o, side = self._sign_event[j]
                positive[o] = side
            ta.pars[:] = np.array(positive, dtype=float)
        else:
            raise RuntimeError(f"heyoka (tol={self.tol:g}): more than {max_restarts} restarts")
        return Spikes.from_list(spikes)


def simulate_heyoka(A, B, C, pairs, x0, t_end, *, tol: float = 1e-15, xi0=None,
                    integrator: HeyokaLoop | None = None) -> Spikes:
    """Event-driven simulation with heyoka (builds the integrator unless one is given)."""
    integrator = integrator or HeyokaLoop(A, B, C, pairs, tol=tol)
    return integrator.simulate(x0, t_end, xi0=xi0)
