"""Adversarial DoS: the worst admissible schedule a search finds, beside random DoS and the certified bounds.

Given a scenario and a budget — a jammed fraction of instants
(:meth:`Budget.fraction`) or the paper's (eta, tau_D, kappa, T)
(:meth:`Budget.paper`) — :func:`attack` searches for the admissible schedule
that maximises an objective (:data:`OBJECTIVES`: final disagreement, peak
quantizer input relative to (2R+1) sigma, time to consensus): exhaustively
over periodic families, then by an evolutionary search over instant-level
schedules scored through :func:`qcdos.simulate_many`. Every returned schedule
is measured by :mod:`qcdos.dos` against the budget and replays bit for bit in
:func:`qcdos.simulate`. :func:`compare_random` scores random DoS at the same
budget; ``qcdos attack CONFIG.toml`` runs all of it from a file
(:mod:`qcdos.adversary.files`), and ``qcdos reproduce bracket`` sets the
measured numbers beside the certified ones (:mod:`qcdos.adversary.bracket`).
See ``docs/adversary.md``.

A search, not a proof: what it finds bounds the attacker's power from below.
"""

from .budget import Budget
from .objectives import OBJECTIVES, scores
from .search import AttackResult, Effort, attack, compare_random, evaluate_masks, periodic_candidates, replay
from .files import AttackSpec, load_attack, load_schedule, run_attack_file, save_schedule

__all__ = ["AttackResult", "AttackSpec", "Budget", "Effort", "OBJECTIVES", "attack", "compare_random",
           "evaluate_masks", "load_attack", "load_schedule", "periodic_candidates", "replay", "run_attack_file",
           "save_schedule", "scores"]
