"""Inputs at the edges that once crashed or disagreed: runs that start at exact
consensus or diverge to inf (report, CLI, figures), boolean masks given to the
figures, seeds as arrays/ranges in simulate_many, parameters that the working
float type cannot hold (both backends, the same ConfigError), malformed CSR
lists at the binding boundary, and misuse of Trace.require / Trace.to_npz."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import qcdos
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


def test_figures_accept_a_boolean_mask_and_shade_the_jammed_instants():
    """A schedule is drawn as its attack intervals, a mask as runs of jammed
    instants, so the two figures' spans differ; both must cover every jammed
    instant kΔ and no free one (a free instant may only touch a span's edge)."""
    pytest.importorskip("matplotlib")
    from qcdos import plot

    ex = examples.paper_scalar()
    sc = ex.scenario
    mask = ex.dos.jammed(ex.steps, sc.delta_t)
    tr = simulate(sc, mask, ex.steps)
    from_mask = plot.figure_scalar(tr, sc, mask)
    from_schedule = plot.figure_scalar(tr, sc, ex.dos)
    t = np.arange(ex.steps + 1) * sc.delta_t
    tol = 1e-9
    for fig, expected_spans in ((from_mask, int(np.sum(mask[1:] & ~mask[:-1]))), (from_schedule, None)):
        ax = fig.axes[0]
        spans = [(v[:, 0].min(), v[:, 0].max()) for v in
                 (p.get_patch_transform().transform(p.get_path().vertices) for p in ax.patches)]
        if expected_spans is not None:  # the mask: one gray span per maximal run of jammed instants
            assert len(spans) == expected_spans > 0
        inside = np.array([any(a - tol <= tk <= b + tol for a, b in spans) for tk in t])
        interior = np.array([any(a + tol < tk < b - tol for a, b in spans) for tk in t])
        assert inside[mask].all()
        assert not interior[~mask].any()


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
    (dict(gamma2=1e39), "gamma2"),               # inf in float32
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


@pytest.mark.parametrize("mode", ["faithful", "shared"])
def test_agent_without_neighbours_is_refused_in_both_modes(mode):
    # Such an agent cannot tell success from DoS: faithful mode's firmware would
    # count every instant a success, shared mode would follow the DoS (they
    # disagreed on θ before this check). Scenario refuses such graphs already.
    A, B, C, K = (np.array([[v]]) for v in (1.1, 1.0, 1.0, 0.44))
    jam = np.zeros(11, bool)
    jam[3:6] = True
    iv = np.array([[0.25, 0.3]])
    for indptr, indices in ((np.array([0, 0]), np.array([], np.int64)),             # N = 1
                            (np.array([0, 1, 2, 2]), np.array([1, 0]))):            # agent 2 isolated
        N = len(indptr) - 1
        with pytest.raises(ConfigError, match="at least one neighbour"):
            _core.simulate_network(A, B, C, None, K, 0.67, 1.0962, 1.0, 0.5, 19, indptr, indices,
                                   np.ones(len(indices)), np.arange(1.0, N + 1).reshape(N, 1), 10, jam, iv, 0.1,
                                   mode=mode)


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


# ----------------------------------------------------------------- θ's upper clamp

def _scalar_pair(**kw):
    from qcdos import Scenario

    base = dict(A=1.1, B=1.0, C=1.0, K=0.44, laplacian=[[1, -1], [-1, 1]], x0=[1e-3, -1e-3], gamma1=0.67,
                gamma2=1.4, theta0=1.0, sigma=4.0, R=19)
    base.update(kw)
    return Scenario(**base)


@pytest.mark.parametrize("dtype, jammed", [(np.float64, 2200), (np.float32, 300)])
def test_long_dos_clamps_theta_so_that_decoders_stay_finite(dtype, jammed):
    from qcdos.scenario import theta_upper_clamp

    sc = _scalar_pair()
    mask = np.zeros(jammed + 21, bool)
    mask[1:jammed + 1] = True  # theta * 1.4^jammed would overflow; then 20 successful instants
    upper = theta_upper_clamp(sc.R, dtype(sc.sigma), dtype)
    assert upper < np.float64(1) / np.finfo(dtype).tiny  # sigma = 4: below the type's own bound
    runs = [simulate(sc, mask, jammed + 20, dtype=dtype, mode=m) for m in ("faithful", "shared")]
    runs.append(simulate(sc, mask, jammed + 20, dtype=dtype, backend="reference"))
    for t in runs:
        assert t.theta.max() == upper and t.meta["zoom_guard"] is not None
        assert np.isfinite(t.xtilde).all() and np.isfinite(t.u).all()  # was NaN: Inf * 0 in the decoders
        assert not t.copy_mismatches.any()
    faithful, shared, reference = runs
    assert faithful.equals(reference)  # the loss-recovery protocol, implemented twice
    # Both DoS runs are longer than the full profile's verification window (256
    # instants): the first packets after them cannot be verified, both slots go
    # stale for one instant and are refreshed (docs/recovery.md). Up to that
    # instant faithful mode is shared mode's (the paper's) scheme bit for bit.
    k1 = jammed + 1
    assert faithful.sync_mismatches[k1] == 2 and faithful.sync_mismatches.sum() == 2
    assert faithful.stale_links[k1 + 1:].sum() == 0
    np.testing.assert_array_equal(faithful.x[:k1 + 1], shared.x[:k1 + 1])
    np.testing.assert_array_equal(faithful.theta[:k1], shared.theta[:k1])


def test_theta0_above_the_clamp_is_refused_by_every_path():
    from qcdos.scenario import theta_upper_clamp

    upper = float(theta_upper_clamp(19, 4.0, np.float64))
    sc = _scalar_pair(theta0=upper * 1.5)  # the reviewer's 4e307 with sigma = 4
    for run in (lambda: simulate(sc, None, 3), lambda: simulate(sc, None, 3, mode="shared"),
                lambda: simulate(sc, None, 3, backend="reference"), lambda: simulate_many(sc, None, 3)):
        with pytest.raises(ConfigError) as err:
            run()
        assert err.value.field == "theta0" and "sigma=4.0" in str(err.value)
    simulate(_scalar_pair(theta0=upper), None, 3)  # at the clamp itself: accepted


def test_zoom_parameter_binding_takes_the_upper_clamp():
    import qcdos

    upper = qcdos.ZoomParameter.upper_clamp_for(19, 4.0)
    from qcdos.scenario import theta_upper_clamp

    assert upper == theta_upper_clamp(19, 4.0, np.float64)
    assert qcdos.ZoomParameterF32.upper_clamp_for(19, 4.0) == theta_upper_clamp(19, 4.0, np.float32)
    z = qcdos.ZoomParameter(1.0, 0.5, 2.0, upper=upper)
    assert z.upper_clamp == upper
    for _ in range(1100):
        z.update(False)
    assert z.theta == upper
    assert qcdos.ZoomParameter(1.0, 0.5, 2.0).upper_clamp == qcdos.ZoomParameter.max_theta
    with pytest.raises(ConfigError) as err:
        qcdos.ZoomParameter(1.0, 0.5, 2.0, upper=1e-320)
    assert err.value.field == "upper"
    with pytest.raises(ConfigError) as err:
        qcdos.ZoomParameter(2.0 * upper, 0.5, 2.0, upper=upper)
    assert err.value.field == "theta0"


@pytest.mark.parametrize("R", [0, -1, 1 << 23, 1 << 30])
def test_index_bits_outside_the_quantizer_range(R):
    import qcdos

    with pytest.raises(ConfigError) as err:
        _core.index_bits(R)
    assert err.value.field == "R"
    with pytest.raises(ConfigError):
        qcdos.packet_size(2, R)
    assert _core.index_bits(_core.MAX_R) == 24 and _core.index_bits(5) == 4


@pytest.mark.parametrize("n, w, v", [(3, 1, 1), (3, 2, 2), (4, 2, 1)])
def test_run_time_size_kernels_match_the_reference_bit_for_bit(n, w, v):
    # n >= 3 runs the Eigen::Dynamic instantiation (sums left to right, as the
    # reference does); fixed-size firmware of these sizes would round differently
    # (docs/embedded.md), the simulator does not.
    from qcdos import Scenario

    rng = np.random.default_rng(n * 10 + w)
    sc = Scenario(A=np.eye(n) + 0.05 * rng.standard_normal((n, n)), B=0.1 * rng.standard_normal((n, w)),
                  C=rng.standard_normal((v, n)), K=0.1 * rng.standard_normal((w, n)),
                  F=0.1 * rng.standard_normal((n, v)), laplacian=[[2, -1, -1], [-1, 2, -1], [-1, -1, 2]],
                  x0=rng.uniform(-1, 1, (3, n)), gamma1=0.9, gamma2=1.2, theta0=2.0, sigma=0.5, R=20)
    jam = np.zeros(201, bool)
    jam[5::7] = True
    f = simulate(sc, jam, 200)
    r = simulate(sc, jam, 200, backend="reference")
    assert f.meta["kernel"].startswith("faithful<double,X,X,X")
    assert np.array_equal(f.x, r.x) and np.array_equal(f.z, r.z) and np.array_equal(f.xtilde, r.xtilde)
    assert np.abs(f.z).max() > 0  # the quantizer did work
    assert simulate(sc, jam, 200, mode="shared").equals(f)


# ----------------------------------------------------------------- design calculator and TOML files

def test_analyze_handles_one_step_consensus():
    # consensus_gain on a complete graph gives K = A / (N B): rho(J) = 0 exactly
    from qcdos import Scenario
    from qcdos.design import analyze, consensus_gain

    L3 = np.array([[2.0, -1, -1], [-1, 2, -1], [-1, -1, 2]])
    K = consensus_gain(1.1, 1.0, L3)
    sc = Scenario(A=1.1, B=1.0, C=1.0, K=K, laplacian=L3, x0=[1, 0, -1], gamma1=0.5, gamma2=1.05, theta0=1,
                  sigma=0.5, R=5)
    rep = analyze(sc)  # used to fail: math.log(0)
    assert rep.rho_J == pytest.approx(0.0, abs=1e-15)
    # Theorem 1's bound -ln(gamma1) / (ln(gamma2) - ln(gamma1)) by hand: ln 2 / (ln 1.05 + ln 2)
    by_hand = math.log(2.0) / (math.log(1.05) + math.log(2.0))
    assert by_hand == pytest.approx(0.934239508880, rel=1e-11)
    assert rep.theorem1_bound == pytest.approx(by_hand, rel=1e-12)
    # (67)'s own term L / (ln(a/gamma2) + L), L = ln(gamma1/rho_J), tends to 1 as rho_J -> 0
    # (at rho_J = 1e-12 it is already 0.998 > 0.934), so the minimum is Theorem 1's bound.
    L = math.log(0.5 / 1e-12)
    assert 0.99 < L / (math.log(1.1 / 1.05) + L) < 1.0
    assert rep.scalar_consensus_bound == pytest.approx(by_hand, rel=1e-12)


def test_analyze_reports_overflowing_constants_instead_of_raising():
    from qcdos.design import DosConstants, analyze

    ex = examples.paper_general()
    rep = analyze(ex.scenario, DosConstants(eta=5000, tau_D=1e9, kappa=0.0, T=1e9), C_x0=1.0)
    assert rep.C_1 == np.inf  # C_A^eta overflows: an infinite constant, not an OverflowError
    assert rep.quantizer_rhs == np.inf and rep.R_required is None
    assert [name for name, _ in rep.violations] == ["quantizer_range"]
    assert rep.conditions["quantizer range R sufficient"] is False
    scalar = examples.paper_scalar().scenario.replace(gamma2=1.05)
    rep = analyze(scalar, DosConstants(eta=1, tau_D=1e9, kappa=5000.0, T=1e9), C_x0=1.0)
    assert rep.C_6 == np.inf and rep.C_7 == np.inf and 0 < rep.gamma4 < 1
    assert [name for name, _ in rep.violations] == ["quantizer_range"]
    rep.to_json()  # the infinite values serialise


@pytest.mark.parametrize("dt", [0, -0.1, "0.1", float("nan"), True])
def test_max_consecutive_losses_checks_delta_t(dt):
    from qcdos.design import DosConstants, max_consecutive_losses

    with pytest.raises(ConfigError) as err:
        max_consecutive_losses(DosConstants(1, 1.0, 0.5, 2.0), dt)
    assert err.value.field == "delta_t"
    assert max_consecutive_losses(DosConstants(1, 1.0, 0.5, 2.0), 0.1) >= 1


def test_consensus_gain_says_why_it_failed():
    from qcdos.design import consensus_gain
    from qcdos.errors import DesignError

    with pytest.raises(DesignError, match="did not converge within max_iter = 50"):
        consensus_gain(1.6666, 1.0, examples.STAR_LAPLACIAN, max_iter=50)  # slow near the limit 1.66667
    with pytest.raises(DesignError, match="singular"):
        consensus_gain([[1.1, 0], [0, 0.5]], [[1, 1], [0, 0]], examples.STAR_LAPLACIAN)  # dependent inputs


def _config(change):
    import copy
    import tomllib

    from qcdos.config import parse_config

    base = tomllib.loads((__import__("pathlib").Path(__file__).parents[2] / "examples" / "paper_general.toml")
                         .read_text())
    d = copy.deepcopy(base)
    change(d)
    return parse_config(d, "x.toml")


@pytest.mark.parametrize("change, key", [
    (lambda d: d["dos"].__setitem__("kind", ["random"]), "dos.kind"),          # used to be a TypeError
    (lambda d: d["simulation"].__setitem__("horizon", 0.1), "simulation.horizon"),  # was labelled dos.horizon
    (lambda d: d["simulation"].__setitem__("horizon", 1.47), "simulation.horizon"),  # not a multiple of 0.1 s
    (lambda d: d["graph"].__setitem__("edges", [[0, 1], [0, 2], [0, 3], [3, 2**40]]), "graph.edges"),  # no N x N
])
def test_config_errors_name_the_key(change, key):
    with pytest.raises(ConfigError) as err:
        _config(change)
    assert err.value.field == key


def test_config_edges_give_a_sparse_laplacian_for_large_graphs():
    import scipy.sparse as sp

    N = 2500
    ring = [[i, (i + 1) % N] for i in range(N)]

    def change(d):
        d["graph"] = {"edges": ring}
        d["initial"]["x0"] = [[np.sin(i), np.cos(i)] for i in range(N)]

    ex = _config(change)
    assert sp.issparse(ex.scenario.laplacian) and ex.scenario.N == N
    L = ex.scenario.laplacian.toarray()
    assert np.array_equal(np.diag(L), np.full(N, 2.0)) and L.sum() == 0
    tr = simulate(ex.scenario, ex.dos, 5, mode="shared")
    assert np.isfinite(tr.x).all()
    small = _config(lambda d: None)  # the shipped example: a dense array, as before
    assert isinstance(small.scenario.laplacian, np.ndarray)


def test_close_but_distinct_eigenvalues_are_not_called_defective():
    from qcdos.design import transient_constant

    near = transient_constant(np.diag([1.2, 1.2 * (1 - 1e-6)]))  # diagonal: the true constant is 1
    assert near.finite and near.lower <= 1.0 <= near.upper  # an enclosure (slow to close), not "no constant"
    assert "defective" not in near.reason
    for jordan in ([[1.2, 1.0], [0, 1.2]], [[1.0, 1e-3], [0, 1.0]], [[1, 1, 0], [0, 1, 1], [0, 0, 1.0]]):
        t = transient_constant(np.array(jordan))
        assert not t.finite and "defective" in t.reason


def test_observer_gain_with_dependent_outputs():
    from qcdos.design import observer_gain, spectral_radius

    A = np.array([[1.1, 0.1], [0.2, 1.1]])
    C = np.array([[1.0, 2.0], [2.0, 4.0]])  # the second output repeats the first: (A, C) is observable
    F = observer_gain(A, C, 0.5)
    assert F.shape == (2, 2) and spectral_radius(A - F @ C) <= 0.5 * (1 + 1e-6)
    # independent outputs: the gain is what place_poles gives for C itself, as before
    import scipy.signal

    C1 = np.array([[1.0, 0.0], [0.0, 1.0]])
    poles = 0.5 * (1.0 - np.arange(2) / 4.0)
    assert np.array_equal(observer_gain(A, C1, 0.5), np.real(scipy.signal.place_poles(A.T, C1.T, poles).gain_matrix.T))


def _ring_oscillators(N):
    import networkx as nx

    from qcdos import Scenario
    from qcdos.design import consensus_gain, observer_gain

    h = 0.1
    A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    B, C = h * np.eye(2), np.array([[1.0, 0.0]])
    L = nx.laplacian_matrix(nx.cycle_graph(N)).astype(float).toarray()
    return Scenario(A=A, B=B, C=C, K=consensus_gain(A, B, L), F=observer_gain(A, C, 0.5), laplacian=L,
                    x0=np.random.default_rng(0).uniform(-1, 1, (N, 2)), gamma1=0.97, gamma2=1.5, theta0=2.0,
                    sigma=0.5, R=20)


def test_c_j_block_by_block_for_large_networks(monkeypatch):
    from qcdos import design

    # N = 200 rotating agents: the whole 200 x 200 J used to need a 65536-matrix grid (tens of GB)
    rep = design.analyze(_ring_oscillators(200), None, C_x0=1.0)
    assert rep.constants["C_J"].finite and 1.0 <= rep.C_J < 1.001
    # block by block gives a certified upper bound close to the whole-matrix value
    small = _ring_oscillators(30)
    whole = design.analyze(small, None, C_x0=1.0).constants["C_J"]
    monkeypatch.setattr(design.transient, "_BLOCKWISE_FROM", 0)
    blocks = design.analyze(small, None, C_x0=1.0).constants["C_J"]
    assert whole.lower <= blocks.upper and blocks.lower <= whole.upper
    assert blocks.upper == pytest.approx(whole.upper, rel=2e-4)


# ----------------------------------------------------------------- from the docs review

def test_packet_size_checks_n_like_decode_packet():
    for n in (-1, 256):  # the full profile's n is one byte
        with pytest.raises(ConfigError, match=r"state size in \[0, 255\]") as err:
            qcdos.packet_size(n, 5)
        assert err.value.field == "n"
    assert qcdos.packet_size(255, 5) == 15 + (255 * 4 + 7) // 8 + 2
    assert qcdos.packet_size(2, 5) == 18  # 15 header + 1 (2 x 4 bits) + 2 CRC (packet format version 2, full)


@pytest.mark.parametrize("field, kw", [("theta0", dict(theta0=1e308)), ("theta0", dict(theta0=1e-320)),
                                       ("sigma", dict(sigma=1e-310)), ("sigma", dict(sigma=1e306, R=1000))])
def test_agent_model_names_the_parameter_outside_its_domain(field, kw):
    args = dict(gamma1=0.5, gamma2=1.2, theta0=1.0, sigma=0.5, R=5)
    args.update(kw)
    with pytest.raises(ConfigError) as err:
        qcdos.AgentModel(np.eye(2), np.eye(2), np.array([[1.0, 0.0]]), np.eye(2), np.array([[0.1], [0.1]]), **args)
    assert err.value.field == field


def test_lazy_submodules_after_a_plain_import():
    # A fresh interpreter: in this one other tests imported them already.
    code = ("import qcdos; assert callable(qcdos.config.load_config); assert qcdos.plot.__name__ == 'qcdos.plot'; "
            "assert qcdos.report.__name__ == 'qcdos.report'; "
            "import sys; assert 'qcdos.cli' not in sys.modules; qcdos.cli; assert 'qcdos.cli' in sys.modules\n"
            "assert {'cli', 'config', 'plot', 'report', 'simulate'} <= set(dir(qcdos))\n"
            "try:\n    qcdos.no_such_name\nexcept AttributeError as e:\n    assert 'no_such_name' in str(e)\n"
            "else:\n    raise SystemExit('no AttributeError')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("backend", ["cpp", "reference"])
def test_steps_must_fit_the_packets_32_bit_instant_counter(backend):
    ex = examples.paper_general()
    with pytest.raises(ConfigError, match=r"< 2\^32 - 1") as err:
        simulate(ex.scenario, None, 2**32 - 1, backend=backend)  # refused before any allocation
    assert err.value.field == "steps"
    assert simulate(ex.scenario, None, 2, backend=backend).x.shape[0] == 3
