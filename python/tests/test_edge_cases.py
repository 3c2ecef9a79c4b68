"""Inputs at the edges that once crashed or disagreed: runs that start at exact
consensus or diverge to inf (report, CLI, figures), boolean masks given to the
figures, seeds as arrays/ranges in simulate_many, parameters that the working
float type cannot hold (both backends, the same ConfigError), malformed CSR
lists at the binding boundary, and misuse of Trace.require / Trace.to_npz."""

from __future__ import annotations

import json

import numpy as np
import pytest

from qcdos import _core, cli, examples, simulate_many
from qcdos.errors import ConfigError
from qcdos.simulate import simulate

SCALAR_TOML = """
name = "{name}"
[system]
A = 1.1
B = 1.0
C = 1.0
[graph]
edges = [[0, 1], [1, 2]]
[gains]
K = 0.44
[quantizer]
R = 19
sigma = 0.5
[zoom]
theta0 = 1.0
gamma1 = 0.67
gamma2 = 1.0962
[initial]
x0 = {x0}
C_x0 = 1.0
[simulation]
horizon = {horizon}
[dos]
{dos}
"""


def _write(tmp_path, name, x0, horizon, dos):
    path = tmp_path / f"{name}.toml"
    path.write_text(SCALAR_TOML.format(name=name, x0=x0, horizon=horizon, dos=dos))
    return path


def test_cli_run_at_exact_consensus_reports_it(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    cfg = _write(tmp_path, "same", "[0.5, 0.5, 0.5]", 5.0, 'kind = "none"')
    assert cli.main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 0  # used to crash formatting "nan"
    rep = json.loads((tmp_path / "o" / "report.json").read_text())[cfg.stem]
    out = rep["outcome"]
    assert out["identical_states"] is True and out["consensus"] is True and out["diverged"] is False
    assert out["disagreement_ratio"] == "nan"  # 0/0 stays undefined, and the verdict says why
    assert rep["verdict"][0].startswith("Consensus holds throughout")
    assert (tmp_path / "o" / "same.png").stat().st_size > 0
    assert "Consensus holds throughout" in capsys.readouterr().out


def test_cli_run_that_diverges_to_inf_reports_the_instant(tmp_path):
    pytest.importorskip("matplotlib")
    # 90 % of every second jammed: far beyond the bound, x overflows to inf.
    cfg = _write(tmp_path, "boom", "[1.0, -1.0, 0.5]", 900.0,
                 'kind = "periodic"\nperiod = 1.0\nduty_cycle = 0.9\nphase = 0.05')
    assert cli.main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 0  # the figure used to crash
    rep = json.loads((tmp_path / "o" / "report.json").read_text())[cfg.stem]
    out = rep["outcome"]
    trace_x = np.load(tmp_path / "o" / "boom.npz")["x"]
    first_bad = int(np.flatnonzero(~np.isfinite(trace_x).all(axis=(1, 2)))[0])
    assert out["nonfinite_from"] == first_bad
    assert out["consensus"] is False and out["diverged"] is True and out["identical_states"] is False
    assert rep["verdict"][0] == f"Consensus FAILED: the state became non-finite (inf or NaN) at instant k = {first_bad}."
    assert (tmp_path / "o" / "boom.png").stat().st_size > 0


def test_figures_accept_a_boolean_mask_and_shade_the_same_intervals():
    pytest.importorskip("matplotlib")
    from qcdos import plot

    ex = examples.paper_scalar()
    sc = ex.scenario
    mask = ex.dos.jammed(ex.steps, sc.delta_t)
    tr = simulate(sc, mask, ex.steps)
    from_mask = plot.figure_scalar(tr, sc, mask)
    from_schedule = plot.figure_scalar(tr, sc, ex.dos)
    # One gray span per maximal run of jammed instants (the mask's view of the schedule).
    runs = int(np.sum(mask[1:] & ~mask[:-1]))
    spans = [p for p in from_mask.axes[0].patches]
    assert len(spans) == runs > 0
    assert len(from_schedule.axes[0].patches) > 0


def test_figures_leave_out_values_beyond_the_plot_limit_and_say_so():
    pytest.importorskip("matplotlib")
    from qcdos import plot

    ex = examples.paper_general()
    tr = simulate(ex.scenario, None, 20)
    fig = plot.figure_general(tr, ex.scenario)
    assert not any("not drawn" in t.get_text() for t in fig.axes[0].texts)
    x = tr.x.copy()
    x[10:, 0, 0] = np.inf
    bad = type(tr)(**{**{f: getattr(tr, f) for f in tr.__dataclass_fields__}, "x": x})
    fig = plot.figure_general(bad, ex.scenario)
    assert any("not drawn" in t.get_text() for t in fig.axes[0].texts)
    fig.savefig(__import__("io").BytesIO(), format="png")


@pytest.mark.parametrize("seeds", [np.arange(3), range(3), (0, 1, 2), np.array([0, 1, 2], np.uint64)])
def test_simulate_many_takes_seeds_as_any_sequence(seeds):
    ex = examples.paper_general()
    got = simulate_many(ex.scenario, ex.dos, 40, seeds=seeds, link_loss=0.1)
    want = [simulate(ex.scenario, ex.dos, 40, link_loss=0.1, seed=s) for s in range(3)]
    assert got["ratio"].shape == (3,)
    from qcdos.batch import summarize

    assert np.array_equal(got["ratio"], [summarize(t)["ratio"] for t in want])
    assert len(set(got["ratio"].tolist())) == 3  # three different loss draws


def test_simulate_many_takes_an_object_array_of_schedules():
    ex = examples.paper_general()
    dos = np.empty(2, object)
    dos[0], dos[1] = ex.dos, None
    got = simulate_many(ex.scenario, dos, 40)
    assert got["ratio"].shape == (2,)
    assert got["ratio"][1] == simulate_many(ex.scenario, None, 40)["ratio"][0]


@pytest.mark.parametrize("change, field", [
    (dict(sigma=1e-39, theta0=1e-30), "sigma"),  # subnormal in float32
    (dict(sigma=1e38), "sigma"),                 # (2R+1) sigma overflows float32
    (dict(theta0=1e-300), "theta0"),             # 0 in float32
    (dict(gamma1=1 - 1e-11), "gamma1"),          # 1.0 in float32
])
def test_float32_limits_give_the_same_error_on_every_path(change, field):
    sc = examples.paper_scalar().scenario.replace(**change)
    messages = set()
    for run in (lambda: simulate(sc, None, 5, dtype=np.float32, backend="reference"),
                lambda: simulate(sc, None, 5, dtype=np.float32, mode="faithful"),
                lambda: simulate(sc, None, 5, dtype=np.float32, mode="shared"),
                lambda: simulate_many(sc, None, 5, dtype=np.float32)):
        with pytest.raises(ConfigError) as err:
            run()
        assert err.value.field == field
        messages.add(str(err.value))
    assert len(messages) == 1 and "float32" in messages.pop()
    simulate(sc, None, 5, backend="reference")  # the same scenario runs in float64
    simulate(sc, None, 5)


def test_matrices_beyond_float32_are_named():
    sc = examples.paper_scalar().scenario
    big = sc.replace(K=sc.K * 1e39)
    with pytest.raises(ConfigError) as err:
        simulate(big, None, 3, dtype=np.float32)
    assert err.value.field == "K"


def test_non_monotone_indptr_is_refused_before_reading_indices():
    sc = examples.paper_general().scenario
    with pytest.raises(ConfigError, match="non-decreasing"):
        _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R,
                               np.array([0, 3, 2, 2, 2]), np.array([1, 2]), np.ones(2), sc.x0, 3,
                               np.zeros(4, bool), np.zeros((0, 2)), sc.delta_t)


def test_trace_require_names_unknown_fields_and_npz_names_bad_meta_keys(tmp_path):
    ex = examples.paper_general()
    tr = simulate(ex.scenario, None, 3)
    with pytest.raises(ConfigError, match="unknown per-agent array 'zz'") as err:
        tr.require("zz")
    assert err.value.field == "record"
    tr.require("x", "z", "overflow")  # known and recorded: no error
    tr.meta[("a", 1)] = 2
    with pytest.raises(TypeError, match=r"key \('a', 1\)"):
        tr.to_npz(tmp_path / "t.npz")
