"""The benchmark's peer: shared mode written as a competent user would, in numba.

This is an independent implementation of qcdos's shared mode (one decoder
copy per agent, global DoS), written from the scheme's equations and the
operation order of ``qcdos.reference`` (matrix-vector products summed over
columns left to right, neighbour sums from 0 in ascending j, no fused
multiply-add: numba's default ``fastmath=False`` keeps LLVM from contracting).
It never calls qcdos to compute anything; qcdos only supplies the problem
(matrices, CSR neighbour lists, clamps) and the result it is compared with.

Three entry points, float64 only:

* :func:`run` — one run, serial over agents (``parallel=False``);
* :func:`run_parallel` — one run, ``prange`` over agents in each phase;
* :func:`run_batch` — many runs of one scenario under many masks, each
  producing the summary fields of ``qcdos.simulate_many``
  (disagreement0, disagreement_final, ratio, max_index, overflow_count,
  theta_min, theta_max), ``prange`` over runs when ``parallel=True``.

``benchmarks/run.py`` checks every result bit for bit against
``qcdos.simulate(..., mode="shared")`` / ``qcdos.simulate_many`` before it
times anything.
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads, njit, prange


@njit(inline="always")
def _index(chi, R, sigma, range_):
    """Quantizer index z of chi (q_R(chi) = 2 sigma z) and the overflow flag."""
    mag = abs(chi)
    negative = math.copysign(1.0, chi) < 0.0  # the sign bit, also of -0.0 and -NaN
    overflow = not (mag <= range_)  # NaN is an overflow
    t = np.floor((mag / sigma + 1.0) / 2.0)
    if np.isnan(t) or t > R:
        t = float(R)
    if t < 1.0:
        t = 1.0
    m = int(t)
    # The candidate can be one off (|chi|/sigma is rounded): move it to the
    # half-open interval [(2m-1) sigma, (2m+1) sigma) the definition gives.
    while m > 1 and mag < float(2 * m - 1) * sigma:
        m -= 1
    while m < R and mag >= float(2 * m + 1) * sigma:
        m += 1
    if mag < sigma:
        m = 0
    return (-m if negative else m), overflow


@njit(inline="always")
def _agent_step(i, A, B, C, F, has_F, x, xh, xt, u, x_new, xh_new, xt_new, z, th, jam, R, sigma, range_,
                two_sigma, bu, ax, innov):
    """Plant, observer, encoder and decoder of agent i for one instant; returns
    whether its encoder overflowed. bu, ax: scratch of length n; innov: of length v.

    Every matrix-vector product is written out as loops over rows, summed over
    the columns left to right (2-D arrays are indexed, never sliced, so that no
    view objects are made in the loop).
    """
    n = A.shape[0]
    w = B.shape[1]
    v = C.shape[0]
    for r in range(n):  # B u_i(k-1)
        s = B[r, 0] * u[i, 0]
        for q in range(1, w):
            s += B[r, q] * u[i, q]
        bu[r] = s
    for r in range(n):  # plant
        s = A[r, 0] * x[i, 0]
        for q in range(1, n):
            s += A[r, q] * x[i, q]
        x_new[i, r] = s + bu[r]
    if has_F:  # observer with y(k-1) = C x(k-1)
        for r in range(v):
            s1 = C[r, 0] * x[i, 0]
            s2 = C[r, 0] * xh[i, 0]
            for q in range(1, n):
                s1 += C[r, q] * x[i, q]
                s2 += C[r, q] * xh[i, q]
            innov[r] = s1 - s2
        for r in range(n):
            s = A[r, 0] * xh[i, 0]
            for q in range(1, n):
                s += A[r, q] * xh[i, q]
            f = F[r, 0] * innov[0]
            for q in range(1, v):
                f += F[r, q] * innov[q]
            xh_new[i, r] = (s + bu[r]) + f
    else:
        for r in range(n):
            xh_new[i, r] = x_new[i, r]
    for r in range(n):  # the decoders' prediction A x~_i(k-1)
        s = A[r, 0] * xt[i, 0]
        for q in range(1, n):
            s += A[r, q] * xt[i, q]
        ax[r] = s
    step = th * two_sigma
    overflow = False
    for r in range(n):  # encoder, then every decoder copy
        zi, ov = _index((xh_new[i, r] - ax[r]) / th, R, sigma, range_)
        z[i, r] = zi
        overflow = overflow or ov
        xt_new[i, r] = ax[r] if jam else ax[r] + step * float(zi)
    return overflow


@njit(inline="always")
def _control(i, K, indptr, indices, weights, xt_new, u_new, jam, c):
    """u_i = K sum_j a_ij (x~_j - x~_i) (sum from 0, j ascending), or 0 under DoS."""
    if jam:
        for r in range(u_new.shape[1]):
            u_new[i, r] = 0.0
        return
    n = xt_new.shape[1]
    for r in range(n):
        c[r] = 0.0
    for e in range(indptr[i], indptr[i + 1]):
        j = indices[e]
        a = weights[e]
        for r in range(n):
            c[r] += a * (xt_new[j, r] - xt_new[i, r])
    for r in range(K.shape[0]):
        s = K[r, 0] * c[0]
        for q in range(1, K.shape[1]):
            s += K[r, q] * c[q]
        u_new[i, r] = s


@njit(inline="always")
def _zoom(th, jam, g1, g2, tiny, huge):
    th = (g2 if jam else g1) * th
    if not (tiny <= th <= huge):
        th = tiny if th < tiny else huge
    return th


@njit(inline="always")
def _initial_state(x0, has_F, w):
    """Instant 0: x = x0, x^ = 0 (x0 when the state is measured), x~ = 0, u = 0,
    and the next-instant buffers the loop swaps with them."""
    N, n = x0.shape
    x = x0.copy()
    xh = x0.copy() if not has_F else np.zeros_like(x0)
    xt = np.zeros_like(x0)
    u = np.zeros((N, w))
    return x, xh, xt, u, np.empty_like(x), np.empty_like(x), np.empty_like(x), np.empty_like(u)


def _problem(scenario):
    """The arrays the kernels take, from a qcdos Scenario (float64)."""
    from qcdos.scenario import theta_upper_clamp

    indptr, indices, weights = scenario.adjacency_lists()
    F = scenario.F
    has_F = F is not None
    n = scenario.n
    return dict(
        A=np.ascontiguousarray(scenario.A, np.float64), B=np.ascontiguousarray(scenario.B, np.float64),
        C=np.ascontiguousarray(scenario.C, np.float64),
        F=np.ascontiguousarray(F if has_F else np.zeros((n, scenario.C.shape[0])), np.float64), has_F=has_F,
        K=np.ascontiguousarray(scenario.K, np.float64),
        indptr=np.ascontiguousarray(indptr, np.int64), indices=np.ascontiguousarray(indices, np.int64),
        weights=np.ascontiguousarray(weights, np.float64), x0=np.ascontiguousarray(scenario.x0, np.float64),
        theta0=float(scenario.theta0), g1=float(scenario.gamma1), g2=float(scenario.gamma2),
        sigma=float(scenario.sigma), R=int(scenario.R), tiny=float(np.finfo(np.float64).tiny),
        huge=float(theta_upper_clamp(scenario.R, np.float64(scenario.sigma), np.dtype(np.float64))))


def _make_kernel(parallel):
    loop = prange if parallel else range

    @njit(parallel=parallel)
    def kernel(A, B, C, F, has_F, K, indptr, indices, weights, x0, theta0, g1, g2, sigma, R, tiny, huge, jam,
               x_out, z_out, theta_out, overflow_out, record_all):
        N, n = x0.shape
        w = B.shape[1]
        range_ = float(2 * R + 1) * sigma
        two_sigma = 2.0 * sigma
        x, xh, xt, u, x_new, xh_new, xt_new, u_new = _initial_state(x0, has_F, w)
        z = np.zeros((N, n), np.int32)
        ovf = np.zeros(N, np.bool_)
        x_out[0] = x
        if record_all:
            z_out[0] = 0
        theta_out[0] = theta0
        th = theta0
        # Agents in contiguous chunks, one per thread, so that each chunk's
        # scratch is allocated once per phase, not once per agent.
        chunks = min(get_num_threads(), N) if parallel else 1
        size = (N + chunks - 1) // chunks
        bu = np.empty((chunks, n))  # per-chunk scratch
        ax = np.empty((chunks, n))
        innov = np.empty((chunks, C.shape[0]))
        c = np.empty((chunks, n))
        for k in range(1, jam.size):
            jk = jam[k]
            for ch in loop(chunks):
                bu_, ax_, innov_ = bu[ch], ax[ch], innov[ch]
                for i in range(ch * size, min(N, (ch + 1) * size)):
                    ovf[i] = _agent_step(i, A, B, C, F, has_F, x, xh, xt, u, x_new, xh_new, xt_new, z, th, jk, R,
                                         sigma, range_, two_sigma, bu_, ax_, innov_)
            for ch in loop(chunks):
                c_ = c[ch]
                for i in range(ch * size, min(N, (ch + 1) * size)):
                    _control(i, K, indptr, indices, weights, xt_new, u_new, jk, c_)
            th = _zoom(th, jk, g1, g2, tiny, huge)
            x, x_new = x_new, x
            xh, xh_new = xh_new, xh
            xt, xt_new = xt_new, xt
            u, u_new = u_new, u
            x_out[k] = x
            theta_out[k] = th
            if record_all:
                z_out[k] = z
                overflow_out[k] = ovf
    return kernel


_serial_kernel = _make_kernel(False)
_parallel_kernel = _make_kernel(True)


def _run(kernel, scenario, jammed, record_all):
    p = _problem(scenario)
    jam = np.ascontiguousarray(jammed, np.bool_)
    S, (N, n) = jam.size, p["x0"].shape
    rows = S if record_all else 1  # z and overflow are not kept for an x-only run
    x = np.empty((S, N, n))
    z = np.empty((rows, N, n), np.int32)
    theta = np.empty(S)
    overflow = np.zeros((rows, N), np.bool_)
    kernel(**p, jam=jam, x_out=x, z_out=z, theta_out=theta, overflow_out=overflow, record_all=record_all)
    out = {"x": x, "theta": theta}
    if record_all:
        out.update(z=z, overflow=overflow)
    return out


def run(scenario, jammed, record_all=True):
    """One shared-mode run, serial. ``jammed``: boolean mask of length steps+1.

    Returns a dict with ``x`` (steps+1, N, n) and ``theta``, and with
    ``record_all`` also ``z`` (int32) and ``overflow`` (as qcdos's
    ``record="all"``; False corresponds to ``record=("x",)``).
    """
    return _run(_serial_kernel, scenario, jammed, record_all)


def run_parallel(scenario, jammed, record_all=True):
    """As :func:`run`, with ``prange`` over the agents in each phase of each instant."""
    return _run(_parallel_kernel, scenario, jammed, record_all)


@njit(inline="always")
def _disagreement(x):
    """max |x_ic - mean_c| with the mean summed over agents left to right, / N."""
    N, n = x.shape
    d = 0.0
    for r in range(n):
        s = 0.0
        for i in range(N):
            s += x[i, r]
        mean = s / N
        for i in range(N):
            d = max(d, abs(x[i, r] - mean))
    return d


def _make_batch(parallel):
    loop = prange if parallel else range

    @njit(parallel=parallel)
    def batch(A, B, C, F, has_F, K, indptr, indices, weights, x0, theta0, g1, g2, sigma, R, tiny, huge, masks,
              out):
        runs, S = masks.shape
        N, n = x0.shape
        w = B.shape[1]
        range_ = float(2 * R + 1) * sigma
        two_sigma = 2.0 * sigma
        for run_ in loop(runs):
            jam = masks[run_]
            x, xh, xt, u, x_new, xh_new, xt_new, u_new = _initial_state(x0, has_F, w)
            z = np.zeros((N, n), np.int32)
            bu = np.empty(n)
            ax = np.empty(n)
            innov = np.empty(C.shape[0])
            c = np.empty(n)
            th = theta0
            theta_min = th
            theta_max = th
            max_index = 0
            overflow_count = 0
            for k in range(1, S):
                jk = jam[k]
                for i in range(N):
                    if _agent_step(i, A, B, C, F, has_F, x, xh, xt, u, x_new, xh_new, xt_new, z, th, jk, R, sigma,
                                   range_, two_sigma, bu, ax, innov):
                        overflow_count += 1
                    for r in range(n):
                        max_index = max(max_index, abs(z[i, r]))
                for i in range(N):
                    _control(i, K, indptr, indices, weights, xt_new, u_new, jk, c)
                th = _zoom(th, jk, g1, g2, tiny, huge)
                theta_min = min(theta_min, th)
                theta_max = max(theta_max, th)
                x, x_new = x_new, x
                xh, xh_new = xh_new, xh
                xt, xt_new = xt_new, xt
                u, u_new = u_new, u
            d0 = _disagreement(x0)
            df = _disagreement(x)
            out[run_, 0] = d0
            out[run_, 1] = df
            out[run_, 2] = (0.0 if df == 0.0 else np.inf) if d0 == 0.0 else df / d0
            out[run_, 3] = max_index
            out[run_, 4] = overflow_count
            out[run_, 5] = theta_min
            out[run_, 6] = theta_max
    return batch


_serial_batch = _make_batch(False)
_parallel_batch = _make_batch(True)

#: Columns of :func:`run_batch`'s result, as named in qcdos.simulate_many's summaries.
BATCH_FIELDS = ("disagreement0", "disagreement_final", "ratio", "max_index", "overflow_count", "theta_min",
                "theta_max")


def run_batch(scenario, masks, parallel=False):
    """Summaries of many shared-mode runs of one scenario, one per row of ``masks``.

    Parameters
    ----------
    scenario : qcdos.Scenario
    masks : ndarray of bool, shape (runs, steps+1)
    parallel : bool
        ``prange`` over the runs.

    Returns
    -------
    dict of ndarray, keys :data:`BATCH_FIELDS`.
    """
    p = _problem(scenario)
    masks = np.ascontiguousarray(masks, np.bool_)
    out = np.empty((masks.shape[0], len(BATCH_FIELDS)))
    (_parallel_batch if parallel else _serial_batch)(**p, masks=masks, out=out)
    res = {name: out[:, c].copy() for c, name in enumerate(BATCH_FIELDS)}
    res["max_index"] = res["max_index"].astype(np.int64)
    res["overflow_count"] = res["overflow_count"].astype(np.int64)
    return res
