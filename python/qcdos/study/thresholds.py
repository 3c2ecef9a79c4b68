"""Measured thresholds by bisection on the batch API, beside the certified values.

Four searches, each for a target consensus probability ``target`` (the
fraction of seeds whose run reaches ``consensus``, :func:`qcdos.batch.classify`):

``fraction``
    The largest jammed fraction ``J/steps`` (family ``"fraction"``, its
    ``burst``) whose measured probability is at least ``target``.
``level``
    The same for the level ``Delta/tau_D + 1/T = (Q + J)/steps`` (family ``"level"``).
``R``
    The smallest quantizer range ``R`` reaching ``target`` (the study's DoS
    family), with its bits ``ceil(log2(2R + 1))`` per component.
``gamma2``
    The smallest zoom-out factor reaching ``target``, to a tolerance ``tol``
    inside ``range = [lo, hi]``.

**Monotonicity assumption.** Bisection finds *a* crossing of the target; it is
*the* threshold only if the probability is monotone in the parameter
(decreasing in the DoS amount, increasing in ``R`` and in ``gamma2`` on the
range searched). This is assumed, not proven: every evaluation made is
reported (:attr:`Threshold.evaluations`) so that a non-monotone probability
shows. A measured threshold is a statistical estimate from ``seeds`` draws
(Clopper-Pearson intervals on the probability at the threshold and at its
failing neighbour), valid for the horizon simulated; it is not a bound.

Certified values come from the design calculator (:func:`qcdos.design.analyze`):
Theorem 1's DoS bound ``level < -ln gamma1 / (ln gamma2 - ln gamma1)`` with
Lemma 3's ``Delta/tau_D < -ln gamma0 / ln(C_A C_J)`` (mapped to fractions of
instants through the family's burst length), the quantizer range ``R``
Theorem 1 requires for the DoS of the first seed (``eta``, ``kappa`` fitted),
the data-rate floor ``sum log2 |lambda_u(A)|`` (bits per sample, over the
unstable eigenvalues) and the interval of ``gamma2`` for which Lemma 3 and
Theorem 1 hold for the search's DoS.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..dos_families import FAMILIES, family_masks
from ..errors import ConfigError
from .result import proportion_ci
from .spec import SCENARIO_AXES, Cell

__all__ = ["Threshold", "Evaluation", "run_thresholds", "certified_dos_bounds", "data_rate_floor"]

_DEFAULT_GAMMA2_TOL = 0.005


@dataclass
class Evaluation:
    """One point of a search: parameter value, successes out of runs, estimate and interval."""

    value: float
    successes: int
    runs: int
    p: float
    ci_low: float
    ci_high: float
    passes: bool


@dataclass
class Threshold:
    """The result of one search (see the module docstring)."""

    kind: str
    target: float
    confidence: float
    value: float | None  # the measured threshold (None: not found in the range searched)
    at_threshold: Evaluation | None
    beyond: Evaluation | None  # the neighbour on the failing side
    certified: dict
    evaluations: list = field(default_factory=list)
    fixed: dict = field(default_factory=dict)
    note: str = ""
    assumption: str = ""

    def to_dict(self) -> dict:
        """Plain dict (evaluations as dicts), JSON-ready but for non-finite floats."""
        return asdict(self)


def data_rate_floor(A) -> float:
    """``log2 prod |lambda_u(A)|``: bits per sample below which no coder stabilises the unstable modes."""
    lam = np.abs(np.linalg.eigvals(np.asarray(A, dtype=np.float64)))
    return float(np.sum(np.log2(lam[lam >= 1.0])))


def certified_dos_bounds(scenario) -> dict:
    """Theorem 1's level bound and Lemma 3's ``Delta/tau_D`` bound (DoS-free quantities of analyze)."""
    from ..design import analyze

    rep = analyze(scenario)
    return {"theorem1_level_bound": rep.theorem1_bound, "lemma3_delta_over_tau_D_bound": rep.lemma3_bound,
            "rho_A": rep.rho_A, "rho_J": rep.rho_J, "C_A": rep.C_A, "C_J": rep.C_J}


class _Search:
    """Evaluations of one search, stored as cells of the study directory."""

    def __init__(self, spec, store, kind, fixed, run_kw):
        self.spec, self.store, self.kind, self.run_kw = spec, store, kind, run_kw
        cfg = spec.thresholds
        self.target, self.confidence = cfg["target"], cfg["confidence"]
        self.seeds = tuple(range(spec.seeds[0], spec.seeds[0] + cfg["seeds"]))
        self.scenario = dict(spec.fixed_scenario)
        self.dos = dict(spec.fixed_dos)
        self.fixed = dict(fixed)
        self.extra = {k: self.fixed.pop(k) for k in ("range", "tol", "max") if k in self.fixed}
        for k, v in self.fixed.items():
            (self.scenario if k in SCENARIO_AXES else self.dos)[k] = v
        self.evaluations: dict = {}

    def evaluate(self, value, family, scenario, dos) -> Evaluation:
        from .runner import run_cells

        key = float(value)
        if key in self.evaluations:
            return self.evaluations[key]
        cell = Cell(-1, scenario, dos, self.seeds, family)
        run_cells(self.spec, self.store, [cell], desc=f"threshold {self.kind}", **self.run_kw)
        frame = self.store.read(cell)
        k, n = int(frame["consensus"].sum()), len(frame)
        lo, hi = proportion_ci(k, n, self.confidence)
        ev = Evaluation(float(value), k, n, k / n, lo, hi, k / n >= self.target)
        self.evaluations[key] = ev
        return ev

    def result(self, value, at, beyond, certified, note="", assumption=""):
        evs = sorted(self.evaluations.values(), key=lambda e: e.value)
        return Threshold(self.kind, self.target, self.confidence, value, at, beyond, certified, evs,
                         self.fixed | self.extra, note, assumption)


def _integer_boundary(evaluate, lo: int, hi: int, passes_low: bool):
    """Bisection on integers in [lo, hi] for the last passing value (``passes_low``:
    passing at small values, e.g. DoS amount) or the first passing one (else)."""
    e_lo, e_hi = evaluate(lo), evaluate(hi)
    if passes_low:
        if not e_lo.passes:
            return None, None, e_lo
        if e_hi.passes:
            return hi, e_hi, None
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if evaluate(mid).passes:
                lo = mid
            else:
                hi = mid
        return lo, evaluate(lo), evaluate(hi)
    if e_lo.passes:
        return lo, e_lo, None
    if not e_hi.passes:
        return None, None, e_hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if evaluate(mid).passes:
            hi = mid
        else:
            lo = mid
    return hi, evaluate(hi), evaluate(lo)


_MONOTONE_DOS = ("assumed: the consensus probability does not increase with the amount of DoS "
                 "(every evaluation is listed)")


def _search_dos_amount(search, kind):
    spec = search.spec
    steps = spec.steps
    burst = search.dos.get("burst", spec.fixed_dos.get("burst", FAMILIES[kind]["burst"]))
    dos_base = {"burst": burst}
    sc = spec.scenario_for(search.scenario)

    def feasible(total):
        try:
            family_masks(kind, {kind: total / steps, "burst": burst}, steps, sc.delta_t, [0])
            return True
        except ConfigError:
            return False

    domain = [t for t in range(steps) if feasible(t)]

    def evaluate(i):
        t = domain[i]
        ev = search.evaluate(t / steps, kind, search.scenario, dict(dos_base, **{kind: t / steps}))
        return ev

    idx, at, beyond = _integer_boundary(evaluate, 0, len(domain) - 1, passes_low=True)
    value = None if idx is None else domain[idx] / steps
    bounds = certified_dos_bounds(sc)
    t1, l3 = bounds["theorem1_level_bound"], bounds["lemma3_delta_over_tau_D_bound"]
    cert = None
    for t in domain:  # the largest amount whose masks satisfy both DoS conditions (in instants)
        m = family_masks(kind, {kind: t / steps, "burst": burst}, steps, sc.delta_t, [0])[0]
        J, Q = int(m[1:].sum()), int((m[1:] & ~m[:-1]).sum())
        if (Q + J) / steps < t1 and Q / steps < l3:
            cert = t / steps
    note = "" if idx is not None else "no tolerable value: the smallest amount already fails the target"
    if at is not None and beyond is None:
        note = "the largest amount searched still meets the target: the threshold is above it"
    certified = dict(bounds, **{kind: cert, "burst": burst,
                                "note": "Theorem 1 / Lemma 3 DoS conditions only; the theorem also needs "
                                        "the quantizer range R_required"})
    return search.result(value, at, beyond, certified, note, _MONOTONE_DOS)


def _search_R(search):
    from ..design import analyze

    spec = search.spec
    family = spec.family

    def evaluate(R):
        return search.evaluate(R, family, dict(search.scenario, R=int(R)), search.dos)

    R_max = int(search.extra.get("max", 1 << 16))
    if R_max < 1:
        raise ConfigError("thresholds.R.max", f"expected an integer >= 1, got {R_max!r}")
    lo, hi = 1, 1
    while not evaluate(hi).passes and hi < R_max:  # exponential search for a passing R
        lo, hi = hi, min(hi * 2, R_max)
    R, at, beyond = _integer_boundary(evaluate, lo, hi, passes_low=False)
    sc = spec.scenario_for(dict(search.scenario, R=R or 1))
    mask = family_masks(family, search.dos, spec.steps, sc.delta_t, [search.seeds[0]])[0]
    from ..dos import DosSchedule

    rep = analyze(sc, DosSchedule.from_steps(mask, sc.delta_t), C_x0=spec.base.C_x0)
    bits = None if R is None else math.ceil(math.log2(2 * R + 1))
    certified = {"R_required": rep.R_required, "bits_required": rep.bits_required,
                 "data_rate_floor_bits": data_rate_floor(sc.A), "measured_bits_per_component": bits,
                 "measured_bits_per_transmission": None if bits is None else bits * sc.n,
                 "dos_level_of_first_seed": rep.dos_level, "eta": rep.eta, "kappa": rep.kappa}
    note = "" if R is not None else f"no R up to {hi} meets the target"
    return search.result(R, at, beyond, certified, note,
                         "assumed: the consensus probability does not decrease with R (every evaluation is listed)")


def _search_gamma2(search):
    from ..design import analyze
    from ..dos import DosSchedule

    spec = search.spec
    family = spec.family
    rng = search.extra.get("range", [1.0, 3.0])
    tol = float(search.extra.get("tol", _DEFAULT_GAMMA2_TOL))
    if not (isinstance(rng, list) and len(rng) == 2 and 0 < float(rng[0]) < float(rng[1])):
        raise ConfigError("thresholds.gamma2.range", f"expected [lo, hi] with 0 < lo < hi, got {rng!r}")
    if not tol > 0:
        raise ConfigError("thresholds.gamma2.tol", f"expected a tolerance > 0, got {tol!r}")

    def evaluate(g):
        return search.evaluate(g, family, dict(search.scenario, gamma2=float(g)), search.dos)

    lo, hi = float(rng[0]), float(rng[1])
    e_lo, e_hi = evaluate(lo), evaluate(hi)
    value = at = beyond = None
    note = ""
    if e_lo.passes:
        value, at, note = lo, e_lo, "the lower end of the range already meets the target"
    elif not e_hi.passes:
        beyond, note = e_hi, "the upper end of the range does not meet the target"
    else:
        at, beyond = e_hi, e_lo
        while hi - lo > tol:
            mid = round(0.5 * (lo + hi), 12)
            e = evaluate(mid)
            if e.passes:
                hi, at = mid, e
            else:
                lo, beyond = mid, e
        value = hi
    sc = spec.scenario_for(search.scenario)
    mask = family_masks(family, search.dos, spec.steps, sc.delta_t, [search.seeds[0]])[0]
    rep = analyze(sc, DosSchedule.from_steps(mask, sc.delta_t), C_x0=spec.base.C_x0)
    # Lemma 3: max(rho_J/gamma1, rho_A/gamma2) < (C_A C_J)^(-Delta/tau_D); Theorem 1:
    # level < -ln gamma1 / (ln gamma2 - ln gamma1) <=> gamma2 < gamma1^(1 - 1/level).
    g1 = sc.gamma1
    cap = (rep.C_A * rep.C_J) ** (-rep.delta_over_tau_D)
    lo_cert = max(rep.rho_A, rep.rho_A / cap) if rep.rho_J / g1 < cap else math.inf
    hi_cert = g1 ** (1.0 - 1.0 / rep.dos_level) if rep.dos_level > 0 else math.inf
    certified = {"gamma2_min": lo_cert if lo_cert < hi_cert else None,
                 "gamma2_max": hi_cert if lo_cert < hi_cert else None, "rho_A": rep.rho_A,
                 "dos_level_of_first_seed": rep.dos_level, "delta_over_tau_D": rep.delta_over_tau_D,
                 "tol": tol, "range": [float(rng[0]), float(rng[1])],
                 "note": "open interval of gamma2 where Lemma 3 and Theorem 1's DoS bound hold for the DoS of "
                         "the first seed (None: empty)"}
    return search.result(value, at, beyond, certified, note,
                         "assumed: the consensus probability does not decrease with gamma2 on the range "
                         "(every evaluation is listed)")


def run_thresholds(spec, store, *, scheduler=None, progress=None, threads=None) -> dict:
    """Run the searches of ``spec.thresholds["searches"]``; returns ``{kind: Threshold}``."""
    out = {}
    run_kw = dict(scheduler=scheduler, progress=progress, threads=threads)
    for kind, fixed in spec.thresholds["searches"].items():
        search = _Search(spec, store, kind, fixed, run_kw)
        if kind in ("fraction", "level"):
            out[kind] = _search_dos_amount(search, kind)
        elif kind == "R":
            out[kind] = _search_R(search)
        else:
            out[kind] = _search_gamma2(search)
    return out
