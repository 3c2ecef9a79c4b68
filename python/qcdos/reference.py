"""Independent NumPy reference model of the paper's scheme (the oracle).

This module re-implements, from the paper's equations alone, what the C++
firmware does at every instant: plant (system), observer (local observer),
encoder/decoder (eq estimator, Q_i), zoom scale (eq h) and control
(controller), under a *global* DoS signal (an instant is either jammed for
every link or for none). It never imports ``qcdos._core``: its whole point is
to be a second, readable implementation that the compiled simulator can be
checked against.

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
from .scenario import Scenario, theta_upper_clamp
from .trace import Trace, float_dtype, record_fields

__all__ = ["quantizer_index", "simulate_reference"]

#: Largest quantizer range: thresholds (2m+1) must be exact in float32.
_MAX_R = (1 << 23) - 1

#: Agents with more neighbours than this get their coupling sum from one
#: sequential ``np.add.accumulate`` call each, instead of taking part in the
#: per-slot loop (which costs one NumPy call per slot and per step).
_SLOT_DEGREE_LIMIT = 32


# --------------------------------------------------------------------------
# Quantizer
# --------------------------------------------------------------------------

def _check_R(R) -> int:
    if isinstance(R, bool):
        raise ConfigError("R", f"expected an integer >= 1, got {R!r}")
    if not isinstance(R, numbers.Integral):
        if isinstance(R, numbers.Real) and float(R).is_integer():
            R = int(R)
        else:
            raise ConfigError("R", f"expected an integer >= 1, got {R!r}")
    R = int(R)
    if R < 1 or R > _MAX_R:
        raise ConfigError("R", f"expected an integer in [1, 2^23 - 1], got {R!r}")
    return R


def _quantize(chi: np.ndarray, R: int, sigma) -> tuple[np.ndarray, np.ndarray]:
    """Indices and overflow flags of ``chi`` (float array, any shape).

    All arithmetic happens in ``chi.dtype``; ``sigma`` must already be a
    scalar of that dtype.
    """
    dt = chi.dtype.type
    mag = np.abs(chi)  # NaN stays NaN, -0.0 becomes 0.0
    negative = np.signbit(chi)  # the sign bit decides, also for -0.0 and -NaN
    range_ = dt(2 * R + 1) * sigma
    # NaN compares false with everything: "not <=" flags it as overflow.
    overflow = ~(mag <= range_)

    # Candidate index m = floor((|chi|/sigma + 1)/2). The division may
    # overflow to Inf (|chi| = 1e308, sigma < 1) and NaN propagates; both are
    # harmless because the candidate is clipped to [1, R] before any cast.
    with np.errstate(over="ignore", invalid="ignore"):
        t = np.floor((mag / sigma + dt(1)) / dt(2))
    t = np.where(np.isnan(t), dt(R), t)
    m = np.clip(t, dt(1), dt(R)).astype(np.int64)

    # The candidate can be one off because |chi|/sigma is rounded: correct it
    # against thresholds computed exactly as the definition writes them,
    # float(2m-1)*sigma and float(2m+1)*sigma, so that values on a boundary
    # land in the paper's half-open interval [(2m-1)sigma, (2m+1)sigma).
    # NaN fails every comparison and keeps m = R.
    while True:
        down = (m > 1) & (mag < (2 * m - 1).astype(chi.dtype) * sigma)
        if not down.any():
            break
        m = m - down
    while True:
        up = (m < R) & (mag >= (2 * m + 1).astype(chi.dtype) * sigma)
        if not up.any():
            break
        m = m + up

    m = np.where(mag < sigma, 0, m)  # dead zone |chi| < sigma (NaN is not in it)
    z = np.where(negative, -m, m).astype(np.int32)
    return z, overflow


def quantizer_index(chi, R, sigma):
    """Index z of the paper's uniform quantizer, q_R(chi) = 2 sigma z.

    Implements eq. (quantizer) component-wise:

    * ``z = 0`` for ``|chi| < sigma``;
    * ``z = m`` for ``(2m-1) sigma <= |chi| < (2m+1) sigma``, ``m = 1..R``;
    * ``z = R`` for ``|chi| >= (2R+1) sigma``;
    * odd symmetric, with the sign taken from the sign bit: ``-0.0 -> 0``,
      ``+NaN -> +R``, ``-NaN -> -R``, ``+-Inf -> +-R``.

    Parameters
    ----------
    chi : array_like of float
        Values to quantize. float32 input is quantized in float32 (thresholds
        computed in float32); anything else is converted to float64.
    R : int
        Quantizer range, 1 <= R <= 2**23 - 1.
    sigma : float
        Quantizer step parameter, finite and > 0 (rounded to the working
        dtype before use).

    Returns
    -------
    z : ndarray of int32 or numpy.int32
        Indices in [-R, R], same shape as ``chi`` (a scalar for scalar input).

    Raises
    ------
    ConfigError
        If R or sigma is invalid.

    Notes
    -----
    Thresholds are ``float(2m-1) * sigma`` and ``float(2m+1) * sigma`` in the
    working dtype, so a value exactly on a threshold gets the upper index. No
    float-to-int conversion ever sees NaN, Inf or an out-of-range value: the
    candidate index is clipped to [1, R] first.
    """
    R = _check_R(R)
    arr = np.asarray(chi)
    if arr.dtype != np.float32:
        arr = arr.astype(np.float64)
    dt = arr.dtype.type
    if isinstance(sigma, bool) or not isinstance(sigma, numbers.Real):
        raise ConfigError("sigma", f"expected a real number, got {sigma!r}")
    with np.errstate(over="ignore"):
        s = dt(sigma)
    if not (np.isfinite(s) and s > 0):
        raise ConfigError("sigma", f"must be finite and > 0 in {arr.dtype}, got {sigma!r}")
    with np.errstate(over="ignore"):
        if not np.isfinite(dt(2 * R + 1) * s):
            raise ConfigError("sigma", f"(2R+1)*sigma overflows {arr.dtype}")
    z, _ = _quantize(np.atleast_1d(arr), R, s)
    return z.reshape(arr.shape)[()] if arr.ndim == 0 else z.reshape(arr.shape)


# --------------------------------------------------------------------------
# Building blocks of one instant
# --------------------------------------------------------------------------

def _matvec(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``M @ x_i`` for every agent i, with X stored component-major, shape (cols, N).

    Sums over the columns of M in ascending order, one rounded product at a
    time, so that the result is the same as a plain C loop
    ``s = M[r,0]*x[0]; s += M[r,1]*x[1]; ...`` (with contraction off).
    Component-major storage keeps every operand a contiguous length-N vector.
    """
    out = M[:, 0:1] * X[0]
    for c in range(1, M.shape[1]):
        out += M[:, c:c + 1] * X[c]
    return out


class _Coupling:
    """Sequential neighbour sums sum_j a_ij (xt_j - xt_i), vectorised.

    Neighbour lists come from :meth:`Scenario.adjacency_lists` (CSR, sorted
    by j). For slot s = 0, 1, ... every agent with more than s neighbours adds
    the contribution of its s-th neighbour, so each agent's sum is built in
    ascending j exactly as a sequential loop would (``np.add.reduceat`` is
    avoided: it sums segments of 8 or more values pairwise). Agents of high
    degree (hubs of a star) are summed with ``np.add.accumulate``, which is
    sequential by definition, so that a hub does not cost one NumPy call per
    neighbour per step. Memory is O(edges); no N x N matrix is ever formed.
    Values are component-major, shape (n, N).
    """

    def __init__(self, scenario: Scenario, dtype):
        indptr, indices, weights = scenario.adjacency_lists()
        deg = np.diff(indptr)
        small = deg <= _SLOT_DEGREE_LIMIT
        self.slots = []
        for s in range(int(deg[small].max(initial=0))):
            rows = np.flatnonzero(small & (deg > s))
            edges = indptr[rows] + s
            # Regular graphs: every agent is in every slot, so skip the
            # gather/scatter of the agents' own values.
            full = rows.size == scenario.N
            self.slots.append((None if full else rows, indices[edges], weights[edges].astype(dtype)))
        self.hubs = []
        for h in np.flatnonzero(~small):
            e = slice(indptr[h], indptr[h + 1])
            self.hubs.append((int(h), indices[e], weights[e].astype(dtype)[None, :]))

    def __call__(self, xt: np.ndarray) -> np.ndarray:
        acc = np.zeros_like(xt)  # every sum starts from 0, as in the firmware
        for rows, cols, w in self.slots:
            if rows is None:
                acc += w * (xt[:, cols] - xt)
            else:
                acc[:, rows] += w * (xt[:, cols] - xt[:, rows])
        for h, cols, w in self.hubs:
            terms = np.concatenate([acc[:, h:h + 1], w * (xt[:, cols] - xt[:, h:h + 1])], axis=1)
            acc[:, h] = np.add.accumulate(terms, axis=1)[:, -1]
        return acc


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
# The simulation
# --------------------------------------------------------------------------

def simulate_reference(scenario: Scenario, jammed, steps: int | None = None, dtype=np.float64,
                       record="all") -> Trace:
    """Simulate the paper's scheme under a global DoS signal, in plain NumPy.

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

    Returns
    -------
    Trace
        ``backend="reference"``, ``mode="reference"``; float arrays in
        ``dtype``, ``z`` int32. ``meta["zoom_guard"]`` is the first instant
        at which theta had to be clamped to [tiny, theta_upper_clamp(R, sigma)] (None if never),
        ``meta["dtype"]`` the working dtype name.

    Raises
    ------
    ConfigError
        ``"jammed"`` for a signal of wrong dtype, shape or length or with
        ``jammed[0]`` set; ``"steps"`` for a bad step count; ``"dtype"`` for
        an unsupported dtype; ``"theta0"``/``"sigma"`` when they are not
        representable in ``dtype``; ``"scenario"`` if it is not a Scenario.

    Notes
    -----
    Initial values (k = 0): x = x0; x^ = 0 (observer) or x0 (``F is None``);
    x~ = 0; u = 0; theta = theta0; z = 0; no overflow.

    For k = 1..steps, for all agents at once (``M v`` as in :func:`_matvec`,
    i.e. sequential over the columns of M):

    1. plant: ``x[k] = (A x[k-1]) + (B u[k-1])``;
    2. observer: ``x^[k] = ((A x^[k-1]) + (B u[k-1])) + F ((C x[k-1]) - (C x^[k-1]))``,
       or ``x^[k] = x[k]`` when the state is measured (``F is None``);
    3. encoder: ``chi = (x^[k] - (A x~[k-1])) / theta[k-1]``,
       ``z[k] = quantizer_index(chi)``, ``overflow[k,i]`` when some
       ``|chi| > (2R+1) sigma`` or NaN;
    4. decoders: not jammed: ``x~[k] = (A x~[k-1]) + (theta[k-1] * (2 sigma)) * z[k]``
       (``2 sigma`` computed once as ``2*sigma`` in dtype); jammed:
       ``x~[k] = A x~[k-1]``;
    5. scale: ``theta[k] = gamma1 * theta[k-1]`` (not jammed) or
       ``gamma2 * theta[k-1]`` (jammed), then clamped to
       ``[finfo.tiny, min(1/finfo.tiny, finfo.max / (2R+1) / (2 sigma))]``
       (:func:`qcdos.scenario.theta_upper_clamp`: keeps ``theta * 2 sigma * z``
       finite for ``|z| <= R``);
    6. control: not jammed: ``c_i = 0; c_i += a_ij * (x~_j[k] - x~_i[k])``
       for neighbours j ascending, ``u[k] = K c_i``; jammed: ``u[k] = 0``.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    dt_ = float_dtype(dtype)
    dt = dt_.type
    record = record_fields(record)
    jam, steps = _jammed_array(jammed, steps, scenario.delta_t)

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
    coupling = _Coupling(scenario, dt_)

    # The trace is stored agent-major, (steps+1, N, n), as Trace documents.
    # The arithmetic runs on component-major working copies of the current
    # instant, shape (n, N), so that every operation is over contiguous
    # length-N vectors; each instant is written into the trace once. Memory is
    # the trace plus O(N * n).
    # Arrays left out by `record` are None (nothing is allocated for them).
    x = np.zeros((steps + 1, N, n), dt_)
    xhat = np.zeros((steps + 1, N, n), dt_) if "xhat" in record else None
    xtilde = np.zeros((steps + 1, N, n), dt_) if "xtilde" in record else None
    u = np.zeros((steps + 1, N, w), dt_) if "u" in record else None
    theta = np.zeros(steps + 1, dt_)
    z = np.zeros((steps + 1, N, n), np.int32) if "z" in record else None
    overflow = np.zeros((steps + 1, N), bool)

    xk = np.ascontiguousarray(scenario.x0.T, dtype=dt_)
    xhk = xk.copy() if F is None else np.zeros_like(xk)
    xtk = np.zeros_like(xk)
    uk = np.zeros((w, N), dt_)
    thk = theta0
    x[0], theta[0] = xk.T, thk
    if xhat is not None:
        xhat[0] = xhk.T
    zoom_guard = None

    # Overflow to Inf in a diverging run is a legitimate result to report,
    # not an error of the model: let it propagate without warnings.
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        for k in range(1, steps + 1):
            jk = bool(jam[k])
            Bu = _matvec(B, uk)
            # 1. plant
            x_new = _matvec(A, xk) + Bu
            # 2. observer (uses y(k-1) = C x(k-1): the output of the last instant)
            if F is None:
                xh_new = x_new
            else:
                innov = _matvec(C, xk) - _matvec(C, xhk)
                xh_new = (_matvec(A, xhk) + Bu) + _matvec(F, innov)
            # 3. encoder: every agent quantizes its own innovation w.r.t. the
            # decoders' prediction A x~(k-1); the packet is produced whether or
            # not it will get through.
            Axt = _matvec(A, xtk)
            chi = (xh_new - Axt) / thk
            zk, ovf = _quantize(chi, scenario.R, sigma)
            # 4. decoders: all copies of x~_i are identical under global DoS,
            # so one array holds them.
            if jk:
                xt_new = Axt
            else:
                step = thk * two_sigma
                xt_new = Axt + step * zk.astype(dt_)
            # 5. zoom scale, with the firmware's underflow/overflow guard
            th = (g2 if jk else g1) * thk
            if not (tiny <= th <= huge):
                th = tiny if th < tiny else huge
                if zoom_guard is None:
                    zoom_guard = k
            # 6. control (u = 0 under DoS: the agent knows k in H from silence)
            u_new = np.zeros_like(uk) if jk else _matvec(K, coupling(xt_new))

            xk, xhk, xtk, uk, thk = x_new, xh_new, xt_new, u_new, th
            x[k] = xk.T
            if xhat is not None:
                xhat[k] = xhk.T
            if xtilde is not None:
                xtilde[k] = xtk.T
            if u is not None:
                u[k] = uk.T
            if z is not None:
                z[k] = zk.T
            theta[k] = thk
            overflow[k] = ovf.any(axis=0)

    return Trace(x=x, xhat=xhat, xtilde=xtilde, u=u, theta=theta, z=z, jammed=jam, overflow=overflow,
                 delta_t=scenario.delta_t, backend="reference", mode="reference",
                 meta={"zoom_guard": zoom_guard, "dtype": dt_.name})
