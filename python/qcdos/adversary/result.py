"""What a search is given and what it returns: :class:`Effort` and :class:`AttackResult`.

:class:`Effort` says how hard :func:`qcdos.adversary.attack` tries (the
stages and their sizes, the seed); :class:`AttackResult` holds the worst
schedule found, its scores, its check against the budget and what the
search cost, with a JSON-ready :meth:`AttackResult.to_dict`. Import them from
:mod:`qcdos.adversary` or :mod:`qcdos.adversary.search`, which re-export them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .budget import Budget

__all__ = ["Effort", "AttackResult"]


@dataclass(frozen=True)
class Effort:
    """How hard the search tries (the defaults: a few seconds for the paper's example).

    Attributes
    ----------
    max_period : int
        Periods 2..max_period of stage 1 (single bursts are always included).
    population, generations : int
        Stage 2: masks per generation and generations (0: periodic stage only).
    elite : int
        Masks carried unchanged into the next generation.
    x0_samples : int
        Open loop: initial states per candidate.
    seed : int
        Seed of the search's random choices (and of the open-loop initial states).
    threads : int or None
        Worker threads of the batch runs (None: every CPU).
    periodic : bool
        Run stage 1 (False: the evolutionary stage alone, from random masks).
    burst_stride : int
        Stage 1's single bursts start at every ``burst_stride``-th instant
        (1: every instant; the periodic family is always complete).
    local_steps : int
        Stage 3: steepest-ascent steps from the best schedule, each scoring its
        whole neighbourhood (every move of one jammed instant to a free one,
        and every added instant the budget allows); stops early at a local optimum.
    """

    max_period: int = 20
    population: int = 512
    generations: int = 6
    elite: int = 16
    x0_samples: int = 8
    seed: int = 0
    threads: int | None = None
    periodic: bool = True
    burst_stride: int = 1
    local_steps: int = 2

    def __post_init__(self):
        for name, lo in (("local_steps", 0), ("burst_stride", 1), ("max_period", 2), ("population", 2), ("generations", 0), ("elite", 1),
                         ("x0_samples", 1), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ConfigError(f"attack.{name}", f"expected an integer >= {lo}, got {v!r}")
        if self.elite >= self.population:
            raise ConfigError("attack.elite", f"must be smaller than population = {self.population}")


@dataclass
class AttackResult:
    """The worst schedule found, how it scores, and what the search cost.

    Attributes
    ----------
    mask : ndarray of bool, shape (steps + 1,)
        The schedule (``mask[k]``: instant k jammed); admissible (``verification``).
    objective, mode : str
    closed_loop : bool
    budget : Budget
    score, secondary : float
        The search's scores of ``mask`` (open loop: means over the initial states).
    details : dict
        On the scenario's own x0 (replay): ``ratio``, ``peak``, ``overflows``, ``time``.
    verification : dict
        :meth:`Budget.verify` of ``mask`` (``admissible`` is True).
    periodic : dict
        Stage 1: candidates scored and the best (``period``, ``burst``, ``phase``
        or ``start``, ``length``) with its score.
    history : list of float
        Best score after stage 1 and after every generation.
    simulations : int
        C++ runs made (candidates x initial states).
    candidates : int
        Distinct masks scored.
    seconds : float
        Wall time of the search.
    no_dos_score : float
        The objective without any DoS, on the same initial states (what the
        attack adds is ``score - no_dos_score``).
    """

    mask: np.ndarray
    objective: str
    mode: str
    closed_loop: bool
    budget: Budget
    score: float
    secondary: float
    details: dict
    verification: dict
    periodic: dict
    history: list
    simulations: int
    candidates: int
    seconds: float
    effort: Effort
    steps: int
    no_dos_score: float = float("nan")
    random: dict = field(default_factory=dict)

    @property
    def jammed_instants(self) -> list:
        return [int(k) for k in np.flatnonzero(self.mask)]

    def to_dict(self) -> dict:
        """JSON-ready summary (the mask as its jammed instants)."""
        from dataclasses import asdict

        return {"objective": self.objective, "mode": self.mode, "closed_loop": self.closed_loop,
                "budget": self.budget.to_dict(), "steps": self.steps, "score": float(self.score),
                "secondary": float(self.secondary), "no_dos_score": float(self.no_dos_score),
                "jammed": self.jammed_instants,
                "details": {k: _plain(v) for k, v in self.details.items()},
                "verification": {k: _plain(v) for k, v in self.verification.items()},
                "periodic": {k: _plain(v) for k, v in self.periodic.items()},
                "history": [float(h) for h in self.history], "simulations": int(self.simulations),
                "candidates": int(self.candidates), "seconds": float(self.seconds), "effort": asdict(self.effort),
                "random": {k: _plain(v) for k, v in self.random.items()}}


def _plain(v):
    if isinstance(v, np.ndarray):
        return [_plain(a) for a in v.tolist()] if v.ndim else _plain(v.item())
    if isinstance(v, (np.floating, float)):
        return float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v
