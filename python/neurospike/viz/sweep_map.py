"""Heat maps of sweep results, with the admissible region of Theorem 1 drawn over them.

:func:`plot_sweep_map` takes the DataFrame of :func:`neurospike.sweep.sweep` (matplotlib, Agg; no
pyplot global state).
"""

from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np

from ..errors import InvalidInputError

__all__ = ["plot_sweep_map"]

_LABELS = {"alpha": "α (spike amplitude)", "mu": "μ (leak)", "delta": "Δ (threshold)", "a": "a (plant pole)",
           "b": "b", "c": "c", "x0": "x(0)", "t_final": "t_final", "seed": "seed",
           "ultimate_bound": "ultimate bound  max|x| over the window", "spikes": "spikes",
           "min_isi": "min inter-spike time", "min_isi_window": "min inter-spike time (window)",
           "max_abs_y_window": "max|y| over the window", "last_spike_time": "last spike time",
           "theorem_holds": "Theorem 1 holds (fraction)", "diverged": "diverged (fraction)"}
# grid names that are Theorem 1 quantities of a scalar plant with one symmetric pair
_THEORY_NAMES = {"alpha": "alpha", "mu": "mu", "delta": "delta", "a": "a", "A[0,0]": "a", "b": "b",
                 "B[0,0]": "b", "c": "c", "C[0,0]": "c", "x0": "x0", "x0_0": "x0"}


def _values(col) -> np.ndarray:
    """A column as float (NA -> NaN, booleans -> 0/1)."""
    try:
        return np.asarray(col.to_numpy(dtype=float, na_value=np.nan), dtype=float)
    except (TypeError, ValueError):
        return np.asarray(col, dtype=float)


def _swept(df) -> list[str]:
    cols = list(df.columns)
    return cols[:cols.index("spikes")] if "spikes" in cols else []


def _use_log(v: np.ndarray) -> bool:
    v = v[np.isfinite(v)]
    return v.size >= 3 and bool(np.all(v > 0)) and v.max() / v.min() >= 10.0


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    t = np.log10(v) if log else v.astype(float)
    if t.size == 1:
        w = 0.1 * abs(t[0]) if t[0] != 0 else 0.5
        e = np.array([t[0] - w, t[0] + w]) if not log else np.array([t[0] - 0.1, t[0] + 0.1])
    else:
        mid = 0.5 * (t[1:] + t[:-1])
        e = np.concatenate(([t[0] - (mid[0] - t[0])], mid, [t[-1] + (t[-1] - mid[-1])]))
    return 10.0 ** e if log else e


def _rho_max(x0: np.ndarray, amp: np.ndarray) -> np.ndarray:
    """Largest rho whose Psi(rho) still exceeds |x0| (theory.rho_of_psi, vectorised; 1 if none binds)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(x0) / amp
        rho = 2.0 / (2.0 * r - 1.0 + np.sqrt(4.0 * r * r + 1.0))
    return np.where(r <= 2.0 / 3.0, 1.0, rho)


def plot_sweep_map(df, x: str, y: str, metric: str = "ultimate_bound", path: str | os.PathLike | None = None,
                   theorem: bool = True, *, rho: float = 0.5, agg: str = "mean", log: bool | None = None,
                   xlog: bool | None = None, ylog: bool | None = None, annotate: bool | None = None,
                   theory_params: Mapping[str, float] | None = None, cmap: str = "viridis",
                   title: str | None = None, figsize: tuple[float, float] = (8.0, 6.4), dpi: int = 150):
    """Heat map of ``metric`` over two swept parameters ``x`` and ``y``.

    Parameters
    ----------
    df : pandas.DataFrame
        Result of :func:`neurospike.sweep.sweep`. Rows with the same ``(x, y)`` (Monte Carlo
        repeats, or other swept names) are combined with ``agg`` ("mean", "median", "max", "min").
    x, y : str
        Swept columns for the horizontal and vertical axes.
    metric : str, default "ultimate_bound"
        Column to colour by (booleans count as 0/1, so "diverged" shows the fraction).
    path : str or path, optional
        Save the figure there (format from the extension).
    theorem : bool, default True
        Draw Theorem 1's threshold condition ``Δ <= ρ c b α / (μ + a)`` where it applies (both
        axes among alpha, mu, delta, a, b, c, x0 of a scalar plant with one symmetric pair):
        the limit ρ -> 1 (solid, admissible side hatched), the given ``rho`` (dashed), and the
        boundary below which the theorem also covers the initial state ``x0`` (dotted).
    rho : float, default 0.5
        The ρ of the dashed line.
    log, xlog, ylog : bool, optional
        Log colour scale / log axes; by default where the values are positive and span at least
        a decade (colours: more than 30x).
    annotate : bool, optional
        Write the value in every cell (default: grids of at most 120 cells).
    theory_params : mapping, optional
        a, b, c, alpha, mu, delta, x0 of the base run (default ``df.attrs["theory_params"]``);
        needed for the Theorem 1 lines.

    Cells are marked: × some run diverged (``diverged`` column; a cell where every run diverged
    is grey), ○ some run stopped early without diverging (MAX_JUMPS, ...), ! a run failed
    (``error``). Missing combinations are white.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a column is missing or not numeric, or ``x == y``.
    """
    import matplotlib.patheffects as pe
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    for name in (x, y, metric):
        if name not in df.columns:
            raise InvalidInputError(f"no column {name!r} in the sweep results (columns: {', '.join(map(str, df.columns))})")
    if x == y:
        raise InvalidInputError("x and y must be different columns")
    if agg not in ("mean", "median", "max", "min"):
        raise InvalidInputError(f"agg must be mean, median, max or min, got {agg!r}")
    if len(df) == 0:
        raise InvalidInputError("no rows to plot")
    xv, yv = _values(df[x]), _values(df[y])
    try:
        mv = _values(df[metric])
    except (TypeError, ValueError):
        raise InvalidInputError(f"column {metric!r} is not numeric") from None
    if not (np.all(np.isfinite(xv)) and np.all(np.isfinite(yv))):
        raise InvalidInputError(f"columns {x!r} and {y!r} must be finite numbers")
    mv = np.where(np.isfinite(mv), mv, np.nan)  # inf (e.g. min_isi with < 2 spikes) is not plotted
    n_rows = len(df)
    div = _values(df["diverged"]) == 1 if "diverged" in df.columns else np.zeros(n_rows, bool)
    err = (~df["error"].isna()).to_numpy() if "error" in df.columns else np.zeros(n_rows, bool)
    if "termination" in df.columns:
        term = df["termination"].astype(object).to_numpy()
        stopped = np.array([t not in ("T_FINAL", "ERROR", None) and t == t for t in term]) & ~div
    else:
        stopped = np.zeros(n_rows, bool)

    xs, xi = np.unique(xv, return_inverse=True)
    ys, yi = np.unique(yv, return_inverse=True)
    nx, ny = xs.size, ys.size
    Z = np.full((ny, nx), np.nan)
    Zdiv = np.zeros((ny, nx), bool)
    Zall_div = np.zeros((ny, nx), bool)
    Zerr = np.zeros((ny, nx), bool)
    Zstop = np.zeros((ny, nx), bool)
    Zseen = np.zeros((ny, nx), bool)
    cell = yi * nx + xi
    order = np.argsort(cell, kind="stable")
    bounds = np.flatnonzero(np.diff(cell[order])) + 1
    fn: Any = {"mean": np.nanmean, "median": np.nanmedian, "max": np.nanmax, "min": np.nanmin}[agg]
    for grp in np.split(order, bounds):
        j, i = divmod(int(cell[grp[0]]), nx)
        Zseen[j, i] = True
        good = grp[~div[grp] & ~err[grp]]
        vals = mv[good]
        vals = vals[np.isfinite(vals)]
        if vals.size:
            Z[j, i] = fn(vals)
        Zdiv[j, i] = bool(div[grp].any())
        Zall_div[j, i] = bool(div[grp].all())
        Zerr[j, i] = bool(err[grp].any())
        Zstop[j, i] = bool(stopped[grp].any())

    xl = _use_log(xs) if xlog is None else bool(xlog)
    yl = _use_log(ys) if ylog is None else bool(ylog)
    if (xl and np.any(xs <= 0)) or (yl and np.any(ys <= 0)):
        raise InvalidInputError("a log axis needs positive values")
    xe, ye = _edges(xs, xl), _edges(ys, yl)
    fin = Z[np.isfinite(Z)]
    use_log = (fin.size > 0 and bool(np.all(fin > 0)) and fin.max() / fin.min() > 30.0) if log is None else bool(log)
    if use_log and fin.size and np.any(fin <= 0):
        use_log = False
    lo, hi, extend = _colour_range(fin, use_log)
    if fin.size == 0:
        norm = Normalize(0.0, 1.0)
    elif use_log:
        norm = LogNorm(lo, hi if hi > lo else lo * 10)
    else:
        norm = Normalize(lo, hi if hi > lo else lo + (abs(lo) or 1.0))

    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    import matplotlib

    cm = matplotlib.colormaps[cmap].with_extremes(bad="white")
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap=cm, norm=norm, shading="flat")
    cbar = fig.colorbar(mesh, ax=ax, shrink=0.9, extend=extend)
    mlabel = _LABELS.get(metric, metric)
    if agg != "mean" or (len(df) > np.count_nonzero(Zseen)):
        mlabel += f" ({agg} over repeats)"
    cbar.set_label(mlabel)
    # cells where every run diverged: grey
    grey = np.where(Zall_div & ~np.isfinite(Z), 1.0, np.nan)
    if np.any(np.isfinite(grey)):
        ax.pcolormesh(xe, ye, np.ma.masked_invalid(grey), cmap=matplotlib.colors.ListedColormap(["0.55"]),
                      shading="flat")
    ax.set_xscale("log" if xl else "linear")
    ax.set_yscale("log" if yl else "linear")
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    # On a log axis the default ticks are decades, rarely the values swept: show those.
    for axis, vals, is_log in ((ax.xaxis, xs, xl), (ax.yaxis, ys, yl)):
        if is_log and len(vals) <= 12:
            axis.set_ticks(vals, [f"{v:.3g}" for v in vals])
            axis.set_ticks([], minor=True)
    if xl and len(xs) > 6:
        ax.tick_params(axis="x", labelrotation=45)
    jj, ii = np.nonzero(Zseen)
    cx, cy = xs[ii], ys[jj]

    # markers
    handles: list[Any] = []
    ms = float(np.clip(220.0 / max(nx, ny), 3.0, 14.0))
    if Zdiv.any():
        sel = Zdiv[jj, ii]
        ax.plot(cx[sel], cy[sel], "x", color="black", ms=ms, mew=1.6, ls="none",
                path_effects=[pe.withStroke(linewidth=3, foreground="white")])
        handles.append(Line2D([], [], marker="x", color="black", ls="none", ms=7, mew=1.6,
                              label="diverged (grey: every run)"))
    if Zstop.any():
        sel = Zstop[jj, ii]
        ax.plot(cx[sel], cy[sel], "o", mfc="none", mec="black", ms=ms, mew=1.2, ls="none")
        handles.append(Line2D([], [], marker="o", mfc="none", mec="black", ls="none", ms=7,
                              label="stopped early (MAX_JUMPS, ...)"))
    if Zerr.any():
        sel = Zerr[jj, ii]
        for px, py in zip(cx[sel], cy[sel]):
            ax.text(px, py, "!", ha="center", va="center", fontsize=max(ms, 8), weight="bold", color="#b00000")
        handles.append(Line2D([], [], marker="$!$", color="#b00000", ls="none", ms=8, label="run failed (error)"))

    do_annot = (nx * ny <= 120) if annotate is None else bool(annotate)
    if do_annot:
        fs = float(np.clip(90.0 / max(nx, ny), 5.0, 9.0))
        for px, py, jq, iq in zip(cx, cy, jj, ii):
            j, i = int(jq), int(iq)
            v = Z[j, i]
            if not np.isfinite(v) or Zdiv[j, i] or Zerr[j, i]:
                continue
            r, g, b_, _ = cm(norm(v))
            col = "black" if (0.299 * r + 0.587 * g + 0.114 * b_) > 0.55 else "white"
            ax.text(px, py, f"{v:.3g}", ha="center", va="center", fontsize=fs, color=col)

    # Theorem 1
    note = ""
    if theorem:
        handles_t, note = _theorem_overlay(ax, df, x, y, xe, ye, xl, yl, rho, theory_params, pe)
        handles += handles_t
    ax.set_xlabel(_LABELS.get(x, x))
    ax.set_ylabel(_LABELS.get(y, y))
    if title is None:
        title = f"{metric} over {x} × {y}: {len(df)} runs"
        tp = theory_params if theory_params is not None else df.attrs.get("theory_params")
        if tp:
            fixed = [f"{k} = {tp[k]:g}" for k in ("a", "b", "c", "alpha", "mu", "delta", "x0")
                     if k in tp and k not in {_THEORY_NAMES.get(x), _THEORY_NAMES.get(y)}
                     and not _varies(df, k)]
            if fixed:
                title += "\n" + ", ".join(fixed).replace("alpha", "α").replace("mu", "μ").replace("delta", "Δ")
    if note:
        title += f"\n({note})"
    ax.set_title(title, fontsize=10)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=2 if len(handles) > 1 else 1, fontsize=8,
                   frameon=False)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=dpi)
    return fig


def _varies(df, theory_name: str) -> bool:
    for col in _swept(df):
        if _THEORY_NAMES.get(col) == theory_name and np.unique(_values(df[col])).size > 1:
            return True
    return False


def _theorem_overlay(ax, df, x, y, xe, ye, xl, yl, rho, theory_params, pe):
    """Draw the Theorem 1 lines; returns (legend handles, note for the title)."""
    import matplotlib
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    tp = dict(theory_params) if theory_params is not None else df.attrs.get("theory_params")
    tx, ty = _THEORY_NAMES.get(x), _THEORY_NAMES.get(y)
    if tx is None or ty is None:
        return [], ""
    if tp is None:
        return [], "Theorem 1 lines omitted: not a noise-free scalar plant with one symmetric pair"
    if not ({tx, ty} - {"x0"}):
        return [], ""
    tp = dict(tp)
    for col in _swept(df):  # other swept Theorem quantities: constant ones are used, varying ones block
        name = _THEORY_NAMES.get(col)
        if name is None or col in (x, y):
            continue
        u = np.unique(_values(df[col]))
        if u.size > 1:
            return [], f"Theorem 1 lines omitted: {col} varies too"
        tp[name] = float(u[0])
    for col in _swept(df):
        if col not in _THEORY_NAMES and col not in ("t_final", "window_start", "seed"):
            return [], f"Theorem 1 lines omitted: {col} is not a Theorem 1 parameter"
    N = 400
    gx = np.geomspace(xe[0], xe[-1], N) if xl else np.linspace(xe[0], xe[-1], N)
    gy = np.geomspace(ye[0], ye[-1], N) if yl else np.linspace(ye[0], ye[-1], N)
    GX, GY = np.meshgrid(gx, gy)
    p = {k: np.full_like(GX, float(v)) for k, v in tp.items()}
    p[tx] = GX
    p[ty] = GY
    a, b, c, alpha, mu, delta = (p[k] for k in ("a", "b", "c", "alpha", "mu", "delta"))
    ok = (a > 0) & (c * b > 0) & (alpha > 0) & (delta > 0) & (mu >= 0)
    if not np.any(ok):
        return [], "Theorem 1 does not apply here (needs a > 0, c b > 0)"
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_min = np.where(ok, delta * (mu + a) / (c * b * alpha), np.nan)
        cover = np.where(ok, rho_min / _rho_max(p["x0"], np.abs(b) * alpha), np.nan)
    stroke = [pe.withStroke(linewidth=3.2, foreground="black")]
    handles = []
    if np.nanmin(rho_min) < 1.0:
        # Faint: the admissible side is often most of the map, and the data must stay readable.
        with matplotlib.rc_context({"hatch.color": (1.0, 1.0, 1.0, 0.3), "hatch.linewidth": 0.5}):
            ax.contourf(GX, GY, rho_min, levels=[-np.inf, 1.0], colors="none", hatches=["/"])
        handles.append(Patch(facecolor="0.55", edgecolor="white", hatch="/",
                             label="Δ < cbα/(μ+a): some ρ < 1 admissible"))
    drawn = False
    if np.nanmin(rho_min) < 1.0 < np.nanmax(rho_min):
        cs = ax.contour(GX, GY, rho_min, levels=[1.0], colors="white", linewidths=1.8, linestyles="solid")
        for artist in _contour_artists(cs):
            artist.set_path_effects(stroke)
        handles.append(Line2D([], [], color="white", lw=1.8, path_effects=stroke, label="Δ = cbα/(μ+a)  (ρ → 1)"))
        drawn = True
    if 0 < rho < 1 and np.nanmin(rho_min) < rho < np.nanmax(rho_min):
        cs = ax.contour(GX, GY, rho_min, levels=[rho], colors="white", linewidths=1.6, linestyles="dashed")
        for artist in _contour_artists(cs):
            artist.set_path_effects(stroke)
        handles.append(Line2D([], [], color="white", lw=1.6, ls="--", path_effects=stroke,
                              label=f"Δ = ρ cbα/(μ+a),  ρ = {rho:g}"))
        drawn = True
    x0txt = "x(0)" if "x0" in (tx, ty) else f"x(0) = {tp['x0']:g}"
    if np.nanmin(cover) < 1.0:
        with matplotlib.rc_context({"hatch.color": "#ff9f1c", "hatch.linewidth": 0.9}):
            ax.contourf(GX, GY, cover, levels=[-np.inf, 1.0], colors="none", hatches=["\\"])
    if np.nanmin(cover) < 1.0 < np.nanmax(cover):
        cs = ax.contour(GX, GY, cover, levels=[1.0], colors="#ff9f1c", linewidths=1.8, linestyles="dotted")
        for artist in _contour_artists(cs):
            artist.set_path_effects(stroke)
        handles.append(Patch(facecolor="none", edgecolor="#ff9f1c", hatch="\\", ls=":", lw=1.5,
                             label=f"Theorem 1 also covers {x0txt}"))
        drawn = True
    elif np.nanmax(cover) < 1.0:
        handles.append(Patch(facecolor="none", edgecolor="#ff9f1c", hatch="\\",
                             label=f"Theorem 1 covers {x0txt} everywhere"))
    elif np.nanmin(rho_min) < 1.0:
        handles.append(Patch(facecolor="none", edgecolor="none", label=f"Theorem 1 covers {x0txt} nowhere here"))
    if not drawn and np.nanmin(rho_min) >= 1.0:
        return handles, "Theorem 1: Δ > cbα/(μ+a) everywhere in the plot"
    return handles, ""


def _contour_artists(cs):
    # matplotlib >= 3.8: the ContourSet is one artist; older versions: .collections
    return list(getattr(cs, "collections", [])) or [cs]


def _colour_range(fin: np.ndarray, log: bool) -> tuple[float, float, str]:
    """(low, high, colorbar extend) for the finite values ``fin``: their range, unless a few
    outlying cells stretch it (the 2nd to 98th percentile span under a tenth of the whole, on
    a log scale for log colours): then each end with such outliers is cut at its percentile,
    with an arrow on the colour bar for the cells beyond it."""
    if fin.size == 0:
        return 0.0, 1.0, "neither"
    lo, hi = float(fin.min()), float(fin.max())
    if fin.size < 20:
        return lo, hi, "neither"
    v = np.log10(fin) if log else fin
    # Cell values, not interpolations between them: one outlier must not pull the top.
    p_lo, p_hi = np.percentile(v, 2.0, method="higher"), np.percentile(v, 98.0, method="lower")
    span, full = float(p_hi - p_lo), float(v.max() - v.min())
    if not (full > 0 and span < 0.1 * full):
        return lo, hi, "neither"
    # Clip an end only where its cells lie farther from the bulk than the bulk is wide.
    clip_lo, clip_hi = bool(p_lo - v.min() > span), bool(v.max() - p_hi > span)
    a = (10.0 ** p_lo if log else float(p_lo)) if clip_lo else lo
    b = (10.0 ** p_hi if log else float(p_hi)) if clip_hi else hi
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}[
        (clip_lo, clip_hi)]
    return a, b, extend
