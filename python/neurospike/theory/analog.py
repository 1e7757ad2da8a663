r"""The analogue equivalent of a spiking loop: any plant, any number of neuron pairs.

Theorem 1 of the paper covers a scalar plant and one symmetric pair, semi-globally. The change
of coordinates here turns every loop into a linear system driven by bounded inputs, which
gives a *global* practical-stability bound (:mod:`neurospike.theory.bound`) whenever its
analogue closed loop is Hurwitz. This construction is the project's own, not the paper's.

Notation
--------
=======================  =================================  =====================================
idea                     paper                              neurospike
=======================  =================================  =====================================
plant                    x' = A x + B u, y = C x (scalar    the same with any n; ``v``, ``E``:
                         in Theorem 1)                      disturbance; ``w``: noise on y
potentials               xi_1, xi_2 in R_{>=0}              xi_{k,1}, xi_{k,2} for pair k
threshold, amplitude     Delta, alpha (Delta_l, alpha_l in  ``delta``, ``alpha`` per neuron
                         the remark on asymmetric neurons)
leak                     mu (mu_l)                          ``mu`` per neuron
continuous combination   (not in the paper)                 eta = x - sum_k b_k (g_k1 xi_k1
                                                            - g_k2 xi_k2),  g = alpha / Delta
analogue controller      (not in the paper)                 u = -K y, K[i_k, o_k] += gbar_k
=======================  =================================  =====================================

Pair ``k`` watches output ``o_k`` (row ``c_k`` of C) and kicks input ``i_k`` (column ``b_k`` of
B); its neurons ``l = 1, 2`` have gain ``g_{kl} = alpha_{kl} / Delta_{kl}``, leak ``mu_{kl}``.
Stack the potentials as ``xi = (xi_{11}, xi_{12}, xi_{21}, ...)`` (pair-major, 2m entries).

Derivation
----------
1. *eta is continuous across every jump.* ``x = eta + F xi`` with ``F[:, 2k] = g_{k1} b_k``,
   ``F[:, 2k+1] = -g_{k2} b_k``. When neuron (k,1) fires, ``x+ = x - alpha_{k1} b_k`` and
   ``xi_{k1}: Delta_{k1} -> 0``, so ``F xi`` drops by ``g_{k1} Delta_{k1} b_k = alpha_{k1} b_k``
   too; neuron (k,2) likewise with both signs flipped. Potentials of other neurons are unchanged.
2. *Flow.* With a disturbance ``x' = A x + E_d v(t)`` and neurons integrating the measured
   ``yt_k = y_k + w_{o_k}(t)``: ``xi_{k1}' = -mu_{k1} xi_{k1} + yt_k^+``,
   ``xi_{k2}' = -mu_{k2} xi_{k2} + yt_k^-`` and ``g_1 yt^+ - g_2 yt^- = gbar yt + d |yt|`` with
   ``gbar = (g_1 + g_2)/2``, ``d = (g_1 - g_2)/2``. Hence, along flows,

   .. math::

       \eta' = A_{cl}\eta + G_\xi \xi + E r + E_d v - B K w,\quad A_{cl} = A - B K C,
       \quad G_\xi = A_{cl} F + M,\quad r_k = -d_k |\tilde y_k|,

   ``M[:, 2k] = g_{k1} mu_{k1} b_k``, ``M[:, 2k+1] = -g_{k2} mu_{k2} b_k``, ``E = [b_1 ... b_m]``.
   For a symmetric pair (equal gains and leaks; thresholds may differ) ``d = 0`` and the two
   columns of ``G_xi`` are ``+-g (A_cl + mu I) b``, i.e. ``eta' = A_cl eta + G s + ...`` with
   ``s_k = xi_{k1} - xi_{k2}`` and ``G[:, k] = g_k (A_cl + mu_k I) b_k``.
3. *The inputs are bounded.* ``xi' >= -mu xi`` keeps a potential >= 0, and it is reset on
   reaching Delta, so ``0 <= xi_{kl}(t, j) <= Delta_{kl}`` on the whole hybrid arc once the
   potentials that start at or above threshold have fired at t = 0.

The bounds built on this (peak-to-peak gains, small gain for asymmetric pairs, dwell times)
are derived in :mod:`neurospike.theory.bound`.

Relation to the emulation view (symmetric pair k, ``s_k = xi_{k1} - xi_{k2}``): between spikes
``s_k' = y_k - mu_k s_k``; a spike of neuron 1 (2) moves s_k by ``-Delta`` (``+Delta``) and adds
``-alpha`` (``+alpha``) to ``int u_k``. Integrating, ``int_0^t u_k = -g_k int_0^t (y_k - mu_k s_k)
+ g_k (s_k(t) - s_k(0))``: the spike train's integral follows that of the analogue control
``-g_k (y_k - mu_k s_k)`` within ``g_k |s_k(t) - s_k(0)| <= 2 alpha_k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..errors import InvalidInputError
from ..neurons import as_pairs
from ..plant import Plant, as_plant

__all__ = ["AnalogEquivalent", "analog_equivalent"]


@dataclass(frozen=True, eq=False)
class AnalogEquivalent:
    """The spiking loop in the continuous coordinates ``eta = x - F xi`` (module docstring, 1-2).

    Attributes
    ----------
    A_cl : ndarray (n, n)
        ``A - B K C``: the analogue closed loop.
    K : ndarray (ninputs, noutputs)
        Analogue output-feedback gain ``u = -K y`` (``K[i_k, o_k] += gbar_k``).
    gain, sector : ndarray (m,)
        ``gbar_k = (g_k1 + g_k2)/2`` and ``d_k = (g_k1 - g_k2)/2`` (zero for symmetric gains).
    F : ndarray (n, 2m)
        ``x = eta + F xi``.
    G_xi : ndarray (n, 2m)
        Input matrix of the potentials in ``eta' = A_cl eta + G_xi xi + E v``.
    E : ndarray (n, m)
        Input matrix of ``v_k = -d_k |y_k|``.
    C_y : ndarray (m, n)
        Rows ``c_{o_k}``: the output each pair watches.
    delta : ndarray (2m,)
        Thresholds, pair-major like xi.
    system : control.StateSpace
        State eta; inputs ``xi`` (2m) then ``v`` (m); outputs ``x`` (n) then ``y_k`` (m).
    symmetric : bool
        All pairs have equal gains and leaks (thresholds may differ): then ``v = 0``.
    """

    plant: Plant
    pairs: tuple
    A_cl: np.ndarray
    K: np.ndarray
    gain: np.ndarray
    sector: np.ndarray
    F: np.ndarray
    G_xi: np.ndarray
    E: np.ndarray
    C_y: np.ndarray
    delta: np.ndarray
    system: object
    symmetric: bool

    def eta(self, states, potentials) -> np.ndarray:
        """``eta = x - F xi`` for states (n,) or (n, T) and potentials (m, 2) or (m, 2, T)."""
        xi = np.asarray(potentials, dtype=float)
        xi = xi.reshape((2 * len(self.pairs),) + xi.shape[2:])
        return np.asarray(states, dtype=float) - self.F @ xi

    def state(self, eta, potentials) -> np.ndarray:
        """``x = eta + F xi`` (the inverse change of coordinates)."""
        xi = np.asarray(potentials, dtype=float)
        return np.asarray(eta, dtype=float) + self.F @ xi.reshape((2 * len(self.pairs),) + xi.shape[2:])

    @property
    def G(self) -> np.ndarray:
        """``G[:, k] = g_k (A_cl + mu_k I) b_k``: ``eta' = A_cl eta + G s`` (symmetric pairs only)."""
        if not self.symmetric:
            raise InvalidInputError("G (the input matrix of s) exists only for symmetric gains and leaks; use G_xi")
        return self.G_xi[:, 0::2]

    def symmetric_system(self):
        """``eta' = A_cl eta + G s``, outputs x, as a :class:`control.StateSpace` (symmetric pairs)."""
        n = self.A_cl.shape[0]
        import control as ct  # python-control costs a second to import: only where it is used

        return ct.ss(self.A_cl, self.G, np.eye(n), self.F[:, 0::2],
                     inputs=[f"s[{k}]" for k in range(len(self.pairs))], states=[f"eta[{i}]" for i in range(n)],
                     outputs=[f"x[{i}]" for i in range(n)], name="analog_equivalent_s")


def analog_equivalent(plant, pairs) -> AnalogEquivalent:
    """The analogue closed loop of a spiking loop and its change of coordinates.

    Parameters
    ----------
    plant : Plant or control model
    pairs : NeuronPair or sequence of NeuronPair
        Any number, several on one input or output allowed.

    Returns
    -------
    AnalogEquivalent

    Examples
    --------
    >>> import neurospike as ns
    >>> eq = ns.theory.analog_equivalent(ns.Plant([[1.0]], [[1.0]], [[1.0]]),
    ...                                  ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1))
    >>> eq.A_cl.item(), eq.G.item()
    (-4.0, -17.5)
    """
    plant = as_plant(plant)
    pairs = as_pairs(pairs)
    n, m = plant.nstates, len(pairs)
    for k, p in enumerate(pairs):
        if p.output >= plant.noutputs or p.input >= plant.ninputs:
            raise InvalidInputError(f"pairs[{k}] uses output {p.output} / input {p.input}, but the plant has "
                             f"{plant.noutputs} output(s) and {plant.ninputs} input(s)")
    g = np.array([[p.alpha[0] / p.delta[0], p.alpha[1] / p.delta[1]] for p in pairs])
    mu = np.array([p.mu for p in pairs], dtype=float)
    gbar, d = g.mean(axis=1), (g[:, 0] - g[:, 1]) / 2
    Bk = plant.B[:, [p.input for p in pairs]]
    C_y = plant.C[[p.output for p in pairs], :]
    K = np.zeros((plant.ninputs, plant.noutputs))
    for k, p in enumerate(pairs):
        K[p.input, p.output] += gbar[k]
    A_cl = plant.A - plant.B @ K @ plant.C
    F = np.empty((n, 2 * m))
    F[:, 0::2], F[:, 1::2] = Bk * g[:, 0], -Bk * g[:, 1]
    M = np.empty((n, 2 * m))
    M[:, 0::2], M[:, 1::2] = Bk * (g[:, 0] * mu[:, 0]), -Bk * (g[:, 1] * mu[:, 1])
    G_xi = A_cl @ F + M
    symmetric = bool(np.all(g[:, 0] == g[:, 1]) and np.all(mu[:, 0] == mu[:, 1]))
    if symmetric:  # exactly opposite columns, without the rounding of A_cl F + M
        G_xi[:, 1::2] = -G_xi[:, 0::2]
    import control as ct  # (see symmetric_system)

    sysm = ct.ss(A_cl, np.hstack([G_xi, Bk]), np.vstack([np.eye(n), C_y]),
                 np.block([[F, np.zeros((n, m))], [C_y @ F, np.zeros((m, m))]]),
                 inputs=[f"xi[{k},{l}]" for k in range(m) for l in (1, 2)] + [f"v[{k}]" for k in range(m)],
                 outputs=[f"x[{i}]" for i in range(n)] + [f"y[{k}]" for k in range(m)],
                 states=[f"eta[{i}]" for i in range(n)], name="analog_equivalent")
    delta = np.array([p.delta for p in pairs], dtype=float).reshape(-1)
    arrays = [A_cl, K, gbar, d, F, G_xi, Bk, C_y, delta]
    for a in arrays:
        a.setflags(write=False)
    return AnalogEquivalent(plant, pairs, A_cl, K, gbar, d, F, G_xi, Bk, C_y, delta, sysm, symmetric)
