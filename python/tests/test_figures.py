"""Every figure kind at N = 4, 20 and 10^4: no text off the canvas, agents named, legends off the data."""

import io

import networkx as nx
import numpy as np
import pytest

import qcdos
from qcdos import examples

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402  (after the importorskip)

from qcdos import plot  # noqa: E402

STEPS = 40
SIZES = (4, 20, 10_000)


def _ring_laplacian(N):
    # ring with chords i±1, i±2 (a path for N < 5 would not be circulant with two offsets)
    offsets = [1, 2] if N >= 5 else [1]
    return nx.laplacian_matrix(nx.circulant_graph(N, offsets)).astype(float).tocsr()


def _scenario(kind, N):
    rng = np.random.default_rng(N)
    L = _ring_laplacian(N)
    if kind == "general":  # the paper's second-order agents with their observer
        g = examples.paper_general().scenario
        x0 = rng.uniform(-1, 1, (N, 2))
        return g.replace(laplacian=L, x0=x0, K=0.3 * g.K, name=f"general_{N}")
    if kind == "scalar":
        s = examples.paper_scalar().scenario
        return s.replace(laplacian=L, x0=rng.uniform(-1, 1, N), K=0.2, name=f"scalar_{N}")
    n = 4  # beyond n = 3: the per-agent infinity-norm figure
    return qcdos.Scenario(A=1.02 * np.eye(n), B=np.eye(n), C=np.eye(n), K=0.15 * np.eye(n), laplacian=L,
                          x0=rng.uniform(-1, 1, (N, n)), gamma1=0.9, gamma2=1.1, theta0=1.0, sigma=0.5, R=15,
                          delta_t=0.1, name=f"four_states_{N}")


FIGURE = {"general": plot.figure_general, "scalar": plot.figure_scalar, "four_states": plot.figure_run}


@pytest.fixture(scope="module")
def rendered():
    """Each (kind, N) simulated once (C++ simulator, shared mode) and drawn."""
    dos = qcdos.random_schedule(STEPS * 0.1, 8, 1.2, 3, delta_t=0.1)
    out = {}
    for kind in FIGURE:
        for N in SIZES:
            sc = _scenario(kind, N)
            trace = qcdos.simulate(sc, dos, STEPS, mode="shared")
            fig = FIGURE[kind](trace, sc, dos, title=f"A long human title for the {kind} figure with {N} agents, "
                                                     "written to be wrapped onto more than one line of the page")
            FigureCanvasAgg(fig).draw()  # lay out (constrained layout runs at draw)
            out[kind, N] = (fig, trace, sc)
    return out


def _texts(fig):
    """Visible text artists other than tick labels (those are checked through their axes, below)."""
    from matplotlib.text import Text

    ticks = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.majorTicks + axis.minorTicks:
                ticks.update((id(tick.label1), id(tick.label2)))
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip() and id(t) not in ticks]


def _inside(box, canvas):
    return (box.x0 >= canvas.x0 - 0.5 and box.x1 <= canvas.x1 + 0.5
            and box.y0 >= canvas.y0 - 0.5 and box.y1 <= canvas.y1 + 0.5)


@pytest.mark.parametrize("N", SIZES)
@pytest.mark.parametrize("kind", list(FIGURE))
def test_no_text_outside_the_canvas(rendered, kind, N):
    fig, _, _ = rendered[kind, N]
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    texts = _texts(fig)
    assert len(texts) > 5  # axis labels, title, legend entries
    for t in texts:
        assert _inside(t.get_window_extent(renderer), canvas), (t.get_text(), t.get_window_extent(renderer))
    # an axes' tight box holds the tick labels it draws (those within its view), its labels and legend
    for ax in fig.axes:
        assert _inside(ax.get_tightbbox(renderer), canvas), ax.get_ylabel()
    # the title was wrapped, not cut
    assert "\n" in fig._suptitle.get_text()


@pytest.mark.parametrize("N", SIZES)
@pytest.mark.parametrize("kind", list(FIGURE))
def test_agents_are_named_by_legend_or_colorbar(rendered, kind, N):
    fig, _, _ = rendered[kind, N]
    lead = fig.axes[0]
    legend = lead.get_legend()
    colorbars = [ax for ax in fig.axes if ax.get_ylabel() == r"agent $i$"]
    if N <= plot.LEGEND_MAX_AGENTS:
        assert legend is not None
        labels = [t.get_text() for t in legend.get_texts()]
        assert labels[:N] == [f"agent {i + 1}" for i in range(N)] and labels[N:] == ["DoS (8 intervals)"]
        assert not colorbars
    elif N <= plot.COLORBAR_MAX_AGENTS:
        assert len(colorbars) == 1
        assert colorbars[0].get_ylim() == pytest.approx((1, N))
        assert legend is not None and [t.get_text() for t in legend.get_texts()] == ["DoS (8 intervals)"]
    else:
        assert legend is not None and not colorbars
        labels = [t.get_text() for t in legend.get_texts()]
        assert {"median", "10–90 % of agents", "min–max over agents", "DoS (8 intervals)"} <= set(labels)


@pytest.mark.parametrize("N", SIZES)
@pytest.mark.parametrize("kind", list(FIGURE))
def test_legends_do_not_cover_data(rendered, kind, N):
    fig, _, _ = rendered[kind, N]
    renderer = fig.canvas.get_renderer()
    data_axes = [ax for ax in fig.axes if ax.get_ylabel() != r"agent $i$"]
    legends = [ax.get_legend() for ax in data_axes if ax.get_legend() is not None]
    assert legends
    for leg in legends:
        lb = leg.get_window_extent(renderer)
        for ax in data_axes:
            assert not lb.overlaps(ax.get_window_extent(renderer)), (leg, ax.get_ylabel())


def test_indices_of_different_agents_sit_apart():
    """Agents sending the same value at the same instant are drawn at different abscissae."""
    ex = examples.paper_general()
    trace = qcdos.simulate(ex.scenario, ex.dos, ex.steps)
    fig = plot.figure_general(trace, ex.scenario, ex.dos)
    qhat_ax = fig.axes[3]  # delta^1, delta^2, theta, Qhat^1, Qhat^2
    marker_lines = [ln for ln in qhat_ax.get_lines() if ln.get_linestyle() == "None"]
    N = ex.scenario.N
    assert len(marker_lines) == 2 * N  # delivered and jammed markers per agent
    offsets = []
    for ln in marker_lines[::2]:
        x = np.asarray(ln.get_xdata(), float)
        k = np.round(x / ex.scenario.delta_t)
        offsets.append(float(np.median(x - k * ex.scenario.delta_t)))
    assert len(set(np.round(offsets, 9))) == N
    assert max(offsets) - min(offsets) < ex.scenario.delta_t  # within the instant's width
    # the agents really do send equal values at equal instants, so without the spread they would hide
    z = trace.z[1:, :, 0]
    assert any(len(set(row)) < N for row in z)
    markers = {ln.get_marker() for ln in marker_lines}
    assert len(markers) == N  # one marker shape per agent as well


def test_short_dos_bursts_stay_visible_and_are_not_grid_lines():
    ex = examples.paper_general()
    trace = qcdos.simulate(ex.scenario, None, 100)
    dos = qcdos.periodic(1.0, 0.01, 10.0)  # 10 ms bursts: a tenth of an instant
    fig = plot.figure_general(trace, ex.scenario, dos)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert len(ax.patches) == 10
    renderer = fig.canvas.get_renderer()
    for p in ax.patches:
        # the edge keeps a burst shorter than a pixel visible: at least a pixel wide as drawn
        edge_px = p.get_linewidth() * fig.dpi / 72.0
        assert p.get_window_extent(renderer).width + edge_px >= 1.0
    for a in fig.axes:
        assert not any(line.get_visible() for line in a.xaxis.get_gridlines())  # no vertical grid


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_saves_in_every_format(rendered, fmt, magic):
    fig, _, _ = rendered["scalar", 4]
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=72)
    assert buf.getvalue().startswith(magic)


def test_labels_use_the_paper_style(rendered):
    fig, _, _ = rendered["general", 4]
    assert fig.axes[-1].get_xlabel() == r"time $t = k\Delta$ [s]"
    assert fig.axes[0].get_ylabel() == r"$\delta_i^{1}(k)$"
    tick = fig.axes[0].get_yticklabels()[0]
    assert tick.get_fontfamily() == ["serif"]
    assert tick.get_fontproperties().get_math_fontfamily() == "cm"
    # the style is the figure's own: the global settings are as matplotlib's defaults left them
    assert matplotlib.rcParams["mathtext.fontset"] == matplotlib.rcParamsDefault["mathtext.fontset"]
    assert matplotlib.rcParams["font.family"] == matplotlib.rcParamsDefault["font.family"]


def test_bad_arguments_raise_config_errors():
    ex = examples.paper_scalar()
    trace = qcdos.simulate(ex.scenario, None, 5)
    with pytest.raises(qcdos.errors.ConfigError, match="trace"):
        plot.figure_scalar(None, ex.scenario)
    with pytest.raises(qcdos.errors.ConfigError, match="scenario"):
        plot.figure_scalar(trace, None)
