"""Study figures: a heatmap of the consensus fraction with the theorem's boundaries,
consensus curves with confidence bands, and the threshold searches.

matplotlib is optional (``pip install "qcdos[plot]"``); without it the
functions raise :class:`qcdos.plot.PlotUnavailableError` (the CLI: exit 2).
"""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["heatmap", "curves", "threshold_figure", "design_conditions"]


def _figure():
    from ..plot import figure_class

    return figure_class()()


def _label(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str) and v.startswith("["):
        return "K" if len(v) > 12 else v
    return str(v)


def design_conditions(result, x_axis: str, y_axis: str) -> dict:
    """Per cell of the (y, x) grid: whether Theorem 1's DoS bound and Lemma 3 hold.

    Uses the cell's scenario (``analyze`` without DoS gives both bounds, cached
    per scenario) and the cell's mean measured ``dos_level`` and
    ``dos_delta_over_tau_D``; the quantizer requirement is reported apart
    (``R_required`` is far off any chart of small R).
    """
    from ..design import analyze

    spec = result.spec
    cells = result.cells()
    xs, ys = spec.axes[x_axis], spec.axes[y_axis]
    t1 = np.full((len(ys), len(xs)), np.nan)
    l3 = np.full_like(t1, np.nan)
    cache = {}
    for cell in spec.cells():
        p = cell.params
        i, j = ys.index(p[y_axis]), xs.index(p[x_axis])
        key = json.dumps({k: v for k, v in cell.scenario.items() if k not in ("R", "sigma", "theta0")},
                         sort_keys=True, default=str)
        if key not in cache:
            rep = analyze(spec.scenario_for(cell.scenario))
            cache[key] = (rep.theorem1_bound, rep.lemma3_bound)
        b1, b3 = cache[key]
        row = cells.iloc[cell.index]
        # Cells pooled over further axes: a condition holds where it holds for all of them.
        t1[i, j] = np.fmin(t1[i, j], float(row["dos_level"] < b1))
        l3[i, j] = np.fmin(l3[i, j], float(row["dos_delta_over_tau_D"] < b3))
    bounds = sorted({v for v in cache.values()})
    return {"theorem1": t1, "lemma3": l3, "bounds": bounds}


def _boundary(c: np.ndarray) -> list:
    """Cell-edge segments separating True from False cells of a (rows, cols) boolean grid
    (cells centred on integer coordinates)."""
    seg = []
    rows, cols = c.shape
    for i in range(rows):
        for j in range(cols - 1):
            if c[i, j] != c[i, j + 1]:
                seg.append(((j + 0.5, i - 0.5), (j + 0.5, i + 0.5)))
    for i in range(rows - 1):
        for j in range(cols):
            if c[i, j] != c[i + 1, j]:
                seg.append(((j - 0.5, i + 0.5), (j + 0.5, i + 0.5)))
    return seg


def heatmap(result, x_axis: str | None = None, y_axis: str | None = None, title: str | None = None):
    """Consensus fraction over two axes (default: the DoS axis across, the other up),
    with the boundaries of Theorem 1's DoS bound and Lemma 3 drawn between cells."""
    axes = [a for a in result.spec.axes if len(result.spec.axes[a]) > 1]
    if len(axes) != 2 and (x_axis is None or y_axis is None):
        raise ValueError(f"a heatmap needs two axes with several values; this study has {axes}")
    if x_axis is None or y_axis is None:
        dos_axes = [a for a in axes if a.startswith("dos.")]
        x_axis = x_axis or (dos_axes[0] if dos_axes else axes[0])
        y_axis = y_axis or next(a for a in axes if a != x_axis)
    spec = result.spec
    grid = result.grid("consensus")
    order = [grid.dims.index(y_axis), grid.dims.index(x_axis)]
    values = np.transpose(grid.values, order + [d for d in range(grid.values.ndim) if d not in order])
    values = values.reshape(values.shape[0], values.shape[1], -1).mean(axis=-1)
    xs, ys = spec.axes[x_axis], spec.axes[y_axis]
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(values, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis",
                   extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5), interpolation="nearest")
    for i in range(len(ys)):
        for j in range(len(xs)):
            ax.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if values[i, j] < 0.5 else "black")
    cond = design_conditions(result, x_axis, y_axis)
    styles = {"theorem1": ("red", "-", "Theorem 1 DoS bound"), "lemma3": ("orange", "--", "Lemma 3 bound")}
    handles = []
    from matplotlib.lines import Line2D

    for name, (color, ls, label) in styles.items():
        c = cond[name] >= 0.5
        segments = _boundary(c)
        for (x0, y0), (x1, y1) in segments:
            ax.plot([x0, x1], [y0, y1], color=color, ls=ls, lw=2.2, solid_capstyle="butt")
        state = "" if segments else (": holds in every cell" if c.all() else ": holds in no cell")
        handles.append(Line2D([], [], color=color, ls=ls, lw=2, label=f"{label}{state}"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7,
              frameon=False)
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs], rotation=45, fontsize=8)
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys], fontsize=8)
    ax.set_xlabel(x_axis)
    ax.set_ylabel(y_axis)
    fig.colorbar(im, ax=ax, label=f"consensus fraction ({len(spec.seeds)} seeds per cell)")
    import textwrap

    b = cond["bounds"]
    note = "; ".join(f"level < {t:.4g}, Δ/τ_D < {l:.4g}" for t, l in b[:3]) + ("; ..." if len(b) > 3 else "")
    text = f"certified side of the lines: {note}; the theorem also needs R ≥ R_required"
    ax.set_title(title or f"{spec.name}: consensus fraction\n" + "\n".join(textwrap.wrap(text, 95)), fontsize=8)
    fig.tight_layout()
    return fig


def curves(result, x_axis: str | None = None, line_axis: str | None = None, confidence: float = 0.95):
    """Consensus fraction against one axis, one line per value of another, with
    Clopper-Pearson bands (the runs of any further axes are pooled)."""
    spec = result.spec
    axes = [a for a in spec.axes if len(spec.axes[a]) > 1]
    if not axes:
        raise ValueError("curves need at least one axis with several values")
    x_axis = x_axis or next((a for a in axes if a.startswith("dos.")), axes[0])
    line_axis = line_axis or next((a for a in axes if a != x_axis), None)
    cells = result.cells(confidence)
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    groups = [(None, cells)] if line_axis is None else list(cells.groupby(line_axis, sort=False))
    numeric_x = all(isinstance(v, (int, float)) for v in spec.axes[x_axis])
    for value, grp in groups:
        grp = grp.groupby(x_axis, sort=False).agg(consensus=("consensus", "sum"), runs=("runs", "sum")).reset_index()
        from .result import proportion_ci

        ci = np.array([proportion_ci(k, n, confidence) for k, n in zip(grp["consensus"], grp["runs"])])
        x = grp[x_axis].to_numpy() if numeric_x else np.arange(len(grp))
        p = grp["consensus"] / grp["runs"]
        label = None if value is None else f"{line_axis} = {_label(value)}"
        (line,) = ax.plot(x, p, marker="o", ms=3, label=label)
        ax.fill_between(x, ci[:, 0], ci[:, 1], color=line.get_color(), alpha=0.2, lw=0)
    if not numeric_x:
        ax.set_xticks(range(len(spec.axes[x_axis])), [_label(v) for v in spec.axes[x_axis]])
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(x_axis)
    ax.set_ylabel("consensus fraction")
    target = spec.thresholds["target"]
    ax.axhline(target, color="gray", ls=":", lw=1, label=f"target {target:g}")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"{spec.name}: consensus fraction, {int(confidence * 100)} % Clopper-Pearson bands", fontsize=9)
    fig.tight_layout()
    return fig


def threshold_figure(result):
    """Every evaluation of every threshold search, with its interval, the target,
    the measured threshold and the certified value."""
    th = result.thresholds
    if not th:
        raise ValueError("the study ran no threshold search")
    fig = _figure()
    n = len(th)
    for q, (kind, t) in enumerate(th.items()):
        ax = fig.add_subplot(1, n, q + 1)
        ev = t.evaluations
        x = np.array([e.value for e in ev])
        p = np.array([e.p for e in ev])
        err = np.array([[e.p - e.ci_low for e in ev], [e.ci_high - e.p for e in ev]])
        ax.errorbar(x, p, yerr=err, fmt="o", ms=3, capsize=2, label="evaluations")
        ax.axhline(t.target, color="gray", ls=":", lw=1, label=f"target {t.target:g}")
        if t.value is not None:
            ax.axvline(t.value, color="C2", lw=1.5, label=f"measured {t.value:g}")
        cert = {"fraction": t.certified.get("fraction"), "level": t.certified.get("level"),
                "R": t.certified.get("R_required"), "gamma2": t.certified.get("gamma2_min")}.get(kind)
        if cert is not None and math.isfinite(cert):
            lim = ax.get_xlim()
            if lim[0] <= cert <= lim[1] * 1.05:
                ax.axvline(cert, color="red", ls="--", lw=1.5, label=f"certified {cert:g}")
            else:
                ax.plot([], [], color="red", ls="--", label=f"certified {cert:g} (off chart)")
        if kind == "R":
            ax.set_xscale("log", base=2)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(kind)
        ax.set_ylabel("consensus probability")
        ax.legend(fontsize=6)
        ax.set_title(f"{kind}: {len(ev)} evaluations", fontsize=8)
    fig.set_size_inches(4.2 * n, 3.6)
    fig.tight_layout()
    return fig
