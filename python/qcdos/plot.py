"""Figures of a run, in the style of the paper's Fig. 1 and Fig. 2.

Every function returns a :class:`matplotlib.figure.Figure` (built without
pyplot, so it works headless and in notebooks); save it with
``fig.savefig(path, dpi=200)`` in any format matplotlib writes (PNG, SVG,
PDF...). matplotlib is an optional dependency (``pip install "qcdos[plot]"``);
it is imported only when a function is called, and a missing install raises
:class:`PlotUnavailableError` with that hint.

What the panels show
--------------------
* Panels share the time axis, time t = kΔ in seconds. θ(k) is on a log scale.
* DoS intervals of the schedule are shaded gray in every panel (``dos``: a
  schedule, the boolean mask over instants that ``simulate`` also accepts, or
  None). Every interval keeps a visible edge however short it is, and the
  grid has no vertical lines, so a burst never looks like a grid line.
* Q̂_i(k) is the value agent i's encoder produced at instant k, 2σ·z_i(k)
  (with σ = 0.5 it equals the index z). Filled markers were delivered, hollow
  ones were produced at a jammed instant and never arrived. The markers of
  the agents at one instant are spread over that instant's width, so equal
  indices of different agents stay visible side by side. The dotted lines
  are ±2σR, the largest value the quantizer can send.
* Values that are non-finite or beyond 1e200 (a diverged run) are left out of
  the drawing, and the first panel says so.

How agents are told apart (N agents)
------------------------------------
* N <= 10 (:data:`LEGEND_MAX_AGENTS`): one colour and marker per agent, named in a legend.
* N <= 64 (:data:`COLORBAR_MAX_AGENTS`): agents coloured by index, with a colorbar.
* more: the distribution over agents per instant, as bands (min–max and the
  10–90 % quantiles) around the median, named in a legend.

Legends sit to the right of their panel, never on the data; the title is
wrapped to the figure's width. Labels use LaTeX-like mathtext (Computer
Modern) and a serif font, close to the paper.
"""

from __future__ import annotations

import textwrap

import numpy as np

__all__ = ["PlotUnavailableError", "LEGEND_MAX_AGENTS", "COLORBAR_MAX_AGENTS",
           "figure_general", "figure_scalar", "figure_run"]

_HINT = 'plotting needs matplotlib: pip install "qcdos[plot]"'

#: Up to this many agents, each has its own colour and marker, named in a legend.
LEGEND_MAX_AGENTS = 10
#: Up to this many agents, each is drawn, coloured by index, with a colorbar;
#: beyond it the figure shows quantile bands over the agents.
COLORBAR_MAX_AGENTS = 64

# Close to the paper: serif text, Computer Modern mathtext, small sizes for a one-column figure.
_STYLE = {
    "font.family": "serif",
    "font.serif": ["DejaVu Serif", "Times New Roman", "Times"],
    "mathtext.fontset": "cm",
    "font.size": 9,
    "axes.labelsize": 9,
    "axes.titlesize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7.5,
    "axes.linewidth": 0.7,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
}

_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
# DoS spans: light gray as in the paper. Their edge has the face's colour, so a burst
# narrower than a pixel still shows as a light stripe, never as a dark grid-like line.
_DOS_FACE = "0.82"
_DOS_EDGE = "0.82"
_WIDTH = 7.5  # inches


class PlotUnavailableError(ImportError):
    """matplotlib is not installed (the ``plot`` extra)."""


def _matplotlib():
    try:
        import matplotlib
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise PlotUnavailableError(_HINT) from exc
    return matplotlib, Figure


def figure_class():
    return _matplotlib()[1]


def _schedule(dos, delta_t):
    """``dos`` as simulate() accepts it: None, a schedule, or a boolean mask over instants."""
    if dos is None or hasattr(dos, "intervals"):
        return dos
    from .dos import DosSchedule

    return DosSchedule.from_steps(dos, delta_t)


# Log axes cannot place ticks near the float range's end (decades past it
# overflow), and non-finite values have no place on any axis: such values are
# left out of the drawing and the figure says so (see _finish).
_PLOT_LIMIT = 1e200


def _drawable(values):
    v = np.array(values, dtype=np.float64)
    bad = ~np.isfinite(v) | (np.abs(v) > _PLOT_LIMIT)
    v[bad] = np.nan
    return v, bool(bad.any())


def _regime(N: int) -> str:
    if N <= LEGEND_MAX_AGENTS:
        return "legend"
    return "colorbar" if N <= COLORBAR_MAX_AGENTS else "bands"


def _agent_colors(N):
    matplotlib = _matplotlib()[0]
    if N <= LEGEND_MAX_AGENTS:
        cmap = matplotlib.colormaps["tab10"]
        return [cmap(i) for i in range(N)]
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(i / max(N - 1, 1)) for i in range(N)]


def _shade(ax, dos, horizon, label=True):
    """Gray spans for the DoS intervals; an edge of the same gray keeps bursts shorter than a pixel visible."""
    if dos is None:
        return
    shown = [(a, b) for a, b in dos.intervals if a <= horizon]
    name = f"DoS ({len(shown)} interval{'s' if len(shown) != 1 else ''})"
    first = True
    for start, length in shown:
        end = min(start + max(length, 0.0), horizon)
        if length <= 0:
            ax.axvline(start, color=_DOS_EDGE, lw=0.8, zorder=0)
        else:
            ax.axvspan(start, end, facecolor=_DOS_FACE, edgecolor=_DOS_EDGE, lw=0.6, zorder=0,
                       label=name if (label and first) else None)
        first = False


def _bands(ax, t, values, color, log=False, label_prefix=""):
    """Median, 10–90 % and min–max over agents (axis 1) per instant."""
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(values)
        v = np.where(finite, values, np.nan)
        if log:
            v = np.where(v > 0, v, np.nan)
        rows = np.isfinite(v).any(axis=1)
        lo = np.full(len(t), np.nan)
        p10, med, p90, hi = lo.copy(), lo.copy(), lo.copy(), lo.copy()
        if rows.any():
            vr = v[rows]
            lo[rows], hi[rows] = np.nanmin(vr, axis=1), np.nanmax(vr, axis=1)
            p10[rows], med[rows], p90[rows] = np.nanpercentile(vr, [10, 50, 90], axis=1)
    ax.fill_between(t, lo, hi, color=color, alpha=0.18, lw=0, label=f"{label_prefix}min–max over agents")
    ax.fill_between(t, p10, p90, color=color, alpha=0.38, lw=0, label=f"{label_prefix}10–90 % of agents")
    ax.plot(t, med, color=color, lw=1.0, label=f"{label_prefix}median")


def _draw_order(N, regime):
    """Agents in index order for a legend; for a colorbar a scrambled (golden-ratio) order, so
    that no end of the colormap lies on top everywhere just because its agents come last."""
    if regime == "legend":
        return range(N)
    return np.argsort((np.arange(N) * 0.6180339887498949) % 1.0, kind="stable")


def _agent_lines(ax, t, values, colors, regime, log=False):
    """One line per agent (legend/colorbar regimes) or bands (many agents)."""
    N = values.shape[1]
    if regime == "bands":
        _bands(ax, t, values, "C0", log=log)
        return
    lw = 1.1 if regime == "legend" else 0.6
    for i in _draw_order(N, regime):
        y = values[:, i]
        if log:
            y = np.where(y > 0, y, np.nan)
        ax.plot(t, y, color=colors[i], lw=lw, label=f"agent {i + 1}" if regime == "legend" else None)
    if log:
        ax.set_yscale("log")


def _qhat_values(trace, sigma, comp):
    trace.require("z")
    z = trace.z[1:].astype(np.float64)
    if comp is None:  # the largest component per agent, signed as that component
        idx = np.abs(z).argmax(axis=2)
        z = np.take_along_axis(z, idx[:, :, None], axis=2)[:, :, 0]
    else:
        z = z[:, :, comp]
    return 2.0 * sigma * z


def _qhat_panel(ax, trace, q, R, sigma, colors, regime, ylabel):
    """Q̂ per agent and instant: dodged markers (filled delivered, hollow jammed) or bands."""
    t = trace.time[1:]
    jam = np.asarray(trace.jammed[1:], bool)
    N = q.shape[1]
    lim = 2.0 * sigma * R
    from matplotlib.lines import Line2D

    if regime == "bands":
        _bands(ax, t, q, "C0")
        handles = []
    else:
        # Spread the agents over 0.8 of an instant, so equal values of different agents sit side by side.
        width = 0.9 * trace.delta_t
        offsets = (np.arange(N) - (N - 1) / 2.0) * (width / max(N, 1))
        # Marker size from the room one agent has at one instant on the ~6 in wide axis: neighbours
        # may touch, but each agent keeps its own horizontal place.
        room_pt = 6.0 * 72.0 * width / max(N, 1) / max(t[-1] + trace.delta_t, trace.delta_t)
        ms = float(np.clip(room_pt * 3.0, 1.8, 4.0))
        for i in _draw_order(N, regime):
            marker = _MARKERS[i % len(_MARKERS)] if regime == "legend" else "o"
            ti = t + offsets[i]
            ax.plot(ti[~jam], q[~jam, i], ls="none", marker=marker, ms=ms, mew=0, color=colors[i])
            ax.plot(ti[jam], q[jam, i], ls="none", marker=marker, ms=ms, mfc="none", mew=0.5, color=colors[i])
        handles = [Line2D([], [], ls="none", marker="o", color="0.2", mew=0, label="delivered"),
                   Line2D([], [], ls="none", marker="o", mfc="none", mew=0.6, color="0.2",
                          label="jammed (not delivered)")]
    ax.axhline(lim, color="k", ls=":", lw=0.9)
    ax.axhline(-lim, color="k", ls=":", lw=0.9)
    ax.set_ylim(-1.2 * lim, 1.2 * lim)
    if float(2.0 * sigma).is_integer():  # Q̂ takes integer values only: integer ticks
        from matplotlib.ticker import MaxNLocator

        ax.yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 5, 10], integer=True))
    ax.set_ylabel(ylabel)
    handles.append(Line2D([], [], ls=":", color="k", lw=0.9, label=r"$\pm 2\sigma R$"))
    if regime == "bands":
        band_handles, _ = ax.get_legend_handles_labels()
        handles = band_handles + handles
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


def _theta_panel(ax, trace):
    ax.semilogy(trace.time, trace.theta, color="k", lw=1.1)
    ax.set_ylabel(r"$\theta(k)$")


def _base(nrows, height=1.75):
    matplotlib, Figure = _matplotlib()
    with matplotlib.rc_context(_STYLE):
        fig = Figure(figsize=(_WIDTH, height * nrows + 0.9), layout="constrained")
        axes = fig.subplots(nrows, 1, sharex=True)
    return fig, np.atleast_1d(axes)


def _wrap_title(title, fontsize):
    # Average serif glyph about 0.52 em wide; keep a margin so nothing reaches the canvas edge.
    chars = max(20, int(_WIDTH * 72.0 / (fontsize * 0.56)))
    return "\n".join(textwrap.wrap(title, chars))


def _finish(fig, axes, trace, dos, title, regime, clipped=False, legend_axis=0):
    matplotlib = _matplotlib()[0]
    horizon = trace.time[-1]
    dos = _schedule(dos, trace.delta_t)
    with matplotlib.rc_context(_STYLE):
        if clipped:
            axes[0].text(0.01, 0.03, f"values that are non-finite or beyond {_PLOT_LIMIT:.0e} are not drawn",
                         transform=axes[0].transAxes, fontsize=7, color="firebrick")
        for ax in axes:
            if ax.get_yscale() == "log":  # the log locator's ticks reach decades beyond the top limit
                lo, hi = ax.get_ylim()
                if hi > _PLOT_LIMIT:
                    ax.set_ylim(lo, _PLOT_LIMIT)
            _shade(ax, dos, horizon, label=ax is axes[legend_axis])
            ax.grid(True, axis="y", lw=0.3, ls=":", color="0.6")
            ax.set_xlim(0, horizon)
        axes[-1].set_xlabel(r"time $t = k\Delta$ [s]")
        N = trace.x.shape[1]
        if regime == "colorbar":
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import Normalize

            sm = ScalarMappable(norm=Normalize(1, N), cmap=matplotlib.colormaps["viridis"])
            fig.colorbar(sm, ax=list(axes), location="right", shrink=0.5, aspect=30, pad=0.01,
                         label=r"agent $i$")
        lead = axes[legend_axis]
        handles, labels = lead.get_legend_handles_labels()
        if regime == "legend":  # agents by colour and by the marker their Q̂ uses
            from matplotlib.lines import Line2D

            colors = _agent_colors(N)
            dos_entries = [(h, lab) for h, lab in zip(handles, labels) if lab.startswith("DoS")]
            handles = [Line2D([], [], color=colors[i], lw=1.1, marker=_MARKERS[i % len(_MARKERS)], ms=3.5)
                       for i in range(N)] + [h for h, _ in dos_entries]
            labels = [f"agent {i + 1}" for i in range(N)] + [lab for _, lab in dos_entries]
        if handles:
            lead.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                        frameon=False, ncol=1)
        if title:
            fig.suptitle(_wrap_title(title, 10), fontsize=10)
    return fig


def _check_trace(trace, scenario):
    from .errors import ConfigError

    if trace is None or not hasattr(trace, "x"):
        raise ConfigError("trace", f"must be a qcdos.Trace, got {type(trace).__name__}")
    if scenario is None or not hasattr(scenario, "sigma"):
        raise ConfigError("scenario", f"must be a qcdos.Scenario, got {type(scenario).__name__}")


def figure_general(trace, scenario, dos=None, title=None):
    """Fig. 1 of the paper: δ_i^1(k), δ_i^2(k) (one panel per state component), θ(k), Q̂_i(k).

    Parameters
    ----------
    trace : Trace
        The run (its ``z`` must be recorded).
    scenario : Scenario
        Supplies σ and R for the Q̂ panels.
    dos : DosSchedule, boolean mask or None
        The attack to shade (as given to ``simulate``).
    title : str, optional
        Figure title, wrapped to the figure's width.

    Returns
    -------
    matplotlib.figure.Figure
        ``n + 1 + n`` panels for n state components.
    """
    _matplotlib()  # matplotlib first: a clear hint when it is missing
    _check_trace(trace, scenario)
    n = trace.x.shape[2]
    N = trace.x.shape[1]
    regime = _regime(N)
    colors = _agent_colors(N)
    fig, axes = _base(n + 1 + n)
    delta, clipped = _drawable(trace.delta)
    matplotlib = _matplotlib()[0]
    with matplotlib.rc_context(_STYLE):
        for c in range(n):
            _agent_lines(axes[c], trace.time, delta[:, :, c], colors, regime)
            axes[c].set_ylabel(rf"$\delta_i^{{{c + 1}}}(k)$")
        _theta_panel(axes[n], trace)
        for c in range(n):
            _qhat_panel(axes[n + 1 + c], trace, _qhat_values(trace, scenario.sigma, c), scenario.R, scenario.sigma,
                        colors, regime, rf"$\hat Q_i^{{{c + 1}}}(k)$" if n > 1 else r"$\hat Q_i(k)$")
    return _finish(fig, axes, trace, dos, title, regime, clipped)


def figure_scalar(trace, scenario, dos=None, title=None):
    """Fig. 2 of the paper: |δ_i(k)| (log scale), θ(k), Q̂_i(k).

    Parameters
    ----------
    trace, scenario, dos, title
        As in :func:`figure_general`.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels.
    """
    _matplotlib()  # matplotlib first: a clear hint when it is missing
    _check_trace(trace, scenario)
    N = trace.x.shape[1]
    regime = _regime(N)
    colors = _agent_colors(N)
    fig, axes = _base(3)
    d, clipped = _drawable(np.abs(trace.delta[:, :, 0]))
    matplotlib = _matplotlib()[0]
    with matplotlib.rc_context(_STYLE):
        _agent_lines(axes[0], trace.time, d, colors, regime, log=True)
        axes[0].set_yscale("log")
        axes[0].set_ylabel(r"$|\delta_i(k)|$")
        _theta_panel(axes[1], trace)
        _qhat_panel(axes[2], trace, _qhat_values(trace, scenario.sigma, 0), scenario.R, scenario.sigma, colors,
                    regime, r"$\hat Q_i(k)$")
    return _finish(fig, axes, trace, dos, title, regime, clipped)


def figure_run(trace, scenario, dos=None, title=None):
    """Figure for any scenario: Fig. 2 style for scalar agents, Fig. 1 style up to n = 3.

    Larger states get ||δ_i(k)||_inf per agent (log), θ(k) and, per agent,
    Q̂ of its largest component.

    Parameters
    ----------
    trace, scenario, dos, title
        As in :func:`figure_general`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _matplotlib()  # matplotlib first: a clear hint when it is missing
    _check_trace(trace, scenario)
    n = trace.x.shape[2]
    if n == 1:
        return figure_scalar(trace, scenario, dos, title)
    if n <= 3:
        return figure_general(trace, scenario, dos, title)
    N = trace.x.shape[1]
    regime = _regime(N)
    colors = _agent_colors(N)
    fig, axes = _base(3)
    d, clipped = _drawable(np.abs(trace.delta).max(axis=2))
    matplotlib = _matplotlib()[0]
    with matplotlib.rc_context(_STYLE):
        _agent_lines(axes[0], trace.time, d, colors, regime, log=True)
        axes[0].set_yscale("log")
        axes[0].set_ylabel(r"$\|\delta_i(k)\|_\infty$")
        _theta_panel(axes[1], trace)
        _qhat_panel(axes[2], trace, _qhat_values(trace, scenario.sigma, None), scenario.R, scenario.sigma, colors,
                    regime, r"$\hat Q_i(k)$, largest component")
    return _finish(fig, axes, trace, dos, title, regime, clipped)
