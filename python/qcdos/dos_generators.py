"""DoS generators: :func:`periodic` and :func:`random_schedule`.

Part of :mod:`qcdos.dos` (import from there).
"""

from __future__ import annotations

import math

import numpy as np

from ._util import DOS_BYTES_PER_INTERVAL, DOS_GENERATOR_BYTES_PER_INTERVAL, GRID_TOL, dos_delta_t, dos_int
from ._util import dos_real, dos_rng
from .dos_schedule import DosSchedule
from .errors import ConfigError
from .limits import check_memory

__all__ = ["periodic", "random_schedule"]


# --------------------------------------------------------------------------- generators


def periodic(period: float, duty_cycle: float, horizon: float, phase: float = 0.0, *,
             max_memory=None) -> DosSchedule:
    """Periodic DoS: intervals ``[phase + j*period, phase + j*period + duty_cycle*period)``.

    Parameters
    ----------
    period : float
        > 0 seconds.
    duty_cycle : float
        Fraction of each period under DoS, in ``[0, 1]``; 0 gives pulses, 1 a
        single merged interval (no off/on transition between periods).
    horizon : float
        Starts are generated while ``start < horizon``; the last interval keeps
        its full length (measurements clip it).
    phase : float
        First start, >= 0.
    max_memory : int, float or None, keyword-only
        Bytes the schedule may take (about 80 per period); None:
        ``QCDOS_MAX_MEMORY`` or the default of 4 GiB (:mod:`qcdos.limits`).

    Raises
    ------
    ConfigError
        Naming the bad argument; ``"period"`` also when ``horizon / period``
        periods would exceed the memory limit.
    """
    p = dos_real("period", period, minimum=0.0, strict=True)
    d = dos_real("duty_cycle", duty_cycle, minimum=0.0)
    if d > 1.0:
        raise ConfigError("duty_cycle", f"must be in [0, 1], got {duty_cycle!r}")
    h = dos_real("horizon", horizon, minimum=0.0, strict=True)
    ph = dos_real("phase", phase, minimum=0.0)
    periods = (h - ph) / p
    if not math.isfinite(periods):  # period = 5e-324: the count itself overflows
        raise ConfigError("period", f"{period!r} s gives more periods than can be counted in a horizon of {h!r} s")
    count = max(0, math.ceil(periods))
    check_memory(DOS_BYTES_PER_INTERVAL * count, "period",
                 f"{count} periods of {p!r} s in a horizon of {h!r} s", max_memory)
    starts = ph + p * np.arange(count, dtype=np.float64)
    starts = starts[starts < h]
    return DosSchedule(np.column_stack((starts, np.full(starts.size, d * p))), horizon=h)


def random_schedule(horizon: float, n_intervals: int, jammed_time: float, rng,
                    delta_t: float | None = None, *, placement: str = "continuous",
                    quantize_lengths: bool = False, min_length: float = 0.0,
                    min_gap: float = 0.0, concentration: float = 1.0, max_memory=None) -> DosSchedule:
    """Random DoS with variable period and duty cycle hitting exact targets (paper Section IV).

    The result has ``n(0, horizon) == n_intervals`` and ``|Xi(0, horizon)| ==
    jammed_time`` (to rounding), disjoint, non-touching intervals inside
    ``[t0, horizon]`` where ``t0 = delta_t`` if given (the paper's ``h_0 >=
    Delta``) else 0.

    Lengths: ``min_length + (jammed_time - Q*min_length) * w`` with ``w`` drawn
    from a symmetric Dirichlet(``concentration``), so they sum to the target.

    Placement:

    ``"continuous"`` (default)
        The free time is split among the ``Q + 1`` gaps (leading, interior,
        trailing) by another Dirichlet draw; interior gaps get at least
        ``max(min_gap, 1e-9 * max(1, horizon))`` so no two intervals touch.
        Starts are then arbitrary reals: a burst of length ``l`` covers
        ``floor(l/Delta)`` or ``floor(l/Delta) + 1`` instants depending on where
        it falls on the grid, and two bursts whose gap holds no instant look
        like one run to the agents. The jammed-instant count is therefore
        random around ``jammed_time / Delta``.
    ``"grid"`` (needs ``delta_t``)
        Starts are at ``(k + 1/2) * Delta``, ``k >= 1``, so no boundary is near
        an instant: a burst of length ``l`` covers exactly ``round(l/Delta)``
        instants (halves round down) and the jammed-instant count is
        ``sum_q round(l_q/Delta)``. With ``quantize_lengths=True`` lengths are
        multiples of Delta (``jammed_time`` must be one) and the count is exactly
        ``jammed_time / Delta``. Spare half-grid slots are spread over the gaps
        by a multinomial draw; consecutive bursts are at least ``1e-6 * Delta``
        apart in time (and, with quantized lengths, a full Delta).

    Parameters
    ----------
    horizon : float
        > 0 seconds.
    n_intervals : int
        Number of bursts ``Q >= 0`` (0 requires ``jammed_time == 0``).
    jammed_time : float
        Target ``|Xi(0, horizon)|``, ``0 <= jammed_time < horizon - t0``.
    rng : int, numpy.random.SeedSequence or numpy.random.Generator
        Source of randomness; required, so results are reproducible.
    delta_t : float, optional
        Sampling period; sets ``t0`` and is required by ``placement="grid"``.
    placement : {"continuous", "grid"}
    quantize_lengths : bool
        Grid placement only: lengths are multiples of Delta.
    min_length, min_gap : float
        Lower bounds on burst lengths and on interior gaps (seconds, >= 0).
    concentration : float
        Dirichlet parameter (> 0): large values give near-equal lengths/gaps,
        small values very uneven ones.
    max_memory : int, float or None, keyword-only
        Bytes the generator may take (about 120 per burst); None:
        ``QCDOS_MAX_MEMORY`` or the default of 4 GiB (:mod:`qcdos.limits`).

    Raises
    ------
    ConfigError
        On invalid arguments or infeasible targets (too much DoS time or too
        many bursts to fit with the requested gaps); ``"n_intervals"`` also
        when the bursts would exceed the memory limit.
    """
    h = dos_real("horizon", horizon, minimum=0.0, strict=True)
    q = dos_int("n_intervals", n_intervals)
    check_memory(DOS_GENERATOR_BYTES_PER_INTERVAL * q, "n_intervals", f"{q} random bursts", max_memory)
    J = dos_real("jammed_time", jammed_time, minimum=0.0)
    gen = dos_rng(rng)
    dt = None if delta_t is None else dos_delta_t(delta_t)
    if placement not in ("continuous", "grid"):
        raise ConfigError("placement", f"expected 'continuous' or 'grid', got {placement!r}")
    if not isinstance(quantize_lengths, bool):
        raise ConfigError("quantize_lengths", f"expected a bool, got {quantize_lengths!r}")
    if quantize_lengths and placement != "grid":
        raise ConfigError("quantize_lengths", "only meaningful with placement='grid'")
    lmin = dos_real("min_length", min_length, minimum=0.0)
    gmin = dos_real("min_gap", min_gap, minimum=0.0)
    alpha = dos_real("concentration", concentration, minimum=0.0, strict=True)
    t0 = dt if dt is not None else 0.0
    span = h - t0
    if span <= 0:
        raise ConfigError("horizon", f"must be > delta_t={t0!r}, got {h!r}")
    if q == 0:
        if J != 0.0:
            raise ConfigError("jammed_time", "must be 0 when n_intervals is 0")
        return DosSchedule((), horizon=h)
    if J >= span:
        raise ConfigError("jammed_time", f"must be < horizon - t0 = {span!r} (need some DoS-free time), got {J!r}")
    if q * lmin > J * (1 + 1e-12):
        raise ConfigError("min_length", f"{q} bursts of at least {lmin!r} s exceed jammed_time={J!r}")

    if placement == "grid":
        if dt is None:
            raise ConfigError("delta_t", "placement='grid' needs the sampling period")
        return _grid_schedule(h, q, J, dt, gen, quantize_lengths, lmin, gmin, alpha)

    gap_floor = max(gmin, 1e-9 * max(1.0, h))
    free = span - J - (q - 1) * gap_floor
    if free < 0:
        raise ConfigError(
            "n_intervals", f"{q} bursts with gaps >= {gap_floor!r} s and {J!r} s of DoS do not fit in {span!r} s")
    lengths = lmin + max(J - q * lmin, 0.0) * gen.dirichlet(np.full(q, alpha))
    gaps = free * gen.dirichlet(np.full(q + 1, alpha))
    gaps[1:q] += gap_floor
    starts = t0 + np.cumsum(gaps[:q]) + np.concatenate(([0.0], np.cumsum(lengths[:-1])))
    # Rounding can push the last end a few ulps past the horizon: slide it back into its gap.
    over = starts[-1] + lengths[-1] - h
    if over > 0:
        starts[-1] -= over
    return DosSchedule(np.column_stack((starts, lengths)), horizon=h)


def _grid_schedule(h, q, J, dt, gen, quantize, lmin, gmin, alpha) -> DosSchedule:
    """Grid placement: starts at (k + 1/2) * dt (see random_schedule)."""
    # Feasibility is decided up front for the worst case (every burst needing
    # floor(l/dt) + 1 <= l/dt + 1 slots), so whether a call succeeds never depends on
    # the random draw (or on the seed).
    need = J / dt + (q - 1) * (1.0 + 1e-6 + gmin / dt) + 2.5
    if need > h / dt:
        raise ConfigError(
            "n_intervals",
            f"grid placement of {q} bursts totalling {J!r} s needs jammed_time/delta_t + "
            f"(n_intervals - 1)*(1 + min_gap/delta_t) + 2.5 <= horizon/delta_t, i.e. {need:.6g} <= "
            f"{h / dt:.6g}; use fewer bursts or placement='continuous'")
    if quantize:
        total = round(J / dt)
        if abs(total * dt - J) > GRID_TOL * dt * max(1, total):
            raise ConfigError("jammed_time", f"must be a multiple of delta_t={dt!r} with quantize_lengths, got {J!r}")
        mmin = math.ceil(lmin / dt - GRID_TOL)
        if q * mmin > total:
            raise ConfigError("min_length", f"{q} bursts of at least {mmin} instants exceed {total}")
        counts = mmin + gen.multinomial(total - q * mmin, gen.dirichlet(np.full(q, alpha)))
        lengths = counts * dt
        x = counts.astype(np.float64)
    else:
        lengths = lmin + max(J - q * lmin, 0.0) * gen.dirichlet(np.full(q, alpha))
        x = lengths / dt
    # Minimum advance of k from one burst to the next: next start strictly after this end,
    # with at least 1e-6*dt of gap (far above the touching tolerance) and min_gap.
    adv = np.floor(x + 1e-6 + gmin / dt).astype(np.int64) + 1
    k_first_min = 1  # start 1.5*dt >= dt (paper: h_0 >= Delta)
    k_last_max = math.floor(h / dt - 0.5 - x[-1] + GRID_TOL)
    slack = k_last_max - k_first_min - int(np.sum(adv[:-1]))
    assert slack >= 0, "excluded by the worst-case check above"
    extra = gen.multinomial(slack, gen.dirichlet(np.full(q + 1, alpha)))
    k = k_first_min + extra[0] + np.concatenate(([0], np.cumsum(adv[:-1] + extra[1:q])))
    starts = (k + 0.5) * dt
    return DosSchedule(np.column_stack((starts, lengths)), horizon=h)
