"""The records of Theorem 1: conditions, guarantees, designs, measured figures, certificates."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np

from ..errors import InvalidInputError

__all__ = ["Condition", "Guarantee", "Design", "Explanation", "Empirical", "Certificate", "REL_TOL", "fmt_value",
           "leq", "render_guarantee"]

# Relative tolerance of the conditions' "<=" (see the package docstring, "Floating point").
REL_TOL = 8.0 * np.finfo(float).eps


def fmt_value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    if math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.6g}"


def leq(value: float, bound: float) -> bool:
    """``value <= bound`` up to a few ulps (see module docstring)."""
    return bool(value <= bound + REL_TOL * max(abs(value), abs(bound)))


# ---------------------------------------------------------------------------
# records
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Condition:
    """One hypothesis of Theorem 1 checked on concrete numbers.

    Attributes
    ----------
    name : str
        Short identifier: ``"delta"``, ``"sigma_lower"``, ``"sigma_upper"``,
        ``"region"``, or one of the names used by :func:`certify` for its
        preconditions.
    holds : bool
        Whether the condition is satisfied.
    value : float
        The quantity being tested (left-hand side).
    bound : float
        The limit it is compared with (right-hand side).
    margin : float
        Signed slack. Positive (or zero, for non-strict conditions) means
        satisfied.  Negative means violated by ``-margin``.
    relation : str
        ``"<="``, ``">="``, ``"<"`` or ``"=="``: how ``value`` relates to
        ``bound`` when the condition holds.
    description : str
        Human-readable statement of the condition.
    """

    name: str
    holds: bool
    value: float
    bound: float
    margin: float
    relation: str
    description: str

    def __str__(self) -> str:
        flag = "ok  " if self.holds else "FAIL"
        margin = fmt_value(self.margin)
        if self.holds and self.margin < 0:  # accepted within the rounding tolerance
            margin = "0 up to rounding"
        return (
            f"[{flag}] {self.description}: {fmt_value(self.value)} {self.relation} "
            f"{fmt_value(self.bound)} (margin {margin})"
        )


@dataclass(frozen=True)
class Guarantee:
    """The figures of Theorem 1 for concrete parameters.

    All state figures are in the units of ``x`` (see the module docstring
    for the ``b``, ``c`` scaling).  The figures are always computed from the
    formulas, but they are *guaranteed* only when :attr:`holds` is true.

    Attributes
    ----------
    a, alpha, mu, delta, rho, sigma, b, c : float
        The inputs (``sigma`` after applying the default, see
        :func:`guarantee`).
    x0 : float or None
        Initial state the guarantee was evaluated for, if any.
    psi : float
        :math:`\\Psi = |b|\\alpha(\\rho+1)/((\\rho+1)^2-1)`, the supremum of the
        guaranteed region over ``sigma < 1``.
    region : float
        Guaranteed region of attraction :math:`\\sigma\\Psi`.
    delta_bound : float
        Largest admissible threshold :math:`\\rho cb\\alpha/(\\mu+a)`.
    sigma_min : float
        Smallest admissible sigma :math:`((\\rho+1)^2-1)/(\\rho+1)^2`.
        Admissible sigmas form ``[sigma_min, 1)``.
    gamma : float
        Contraction rate proved in this module (the module docstring has the
        derivation).  Used by :func:`certify`.
    gamma_paper : float
        The printed rate :math:`\\sqrt{1-(1-\\sigma)(\\rho+1)^2}` (NaN if the
        radicand is negative).  Not a valid bound in general; see the
        erratum in the module docstring.
    upsilon : float
        Bound on ``|y|`` along guaranteed solutions,
        :math:`|c|(\\Psi + 2|b|\\alpha)` (the paper's :math:`\\Upsilon`).
    tau : float
        Guaranteed dwell time :math:`\\Delta/\\Upsilon`.
    ultimate_bound : float
        :math:`2|b|\\alpha`.
    rho_min : float
        Smallest rho allowed by the threshold, :math:`\\Delta(\\mu+a)/(cb\\alpha)`.
        Admissible rhos form ``[rho_min, 1)``, which is empty if
        ``rho_min >= 1``.
    psi_sup : float
        :math:`\\Psi(\\rho_{min})`, the largest Psi over admissible rho, or
        NaN if no rho is admissible.  No admissible ``(rho, sigma)`` can
        guarantee a region reaching ``psi_sup``.
    conditions : tuple of Condition
        The hypotheses checked.
    """

    a: float
    alpha: float
    mu: float
    delta: float
    rho: float
    sigma: float
    b: float
    c: float
    x0: Optional[float]
    psi: float
    region: float
    delta_bound: float
    sigma_min: float
    gamma: float
    gamma_paper: float
    upsilon: float
    tau: float
    ultimate_bound: float
    rho_min: float
    psi_sup: float
    conditions: Tuple[Condition, ...]

    @property
    def holds(self) -> bool:
        """bool: True if every hypothesis in :attr:`conditions` holds."""
        return all(cond.holds for cond in self.conditions)

    @property
    def failed(self) -> Tuple[Condition, ...]:
        """tuple of Condition: the hypotheses that fail."""
        return tuple(cond for cond in self.conditions if not cond.holds)

    def state_bound(self, j: Any, x0: Optional[float] = None, *, paper: bool = False) -> Any:
        """Bound :math:`\\gamma^j |x_0| + 2|b|\\alpha` on ``|x(t, j)|``.

        Parameters
        ----------
        j : int or array_like of int
            Jump counter(s).
        x0 : float, optional
            Initial state. Defaults to :attr:`x0`.
        paper : bool, default False
            Use :attr:`gamma_paper` instead of :attr:`gamma`.

        Returns
        -------
        float or ndarray
        """
        if x0 is None:
            if self.x0 is None:
                raise InvalidInputError("no x0 given and the guarantee has none")
            x0 = self.x0
        gam = self.gamma_paper if paper else self.gamma
        jj = np.asarray(j, dtype=float)
        out = np.power(gam, jj) * abs(float(x0)) + self.ultimate_bound
        return float(out) if out.ndim == 0 else out

    def __str__(self) -> str:
        return render_guarantee(self)


@dataclass(frozen=True)
class Design:
    """Result of :func:`design`.

    Attributes
    ----------
    alpha, rho, delta : float
        Chosen spike amplitude, rho, and threshold.  The threshold is the
        largest admissible one, :math:`\\rho cb\\alpha/(\\mu+a)`.
    psi : float
        :math:`\\Psi(\\rho)`, the requested region divided by ``sigma = 0.99``.
    guarantee : Guarantee
        ``guarantee(a, alpha, mu, delta, rho, sigma=0.99, b=b, c=c)``: its region
        ``sigma Psi`` is the requested one, so it covers every ``|x0| <= region``.
    """

    alpha: float
    rho: float
    delta: float
    psi: float
    guarantee: Guarantee


@dataclass(frozen=True)
class Explanation:
    """Which rho make which conditions of Theorem 1 hold (see :func:`explain`).

    Attributes
    ----------
    a, alpha, mu, delta, x0, b, c : float
        The inputs.
    rho_min : float
        The threshold condition holds iff ``rho >= rho_min``
        (:math:`\\Delta(\\mu+a)/(cb\\alpha)`).
    rho_max : float
        ``x0`` is inside :math:`\\sigma\\Psi` for some admissible ``sigma`` iff
        ``rho < rho_max`` (``rho_max = 1`` if every rho works).
    feasible : bool
        Whether ``[rho_min, rho_max)`` meets ``(0, 1)``, i.e. whether the
        theorem guarantees this run for some rho.
    rho_interval : tuple of float or None
        ``(lo, hi)``: the rhos for which everything holds (``lo`` included,
        ``hi`` excluded), or None.
    psi_sup : float
        Largest Psi over rhos that satisfy the threshold condition
        (``Psi(rho_min)``), or NaN if none does.
    delta_needed : float
        Supremum of the thresholds for which some rho covers ``x0``:
        :math:`\\rho_{max} cb\\alpha/(\\mu+a)` (strict).
    guarantee : Guarantee or None
        The guarantee at ``rho = rho_min`` (largest region) evaluated for
        ``x0``, or None when ``rho_min >= 1``.
    text : str
        Plain-language summary (also returned by ``str()``).
    """

    a: float
    alpha: float
    mu: float
    delta: float
    x0: float
    b: float
    c: float
    rho_min: float
    rho_max: float
    feasible: bool
    rho_interval: Optional[Tuple[float, float]]
    psi_sup: float
    delta_needed: float
    guarantee: Optional[Guarantee]
    text: str

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True)
class Empirical:
    """Figures measured on a simulated run (see :func:`empirical`).

    Attributes
    ----------
    x0 : float
        ``|x(0,0)|``. For ``n > 1``, the max-norm of the initial state.
    max_state : float
        Maximum of ``|x|`` over the run.
    ultimate_bound : float
        Maximum of ``|x|`` over ``t >= steady_from``.
    steady_from : float
        Start of the "steady state" window.
    min_isi : float
        Smallest gap between consecutive spikes (NaN if fewer than 2 spikes).
        The time from ``t = 0`` to the first spike is not an inter-spike time.
    min_isi_window : float
        Same, restricted to gaps whose later spike is at ``t >= steady_from``.
    first_spike : float
        Time of the first spike (NaN if none).
    n_spikes : int
        Number of spikes.
    t_end : float
        Time reached by the run.
    exact : bool
        True if the maxima are exact: scalar plant, no disturbance recorded,
        so ``|x|`` is monotone on each flow interval and its maximum lies at
        an end point.
    """

    x0: float
    max_state: float
    ultimate_bound: float
    steady_from: float
    min_isi: float
    min_isi_window: float
    first_spike: float
    n_spikes: int
    t_end: float
    exact: bool


@dataclass(frozen=True)
class Certificate:
    """Outcome of checking a run against a :class:`Guarantee` (:func:`certify`).

    Attributes
    ----------
    ok : bool
        Both the state-bound and the dwell-time checks pass.
    state_ok, dwell_ok : bool
        The individual checks.
    state_margin : float
        Smallest ``bound(j) - |x(t, j)|`` over all checked points (negative:
        violated).
    state_at : tuple (t, j, where)
        Where ``state_margin`` occurs. ``where`` is ``"start"``,
        ``"before jump"``, ``"after jump"`` or ``"end"``.
    state_violations : int
        Number of points where the bound fails (beyond the tolerance).
    dwell_margin : float
        Smallest ``(t_{k+1} - t_k) - tau`` over consecutive jumps (inf if
        fewer than two jumps).
    dwell_at : tuple (t, j) or None
        Time and jump counter (after the jump) of the later spike of the
        worst pair.
    dwell_violations : int
        Number of consecutive pairs closer than ``tau`` (beyond tolerance).
    n_points : int
        Number of hybrid-time points checked against the state bound:
        start, both sides of every jump, and the end point.
    n_pairs : int
        Number of consecutive jump pairs checked against the dwell time.
    gamma : float
        The rate used for the state bound.
    preconditions : tuple of Condition
        Theorem hypotheses for this run: ``"theorem"`` (the guarantee's
        parameter conditions hold), ``"region"`` (for the run's ``x(0,0)``), ``"zero_potentials"``,
        ``"parameters"`` (run and guarantee describe the same system) and
        ``"no_disturbance"``.
    termination : Any
        ``result.termination``, e.g. ``Termination.STATE_BOUND`` for a
        diverging run.  The checks cover ``[0, t_end]``.
    t_end : float
        Time reached by the run.
    """

    ok: bool
    state_ok: bool
    dwell_ok: bool
    state_margin: float
    state_at: Tuple[float, int, str]
    state_violations: int
    dwell_margin: float
    dwell_at: Optional[Tuple[float, int]]
    dwell_violations: int
    n_points: int
    n_pairs: int
    gamma: float
    preconditions: Tuple[Condition, ...]
    termination: Any
    t_end: float

    @property
    def preconditions_hold(self) -> bool:
        """bool: every hypothesis of the theorem holds for this run."""
        return all(cond.holds for cond in self.preconditions)

    @property
    def violates_theorem(self) -> bool:
        """bool: the hypotheses hold but a check failed (a counterexample).

        A run that starts outside the region or with nonzero potentials
        may fail the checks without contradicting the theorem.
        """
        return self.preconditions_hold and not self.ok

    def __str__(self) -> str:
        lines = [
            f"certificate: {'OK' if self.ok else 'VIOLATED'}"
            + ("" if self.preconditions_hold else " (theorem hypotheses do not all hold)"),
            f"  state bound (gamma={fmt_value(self.gamma)}): worst margin {fmt_value(self.state_margin)} "
            f"at t={fmt_value(self.state_at[0])}, j={self.state_at[1]} ({self.state_at[2]}); "
            f"{self.state_violations} violation(s) in {self.n_points} points",
            f"  dwell time: worst margin {fmt_value(self.dwell_margin)}"
            + (
                f" at t={fmt_value(self.dwell_at[0])}, j={self.dwell_at[1]}"
                if self.dwell_at is not None
                else ""
            )
            + f"; {self.dwell_violations} violation(s) in {self.n_pairs} pairs",
        ]
        lines += ["  " + str(cond) for cond in self.preconditions]
        return "\n".join(lines)


def render_guarantee(g: "Guarantee", emp: "Empirical | None" = None) -> str:
    """The table of a guarantee, and optionally of a run's measured figures."""
    x0 = g.x0 if g.x0 is not None else (emp.x0 if emp is not None else None)

    out = [
        f"Theorem 1 (a={fmt_value(g.a)}, b={fmt_value(g.b)}, c={fmt_value(g.c)}, alpha={fmt_value(g.alpha)}, "
        f"mu={fmt_value(g.mu)}, delta={fmt_value(g.delta)}; rho={fmt_value(g.rho)}, sigma={fmt_value(g.sigma)}): "
        + ("conditions HOLD" if g.holds else "conditions FAIL, nothing is guaranteed"),
    ]
    out += ["  " + str(cd) for cd in g.conditions]
    if g.rho_min < 1.0:
        out.append(
            f"  admissible rho: delta <= rho*c*b*alpha/(mu+a) requires rho >= {fmt_value(g.rho_min)}; "
            f"Psi decreases in rho, so Psi <= Psi({fmt_value(g.rho_min)}) = {fmt_value(g.psi_sup)} "
            f"and sigma*Psi < {fmt_value(g.psi_sup)} for every admissible (rho, sigma)"
        )
    else:
        out.append(
            f"  admissible rho: none (delta <= rho*c*b*alpha/(mu+a) requires rho >= "
            f"{fmt_value(g.rho_min)} >= 1)"
        )
    if x0 is not None:
        ax0 = abs(float(x0))
        if ax0 <= g.region * (1 + REL_TOL):
            out.append(f"  x(0) = {fmt_value(x0)} lies inside the region sigma*Psi = {fmt_value(g.region)}")
        else:
            sup = g.psi_sup if g.rho_min < 1.0 else math.nan
            tail = (
                f" (and outside sigma*Psi < {fmt_value(sup)} for every admissible rho)"
                if (not math.isnan(sup) and ax0 >= sup)
                else ""
            )
            out.append(
                f"  x(0) = {fmt_value(x0)} lies OUTSIDE the guaranteed region of attraction "
                f"sigma*Psi = {fmt_value(g.region)}{tail}: the theorem gives no guarantee for this run"
            )
    rows = [
        ("figure", "guaranteed", "empirical"),
        ("ultimate bound", fmt_value(g.ultimate_bound), fmt_value(emp.ultimate_bound) if emp else ""),
        (
            "min inter-spike time",
            fmt_value(g.tau),
            (
                f"{fmt_value(emp.min_isi)} (steady {fmt_value(emp.min_isi_window)})"
                if emp
                else ""
            ),
        ),
        ("region of attraction", fmt_value(g.region), f"|x(0)| = {fmt_value(x0)}" if x0 is not None else ""),
        ("Psi", fmt_value(g.psi), ""),
        ("max |x| (bound at j=0)", fmt_value(g.region + g.ultimate_bound), fmt_value(emp.max_state) if emp else ""),
        ("rate gamma (proved)", fmt_value(g.gamma), ""),
        ("rate gamma (as printed)", fmt_value(g.gamma_paper), ""),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    out.append("")
    for i, (f, gv, ev) in enumerate(rows):
        out.append(f"  {f:<{w0}}  {gv:>{w1}}  {ev}".rstrip())
        if i == 0:
            out.append(f"  {'-' * w0}  {'-' * w1}  {'-' * 9}")
    if emp is not None:
        out.append(
            f"  (empirical: steady state t >= {fmt_value(emp.steady_from)}, {emp.n_spikes} spikes, "
            f"first at t = {fmt_value(emp.first_spike)})"
        )
    out.append(
        "  note: the printed rate sqrt(1-(1-sigma)(rho+1)^2) is not a valid bound in general "
        "(see neurospike.theory); certify() uses the proved rate."
    )
    return "\n".join(out)
