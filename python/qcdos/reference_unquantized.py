"""NumPy oracle of the unquantized baseline: the paper's controller and DoS with exact communication.

The scheme of :mod:`qcdos.reference` without its quantizer and zoom
parameter: at a non-jammed instant every decoder receives the sender's state
estimate x^_j(k) itself, at a jammed one it predicts with A. What stays the
same is everything the DoS acts on (plant, observer, control law, the global
jammed signal), so running both on one schedule measures what quantization
costs (:mod:`qcdos.adversary`, ``qcdos reproduce bracket``).

Like :mod:`qcdos.reference` this module never imports ``qcdos._core``: it is a
second, readable implementation that the C++ mode ``mode="unquantized"``
(``cpp/src/unquantized_mode.cpp``) is checked against. It performs the same
floating-point operations in the same order (matrix-vector products as
sequential sums over the columns, neighbour sums in ascending j from 0, no
fused multiply-add), so with the fixed-size double kernels the two agree bit
for bit.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import ConfigError
from .reference_common import matvec
from .scenario import Scenario
from .trace import Trace, float_dtype, record_fields

__all__ = ["simulate_unquantized_reference"]


def _coupling_slots(scenario: Scenario, dtype) -> list:
    """Per slot s: the agents with more than s neighbours, their s-th neighbour, its weight."""
    indptr, indices, weights = scenario.adjacency_lists()
    deg = np.diff(indptr)
    slots = []
    for s in range(int(deg.max(initial=0))):
        rows = np.flatnonzero(deg > s)
        edges = indptr[rows] + s
        slots.append((rows, indices[edges], weights[edges].astype(dtype)))
    return slots


def _mask(jammed, steps) -> tuple[np.ndarray, int]:
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 0):
        raise ConfigError("steps", f"expected an integer >= 0, got {steps!r}")
    arr = np.array(jammed)
    if arr.dtype != np.bool_ or arr.ndim != 1 or arr.size == 0:
        raise ConfigError("jammed", f"expected a non-empty 1-D boolean array, got dtype {arr.dtype}, "
                                    f"shape {arr.shape}")
    steps = arr.size - 1 if steps is None else int(steps)
    if arr.size != steps + 1:
        raise ConfigError("jammed", f"expected length steps+1 = {steps + 1}, got {arr.size}")
    if arr[0]:
        raise ConfigError("jammed", "jammed[0] must be False (there is no transmission at k = 0)")
    return arr, steps


def simulate_unquantized_reference(scenario: Scenario, jammed, steps: int | None = None, dtype=np.float64,
                                   record="all") -> Trace:
    """Simulate the controller under a global DoS signal with exact communication.

    Parameters
    ----------
    scenario : Scenario
        The network; its quantizer (R, sigma) and zoom (gamma1, gamma2,
        theta0) are not used.
    jammed : array_like of bool, shape (steps+1,)
        ``jammed[k]``: the attempt at instant k fails for every link;
        ``jammed[0]`` must be False.
    steps : int, optional
        Instants after k = 0 (default ``len(jammed) - 1``).
    dtype : {numpy.float64, numpy.float32}
        Working precision.
    record : "all" or collection of str
        Optional per-agent arrays to keep, as in :func:`qcdos.simulate`.

    Returns
    -------
    Trace
        ``backend="reference"``, ``mode="unquantized"``; ``z`` is zero,
        ``overflow`` False and ``theta`` NaN at every instant (there is no
        quantizer and no zoom parameter).

    Raises
    ------
    ConfigError
        ``"scenario"``, ``"jammed"``, ``"steps"`` or ``"dtype"`` for bad arguments.

    Notes
    -----
    Instant 0: x = x0, x^ = 0 (observer) or x0 (``F is None``), x~ = 0, u = 0.
    For k = 1..steps, all agents at once:

    1. plant ``x[k] = (A x[k-1]) + (B u[k-1])``;
    2. observer ``x^[k] = ((A x^[k-1]) + (B u[k-1])) + F ((C x[k-1]) - (C x^[k-1]))``
       (or ``x^[k] = x[k]`` when the state is measured);
    3. decoders: not jammed ``x~[k] = x^[k]``; jammed ``x~[k] = A x~[k-1]``;
    4. control: not jammed ``c_i = 0; c_i += a_ij (x~_j[k] - x~_i[k])`` over
       neighbours j ascending, ``u[k] = K c_i``; jammed ``u[k] = 0``.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    dt_ = float_dtype(dtype)
    record = record_fields(record)
    jam, steps = _mask(jammed, steps)
    N, n, w = scenario.N, scenario.n, scenario.w
    A, B, C, K = (m.astype(dt_) for m in (scenario.A, scenario.B, scenario.C, scenario.K))
    F = None if scenario.F is None else scenario.F.astype(dt_)
    slots = _coupling_slots(scenario, dt_)

    x = np.zeros((steps + 1, N, n), dt_)
    xhat = np.zeros((steps + 1, N, n), dt_) if "xhat" in record else None
    xtilde = np.zeros((steps + 1, N, n), dt_) if "xtilde" in record else None
    u = np.zeros((steps + 1, N, w), dt_) if "u" in record else None
    z = np.zeros((steps + 1, N, n), np.int32) if "z" in record else None
    theta = np.full(steps + 1, np.nan, dt_)
    overflow = np.zeros((steps + 1, N), bool)

    xk = np.ascontiguousarray(scenario.x0.T, dtype=dt_)
    xhk = xk.copy() if F is None else np.zeros_like(xk)
    xtk = np.zeros_like(xk)
    uk = np.zeros((w, N), dt_)
    x[0] = xk.T
    if xhat is not None:
        xhat[0] = xhk.T
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        for k in range(1, steps + 1):
            Bu = matvec(B, uk)
            x_new = matvec(A, xk) + Bu
            if F is None:
                xh_new = x_new
            else:
                xh_new = (matvec(A, xhk) + Bu) + matvec(F, matvec(C, xk) - matvec(C, xhk))
            if jam[k]:
                xt_new = matvec(A, xtk)
                u_new = np.zeros_like(uk)
            else:
                xt_new = xh_new.copy()
                acc = np.zeros_like(xt_new)
                for rows, cols, wt in slots:
                    acc[:, rows] += wt * (xt_new[:, cols] - xt_new[:, rows])
                u_new = matvec(K, acc)
            xk, xhk, xtk, uk = x_new, xh_new, xt_new, u_new
            x[k] = xk.T
            if xhat is not None:
                xhat[k] = xhk.T
            if xtilde is not None:
                xtilde[k] = xtk.T
            if u is not None:
                u[k] = uk.T
    return Trace(x=x, xhat=xhat, xtilde=xtilde, u=u, theta=theta, z=z, jammed=jam, overflow=overflow,
                 delta_t=scenario.delta_t, backend="reference", mode="unquantized", meta={"dtype": dt_.name})
