"""A run checked against a practical bound on its whole arc, not only at its jump sides.

Between jumps the plant flows open loop, ``x' = A x + E v(t)``, so x' is Lipschitz and
``|x''| <= M2 = ||A||_inf (||A||_inf X + ||E v||_inf) + ||E v'||_inf`` on a sub-interval where
``|x|_inf <= X`` (X from Gronwall's inequality at its left end). Every flow interval is cut into
sub-intervals of length ``h`` and sampled exactly at both ends (``SimulationResult.sample``, the
engine's closed-form flow; the pre-jump value from the spike log). Linear interpolation then
misses at most ``M2 h^2 / 8``: ``sup |x_i| <= max(|x_i(a)|, |x_i(b)|) + M2 h^2 / 8`` on ``[a, b]``,
a proof that nothing between the samples exceeds. The transient bound is bounded from below on
the sub-interval in the same way (its free response has ``|z''| <= ||A_cl^2 e^{A_cl t} w0||``,
from the Lyapunov matrix), so ``max_transient_ratio`` is an upper bound on ``|x_i(t)| / bound_i(t)``
over the whole arc; ``max_transient_ratio_sampled`` is the ratio attained at a sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..errors import InvalidInputError
from ..signals import PiecewiseLinear

__all__ = ["BoundCheck", "check_run", "dense_arc"]

TOL = 1e-9  # relative: the engine's samples are exact to rounding, not to the last bit


@dataclass(frozen=True, eq=False)
class BoundCheck:
    """A run measured against a practical bound on its whole arc (see the module docstring).

    ``status`` is ``"guaranteed"`` (every check proved), ``"violated"`` (a sample breaks a
    bound), or ``"not checked"``: nothing breaks, but the run ends before the settling time
    (the ultimate bound is then untested, ``ultimate_checked`` False) or the slack between
    samples is too large to decide.
    """

    points: int
    spacing: float
    max_transient_ratio: float          # proved upper bound of |x_i| / bound_i(t) over the arc
    max_transient_ratio_sampled: float  # attained at a sample
    settling_time: float
    t_end: float
    ultimate_checked: bool
    observed_after: np.ndarray          # max |x_i| at samples with t >= settling_time
    observed_after_upper: np.ndarray    # proved sup of |x_i| over t >= settling_time
    ultimate: np.ndarray
    tightness: float                    # ultimate_inf / max |x|_inf after settling (>= 1 when ok)
    min_isi: np.ndarray                 # (m, 2) smallest gap between spikes of one neuron
    dwell_time: np.ndarray
    ok_transient: bool
    ok_ultimate: bool
    ok_dwell: bool
    violated: bool
    bound: Any = None

    @property
    def ok(self) -> bool:
        """Every bound proved on the whole arc, the ultimate one included."""
        return self.status == "guaranteed"

    @property
    def status(self) -> str:
        if self.violated:
            return "violated"
        if self.ok_transient and self.ok_dwell and self.ultimate_checked and self.ok_ultimate:
            return "guaranteed"
        return "not checked"

    def __str__(self) -> str:
        head = {"guaranteed": "OK", "violated": "VIOLATED", "not checked": "NOT CHECKED"}[self.status]
        lines = [f"run vs practical bound on the whole arc ({self.points} exact samples, spacing "
                 f"<= {self.spacing:.3g}): {head}",
                 f"  transient: max |x_i| / bound_i(t) <= {self.max_transient_ratio:.4g} "
                 f"(at samples {self.max_transient_ratio_sampled:.4g})"]
        if self.ultimate_checked:
            obs = float(np.max(self.observed_after)) if self.observed_after.size else 0.0
            lines.append(f"  after t = {self.settling_time:.4g}: max |x|_inf = {obs:.4g} (proved <= "
                         f"{float(np.max(self.observed_after_upper)):.4g}) <= ultimate {float(np.max(self.ultimate)):.4g}"
                         f" (bound / observed = {self.tightness:.3g})")
        else:
            lines.append(f"  ultimate bound not checked: the run ends at t = {self.t_end:.4g}, before the "
                         f"settling time {self.settling_time:.4g}")
        lines.append(f"  dwell: min same-neuron gap {np.min(self.min_isi):.4g} >= {np.min(self.dwell_time):.4g}")
        return "\n".join(lines)


def _slope(signal) -> np.ndarray:
    if signal is None or signal.times.size < 2:
        return np.zeros(0 if signal is None else signal.channels)
    return np.abs(np.diff(signal.values, axis=0) / np.diff(signal.times)[:, None]).max(axis=0)


def _grid(result, h: float):
    """Sub-intervals of length <= h inside the flow intervals; ``pre``: the right end is a jump."""
    t_end = float(result.t_end)
    ts = np.asarray(result.spikes.time, dtype=float).reshape(-1)
    edges = np.unique(np.concatenate([[0.0], ts[(ts > 0) & (ts <= t_end)], [t_end]]))
    ta, tb, last = [], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        k = max(int(math.ceil((b - a) / h)), 1)
        grid = a + (b - a) * np.arange(k + 1) / k
        grid[-1] = b
        ta.append(grid[:-1])
        tb.append(grid[1:])
        last.append(np.r_[np.zeros(k - 1, bool), True])
    if not ta:
        return np.zeros(0), np.zeros(0), np.zeros(0, bool)
    tb_ = np.concatenate(tb)
    return np.concatenate(ta), tb_, np.concatenate(last) & np.isin(tb_, ts)


def dense_arc(result, ta, tb, pre, vbar=None):
    """Exact samples at both ends of sub-intervals of flows, and a proved sup of |x| on each.

    Parameters
    ----------
    ta, tb : ndarray (S,)
        Sub-intervals, each inside one flow interval.
    pre : ndarray of bool (S,)
        The right end is a jump: x there is the state before it (from the spike log).
    vbar : ndarray, optional
        Bound on ``|v|`` per disturbance channel (default: the run's signal's sup).

    Returns
    -------
    xa, xb : ndarray (n, S)
        x at both ends (the flow's own limits).
    peak : ndarray (n, S)
        ``sup |x_i|`` on ``[ta, tb]`` is at most this (module docstring).
    """
    A = np.asarray(result.plant.A, dtype=float)
    nA = max(float(np.abs(A).sum(axis=1).max()), 1e-300)
    xa = result.sample(ta).states
    xb = result.sample(tb).states
    if np.any(pre):
        ts = np.asarray(result.spikes.time, dtype=float).reshape(-1)
        idx = np.searchsorted(ts, tb[pre], side="left")
        xb[:, pre] = np.asarray(result.spikes.state_before, dtype=float)[idx].T
    E = result.disturbance_matrix if result.disturbance is not None else None
    if E is None and result.disturbance is not None:
        E = result.plant.B
    ev = ed = 0.0
    if E is not None:
        if vbar is None:
            vbar = np.abs(result.disturbance.values).max(axis=0)
        ev = float((np.abs(E) @ vbar).max())
        ed = float((np.abs(E) @ _slope(result.disturbance)).max())
    w = tb - ta
    X = np.abs(xa).max(axis=0) * np.exp(nA * w) + ev * np.expm1(nA * w) / nA  # Gronwall
    M2 = nA * (nA * X + ev) + ed
    return xa, xb, np.maximum(np.abs(xa), np.abs(xb)) + (M2 * w * w / 8)[None, :]


def _isi(result, m: int) -> np.ndarray:
    isi = np.full((m, 2), math.inf)
    sp = result.spikes
    for k in range(m):
        for l in (1, 2):
            tk = np.asarray(sp.time)[(np.asarray(sp.pair) == k) & (np.asarray(sp.neuron) == l)]
            if tk.size > 1:
                isi[k, l - 1] = float(np.diff(tk).min())
    return isi


def check_run(b, result, *, steady_from: Optional[float] = None, spacing: Optional[float] = None) -> BoundCheck:
    """Check a run against a covered :class:`~neurospike.theory.PracticalBound` with its initial state.

    The bound must have been computed for this run's initial state, potentials and signals
    (``PracticalBound.check`` sees to it). ``steady_from`` overrides the settling time.
    """
    if not result.recorded:
        raise InvalidInputError("checking a run needs its event log; simulate with record_events=True")
    n, m = b.analog.A_cl.shape[0], len(b.analog.pairs)
    T = b.settling_time if steady_from is None else float(steady_from)
    t_end = float(result.t_end)
    dwell = b.dwell_time if b.dwell_time is not None else np.zeros((m, 2))
    isi = _isi(result, m)
    if not b.covered:
        return BoundCheck(points=0, spacing=0.0, max_transient_ratio=math.inf, max_transient_ratio_sampled=math.nan,
                          settling_time=T, t_end=t_end, ultimate_checked=False, observed_after=np.zeros(n),
                          observed_after_upper=np.zeros(n), ultimate=b.ultimate, tightness=math.nan, min_isi=isi,
                          dwell_time=dwell, ok_transient=False, ok_ultimate=False, ok_dwell=False, violated=False,
                          bound=b)
    vbar = b.disturbance_bound if b.disturbance_bound.size else None
    nA = max(float(np.abs(np.asarray(result.plant.A, dtype=float)).sum(axis=1).max()), 1e-300)
    h = 0.05 / nA if spacing is None else float(spacing)
    h = max(h, float(result.t_end) / 200_000)
    ta, tb, pre = _grid(result, h)
    limit = b.ultimate + b.settle_rtol * b.ultimate_inf
    parts = []
    for depth in range(4):  # refine, 16-fold, only where the slack between samples decides
        xa, xb, peak = dense_arc(result, ta, tb, pre, vbar)
        rh, rs = _ratios(b, ta, tb, xa, xb, peak)
        undecided = ((rh > 1 + TOL) & (rs <= 1 + TOL)) | ((tb >= T) & np.any(peak > limit[:, None] * (1 + TOL), axis=0))
        if depth == 3 or not np.any(undecided):
            parts.append((ta, tb, xa, xb, peak, rh, rs))
            break
        keep = ~undecided
        parts.append((ta[keep], tb[keep], xa[:, keep], xb[:, keep], peak[:, keep], rh[keep], rs[keep]))
        k = 16
        frac = np.arange(k + 1) / k
        ua, ub, upre = ta[undecided], tb[undecided], pre[undecided]
        grid = ua[:, None] + (ub - ua)[:, None] * frac[None, :]
        grid[:, -1] = ub
        ta, tb = grid[:, :-1].ravel(), grid[:, 1:].ravel()
        pre = np.zeros((ua.size, k), bool)
        pre[:, -1] = upre
        pre = pre.ravel()
    ta, tb, xa, xb, peak, rh, rs = (np.concatenate([p[i] for p in parts], axis=-1) for i in range(7))
    ratio_hi = float(rh.max()) if rh.size else 0.0
    ratio_s = float(rs.max()) if rs.size else 0.0
    h = float((tb - ta).max()) if ta.size else 0.0
    checked = t_end >= T
    after = tb >= T
    obs = np.abs(np.concatenate([xa[:, after & (ta >= T)], xb[:, after]], axis=1))
    obs_after = obs.max(axis=1) if obs.size else np.zeros(n)
    peak_after = peak[:, after].max(axis=1) if np.any(after) else np.zeros(n)
    obs_inf = float(obs_after.max()) if obs_after.size else 0.0
    ok_ult = bool(np.all(peak_after <= limit * (1 + TOL)))
    viol_ult = bool(np.any(obs_after > limit * (1 + TOL)))
    ok_dwell = bool(np.all(isi >= dwell * (1 - 1e-12)))
    return BoundCheck(points=int(2 * ta.size), spacing=h, max_transient_ratio=ratio_hi, max_transient_ratio_sampled=ratio_s,
                      settling_time=T, t_end=t_end, ultimate_checked=checked, observed_after=obs_after,
                      observed_after_upper=peak_after, ultimate=b.ultimate,
                      tightness=b.ultimate_inf / obs_inf if obs_inf > 0 else math.inf, min_isi=isi, dwell_time=dwell,
                      ok_transient=ratio_hi <= 1 + TOL, ok_ultimate=ok_ult, ok_dwell=ok_dwell,
                      violated=ratio_s > 1 + TOL or viol_ult or not ok_dwell, bound=b)


def _ratios(b, ta, tb, xa, xb, peak):
    """Per sub-interval: proved sup of |x_i| / bound_i, and the ratio at its two samples."""
    from .l1 import dual_norms

    n = b.analog.A_cl.shape[0]
    q = b._parts
    Ba, Bb = b.transient(ta), b.transient(tb)
    za_s, zb_s = q["z_inf"][:n, None] + q["free"](ta), q["z_inf"][:n, None] + q["free"](tb)
    A, P, w0 = b.analog.A_cl, q["P"], q["w0"]
    # |z''| on [ta, tb] <= ||row of A_cl^2||_{P^-1} ||w0||_P e^{-beta ta}.
    c2 = dual_norms(A @ A, np.linalg.inv(P)) * float(np.sqrt(max(w0 @ P @ w0, 0.0)))
    w = tb - ta
    M2z = c2[:, None] * np.exp(-b.decay_rate * ta)[None, :]
    zlo = np.maximum(np.where(za_s * zb_s > 0, np.minimum(np.abs(za_s), np.abs(zb_s)), 0.0) - M2z * w * w / 8, 0.0)
    Blo = zlo + q["const"][:, None] + q["step"](tb)
    with np.errstate(divide="ignore", invalid="ignore"):
        rh = np.where(peak > 0, peak / Blo, 0.0).max(axis=0)
        rs = np.maximum(np.abs(xa) / Ba, np.abs(xb) / Bb).max(axis=0)
    return rh, rs
