r"""Theorem 1 of the paper: guarantees, design, and certification of runs.

This module turns the stability theorem for the scalar plant (paper, section
"Main analysis and design") into numbers, checks them against simulations and
explains when they do not apply.  It only uses ``numpy`` and never imports
the compiled engine at module level, so it works without a build.

The theorem (as printed)
------------------------
Plant :math:`\dot x = a x + b u`, :math:`y = c x` with :math:`a > 0` (the
paper takes :math:`b = c = 1`), one symmetric neuron pair with spike amplitude
:math:`\alpha > 0`, leak :math:`\mu \ge 0` and threshold :math:`\Delta > 0`.
Pick :math:`\rho \in (0, 1)` and set

.. math::

    \Psi = \frac{\rho + 1}{(\rho + 1)^2 - 1}\,\alpha, \qquad
    \Delta \le \frac{\rho\alpha}{\mu + a}, \qquad
    \sigma \in \Big[\frac{(\rho+1)^2 - 1}{(\rho+1)^2}, 1\Big).

Then every solution with :math:`|x(0,0)| \le \sigma\Psi` and zero initial
potentials satisfies (i) :math:`|x(t,j)| \le \gamma^j |x(0,0)| + 2\alpha` with
:math:`\gamma = \sqrt{1 - (1-\sigma)(\rho+1)^2}`, and (ii) has dwell time
:math:`\tau = \Delta/(\Psi + 2\alpha)`, i.e. :math:`j - i \le (t-s)/\tau + 1`.

Erratum: the printed rate is not a valid bound
----------------------------------------------
Item (i) with the printed :math:`\gamma` is **false** in general.  The proof
goes from :math:`(e^{aT}\sigma\Psi - \alpha)/(e^{aT}\sigma\Psi)` to
:math:`(e^{aT}\sigma\Psi - \alpha)/(e^{aT}\Psi)`.  Replacing :math:`\sigma\Psi`
by the larger :math:`\Psi` in a denominator makes the right-hand side
*smaller*, so the inequality is invalid for :math:`\sigma < 1`.
Counterexample, checkable by hand: :math:`a = \alpha = 1`, :math:`\mu = 0`,
:math:`\rho = 0.01`, :math:`\Delta = \rho\alpha/(\mu+a) = 0.01`,
:math:`\sigma = 0.7` (admissible, since :math:`\sigma_{min} \approx 0.0197`), and
:math:`x_0 = \sigma\Psi \approx 35.174`.  With :math:`\mu = 0` the potential
is :math:`x_0(e^{aT} - 1)/a`, so the first spike fires when
:math:`x = x_0 + a\Delta` and leaves :math:`x_0 - 0.99 \approx 34.184`.  The
printed bound at :math:`j = 1` is :math:`\gamma x_0 + 2 \approx 31.30`.

This module therefore reports two rates:

* ``Guarantee.gamma_paper``: the printed value, kept for reference.
* ``Guarantee.gamma``: a rate that is proved here and used by default by
  :func:`certify`,

  .. math::

      \gamma = 1 - \frac{(1-\rho)\alpha}{\sigma\Psi}
      \quad\text{if } \sigma\Psi > \alpha, \qquad \gamma = 0 \text{ otherwise.}

Proof sketch (:math:`b = c = 1`).  Let :math:`X_i = |x(t_i, i)|` just after the
:math:`i`-th jump.  Both potentials are zero at :math:`t_i`: they start at
zero, the firing neuron resets, and the other one never charged because
:math:`x` keeps its sign along a flow.  If :math:`X_i > 0`, the active
potential is :math:`X_i(e^{as} - e^{-\mu s})/(\mu + a)`, so the delay
:math:`T` to the next spike satisfies
:math:`e^{aT} - e^{-\mu T} = \Delta(\mu+a)/X_i`.  Since
:math:`e^{-\mu T} \le 1`, this gives
:math:`e^{aT} \le 1 + \Delta(\mu+a)/X_i \le 1 + \rho\alpha/X_i`.  The spike
removes :math:`\alpha` in the direction of :math:`x`, so for
:math:`X_i > \alpha`

.. math::

    X_{i+1} = X_i e^{aT} - \alpha \le X_i - (1-\rho)\alpha
            = \Big(1 - \frac{(1-\rho)\alpha}{X_i}\Big) X_i \le \gamma X_i ,

because :math:`X_i \le X_0 \le \sigma\Psi`, the :math:`X_i` decreasing while they
exceed :math:`\alpha`.  Along that flow,
:math:`|x| \le X_{i+1} + \alpha \le \gamma^i X_0 + 2\alpha`.
If :math:`X_i \le \alpha`, the paper's own argument (which is correct) gives
:math:`|x| \le (1+\rho)\alpha \le 2\alpha` on the flow and
:math:`X_{i+1} \le \alpha`.  Hence :math:`|x(t,j)| \le \gamma^j|x_0| + 2\alpha`.
The rate is tight for one step: with :math:`\mu = 0` and
:math:`\Delta = \rho\alpha/a` the first inequality is an equality.

Correcting only the faulty step of the paper's Lyapunov proof gives
:math:`\gamma_L^2 = (\rho+1)^2 - ((\rho+1)^2 - 1)/\sigma`, which also lies in
:math:`[0, 1)` on the same range of :math:`\sigma`, and
:math:`\gamma \le \gamma_L`.  Item (ii) (the dwell time) is unaffected, since
:math:`|y| \le \Psi + 2\alpha` still holds.  The argument above does not
actually need :math:`|x_0| \le \sigma\Psi`: with
:math:`\Delta(\mu+a) \le \rho\alpha` every state converges, losing at least
:math:`(1-\rho)\alpha` per spike.  This is why the paper's example with
:math:`x_0 = 20` converges even though no choice of :math:`\rho` covers it.
``Guarantee.holds`` still reports only the paper's hypotheses.

Scaling for general b, c
------------------------
Set :math:`z = c x`.  Then :math:`\dot z = a z`, the neurons integrate
:math:`\max(0, \pm y) = \max(0, \pm z)` (unchanged), and a spike of neuron 1
(2) maps :math:`z \mapsto z - cb\alpha` (:math:`z + cb\alpha`).  So
:math:`(z, \xi)` is exactly the :math:`B = C = 1` system with amplitude
:math:`\alpha_z = cb\alpha`, provided :math:`cb > 0`.  If :math:`cb < 0`,
every spike pushes the state away from zero (positive feedback), and
:math:`cb = 0` means there is no feedback at all; neither case is covered.
Applying the theorem to :math:`z` and dividing the bounds by :math:`|c|`
(note that :math:`cb/|c| = |b|`):

==========================  ===============================================
figure                      value for general ``b``, ``c`` (``cb > 0``)
==========================  ===============================================
Psi (x units)               :math:`\frac{\rho+1}{(\rho+1)^2-1}\,|b|\alpha`
region of attraction        :math:`\sigma\Psi`
threshold bound             :math:`\Delta \le \rho\,cb\,\alpha/(\mu+a)`
ultimate bound              :math:`2|b|\alpha`
state bound                 :math:`\gamma^j|x_0| + 2|b|\alpha`
Upsilon (bound on ``|y|``)  :math:`|c|(\Psi + 2|b|\alpha)`
dwell time                  :math:`\tau = \Delta/\Upsilon`
sigma range, gamma          unchanged (dimensionless)
==========================  ===============================================

Negative ``b`` and ``c`` with ``cb > 0`` are therefore accepted.  This is a
literal consequence of the change of variables, one step beyond the paper's
"B, C > 0".

Floating point
--------------
The inequalities ``<=`` in the conditions are compared with a relative
tolerance of ``8`` machine epsilons.  Without it, ``rho = best_rho(...)``
(the smallest admissible rho) could be rejected because of rounding.  The
reported ``margin`` is the exact floating-point difference.
"""


from ..errors import InfeasibleDesignError, NotApplicableError
from .formulas import best_rho, guarantee, psi_of_rho, rho_of_psi
from .plants import guarantee_for
from .records import Certificate, Condition, Design, Empirical, Explanation, Guarantee
from .reports import explain, format_guarantee
from .runs import certify, empirical
from .analog import AnalogEquivalent, analog_equivalent
from .arc_check import BoundCheck
from .bound import PracticalBound, practical_bound
from .gain_design import GainDesign, design, design_from_gain
from .rate import RateBound, rate_bound
from .l1 import l1_norms

__all__ = [
    "NotApplicableError",
    "InfeasibleDesignError",
    "Condition",
    "Guarantee",
    "Design",
    "Explanation",
    "Empirical",
    "Certificate",
    "psi_of_rho",
    "rho_of_psi",
    "guarantee",
    "best_rho",
    "design",
    "guarantee_for",
    "certify",
    "empirical",
    "explain",
    "format_guarantee",
    "AnalogEquivalent",
    "BoundCheck",
    "PracticalBound",
    "GainDesign",
    "analog_equivalent",
    "practical_bound",
    "design_from_gain",
    "RateBound",
    "rate_bound",
    "l1_norms",
]
