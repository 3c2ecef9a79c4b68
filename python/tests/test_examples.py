"""The paper's Section IV examples: DoS statistics as printed, design numbers, outcomes."""

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from qcdos.batch import summarize
from qcdos.config import load_config
from qcdos.design import consensus_gain, spectral_radius
from qcdos.errors import ConfigError
from qcdos.examples import STAR_LAPLACIAN, paper_general, paper_general_neutral, paper_scalar
from qcdos.simulate import simulate
from qcdos.report import run_example

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_star_spectrum():
    assert np.allclose(np.linalg.eigvalsh(STAR_LAPLACIAN), [0, 1, 1, 4], atol=1e-12)


@pytest.mark.parametrize("make, n, xi, horizon, steps", [(paper_general, 15, 1.9, 10.0, 100),
                                                         (paper_scalar, 28, 20.5, 25.0, 250)])
def test_dos_statistics_match_paper(make, n, xi, horizon, steps):
    ex = make()
    st = ex.dos.statistics(ex.horizon, ex.scenario.delta_t)
    assert (ex.horizon, ex.steps) == (horizon, steps)
    assert st.n == n
    assert st.jammed_time == pytest.approx(xi, abs=1e-9)
    assert ex.C_x0 >= np.abs(ex.scenario.x0).max()


def test_general_design_and_outcome():
    ex = paper_general()
    trace, rep, design = run_example(ex)
    assert design.rho_J == pytest.approx(0.8146, abs=1e-4)
    assert design.rho_A == pytest.approx(1.2731, abs=1e-4)
    assert rep["outcome"]["overflow_count"] == 0
    assert rep["outcome"]["consensus"] is True
    assert rep["outcome"]["disagreement_ratio"] < 1e-2
    assert rep["outcome"]["max_abs_index"] <= 5
    assert rep["dos"]["jammed_instants"] == int(trace.jammed.sum()) == 21
    # the same count from the schedule's intervals in exact arithmetic (instant k at k/10 s;
    # a drawn start is never within the grid tolerance of an instant)
    tenth = Fraction(1, 10)
    exact = sum(any(Fraction(s) <= k * tenth < Fraction(s) + Fraction(l) for s, l in ex.dos.intervals)
                for k in range(1, ex.steps + 1))
    assert exact == 21
    assert rep["design"]["R_below_theorem1_factor"] == pytest.approx(rep["design"]["R_required"] / 5)
    assert rep["design"]["R_below_theorem1_factor"] > 100


def test_scalar_outcome_consistent_with_instant_count():
    ex = paper_scalar()
    trace, rep, design = run_example(ex)
    u, o = rep["unquantized"], rep["outcome"]
    U = int(trace.jammed.sum())
    S = ex.steps - U
    assert u["jammed"] == U == rep["dos"]["jammed_instants"]
    crit = -math.log(0.66) / (math.log(1.1) - math.log(0.66))
    assert u["critical_fraction"] == pytest.approx(crit, rel=1e-9)
    assert crit == pytest.approx(0.8134, abs=1e-4)
    assert u["predicted_factor"] == pytest.approx(0.66 ** S * 1.1 ** U, rel=1e-9)
    # seed 0 jams 208 of 250 instants: above the critical fraction, so not even unquantized
    # consensus is possible -- and the simulation fails accordingly
    assert U / ex.steps > crit and u["permits_consensus"] is False
    assert u["predicted_factor"] > 1
    assert o["consensus"] is False and o["disagreement_ratio"] > 1
    assert o["max_abs_index"] <= 19


def test_unquantized_prediction_exact_for_scalar():
    """rho(J)^S a^U is exact per mode when the agents exchange their exact states."""
    ex = paper_scalar()
    jam = ex.dos.jammed(ex.steps, 0.1)
    x = ex.scenario.x0[:, 0].copy()
    L = STAR_LAPLACIAN
    for k in range(1, ex.steps + 1):
        x = 1.1 * x if jam[k] else 1.1 * x - 0.44 * (L @ x)  # u acts one step later; same mode factor
    d0 = ex.scenario.x0[:, 0] - ex.scenario.x0[:, 0].mean()
    # the star's modes all have |1.1 - 0.44 lambda| = 0.66, so ||delta|| scales exactly
    U = int(jam.sum())
    factor = 0.66 ** (ex.steps - U) * 1.1 ** U
    assert np.linalg.norm(x - x.mean()) == pytest.approx(factor * np.linalg.norm(d0), rel=1e-6)  # float rounding of 0.44*4


@pytest.mark.parametrize("stem, make", [("paper_general", paper_general), ("paper_scalar", paper_scalar)])
def test_toml_matches_python_example(stem, make):
    a, b = load_config(EXAMPLES / f"{stem}.toml"), make()
    assert a.dos == b.dos
    for f in ("A", "B", "C", "K", "x0"):
        assert np.array_equal(getattr(a.scenario, f), getattr(b.scenario, f)), f
    assert np.array_equal(np.asarray(a.scenario.laplacian), STAR_LAPLACIAN)
    for f in ("theta0", "sigma", "R", "gamma1", "gamma2", "delta_t"):
        assert getattr(a.scenario, f) == getattr(b.scenario, f), f
    assert (a.steps, a.horizon, a.C_x0) == (b.steps, b.horizon, b.C_x0)


def test_ring_gains_are_stabilizing():
    ex = load_config(EXAMPLES / "ring_double_integrator.toml")
    sc = ex.scenario
    assert sc.N == 20
    lam = np.linalg.eigvalsh(sc.laplacian)
    rho_J = max(spectral_radius(sc.A - li * sc.B @ sc.K) for li in lam[1:])
    assert rho_J < 1 and rho_J < sc.gamma1
    assert spectral_radius(sc.A - sc.F @ sc.C) < 1
    trace, rep, _ = run_example(ex)
    assert rep["outcome"]["overflow_count"] == 0
    assert rep["outcome"]["consensus"] is True
    assert rep["dos"]["jammed_fraction"] == pytest.approx(0.1)


def test_neutral_variant_keeps_the_paper_example_but_its_growing_mode():
    base, ex = paper_general(3).scenario, paper_general_neutral(3)
    sc = ex.scenario
    assert spectral_radius(sc.A) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(sc.A * spectral_radius(base.A), base.A, rtol=0, atol=1e-12)
    # K is the calculator's consensus gain for this A (rho(J) = 0.6 < gamma1); the paper's 4.2 I is not
    assert np.array_equal(sc.K, consensus_gain(sc.A, sc.B, sc.laplacian))
    rho_J = max(spectral_radius(sc.A - lam * sc.B @ sc.K) for lam in (1.0, 4.0))
    assert rho_J == pytest.approx(0.6, abs=1e-9)
    assert max(spectral_radius(sc.A - lam * sc.B @ base.K) for lam in (1.0, 4.0)) > sc.gamma1
    for name in ("B", "C", "F", "x0"):
        assert np.array_equal(getattr(sc, name), getattr(base, name)), name
    assert (sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R) == (base.gamma1, base.gamma2, base.theta0, base.sigma,
                                                                base.R)
    # the paper's DoS density (15 bursts and 1.9 s per 10 s) over the longer horizon
    st = ex.dos.statistics(ex.horizon, sc.delta_t)
    assert (ex.horizon, ex.steps, st.n) == (30.0, 300, 45)
    assert st.jammed_time == pytest.approx(5.7, abs=1e-9)


def test_neutral_variant_stays_resolved_and_reaches_consensus_over_long_horizons():
    # what the variant is for: the paper's example loses the disagreement to rounding
    # within 120 instants while it is still above 1e-6 of the initial one; the variant keeps
    # it resolved until it is itself at rounding level (1e-15 of the initial one)
    ex = paper_general_neutral(0, horizon=60.0)
    s = summarize(simulate(ex.scenario, ex.dos, ex.steps))
    assert s["outcome"] == "converged", s
    assert s["resolution_lost_from"] > 300 and s["disagreement_resolved"] < 1e-12 * s["disagreement0"], s
    paper = paper_general(0)
    lost = summarize(simulate(paper.scenario, paper.dos, 120))
    assert 0 < lost["resolution_lost_from"] < 120 and lost["disagreement_resolved"] > 1e-6 * lost["disagreement0"]


@pytest.mark.parametrize("horizon", [0.5, 2e6, float("nan"), True, "30", 30.05])
def test_neutral_variant_refuses_a_bad_horizon(horizon):
    with pytest.raises(ConfigError, match="horizon"):
        paper_general_neutral(horizon=horizon)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "0", None])
def test_neutral_variant_refuses_a_bad_seed(seed):
    with pytest.raises(ConfigError, match="seed"):
        paper_general_neutral(seed)
