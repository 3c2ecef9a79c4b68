"""The design summary never calls a bound satisfied when a condition it rests on fails;
the instant-count criterion at its edges; spectra that double precision cannot compute."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import qcdos
from qcdos.config import load_config
from qcdos.design import DesignReport, DosConstants, analyze, laplacian_eigenvalues
from qcdos.dos import periodic
from qcdos.errors import ConfigError
from qcdos.examples import STAR_LAPLACIAN, Example, paper_general
from qcdos.report import build_report, critical_fraction, dump_json, run_example, to_markdown
from qcdos.scenario import Scenario

ROOT = Path(__file__).resolve().parents[2]
RING = ROOT / "examples" / "ring_double_integrator.toml"


@pytest.fixture(scope="module")
def ring():
    """The ring example (rho(A) = 1 with a Jordan block, so C_A = inf), simulated and reported."""
    ex = load_config(RING)
    trace, rep, des = run_example(ex)
    return ex, trace, rep, des


# ----------------------------------------------------------------- the ring: C_A = inf, Lemma 3 fails


def test_ring_design_does_not_establish_the_theorem1_bound(ring):
    _, _, _, des = ring
    # The inequality 1/T + Delta/tau_D < -ln g1/(ln g2 - ln g1) holds on its own ...
    assert des.dos_level == pytest.approx(0.15) and des.theorem1_bound == pytest.approx(0.201995, abs=1e-6)
    assert des.conditions["DoS consensus bound"] is True
    # ... but Theorem 1 rests on Lemma 3, which fails (C_A = inf, frequency bound 0).
    assert not des.constants["C_A"].finite and des.conditions["Delta/tau_D < lemma3_bound"] is False
    assert des.established("DoS consensus bound") is False
    unmet = des.unmet_prerequisites["DoS consensus bound"]
    assert "Delta/tau_D < lemma3_bound fails" in unmet
    assert any(u.startswith("C_A = inf") for u in unmet)
    table = des.to_table()
    line = next(ln for ln in table.splitlines() if ln.strip().startswith("DoS consensus bound"))
    assert "NOT established" in line and "C_A = inf" in line and not line.rstrip().endswith("holds")
    assert any("Theorem 1 does not establish it" in n for n in des.notes)
    # the quantizer requirement is undefined and the table says why
    assert des.conditions["quantizer range R sufficient"] is None and des.quantizer_rhs is None
    assert any("C_A infinite" in n and "quantizer requirement" in n for n in des.notes)


def test_ring_design_round_trips_with_its_unmet_prerequisites(ring):
    des = ring[3]
    back = DesignReport.from_json(des.to_json())
    assert back.unmet_prerequisites == des.unmet_prerequisites
    assert back.established("DoS consensus bound") is False
    assert back.to_table() == des.to_table()


def test_ring_report_verdict_says_which_condition_fails(ring):
    _, _, rep, _ = ring
    text = " ".join(rep["verdict"])
    assert "below the theoretical sufficient bound" not in text
    sentence = next(s for s in rep["verdict"] if "DoS bound" in s)
    assert sentence.startswith("No sufficient DoS bound is established: Theorem 1 does not apply here")
    assert "Delta/tau_D < lemma3_bound fails" in sentence and "C_A = inf" in sentence
    assert rep["design"]["unmet_prerequisites"]["DoS consensus bound"]
    md = to_markdown({"ring": rep})
    assert "below the theoretical sufficient bound" not in md and "No sufficient DoS bound" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| condition: DoS consensus bound |"))
    assert "NOT established" in row and "C_A = inf" in row and "| True |" not in row
    assert "| unmet_prerequisites |" not in md  # shown in the condition's row, not as a raw dict


def test_ring_critical_fraction_is_one_with_its_reason(ring):
    _, trace, rep, _ = ring
    u = rep["unquantized"]
    assert u["rho_A"] == 1.0
    # rho(J)^S * 1^U < 1 for every S >= 1: the formula -ln rho(J) / (0 - ln rho(J)) is exactly 1.
    assert u["critical_fraction"] == 1.0
    assert u["critical_fraction_reason"].startswith("rho(A) = 1")
    assert u["permits_consensus"] is (u["jammed_fraction"] < 1.0) is True
    json.loads(dump_json(rep))  # strict JSON: no inf/nan tokens
    sentence = next(s for s in rep["verdict"] if s.startswith("Instant count"))
    assert "critical fraction 1.0000 [rho(A) = 1" in sentence


# ----------------------------------------------------------------- a bound that does hold is still reported


def test_paper_general_bound_is_established_and_reported_as_such():
    ex = paper_general()
    des = analyze(ex.scenario, DosConstants(eta=1.0, tau_D=1.0, kappa=0.1, T=20.0), C_x0=1.0)
    assert des.conditions["Delta/tau_D < lemma3_bound"] is True
    assert des.conditions["DoS consensus bound"] is True
    assert des.established("DoS consensus bound") is True and des.unmet_prerequisites == {}
    line = next(ln for ln in des.to_table().splitlines() if ln.strip().startswith("DoS consensus bound"))
    assert line.rstrip().endswith("holds")


# ----------------------------------------------------------------- rho(A) = 1 for a scalar agent


def _scalar_unit_example():
    """x(k+1) = x(k) + u(k) on the star: rho(A) = 1, rho(J) = 0.76; Proposition 2 assumes |A| > 1."""
    sc = Scenario(A=1.0, B=1.0, C=1.0, K=0.44, F=None, laplacian=STAR_LAPLACIAN, x0=[1.0, -0.6, 0.3, -0.9],
                  gamma1=0.8, gamma2=1.05, theta0=1.0, sigma=0.5, R=19, delta_t=0.1)
    dos = periodic(2.0, 0.2, 20.0, phase=0.55)
    return Example("scalar_unit", sc, dos, 200, 20.0, 1.0, "scalar agent with A = 1")


def test_scalar_rho_a_one_does_not_claim_proposition2():
    ex = _scalar_unit_example()
    des = analyze(ex.scenario, ex.dos, C_x0=1.0, horizon=20.0)
    assert des.route == "proposition2" and des.violated("scalar_unstable")
    assert des.conditions["DoS consensus bound"] is True  # the inequality (67) alone
    assert des.dos_level < des.scalar_consensus_bound
    assert des.established("DoS consensus bound") is False
    assert des.unmet_prerequisites["DoS consensus bound"] == ["|A| > 1 fails (Proposition 2's standing assumption)"]
    trace = qcdos.simulate(ex.scenario, ex.dos, ex.steps, backend="reference")
    rep = build_report(ex, trace, des)
    sentence = next(s for s in rep["verdict"] if "(67)" in s)
    assert sentence.startswith("No sufficient DoS bound is established: Proposition 2 does not apply here")
    assert "|A| > 1 fails" in sentence
    assert rep["unquantized"]["critical_fraction"] == 1.0
    assert rep["unquantized"]["critical_fraction_reason"].startswith("rho(A) = 1")


# ----------------------------------------------------------------- the instant-count criterion at its edges


def test_critical_fraction_formula_and_its_edges():
    crit, reason, always = critical_fraction(0.66, 1.1)
    assert crit == pytest.approx(-math.log(0.66) / (math.log(1.1) - math.log(0.66)), rel=1e-15)
    assert reason == "" and always is None
    # rho(A) = 1: exactly 1, and the formula's value just above 1 tends to it
    assert critical_fraction(0.9, 1.0)[0] == 1.0
    assert critical_fraction(0.9, 1.0 + 1e-9)[0] == pytest.approx(1.0, abs=1e-7)
    # rho(J) = 0: one success suffices; the limit of the formula is 1
    crit, reason, _ = critical_fraction(0.0, 1.5)
    assert crit == 1.0 and "rho(J) = 0" in reason
    assert critical_fraction(1e-300, 1.5)[0] == pytest.approx(1.0, abs=1e-3)
    # rho(A) < 1: no critical fraction, every fraction permits
    crit, reason, always = critical_fraction(0.5, 0.9)
    assert math.isnan(crit) and always is True and "rho(A) = 0.9 < 1" in reason
    # rho(J) >= 1: no verdict
    crit, reason, always = critical_fraction(1.0, 1.2)
    assert math.isnan(crit) and always is None and "rho(J) = 1 >= 1" in reason


# ----------------------------------------------------------------- spectra double precision cannot compute


def _laplacian(weights: np.ndarray) -> np.ndarray:
    return np.diag(weights.sum(axis=1)) - weights


def _ring_weights(N: int, heavy: float) -> np.ndarray:
    W = np.zeros((N, N))
    for i in range(N):
        W[i, (i + 1) % N] = W[(i + 1) % N, i] = 1.0
    W[0, 1] = W[1, 0] = heavy
    return W


def test_edge_weight_1e308_is_refused_as_overflow_not_as_disconnected():
    with pytest.raises(ConfigError, match="overflow double precision") as err:
        laplacian_eigenvalues(_laplacian(_ring_weights(4, 1e308)))
    assert err.value.field == "laplacian"
    assert "disconnected" not in str(err.value) and "1e+308" in str(err.value)
    sc = Scenario(A=1.1, B=1.0, C=1.0, K=0.44, F=None, laplacian=_laplacian(np.array([[0, 1e308], [1e308, 0]])),
                  x0=[1.0, -1.0], gamma1=0.7, gamma2=1.2, theta0=1.0, sigma=0.5, R=19, delta_t=0.1)
    with pytest.raises(ConfigError, match="overflow double precision"):
        analyze(sc)


def test_weights_spanning_many_orders_are_not_called_disconnected():
    with pytest.raises(ConfigError, match="the graph is connected") as err:
        laplacian_eigenvalues(_laplacian(_ring_weights(4, 1e200)))
    assert "the graph is disconnected" not in str(err.value) and "1e+200" in str(err.value)
    # a genuinely disconnected graph is still called disconnected
    W = np.zeros((4, 4))
    W[0, 1] = W[1, 0] = W[2, 3] = W[3, 2] = 1.0
    with pytest.raises(ConfigError, match="the graph is disconnected"):
        laplacian_eigenvalues(_laplacian(W))
