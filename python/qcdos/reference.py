"""Independent NumPy reference model of the paper's scheme (the oracle).

This module re-implements, from the paper's equations alone, what the C++
firmware does at every instant: plant (system), observer (local observer),
encoder/decoder (eq estimator, Q_i), zoom scale (eq h) and control
(controller), under a *global* DoS signal (an instant is either jammed for
every link or for none) and, beyond the paper, with single lost packets
(:mod:`qcdos.loss`) and the loss-recovery protocol written from its
specification (docs/recovery.md: slot states, verification, refresh, θ
adoption). It never imports ``qcdos._core``: its whole point is to be a
second, readable implementation that the compiled simulator can be checked
against.

Bit-level agreement with the firmware needs both sides to perform the same
floating-point operations in the same order. The order used here is part of
the contract and is spelled out in :func:`simulate_reference`; the main rules
are

* matrix-vector products ``M v`` are sums over the columns of ``M`` in
  ascending order, ``((M[:,0] v0 + M[:,1] v1) + M[:,2] v2) + ...``, every
  product rounded before it is added (no fused multiply-add);
* sums over neighbours run over ``j`` in ascending order, starting from 0.

NumPy's ``@``/BLAS may reorder, block or fuse these operations, so the model
spells the products out as element-wise operations instead.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import ConfigError
from .loss import check_drops, link_ids
from .reference_common import matvec, quantize, quantizer_index
from .scenario import Scenario, theta_upper_clamp
from .trace import Trace, float_dtype, link_counts, record_fields

__all__ = ["quantizer_index", "simulate_reference", "PACKET_PROFILES", "LIVE", "DOUBTFUL", "STALE"]

#: Agents with more neighbours than this get their coupling sum from one
#: sequential ``np.add.accumulate`` call each, instead of taking part in the
#: per-slot loop (which costs one NumPy call per slot and per step).
_SLOT_DEGREE_LIMIT = 32


# --------------------------------------------------------------------------
# Building blocks of one instant
# --------------------------------------------------------------------------

def _jammed_array(jammed, steps, delta_t) -> tuple[np.ndarray, int]:
    """Validated boolean DoS signal of length steps+1 and the step count."""
    if steps is not None:
        if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 0:
            raise ConfigError("steps", f"expected an integer >= 0, got {steps!r}")
        steps = int(steps)
    if hasattr(jammed, "jammed") and callable(jammed.jammed) and not isinstance(jammed, np.ndarray):
        if steps is None:
            raise ConfigError("steps", "is required when the DoS is given as a schedule object")
        jammed = jammed.jammed(steps, delta_t)
    arr = np.array(jammed)  # a copy: the trace must not alias the caller's array
    if arr.dtype != np.bool_:
        raise ConfigError("jammed", f"expected a boolean array, got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ConfigError("jammed", f"expected a 1-D array, got shape {arr.shape}")
    if steps is None:
        if arr.size == 0:
            raise ConfigError("jammed", "expected at least one entry (instant k = 0)")
        steps = arr.size - 1
    if arr.size != steps + 1:
        raise ConfigError("jammed", f"expected length steps+1 = {steps + 1}, got {arr.size}")
    if arr[0]:
        raise ConfigError("jammed", "jammed[0] must be False (there is no transmission at k = 0)")
    return arr, steps


# --------------------------------------------------------------------------
# The loss-recovery protocol (docs/recovery.md)
# --------------------------------------------------------------------------

#: Packet profiles: verification window W (instants) and the modulus of the
#: wire's epoch field (docs/recovery.md, "Verification window").
PACKET_PROFILES = {"full": (256, 256), "compact": (16, 16)}

#: Slot states of docs/recovery.md.
LIVE, DOUBTFUL, STALE = 0, 1, 2


class _Links:
    """The directed links as per-slot arrays, and the sequential coupling sum over some of them.

    Slot e is receiver ``recv[e]``'s copy of sender ``send[e]``; slots are in
    :meth:`Scenario.adjacency_lists` order (receiver, then sender ascending),
    so receiver i's slots are ``indptr[i]..indptr[i+1]`` in slot order.
    """

    def __init__(self, scenario: Scenario, dtype):
        indptr, indices, weights = scenario.adjacency_lists()
        self.N = scenario.N
        self.E = int(indices.size)
        self.indptr = np.asarray(indptr, np.int64)
        self.send = np.asarray(indices, np.int64)
        self.recv = np.repeat(np.arange(self.N, dtype=np.int64), np.diff(indptr))
        self.degree = np.diff(self.indptr)
        self.weights = np.asarray(weights).astype(dtype)
        deg = self.degree
        small = deg <= _SLOT_DEGREE_LIMIT
        # For slot number s = 0, 1, ...: the receivers that have an s-th
        # neighbour and the index of that slot (None: every agent, regular graph).
        self.columns = []
        for s in range(int(deg[small].max(initial=0))):
            rows = np.flatnonzero(small & (deg > s))
            edges = self.indptr[rows] + s
            self.columns.append((None if rows.size == self.N else rows, edges))
        self.hubs = [(int(h), np.arange(self.indptr[h], self.indptr[h + 1])) for h in np.flatnonzero(~small)]

    def count(self, flags: np.ndarray) -> np.ndarray:
        """Per receiver, the number of its slots whose flag is set."""
        return np.bincount(self.recv, weights=flags, minlength=self.N).astype(np.int64)

    def coupling(self, copies: np.ndarray, own: np.ndarray, used: np.ndarray) -> np.ndarray:
        """c_i = sum over i's slots e with ``used[e]``, in slot order, of a_e (x~_e - x~_i), from 0.

        A slot not used is skipped (not added as zero: -0.0 + 0.0 would change
        the sign bit of an empty sum's start). ``copies`` (n, E), ``own`` (n, N).
        """
        acc = np.zeros_like(own)
        w = self.weights
        for rows, edges in self.columns:
            m = used[edges]
            if not m.any():
                continue
            if rows is None:
                term = w[edges] * (copies[:, edges] - own)
                acc = np.where(m, acc + term, acc)
            else:
                cur = acc[:, rows]
                term = w[edges] * (copies[:, edges] - own[:, rows])
                acc[:, rows] = np.where(m, cur + term, cur)
        for h, edges in self.hubs:
            e = edges[used[edges]]
            if e.size:
                terms = np.concatenate([acc[:, h:h + 1], w[e] * (copies[:, e] - own[:, h:h + 1])], axis=1)
                acc[:, h] = np.add.accumulate(terms, axis=1)[:, -1]  # sequential by definition
        return acc


def _bits(a: np.ndarray) -> np.ndarray:
    """The bit patterns of a float array (for bitwise comparisons: -0.0 != 0.0, NaN == NaN)."""
    return a.view(np.uint64 if a.dtype.itemsize == 8 else np.uint32)


def _check_profile(packet_profile) -> tuple[int, int]:
    if not isinstance(packet_profile, str) or packet_profile not in PACKET_PROFILES:
        raise ConfigError("packet_profile", f"expected one of {tuple(PACKET_PROFILES)}, got {packet_profile!r}")
    return PACKET_PROFILES[packet_profile]


# --------------------------------------------------------------------------
# The simulation
# --------------------------------------------------------------------------

def simulate_reference(scenario: Scenario, jammed, steps: int | None = None, dtype=np.float64,
                       record="all", drops=None, packet_profile: str = "full") -> Trace:
    """Simulate the paper's scheme with the loss-recovery protocol, in plain NumPy.

    Parameters
    ----------
    scenario : Scenario
        The validated network (dynamics, gains, graph, quantizer, zoom).
    jammed : array_like of bool, shape (steps+1,), or schedule
        ``jammed[k]`` is True when the transmission attempt at instant k fails
        for every link (k in H). ``jammed[0]`` must be False. Alternatively an
        object with a ``jammed(steps, delta_t)`` method returning such an
        array (e.g. a DoS schedule); then ``steps`` is required.
    steps : int, optional
        Number of instants after k = 0. Defaults to ``len(jammed) - 1``.
    dtype : {numpy.float64, numpy.float32}
        Working precision. Every matrix, gain and state is cast to it and all
        arithmetic happens in it.
    record : "all" or collection of str
        Optional per-agent arrays to keep (``"xhat", "xtilde", "u", "z"``), as
        in :func:`qcdos.simulate.simulate`; the others are None in the trace.
    drops : array_like of int, shape (M, 3), optional
        Lost packets, rows ``(k, sender, receiver)`` sorted by (k, receiver,
        sender) (:mod:`qcdos.loss`; checked by :func:`qcdos.loss.check_drops`).
        None or empty: only the global DoS, and the run is the paper's scheme
        bit for bit.
    packet_profile : {"full", "compact"}
        The packet format's verification window: W = 256 (full) or 16
        (compact) instants, the epoch field modulo 256 or 16.

    Returns
    -------
    Trace
        ``backend="reference"``, ``mode="reference"``; float arrays in
        ``dtype``, ``z`` int32, and the protocol's counters (``losses``,
        ``stale_links``, ``recoveries``, ``refreshes``, ``adoptions``,
        ``partial_deliveries``, ``sync_mismatches``, ``copy_mismatches``,
        ``theta_max``, ``theta_min``, ``link_losses``, ``link_recoveries``;
        see :class:`~qcdos.trace.Trace`). ``xtilde`` is each agent's own
        encoder copy x~_i, ``theta`` agent 0's own scale.
        ``meta["zoom_guard"]`` is the first instant at which some agent's own
        theta had to be clamped to [tiny, theta_upper_clamp(R, sigma)] (None
        if never), ``meta["dtype"]`` the working dtype name,
        ``meta["packet_profile"]`` the profile.

    Raises
    ------
    ConfigError
        ``"jammed"`` for a signal of wrong dtype, shape or length or with
        ``jammed[0]`` set; ``"steps"`` for a bad step count; ``"dtype"`` for
        an unsupported dtype; ``"theta0"``/``"sigma"`` when they are not
        representable in ``dtype``; ``"scenario"`` if it is not a Scenario;
        ``"drops"`` for a malformed loss realisation; ``"packet_profile"``.

    Notes
    -----
    Initial values (k = 0): x = x0; x^ = 0 (observer) or x0 (``F is None``);
    x~ = 0 (every agent's encoder and every copy); u = 0; theta = theta0 (every
    agent and every copy); z = 0; epochs 0, last successes 0 (none), every
    slot ``live``, no refresh due.

    For k = 1..steps, for all agents at once (``M v`` as in :func:`qcdos.reference_common.matvec`,
    i.e. sequential over the columns of M), following docs/recovery.md:

    1. plant: ``x[k] = (A x[k-1]) + (B u[k-1])``;
    2. observer: ``x^[k] = ((A x^[k-1]) + (B u[k-1])) + F ((C x[k-1]) - (C x^[k-1]))``,
       or ``x^[k] = x[k]`` when the state is measured (``F is None``);
    3. encoder (agent i): ``chi = (x^_i[k] - (A x~_i[k-1])) / theta_i[k-1]``,
       ``z[k] = quantizer_index(chi)``, ``overflow[k,i]`` when some
       ``|chi| > (2R+1) sigma`` or NaN;
    4. prepare: the packet's header is the epoch field ``e_i mod 256`` (16),
       the age ``k - l_i`` (0 when ``l_i = 0`` or ``k - l_i >= W``) and the
       request flag (some slot of i not live after k-1); a refresh (refresh
       due) also carries ``x~_i[k-1]``, ``theta_i[k-1]`` and the guard flag;
    5. delivery: unless k is jammed, every link delivers its packet except the
       drops of instant k; a receiver resets a slot from a refresh (then
       ``live``, epoch and last success from the header: ``l' = k - age``, or
       0 for age 0) and verifies every packet of a slot that is not ``stale``
       (the window and the expected age and epoch fields): verified ->
       ``live`` and z stored, else ``stale`` (a sync mismatch);
    6. own stream: success (some packet heard) -> ``x~_i[k] = (A x~_i[k-1]) +
       (theta_i[k-1] * (2 sigma)) * z_i[k]`` (``2 sigma`` computed once as
       ``2*sigma`` in dtype), ``l_i = k``, ``theta_i = gamma1 * theta_i``
       (the paper's rule: the request flag does not change the zoom); jammed
       -> ``x~_i[k] = A x~_i[k-1]``, ``theta_i = gamma2 * theta_i``;
       theta clamped to ``[finfo.tiny, theta_upper_clamp(R, sigma)]``;
    7. slots: z stored -> the same update with the copy's theta_j (gamma1)
       and ``l' = k``; live/doubtful without z -> prediction and gamma2, and
       ``doubtful`` if i succeeded; stale -> unchanged;
    8. control: success -> ``c_i = 0; c_i += a_ij * (x~_ij - x~_i)`` over the
       slots that stored a z, in slot order, ``u_i[k] = K c_i``; else 0;
    9. adoption: the largest theta of i's live copies, if larger than
       theta_i, becomes theta_i (epoch + 1, refresh due); a failed
       verification makes a refresh due as well, and so does a heard request
       unless i's own packet of k was a refresh (which answered it already).

    With drops empty every agent decides alike at every instant, every slot
    stays live and every copy equals its sender's: steps 1-9 are then the
    paper's scheme (the same operations in the same order as before the
    protocol existed). Repeated packets never occur in the simulation, so the
    repeat check is not modelled.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    dt_ = float_dtype(dtype)
    dt = dt_.type
    record = record_fields(record)
    jam, steps = _jammed_array(jammed, steps, scenario.delta_t)
    window, epoch_mod = _check_profile(packet_profile)
    drops = check_drops(np.zeros((0, 3), np.int64) if drops is None else drops, scenario, steps)

    N, n, w = scenario.N, scenario.n, scenario.w
    A, B, K = (m.astype(dt_) for m in (scenario.A, scenario.B, scenario.K))
    C = scenario.C.astype(dt_)
    F = None if scenario.F is None else scenario.F.astype(dt_)
    scenario.check_precision(dt_)  # the firmware's rules in the working type, as the C++ backend applies them
    g1, g2 = dt(scenario.gamma1), dt(scenario.gamma2)
    tiny = dt(np.finfo(dt_).tiny)
    sigma = dt(scenario.sigma)
    huge = theta_upper_clamp(scenario.R, sigma, dt_)  # the firmware's clamps: [tiny, huge]
    theta0 = dt(scenario.theta0)
    two_sigma = dt(2) * sigma
    links = _Links(scenario, dt_)
    E, recv, send = links.E, links.recv, links.send

    # Drops of each instant as slot indices: rows are sorted by k.
    drop_slots = link_ids(drops, scenario) if drops.shape[0] else np.zeros(0, np.int64)
    drop_bounds = np.searchsorted(drops[:, 0], np.arange(steps + 2)) if drops.shape[0] else None

    # The trace is stored agent-major, (steps+1, N, n), as Trace documents.
    # The arithmetic runs on component-major working copies of the current
    # instant, shape (n, N) for agents and (n, E) for slots, so that every
    # operation is over contiguous vectors; each instant is written into the
    # trace once. Memory is the trace plus O((N + E) * n).
    x = np.zeros((steps + 1, N, n), dt_)
    xhat = np.zeros((steps + 1, N, n), dt_) if "xhat" in record else None
    xtilde = np.zeros((steps + 1, N, n), dt_) if "xtilde" in record else None
    u = np.zeros((steps + 1, N, w), dt_) if "u" in record else None
    theta = np.zeros(steps + 1, dt_)
    theta_max = np.zeros(steps + 1, dt_)
    theta_min = np.zeros(steps + 1, dt_)
    z = np.zeros((steps + 1, N, n), np.int32) if "z" in record else None
    overflow = np.zeros((steps + 1, N), bool)
    counters = {name: np.zeros(steps + 1, np.int64) for name in (
        "losses", "stale_links", "recoveries", "refreshes", "adoptions", "partial_deliveries",
        "sync_mismatches", "copy_mismatches")}
    slot_losses = np.zeros(E, np.int64)  # per slot; (N, N) [receiver, sender] at the end
    slot_recoveries = np.zeros(E, np.int64)

    # Agents: plant, observer, own encoder (x~_i, theta_i, guard), epoch, last success, refresh due.
    xk = np.ascontiguousarray(scenario.x0.T, dtype=dt_)
    xhk = xk.copy() if F is None else np.zeros_like(xk)
    xt = np.zeros_like(xk)
    uk = np.zeros((w, N), dt_)
    th = np.full(N, theta0, dt_)
    guard = np.zeros(N, bool)
    epoch = np.zeros(N, np.int64)
    last = np.zeros(N, np.int64)
    refresh_due = np.zeros(N, bool)
    # Slots: copy of the sender's x~ and theta (+ guard), believed epoch field and last success, state.
    cxt = np.zeros((n, E), dt_)
    cth = np.full(E, theta0, dt_)
    cguard = np.zeros(E, bool)
    cepoch = np.zeros(E, np.int64)
    clast = np.zeros(E, np.int64)
    state = np.full(E, LIVE, np.int8)

    x[0] = xk.T
    theta[0] = theta_max[0] = theta_min[0] = theta0
    if xhat is not None:
        xhat[0] = xhk.T
    zoom_guard = None
    was_not_live = np.zeros(E, bool)

    # Overflow to Inf in a diverging run is a legitimate result to report,
    # not an error of the model: let it propagate without warnings.
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        for k in range(1, steps + 1):
            jk = bool(jam[k])
            Bu = matvec(B, uk)
            # 1. plant
            x_new = matvec(A, xk) + Bu
            # 2. observer (uses y(k-1) = C x(k-1): the output of the last instant)
            if F is None:
                xh_new = x_new
            else:
                innov = matvec(C, xk) - matvec(C, xhk)
                xh_new = (matvec(A, xhk) + Bu) + matvec(F, innov)
            # 3. encoder: every agent quantizes its innovation w.r.t. its own
            # decoder's prediction A x~_i(k-1), with its own scale theta_i(k-1);
            # the packet is produced whether or not it will get through.
            Axt = matvec(A, xt)
            chi = (xh_new - Axt) / th
            zk, ovf = quantize(chi, scenario.R, sigma)

            # 4. prepare: header fields of every agent's packet of instant k
            epoch_field = epoch % epoch_mod
            age_field = np.where((last == 0) | (k - last >= window), 0, k - last)
            request = links.count(state != LIVE) > 0  # some slot of mine doubtful or stale (after k-1)
            refresh = refresh_due.copy()
            refresh_due[:] = False
            counters["refreshes"][k] = int(refresh.sum())

            # 5. deliveries and the receivers' checks
            delivered = np.zeros(E, bool) if jk else np.ones(E, bool)
            if not jk and drop_bounds is not None:
                lost = drop_slots[drop_bounds[k]:drop_bounds[k + 1]]
                delivered[lost] = False
                counters["losses"][k] = lost.size
                np.add.at(slot_losses, lost, 1)
            heard = links.count(delivered) > 0
            request_heard = links.count(delivered & request[send]) > 0
            reset = delivered & refresh[send]
            if reset.any():  # the refresh carries x~_j(k-1), theta_j(k-1), guard: the values before its close
                e = np.flatnonzero(reset)
                j = send[e]
                cxt[:, e] = xt[:, j]
                cth[e] = th[j]
                cguard[e] = guard[j]
                cepoch[e] = epoch_field[j]
                clast[e] = np.where(age_field[j] != 0, k - age_field[j], 0)
                state[e] = LIVE
            checked = delivered & (state != STALE)
            in_window = np.where(clast != 0, k - clast < window, k < window)
            expected_age = np.where(clast == 0, 0, k - clast)
            verified = (in_window & (expected_age == age_field[send])
                        & (cepoch % epoch_mod == epoch_field[send]))
            stored = checked & verified
            mismatch = checked & ~verified
            state[stored] = LIVE
            state[mismatch] = STALE
            counters["sync_mismatches"][k] = int(mismatch.sum())

            # 6. own stream: decision from what was heard
            success = heard
            xt = np.where(success, Axt + (th * two_sigma) * zk.astype(dt_), Axt)
            last = np.where(success, k, last)
            # the paper's zoom: in on success, out when jammed (the request flag plays no part)
            th_new = np.where(success, g1 * th, g2 * th)
            clamped = ~((tiny <= th_new) & (th_new <= huge))
            if clamped.any():
                th_new = np.where(th_new < tiny, tiny, np.where(th_new > huge, huge, th_new))
                guard |= clamped
                if zoom_guard is None:
                    zoom_guard = k
            th = th_new

            # 7. slots, in slot order (independent of each other)
            Acxt = matvec(A, cxt)
            zs = zk[:, send].astype(dt_)
            predicted = (state != STALE) & ~stored
            cxt = np.where(stored, Acxt + (cth * two_sigma) * zs, np.where(predicted, Acxt, cxt))
            moved = stored | predicted
            cth_new = np.where(stored, g1 * cth, g2 * cth)
            cclamped = moved & ~((tiny <= cth_new) & (cth_new <= huge))
            cth_new = np.where(cth_new < tiny, tiny, np.where(cth_new > huge, huge, cth_new))
            cth = np.where(moved, cth_new, cth)
            cguard |= cclamped
            clast = np.where(stored, k, clast)
            state[predicted & success[recv]] = DOUBTFUL

            # 8. control: only copies that stored a z this instant
            if success.any():
                uk = np.where(success, matvec(K, links.coupling(cxt, xt, stored)), dt(0))
            else:
                uk = np.zeros_like(uk)

            # 9. adoption of the largest theta among the live copies
            live = state == LIVE
            biggest = np.full(N, -np.inf, dt_)
            np.maximum.at(biggest, recv[live], cth[live])
            adopt = biggest > th
            if adopt.any():
                carrier = live & adopt[recv] & (cth == biggest[recv])
                guard |= links.count(carrier & cguard) > 0
                th = np.where(adopt, biggest, th)
                epoch += adopt
                refresh_due |= adopt
            refresh_due |= request_heard & ~refresh  # a refresh sent at k already answers a request heard at k
            refresh_due |= links.count(mismatch) > 0  # a failed verification: announce the own state too
            counters["adoptions"][k] = int(adopt.sum())
            counters["partial_deliveries"][k] = int((success & (links.count(stored) < links.degree)).sum())

            # after the close: slot states, recoveries, copies against their senders
            not_live = ~live
            counters["stale_links"][k] = int(not_live.sum())
            recovered = live & was_not_live
            counters["recoveries"][k] = int(recovered.sum())
            slot_recoveries += recovered
            was_not_live = not_live
            differs = (_bits(cxt) != _bits(xt[:, send])).any(axis=0) | (_bits(cth) != _bits(th[send]))
            counters["copy_mismatches"][k] = int((live & differs).sum())

            xk, xhk = x_new, xh_new
            x[k] = xk.T
            if xhat is not None:
                xhat[k] = xhk.T
            if xtilde is not None:
                xtilde[k] = xt.T
            if u is not None:
                u[k] = uk.T
            if z is not None:
                z[k] = zk.T
            theta[k] = th[0]
            theta_max[k] = th.max()
            theta_min[k] = th.min()
            overflow[k] = ovf.any(axis=0)

    return Trace(x=x, xhat=xhat, xtilde=xtilde, u=u, theta=theta, z=z, jammed=jam, overflow=overflow,
                 delta_t=scenario.delta_t, backend="reference", mode="reference",
                 meta={"zoom_guard": zoom_guard, "dtype": dt_.name, "packet_profile": packet_profile},
                 theta_max=theta_max, theta_min=theta_min,
                 link_losses=link_counts(recv, send, slot_losses, N),
                 link_recoveries=link_counts(recv, send, slot_recoveries, N), **counters)
