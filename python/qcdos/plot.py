"""Figures of a run, in the style of the paper's Fig. 1 and Fig. 2.

Every function returns a :class:`matplotlib.figure.Figure` (built without
pyplot, so it works headless and in notebooks; save it with ``fig.savefig``).
matplotlib is an optional dependency (``pip install "qcdos[plot]"``); it is
imported only when a function is called, and a missing install raises
:class:`PlotUnavailableError` with that hint.

Panels share the time axis (time [s], instant k at kΔ). DoS intervals of the
schedule are shaded gray in every panel (``dos``: a schedule, the boolean mask
over instants that ``simulate`` also accepts, or None); θ(k) is on a log scale.
Values that are non-finite or beyond 1e200 (a diverged run) are left out of the
drawing, and the first panel says so. Q̂_i(k) is the
value agent i's encoder produced at instant k, 2σ·z_i(k) (with σ = 0.5 it equals
the index z); at jammed instants it is not delivered and drawn as a hollow marker.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PlotUnavailableError", "figure_general", "figure_scalar", "figure_run"]

_HINT = 'plotting needs matplotlib: pip install "qcdos[plot]"'


class PlotUnavailableError(ImportError):
    """matplotlib is not installed (the ``plot`` extra)."""


def _figure_class():
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise PlotUnavailableError(_HINT) from exc
    return Figure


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


def _shade(ax, dos, horizon, label=True):
    if dos is None:
        return
    first = True
    for start, length in dos.intervals:
        if start > horizon:
            break
        end = min(start + max(length, 0.0), horizon)
        if length <= 0:
            ax.axvline(start, color="0.5", lw=0.8, alpha=0.6)
        else:
            ax.axvspan(start, end, color="0.55", alpha=0.3, lw=0,
                       label="DoS" if (label and first) else None)
        first = False


def _agent_colors(N):
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if N <= 10 else "viridis"]
    return [cmap(i if N <= 10 else i / max(N - 1, 1)) for i in range(N)]


def _legend(ax, N, dos_shown):
    if N <= 10:
        ax.legend(loc="upper right", fontsize=7, ncol=min(N + dos_shown, 5), framealpha=0.8)


def _qhat_panel(ax, trace, sigma, R, comp, colors, title):
    t = trace.time[1:]
    jam = np.asarray(trace.jammed[1:], bool)
    trace.require("z")
    N = trace.z.shape[1]
    for i in range(N):
        q = 2.0 * sigma * trace.z[1:, i, comp]
        ax.plot(t[~jam], q[~jam], ".", ms=3.5, color=colors[i], label=f"agent {i + 1}" if N <= 10 else None)
        ax.plot(t[jam], q[jam], "o", ms=3, mfc="none", mew=0.6, color=colors[i], alpha=0.6)
    lim = 2.0 * sigma * R
    ax.axhline(lim, color="k", ls=":", lw=0.8)
    ax.axhline(-lim, color="k", ls=":", lw=0.8)
    ax.set_ylim(-1.25 * lim, 1.25 * lim)
    ax.set_ylabel(title)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker=".", color="k", label="delivered"),
               Line2D([], [], ls="none", marker="o", mfc="none", color="k", label="jammed (not delivered)"),
               Line2D([], [], ls=":", color="k", label=r"$\pm 2\sigma R$")]
    ax.legend(handles=handles, loc="upper left", fontsize=7, ncol=3, framealpha=0.8)


def _theta_panel(ax, trace):
    ax.semilogy(trace.time, trace.theta, color="k", lw=1.2, label=r"$\theta(k)$")
    ax.set_ylabel(r"$\theta(k)$")


def _base(nrows, height=1.9, width=7.0):
    Figure = _figure_class()
    fig = Figure(figsize=(width, height * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True)
    return fig, np.atleast_1d(axes)


def _finish(fig, axes, trace, dos, title, clipped=False):
    horizon = trace.time[-1]
    dos = _schedule(dos, trace.delta_t)
    if clipped:
        axes[0].text(0.01, 0.02, f"values that are non-finite or beyond {_PLOT_LIMIT:.0e} are not drawn",
                     transform=axes[0].transAxes, fontsize=7, color="firebrick")
    for ax in axes:
        if ax.get_yscale() == "log":  # the log locator's ticks reach decades beyond the top limit
            lo, hi = ax.get_ylim()
            if hi > _PLOT_LIMIT:
                ax.set_ylim(lo, _PLOT_LIMIT)
        _shade(ax, dos, horizon, label=ax is axes[0])
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_xlim(0, horizon)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def figure_general(trace, scenario, dos=None, title=None):
    """Fig. 1 of the paper: δ_i^1(k), δ_i^2(k) (one panel per state component), θ(k), Q̂_i(k).

    ``Q̂_i`` panels show every component of 2σ·z_i; the dotted lines are the
    largest value the quantizer can send, ±2σR.
    """
    _figure_class()  # matplotlib first: a clear hint when it is missing
    n = trace.x.shape[2]
    N = trace.x.shape[1]
    colors = _agent_colors(N)
    fig, axes = _base(n + 1 + n)
    delta, clipped = _drawable(trace.delta)
    for c in range(n):
        ax = axes[c]
        for i in range(N):
            ax.plot(trace.time, delta[:, i, c], color=colors[i], lw=1.1,
                    label=f"agent {i + 1}" if N <= 10 else None)
        ax.set_ylabel(rf"$\delta_i^{{{c + 1}}}(k)$")
    _theta_panel(axes[n], trace)
    for c in range(n):
        _qhat_panel(axes[n + 1 + c], trace, scenario.sigma, scenario.R, c, colors,
                    rf"$\hat Q_i^{{{c + 1}}}(k)$" if n > 1 else r"$\hat Q_i(k)$")
    _finish(fig, axes, trace, dos, title, clipped)
    _legend(axes[0], N, dos is not None)
    return fig


def figure_scalar(trace, scenario, dos=None, title=None):
    """Fig. 2 of the paper: |δ_i(k)| (log scale), θ(k), Q̂_i(k)."""
    _figure_class()  # matplotlib first: a clear hint when it is missing
    N = trace.x.shape[1]
    colors = _agent_colors(N)
    fig, axes = _base(3)
    d, clipped = _drawable(np.abs(trace.delta[:, :, 0]))
    for i in range(N):
        axes[0].semilogy(trace.time, np.where(d[:, i] > 0, d[:, i], np.nan), color=colors[i], lw=1.1,
                         label=f"agent {i + 1}" if N <= 10 else None)
    axes[0].set_ylabel(r"$|\delta_i(k)|$")
    _theta_panel(axes[1], trace)
    _qhat_panel(axes[2], trace, scenario.sigma, scenario.R, 0, colors, r"$\hat Q_i(k)$")
    _finish(fig, axes, trace, dos, title, clipped)
    _legend(axes[0], N, dos is not None)
    return fig


def figure_run(trace, scenario, dos=None, title=None):
    """Figure for any scenario: Fig. 2 style for scalar agents, Fig. 1 style up to n = 3.

    Larger states get max_i ||δ_i(k)||_inf (log), θ(k) and the largest |Q̂| per instant.
    """
    _figure_class()  # matplotlib first: a clear hint when it is missing
    n = trace.x.shape[2]
    if n == 1:
        return figure_scalar(trace, scenario, dos, title)
    if n <= 3:
        return figure_general(trace, scenario, dos, title)
    fig, axes = _base(3)
    d, clipped = _drawable(trace.disagreement())
    axes[0].semilogy(trace.time, d, color="k", lw=1.1)
    axes[0].set_ylabel(r"$\max_i \|\delta_i(k)\|_\infty$")
    _theta_panel(axes[1], trace)
    trace.require("z")
    q = 2.0 * scenario.sigma * np.abs(trace.z[1:]).max(axis=(1, 2))
    axes[2].step(trace.time[1:], q, where="post", color="k", lw=1.0)
    axes[2].axhline(2.0 * scenario.sigma * scenario.R, color="k", ls=":", lw=0.8)
    axes[2].set_ylabel(r"$\max_i |\hat Q_i(k)|$")
    return _finish(fig, axes, trace, dos, title, clipped)
