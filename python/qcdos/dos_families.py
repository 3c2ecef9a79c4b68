"""DoS families as study axes: many per-instant masks at C++ speed.

The generators of :mod:`qcdos.dos` build one continuous-time schedule at a
time, in seconds and interval counts. A study sweeps instead over a DoS
*parameter* and needs, for every value, one mask per seed, in the terms the
question is asked in. Each function here returns a boolean array of shape
``(len(seeds), steps + 1)``, row ``r`` drawn from its own seed ``seeds[r]``
alone (``std::mt19937_64`` in C++, :mod:`qcdos._core`), so a mask depends on
its seed and parameters only: two cells of a study that differ in a scenario
parameter see the very same attacks (common random numbers), and a row can be
regenerated on its own. Row ``r`` can be passed as it is to
:func:`qcdos.simulate_many` (a 2-D array is one mask per run).

Every jammed instant stands for one sampling period of DoS: the schedule
:meth:`DosSchedule.from_steps` builds from a mask has one interval per run of
jammed instants, so over ``[0, steps*Delta]`` ``n`` is the number of runs
(bursts) ``Q`` and ``|Xi|`` is ``J * Delta`` for ``J`` jammed instants (one
``Delta`` less when a run ends at the last instant, which the window clips).
The paper's quantities are then, in instants,

* jammed fraction ``J / steps`` (``1/T``),
* ``Delta / tau_D = Q / steps``,
* level ``Delta/tau_D + 1/T = (Q + J) / steps``.

Families (:data:`FAMILIES`, the ``family`` of :func:`family_masks`)
---------------------------------------------------------------------
``"none"``
    No DoS.
``"fraction"`` (``fraction``, ``burst``)
    Exactly ``J = round(fraction * steps)`` jammed instants in
    ``Q = round(J / burst)`` bursts (at least 1 when ``J > 0``; at most what
    the free instants can separate), uniform over all such masks.
``"level"`` (``level``, ``burst``)
    ``Q + J = round(level * steps)`` with ``J / Q`` close to ``burst``:
    ``Q = round(level * steps / (1 + burst))``, ``J = round(level*steps) - Q``.
``"random"`` (``n_intervals``, ``jammed_time``)
    The paper's statistics of Section IV: exactly ``n(0, steps*Delta) =
    n_intervals`` bursts and ``J = round(jammed_time / Delta)`` jammed instants
    (e.g. 15 bursts, 1.9 s over 10 s), uniformly placed.
``"periodic"`` (``period``, ``jammed``, ``phase``; instants)
    Instant ``k >= 1`` jammed iff ``(k - phase) mod period < jammed``;
    ``phase = -1`` draws a phase per seed.
``"budget"`` (``eta``, ``tau_D``, ``kappa``, ``T`` in seconds; ``p_start``, ``p_continue``)
    An attacker that uses the budgets of Assumptions 1 and 2 and never breaks
    them: at every instant it starts a burst with probability ``p_start`` or
    continues one with probability ``p_continue``, whenever the budgets still
    allow it (both 1, the default: the greedy attacker that jams whenever it may;
    the same mask for every seed). The fitted ``eta``/``kappa`` of every mask
    (:meth:`DosSchedule.fit`) are at most the given ones.
"""

from __future__ import annotations

import math
import numbers
from typing import Mapping

import numpy as np

from .errors import ConfigError

__all__ = ["FAMILIES", "fraction_masks", "level_masks", "random_masks", "periodic_masks", "budget_masks",
           "family_masks", "mask_statistics"]

#: The family names of :func:`family_masks` and the parameters each takes
#: (the values are the defaults; ``None``: required).
FAMILIES: dict[str, dict] = {
    "none": {},
    "fraction": {"fraction": None, "burst": 3.0},
    "level": {"level": None, "burst": 3.0},
    "random": {"n_intervals": None, "jammed_time": None},
    "periodic": {"period": None, "jammed": None, "phase": 0},
    "budget": {"eta": None, "tau_D": None, "kappa": None, "T": None, "p_start": 1.0, "p_continue": 1.0},
}


def _seeds(seeds) -> np.ndarray:
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        seeds = [seeds]
    try:
        values = list(seeds)
    except TypeError:
        raise ConfigError("seeds", f"expected an integer or a sequence of integers, got {seeds!r}") from None
    for s in values:
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, numbers.Integral) or not 0 <= int(s) < 2**64:
            raise ConfigError("seeds", f"expected integers in [0, 2^64), got {s!r}")
    return np.array([int(s) for s in values], dtype=np.uint64)


def _steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
        raise ConfigError("steps", f"expected an integer >= 1, got {steps!r}")
    return int(steps)


def _real(field, value, lo=None, hi=None, *, lo_open=False, allow_inf=False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(field, f"expected a real number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(field, f"expected a finite number, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ConfigError(field, f"must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
    if hi is not None and v > hi:
        raise ConfigError(field, f"must be <= {hi:g}, got {value!r}")
    return v


def _int(field, value, lo) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < lo:
        raise ConfigError(field, f"expected an integer >= {lo}, got {value!r}")
    return int(value)


def _bursts_for(jammed: int, wanted: float, steps: int) -> int:
    """Bursts for ``jammed`` instants near ``wanted``, within what is feasible."""
    if jammed == 0:
        return 0
    most = min(jammed, steps - jammed + 1)  # every burst >= 1 instant, a free instant between bursts
    return int(min(most, max(1, round(wanted))))


def _compositions(steps: int, jammed: int, bursts: int, seeds: np.ndarray) -> np.ndarray:
    from . import _core

    return _core.composition_masks(steps, jammed, bursts, seeds)


def fraction_masks(steps: int, fraction: float, seeds, *, burst: float = 3.0) -> np.ndarray:
    """Masks with exactly ``round(fraction * steps)`` jammed instants (family ``"fraction"``).

    Parameters
    ----------
    steps : int
        Instants after k = 0 (masks have ``steps + 1`` entries).
    fraction : float
        Jammed fraction of the instants 1..steps, in [0, 1).
    seeds : int or sequence of int
        One mask per seed.
    burst : float
        Mean burst length in instants (>= 1): ``Q = round(J / burst)`` bursts.
    """
    steps = _steps(steps)
    f = _real("fraction", fraction, 0.0)
    if not f < 1.0:
        raise ConfigError("fraction", f"must be < 1 (some instants must get through), got {fraction!r}")
    b = _real("burst", burst, 1.0)
    jammed = int(round(f * steps))
    return _compositions(steps, jammed, _bursts_for(jammed, jammed / b, steps), _seeds(seeds))


def level_masks(steps: int, level: float, seeds, *, burst: float = 3.0) -> np.ndarray:
    """Masks with ``Q + J = round(level * steps)`` (family ``"level"``, ``level = Delta/tau_D + 1/T``).

    ``Q = round(level * steps / (1 + burst))`` bursts of ``J = round(level * steps) - Q``
    jammed instants in total; ``level`` in [0, 1).
    """
    steps = _steps(steps)
    lev = _real("level", level, 0.0)
    if not lev < 1.0:
        raise ConfigError("level", f"must be < 1 (Lemma 1: otherwise DoS may never end), got {level!r}")
    b = _real("burst", burst, 1.0)
    total = int(round(lev * steps))
    if total == 0:
        return _compositions(steps, 0, 0, _seeds(seeds))
    bursts = min(max(1, int(round(total / (1.0 + b)))), total // 2)  # every burst holds >= 1 instant
    jammed = total - bursts
    if bursts < 1 or bursts - 1 > steps - jammed:
        raise ConfigError("level", f"{level!r} over {steps} instants with burst {b:g} gives no feasible "
                                   "(bursts, jammed instants) pair; use a longer horizon or another burst length")
    return _compositions(steps, jammed, bursts, _seeds(seeds))


def random_masks(steps: int, n_intervals: int, jammed_time: float, delta_t: float, seeds) -> np.ndarray:
    """Masks with the paper's statistics (family ``"random"``): ``n_intervals`` bursts,
    ``round(jammed_time / delta_t)`` jammed instants, uniformly placed."""
    steps = _steps(steps)
    q = _int("n_intervals", n_intervals, 0)
    dt = _real("delta_t", delta_t, 0.0, lo_open=True)
    jt = _real("jammed_time", jammed_time, 0.0)
    jammed = int(round(jt / dt))
    if abs(jammed * dt - jt) > 1e-9 * max(dt, jt):
        raise ConfigError("jammed_time", f"{jammed_time!r} s is not a whole number of sampling periods "
                                         f"({dt:g} s); the masks jam whole instants")
    if (q == 0) != (jammed == 0) or q > jammed or jammed > steps or q > steps - jammed + 1:
        raise ConfigError("n_intervals", f"{q} bursts of {jammed} jammed instants in total do not fit in "
                                         f"{steps} instants (need 1 <= bursts <= jammed <= steps, "
                                         "bursts - 1 <= steps - jammed, or both 0)")
    return _compositions(steps, jammed, q, _seeds(seeds))


def periodic_masks(steps: int, period: int, jammed: int, seeds=0, *, phase: int = 0) -> np.ndarray:
    """Periodic masks in instants (family ``"periodic"``): instant ``k >= 1`` is jammed iff
    ``(k - phase) mod period < jammed``; ``phase=-1`` draws the phase from each seed."""
    from . import _core

    steps = _steps(steps)
    p = _int("period", period, 1)
    on = _int("jammed", jammed, 0)
    if on > p:
        raise ConfigError("jammed", f"at most period = {p} jammed instants per period, got {on}")
    if isinstance(phase, bool) or not isinstance(phase, numbers.Integral) or phase < -1:
        raise ConfigError("phase", f"expected an integer >= 0, or -1 (random per seed), got {phase!r}")
    return _core.periodic_masks(steps, p, on, int(phase), _seeds(seeds))


def budget_masks(steps: int, eta: float, tau_D: float, kappa: float, T: float, delta_t: float, seeds, *,
                 p_start: float = 1.0, p_continue: float = 1.0) -> np.ndarray:
    """Masks of an attacker within the budgets (eta, tau_D, kappa, T) of Assumptions 1-2 (family ``"budget"``).

    Parameters
    ----------
    eta : float
        >= 0, transitions beyond the average rate.
    tau_D : float
        Average dwell time in seconds, > 0 (``inf``: only ``eta`` transitions).
    kappa : float
        >= 0 seconds of DoS beyond the average fraction.
    T : float
        > 1; ``1/T`` is the average DoS fraction (``inf``: only ``kappa``).
    delta_t : float
        Sampling period in seconds.
    p_start, p_continue : float
        Probabilities, in [0, 1], of starting and of continuing a burst when
        the budgets allow it.
    """
    from . import _core

    steps = _steps(steps)
    e = _real("eta", eta, 0.0)
    td = _real("tau_D", tau_D, 0.0, lo_open=True, allow_inf=True)
    k = _real("kappa", kappa, 0.0)
    t = _real("T", T, 1.0, lo_open=True, allow_inf=True)
    dt = _real("delta_t", delta_t, 0.0, lo_open=True)
    ps = _real("p_start", p_start, 0.0, 1.0)
    pc = _real("p_continue", p_continue, 0.0, 1.0)
    return _core.budget_masks(steps, e, td, k, t, dt, ps, pc, _seeds(seeds))


def family_masks(family: str, params: Mapping, steps: int, delta_t: float, seeds) -> np.ndarray:
    """Masks of a named family (:data:`FAMILIES`) with parameters ``params``.

    Raises
    ------
    ConfigError
        ``"dos.family"`` for an unknown family, ``"dos.<name>"`` for a missing,
        unknown or invalid parameter.
    """
    if family not in FAMILIES:
        raise ConfigError("dos.family", f"expected one of {', '.join(map(repr, FAMILIES))}, got {family!r}")
    spec = FAMILIES[family]
    unknown = sorted(set(params) - set(spec))
    if unknown:
        raise ConfigError(f"dos.{unknown[0]}", f"not a parameter of the {family!r} family (parameters: "
                                               f"{', '.join(spec) or 'none'})")
    kw = {name: params.get(name, default) for name, default in spec.items()}
    for name, v in kw.items():
        if v is None:
            raise ConfigError(f"dos.{name}", f"the {family!r} family needs it")
    try:
        if family == "none":
            return np.zeros((len(_seeds(seeds)), _steps(steps) + 1), dtype=bool)
        if family == "fraction":
            return fraction_masks(steps, kw["fraction"], seeds, burst=kw["burst"])
        if family == "level":
            return level_masks(steps, kw["level"], seeds, burst=kw["burst"])
        if family == "random":
            return random_masks(steps, kw["n_intervals"], kw["jammed_time"], delta_t, seeds)
        if family == "periodic":
            return periodic_masks(steps, kw["period"], kw["jammed"], seeds, phase=kw["phase"])
        return budget_masks(steps, kw["eta"], kw["tau_D"], kw["kappa"], kw["T"], delta_t, seeds,
                            p_start=kw["p_start"], p_continue=kw["p_continue"])
    except ConfigError as exc:
        if exc.field.startswith("dos") or exc.field in ("steps", "seeds"):
            raise
        raise ConfigError(f"dos.{exc.field}", str(exc).split(": ", 1)[-1]) from exc


def mask_statistics(masks: np.ndarray) -> dict:
    """Per-mask statistics in instants (rows of a 2-D mask array, or one 1-D mask).

    Returns
    -------
    dict of ndarray
        ``jammed_instants`` J, ``bursts`` Q (maximal runs), ``jammed_fraction``
        ``J / steps``, ``delta_over_tau_D`` ``Q / steps``, ``level``
        ``(Q + J) / steps`` and ``max_consecutive_jammed``.
    """
    m = np.atleast_2d(np.asarray(masks, dtype=bool))
    steps = m.shape[1] - 1
    if steps < 1:
        raise ConfigError("masks", "expected masks over at least one instant after k = 0")
    J = m[:, 1:].sum(axis=1)
    Q = (m[:, 1:] & ~m[:, :-1]).sum(axis=1)
    # Longest run: distance between a run's end and its start, per row.
    padded = np.zeros((m.shape[0], m.shape[1] + 1), dtype=np.int8)
    padded[:, :-1] = m
    edges = np.diff(np.concatenate([np.zeros((m.shape[0], 1), np.int8), padded], axis=1), axis=1)
    longest = np.zeros(m.shape[0], dtype=np.int64)
    for r in range(m.shape[0]):
        starts, ends = np.flatnonzero(edges[r] == 1), np.flatnonzero(edges[r] == -1)
        if starts.size:
            longest[r] = int(np.max(ends - starts))
    return {"jammed_instants": J.astype(np.int64), "bursts": Q.astype(np.int64),
            "jammed_fraction": J / steps, "delta_over_tau_D": Q / steps, "level": (Q + J) / steps,
            "max_consecutive_jammed": longest}
