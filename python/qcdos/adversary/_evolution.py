"""The search's working parts (private): the pool of scored masks and the moves of stages 2 and 3.

:class:`ScoredPool` keeps every mask scored so far (each simulated once) and
ranks them; :func:`mutate`, :func:`repair` and :func:`neighbourhood` are the
evolutionary stage's mutation and budget repair and the local stage's
neighbourhood (:mod:`qcdos.adversary.search` describes the stages). Only
:func:`qcdos.adversary.attack` uses them.
"""

from __future__ import annotations

import numpy as np

from .budget import Budget

__all__ = ["ScoredPool", "mutate", "neighbourhood", "repair"]


class ScoredPool:
    """Every mask scored so far (by its bytes): a mask is simulated once."""

    def __init__(self):
        self.index: dict[bytes, int] = {}
        self.masks: list = []
        self.primary: list = []
        self.secondary: list = []
        self.simulations = 0

    def score(self, masks, evaluate, E) -> np.ndarray:
        keys = [m.tobytes() for m in masks]
        new, seen = [], {}
        for i, key in enumerate(keys):
            if key not in self.index and key not in seen:
                seen[key] = len(new)
                new.append(i)
        if new:
            p, s, _ = evaluate(masks[new])
            self.simulations += len(new) * E
            for j, i in enumerate(new):
                self.index[keys[i]] = len(self.masks)
                self.masks.append(masks[i].copy())
                self.primary.append(float(p[j]))
                self.secondary.append(float(s[j]))
        return np.array([self.index[key] for key in keys], dtype=np.int64)

    def rank(self, ids) -> np.ndarray:
        """ids sorted worst-for-the-defender first (primary, secondary, then first scored)."""
        ids = np.unique(np.asarray(ids, dtype=np.int64))
        p = np.nan_to_num(np.array(self.primary)[ids], nan=-np.inf)
        s = np.nan_to_num(np.array(self.secondary)[ids], nan=-np.inf)
        return ids[np.lexsort((ids, -s, -p))]


# ------------------------------------------------------------------ mutation


def _runs(m: np.ndarray) -> list:
    padded = np.concatenate(([False], m, [False])).astype(np.int8)
    e = np.diff(padded)
    return list(zip(np.flatnonzero(e == 1), np.flatnonzero(e == -1)))


def mutate(m: np.ndarray, rng: np.random.Generator, budget: Budget) -> np.ndarray:
    c = m.copy()
    steps = budget.steps
    for _ in range(int(rng.integers(1, 4))):
        jam = np.flatnonzero(c[1:]) + 1
        free = np.flatnonzero(~c[1:]) + 1
        op = int(rng.integers(0, 4))
        if op == 0 and jam.size and free.size:  # move one jammed instant
            c[rng.choice(jam)] = False
            c[rng.choice(free)] = True
        elif op == 1 and jam.size:  # shift one burst
            runs = _runs(c)
            a, b = runs[int(rng.integers(len(runs)))]
            d = int(rng.choice([-3, -2, -1, 1, 2, 3]))
            c[a:b] = False
            lo, hi = max(1, a + d), min(steps + 1, b + d)
            c[lo:hi] = True
        elif op == 2 and jam.size and free.size:  # extend a burst, paid with an instant elsewhere
            runs = _runs(c)
            a, b = runs[int(rng.integers(len(runs)))]
            ends = [k for k in (a - 1, b) if 1 <= k <= steps and not c[k]]
            if ends:
                c[rng.choice(jam)] = False
                c[int(rng.choice(ends))] = True
        elif op == 3 and free.size:  # jam one more instant (repaired if over budget)
            c[rng.choice(free)] = True
    c[0] = False
    return c


def neighbourhood(m: np.ndarray, budget: Budget) -> np.ndarray:
    """Every mask one move away from m: one jammed instant moved to a free one, or one instant added;
    only those within the budget."""
    jam = np.flatnonzero(m[1:]) + 1
    free = np.flatnonzero(~m[1:]) + 1
    moves = np.repeat(m[None, :], jam.size * free.size + free.size, axis=0)
    r = np.arange(jam.size * free.size)
    moves[r, np.repeat(jam, free.size)] = False
    moves[r, np.tile(free, jam.size)] = True
    moves[jam.size * free.size + np.arange(free.size), free] = True
    return moves[budget.admissible(moves)] if len(moves) else moves


def repair(children: np.ndarray, parents: np.ndarray, budget: Budget, rng: np.random.Generator) -> np.ndarray:
    ok = budget.admissible(children)
    for _ in range(12):
        bad = np.flatnonzero(~ok)
        if not bad.size:
            break
        for r in bad:
            jam = np.flatnonzero(children[r, 1:]) + 1
            if jam.size:
                children[r, rng.choice(jam)] = False
        ok[bad] = budget.admissible(children[bad])
    bad = ~ok
    children[bad] = parents[bad]
    return children

