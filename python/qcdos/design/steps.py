"""The steps :func:`~qcdos.design.analyze` shares between its two routes.

Each step fills part of a :class:`~qcdos.design.report.DesignReport` and
appends to its ``conditions``, ``violations`` and ``notes`` in the order the
report prints them. The routes (:mod:`.theorem1`, :mod:`.proposition2`) call
them in sequence and add their own conditions in between.
"""

from __future__ import annotations

# SciPy is imported inside the functions that use it, so that `import qcdos.design` stays cheap.

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .dos_constants import DosConstants, dos_constants_from, max_consecutive_losses
from .graph import laplacian_eigenvalues
from .linalg import norm2, norm_inf, pbh_failures, spectral_radius, unique_sorted
from .report import DesignReport
from .transient import block_transient_constant, transient_constant

__all__ = ["Network", "start_report", "transient_constants", "dos_free_bounds", "apply_dos", "network_norms",
           "initial_state_ratio", "quantizer_verdict", "Prerequisites", "record_unmet_prerequisites"]


@dataclass(frozen=True)
class Network:
    """The scenario's matrices and spectra, as both routes use them.

    ``FC`` is zero and ``AFC`` equals ``A`` when the state is measured
    (``measured``: ``F is None``); ``J_blocks`` holds one block
    ``A - lambda_i B K`` per distinct Laplacian eigenvalue lambda_2..lambda_N.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    BK: np.ndarray
    FC: np.ndarray
    AFC: np.ndarray
    laplacian: np.ndarray
    lam: np.ndarray
    J_blocks: list
    n: int
    N: int
    gamma1: float
    gamma2: float
    delta_t: float
    sigma: float
    theta0: float
    measured: bool
    rho_A: float
    rho_J: float


def start_report(scenario, route: str) -> tuple[DesignReport, Network]:
    """Spectra and the structural assumptions of Sections II and III-A.

    Fills N, n, lambda_2, lambda_N, rho(A), rho(J), rho(A - FC), the zoom and
    quantizer parameters, and checks rho(A) >= 1, stabilizability,
    observability, rho(J) < 1, rho(J) < gamma1 < 1 and the observer rate
    rho(A - FC) < gamma1 (34), (51).
    """
    import scipy.sparse as sp
    A, B, Cm, K = scenario.A, scenario.B, scenario.C, scenario.K
    F = scenario.F
    n = A.shape[0]
    lam = laplacian_eigenvalues(scenario.laplacian)
    N = lam.size
    Lg = scenario.laplacian.toarray() if sp.issparse(scenario.laplacian) else np.asarray(scenario.laplacian)
    g1, g2 = float(scenario.gamma1), float(scenario.gamma2)
    measured = F is None
    rep = DesignReport(route=route, N=N, n=n, lambda_2=float(lam[1]), lambda_N=float(lam[-1]), gamma1=g1,
                       gamma2=g2, sigma=float(scenario.sigma), theta0=float(scenario.theta0), R=int(scenario.R))
    viol, cond, notes = rep.violations, rep.conditions, rep.notes

    rho_A = spectral_radius(A)
    rep.rho_A = rho_A
    BK = B @ K
    J_blocks = [A - li * BK for li in unique_sorted(lam[1:])]
    rho_J = max(spectral_radius(Jb) for Jb in J_blocks)
    rep.rho_J = rho_J
    FC = np.zeros((n, n)) if measured else F @ Cm
    AFC = A - FC
    rep.rho_observer = None if measured else spectral_radius(AFC)

    if rho_A < 1:
        viol.append(("rho_A_ge_1", f"rho(A) = {rho_A:.6g} < 1: the paper assumes rho(A) >= 1; consensus is "
                     "trivial with u = 0 (the bounds below still evaluate, but are not needed)"))
    bad = pbh_failures(A, B, "right", only_unstable=True)
    if bad:
        viol.append(("stabilizability", f"(A, B) not stabilizable (eigenvalues {', '.join(f'{x:.4g}' for x in bad)})"))
    if not measured:
        bad = pbh_failures(A, Cm, "below", only_unstable=False)
        if bad:
            viol.append(("observability", "(A, C) not observable (eigenvalues "
                         f"{', '.join(f'{x:.4g}' for x in bad)}); the paper assumes (A, C) observable"))
    cond["rho_J < 1"] = rho_J < 1
    if not rho_J < 1:
        viol.append(("consensus_gain", f"rho(J) = {rho_J:.6g} >= 1: K does not achieve consensus even "
                     "without DoS (see consensus_gain())"))
    cond["rho(J) < gamma1 < 1"] = rho_J < g1 < 1
    if not rho_J < g1:
        viol.append(("gamma1", f"gamma1 = {g1:g} must exceed rho(J) = {rho_J:.6g} (34)"))
    if not measured:
        ro = rep.rho_observer
        cond["rho(A - FC) < gamma1"] = ro < g1
        if not ro < 1:
            viol.append(("observer", f"rho(A - FC) = {ro:.6g} >= 1: the observer does not converge"))
        elif not ro < g1:
            viol.append(("observer", f"rho(A - FC) = {ro:.6g} >= gamma1 = {g1:g}: (51) needs "
                         "rho(A - FC)/gamma1 < 1 (the paper picks rho(A - FC) <= rho(J))"))
        elif ro > rho_J:
            notes.append(f"rho(A - FC) = {ro:.6g} > rho(J): not the paper's rule rho(A - FC) <= rho(J), "
                         "but (51) only needs rho(A - FC) < gamma1, which holds")
    net = Network(A=A, B=B, C=Cm, K=K, BK=BK, FC=FC, AFC=AFC, laplacian=Lg, lam=lam, J_blocks=J_blocks, n=n, N=N,
                  gamma1=g1, gamma2=g2, delta_t=float(scenario.delta_t), sigma=float(scenario.sigma),
                  theta0=float(scenario.theta0), measured=measured, rho_A=rho_A, rho_J=rho_J)
    return rep, net


def transient_constants(rep: DesignReport, net: Network) -> None:
    """C_A, C_J, C_2 and C_4 (2-norm) with their certificates; a violation for each infinite one.

    S is permutation-similar to I_N (x) S1 with S1 = [[A, FC], [0, A - FC]]
    (an orthogonal similarity: the same 2-norms), so C_4 = C(S1). With the
    state measured, xi_o = 0 and only the A_N block of S acts (Theorem 1
    proof, c)): C_2 does not apply and C_4 = C_A.
    """
    cA = transient_constant(net.A)
    cJ = block_transient_constant(net.J_blocks)
    rep.constants["C_A"] = cA
    rep.constants["C_J"] = cJ
    rep.C_A, rep.C_J = cA.value, cJ.value
    if net.measured:
        cS = cA
        rep.notes.append("state measured (F = None): e_o = 0, so C_2 does not apply and C_4 = C_A")
    else:
        c2 = transient_constant(net.AFC)
        rep.constants["C_2"] = c2
        rep.C_2 = c2.value
        n = net.n
        S1 = np.block([[net.A, net.FC], [np.zeros((n, n)), net.AFC]])
        cS = transient_constant(S1)
    rep.constants["C_4"] = cS
    rep.C_4 = cS.value
    for name, c in rep.constants.items():
        if not c.finite:
            rep.violations.append(("finite_constant", f"{name}: {c.reason}"))


def dos_free_bounds(rep: DesignReport, net: Network, *, note_gamma0: bool) -> None:
    """gamma0 and the DoS-free bounds of Lemma 3 and Theorem 1.

    gamma0 = max{rho(J)/gamma1, rho(A)/gamma2} (47); the frequency bound
    -ln gamma0 / ln(C_A C_J) of (bound Lemma 3), 0 when gamma0 >= 1 or a
    constant is infinite (no DoS frequency satisfies it) and ``inf`` when
    C_A C_J = 1 (any frequency does); the duration bound
    -ln gamma1 / (ln gamma2 - ln gamma1) of (DoS bound).
    ``note_gamma0`` adds a note when gamma0 >= 1 (Theorem 1 needs gamma0 < 1).
    """
    g1, g2 = net.gamma1, net.gamma2
    gamma0 = max(net.rho_J / g1, net.rho_A / g2)
    rep.gamma0 = gamma0
    cAJ = rep.C_A * rep.C_J
    if gamma0 >= 1 or not math.isfinite(cAJ):
        rep.lemma3_bound = 0.0
        if gamma0 >= 1 and note_gamma0:
            rep.notes.append(f"gamma0 = {gamma0:.6g} >= 1: no DoS frequency satisfies (bound Lemma 3)")
    else:
        rep.lemma3_bound = math.inf if cAJ <= 1.0 + 1e-15 else -math.log(gamma0) / math.log(cAJ)
    rep.theorem1_bound = math.inf if g2 <= g1 else -math.log(g1) / (math.log(g2) - math.log(g1))


def apply_dos(rep: DesignReport, net: Network, dos, horizon) -> DosConstants | None:
    """The DoS constants, their statistics, M and Lemma 1's condition 1/T + Delta/tau_D < 1.

    Without a DoS the DoS conditions are recorded as not evaluated (None) and
    None is returned.
    """
    dosc, info = dos_constants_from(dos, horizon, net.delta_t)
    cond = rep.conditions
    if dosc is None:
        rep.notes.append("no DoS given: DoS-dependent quantities and conditions not evaluated")
        for k in ("1/T + Delta/tau_D < 1 (Lemma 1)", "Delta/tau_D < lemma3_bound", "DoS consensus bound"):
            cond[k] = None
        return None
    rep.eta, rep.tau_D, rep.kappa, rep.T = dosc.eta, dosc.tau_D, dosc.kappa, dosc.T
    rep.dos_n = info.get("n")
    rep.dos_jammed_time = info.get("jammed_time")
    rep.M_observed = info.get("M_observed")
    dtau = net.delta_t / dosc.tau_D
    level = dtau + 1.0 / dosc.T
    rep.delta_over_tau_D, rep.dos_level = dtau, level
    rep.M_bound = max_consecutive_losses(dosc, net.delta_t)
    cond["1/T + Delta/tau_D < 1 (Lemma 1)"] = level < 1
    if not level < 1:
        rep.violations.append(("dos_lemma1", f"1/T + Delta/tau_D = {level:.6g} >= 1: Lemma 1 gives no "
                               "successful transmissions (DoS may never end)"))
    return dosc


def network_norms(rep: DesignReport, net: Network) -> None:
    """Norms of the network matrices L, H, P, [A FC] and [L H] (Lemma 3, (HK), Theorem 1, Prop. 2).

    The 2-norms use the Laplacian eigenbasis: L_G (x) BK is orthogonally
    similar to blockdiag(lambda_i BK), so ||L|| = lambda_N ||BK|| and
    ||H|| = max_i ||A + lambda_i BK||. ||[L H]||_inf is a row sum of the
    sparse Kronecker products.
    """
    import scipy.sparse as sp
    lam, BK, FC, A = net.lam, net.BK, net.FC, net.A
    rep.norm_L = float(lam[-1]) * norm2(BK)
    rep.norm_H = max(norm2(A + li * BK) for li in lam)
    rep.norm_P = max(norm2(li * BK - FC) for li in lam)
    rep.norm_AFC_inf = norm_inf(np.hstack([A, FC]))
    Ls = sp.kron(sp.csr_matrix(net.laplacian), sp.csr_matrix(BK))
    Hs = sp.kron(sp.identity(net.N), sp.csr_matrix(A)) + Ls
    rep.norm_LH_inf = norm_inf(sp.hstack([Ls, Hs]).tocsr())


def initial_state_ratio(rep: DesignReport, scenario, C_x0) -> float | None:
    """C_x0 / theta0 for the quantizer requirement, or None when C_x0 is not given.

    Records C_x0, and a violation when the scenario's own x0 exceeds it.

    Raises
    ------
    ConfigError
        If C_x0 is not a finite real > 0.
    """
    if C_x0 is None:
        cand = float(np.max(np.abs(scenario.x0))) if hasattr(scenario, "x0") else None
        rep.notes.append("C_x0 not given: quantizer requirement not evaluated"
                         + (f" (the scenario's x0 has max |x_i(0)| = {cand:.6g})" if cand is not None else ""))
        rep.conditions["quantizer range R sufficient"] = None
        return None
    if isinstance(C_x0, bool) or not isinstance(C_x0, numbers.Real) or not 0 < float(C_x0) < math.inf:
        raise ConfigError("C_x0", f"expected a finite real > 0, got {C_x0!r}")
    cx = float(C_x0)
    rep.C_x0 = cx
    if hasattr(scenario, "x0") and float(np.max(np.abs(scenario.x0))) > cx:
        rep.violations.append(("C_x0", f"the scenario's x0 has max |x_i(0)| = "
                               f"{float(np.max(np.abs(scenario.x0))):.6g} > C_x0 = {cx:g}"))
    return cx / rep.theta0


def quantizer_verdict(rep: DesignReport, scenario, rhs: float | None) -> None:
    """The smallest sufficient R for the requirement ``(2R+1) sigma >= rhs`` and whether R meets it.

    ``rhs`` None (not defined for this scenario and DoS) records the condition
    as not evaluated; a non-finite ``rhs`` (the constants overflow) fails it.
    """
    cond, sigma = rep.conditions, rep.sigma
    if rhs is not None and not math.isfinite(rhs):
        rep.quantizer_rhs = rhs
        cond["quantizer range R sufficient"] = False
        rep.violations.append(("quantizer_range", f"the requirement on (2R+1) sigma is {rhs} for this DoS (the "
                               "constants overflow): no finite R is sufficient by the theorem"))
    elif rhs is not None:
        rep.quantizer_rhs = rhs
        Rreq = max(1, math.ceil((rhs / sigma - 1) / 2 - 1e-12))
        rep.R_required = Rreq
        rep.bits_required = math.ceil(math.log2(2 * Rreq + 1))
        okR = (2 * scenario.R + 1) * sigma >= rhs
        cond["quantizer range R sufficient"] = okR
        if not okR:
            rep.violations.append(("quantizer_range", f"(2R+1) sigma = {(2 * scenario.R + 1) * sigma:.6g} < "
                                   f"{rhs:.6g}: R >= {Rreq} ({rep.bits_required} bits) is needed"))
    else:
        cond["quantizer range R sufficient"] = None


@dataclass(frozen=True)
class Prerequisites:
    """What one condition of a route rests on: a bound is only established when all of it holds.

    Attributes
    ----------
    conditions : tuple of str
        Names in ``DesignReport.conditions`` that must not be False.
    constants : tuple of str
        Transient constants (``DesignReport.constants``) that must be finite.
    assumptions : tuple of str
        Violation names (``DesignReport.violations``) that must be absent.
    """

    conditions: tuple = ()
    constants: tuple = ()
    assumptions: tuple = ()


#: How an assumption the report found violated reads in "NOT established: ...".
_ASSUMPTION_TEXT = {
    "stabilizability": "(A, B) is not stabilizable",
    "observability": "(A, C) is not observable",
    "scalar_unstable": "|A| > 1 fails (Proposition 2's standing assumption)",
    "C_x0": "the scenario's x0 exceeds C_x0",
}


def record_unmet_prerequisites(rep: DesignReport, rests_on: dict[str, Prerequisites], result: str) -> None:
    """For every condition that holds but rests on something that fails, record what fails.

    Fills ``rep.unmet_prerequisites`` and adds a note naming the result
    (``result``, e.g. "Theorem 1") that is therefore not established, so that
    neither the table nor a summary built on it calls such a bound satisfied.
    """
    for name, pre in rests_on.items():
        if rep.conditions.get(name) is not True:
            continue
        failing = [f"{c} fails" for c in pre.conditions if rep.conditions.get(c) is False]
        failing += [f"{c} = inf (no finite transient constant)" for c in pre.constants
                    if c in rep.constants and not rep.constants[c].finite]
        failing += [_ASSUMPTION_TEXT.get(a, f"assumption [{a}] is violated") for a in pre.assumptions
                    if rep.violated(a)]
        if failing:
            rep.unmet_prerequisites[name] = failing
            rep.notes.append(f"'{name}' holds only as an inequality: {result} does not establish it here, "
                             f"because {'; '.join(failing)}")
