"""The design report: every quantity :func:`~qcdos.design.analyze` computed, as a table or JSON.

JSON
----
:meth:`DesignReport.to_dict` / :meth:`DesignReport.to_json` write ``inf`` as the
string ``"inf"`` (and ``-inf``/``nan`` as ``"-inf"``/``"nan"``), because JSON has
no infinity; quantities that were not computed (no DoS given, no ``C_x0``
given, not applicable) are ``null``. :meth:`DesignReport.from_dict` inverts it.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from .._util import from_json_value, json_value
from ..errors import ConfigError
from .transient import TransientConstant

__all__ = ["DesignReport", "format_value"]

#: (field, label, equation reference) in table order.
_ROWS: list[tuple[str, str, str]] = [
    ("route", "result applied", "Thm 1 (general) / Prop 2 (scalar, state measured)"),
    ("N", "agents N", "Sec II"),
    ("n", "state size n", "eq. (system)"),
    ("lambda_2", "lambda_2 (algebraic connectivity)", "Sec II"),
    ("lambda_N", "lambda_N (largest Laplacian eig.)", "Sec II"),
    ("rho_A", "rho(A)", "Sec II"),
    ("rho_J", "rho(J), J = diag(A - lambda_i B K)", "def. of J (Sec III-A)"),
    ("rho_observer", "rho(A - F C)", "eq. (observer error)"),
    ("C_A", "C_A: ||(A/g2)^k|| <= C_A (rho(A)/g2)^k", "Lemma 3, after (bound Lemma 3)"),
    ("C_J", "C_J: ||(J/g1)^k|| <= C_J (rho(J)/g1)^k", "Lemma 3, after (bound Lemma 3)"),
    ("C_2", "C_2: observer-error constant", "below (51)"),
    ("C_4", "C_4: ||(S/g2)^(m-1)|| <= C_4", "Theorem 1, def. of S"),
    ("gamma1", "gamma1 (zoom-in)", "(eq h), (34)"),
    ("gamma2", "gamma2 (zoom-out)", "(eq h), (34)"),
    ("gamma0", "gamma0 = max{rho(J)/g1, rho(A)/g2}", "Lemma 3, (47)"),
    ("lemma3_bound", "-ln gamma0 / ln(C_A C_J)", "(bound Lemma 3)"),
    ("theorem1_bound", "-ln g1 / (ln g2 - ln g1)", "(DoS bound)"),
    ("gamma2_scalar", "gamma2 from ln g2 = ln g1 ln A / ln rho(J)", "(gamma 2 DoS)"),
    ("scalar_dos_bound", "-ln rho(J) / (ln A - ln rho(J))", "(optimal), (72)"),
    ("scalar_consensus_bound", "min of the two terms", "(67)"),
    ("eta", "eta (DoS chattering)", "Assumption 1"),
    ("tau_D", "tau_D (DoS dwell time)", "Assumption 1"),
    ("kappa", "kappa", "Assumption 2"),
    ("T", "T", "Assumption 2"),
    ("dos_n", "n(0, horizon)", "Sec IV"),
    ("dos_jammed_time", "|Xi(0, horizon)| [s]", "Sec IV"),
    ("delta_over_tau_D", "Delta / tau_D", "(bound Lemma 3)"),
    ("dos_level", "1/T + Delta/tau_D", "(DoS bound)"),
    ("gamma3", "gamma3 = (C_A C_J)^(Delta/tau_D) gamma0", "(47)"),
    ("C_1", "C_1 = (C_A C_J)^eta", "(47)"),
    ("M_bound", "M: max consecutive losses (bound)", "Prop 2 proof, max_consecutive_losses()"),
    ("M_observed", "M observed in the schedule", "DosSchedule"),
    ("C_x0", "C_x0: ||x_i(0)||_inf <= C_x0", "Sec II-A"),
    ("theta0", "theta0", "(eq h)"),
    ("sigma", "sigma", "(quantizer)"),
    ("norm_L", "||L||, L = L_G (x) BK", "Lemma 3"),
    ("norm_H", "||H||, H = A_N + L_G (x) BK", "(HK)"),
    ("norm_P", "||P||, P = L - F_N C_N", "(HK)"),
    ("norm_AFC_inf", "||[A  FC]||_inf", "Theorem 1 (zeta)"),
    ("C_3", "C_3", "Lemma 3, (upper bound)"),
    ("C_5", "C_5", "Theorem 1"),
    ("zeta", "zeta", "Theorem 1 / (65)"),
    ("C_6", "C_6", "(scalar 60)"),
    ("gamma4", "gamma4", "(scalar 60)"),
    ("C_7", "C_7", "Prop 2 proof"),
    ("norm_LH_inf", "||[L  H]||_inf", "Prop 2 (1)"),
    ("quantizer_rhs", "required (2R+1) sigma >=", "(Theorem quantizer) / Prop 2 (1)"),
    ("R_required", "smallest sufficient R", "from quantizer_rhs"),
    ("bits_required", "bits per component ceil(log2(2R+1))", "from R_required"),
    ("R", "R of the scenario", "(quantizer)"),
]


@dataclass
class DesignReport:
    """Everything :func:`analyze` computed; ``None`` = not computed (see ``notes``).

    ``conditions`` maps a condition name to True/False (None when it could not
    be evaluated, e.g. DoS not given): whether that inequality holds, taken
    alone. A bound is only established when the conditions it rests on hold
    too: ``unmet_prerequisites`` maps every condition that holds but whose
    prerequisites fail (e.g. the DoS bound of Theorem 1 with C_A = inf or
    Lemma 3's frequency condition failing) to the list of what fails, and
    :meth:`established` combines both. ``violations`` lists
    ``(assumption, message)`` for every assumption of the paper the scenario
    breaks; ``constants`` holds the :class:`TransientConstant` certificates of
    C_A, C_J, C_2, C_4. Print it (``str(report)`` / :meth:`to_table`) for the
    table with equation references.
    """

    route: str = "theorem1"
    N: int | None = None
    n: int | None = None
    lambda_2: float | None = None
    lambda_N: float | None = None
    rho_A: float | None = None
    rho_J: float | None = None
    rho_observer: float | None = None
    C_A: float | None = None
    C_J: float | None = None
    C_2: float | None = None
    C_4: float | None = None
    gamma1: float | None = None
    gamma2: float | None = None
    gamma0: float | None = None
    lemma3_bound: float | None = None
    theorem1_bound: float | None = None
    gamma2_scalar: float | None = None
    scalar_dos_bound: float | None = None
    scalar_consensus_bound: float | None = None
    eta: float | None = None
    tau_D: float | None = None
    kappa: float | None = None
    T: float | None = None
    dos_n: int | None = None
    dos_jammed_time: float | None = None
    delta_over_tau_D: float | None = None
    dos_level: float | None = None
    gamma3: float | None = None
    C_1: float | None = None
    M_bound: int | None = None
    M_observed: int | None = None
    C_x0: float | None = None
    theta0: float | None = None
    sigma: float | None = None
    norm_L: float | None = None
    norm_H: float | None = None
    norm_P: float | None = None
    norm_AFC_inf: float | None = None
    C_3: float | None = None
    C_5: float | None = None
    zeta: float | None = None
    C_6: float | None = None
    gamma4: float | None = None
    C_7: float | None = None
    norm_LH_inf: float | None = None
    quantizer_rhs: float | None = None
    R_required: int | None = None
    bits_required: int | None = None
    R: int | None = None
    conditions: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    constants: dict = field(default_factory=dict)
    unmet_prerequisites: dict = field(default_factory=dict)

    # -- convenience
    @property
    def ok(self) -> bool:
        """No violation and every evaluated condition holds."""
        return not self.violations and all(v is not False for v in self.conditions.values())

    def violated(self, assumption: str) -> bool:
        """True if ``assumption`` is among the violations."""
        return any(a == assumption for a, _ in self.violations)

    def established(self, condition: str) -> bool | None:
        """Whether ``condition`` holds *and* everything it rests on holds.

        None when the condition was not evaluated; False when it fails or
        when it holds only as an inequality (see ``unmet_prerequisites``).
        """
        value = self.conditions.get(condition)
        if value is None:
            return None
        return bool(value) and not self.unmet_prerequisites.get(condition)

    # -- table
    def to_table(self) -> str:
        """Readable table: quantity, value, the paper's equation; then conditions, violations, notes."""
        rows = []
        for name, label, eq in _ROWS:
            v = getattr(self, name)
            if v is None:
                continue
            rows.append((label, format_value(v), eq))
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        out = [f"{'quantity':<{w0}}  {'value':>{w1}}  equation", "-" * (w0 + w1 + 14)]
        out += [f"{a:<{w0}}  {b:>{w1}}  {c}" for a, b, c in rows]
        for name, c in self.constants.items():
            if not c.finite or not c.exact:
                out.append(f"  note {name}: {c.reason}")
        if self.conditions:
            out.append("")
            out.append("conditions:")
            for k, v in self.conditions.items():
                unmet = self.unmet_prerequisites.get(k) if v else None
                verdict = ("n/a" if v is None else
                           f"inequality holds, NOT established: {'; '.join(unmet)}" if unmet else
                           "holds" if v else "FAILS")
                out.append(f"  {k:<34} {verdict}")
        out.append("")
        out.append("violations:" + ("" if self.violations else " none"))
        out += [f"  [{a}] {m}" for a, m in self.violations]
        if self.notes:
            out.append("notes:")
            out += [f"  - {m}" for m in self.notes]
        return "\n".join(out)

    def __str__(self) -> str:
        return self.to_table()

    # -- dict / JSON
    def to_dict(self) -> dict:
        """Plain dict; inf/nan as the strings "inf"/"-inf"/"nan", missing as None (JSON null)."""
        d: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "constants":
                d[f.name] = {k: c.to_dict() for k, c in v.items()}
            elif f.name == "violations":
                d[f.name] = [[a, m] for a, m in v]
            elif f.name == "conditions":
                d[f.name] = dict(v)
            elif f.name == "unmet_prerequisites":
                d[f.name] = {k: list(reasons) for k, reasons in v.items()}
            elif f.name == "notes":
                d[f.name] = list(v)
            else:
                d[f.name] = json_value(v)
        return d

    def to_json(self, **kw) -> str:
        """JSON text of :meth:`to_dict` (strictly valid JSON: no Infinity/NaN tokens)."""
        return json.dumps(self.to_dict(), allow_nan=False, **kw)

    @classmethod
    def from_dict(cls, d: Mapping) -> "DesignReport":
        """Inverse of :meth:`to_dict`."""
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ConfigError("report", f"unknown keys {sorted(unknown)}")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "constants":
                kw[k] = {name: TransientConstant.from_dict(c) for name, c in v.items()}
            elif k == "violations":
                kw[k] = [(a, m) for a, m in v]
            elif k in ("conditions", "notes"):
                kw[k] = type(getattr(cls(), k))(v)
            elif k == "unmet_prerequisites":
                kw[k] = {name: list(reasons) for name, reasons in v.items()}
            else:
                kw[k] = from_json_value(v)
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> "DesignReport":
        return cls.from_dict(json.loads(text))


def format_value(v) -> str:
    """A report value as the table prints it (6 significant digits, ``inf``, exponent form far from 1)."""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        v = float(v)
        if math.isinf(v):
            return "inf"
        if v != 0 and (abs(v) >= 1e6 or abs(v) < 1e-3):
            return f"{v:.6e}"
        return f"{v:.6g}"
    return str(v)
