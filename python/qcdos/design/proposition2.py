"""The scalar route of :func:`~qcdos.design.analyze`: Proposition 2 (n = 1, state measured).

Proposition 2 drops Theorem 1's DoS frequency constraint (Remark 2) and lets
gamma2 be below |A|. Conditions: |A| > 1; the DoS bound (67),
1/T + Delta/tau_D < min{(DoS bound), -ln(rho(J)/gamma1) / (ln(|A|/gamma2) - ln(rho(J)/gamma1))};
the quantizer range (2R+1) sigma >= zeta ||[L H]||_inf C_7 sqrt(N) (Prop. 2 (1)),
with C_6, gamma4 of (scalar 60) and zeta = max{1, |A|/gamma2}^M.
With gamma2 from (gamma 2 DoS) the bound (67) is the unquantized one (optimal).
"""

from __future__ import annotations

import math

from ..errors import DesignError
from .linalg import float_power
from .report import DesignReport, format_value
from .steps import (Network, Prerequisites, apply_dos, dos_free_bounds, initial_state_ratio, network_norms,
                    quantizer_verdict, record_unmet_prerequisites, start_report, transient_constants)

__all__ = ["analyze_proposition2", "scalar_gamma2", "scalar_dos_bound", "PROPOSITION2_RESTS_ON"]

_STANDING = ("rho_J < 1", "rho(J) < gamma1 < 1", "1/T + Delta/tau_D < 1 (Lemma 1)")

#: What the conclusions of Proposition 2 rest on: |A| > 1, 0 < rho(J) < gamma1 < 1
#: and Lemma 1; the quantizer range also on (67) itself and x0 within C_x0.
PROPOSITION2_RESTS_ON = {
    "DoS consensus bound": Prerequisites(_STANDING, (), ("scalar_unstable",)),
    "quantizer range R sufficient": Prerequisites(_STANDING + ("DoS consensus bound",), (),
                                                  ("scalar_unstable", "C_x0")),
}


def scalar_gamma2(a: float, rho_J: float, gamma1: float) -> float:
    """Proposition 2's zooming-out factor: ln gamma2 = ln gamma1 ln|a| / ln rho(J) (eq. gamma 2 DoS).

    Raises
    ------
    DesignError
        Unless |a| > 1 (Prop. 2's standing assumption) and 0 < rho(J) < gamma1 < 1.
    """
    a = abs(float(a))
    if not a > 1:
        raise DesignError("scalar_unstable", f"Proposition 2 assumes |A| > 1, got |A| = {a:g}")
    if not 0 < rho_J < 1:
        raise DesignError("consensus_gain", f"needs 0 < rho(J) < 1, got {rho_J:g}")
    if not rho_J < gamma1 < 1:
        raise DesignError("gamma1", f"needs rho(J) = {rho_J:g} < gamma1 < 1, got {gamma1:g}")
    return math.exp(math.log(gamma1) * math.log(a) / math.log(rho_J))


def scalar_dos_bound(a: float, rho_J: float) -> float:
    """-ln rho(J) / (ln|a| - ln rho(J)): the unquantized DoS bound (eq. optimal) Prop. 2 recovers."""
    a = abs(float(a))
    if not 0 < rho_J < 1:
        raise DesignError("consensus_gain", f"needs 0 < rho(J) < 1, got {rho_J:g}")
    if not a > rho_J:
        raise DesignError("scalar_unstable", f"needs |A| > rho(J), got |A| = {a:g}")
    return -math.log(rho_J) / (math.log(a) - math.log(rho_J))


def analyze_proposition2(scenario, dos=None, C_x0: float | None = None,
                         horizon: float | None = None) -> DesignReport:
    """:func:`~qcdos.design.analyze` for scalar agents with the state measured."""
    rep, net = start_report(scenario, "proposition2")
    rep.conditions["gamma2 > rho(A)"] = None  # not required by Proposition 2
    rep.notes.append("scalar agent, state measured: Proposition 2 applies (no DoS frequency constraint, "
                     "gamma2 may be < |A|); Lemma 3 / Theorem 1 quantities are shown for reference only")
    transient_constants(rep, net)
    dos_free_bounds(rep, net, note_gamma0=False)
    a = abs(float(net.A[0, 0]))
    _dos_free_scalar_bounds(rep, net, a)
    dosc = apply_dos(rep, net, dos, horizon)
    if dosc is not None:
        rep.conditions["Delta/tau_D < lemma3_bound"] = None  # Prop 2: no frequency constraint (Remark 2)
        ok = rep.scalar_consensus_bound is not None and rep.dos_level < rep.scalar_consensus_bound
        rep.conditions["DoS consensus bound"] = ok
        if not ok:
            rep.violations.append(("dos_consensus", f"1/T + Delta/tau_D = {rep.dos_level:.6g} must be < "
                                   f"{format_value(rep.scalar_consensus_bound)} (67)"))
    network_norms(rep, net)
    r = initial_state_ratio(rep, scenario, C_x0)
    if r is not None:
        quantizer_verdict(rep, scenario, _quantizer_requirement(rep, net, dosc, a, r))
    record_unmet_prerequisites(rep, PROPOSITION2_RESTS_ON, "Proposition 2")
    return rep


def _dos_free_scalar_bounds(rep: DesignReport, net: Network, a: float) -> None:
    """gamma2 of (gamma 2 DoS), the bound (optimal) and the bound (67) for the scenario's gamma2."""
    g1, g2, rho_J = net.gamma1, net.gamma2, net.rho_J
    if not a > 1:
        rep.violations.append(("scalar_unstable", f"Proposition 2 assumes |A| > 1, got {a:g}"))
    if a > 1 and 0 < rho_J < g1 < 1:
        rep.gamma2_scalar = scalar_gamma2(a, rho_J, g1)
        rep.scalar_dos_bound = scalar_dos_bound(a, rho_J)
        if abs(g2 - rep.gamma2_scalar) > 1e-4 * rep.gamma2_scalar:
            rep.notes.append(f"gamma2 = {g2:g} differs from (gamma 2 DoS) = {rep.gamma2_scalar:.6g}: "
                             "(optimal) is not recovered; the condition (67) with this gamma2 is used")
    qratio = (a / g2) / (rho_J / g1) if rho_J > 0 else math.inf
    t1 = rep.theorem1_bound
    if rho_J == 0:
        # One-step consensus (e.g. consensus_gain on a complete graph): the
        # bound of (67), L / (ln(a/gamma2) + L) with L = ln(gamma1/rho_J),
        # tends to 1 as rho_J -> 0 (Lemma 1's own condition).
        t2 = 1.0
    else:
        t2 = (math.inf if qratio <= 1 or rho_J >= g1 else
              -math.log(rho_J / g1) / (math.log(a / g2) - math.log(rho_J / g1)))
    rep.scalar_consensus_bound = min(t1, t2)


def _quantizer_requirement(rep: DesignReport, net: Network, dosc, a: float, r: float) -> float | None:
    """zeta ||[L H]||_inf C_7 sqrt(N) of Prop. 2 (1), or None where it is undefined.

    Needs a DoS with a bound M on consecutive losses, rho(J) > 0 and
    gamma4 < 1 (64); r = C_x0 / theta0.
    """
    g1, g2, rho_J, sigma, dt = net.gamma1, net.gamma2, net.rho_J, net.sigma, net.delta_t
    if dosc is not None and rep.M_bound is not None and rho_J > 0:
        qratio = (a / g2) / (rho_J / g1)
        lev = rep.dos_level
        if qratio >= 1:
            C6 = float_power(qratio, (dosc.kappa + dosc.eta * dt) / dt)
            g4 = float_power(qratio, lev) * rho_J / g1
        else:
            # Every step contracts by at most rho(J)/gamma1 (both factors are <= it).
            C6, g4 = 1.0, rho_J / g1
        rep.C_6, rep.gamma4 = C6, g4
        if g4 < 1:
            # The paper prints C_7 = max{2 C_6 C_x0/theta0, C_6 sigma/(gamma1^2 (1 - gamma4))},
            # but the bound (50) it substitutes, ||xi_c2|| <= ||L|| sqrt(Nn) sigma/gamma1^2,
            # carries ||L|| (as C_3 of Lemma 3 does): the equation is followed here
            # (docs/theory.md); without it the required range is ||L|| times too small.
            C7 = max(2 * C6 * r, C6 * rep.norm_L * sigma / (g1 ** 2 * (1 - g4)))
            rep.C_7 = C7
            rep.zeta = float_power(max(1.0, a / g2), rep.M_bound)
            return rep.zeta * rep.norm_LH_inf * C7 * math.sqrt(net.N)
        rep.notes.append(f"gamma4 = {g4:.6g} >= 1 ((64) fails): C_7 and the quantizer requirement "
                         "of Proposition 2 are undefined for this DoS")
    elif dosc is not None and rep.M_bound is None:
        rep.notes.append("no bound on consecutive losses (1/T + Delta/tau_D >= 1): zeta undefined")
    return None
