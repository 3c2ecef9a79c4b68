"""Time-constrained DoS: schedules, measurements, (eta, kappa) fitting, generators.

The paper (Section II-C) describes the attacker by the sequence of off/on
transitions ``h_q`` and the DoS intervals

    H_q = {h_q} U [h_q, h_q + tau_q),   tau_q >= 0,

(``tau_q = 0`` is a single pulse at ``h_q``). On a window ``[tau, t]``,
``n(tau, t)`` counts the transitions ``h_q`` in the window and
``|Xi(tau, t)|`` is the measure of ``U_q H_q  n  [tau, t]``. Assumptions 1 and 2
bound them by ``eta + (t - tau)/tau_D`` and ``kappa + (t - tau)/T`` on every
window with ``tau, t >= Delta``.

A :class:`DosSchedule` is that continuous-time signal. It maps to the
discrete world of the algorithm through :meth:`DosSchedule.jammed`: the
transmission attempt at instant ``k`` (time ``k*Delta``) fails iff
``k*Delta`` lies in some ``H_q``.

Conventions (see ``docs/dos.md`` for the reasoning)
---------------------------------------------------
* **Back-to-back intervals are merged.** ``[a, b)`` followed by ``[b, c)`` is
  the single interval ``[a, c)``: the DoS signal never switches off at ``b``, so
  there is no off/on transition there and ``n`` counts one. Intervals whose
  sets intersect (including a pulse at the start of another interval) are
  rejected, and so is a pulse exactly at the (open) end of an interval (the
  union ``[a, b]`` is not of the paper's form). "Touching" is decided with the
  tolerance ``1e-12 * max(1, |b|)`` so that ``0.1 + 0.2`` touches ``0.3``.
* **Instants vs interval ends.** Instant ``k`` is compared with the interval
  ends in units of ``Delta`` with tolerance ``1e-9``: an instant within
  ``1e-9 * Delta`` of a boundary is taken to be *on* it (so ``3 * 0.1`` is at
  ``0.3``: jammed by ``[0.3, 0.5)``, not jammed by ``[0.1, 0.3)``). Continuous-
  time measurements (:meth:`~DosSchedule.transitions`,
  :meth:`~DosSchedule.jammed_time`) use plain float comparisons.
* **Instant 0 is never jammed.** Transmissions start at ``k = 1``; a DoS
  covering ``t = 0`` has no attempt to spoil there.

The implementation is split by concern: :mod:`qcdos.dos_schedule` (the
schedule and its measurements) and :mod:`qcdos.dos_generators` (periodic and
random attackers); this module re-exports their public names.
"""

from __future__ import annotations

from .dos_generators import periodic, random_schedule
from .dos_schedule import GRID_TOL, TOUCH_RTOL, DosFit, DosSchedule, DosStatistics  # noqa: F401 (the constants)

__all__ = [
    "DosSchedule",
    "DosStatistics",
    "DosFit",
    "periodic",
    "random_schedule",
]
