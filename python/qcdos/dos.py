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
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Iterable, Mapping

import numpy as np

from .errors import ConfigError
from .limits import MASK_BYTES_PER_INSTANT, check_memory

__all__ = [
    "DosSchedule",
    "DosStatistics",
    "DosFit",
    "periodic",
    "random_schedule",
]

#: Tolerance, in units of Delta, for comparing an instant k*Delta with an interval end.
GRID_TOL = 1e-9
#: Relative tolerance for deciding that two intervals touch (back-to-back).
TOUCH_RTOL = 1e-12

# Memory estimates checked against qcdos.limits before allocating (measured
# peaks with tracemalloc, rounded up): a schedule keeps starts and lengths and
# builds a few same-sized temporaries (sorting, validity masks); jammed() builds
# the bool mask plus an int64 difference array and its cumulative sum
# (limits.MASK_BYTES_PER_INSTANT); the random generator also holds its Dirichlet draws.
_BYTES_PER_INTERVAL = 80
_GENERATOR_BYTES_PER_INTERVAL = 120


# --------------------------------------------------------------------------- helpers


def _real(field: str, value, *, minimum: float | None = None, strict: bool = False,
          allow_inf: bool = False) -> float:
    """Validated float; ``minimum`` with ``strict`` means ``> minimum`` else ``>=``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(field, f"expected a real number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(field, f"must be finite, got {value!r}")
    if minimum is not None:
        if strict and not v > minimum:
            raise ConfigError(field, f"must be > {minimum:g}, got {value!r}")
        if not strict and not v >= minimum:
            raise ConfigError(field, f"must be >= {minimum:g}, got {value!r}")
    return v


def _int(field: str, value, *, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(field, f"expected an integer, got {value!r}")
    v = int(value)
    if v < minimum:
        raise ConfigError(field, f"must be >= {minimum}, got {v}")
    return v


def _delta(value) -> float:
    return _real("delta_t", value, minimum=0.0, strict=True)


def _window(tau, t) -> tuple[float, float]:
    tau = _real("tau", tau)
    t = _real("t", t)
    if t < tau:
        raise ConfigError("t", f"window end t={t!r} is before its start tau={tau!r}")
    return tau, t


def _rng(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (numbers.Integral, np.random.SeedSequence)) and not isinstance(rng, bool):
        if isinstance(rng, numbers.Integral) and int(rng) < 0:
            raise ConfigError("rng", f"seed must be >= 0, got {rng!r}")
        return np.random.default_rng(rng)
    raise ConfigError(
        "rng", f"pass an int seed or a numpy.random.Generator (reproducibility), got {rng!r}"
    )


def _steps_for(horizon: float, delta_t: float) -> int:
    """Number of instants k >= 1 with k*Delta <= horizon (same tolerance as jammed())."""
    ratio = horizon / delta_t
    if not math.isfinite(ratio):  # horizon = 1e300, delta_t = 1e-300: not an OverflowError
        raise ConfigError("horizon", f"{horizon!r} s holds more instants of {delta_t!r} s than can be counted")
    return int(math.floor(ratio + GRID_TOL))


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class DosStatistics:
    """Averages of a schedule over ``[0, horizon]``, as the paper reports them.

    Attributes
    ----------
    horizon, delta_t : float
        The averaging horizon and the sampling period Delta.
    n : int
        ``n(0, horizon)``, off/on transitions in ``[0, horizon]``.
    jammed_time : float
        ``|Xi(0, horizon)|`` in seconds.
    tau_D : float
        ``horizon / n`` (``inf`` without transitions).
    T : float
        ``horizon / |Xi(0, horizon)|`` (``inf`` without DoS time).
    level : float
        ``Delta / tau_D + 1 / T``, the quantity the paper compares with its bounds.
    steps : int
        Instants ``k = 1..steps`` inside the horizon (``k * Delta <= horizon``).
    jammed_instants : int
        How many of those instants are jammed.
    jammed_fraction : float
        ``jammed_instants / steps`` (what the zoom factors actually see; it may
        differ from ``1/T`` by up to one instant per burst, see ``docs/dos.md``).
    max_consecutive_jammed : int
        Longest run of consecutive jammed instants (``M`` of the design calculator).
    """

    horizon: float
    delta_t: float
    n: int
    jammed_time: float
    tau_D: float
    T: float
    level: float
    steps: int
    jammed_instants: int
    jammed_fraction: float
    max_consecutive_jammed: int


@dataclass(frozen=True)
class DosFit:
    """Smallest ``eta``, ``kappa`` making Assumptions 1 and 2 hold for ``tau_D``, ``T``."""

    eta: float
    kappa: float
    tau_D: float
    T: float


# --------------------------------------------------------------------------- the schedule


def _clearly_disjoint(arr: np.ndarray) -> bool:
    """Sorted (start, length) rows whose gaps all exceed the touching tolerance."""
    if arr.shape[0] < 2:
        return True
    ends = arr[:-1, 0] + arr[:-1, 1]
    tol = TOUCH_RTOL * np.maximum(1.0, np.abs(ends))
    return bool(np.all(arr[1:, 0] > ends + tol))


class DosSchedule:
    """A DoS signal: disjoint intervals ``H_q = {h_q} U [h_q, h_q + tau_q)``.

    Parameters
    ----------
    intervals : array_like, shape (Q, 2), optional
        ``(start, length)`` pairs in seconds: start ``h_q`` finite and >= 0,
        length ``tau_q`` finite and >= 0 (0 = single pulse). Order does not
        matter (they are sorted). Back-to-back intervals are merged; overlapping
        ones are rejected (module docstring).
    horizon : float, optional
        The time span [0, horizon] the schedule describes, in seconds (the
        generators and :meth:`from_steps` set it). It is the default averaging
        window of the design calculator; it does not clip the intervals.

    Raises
    ------
    ConfigError
        ``field="intervals"``, naming the offending pair.

    Examples
    --------
    >>> s = DosSchedule([(0.3, 0.2), (1.0, 0.0)])
    >>> s.jammed(10, 0.1).nonzero()[0].tolist()
    [3, 4, 10]
    >>> s.transitions(0.0, 1.0), s.jammed_time(0.0, 1.0)
    (2, 0.2)
    """

    __slots__ = ("_starts", "_lengths", "horizon")

    def __init__(self, intervals: Iterable = (), horizon: float | None = None):
        if horizon is not None:
            if isinstance(horizon, bool) or not isinstance(horizon, numbers.Real) \
                    or not (math.isfinite(horizon) and horizon > 0):
                raise ConfigError("horizon", f"expected a finite time > 0 in seconds, got {horizon!r}")
            horizon = float(horizon)
        self.horizon = horizon
        try:
            arr = np.array(intervals, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ConfigError("intervals", "expected a sequence of (start, length) pairs of reals") from exc
        if arr.size == 0:
            arr = arr.reshape(0, 2)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ConfigError("intervals", f"expected shape (Q, 2) of (start, length) pairs, got {arr.shape}")
        # Vectorised (a generated schedule has millions of rows); the first bad pair is named.
        bad = ~(np.isfinite(arr) & (arr >= 0.0))
        if bad.any():
            q, col = divmod(int(np.flatnonzero(bad)[0]), 2)
            raise ConfigError("intervals", f"interval {q}: {('start', 'length')[col]} must be finite and >= 0, "
                                           f"got {float(arr[q, col])!r}")
        # Sort by (start, length): a stable, documented order; overlaps are checked after.
        order = np.lexsort((arr[:, 1], arr[:, 0]))
        arr = arr[order]
        if _clearly_disjoint(arr):
            # Fast path (the common case, e.g. from_steps or a generator): every
            # interval ends clearly before the next starts, so nothing to merge
            # or reject; the loop below would keep every pair unchanged.
            self._starts = np.ascontiguousarray(arr[:, 0])
            self._lengths = np.ascontiguousarray(arr[:, 1])
            self._starts.flags.writeable = False
            self._lengths.flags.writeable = False
            return
        starts: list[float] = []
        lengths: list[float] = []
        for s, l in arr:
            if starts:
                ps, pl = starts[-1], lengths[-1]
                pe = ps + pl
                tol = TOUCH_RTOL * max(1.0, abs(pe))
                if pl == 0.0 and abs(s - ps) <= tol:
                    raise ConfigError(
                        "intervals", f"pulse at {float(ps)!r} overlaps the interval starting at {float(s)!r}")
                if s < pe - tol:
                    raise ConfigError(
                        "intervals",
                        f"interval [{float(s)!r}, {float(s + l)!r}) overlaps [{float(ps)!r}, {float(pe)!r}); "
                        "DoS intervals must be disjoint")
                if pl > 0.0 and abs(s - pe) <= tol:
                    if l == 0.0:
                        raise ConfigError(
                            "intervals",
                            f"pulse at {float(s)!r} sits on the open end of [{float(ps)!r}, {float(pe)!r}): the union "
                            "is a closed interval, not of the form {h} U [h, h + tau)")
                    # Back-to-back: DoS stays on at s, no new off/on transition -> merge.
                    lengths[-1] = (s + l) - ps
                    continue
            starts.append(float(s))
            lengths.append(float(l))
        self._starts = np.array(starts, dtype=np.float64)
        self._lengths = np.array(lengths, dtype=np.float64)
        self._starts.flags.writeable = False
        self._lengths.flags.writeable = False

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_intervals(cls, intervals: Iterable) -> "DosSchedule":
        """Same as ``DosSchedule(intervals)``."""
        return cls(intervals)

    @classmethod
    def none(cls) -> "DosSchedule":
        """The schedule without DoS."""
        return cls(())

    @classmethod
    def from_steps(cls, jammed, delta_t: float) -> "DosSchedule":
        """Schedule whose :meth:`jammed` reproduces a boolean array over instants.

        Parameters
        ----------
        jammed : array_like of bool, shape (steps + 1,)
            ``jammed[k]`` means the attempt at ``k * delta_t`` fails. Entries
            must be booleans (or 0/1); ``jammed[0]`` must be False (there is no
            attempt at instant 0).
        delta_t : float
            Sampling period Delta > 0.

        Returns
        -------
        DosSchedule
            One interval ``[k0 * Delta, (k1 + 1) * Delta)`` per maximal run of
            jammed instants ``k0..k1``: each jammed instant is charged one full
            sampling period of DoS time, the first transition is at
            ``k0 * Delta >= Delta`` (the paper's ``h_0 >= Delta``), and runs
            separated by a free instant give non-touching intervals, so
            ``n`` equals the number of runs. ``from_steps(j, d).jammed(len(j) - 1, d)``
            equals ``j`` exactly (for ``k`` up to ~10^6, see the tolerance rule).
        """
        dt = _delta(delta_t)
        arr = np.asarray(jammed)
        if arr.ndim != 1:
            raise ConfigError("jammed", f"expected a 1-D array over instants, got shape {arr.shape}")
        if arr.dtype != np.bool_:
            if arr.size and not (np.issubdtype(arr.dtype, np.number) and np.all((arr == 0) | (arr == 1))):
                raise ConfigError("jammed", "expected booleans (or 0/1 values)")
            arr = arr.astype(bool)
        if arr.size and arr[0]:
            raise ConfigError("jammed", "jammed[0] must be False: there is no transmission attempt at instant 0")
        padded = np.concatenate(([False], arr, [False])).astype(np.int8)
        edges = np.diff(padded)
        k0 = np.flatnonzero(edges == 1)          # first jammed instant of each run
        k_end = np.flatnonzero(edges == -1)      # one past the last one
        return cls(np.column_stack((k0 * dt, (k_end - k0) * dt)), horizon=(arr.size - 1) * dt if arr.size > 1 else None)

    @classmethod
    def from_dict(cls, data: Mapping) -> "DosSchedule":
        """Inverse of :meth:`to_dict`: ``{"intervals": [[start, length], ...]}``."""
        if not isinstance(data, Mapping):
            raise ConfigError("dos", f"expected a table/dict, got {type(data).__name__}")
        unknown = set(data) - {"intervals", "horizon"}
        if unknown:
            raise ConfigError("dos", f"unknown keys {sorted(unknown)}; expected 'intervals' and optionally 'horizon'")
        return cls(data.get("intervals", ()), horizon=data.get("horizon"))

    # ------------------------------------------------------------------ basic access

    def to_dict(self) -> dict:
        """``{"intervals": [[start, length], ...]}`` (plus ``"horizon"`` when set), plain floats."""
        out = {"intervals": [[float(s), float(l)] for s, l in zip(self._starts, self._lengths)]}
        if self.horizon is not None:
            out["horizon"] = self.horizon
        return out

    @property
    def intervals(self) -> np.ndarray:
        """Copy of the ``(start, length)`` pairs, shape ``(Q, 2)``, sorted, merged."""
        return np.column_stack((self._starts, self._lengths)).reshape(-1, 2)

    @property
    def starts(self) -> np.ndarray:
        """Off/on transition times ``h_q`` (read-only view)."""
        return self._starts

    @property
    def lengths(self) -> np.ndarray:
        """Interval lengths ``tau_q`` (read-only view)."""
        return self._lengths

    @property
    def ends(self) -> np.ndarray:
        """Open ends ``h_q + tau_q``."""
        return self._starts + self._lengths

    def __len__(self) -> int:
        return int(self._starts.size)

    def __eq__(self, other) -> bool:
        if not isinstance(other, DosSchedule):
            return NotImplemented
        return np.array_equal(self._starts, other._starts) and np.array_equal(self._lengths, other._lengths)

    def __hash__(self) -> int:
        # Immutable (read-only arrays, no setters), so value hashing is safe.
        return hash((self._starts.tobytes(), self._lengths.tobytes()))

    def __repr__(self) -> str:
        q = len(self)
        if q <= 6:
            pairs = ", ".join(f"({s!r}, {l!r})" for s, l in zip(self._starts.tolist(), self._lengths.tolist()))
            return f"DosSchedule([{pairs}])"
        return (f"DosSchedule(<{q} intervals, first at {self._starts[0]!r}, "
                f"last ends at {float(self.ends[-1])!r}>)")

    def union(self, other: "DosSchedule") -> "DosSchedule":
        """Schedule jammed where either is; back-to-back pieces merge, overlaps raise."""
        if not isinstance(other, DosSchedule):
            raise ConfigError("other", f"expected a DosSchedule, got {type(other).__name__}")
        horizons = [h for h in (self.horizon, other.horizon) if h is not None]
        return DosSchedule(np.concatenate((self.intervals, other.intervals)), horizon=max(horizons, default=None))

    def scaled(self, factor: float) -> "DosSchedule":
        """Time-scaled copy (starts and lengths times ``factor > 0``)."""
        f = _real("factor", factor, minimum=0.0, strict=True)
        return DosSchedule(self.intervals * f, horizon=None if self.horizon is None else self.horizon * f)

    # ------------------------------------------------------------------ the discrete view

    def _instant_ranges(self, delta_t: float) -> tuple[np.ndarray, np.ndarray]:
        """Per interval, the half-open range [first, stop) of jammed instants.

        Instant k is in [h, h + tau) iff u_s - eps <= k < u_e - eps where u = time / Delta
        (ends within eps of an integer count as that integer). The point {h} adds
        instant round(u_s) if it lies within eps of it; that only matters for pulses
        and lengths below eps * Delta, where the first range is empty.
        """
        us = self._starts / delta_t
        ue = self.ends / delta_t
        first = np.ceil(us - GRID_TOL)
        stop = np.ceil(ue - GRID_TOL)
        near = np.rint(us)
        pulse_hit = np.abs(near - us) <= GRID_TOL
        stop = np.where(pulse_hit & (stop <= first), first + 1, stop)
        stop = np.maximum(stop, first)
        return first, stop

    def jammed(self, steps: int, delta_t: float, *, max_memory=None) -> np.ndarray:
        """Boolean array ``j`` of length ``steps + 1``: ``j[k]`` iff ``k * Delta`` is in some ``H_q``.

        Parameters
        ----------
        steps : int
            Last instant (>= 0).
        delta_t : float
            Sampling period Delta > 0.
        max_memory : int, float or None, keyword-only
            Bytes the mask and its scratch arrays may take (about
            ``24 * (steps + 1) + 40 * Q``); None: ``QCDOS_MAX_MEMORY`` or the
            default of 4 GiB (:mod:`qcdos.limits`).

        Returns
        -------
        numpy.ndarray of bool
            ``j[0]`` is always False (no attempt at instant 0).

        Raises
        ------
        ConfigError
            ``"steps"`` for a negative or non-integer count or a mask above the
            memory limit, ``"delta_t"`` for a bad period.
        """
        steps = _int("steps", steps)
        dt = _delta(delta_t)
        check_memory(MASK_BYTES_PER_INSTANT * (steps + 1) + _BYTES_PER_INTERVAL * len(self), "steps",
                     f"the DoS mask of {steps} instants", max_memory)
        out = np.zeros(steps + 1, dtype=bool)
        if len(self) == 0 or steps == 0:
            return out
        first, stop = self._instant_ranges(dt)
        lo = np.clip(first, 1, steps + 1).astype(np.int64)
        hi = np.clip(stop, 1, steps + 1).astype(np.int64)
        keep = hi > lo
        # Difference array: O(Q + steps), independent of interval lengths.
        marks = np.zeros(steps + 2, dtype=np.int64)
        np.add.at(marks, lo[keep], 1)
        np.add.at(marks, hi[keep], -1)
        out[:] = np.cumsum(marks[:-1]) > 0
        return out

    def max_consecutive_jammed(self, steps: int, delta_t: float) -> int:
        """Longest run of consecutive jammed instants among ``1..steps``."""
        j = self.jammed(steps, delta_t)
        if not j.any():
            return 0
        padded = np.concatenate(([0], j.astype(np.int8), [0]))
        edges = np.diff(padded)
        return int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))

    # ------------------------------------------------------------------ continuous-time measurements

    def transitions(self, tau: float, t: float) -> int:
        """``n(tau, t)``: number of off/on transitions ``h_q`` with ``tau <= h_q <= t``."""
        tau, t = _window(tau, t)
        return int(np.searchsorted(self._starts, t, side="right")
                   - np.searchsorted(self._starts, tau, side="left"))

    def jammed_time(self, tau: float, t: float) -> float:
        """``|Xi(tau, t)|``: measure of ``U_q H_q  n  [tau, t]`` in seconds."""
        tau, t = _window(tau, t)
        # Intervals are disjoint after construction, so the measure of the union is the sum.
        overlap = np.minimum(self.ends, t) - np.maximum(self._starts, tau)
        return float(np.sum(np.clip(overlap, 0.0, None)))

    def level(self, delta_t: float, horizon: float) -> float:
        """``Delta / tau_D + 1 / T`` with ``tau_D``, ``T`` averaged over ``[0, horizon]``."""
        dt = _delta(delta_t)
        h = _real("horizon", horizon, minimum=0.0, strict=True)
        return (dt * self.transitions(0.0, h) + self.jammed_time(0.0, h)) / h

    def statistics(self, horizon: float, delta_t: float) -> DosStatistics:
        """Averages over ``[0, horizon]`` and the instant-level view; see :class:`DosStatistics`."""
        h = _real("horizon", horizon, minimum=0.0, strict=True)
        dt = _delta(delta_t)
        n = self.transitions(0.0, h)
        xi = self.jammed_time(0.0, h)
        steps = _steps_for(h, dt)
        j = self.jammed(steps, dt)
        hits = int(np.count_nonzero(j))
        return DosStatistics(
            horizon=h, delta_t=dt, n=n, jammed_time=xi,
            tau_D=h / n if n else math.inf,
            T=h / xi if xi > 0 else math.inf,
            level=(dt * n + xi) / h,
            steps=steps, jammed_instants=hits,
            jammed_fraction=hits / steps if steps else 0.0,
            max_consecutive_jammed=self.max_consecutive_jammed(steps, dt),
        )

    # ------------------------------------------------------------------ fitting eta and kappa

    def _fit_args(self, horizon, delta_t) -> tuple[float, float]:
        dt = _delta(delta_t)
        h = _real("horizon", horizon, minimum=0.0, strict=True)
        if h < dt:
            raise ConfigError("horizon", f"must be >= delta_t={dt!r} (windows start at Delta), got {h!r}")
        return h, dt

    def fit_eta(self, tau_D: float, horizon: float, delta_t: float) -> float:
        """Smallest ``eta >= 0`` with ``n(tau, t) <= eta + (t - tau)/tau_D`` on all windows.

        Windows are ``Delta <= tau <= t <= horizon`` (the paper's ``tau, t >= Delta``,
        truncated at the horizon). Exact: on a window holding the transitions
        ``h_a..h_b`` the excess is largest for ``[h_a, h_b]``, i.e.
        ``(b - a + 1) - (h_b - h_a)/tau_D``; maximising over ``a <= b`` is one
        linear scan. Transitions before ``Delta`` never count.

        Parameters
        ----------
        tau_D : float
            Average dwell time, > 0 (``inf`` allowed: then eta is the count).
        horizon, delta_t : float
            Window range and sampling period.
        """
        h, dt = self._fit_args(horizon, delta_t)
        td = _real("tau_D", tau_D, minimum=0.0, strict=True, allow_inf=True)
        hs = self._starts[(self._starts >= dt) & (self._starts <= h)]
        if hs.size == 0:
            return 0.0
        rate = 1.0 / td
        idx = np.arange(hs.size, dtype=np.float64)
        # excess(a, b) = (b + 1 - rate*h_b) + (rate*h_a - a); best a <= b is a running max.
        left = np.maximum.accumulate(rate * hs - idx)
        best = np.max(idx + 1.0 - rate * hs + left)
        return float(max(0.0, best))

    def fit_kappa(self, T: float, horizon: float, delta_t: float) -> float:
        """Smallest ``kappa >= 0`` with ``|Xi(tau, t)| <= kappa + (t - tau)/T`` on all windows.

        Windows as in :meth:`fit_eta`. Exact: ``|Xi| - (t - tau)/T`` grows with
        slope ``1 - 1/T`` inside DoS and falls with slope ``1/T`` outside, so its
        sup is at ``tau`` = a (clipped) interval start and ``t`` = a (clipped)
        interval end; Kadane's scan over the intervals clipped to
        ``[Delta, horizon]`` finds it. Valid for any ``T > 0`` (``inf`` allowed);
        Assumption 2 itself needs ``T > 1``, which is the caller's check.
        """
        h, dt = self._fit_args(horizon, delta_t)
        T_ = _real("T", T, minimum=0.0, strict=True, allow_inf=True)
        s = np.maximum(self._starts, dt)
        e = np.minimum(self.ends, h)
        keep = e > s
        s, e = s[keep], e[keep]
        if s.size == 0:
            return 0.0
        r = 1.0 / T_
        gain = (e - s) * (1.0 - r)
        gap_cost = np.concatenate(([0.0], (s[1:] - e[:-1]) * r))
        best = run = -math.inf
        for g, c in zip(gain.tolist(), gap_cost.tolist()):
            run = g + max(0.0, run - c) if run != -math.inf else g
            best = max(best, run)
        return float(max(0.0, best))

    def fit(self, tau_D: float | None = None, T: float | None = None, *,
            horizon: float, delta_t: float) -> DosFit:
        """Both constants at once; ``tau_D``/``T`` default to the averages over ``[0, horizon]``.

        Returns
        -------
        DosFit
            ``eta``, ``kappa`` and the ``tau_D``, ``T`` they were fitted for.
        """
        if tau_D is None or T is None:
            st = self.statistics(horizon, delta_t)
            tau_D = st.tau_D if tau_D is None else tau_D
            T = st.T if T is None else T
        return DosFit(eta=self.fit_eta(tau_D, horizon, delta_t),
                      kappa=self.fit_kappa(T, horizon, delta_t),
                      tau_D=float(tau_D), T=float(T))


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
    p = _real("period", period, minimum=0.0, strict=True)
    d = _real("duty_cycle", duty_cycle, minimum=0.0)
    if d > 1.0:
        raise ConfigError("duty_cycle", f"must be in [0, 1], got {duty_cycle!r}")
    h = _real("horizon", horizon, minimum=0.0, strict=True)
    ph = _real("phase", phase, minimum=0.0)
    periods = (h - ph) / p
    if not math.isfinite(periods):  # period = 5e-324: the count itself overflows
        raise ConfigError("period", f"{period!r} s gives more periods than can be counted in a horizon of {h!r} s")
    count = max(0, math.ceil(periods))
    check_memory(_BYTES_PER_INTERVAL * count, "period",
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
    h = _real("horizon", horizon, minimum=0.0, strict=True)
    q = _int("n_intervals", n_intervals)
    check_memory(_GENERATOR_BYTES_PER_INTERVAL * q, "n_intervals", f"{q} random bursts", max_memory)
    J = _real("jammed_time", jammed_time, minimum=0.0)
    gen = _rng(rng)
    dt = None if delta_t is None else _delta(delta_t)
    if placement not in ("continuous", "grid"):
        raise ConfigError("placement", f"expected 'continuous' or 'grid', got {placement!r}")
    if not isinstance(quantize_lengths, bool):
        raise ConfigError("quantize_lengths", f"expected a bool, got {quantize_lengths!r}")
    if quantize_lengths and placement != "grid":
        raise ConfigError("quantize_lengths", "only meaningful with placement='grid'")
    lmin = _real("min_length", min_length, minimum=0.0)
    gmin = _real("min_gap", min_gap, minimum=0.0)
    alpha = _real("concentration", concentration, minimum=0.0, strict=True)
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
