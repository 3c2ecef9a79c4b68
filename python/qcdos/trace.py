"""Simulation traces: NumPy arrays indexed by instant k = 0..steps."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trace", "float_dtype", "OPTIONAL_FIELDS", "RECOVERY_COUNTERS", "LINK_COUNTERS", "no_link_counts",
           "link_counts", "record_fields", "resolution_lost", "sequential_mean"]

#: Per-agent arrays a simulation may leave out (``simulate(record=...)``):
#: they are then None in the :class:`Trace`. ``x`` and ``overflow`` and the
#: per-instant arrays are always recorded.
OPTIONAL_FIELDS = ("xhat", "xtilde", "u", "z")
_ALWAYS_PER_AGENT = ("x", "overflow")

#: Per-instant counters of the loss-recovery protocol (docs/recovery.md), int64 of shape (steps+1,):
#: zero in every run with global DoS only.
RECOVERY_COUNTERS = ("losses", "stale_links", "recoveries", "refreshes", "adoptions")
#: Per-link totals over a run, int64 of shape (N, N) indexed [receiver, sender].
LINK_COUNTERS = ("link_losses", "link_recoveries")

_ARRAY_FIELDS = ("x", "xhat", "xtilde", "u", "theta", "z", "jammed", "overflow",
                 "partial_deliveries", "sync_mismatches", "resolution_lost", "copy_mismatches") \
    + RECOVERY_COUNTERS + ("theta_max", "theta_min") + LINK_COUNTERS


def no_link_counts(N: int) -> np.ndarray:
    """All-zero per-link counters of N agents, shape (N, N), int64, as a read-only view of one zero.

    It costs no memory whatever N is; ``np.asarray(...).copy()`` gives a writable array.
    """
    return _no_link_counts(int(N))


@functools.lru_cache(maxsize=64)
def _no_link_counts(N: int) -> np.ndarray:
    # Read-only, so one view per N serves every trace (np.broadcast_to costs
    # about as much as the rest of a short simulate() call's result).
    return np.broadcast_to(np.zeros((), dtype=np.int64), (N, N))


def link_counts(receivers: np.ndarray, senders: np.ndarray, counts: np.ndarray, N: int) -> np.ndarray:
    """Per-link counters, (N, N) int64 indexed [receiver, sender], from counts per directed link.

    All zero: the view of :func:`no_link_counts` (no N x N allocation).
    """
    if not np.any(counts):
        return no_link_counts(N)
    out = np.zeros((N, N), dtype=np.int64)
    np.add.at(out, (receivers, senders), counts)
    return out


def trace_from_attributes(attributes: dict) -> "Trace":
    """The :class:`Trace` whose attributes are ``attributes``, taken as they are.

    For the compiled simulator's results (``qcdos.simulate``'s usual call,
    ``_core.PreparedNetwork.trace_attributes``): a dict with every field of
    :class:`Trace`, in field order, already as ``__post_init__`` would leave
    it (the protocol's counters present, all-zero per-link counts as
    :func:`no_link_counts`, the resolution keys in ``meta``). Nothing is
    checked or converted again: on a short run the dataclass ``__init__`` and
    ``__post_init__`` cost about as much as the simulation. Not part of the
    public API.
    """
    trace = _new_object(Trace)
    trace.__dict__ = attributes
    return trace


_new_object = object.__new__


def _is_no_link_counts(a) -> bool:
    return isinstance(a, np.ndarray) and a.ndim == 2 and a.strides == (0, 0) and a.size > 0 and a.flat[0] == 0


def float_dtype(dtype) -> np.dtype:
    """The working float type of a simulation: float64 or float32, else ConfigError("dtype")."""
    try:
        return _FLOAT_DTYPES[dtype]  # the usual spellings: np.float64, "float32", np.dtype(...)
    except (KeyError, TypeError):  # another spelling, or an unhashable value
        pass
    from .errors import ConfigError

    try:
        dt = np.dtype(dtype)
    except TypeError as exc:
        raise ConfigError("dtype", f"expected numpy.float64 or numpy.float32, got {dtype!r}") from exc
    if dt not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise ConfigError("dtype", f"expected numpy.float64 or numpy.float32, got {dt}")
    return dt


_FLOAT_DTYPES = {spelling: np.dtype(t) for t in (np.float64, np.float32)
                 for spelling in (t, np.dtype(t), np.dtype(t).name)}


def record_fields(record) -> tuple:
    """The ``record`` argument of the simulators as the tuple of optional fields kept.

    ``"all"`` (or None) keeps every field; otherwise a collection of names among
    ``"xhat", "xtilde", "u", "z"`` (``"x"`` and ``"overflow"`` may be listed:
    they are always recorded); e.g. ``record=("x",)`` records only the plant
    states. Anything else raises ``ConfigError("record")``.
    """
    if record is None or (type(record) is str and record == "all"):  # the default, before any import
        return OPTIONAL_FIELDS
    from .errors import ConfigError

    if isinstance(record, str) and record == "all":
        return OPTIONAL_FIELDS
    if isinstance(record, str):
        record = (record,)
    try:
        names = list(record)
    except TypeError:
        raise ConfigError("record", f"expected 'all' or a collection of field names, got {record!r}") from None
    for name in names:
        if not isinstance(name, str) or name not in OPTIONAL_FIELDS + _ALWAYS_PER_AGENT:
            raise ConfigError("record", f"unknown field {name!r}; expected names among "
                                        f"{OPTIONAL_FIELDS + _ALWAYS_PER_AGENT}")
    return tuple(f for f in OPTIONAL_FIELDS if f in names)


@dataclass(eq=False)
class Trace:
    """Everything a run produced, one row per instant k = 0..steps.

    Attributes
    ----------
    x, xhat, xtilde : ndarray, shape (steps+1, N, n)
        Plant states, observer states and decoded values x~_i (the value every
        copy of agent i's decoder holds). ``xhat`` and ``xtilde`` (and ``u``,
        ``z``) are None when the simulation was told not to record them
        (``record=...``, see :attr:`recorded`).
    u : ndarray, shape (steps+1, N, w)
        Inputs; ``u[k]`` acts between instants k and k+1.
    theta : ndarray, shape (steps+1,)
        Zoom scale theta(k) of agent 0 (its own scale theta_0; under global
        DoS every agent's scale is the same).
    z : ndarray of int32, shape (steps+1, N, n)
        Indices each encoder produced at instant k, whether or not the packet
        got through; ``z[0] = 0``.
    jammed : ndarray of bool, shape (steps+1,)
        ``jammed[k]``: the attempt at k failed (k in H). ``jammed[0]`` is False.
    overflow : ndarray of bool, shape (steps+1, N)
        Encoder of agent i saturated at k (|chi| > (2R+1) sigma).
    partial_deliveries : ndarray of int64, shape (steps+1,)
        Agents whose instant k was a success but with some neighbour slot kept
        out of the control law (status ``partial_delivery``; only with lost
        packets, docs/recovery.md).
    sync_mismatches : ndarray of int64, shape (steps+1,)
        Verification failures at k: packets whose epoch or last-success age
        did not match the receiver's copy (a live or doubtful slot became
        stale).
    resolution_lost : ndarray of bool, shape (steps+1,)
        The float type no longer resolves delta = x - mean relative to |x|
        (see :func:`resolution_lost`); delta there is rounding noise, so
        :meth:`disagreement` and :attr:`delta_resolved` are NaN there
        (:attr:`delta` and ``disagreement(masked=False)`` keep the raw values).
    backend, mode : str
        Which implementation produced the trace.
    copy_mismatches : ndarray of int64, shape (steps+1,)
        Decoder copies x~_j (held by a neighbour i of j) that differ bitwise
        from j's own encoder copy after instant k. Only the faithful C++
        simulator checks this (zero under the paper's global DoS); other
        producers leave it at zero. With the loss-recovery protocol it counts,
        after the close of k, the *live* slots whose copy (x~_j and theta_j,
        bitwise) differs from sender j's own; the reference model checks this
        too.
    losses : ndarray of int64, shape (steps+1,)
        Packets the loss model removed at k (drops at jammed instants are not
        counted: nothing was delivered then anyway).
    stale_links : ndarray of int64, shape (steps+1,)
        (receiver, slot) pairs not ``live`` (``doubtful`` or ``stale``) after
        the close of k.
    recoveries : ndarray of int64, shape (steps+1,)
        Pairs not live after k-1 and live after k.
    refreshes : ndarray of int64, shape (steps+1,)
        Agents whose packet of instant k was a refresh.
    adoptions : ndarray of int64, shape (steps+1,)
        Agents that adopted a larger theta at the close of k.
    theta_max, theta_min : ndarray, shape (steps+1,)
        Largest and smallest own scale theta_i(k) over the agents (equal to
        ``theta`` under global DoS).
    link_losses, link_recoveries : ndarray of int64, shape (N, N)
        ``losses`` and ``recoveries`` per link over the run, indexed
        [receiver, sender].

    The protocol's fields are always present: a producer that does not pass
    them (a file written before they existed) gets zeros, and ``theta`` for
    ``theta_max``/``theta_min`` -- exactly what a run with global DoS only
    records. Per-link counters that are all zero may be a read-only
    zero-stride view (:func:`no_link_counts`), so that a trace of 10^5
    agents does not hold two 10^5 x 10^5 arrays of zeros.
    """

    x: np.ndarray
    xhat: np.ndarray | None
    xtilde: np.ndarray | None
    u: np.ndarray | None
    theta: np.ndarray
    z: np.ndarray | None
    jammed: np.ndarray
    overflow: np.ndarray
    partial_deliveries: np.ndarray | None = None
    sync_mismatches: np.ndarray | None = None
    resolution_lost: np.ndarray | None = None
    delta_t: float = 0.1
    backend: str = ""
    mode: str = ""
    meta: dict = field(default_factory=dict)
    copy_mismatches: np.ndarray | None = None
    losses: np.ndarray | None = None
    stale_links: np.ndarray | None = None
    recoveries: np.ndarray | None = None
    refreshes: np.ndarray | None = None
    adoptions: np.ndarray | None = None
    theta_max: np.ndarray | None = None
    theta_min: np.ndarray | None = None
    link_losses: np.ndarray | None = None
    link_recoveries: np.ndarray | None = None

    def __post_init__(self):
        steps1 = self.x.shape[0]
        # Plain attribute tests first: a trace of the compiled simulator has
        # every field but the per-link counts, and a short simulate() call
        # costs about as much as this method.
        if self.losses is None or self.stale_links is None or self.recoveries is None or self.refreshes is None \
                or self.adoptions is None:
            for name in RECOVERY_COUNTERS:
                if getattr(self, name) is None:
                    setattr(self, name, np.zeros(steps1, dtype=np.int64))
        if self.theta_max is None:
            self.theta_max = np.array(self.theta, copy=True)
        if self.theta_min is None:
            self.theta_min = np.array(self.theta, copy=True)
        if self.link_losses is None:
            self.link_losses = no_link_counts(self.x.shape[1])
        if self.link_recoveries is None:
            self.link_recoveries = no_link_counts(self.x.shape[1])
        if self.partial_deliveries is None:
            self.partial_deliveries = np.zeros(steps1, dtype=np.int64)
        if self.sync_mismatches is None:
            self.sync_mismatches = np.zeros(steps1, dtype=np.int64)
        if self.copy_mismatches is None:
            self.copy_mismatches = np.zeros(steps1, dtype=np.int64)
        if self.resolution_lost is None:
            self.resolution_lost = resolution_lost(self.x)
        # Where resolution was lost, for reports: the first instant, and the instant
        # from which it stays lost (the flag can flicker while delta crosses the
        # threshold). A producer may have set both already (the compiled
        # simulator does, from the same flags): setdefault would keep them.
        meta = self.meta
        if "resolution_lost_from" in meta and "resolution_lost_for_good_from" in meta:
            return
        lost = self.resolution_lost
        if not lost.any():  # the usual case, without the index arrays
            self.meta.setdefault("resolution_lost_from", None)
            self.meta.setdefault("resolution_lost_for_good_from", None)
            return
        first = np.flatnonzero(lost)
        kept = np.flatnonzero(~lost)
        self.meta.setdefault("resolution_lost_from", int(first[0]) if first.size else None)
        self.meta.setdefault("resolution_lost_for_good_from",
                             None if not (lost.size and lost[-1]) else (int(kept[-1]) + 1 if kept.size else 0))

    @property
    def recorded(self) -> tuple:
        """The per-agent arrays this trace holds (the others are None)."""
        return tuple(f for f in ("x",) + OPTIONAL_FIELDS + ("overflow",) if getattr(self, f) is not None)

    def require(self, *names: str) -> None:
        """Raise ``ConfigError("record")`` naming the first of ``names`` this trace did not record."""
        from .errors import ConfigError

        for name in names:
            if name not in ("x", "overflow") + OPTIONAL_FIELDS:
                raise ConfigError("record", f"unknown per-agent array {name!r}; the arrays are "
                                            f"{('x',) + OPTIONAL_FIELDS + ('overflow',)}")
            if getattr(self, name) is None:
                raise ConfigError("record", f"this trace was simulated without {name!r}; simulate with "
                                            f"record='all' or a record that includes {name!r}")

    @property
    def steps(self) -> int:
        """Number of instants simulated after k = 0."""
        return self.x.shape[0] - 1

    @property
    def time(self) -> np.ndarray:
        """Instant times k * delta_t in seconds."""
        return np.arange(self.steps + 1) * self.delta_t

    @property
    def delta(self) -> np.ndarray:
        """delta_i(k) = x_i(k) - mean_j x_j(k), shape (steps+1, N, n), raw.

        At instants where :attr:`resolution_lost` is set these values are
        rounding noise of the float type, not a disagreement (with rho(A) > 1
        the common mode outgrows delta); use :attr:`delta_resolved` to have
        them masked as NaN.
        """
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite x: flagged as resolution lost
            return self.x - self.x.mean(axis=1, keepdims=True)

    @property
    def delta_resolved(self) -> np.ndarray:
        """:attr:`delta` with NaN at every instant where :attr:`resolution_lost` is set."""
        d = self.delta
        d[np.asarray(self.resolution_lost, bool)] = np.nan
        return d

    def disagreement(self, masked: bool = True) -> np.ndarray:
        """max_i ||delta_i(k)||_inf per instant, shape (steps+1,).

        Parameters
        ----------
        masked : bool, default True
            NaN at instants where :attr:`resolution_lost` is set (the value
            there would be rounding noise). ``masked=False`` returns the raw
            values everywhere.
        """
        d = np.abs(self.delta).max(axis=(1, 2))
        if masked:
            d = d.astype(np.result_type(d.dtype, np.float32), copy=True)
            d[np.asarray(self.resolution_lost, bool)] = np.nan
        return d

    def to_npz(self, path) -> None:
        """Save every array, backend/mode/delta_t and ``meta`` to a ``.npz`` file.

        ``meta`` is stored as a JSON string (entry ``"meta"``): NumPy scalars
        become Python numbers, NumPy arrays become lists, tuples become lists,
        keys become strings, and non-finite floats use JSON's ``NaN``/``Infinity``
        extension (read back by :meth:`from_npz`). Any other value that JSON
        cannot hold raises ``TypeError`` naming its key, rather than being
        dropped or pickled.
        """
        # all-zero per-link counters are not written: from_npz restores them as zeros
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS
                  if getattr(self, name) is not None and not _is_no_link_counts(getattr(self, name))}
        np.savez_compressed(path, **arrays, delta_t=np.float64(self.delta_t),
                            backend=np.str_(self.backend), mode=np.str_(self.mode),
                            meta=np.str_(_meta_json(self.meta)))

    @classmethod
    def from_npz(cls, path) -> "Trace":
        """Load a trace written by :meth:`to_npz` (files without ``meta`` give ``meta = {}``)."""
        with np.load(path, allow_pickle=False) as data:
            kw = {name: data[name] for name in _ARRAY_FIELDS if name in data}
            for name in OPTIONAL_FIELDS:  # not recorded: not saved
                kw.setdefault(name, None)
            meta = json.loads(str(data["meta"])) if "meta" in data else {}
            return cls(**kw, delta_t=float(data["delta_t"]), backend=str(data["backend"]),
                       mode=str(data["mode"]), meta=meta)

    def equals(self, other: "Trace") -> bool:
        """Bit-identical arrays (NaN-aware).

        Compares the array fields only (x, xhat, xtilde, u, theta, z, jammed,
        overflow, partial_deliveries, sync_mismatches, resolution_lost,
        copy_mismatches and the loss-recovery fields losses, stale_links,
        recoveries, refreshes, adoptions, theta_max, theta_min, link_losses,
        link_recoveries), not ``delta_t``, ``backend``, ``mode`` or ``meta``:
        two producers (e.g. the C++ simulator and the reference model) agree
        when their arrays do, whatever they record about themselves. A field
        one trace did not record equals only a field the other did not record.
        """
        def same(a, b):
            if a is None or b is None:
                return a is None and b is None
            zero_a, zero_b = _is_no_link_counts(a), _is_no_link_counts(b)
            if zero_a or zero_b:  # without expanding an N x N view of zeros
                other = b if zero_a else a
                return np.shape(a) == np.shape(b) and (zero_a and zero_b or not np.any(other))
            return np.array_equal(a, b, equal_nan=True)

        return all(same(getattr(self, n), getattr(other, n)) for n in _ARRAY_FIELDS)


def _meta_json(meta: dict) -> str:
    """``meta`` as JSON text (see :meth:`Trace.to_npz` for the conversions)."""

    def convert(v):
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
        raise TypeError(f"not JSON-serialisable: {type(v).__name__}")

    for key, value in meta.items():
        if not (key is None or isinstance(key, (str, int, float, bool))):
            raise TypeError(f"Trace.meta key {key!r} cannot be saved to npz: JSON keys are str, int, float, "
                            f"bool or None, not {type(key).__name__}")
        try:
            json.dumps(value, default=convert)
        except TypeError as exc:
            raise TypeError(f"Trace.meta[{key!r}] cannot be saved to npz: {exc}") from None
    return json.dumps(meta, default=convert)


def sequential_mean(xc: np.ndarray) -> np.ndarray:
    """Mean over axis 1 of a 2-D array as ``(x[:, 0] + x[:, 1] + ... + x[:, N-1]) / N``,
    summed left to right in its dtype (the order the C++ simulator uses; NumPy's
    ``mean`` sums pairwise, which may round differently). Rows are taken in
    chunks so that the temporary of ``np.cumsum`` stays small."""
    S, N = xc.shape
    out = np.empty(S, dtype=xc.dtype)
    chunk = max(1, (1 << 22) // max(N, 1))
    with np.errstate(over="ignore", invalid="ignore"):
        for lo in range(0, S, chunk):
            out[lo:lo + chunk] = np.cumsum(xc[lo:lo + chunk], axis=1)[:, -1]
        return out / xc.dtype.type(N)


def resolution_lost(x: np.ndarray, ulps: float = 64.0, moments: tuple | None = None) -> np.ndarray:
    """Instants at which delta = x - mean(x) is not resolved by the float type.

    delta is a difference of numbers of size max|x|; its absolute rounding error
    is about ``eps * max|x|`` per operation. When max|delta| is below ``ulps``
    such errors the disagreement is dominated by rounding and means nothing.
    (With rho(A) > 1 the common mode grows like rho(A)^k, so this happens after
    a few hundred instants of the paper's example in double.) The mean here is
    the left-to-right sum over agents divided by N, in the trace's dtype
    (:func:`sequential_mean`), as in :func:`qcdos.batch.summarize`.

    ``moments``, optional: ``(x.max(axis=1), x.min(axis=1), mean)``, each of
    shape (steps+1, n), max/min NaN where a component has a NaN, as a producer
    that already has them passes them (the C++ simulator computes them on its
    threads, ``qcdos::host::state_moments``): the result is the same bits.
    """
    eps = np.finfo(x.dtype).eps if np.issubdtype(x.dtype, np.floating) else np.finfo(np.float64).eps
    # Three reductions over agents and no full-size temporaries: rounding is
    # monotone, so max_i |x_i - m| = max(fl(max_i x_i - m), fl(m - min_i x_i))
    # exactly, and max_i |x_i| = max(|max_i x_i|, |min_i x_i|).
    # Component by component: reductions over the agent axis of one strided
    # component are several times faster in NumPy than over the middle axis of
    # the whole (steps+1, N, n) array.
    mag = np.zeros(x.shape[0], dtype=x.dtype)
    dev = np.zeros(x.shape[0], dtype=x.dtype)
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite x is flagged below
        for c in range(x.shape[2]):
            xc = x[:, :, c]
            if moments is None:
                hi, lo, mean = xc.max(axis=1), xc.min(axis=1), sequential_mean(xc)
            else:
                hi, lo, mean = moments[0][:, c], moments[1][:, c], moments[2][:, c]
            # np.maximum propagates NaN, so a non-finite state leaves mag non-finite
            mag = np.maximum(mag, np.maximum(np.abs(hi), np.abs(lo)))
            dev = np.maximum(dev, np.maximum(hi - mean, mean - lo))
    lost = (dev <= ulps * eps * mag) & (mag > 0)
    return lost | ~np.isfinite(mag)
