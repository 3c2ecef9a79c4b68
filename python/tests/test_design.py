"""Tests of qcdos.design: the paper's Section IV numbers, constants vs brute force, refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qcdos.design import (
    DesignReport,
    DosConstants,
    analyze,
    consensus_gain,
    laplacian_eigenvalues,
    max_consecutive_losses,
    observer_gain,
    scalar_dos_bound,
    scalar_gamma2,
    spectral_radius,
    transient_constant,
)
from qcdos.dos import DosSchedule, random_schedule
from qcdos.errors import ConfigError, DesignError
from qcdos.scenario import Scenario

# Star graph, spectrum {0, 1, 1, 4}: the paper only cites its graph (docs/reproduce.md lists this choice).
STAR = np.array([[3, -1, -1, -1], [-1, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]], dtype=float)
# A graph with spectrum {0, 1, 3, 4}: the path-like graph 1-2, 2-3, 2-4, 3-4 ... built from its spectrum.
_U = np.linalg.qr(np.column_stack([np.ones(4), np.random.default_rng(0).standard_normal((4, 3))]))[0]
L134 = None  # built below from a real graph to keep zero-pattern semantics
# The "paw"-free graph with edges (1,2),(2,3),(3,4),(4,1),(1,3) has spectrum {0, 2, 4, 4}; instead use
# edges (1,2),(1,3),(1,4),(2,3): spectrum {0, 1, 3, 4}.
L134 = np.array([[3, -1, -1, -1], [-1, 2, -1, 0], [-1, -1, 2, 0], [-1, 0, 0, 1]], dtype=float)

A_G = np.array([[1.1162, 0.1109], [0.2218, 1.1162]])
B_G = np.array([[0.1052, 0.0053], [0, 0.1052]])
C_G = np.array([[1.0, 2.0]])
K_G = np.diag([4.2, 4.2])
F_G = np.array([[0.2757], [0.2134]])


def general(lap=STAR, **kw):
    args = dict(A=A_G, B=B_G, C=C_G, K=K_G, laplacian=lap, x0=np.ones((4, 2)), gamma1=0.85, gamma2=1.4,
                theta0=1.0, sigma=1.0, R=5, F=F_G, delta_t=0.1)
    args.update(kw)
    return Scenario(**args)


def scalar(**kw):
    args = dict(A=1.1, B=1.0, C=1.0, K=0.44, laplacian=STAR, x0=np.ones(4), gamma1=0.67, gamma2=1.0962,
                theta0=1.0, sigma=1.0, R=19, F=None, delta_t=0.1)
    args.update(kw)
    return Scenario(**args)


# The example's DoS averages (Sec. IV): 15 transitions and 1.9 s of DoS in 10 s.
DOS_G = DosConstants(eta=1.0, tau_D=10 / 15, kappa=0.5, T=10 / 1.9)


def brute(M, K):
    """max_{0<=k<=K} ||M^k|| / rho^k by plain repeated products."""
    r = spectral_radius(M)
    Mn = M / r
    P = np.eye(M.shape[0])
    best = 1.0
    for _ in range(K):
        P = P @ Mn
        best = max(best, np.linalg.norm(P, 2))
    return best


# ----------------------------------------------------------------------------- Section IV, general


@pytest.mark.parametrize("lap", [STAR, L134], ids=["star_0114", "spec_0134"])
def test_general_example_printed_numbers(lap):
    assert np.allclose(laplacian_eigenvalues(lap), [0, 1, 1, 4] if lap is STAR else [0, 1, 3, 4])
    r = analyze(general(lap))
    assert round(r.rho_J, 4) == 0.8146
    # Printed 1.2731; the printed A gives 1.27304 (the paper presumably rounded A, not rho). docs/theory.md.
    assert r.rho_A == pytest.approx(1.27304, abs=1e-5)
    assert abs(r.rho_A - 1.2731) < 1e-4
    assert round(r.C_J, 4) == 1.1070
    assert round(r.C_A, 4) == 1.0607
    assert r.C_A == pytest.approx(3 / (2 * math.sqrt(2)), rel=1e-12)  # closed form for this A
    assert round(r.rho_observer, 2) == 0.81
    assert round(r.gamma0, 4) == 0.9583
    # theorem1_bound is the printed 0.3257; the Lemma-3 formula gives 0.2651, not the printed 0.3257.
    assert round(r.theorem1_bound, 4) == 0.3257
    assert r.theorem1_bound == pytest.approx(-math.log(0.85) / (math.log(1.4) - math.log(0.85)), rel=1e-14)
    assert round(r.lemma3_bound, 4) == 0.2651
    assert r.lemma3_bound == pytest.approx(-math.log(r.gamma0) / math.log(r.C_A * r.C_J), rel=1e-14)
    assert r.route == "theorem1"
    assert r.constants["C_A"].exact and r.constants["C_J"].exact
    assert not r.violations


def test_cJ_is_not_max_of_per_block_constants():
    # C_J normalises every block by rho(J), not by its own spectral radius: the lambda=4 block
    # alone has constant 1.7496 but contributes less than 1.1070.
    J4 = A_G - 4 * B_G @ K_G
    assert transient_constant(J4).value == pytest.approx(brute(J4, 3000), rel=1e-9)
    assert round(transient_constant(J4).value, 4) == 1.7496
    # C_J by plain products: max over the blocks J_i = A - lambda_i B K (lambda in {1, 1, 4},
    # the star) and k of ||J_i^k|| / rho(J)^k, with rho(J) the largest block radius.
    blocks = [A_G - lam * B_G @ K_G for lam in (1.0, 4.0)]
    rho_J = max(spectral_radius(M) for M in blocks)
    by_products = 1.0
    for M in blocks:
        P = np.eye(2)
        for _ in range(3000):
            P = P @ (M / rho_J)
            by_products = max(by_products, np.linalg.norm(P, 2))
    assert analyze(general()).C_J == pytest.approx(by_products, rel=1e-9)
    assert by_products < transient_constant(J4).value


def test_infinity_norm_does_not_reproduce_printed_constants():
    # Documented choice: the 2-norm gives 1.0607/1.1070; the inf-norm would give 1.2071/1.2909.
    def sup_inf(M, K=400):
        r = spectral_radius(M)
        P, best = np.eye(2), 1.0
        for _ in range(K):
            P = P @ (M / r)
            best = max(best, np.abs(P).sum(axis=1).max())
        return best
    assert round(sup_inf(A_G), 4) == 1.2071
    assert round(sup_inf(A_G - B_G @ K_G), 4) == 1.2909


def test_general_example_dos_schedule_and_quantizer():
    sched = random_schedule(10.0, 15, 1.9, rng=7, delta_t=0.1)
    r = analyze(general(), sched, C_x0=1.0, horizon=10.0)
    assert r.dos_n == 15
    assert r.dos_jammed_time == pytest.approx(1.9, abs=1e-9)
    assert r.tau_D == pytest.approx(10 / 15)
    assert round(r.delta_over_tau_D, 2) == 0.15
    assert round(r.dos_level, 2) == 0.34
    # As the paper says: (bound Lemma 3) holds, (DoS bound) 0.3257 does not.
    assert r.conditions["Delta/tau_D < lemma3_bound"] is True
    assert r.conditions["DoS consensus bound"] is False
    assert r.violated("dos_consensus")
    assert r.M_observed is not None and r.M_bound >= r.M_observed
    fit = sched.fit(10 / 15, 10 / 1.9, horizon=10.0, delta_t=0.1)
    assert r.eta == pytest.approx(fit.eta, rel=1e-12) and r.kappa == pytest.approx(fit.kappa, rel=1e-9)


def test_general_example_theorem1_quantizer_with_stated_choices():
    # The paper does not give C_x0, theta0, sigma, eta; our stated choice: C_x0 = theta0 = sigma = 1, eta = 1.
    r = analyze(general(), DOS_G, C_x0=1.0)
    g3 = (r.C_A * r.C_J) ** 0.15 * r.gamma0
    assert r.gamma3 == pytest.approx(g3, rel=1e-14)
    assert r.C_1 == pytest.approx(r.C_A * r.C_J, rel=1e-14)
    C3 = max(2 * r.C_1, r.C_1 * r.C_A * r.norm_L / (1 - g3) * (1 / 0.85 ** 2 + r.C_2 / 0.85))
    assert r.C_3 == pytest.approx(C3, rel=1e-12)
    nAFC = np.linalg.norm(A_G - F_G @ C_G, 2)
    C5 = math.sqrt((C3 * r.norm_L + r.norm_H / 0.85 + r.norm_P * r.C_2) ** 2 + nAFC ** 2 * r.C_2 ** 2)
    assert r.C_5 == pytest.approx(C5, rel=1e-12)
    assert r.zeta == pytest.approx(max(1, r.C_4 * np.abs(np.hstack([A_G, F_G @ C_G])).sum(1).max() / 1.4))
    assert r.quantizer_rhs == pytest.approx(r.zeta * C5 * math.sqrt(8), rel=1e-12)
    assert r.quantizer_rhs == pytest.approx(10359.3, rel=1e-5)
    assert (2 * r.R_required + 1) >= r.quantizer_rhs > (2 * r.R_required - 1)
    assert r.bits_required == math.ceil(math.log2(2 * r.R_required + 1)) == 14
    assert r.violated("quantizer_range")  # R = 5 (the paper's simulation range) is far below the bound
    # Norms via the Laplacian eigenbasis agree with the dense Kronecker matrices.
    L = np.kron(STAR, B_G @ K_G)
    H = np.kron(np.eye(4), A_G) + L
    P = L - np.kron(np.eye(4), F_G @ C_G)
    assert r.norm_L == pytest.approx(np.linalg.norm(L, 2), rel=1e-12)
    assert r.norm_H == pytest.approx(np.linalg.norm(H, 2), rel=1e-12)
    assert r.norm_P == pytest.approx(np.linalg.norm(P, 2), rel=1e-12)
    # C_4 of the per-agent S1 equals that of the full S = [[A_N, F_N C_N], [0, A_N - F_N C_N]].
    AN, FN = np.kron(np.eye(4), A_G), np.kron(np.eye(4), F_G @ C_G)
    S = np.block([[AN, FN], [np.zeros_like(AN), AN - FN]])
    assert transient_constant(S).value == pytest.approx(r.C_4, rel=1e-10)
    assert transient_constant(AN - FN).value == pytest.approx(r.C_2, rel=1e-10)


def test_consensus_gain_reproduces_paper_gains():
    K = consensus_gain(1.1, 1.0, STAR)
    assert K[0, 0] == pytest.approx(0.44, rel=1e-12)  # the paper's scalar K
    K2 = consensus_gain(A_G, B_G, STAR)
    rJ = max(spectral_radius(A_G - lam * B_G @ K2) for lam in (1, 4))
    assert rJ < 1
    assert np.allclose(np.diag(K2), [4.2, 4.2], atol=0.05)  # close to the paper's diag(4.2, 4.2)


def test_observer_gain_reproduces_paper_F():
    F = observer_gain(A_G, C_G, 0.81, poles=[0.81, 0.72])
    assert np.allclose(F.ravel(), F_G.ravel(), atol=2e-4)  # 0.27558, 0.21341 vs printed 0.2757, 0.2134
    F2 = observer_gain(A_G, C_G, 0.5)
    assert spectral_radius(A_G - F2 @ C_G) <= 0.5 * (1 + 1e-9)


# ----------------------------------------------------------------------------- Section IV, scalar


def test_scalar_example_printed_numbers():
    r = analyze(scalar())
    assert r.route == "proposition2"
    assert round(r.rho_J, 2) == 0.66
    assert round(r.gamma2_scalar, 4) == 1.0962
    assert round(r.scalar_dos_bound, 4) == 0.8134
    assert round(scalar_gamma2(1.1, 0.66, 0.67), 4) == 1.0962
    assert round(scalar_dos_bound(1.1, 0.66), 4) == 0.8134
    # (72): with the exact gamma2 the three expressions agree.
    g2 = scalar_gamma2(1.1, 0.66, 0.67)
    t1 = -math.log(0.67) / (math.log(g2) - math.log(0.67))
    t2 = -math.log(0.66 / 0.67) / (math.log(1.1 / g2) - math.log(0.66 / 0.67))
    assert t1 == pytest.approx(scalar_dos_bound(1.1, 0.66), rel=1e-12)
    assert t2 == pytest.approx(scalar_dos_bound(1.1, 0.66), rel=1e-12)
    r_exact = analyze(scalar(gamma2=g2))
    assert r_exact.scalar_consensus_bound == pytest.approx(0.813419, abs=1e-6)
    assert r.conditions["gamma2 > rho(A)"] is None  # not required by Prop. 2
    assert not r.violated("gamma2")


def test_scalar_example_dos_exceeds_its_own_bound():
    # 25 s, 28 transitions, 20.5 s DoS: level 0.932 > 0.8134, as the paper itself remarks.
    sched = random_schedule(25.0, 28, 20.5, rng=3, delta_t=0.1)
    r = analyze(scalar(), sched, C_x0=1.0, horizon=25.0)
    assert r.dos_n == 28 and r.dos_jammed_time == pytest.approx(20.5, abs=1e-9)
    assert round(r.tau_D, 4) == 0.8929 and round(r.T, 4) == 1.2195
    assert round(r.dos_level, 3) == 0.932
    assert r.conditions["DoS consensus bound"] is False
    assert r.violated("dos_consensus")


def test_scalar_prop2_quantizer_requirement():
    g2 = scalar_gamma2(1.1, 0.66, 0.67)
    dos = DosConstants(eta=1.0, tau_D=1.0, kappa=0.5, T=2.0)  # level 0.6 < 0.8134
    r = analyze(scalar(gamma2=g2), dos, C_x0=1.0)
    q = (1.1 / g2) / (0.66 / 0.67)
    C6 = q ** ((0.5 + 0.1) / 0.1)
    g4 = q ** 0.6 * 0.66 / 0.67
    assert r.C_6 == pytest.approx(C6, rel=1e-12)
    assert r.gamma4 == pytest.approx(g4, rel=1e-12) and g4 < 1
    # ||L|| = lambda_N |B K| = 4 * 0.44: the factor (50) puts into the second term
    # (the paper's printed C_7 omits it; docs/theory.md)
    assert r.norm_L == pytest.approx(4 * 0.44, rel=1e-12)
    C7 = max(2 * C6, C6 * 1.76 / (0.67 ** 2 * (1 - g4)))
    assert r.C_7 == pytest.approx(C7, rel=1e-12)
    assert C7 > max(2 * C6, C6 / (0.67 ** 2 * (1 - g4)))  # larger than the printed formula gives
    M = 16  # 1 + (kappa + eta Delta)/(Delta (1 - 1/T - Delta/tau_D)) = 1 + 0.6/0.04
    assert r.M_bound == M
    zeta = max(1.0, 1.1 / g2) ** M
    assert r.zeta == pytest.approx(zeta, rel=1e-12)
    Lg = STAR * 0.44
    LH = np.abs(np.hstack([Lg, 1.1 * np.eye(4) + Lg])).sum(1).max()
    assert r.norm_LH_inf == pytest.approx(LH)
    assert r.quantizer_rhs == pytest.approx(zeta * LH * C7 * 2.0, rel=1e-12)
    assert r.conditions["DoS consensus bound"] is True


# ----------------------------------------------------------------------------- transient constants


@pytest.mark.parametrize("seed", range(6))
def test_constant_matches_brute_force_random(seed):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((4, 4))
    c = transient_constant(M)
    b = brute(M, 3000)
    assert c.finite
    assert b <= c.upper * (1 + 1e-10)
    if c.exact:
        assert c.value == pytest.approx(b, rel=1e-9)
    else:  # quasi-periodic peripheral pair: the limsup is only approached by the orbit
        assert c.upper - c.lower <= 1e-3 * c.lower


@pytest.mark.parametrize("eps,K", [(1e-1, 600), (1e-2, 5000), (3e-3, 15000)])
def test_constant_nearly_defective(eps, K):
    # Eigenvalues 1 and 1 - eps with a unit coupling: C -> ||E|| ~ 1/eps, reached slowly.
    M = np.array([[1.0, 1.0], [0.0, 1.0 - eps]])
    c = transient_constant(M)
    assert c.exact and c.finite
    assert c.value == pytest.approx(brute(M, K), rel=1e-9)
    assert c.value == pytest.approx(math.sqrt(1 + 1 / eps ** 2), rel=1e-6)  # ||E|| of the projector


def test_constant_nearly_defective_random_similarity():
    rng = np.random.default_rng(11)
    S = rng.standard_normal((3, 3))
    D = np.array([[1.3, 1.0, 0.0], [0.0, 1.3 * 0.995, 0.5], [0.0, 0.0, -0.4]])
    M = S @ D @ np.linalg.inv(S)
    c = transient_constant(M)
    assert c.exact
    assert c.value == pytest.approx(brute(M, 8000), rel=1e-8)


def test_constant_rotation_and_periodic_peripheral():
    # -rho and +rho both peripheral (period 2), with a transient coupling.
    M = np.array([[1.0, 0.0, 2.0], [0.0, -1.0, 1.0], [0.0, 0.0, 0.5]])
    c = transient_constant(M)
    assert c.exact and c.value == pytest.approx(brute(M, 200), rel=1e-12)
    th = 1.0  # irrational rotation plus a decaying mode
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    M2 = np.block([[R, np.array([[2.0], [1.0]])], [np.zeros((1, 2)), np.array([[0.5]])]])
    c2 = transient_constant(M2)
    assert c2.value == pytest.approx(brute(M2, 20000), rel=1e-9)
    assert transient_constant(np.eye(3)).value == pytest.approx(1.0)
    assert transient_constant(np.zeros((2, 2))).value == 1.0


def test_constant_defective_peripheral_is_infinite():
    for M in (np.array([[1.0, 1.0], [0.0, 1.0]]),
              np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.5]])):
        c = transient_constant(M)
        assert not c.finite and math.isinf(c.value)
        assert "defective" in c.reason
    c = transient_constant(np.array([[0.0, 1.0], [0.0, 0.0]]))
    assert math.isinf(c.value) and "nilpotent" in c.reason
    # A defective eigenvalue *inside* the spectral circle is fine.
    M = np.array([[0.5, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 1.0]])
    assert transient_constant(M).finite


def test_analyze_reports_infinite_constant():
    A = np.array([[1.2, 1.0], [0.0, 1.2]])  # Jordan block at the spectral radius
    B = np.eye(2)
    K = consensus_gain(A, B, STAR)
    C = np.array([[1.0, 0.0]])
    F = observer_gain(A, C, 0.3)
    sc = Scenario(A, B, C, K, STAR, np.zeros((4, 2)), 0.85, 1.4, 1.0, 1.0, 5, F=F)
    r = analyze(sc, DOS_G, C_x0=1.0)
    assert math.isinf(r.C_A)
    assert r.violated("finite_constant")
    assert "defective" in r.constants["C_A"].reason
    assert r.quantizer_rhs is None
    assert "inf" in str(r)
    d = json.loads(r.to_json())
    assert d["C_A"] == "inf"


# ----------------------------------------------------------------------------- refusals


def test_violation_rho_J_ge_1():
    r = analyze(general(K=np.zeros((2, 2))))
    assert r.violated("consensus_gain") and r.violated("gamma1")
    assert r.conditions["rho_J < 1"] is False


def test_violation_gamma1_le_rho_J():
    r = analyze(general(gamma1=0.8))
    assert r.violated("gamma1") and not r.violated("consensus_gain")


def test_gamma1_ge_1_refused_by_scenario():
    with pytest.raises(ConfigError, match="gamma1"):
        general(gamma1=1.0)


def test_violation_gamma2_le_rho_A():
    r = analyze(general(gamma2=1.2))
    assert r.violated("gamma2")
    assert r.conditions["gamma2 > rho(A)"] is False


def test_violation_rho_A_lt_1():
    r = analyze(general(A=0.5 * A_G, K=np.zeros((2, 2)) + 0.1 * np.eye(2), gamma1=0.7, gamma2=0.9))
    assert r.violated("rho_A_ge_1")
    assert "trivial" in dict(r.violations)["rho_A_ge_1"]


def test_violation_unobservable():
    A = np.diag([1.2, 1.1])
    C = np.array([[1.0, 0.0]])
    K = consensus_gain(A, np.eye(2), STAR)
    sc = Scenario(A, np.eye(2), C, K, STAR, np.zeros((4, 2)), 0.9, 1.3, 1.0, 1.0, 5, F=np.array([[0.5], [0.0]]))
    r = analyze(sc)
    assert r.violated("observability") and r.violated("observer")
    with pytest.raises(DesignError) as ei:
        observer_gain(A, C, 0.5)
    assert ei.value.assumption == "observability"


def test_violation_slow_observer():
    F = observer_gain(A_G, C_G, 0.9)
    r = analyze(general(F=F))
    assert r.violated("observer")


def test_directed_and_disconnected_graphs_refused():
    directed = np.array([[1, -1, 0, 0], [0, 1, -1, 0], [0, 0, 1, -1], [-1, 0, 0, 1]], dtype=float)
    with pytest.raises(ConfigError, match="symmetric"):
        general(lap=directed)
    with pytest.raises(ConfigError, match="undirected"):
        laplacian_eigenvalues(directed)
    disc = np.array([[1, -1, 0, 0], [-1, 1, 0, 0], [0, 0, 1, -1], [0, 0, -1, 1]], dtype=float)
    with pytest.raises(ConfigError, match="connected"):
        general(lap=disc)
    with pytest.raises(ConfigError, match="disconnected"):
        laplacian_eigenvalues(disc)
    with pytest.raises(ConfigError, match="disconnected") as err:
        consensus_gain(A_G, B_G, disc)
    assert err.value.field == "laplacian"


def test_violation_dos_frequency_and_lemma1():
    r = analyze(general(), DosConstants(eta=1, tau_D=0.2, kappa=0, T=10))  # Delta/tau_D = 0.5
    assert r.violated("dos_frequency")
    assert r.conditions["Delta/tau_D < lemma3_bound"] is False
    r = analyze(general(), DosConstants(eta=1, tau_D=0.1, kappa=0, T=2))  # level 1.5
    assert r.violated("dos_lemma1") and r.M_bound is None


def test_violation_quantizer_and_C_x0():
    r = analyze(general(x0=3 * np.ones((4, 2))), DOS_G, C_x0=1.0)
    assert r.violated("C_x0") and r.violated("quantizer_range")
    r2 = analyze(general(R=r.R_required), DOS_G, C_x0=3.0)
    r3 = analyze(general(R=analyze(general(), DOS_G, C_x0=3.0).R_required), DOS_G, C_x0=3.0)
    assert not r3.violated("quantizer_range") and r3.conditions["quantizer range R sufficient"] is True
    assert r2.quantizer_rhs > r.quantizer_rhs
    with pytest.raises(ConfigError, match="C_x0"):
        analyze(general(), DOS_G, C_x0=-1.0)


def test_dos_inputs_refused():
    with pytest.raises(ConfigError, match="horizon"):
        analyze(general(), DosSchedule([(0.5, 0.2)]))
    with pytest.raises(ConfigError, match="dos"):
        analyze(general(), dos=(1, 2, 3, 4))
    with pytest.raises(ConfigError, match="must be > 1") as err:
        DosConstants(eta=0, tau_D=1, kappa=0, T=1.0)
    assert err.value.field == "T"
    with pytest.raises(ConfigError, match="tau_D"):
        DosConstants(eta=0, tau_D=0, kappa=0, T=2)
    with pytest.raises(ConfigError, match="eta"):
        DosConstants(eta=-1, tau_D=1, kappa=0, T=2)
    with pytest.raises(ConfigError, match="scenario"):
        analyze(object())


# ----------------------------------------------------------------------------- helpers


def test_consensus_gain_errors():
    with pytest.raises(DesignError) as ei:
        consensus_gain(2.0, 1.0, STAR)  # 2 >= 1/zeta = 5/3
    assert ei.value.assumption == "consensusability"
    assert "1.66667" in str(ei.value)
    with pytest.raises(DesignError) as ei:
        consensus_gain(np.diag([2.0, 1.5]), np.array([[1.0], [0.0]]), STAR)
    assert ei.value.assumption == "stabilizability"


@pytest.mark.parametrize("seed", range(4))
def test_consensus_gain_random_multi_input(seed):
    rng = np.random.default_rng(seed)
    A = np.eye(3) + 0.1 * rng.standard_normal((3, 3))
    B = rng.standard_normal((3, 2))
    K = consensus_gain(A, B, L134)
    lam = laplacian_eigenvalues(L134)
    assert max(spectral_radius(A - l * B @ K) for l in lam[1:]) < 1


@pytest.mark.parametrize("seed", range(4))
def test_observer_gain_random(seed):
    rng = np.random.default_rng(100 + seed)
    A = rng.standard_normal((3, 3))
    C = rng.standard_normal((1, 3))  # v = 1: distinct poles needed
    F = observer_gain(A, C, 0.6)
    assert spectral_radius(A - F @ C) <= 0.6 * (1 + 1e-6)
    with pytest.raises(ConfigError, match="target"):
        observer_gain(A, C, 1.5)


def test_scalar_helper_errors():
    with pytest.raises(DesignError, match="gamma1"):
        scalar_gamma2(1.1, 0.66, 0.6)
    with pytest.raises(DesignError, match=r"\|A\| > 1, got \|A\| = 0.9") as err:
        scalar_gamma2(0.9, 0.66, 0.7)
    assert err.value.assumption == "scalar_unstable"
    with pytest.raises(DesignError, match=r"0 < rho\(J\) < 1, got 1.2") as err:
        scalar_dos_bound(1.1, 1.2)
    assert err.value.assumption == "consensus_gain"
    r = analyze(scalar(A=0.9, K=0.2, gamma1=0.8, gamma2=0.95))
    assert r.violated("scalar_unstable") and r.violated("rho_A_ge_1")


def test_max_consecutive_losses_derivation():
    # Pulses at every instant 1..5: |Xi| = 0, so kappa = 0 and the single-interval formula
    # 1 + kappa/(Delta(1 - 1/T)) would give 1; the frequency term catches the run of 5.
    dt = 0.1
    sched = DosSchedule([(k * dt, 0.0) for k in range(1, 6)])
    st = sched.statistics(10.0, dt)
    assert st.max_consecutive_jammed == 5
    fit = sched.fit(st.tau_D, 10.0, horizon=10.0, delta_t=dt)
    dc = DosConstants(eta=fit.eta, tau_D=st.tau_D, kappa=fit.kappa, T=10.0)
    assert fit.kappa == 0.0
    assert max_consecutive_losses(dc, dt) >= 5
    # Random schedules: the bound from the fitted constants always covers the observed run.
    for seed in range(5):
        s = random_schedule(20.0, 10, 4.0, rng=seed, delta_t=dt)
        st = s.statistics(20.0, dt)
        f = s.fit(st.tau_D, st.T, horizon=20.0, delta_t=dt)
        M = max_consecutive_losses(DosConstants(f.eta, st.tau_D, f.kappa, st.T), dt)
        assert M >= st.max_consecutive_jammed
    assert max_consecutive_losses(DosConstants(0, 1, 0, 2, max_consecutive=7), dt) == 7


# ----------------------------------------------------------------------------- report


def test_report_table_dict_json_round_trip():
    r = analyze(general(), DOS_G, C_x0=1.0)
    text = str(r)
    assert r.to_table() == text
    for needle in ("rho(J)", "0.814575", "(bound Lemma 3)", "(DoS bound)", "violations:", "C_5"):
        assert needle in text
    d = r.to_dict()
    s = r.to_json()
    back = DesignReport.from_json(s)
    assert back.to_dict() == d
    assert back.rho_J == r.rho_J and back.violations == r.violations
    assert back.constants["C_A"].value == r.constants["C_A"].value
    # inf is written as the string "inf"; not-computed as null; the JSON is strict.
    r2 = analyze(general())
    d2 = json.loads(r2.to_json())
    assert d2["C_3"] is None and d2["quantizer_rhs"] is None
    rinf = analyze(scalar(), DosConstants(0, math.inf, 0, math.inf))
    assert json.loads(rinf.to_json())["tau_D"] == "inf"
    assert DesignReport.from_json(rinf.to_json()).tau_D == math.inf
    with pytest.raises(ConfigError):
        DesignReport.from_dict({"bogus": 1})


def test_consensus_gain_large_sparse_graph_matches_dense_path():
    """Above DENSE_EIGEN_LIMIT agents only lambda_2 and lambda_N are computed
    (Lanczos / LOBPCG); the gain must equal the one from the full spectrum."""
    import networkx as nx

    from qcdos.design import DENSE_EIGEN_LIMIT, consensus_gain, laplacian_eigenvalues, laplacian_extremes

    N = DENSE_EIGEN_LIMIT + 100
    L = nx.laplacian_matrix(nx.random_regular_graph(4, N, seed=3)).astype(float).tocsr()
    h = 0.1
    A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    B = h * np.eye(2)
    l2, lN, lam = laplacian_extremes(L)
    assert lam is None
    exact = laplacian_eigenvalues(L.toarray())
    assert l2 == pytest.approx(exact[1], rel=1e-7) and lN == pytest.approx(exact[-1], rel=1e-9)
    K_sparse = consensus_gain(A, B, L)
    K_dense = consensus_gain(A, B, L.toarray())
    np.testing.assert_allclose(K_sparse, K_dense, rtol=1e-6)
    rho_J = max(max(abs(np.linalg.eigvals(A - li * B @ K_sparse))) for li in exact[1:])
    assert rho_J < 1


def test_analyze_takes_the_horizon_from_a_generated_schedule():
    """analyze(scenario, dos) works as the issue writes it: the generator records its horizon."""
    import qcdos

    ex = qcdos.examples.paper_general(seed=0)
    implicit = analyze(ex.scenario, ex.dos, C_x0=1.0)
    explicit = analyze(ex.scenario, ex.dos, C_x0=1.0, horizon=10.0)
    assert ex.dos.horizon == 10.0
    assert implicit.to_dict() == explicit.to_dict()
    with pytest.raises(ConfigError, match="no horizon of its own") as err:
        analyze(ex.scenario, DosSchedule([(0.5, 0.2)]))
    assert err.value.field == "horizon"
    assert DosSchedule.from_steps([False, True, False], 0.1).horizon == pytest.approx(0.2)
    assert DosSchedule.from_dict(ex.dos.to_dict()).horizon == 10.0
