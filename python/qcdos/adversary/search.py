"""The search for the worst admissible DoS schedule: periodic families exhaustively, then evolution.

Stage 1, **periodic** (exhaustive): every mask "instant k >= 1 jammed iff
``(k - phase) mod period < burst``" for ``period`` in 2..``max_period``,
``burst`` in 1..period-1 and ``phase`` in 0..period-1, plus every single
burst (``start``, ``length``) — the periodic schedules whose period exceeds
the horizon — that the budget admits; duplicates are scored once.

Stage 2, **evolutionary** (instant level): a population of ``population``
masks — the best periodic ones, random masks of the budget and, for the
paper's budget, the greedy attacker — evolves for ``generations``
generations. Each generation keeps the best ``elite`` masks unchanged and
fills the rest with children of the best quarter: one to three mutations
(move one jammed instant, shift a burst by up to 3 instants, extend a burst
by one instant taken elsewhere, jam one more instant if the budget allows)
and, with probability 0.3, a one-point crossover with another parent. Children
outside the budget are repaired by freeing random jammed instants (up to 12
times, else the parent is kept). Every child is scored through the batch API
(:func:`qcdos.simulate_many`, one C++ run per mask and initial state); a mask
scored once is never simulated again.

Stage 3, **local**: up to ``local_steps`` steepest-ascent steps from the best
schedule, each scoring its whole neighbourhood (one jammed instant moved to
any free instant, or one instant added if the budget allows: about J (steps - J)
masks) and moving to the best neighbour if it is better. One ``numpy.random.Generator`` seeded
with ``seed`` drives every choice, and ranking is lexicographic on (primary,
secondary score, first found), so a search is reproducible bit for bit.

**Closed loop** (``closed_loop=True``): the attacker sees the state. The plant
is deterministic and the attacker knows the model, so a state-feedback policy
produces one schedule for the realised initial state, and the best policy is
the best schedule for that x0: the search scores candidates on the scenario's
own x0. **Open loop**: the attacker commits without seeing the state; each
candidate is scored by its mean objective over ``x0_samples`` initial states
drawn uniformly in ``[-C_x0, C_x0]`` (seeded), and the schedule found is then
also replayed on the scenario's x0.

This is a search, not a proof: the worst schedule it returns is a lower
bound on what an attacker can do within the budget, never the maximum.

:class:`Effort` and :class:`AttackResult` live in
:mod:`qcdos.adversary.result` and are re-exported here; the pool of scored
masks and the mutation, repair and neighbourhood moves are in the private
``qcdos.adversary._evolution``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..batch import simulate_many
from ..errors import ConfigError
from ..scenario import Scenario
from ..simulate import MODES, simulate
from ._evolution import ScoredPool, mutate, neighbourhood, repair
from .budget import Budget
from .objectives import check_objective, scores, summary_scores
from .result import AttackResult, Effort

__all__ = ["Effort", "AttackResult", "attack", "periodic_candidates", "evaluate_masks", "compare_random"]

_RECORD = ("xhat", "xtilde")


# ------------------------------------------------------------------ candidates


def periodic_candidates(budget: Budget, max_period: int, burst_stride: int = 1) -> tuple[np.ndarray, list]:
    """Stage 1's masks: the admissible periodic and single-burst schedules, without duplicates.

    Single bursts start at instants 1, 1 + burst_stride, ...

    Returns
    -------
    masks : ndarray of bool, (candidates, steps + 1)
    labels : list of dict
        Per mask its parameters (``period``, ``burst``, ``phase``) or (``start``, ``length``).
    """
    steps = budget.steps
    k = np.arange(steps + 1)
    params = [(p, b, ph) for p in range(2, min(max_period, steps) + 1) for b in range(1, p) for ph in range(p)]
    masks, labels = [], []
    if params:
        P = np.array(params)
        m = ((k[None, :] - P[:, 2:3]) % P[:, 0:1] < P[:, 1:2]) & (k[None, :] >= 1)
        masks.append(m)
        labels += [{"period": int(p), "burst": int(b), "phase": int(ph)} for p, b, ph in params]
    longest = steps if budget.kind == "paper" else max(budget.jammed, 0)
    bursts = [(s, L) for L in range(1, longest + 1) for s in range(1, steps - L + 2, burst_stride)]
    if bursts:
        B = np.array(bursts)
        m = (k[None, :] >= B[:, 0:1]) & (k[None, :] < B[:, 0:1] + B[:, 1:2])
        masks.append(m)
        labels += [{"start": int(s), "length": int(L)} for s, L in bursts]
    if not masks:
        return np.zeros((0, steps + 1), bool), []
    allm = np.concatenate(masks)
    ok = np.flatnonzero(budget.admissible(allm))
    allm = allm[ok]
    labels = [labels[i] for i in ok]
    _, first = np.unique(np.packbits(allm, axis=1), axis=0, return_index=True)
    first.sort()
    return allm[first], [labels[i] for i in first]


def _ensemble(scenario: Scenario, closed_loop: bool, effort: Effort, C_x0: float) -> list:
    if closed_loop:
        return [scenario]
    rng = np.random.default_rng([effort.seed, 1])
    return [scenario.replace(x0=rng.uniform(-C_x0, C_x0, size=scenario.x0.shape)) for _ in range(effort.x0_samples)]


def evaluate_masks(scenarios: list, masks: np.ndarray, steps: int, objective: str, mode: str, *,
                   threads=None, threshold: float = 1e-2, chunk: int = 2048):
    """Scores of every mask, averaged over ``scenarios`` (one per initial state), via simulate_many.

    Returns
    -------
    primary, secondary : ndarray
    details : dict of ndarray (per mask, means over the scenarios), and ``simulations``.
    """
    E = len(scenarios)
    prim, sec, det = [], [], []
    per = max(1, chunk // E)
    for lo in range(0, masks.shape[0], per):
        part = masks[lo:lo + per]
        dos = np.repeat(part, E, axis=0)
        scs = [s for _ in range(part.shape[0]) for s in scenarios]
        if objective == "disagreement":  # the summaries have it: no trace objects (3-4x faster)
            sm = simulate_many(scs, dos, steps, mode=mode, threads=threads, progress=False, threshold=threshold)
            p, s, d = summary_scores(sm)
        else:
            traces = simulate_many(scs, dos, steps, mode=mode, summary=False, record=_RECORD, threads=threads,
                                   progress=False)
            p, s, d = scores(objective, traces, scenarios[0], threshold)
        prim.append(p.reshape(-1, E).mean(axis=1))
        sec.append(s.reshape(-1, E).mean(axis=1))
        det.append({k: v.reshape(-1, E).astype(float).mean(axis=1) for k, v in d.items()})
    if not prim:
        return np.zeros(0), np.zeros(0), {}
    details = {k: np.concatenate([d[k] for d in det]) for k in det[0]}
    return np.concatenate(prim), np.concatenate(sec), details


# ------------------------------------------------------------------ the attack


def attack(scenario: Scenario, budget: Budget, objective: str = "disagreement", *, mode: str = "shared",
           closed_loop: bool = True, effort: Effort | None = None, C_x0: float = 1.0,
           threshold: float = 1e-2, extra_candidates=None) -> AttackResult:
    """Search for the admissible schedule that maximises ``objective`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    budget : Budget
        What the attacker may jam (:class:`Budget.fraction` or :class:`Budget.paper`);
        its ``steps`` and ``delta_t`` are the run's.
    objective : {"disagreement", "saturation", "time"}
    mode : {"shared", "faithful", "unquantized"}
        The simulator mode every candidate runs in (``"unquantized"``: the
        baseline with exact communication).
    closed_loop : bool
        True: the attacker sees the state (scored on the scenario's x0); False:
        scored by the mean over ``effort.x0_samples`` initial states in [-C_x0, C_x0].
    effort : Effort
    C_x0 : float
        Open loop: the range of the initial states.
    threshold : float
        Consensus threshold of the ``time`` objective.
    extra_candidates : array_like of bool, optional
        More masks for the initial population (e.g. a planted guess); filtered by the budget.

    Returns
    -------
    AttackResult

    Raises
    ------
    ConfigError
        For a bad objective, mode, budget or effort, or a budget whose
        ``delta_t`` differs from the scenario's.
    """
    t0 = time.perf_counter()
    effort = effort or Effort()
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    if not isinstance(budget, Budget):
        raise ConfigError("budget", f"expected a Budget, got {type(budget).__name__}")
    if mode not in MODES:
        raise ConfigError("mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
    check_objective(objective, mode)
    if not math.isclose(budget.delta_t, scenario.delta_t, rel_tol=1e-12):
        raise ConfigError("budget", f"delta_t = {budget.delta_t:g} differs from the scenario's {scenario.delta_t:g}")
    steps = budget.steps
    ens = _ensemble(scenario, bool(closed_loop), effort, C_x0)

    def evaluate(masks):
        return evaluate_masks(ens, masks, steps, objective, mode, threads=effort.threads, threshold=threshold)

    pool = ScoredPool()
    # The score without any DoS, on the same initial states: what the attack adds is the difference.
    no_dos = pool.score(np.zeros((1, steps + 1), bool), evaluate, len(ens))[0]
    pmasks, plabels = periodic_candidates(budget, effort.max_period, effort.burst_stride) if effort.periodic else (
        np.zeros((0, steps + 1), bool), [])
    pids = pool.score(pmasks, evaluate, len(ens)) if len(pmasks) else np.zeros(0, np.int64)
    periodic = {"candidates": int(len(pmasks))}
    if len(pmasks):
        best_p = pool.rank(pids)[0]
        where = int(np.flatnonzero(pids == best_p)[0])
        periodic.update(best=plabels[where], score=pool.primary[best_p])
    ranked = pool.rank(np.concatenate(([no_dos], pids)))
    history = [pool.primary[ranked[0]]] if len(ranked) else []

    rng = np.random.default_rng(effort.seed)
    if effort.generations > 0:
        init = [pool.masks[i] for i in ranked[: effort.population // 4]]
        extra = []
        if extra_candidates is not None:
            ex = np.atleast_2d(np.asarray(extra_candidates, dtype=bool))
            extra = list(ex[budget.admissible(ex)])
        if budget.kind == "paper":
            extra += list(budget.random_masks([0], p_start=1.0, p_continue=1.0))  # the greedy attacker
        need = max(0, effort.population - len(init) - len(extra))
        bursts = np.array([1.0, 2.0, 3.0, 5.0, 8.0])
        rand = []
        for j, b in enumerate(bursts):
            n = need // len(bursts) + (1 if j < need % len(bursts) else 0)
            if n:
                rand += list(budget.random_masks(rng.integers(0, 2**63, size=n), burst=float(b)))
        population = np.array(init + extra + rand, dtype=bool).reshape(-1, steps + 1)
        pop_ids = pool.score(population, evaluate, len(ens))
        for _ in range(effort.generations):
            order = pool.rank(pop_ids)
            elite = order[: effort.elite]
            parents = order[: max(2, len(order) // 4)]
            n_child = effort.population - len(elite)
            par = np.array([pool.masks[i] for i in rng.choice(parents, size=n_child)])
            children = np.empty_like(par)
            for r in range(n_child):
                c = par[r]
                if rng.random() < 0.3:
                    other = pool.masks[int(rng.choice(parents))]
                    cut = int(rng.integers(1, steps + 1))
                    c = np.concatenate((c[:cut], other[cut:]))
                children[r] = mutate(c, rng, budget)
            children = repair(children, par, budget, rng)
            child_ids = pool.score(children, evaluate, len(ens))
            pop_ids = np.concatenate((elite, child_ids))
            history.append(pool.primary[pool.rank(pop_ids)[0]])
        ranked = pool.rank(np.concatenate((ranked, pop_ids)))
    if not len(ranked):
        raise ConfigError("budget", "the budget admits no schedule to search over")
    best = ranked[0]
    for _ in range(effort.local_steps):
        hood = neighbourhood(pool.masks[best], budget)
        if not len(hood):
            break
        ids = pool.score(hood, evaluate, len(ens))
        top = pool.rank(np.concatenate(([best], ids)))[0]
        history.append(pool.primary[top])
        if top == best:
            break
        best = top
    mask = pool.masks[best]
    verification = budget.verify(mask)
    if not verification["admissible"]:  # the vectorised check and qcdos.dos disagree: a bug, never hidden
        raise RuntimeError(f"the schedule found is outside the budget by qcdos.dos's measure: {verification}")
    own_trace = simulate_many(scenario, mask[None, :], steps, mode=mode, summary=False, record=_RECORD, threads=1)
    _, _, own = scores(objective, own_trace, scenario, threshold)
    return AttackResult(mask=mask.copy(), objective=objective, mode=mode, closed_loop=bool(closed_loop),
                        budget=budget, score=pool.primary[best], secondary=pool.secondary[best],
                        details={k: float(v[0]) for k, v in own.items()}, verification=verification,
                        periodic=periodic, history=history, simulations=pool.simulations + 1,
                        no_dos_score=pool.primary[no_dos],
                        candidates=len(pool.masks), seconds=time.perf_counter() - t0, effort=effort, steps=steps)


def replay(result: AttackResult, scenario: Scenario):
    """The worst schedule run again with :func:`qcdos.simulate` on the scenario (its own x0)."""
    return simulate(scenario, result.mask, result.steps, mode=result.mode)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def compare_random(result: AttackResult, scenario: Scenario, seeds: int = 200, *, burst: float = 3.0,
                   C_x0: float = 1.0, confidence: float = 0.95, threshold: float = 1e-2) -> dict:
    """Random DoS at the same budget, scored like the attack (same initial states).

    Returns
    -------
    dict
        ``seeds``; ``mean`` with its ``confidence`` interval (normal
        approximation, ``mean_ci``), ``max``, ``quantile_95``; ``reached``: how
        many random schedules score at least the adversary's, with its
        Clopper-Pearson interval ``reached_ci``; ``margin_over_max`` and
        ``margin_over_mean``: the adversary's score minus those (objective
        units; ``disagreement`` in decades, log10 of the ratio).
    """
    masks = result.budget.random_masks(range(seeds), burst=burst)
    ens = _ensemble(scenario, result.closed_loop, result.effort, C_x0)
    p, _, d = evaluate_masks(ens, masks, result.steps, result.objective, result.mode,
                             threads=result.effort.threads, threshold=threshold)
    finite = np.where(np.isfinite(p), p, np.finfo(float).max)
    mean = float(np.mean(finite))
    half = 1.959963984540054 * float(np.std(finite, ddof=1)) / math.sqrt(len(finite)) if len(finite) > 1 else math.inf
    reached = int(np.count_nonzero(p >= result.score))
    lo, hi = clopper_pearson(reached, len(p), confidence)
    out = {"seeds": int(seeds), "burst": float(burst), "mean": mean, "mean_ci": [mean - half, mean + half],
           "max": float(np.max(p)), "quantile_95": float(np.quantile(p, 0.95)), "reached": reached,
           "reached_ci": [lo, hi], "margin_over_max": float(result.score - np.max(p)),
           "margin_over_mean": float(result.score - mean),
           "saturated_runs": int(np.count_nonzero(d["overflows"] > 0)),
           "converged_runs": int(np.count_nonzero(d["ratio"] < threshold))}
    result.random = out
    return out
