"""The bracket: certified bounds beside what random DoS, the adversary and exact communication measure.

For one example (default: the paper's general example), three quantities,
each from four sides:

* **tolerable jammed fraction** ``J/steps`` (at the example's R):
  certified by Lemma 3 and Theorem 1 (:func:`qcdos.design.analyze`), for any
  placement of the J instants (the worst case has J bursts of one instant:
  level ``2J/steps``) and for the random family's bursts; measured for random
  DoS (largest J with P(consensus) >= target, Clopper-Pearson interval), for
  the adversary (largest J at which the worst schedule found still reaches
  consensus) and, with ``mode="unquantized"``, for both again;
* **bits per component** ``ceil(log2(2R + 1))`` at a fixed budget: Theorem
  1's requirement, the minimal R measured for random DoS and for the
  adversary (consensus, and no saturation at all), the data-rate floor
  ``log2 prod |lambda_u(A)|``;
* **gamma2** at the example's R and the budget: the interval where Lemma 3 and
  Theorem 1 hold, and the smallest gamma2 that works for random DoS and for
  the adversary (bisection to ``gamma2_tol``).

Then, at the budget, every objective of :mod:`qcdos.adversary.objectives`:
the adversary's score against random DoS of the same budget, and by how much
it beats it (or not).

Measured thresholds are found by bisection and assume monotonicity (every
evaluation is kept in the JSON). The adversary's numbers come from a search:
its tolerable fraction, minimal R and minimal gamma2 are what the schedules
*found* allow — a weaker search finds fewer bad schedules and reports larger
tolerances, never smaller ones. They are estimates with the effort stated, not
tight limits.

The page and the figure (:func:`to_markdown`, :func:`bracket_figure`) live in
:mod:`qcdos.adversary.bracket_render` and are re-exported here.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..batch import simulate_many
from ..errors import ConfigError
from .bracket_render import bracket_figure, to_markdown
from .budget import Budget
from .objectives import OBJECTIVES, objective_label
from .search import Effort, attack, clopper_pearson, compare_random, evaluate_masks

__all__ = ["BracketEffort", "EFFORTS", "run_bracket", "write_bracket", "bracket_figure"]


@dataclass(frozen=True)
class BracketEffort:
    """The effort of :func:`run_bracket` (see :data:`EFFORTS`)."""

    seeds: int = 100            # random DoS draws per evaluation
    objective_seeds: int = 200  # random DoS draws of the objective comparison
    attack: Effort = field(default_factory=lambda: Effort(max_period=12, population=128, generations=3, elite=8))
    threshold_attack: Effort = field(default_factory=lambda: Effort(max_period=6, population=48, generations=2,
                                                                    elite=4, burst_stride=3, local_steps=0))
    max_jammed: int = 40        # J searched in 0..max_jammed
    R_max: int = 64
    gamma2_range: tuple = (1.0, 1.4)
    gamma2_tol: float = 0.01


#: ``reduced`` (the test suite, ~10 s), ``default`` (``qcdos reproduce bracket``), ``full`` (see docs/adversary.md).
EFFORTS = {
    "reduced": BracketEffort(seeds=30, objective_seeds=40,
                             attack=Effort(max_period=4, population=24, generations=1, elite=4, burst_stride=5,
                                           local_steps=0),
                             threshold_attack=Effort(max_period=3, population=16, generations=1, elite=2,
                                                     burst_stride=10, local_steps=0),
                             max_jammed=32, R_max=16, gamma2_tol=0.05),
    "default": BracketEffort(),
    "full": BracketEffort(seeds=400, objective_seeds=1000,
                          attack=Effort(max_period=30, population=2048, generations=12, elite=64, local_steps=6),
                          threshold_attack=Effort(max_period=20, population=512, generations=6, elite=16,
                                                  local_steps=2),
                          max_jammed=50, R_max=256, gamma2_tol=0.0025),
}


def _bits(R):
    return None if R is None else int(math.ceil(math.log2(2 * R + 1)))


def _data_rate_floor(A) -> float:
    lam = np.abs(np.linalg.eigvals(np.asarray(A, dtype=np.float64)))
    return float(np.sum(np.log2(lam[lam >= 1.0])))


class _Evaluator:
    """Random-DoS and adversarial verdicts, with every evaluation kept."""

    def __init__(self, example, steps, effort, target, confidence, burst, threads):
        self.ex, self.steps, self.effort = example, steps, effort
        self.target, self.confidence, self.burst, self.threads = target, confidence, burst, threads
        self.log: dict = {}
        self.attacks = 0
        self.simulations = 0

    def budget(self, J):
        return Budget.fraction(J / self.steps, self.steps, self.ex.scenario.delta_t)

    def random(self, key, scenario, J, mode="shared", no_overflow=False):
        masks = self.budget(J).random_masks(range(self.effort.seeds), burst=self.burst)
        self.simulations += len(masks)
        if no_overflow:  # saturation at the instants whose encoder input is resolved, as the attack counts it
            _, _, d = evaluate_masks([scenario], masks, self.steps, "saturation", mode, threads=self.threads)
            ok = np.asarray(d["overflows"]) == 0
        else:
            sm = simulate_many(scenario, masks, self.steps, mode=mode, threads=self.threads, progress=False)
            ok = np.asarray(sm["consensus"], bool)
        k, n = int(ok.sum()), len(ok)
        lo, hi = clopper_pearson(k, n, self.confidence)
        ev = {"J": J, "successes": k, "runs": n, "p": k / n, "ci": [lo, hi], "passes": k / n >= self.target}
        self.log.setdefault(key, []).append(ev)
        return ev

    def adversary(self, key, scenario, J, mode="shared", objective="disagreement", effort=None):
        res = attack(scenario, self.budget(J), objective, mode=mode, effort=effort or self.effort.threshold_attack,
                     C_x0=self.ex.C_x0)
        self.attacks += 1
        self.simulations += res.simulations
        if objective == "disagreement":
            ratio = 10.0 ** res.score
            passes = bool(ratio < 1e-2)
            ev = {"J": J, "worst_ratio": ratio, "passes": passes}
        else:  # saturation: passes when the attacker could not force an overflow
            passes = bool(res.details["overflows"] == 0)
            ev = {"J": J, "worst_peak": res.score, "passes": passes}
        ev.update(jammed=res.jammed_instants, candidates=res.candidates, simulations=res.simulations)
        self.log.setdefault(key, []).append(ev)
        return ev


def _negate(e: dict) -> dict:
    """An evaluation read the other way round ("passes" = the attack or random DoS saturated an encoder;
    for random DoS ``p`` becomes the saturated fraction)."""
    e = dict(e, passes=not e["passes"])
    if "p" in e:
        e.update(p=1 - e["p"], ci=[1 - e["ci"][1], 1 - e["ci"][0]], successes=e["runs"] - e["successes"])
    return e


def _narrow(evaluate, a, e_a, b, e_b, midpoint, close_enough):
    """Shrink [a, b], whose ends evaluate differently (``passes``), to two ends
    ``close_enough`` apart that still do; returns (a, e_a, b, e_b)."""
    while not close_enough(a, b):
        mid = midpoint(a, b)
        e = evaluate(mid)
        if e["passes"] == e_a["passes"]:
            a, e_a = mid, e
        else:
            b, e_b = mid, e
    return a, e_a, b, e_b


def _integer_midpoint(a, b):
    return (a + b) // 2


def _adjacent(a, b):
    return b - a <= 1


def _last_passing(evaluate, lo, hi):
    """Largest integer in [lo, hi] that passes (bisection; passing assumed at small values)."""
    e_lo = evaluate(lo)
    if not e_lo["passes"]:
        return None, e_lo, e_lo
    e_hi = evaluate(hi)
    if e_hi["passes"]:
        return hi, e_hi, None
    last, at, _, beyond = _narrow(evaluate, lo, e_lo, hi, e_hi, _integer_midpoint, _adjacent)
    return last, at, beyond


def _first_passing(evaluate, lo, hi):
    """Smallest integer in [lo, hi] that passes (exponential search, then bisection)."""
    prev, cur = lo - 1, lo
    e = evaluate(cur)
    beyond = None
    while not e["passes"]:
        if cur >= hi:
            return None, None, e
        prev, cur = cur, min(hi, 2 * cur)
        beyond = e
        e = evaluate(cur)
    if prev < lo:
        return cur, e, None
    _, beyond, first, at = _narrow(evaluate, prev, beyond, cur, e, _integer_midpoint, _adjacent)
    return first, at, beyond


def _first_passing_real(evaluate, lo, hi, tol):
    """Smallest value in [lo, hi] that passes, to within ``tol`` (bisection)."""
    e_lo, e_hi = evaluate(lo), evaluate(hi)
    if e_lo["passes"]:
        return lo, e_lo, None
    if not e_hi["passes"]:
        return None, None, e_hi
    _, beyond, first, at = _narrow(evaluate, lo, e_lo, hi, e_hi, lambda a, b: round(0.5 * (a + b), 12),
                                   lambda a, b: b - a <= tol)
    return first, at, beyond


def run_bracket(example=None, *, effort: str | BracketEffort = "default", jammed: int | None = None,
                burst: float = 19 / 15, target: float = 0.9, confidence: float = 0.95, threads=None) -> dict:
    """Compute the bracket (see the module docstring).

    Parameters
    ----------
    example : qcdos.examples.Example, optional
        Default: :func:`qcdos.examples.paper_general`.
    effort : {"reduced", "default", "full"} or BracketEffort
    jammed : int, optional
        The budget (jammed instants) of the bits, gamma2 and objective rows;
        default: the example's DoS time in instants (1.9 s of 10 s: 19 of 100
        for the paper's general example).
    burst : float
        Mean burst length of the random DoS (default 19/15, the paper's).
    target, confidence : float
        Consensus probability asked of random DoS, and the intervals' level.

    Returns
    -------
    dict
        ``rows`` (the table), ``objectives`` (adversary vs random), ``evaluations``
        and ``effort``, JSON-ready, and ``worst_results``: the
        :class:`~qcdos.adversary.AttackResult` of every objective (not JSON;
        :func:`write_bracket` saves their schedules).
    """
    from ..design import analyze
    from ..dos import DosSchedule
    from ..examples import paper_general

    t0 = time.perf_counter()
    ex = example or paper_general()
    if isinstance(effort, str):
        if effort not in EFFORTS:
            raise ConfigError("effort", f"expected one of {', '.join(EFFORTS)}, got {effort!r}")
        effort = EFFORTS[effort]
    if effort.attack.threads is None and threads is not None:
        effort = replace(effort, attack=replace(effort.attack, threads=threads),
                         threshold_attack=replace(effort.threshold_attack, threads=threads))
    sc, steps, dt = ex.scenario, ex.steps, ex.scenario.delta_t
    if jammed is None:  # the example's DoS time in instants (1.9 s of 10 s: 19 of 100)
        jt = ex.dos_spec.get("jammed_time")
        jammed = int(round(jt / dt)) if jt is not None else int(ex.dos.statistics(ex.horizon, dt).jammed_instants)
    ev = _Evaluator(ex, steps, effort, target, confidence, burst, threads)
    rows = {}

    # ---------------------------------------------------------------- jammed fraction
    design = analyze(sc)
    t1, l3 = design.theorem1_bound, design.lemma3_bound
    any_place = max((J for J in range(steps + 1) if 2 * J / steps < t1 and J / steps < l3), default=0)
    fam = max((J for J in range(steps + 1)
               if (J + max(1, round(J / burst))) / steps < t1 and max(1, round(J / burst)) / steps < l3), default=0)
    Jmax = min(effort.max_jammed, steps)
    frac = {"certified_any_placement": any_place / steps, "certified_random_bursts": fam / steps,
            "theorem1_level_bound": t1, "lemma3_delta_over_tau_D_bound": l3,
            "note": "Lemma 3 and Theorem 1's DoS conditions in instants (level (Q+J)/steps, Delta/tau_D = Q/steps); "
                    "the theorem also needs R >= R_required"}
    for key, mode in (("random", "shared"), ("unquantized_random", "unquantized")):
        J, at, beyond = _last_passing(lambda J, m=mode, k=key: ev.random(k, sc, J, m), 0, Jmax)
        frac[key] = {"value": None if J is None else J / steps, "at": at, "beyond": beyond}
    for key, mode in (("adversarial", "shared"), ("unquantized_adversarial", "unquantized")):
        J, at, beyond = _last_passing(lambda J, m=mode, k=key: ev.adversary(k, sc, J, m), 0, Jmax)
        frac[key] = {"value": None if J is None else J / steps, "at": at, "beyond": beyond}
    # The smallest budget at which the attacker forces an encoder overflow (at instants whose input is
    # resolved), and how often random DoS of that budget saturates.
    J, at, beyond = _first_passing(lambda J: _negate(ev.adversary("saturation_budget", sc, J, objective="saturation")),
                                   1, Jmax)
    sat = {"adversary_jammed": J, "adversary_fraction": None if J is None else J / steps, "at": at, "beyond": beyond,
           "without_dos": _negate(ev.random("saturation_without_dos", sc, 0, no_overflow=True))}
    if J is not None:
        sat["random_at_that_budget"] = _negate(ev.random("saturation_budget_random", sc, J, no_overflow=True))
    frac["forced_saturation"] = sat
    rows["jammed_fraction"] = frac

    # ---------------------------------------------------------------- bits per component
    rep = analyze(sc, ex.dos, C_x0=ex.C_x0, horizon=ex.horizon)
    bits = {"budget_jammed": jammed, "theorem1_R_required": rep.R_required, "theorem1_bits": rep.bits_required,
            "data_rate_floor_bits_per_sample": _data_rate_floor(sc.A),
            "note": "Theorem 1's R for the example's own DoS (eta, kappa fitted), C_x0 of the example"}
    searches = (("random", lambda R: ev.random("R_random", sc.replace(R=int(R)), jammed)),
                ("adversarial", lambda R: ev.adversary("R_adversarial", sc.replace(R=int(R)), jammed)),
                ("random_no_saturation",
                 lambda R: ev.random("R_random_no_saturation", sc.replace(R=int(R)), jammed, no_overflow=True)),
                ("adversarial_no_saturation",
                 lambda R: ev.adversary("R_adversarial_no_saturation", sc.replace(R=int(R)), jammed,
                                        objective="saturation")))
    for key, fn in searches:
        R, at, beyond = _first_passing(fn, 1, effort.R_max)
        bits[key] = {"R": R, "bits": _bits(R), "at": at, "beyond": beyond}
    rows["bits"] = bits

    # ---------------------------------------------------------------- gamma2
    masks = Budget.fraction(jammed / steps, steps, dt).random_masks([0], burst=burst)
    rep0 = analyze(sc, DosSchedule.from_steps(masks[0], dt), C_x0=ex.C_x0, horizon=ex.horizon)
    cap = (rep0.C_A * rep0.C_J) ** (-rep0.delta_over_tau_D)
    lo_cert = max(rep0.rho_A, rep0.rho_A / cap) if rep0.rho_J / sc.gamma1 < cap else math.inf
    hi_cert = sc.gamma1 ** (1.0 - 1.0 / rep0.dos_level) if rep0.dos_level > 0 else math.inf
    g2 = {"budget_jammed": jammed, "rho_A": rep0.rho_A, "paper_condition": f"gamma2 > rho(A) = {rep0.rho_A:.4f}",
          "certified_interval": [lo_cert, hi_cert] if lo_cert < hi_cert else None,
          "certified_for_level": rep0.dos_level, "scenario_gamma2": sc.gamma2}
    lo, hi = effort.gamma2_range
    for key, fn in (("random", lambda g: ev.random("gamma2_random", sc.replace(gamma2=float(g)), jammed)),
                    ("adversarial", lambda g: ev.adversary("gamma2_adversarial", sc.replace(gamma2=float(g)),
                                                           jammed))):
        v, at, beyond = _first_passing_real(fn, lo, hi, effort.gamma2_tol)
        g2[key] = {"value": v, "at": at, "beyond": beyond, "tol": effort.gamma2_tol, "range": [lo, hi]}
    rows["gamma2"] = g2

    # ---------------------------------------------------------------- objectives at the budget
    objectives = {}
    worst = {}
    budget = Budget.fraction(jammed / steps, steps, dt)
    for obj in OBJECTIVES:
        res = attack(sc, budget, obj, effort=effort.attack, C_x0=ex.C_x0)
        worst[obj] = res
        ev.attacks += 1
        ev.simulations += res.simulations
        rnd = compare_random(res, sc, effort.objective_seeds, burst=burst, C_x0=ex.C_x0, confidence=confidence)
        ev.simulations += effort.objective_seeds
        objectives[obj] = {"label": objective_label(obj), "adversary": res.score, "no_dos": res.no_dos_score,
                           "jammed": res.jammed_instants,
                           "details": res.details, "candidates": res.candidates, "simulations": res.simulations,
                           "seconds": res.seconds, "random": rnd, "beats_random": bool(res.score > rnd["max"]),
                           "beats_random_mean": bool(res.score > rnd["mean_ci"][1])}
    return {"example": ex.name, "steps": steps, "R": sc.R, "burst": burst, "target": target,
            "confidence": confidence, "effort": _plain_effort(effort), "rows": rows, "objectives": objectives,
            "evaluations": ev.log, "attacks": ev.attacks, "simulations": ev.simulations,
            "seconds": time.perf_counter() - t0, "worst_results": worst}


def _plain_effort(e: BracketEffort) -> dict:
    d = asdict(e)
    d["gamma2_range"] = list(e.gamma2_range)
    return d


def write_bracket(out, *, effort="default", figure_format: str = "png", dpi: float = 150, example=None,
                  figure: bool = True) -> dict:
    """Run the bracket and write ``bracket.md``, ``bracket.json``, ``bracket.<format>`` and the worst
    schedule of every objective (``worst_<objective>.toml``, replayed and checked) to ``out``."""
    from ..examples import paper_general
    from .files import load_schedule, save_schedule
    from .search import replay

    out = Path(out)
    data = run_bracket(example, effort=effort)
    sc = (example or paper_general()).scenario
    # The worst schedule of every objective, saved, read back and replayed with qcdos.simulate: it must
    # give the batch run's trace bit for bit.
    for obj, res in data.pop("worst_results").items():
        path = out / f"worst_{obj}.toml"
        save_schedule(res, path)
        mask = load_schedule(path)
        batch = simulate_many(sc, mask[None, :], res.steps, mode=res.mode, summary=False, threads=1)[0]
        identical = bool(np.array_equal(mask, res.mask) and replay(res, sc).equals(batch))
        data["objectives"][obj].update(saved=path.name, replay_identical=identical)
        if not identical:
            raise RuntimeError(f"the saved worst schedule {path} does not replay identically")
    name = None
    if figure:
        name = f"bracket.{figure_format}"
        bracket_figure(data).savefig(out / name, dpi=dpi, format=figure_format)
    (out / "bracket.md").write_text(to_markdown(data, name))
    (out / "bracket.json").write_text(json.dumps(_json_ready(data), indent=2, allow_nan=False) + "\n")
    return data


def _json_ready(obj):
    if isinstance(obj, dict):
        return {str(k): _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else str(v)
    if isinstance(obj, np.ndarray):
        return _json_ready(obj.tolist())
    return obj
