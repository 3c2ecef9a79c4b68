"""The DoS signal :class:`DosSchedule` and its measurements (:class:`DosStatistics`, :class:`DosFit`).

Part of :mod:`qcdos.dos` (import from there): the conventions (merging,
tolerances, instant 0) are in that module's docstring and ``docs/dos.md``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np

from ._util import DOS_BYTES_PER_INTERVAL, GRID_TOL, dos_delta_t, dos_int, dos_real, dos_steps_for, dos_window
from .errors import ConfigError
from .limits import MASK_BYTES_PER_INSTANT, check_memory

__all__ = ["DosSchedule", "DosStatistics", "DosFit", "GRID_TOL", "TOUCH_RTOL"]

#: Relative tolerance for deciding that two intervals touch (back-to-back).
TOUCH_RTOL = 1e-12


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
        dt = dos_delta_t(delta_t)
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
        f = dos_real("factor", factor, minimum=0.0, strict=True)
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
        steps = dos_int("steps", steps)
        dt = dos_delta_t(delta_t)
        check_memory(MASK_BYTES_PER_INSTANT * (steps + 1) + DOS_BYTES_PER_INTERVAL * len(self), "steps",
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
        tau, t = dos_window(tau, t)
        return int(np.searchsorted(self._starts, t, side="right")
                   - np.searchsorted(self._starts, tau, side="left"))

    def jammed_time(self, tau: float, t: float) -> float:
        """``|Xi(tau, t)|``: measure of ``U_q H_q  n  [tau, t]`` in seconds."""
        tau, t = dos_window(tau, t)
        # Intervals are disjoint after construction, so the measure of the union is the sum.
        overlap = np.minimum(self.ends, t) - np.maximum(self._starts, tau)
        return float(np.sum(np.clip(overlap, 0.0, None)))

    def level(self, delta_t: float, horizon: float) -> float:
        """``Delta / tau_D + 1 / T`` with ``tau_D``, ``T`` averaged over ``[0, horizon]``."""
        dt = dos_delta_t(delta_t)
        h = dos_real("horizon", horizon, minimum=0.0, strict=True)
        return (dt * self.transitions(0.0, h) + self.jammed_time(0.0, h)) / h

    def statistics(self, horizon: float, delta_t: float) -> DosStatistics:
        """Averages over ``[0, horizon]`` and the instant-level view; see :class:`DosStatistics`."""
        h = dos_real("horizon", horizon, minimum=0.0, strict=True)
        dt = dos_delta_t(delta_t)
        n = self.transitions(0.0, h)
        xi = self.jammed_time(0.0, h)
        steps = dos_steps_for(h, dt)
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
        dt = dos_delta_t(delta_t)
        h = dos_real("horizon", horizon, minimum=0.0, strict=True)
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
        td = dos_real("tau_D", tau_D, minimum=0.0, strict=True, allow_inf=True)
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
        T_ = dos_real("T", T, minimum=0.0, strict=True, allow_inf=True)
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
