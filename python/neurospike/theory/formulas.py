"""Theorem 1's figures in closed form: Psi, the admissible rho, the guarantee and a design."""

from __future__ import annotations

import math
from typing import Any, Optional, Tuple


from ..errors import InfeasibleDesignError, InvalidInputError, NotApplicableError
from ..validation import finite_real
from .records import Condition, Design, Guarantee, fmt_value, leq

__all__ = ["psi_of_rho", "rho_of_psi", "guarantee", "best_rho", "design", "psi_unit", "sigma_min", "delta_bound",
           "rho_min_of", "check_common"]


def psi_unit(rho: float) -> float:
    # (rho+1)/((rho+1)^2 - 1) with the difference written as rho*(2+rho)
    # to avoid cancellation for small rho.
    return (1.0 + rho) / (rho * (2.0 + rho))


def sigma_min(rho: float) -> float:
    return rho * (2.0 + rho) / (1.0 + rho) ** 2


def delta_bound(a: float, alpha: float, mu: float, rho: float, b: float, c: float) -> float:
    return rho * (c * b * alpha) / (mu + a)


def rho_min_of(a: float, alpha: float, mu: float, delta: float, b: float, c: float) -> float:
    return delta * (mu + a) / (c * b * alpha)


def check_common(a: Any, alpha: Any, mu: Any, delta: Any, b: Any, c: Any) -> Tuple[float, ...]:
    a_ = finite_real(a, "a")
    alpha_ = finite_real(alpha, "alpha")
    mu_ = finite_real(mu, "mu")
    delta_ = finite_real(delta, "delta")
    b_ = finite_real(b, "b")
    c_ = finite_real(c, "c")
    if alpha_ <= 0:
        raise InvalidInputError(f"alpha must be > 0, got {alpha_!r}")
    if delta_ <= 0:
        raise InvalidInputError(f"delta must be > 0, got {delta_!r}")
    if mu_ < 0:
        raise InvalidInputError(f"mu must be >= 0, got {mu_!r}")
    if a_ <= 0:
        raise NotApplicableError(
            f"Theorem 1 requires a > 0 (an unstable scalar plant), got a = {a_!r}; "
            "no guarantee is computed"
        )
    if c_ * b_ <= 0:
        raise NotApplicableError(
            f"Theorem 1 requires c*b > 0 (spikes must push y towards 0), got b = {b_!r}, "
            f"c = {c_!r}; no guarantee is computed"
        )
    return a_, alpha_, mu_, delta_, b_, c_


def psi_of_rho(rho: Any, alpha: Any = 1.0) -> float:
    """Return :math:`\\Psi(\\rho) = \\alpha(\\rho+1)/((\\rho+1)^2-1)`.

    Parameters
    ----------
    rho : float
        In ``(0, 1)``.
    alpha : float, default 1
        Spike amplitude in state units (``|b| alpha`` for a general plant).

    Returns
    -------
    float
        Psi decreases strictly on ``(0, 1)``, from ``+inf`` (rho -> 0) to
        ``2 alpha / 3`` (rho -> 1).

    Raises
    ------
    ValueError
        If ``rho`` is not in ``(0, 1)`` or ``alpha <= 0``.
    """
    rho_ = finite_real(rho, "rho")
    alpha_ = finite_real(alpha, "alpha")
    if not 0.0 < rho_ < 1.0:
        raise InvalidInputError(f"rho must be in (0, 1), got {rho_!r}")
    if alpha_ <= 0:
        raise InvalidInputError(f"alpha must be > 0, got {alpha_!r}")
    return alpha_ * psi_unit(rho_)


def rho_of_psi(psi: Any, alpha: Any = 1.0) -> Optional[float]:
    """Invert :func:`psi_of_rho`: the rho in ``(0, 1)`` with ``Psi(rho) = psi``.

    With :math:`r = \\Psi/\\alpha`, :math:`\\Psi(\\rho) = \\Psi` reads
    :math:`r\\rho^2 + (2r - 1)\\rho - 1 = 0`.  Its positive root is

    .. math:: \\rho = \\frac{1 - 2r + \\sqrt{4r^2 + 1}}{2r}
                    = \\frac{2}{2r - 1 + \\sqrt{4r^2 + 1}} ,

    and it lies in ``(0, 1)`` iff :math:`r > 2/3`.

    Parameters
    ----------
    psi : float
        Desired Psi, > 0.
    alpha : float, default 1
        Spike amplitude in state units.

    Returns
    -------
    float or None
        None if ``psi <= 2 alpha / 3``, since no rho in ``(0, 1)`` gives it.
    """
    psi_ = finite_real(psi, "psi")
    alpha_ = finite_real(alpha, "alpha")
    if alpha_ <= 0:
        raise InvalidInputError(f"alpha must be > 0, got {alpha_!r}")
    if psi_ <= 0:
        raise InvalidInputError(f"psi must be > 0, got {psi_!r}")
    r = psi_ / alpha_
    if r <= 2.0 / 3.0:
        return None
    # second form: no cancellation for large r
    rho = 2.0 / (2.0 * r - 1.0 + math.sqrt(4.0 * r * r + 1.0))
    return rho if 0.0 < rho < 1.0 else None


# ---------------------------------------------------------------------------
# the theorem
# ---------------------------------------------------------------------------


def guarantee(
    a: float,
    alpha: float,
    mu: float,
    delta: float,
    rho: float,
    sigma: Optional[float] = None,
    b: float = 1.0,
    c: float = 1.0,
    *,
    x0: Optional[float] = None,
) -> Guarantee:
    """Evaluate Theorem 1 for concrete parameters.

    Parameters
    ----------
    a : float
        Plant pole, must be > 0.
    alpha : float
        Spike amplitude, > 0.
    mu : float
        Leak, >= 0.
    delta : float
        Firing threshold, > 0.
    rho : float
        Free parameter of the theorem, in ``(0, 1)``.
    sigma : float, optional
        Fraction of Psi covered by the region of attraction.  The default
        (None) is the smallest admissible sigma,
        ``sigma_min = ((rho+1)^2-1)/(rho+1)^2``, which gives the smallest
        region (``sigma_min*Psi = |b| alpha/(1+rho)``) and the fastest rate
        (``gamma = gamma_paper = 0``).  If ``x0`` is given, the default is
        instead the smallest admissible sigma that covers it,
        ``max(sigma_min, |x0|/Psi)``, or ``sigma_min`` if ``|x0| >= Psi``
        (then the ``"region"`` condition fails).  A sigma outside
        ``[sigma_min, 1)`` is not an error: it is reported as a failed
        condition.
    b, c : float, default 1
        Input and output gains, with ``c*b > 0`` (module docstring:
        scaling).
    x0 : float, optional
        Initial state.  If given, the condition ``|x0| <= sigma*Psi`` is
        added and ``x0`` is stored for :meth:`Guarantee.state_bound`.

    Returns
    -------
    Guarantee
        ``.holds`` tells whether the theorem applies.  ``.failed`` lists the
        failing conditions with their margins.

    Raises
    ------
    ValueError
        If an input is not finite, ``alpha <= 0``, ``delta <= 0``,
        ``mu < 0``, or ``rho`` is not in ``(0, 1)``.
    NotApplicableError
        If ``a <= 0`` or ``c*b <= 0``: the theorem says nothing, so no
        guarantee is computed.

    Examples
    --------
    >>> g = guarantee(a=1.0, alpha=0.5, mu=0.5, delta=0.1, rho=0.5)
    >>> round(g.psi, 12)  # 1.5 / 1.25 * alpha
    0.6
    >>> g.holds
    True
    """
    a_, alpha_, mu_, delta_, b_, c_ = check_common(a, alpha, mu, delta, b, c)
    rho_ = finite_real(rho, "rho")
    if not 0.0 < rho_ < 1.0:
        raise InvalidInputError(f"rho must be in (0, 1), got {rho_!r}")
    x0_ = None if x0 is None else finite_real(x0, "x0")

    amp = abs(b_) * alpha_  # spike size in x units
    psi = amp * psi_unit(rho_)
    smin = sigma_min(rho_)
    if sigma is None:
        sigma_ = smin
        if x0_ is not None and abs(x0_) / psi < 1.0:
            sigma_ = max(smin, abs(x0_) / psi)
    else:
        sigma_ = finite_real(sigma, "sigma")
    region = sigma_ * psi
    dbound = delta_bound(a_, alpha_, mu_, rho_, b_, c_)

    radicand = 1.0 - (1.0 - sigma_) * (1.0 + rho_) ** 2
    if radicand < 0 and leq(smin, sigma_):
        radicand = 0.0  # sigma == sigma_min up to rounding: the radicand is 0
    gamma_paper = math.sqrt(radicand) if radicand >= 0 else math.nan
    if region <= amp:
        gamma = 0.0
    else:
        gamma = 1.0 - (1.0 - rho_) * amp / region
    upsilon = abs(c_) * (psi + 2.0 * amp)
    tau = delta_ / upsilon
    rmin = rho_min_of(a_, alpha_, mu_, delta_, b_, c_)
    psi_sup = amp * psi_unit(rmin) if rmin < 1.0 else math.nan

    conds = [
        Condition(
            name="delta",
            holds=leq(delta_, dbound),
            value=delta_,
            bound=dbound,
            margin=dbound - delta_,
            relation="<=",
            description="delta <= rho*c*b*alpha/(mu+a)"
            + (f" (holds iff rho >= {fmt_value(rmin)})"),
        ),
        Condition(
            name="sigma_lower",
            holds=leq(smin, sigma_),
            value=sigma_,
            bound=smin,
            margin=sigma_ - smin,
            relation=">=",
            description="sigma >= ((rho+1)^2-1)/(rho+1)^2",
        ),
        Condition(
            name="sigma_upper",
            holds=sigma_ < 1.0,
            value=sigma_,
            bound=1.0,
            margin=1.0 - sigma_,
            relation="<",
            description="sigma < 1",
        ),
    ]
    if x0_ is not None:
        conds.append(
            Condition(
                name="region",
                holds=leq(abs(x0_), region),
                value=abs(x0_),
                bound=region,
                margin=region - abs(x0_),
                relation="<=",
                description=f"|x0| <= sigma*Psi (Psi = {fmt_value(psi)})",
            )
        )
    return Guarantee(
        a=a_,
        alpha=alpha_,
        mu=mu_,
        delta=delta_,
        rho=rho_,
        sigma=sigma_,
        b=b_,
        c=c_,
        x0=x0_,
        psi=psi,
        region=region,
        delta_bound=dbound,
        sigma_min=smin,
        gamma=gamma,
        gamma_paper=gamma_paper,
        upsilon=upsilon,
        tau=tau,
        ultimate_bound=2.0 * amp,
        rho_min=rmin,
        psi_sup=psi_sup,
        conditions=tuple(conds),
    )


def best_rho(
    a: float, alpha: float, mu: float, delta: float, b: float = 1.0, c: float = 1.0
) -> Optional[float]:
    """Return the rho that maximises the region of attraction.

    Psi decreases in rho (:func:`psi_of_rho`), and the threshold condition
    ``delta <= rho*c*b*alpha/(mu+a)`` reads ``rho >= delta*(mu+a)/(c*b*alpha)``.
    The best rho is therefore the smallest admissible one,
    ``rho* = delta*(mu+a)/(c*b*alpha)``, if it is below 1.  The price is
    the dwell time: ``tau = delta/upsilon`` and ``upsilon = |c|(Psi + 2|b|alpha)``
    grows with Psi, so for a fixed ``delta`` the largest region comes with the
    smallest guaranteed dwell time.

    Parameters
    ----------
    a, alpha, mu, delta : float
        As in :func:`guarantee`.
    b, c : float, default 1
        Input and output gains.

    Returns
    -------
    float or None
        ``rho*``, or None if ``rho* >= 1``, meaning no rho in ``(0, 1)``
        satisfies the theorem.

    Raises
    ------
    ValueError, NotApplicableError
        As in :func:`guarantee`.
    """
    a_, alpha_, mu_, delta_, b_, c_ = check_common(a, alpha, mu, delta, b, c)
    rho = rho_min_of(a_, alpha_, mu_, delta_, b_, c_)
    return rho if rho < 1.0 else None


# The sigma of design()'s guarantee: its region sigma Psi is then the requested one. Closer
# to 1 would cost rate (gamma grows with sigma) for a region no larger.
DESIGN_SIGMA = 0.99


def design(
    a: float,
    mu: float,
    region: float,
    ultimate_bound: float,
    *,
    b: float = 1.0,
    c: float = 1.0,
) -> Design:
    """Choose ``alpha``, ``rho`` and ``delta`` for a desired region and ultimate bound.

    Follows the paper's "controller design perspective" paragraph:

    1. ``alpha = ultimate_bound / (2|b|)``, so that ``2|b| alpha`` equals the
       requested bound.
    2. ``rho`` solves ``Psi(rho) = region`` (quadratic, :func:`rho_of_psi`).
    3. ``delta = rho*c*b*alpha/(mu+a)``, the largest admissible threshold,
       which also gives the largest guaranteed dwell time.

    The guarantee is evaluated at ``sigma = DESIGN_SIGMA = 0.99`` and ``Psi = region / sigma``,
    so that its region of attraction ``sigma Psi`` is the requested region: every run from
    ``|x0| <= region`` is covered by the returned guarantee itself.

    Feasibility: ``Psi(rho) = |b| alpha (rho+1)/((rho+1)^2-1)`` decreases
    from ``+inf`` to ``2|b|alpha/3`` on ``(0, 1)``, so a rho exists iff
    ``region / sigma > 2|b|alpha/3 = ultimate_bound/3``.  (The paper's "always
    possible" holds only under this restriction.)  Since ``sigma < 1``,
    the theorem covers ``|x0| <= sigma*Psi`` for every ``sigma < 1``, that
    is, every ``|x0| < region``, but not ``|x0| = region`` itself.

    Parameters
    ----------
    a : float
        Plant pole, > 0.
    mu : float
        Leak, >= 0 (given, not designed).
    region : float
        Desired Psi (in x units), > 0.
    ultimate_bound : float
        Desired ultimate bound ``2|b|alpha``, > 0.
    b, c : float, default 1
        Input and output gains, ``c*b > 0``.

    Returns
    -------
    Design

    Raises
    ------
    InfeasibleDesignError
        If ``region <= ultimate_bound/3``.
    ValueError, NotApplicableError
        For invalid inputs, as in :func:`guarantee`.
    """
    region_ = finite_real(region, "region")
    ub = finite_real(ultimate_bound, "ultimate_bound")
    if region_ <= 0:
        raise InvalidInputError(f"region must be > 0, got {region_!r}")
    if ub <= 0:
        raise InvalidInputError(f"ultimate_bound must be > 0, got {ub!r}")
    b_ = finite_real(b, "b")
    if b_ == 0:
        raise NotApplicableError("b = 0: the spikes do not act on the plant; no design exists")
    alpha = ub / (2.0 * abs(b_))
    # validates a, mu, c (delta is a placeholder here)
    a_, alpha_, mu_, _, b_, c_ = check_common(a, alpha, mu, 1.0, b_, c)
    amp = abs(b_) * alpha_
    # The theorem covers |x0| <= sigma Psi with sigma < 1: design Psi = region / DESIGN_SIGMA so
    # that the returned guarantee (at that sigma) covers the whole requested region.
    rho = rho_of_psi(region_ / DESIGN_SIGMA, amp)
    if rho is None:
        raise InfeasibleDesignError(
            f"no rho in (0, 1) gives Psi = region/sigma = {region_ / DESIGN_SIGMA!r} (sigma = {DESIGN_SIGMA}): "
            f"Psi(rho) ranges over (2|b|alpha/3, inf) = ({fmt_value(2.0 * amp / 3.0)}, inf) for alpha = "
            f"ultimate_bound/(2|b|) = {fmt_value(alpha_)}; the region must exceed "
            f"sigma ultimate_bound/3 = {fmt_value(DESIGN_SIGMA * ub / 3.0)}"
        )
    delta = delta_bound(a_, alpha_, mu_, rho, b_, c_)
    # sigma_min(rho) < 3/4 < DESIGN_SIGMA for every rho in (0, 1), so this sigma is admissible.
    g = guarantee(a_, alpha_, mu_, delta, rho, sigma=DESIGN_SIGMA, b=b_, c=c_)
    return Design(alpha=alpha_, rho=rho, delta=delta, psi=g.psi, guarantee=g)
