"""The general route of :func:`~qcdos.design.analyze`: Lemma 3 and Theorem 1.

Conditions: gamma2 > rho(A) (34); the DoS frequency bound
Delta/tau_D < -ln gamma0 / ln(C_A C_J) (bound Lemma 3); the DoS duration
bound 1/T + Delta/tau_D < -ln gamma1 / (ln gamma2 - ln gamma1) (DoS bound);
the quantizer range (2R+1) sigma >= zeta C_5 sqrt(N n) (Theorem quantizer),
with C_3 of Lemma 3 and C_5, zeta of Theorem 1.
"""

from __future__ import annotations

import math

from .linalg import float_power, norm2
from .report import DesignReport, format_value
from .steps import (Network, Prerequisites, apply_dos, dos_free_bounds, initial_state_ratio, network_norms,
                    quantizer_verdict, record_unmet_prerequisites, start_report, transient_constants)

__all__ = ["analyze_theorem1", "THEOREM1_RESTS_ON"]

_LEMMA3 = ("rho_J < 1", "rho(J) < gamma1 < 1", "rho(A - FC) < gamma1", "gamma2 > rho(A)",
           "1/T + Delta/tau_D < 1 (Lemma 1)", "Delta/tau_D < lemma3_bound")

#: What the conclusions of Theorem 1 rest on: the DoS bound needs Lemma 3 (its
#: conditions and finite C_A, C_J); the quantizer range needs in addition the DoS
#: bound itself, finite C_2 and C_4, and x0 within C_x0.
THEOREM1_RESTS_ON = {
    "DoS consensus bound": Prerequisites(_LEMMA3, ("C_A", "C_J"), ("stabilizability", "observability")),
    "quantizer range R sufficient": Prerequisites(_LEMMA3 + ("DoS consensus bound",), ("C_A", "C_J", "C_2", "C_4"),
                                                  ("stabilizability", "observability", "C_x0")),
}


def analyze_theorem1(scenario, dos=None, C_x0: float | None = None, horizon: float | None = None) -> DesignReport:
    """:func:`~qcdos.design.analyze` for agents that are not scalar with the state measured."""
    rep, net = start_report(scenario, "theorem1")
    rep.conditions["gamma2 > rho(A)"] = net.gamma2 > net.rho_A
    if not net.gamma2 > net.rho_A:
        rep.violations.append(("gamma2", f"gamma2 = {net.gamma2:g} must exceed rho(A) = {net.rho_A:.6g} (34)"))
    transient_constants(rep, net)
    dos_free_bounds(rep, net, note_gamma0=True)
    dosc = apply_dos(rep, net, dos, horizon)
    if dosc is not None:
        _dos_conditions(rep, dosc)
    network_norms(rep, net)
    r = initial_state_ratio(rep, scenario, C_x0)
    if r is not None:
        quantizer_verdict(rep, scenario, _quantizer_requirement(rep, net, r))
    record_unmet_prerequisites(rep, THEOREM1_RESTS_ON, "Theorem 1")
    return rep


def _dos_conditions(rep: DesignReport, dosc) -> None:
    """(bound Lemma 3) and (DoS bound) for the given DoS, and gamma3, C_1 of (47)."""
    dtau, level = rep.delta_over_tau_D, rep.dos_level
    ok3 = dtau < rep.lemma3_bound
    rep.conditions["Delta/tau_D < lemma3_bound"] = ok3
    if not ok3:
        rep.violations.append(("dos_frequency", f"Delta/tau_D = {dtau:.6g} must be < "
                               f"{format_value(rep.lemma3_bound)} (bound Lemma 3)"))
    ok1 = level < rep.theorem1_bound
    rep.conditions["DoS consensus bound"] = ok1
    if not ok1:
        rep.violations.append(("dos_consensus", f"1/T + Delta/tau_D = {level:.6g} must be < "
                               f"{format_value(rep.theorem1_bound)} (DoS bound)"))
    cAJ = rep.C_A * rep.C_J
    if math.isfinite(cAJ):
        rep.gamma3 = float_power(cAJ, dtau) * rep.gamma0
        rep.C_1 = float_power(cAJ, dosc.eta)


def _quantizer_requirement(rep: DesignReport, net: Network, r: float) -> float | None:
    """zeta C_5 sqrt(N n) of (Theorem quantizer), or None where C_3 is undefined.

    zeta = max{1, C_4 ||[A FC]||_inf / gamma2}; C_3 (Lemma 3, upper bound)
    needs gamma3 < 1 and finite C_A, C_2; r = C_x0 / theta0.
    """
    g1, sigma = net.gamma1, net.sigma
    zeta = max(1.0, rep.C_4 * rep.norm_AFC_inf / net.gamma2)
    rep.zeta = zeta
    C2 = 0.0 if net.measured else rep.C_2
    if rep.gamma3 is not None and rep.gamma3 < 1 and math.isfinite(C2) and math.isfinite(rep.C_A):
        C3 = max(2 * rep.C_1 * r,
                 rep.C_1 * rep.C_A * rep.norm_L / (1 - rep.gamma3) * (sigma / g1 ** 2 + C2 * r / g1))
        rep.C_3 = C3
        nAFC = 0.0 if net.measured else norm2(net.AFC)
        C5 = math.sqrt((C3 * rep.norm_L + rep.norm_H * sigma / g1 + rep.norm_P * C2 * r) ** 2
                       + nAFC ** 2 * C2 ** 2 * r ** 2)
        rep.C_5 = C5
        return zeta * C5 * math.sqrt(net.N * net.n)
    if rep.gamma3 is not None and rep.gamma3 >= 1:
        rep.notes.append(f"gamma3 = {rep.gamma3:.6g} >= 1 (bound Lemma 3 fails): C_3 undefined")
    infinite = [name for name in ("C_A", "C_J", "C_2") if name in rep.constants and not rep.constants[name].finite]
    if infinite:
        rep.notes.append(f"{', '.join(infinite)} infinite: C_3, C_5 and the quantizer requirement of Theorem 1 "
                         "are undefined")
    return None
