"""The benchmark's peer: shared mode written in numba as a user who needs speed would.

This is an independent implementation of qcdos's shared mode (one decoder
copy per agent, global DoS), written from the scheme's equations and the
operation order of ``qcdos.reference`` (matrix-vector products summed over
columns left to right, neighbour sums from 0 in ascending j, no fused
multiply-add: numba's default ``fastmath=False`` keeps LLVM from contracting).
It never calls qcdos to compute anything; qcdos only supplies the problem
(matrices, CSR neighbour lists, clamps) and the result it is compared with.

How it is written (the choices a careful numba user makes):

* specialised to the benchmark's sizes n = 2, w = 2, v = 1 (float64): every
  matrix entry is a scalar local, every vector two scalars, so nothing is
  allocated or indexed inside the instant loop except the state rows;
* flat state arrays (the plant state is written straight into the output
  trace, the observer state and the decoded state x̃ ping-pong between two
  rows), CSR neighbour lists;
* two short passes over the agents per instant, in one inlined function that
  the serial, prange and batch kernels share (:func:`_instant`): first every
  input u_i(k-1) from the decoded states x~(k-1) of the neighbours (the row of
  the previous instant, which nothing overwrites during the instant), then
  plant, observer, encoder and decoder for instant k into the other row;
  the quantizer is the closed form with one correction step (:func:`_index`);
* the problem's arrays are converted once (:func:`prepare`) and reused by
  every call, so a timed call allocates its outputs and runs the kernel only;
* ``prange`` only where it pays: :func:`run_parallel` splits the agents into
  one contiguous chunk per thread (one parallel region per instant) and runs
  the serial kernel below :data:`PARALLEL_MIN_AGENTS` agents, where waking
  the threads at every instant costs more than the work; :func:`run_batch`
  gives each thread a contiguous chunk of runs with its own scratch rows.

Entry points (float64, n = 2, w = 2, v = 1 only; :func:`prepare` refuses
other sizes):

* :func:`run` — one run, serial;
* :func:`run_parallel` — one run, ``prange`` over agent chunks;
* :func:`run_batch` — many runs of one scenario under many masks, each
  producing the summary fields of ``qcdos.simulate_many`` (disagreement0,
  disagreement_final, ratio, max_index, overflow_count, theta_min,
  theta_max), serial or ``prange`` over runs.

``benchmarks/peer.py`` checks every result bit for bit against
``qcdos.simulate(..., mode="shared")`` / ``qcdos.simulate_many`` before it
times anything.
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads, njit, prange

#: Below this many agents :func:`run_parallel` runs the serial kernel.
PARALLEL_MIN_AGENTS = 2048


@njit(inline="always")
def _instant(P, has_F, indptr, indices, weights, sigma, R, range_, lo, hi, no_u, jam_k, th,
             x, src, dst, xh, xt, p, q, u, z, ovf_out, r, record):
    """Instant k for agents ``lo`` .. ``hi``-1, in two passes over them.

    Rows ``src`` / ``dst`` of ``x`` and rows ``p`` / ``q`` of ``xh`` and ``xt``
    hold instants k-1 and k (whole arrays and row numbers rather than row
    views: making eight views at every instant took a fifth of the time at
    N = 4); ``u`` is scratch of shape (N, 2). Pass 1 forms every input
    u_i(k-1) from the decoded states x~(k-1), which nothing writes during the
    instant; pass 2 runs plant, observer, encoder and decoder. Two short
    passes instead of one fused pass: one agent's work is then a short chain
    of dependent operations, and the CPU overlaps the chains of neighbouring
    agents. Writes the indices and the overflow flags into row ``r`` of ``z``
    / ``ovf_out`` when ``record``; returns (max |z|, number of overflowing
    agents). The serial, prange and batch kernels all run this body, so they
    compute the same bits. Inlined by numba (``inline="always"``): a plain
    call is not inlined, and at N = 10^4 it was five times slower.
    """
    (A00, A01, A10, A11, B00, B01, B10, B11, C0, C1, F0, F1, K00, K01, K10, K11) = P
    for i in range(lo, hi):  # u_i(k-1) = K sum_j a_ij (x~_j(k-1) - x~_i(k-1)), sum from 0, j ascending
        u0 = 0.0
        u1 = 0.0
        if not no_u:
            xt0 = xt[p, i, 0]
            xt1 = xt[p, i, 1]
            c0 = 0.0
            c1 = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                a = weights[e]
                c0 += a * (xt[p, j, 0] - xt0)
                c1 += a * (xt[p, j, 1] - xt1)
            u0 = K00 * c0 + K01 * c1
            u1 = K10 * c0 + K11 * c1
        u[i, 0] = u0
        u[i, 1] = u1
    max_index = 0
    overflows = 0
    for i in range(lo, hi):
        bu0 = B00 * u[i, 0] + B01 * u[i, 1]
        bu1 = B10 * u[i, 0] + B11 * u[i, 1]
        xa = x[src, i, 0]
        xb = x[src, i, 1]
        xn0 = (A00 * xa + A01 * xb) + bu0  # plant
        xn1 = (A10 * xa + A11 * xb) + bu1
        x[dst, i, 0] = xn0
        x[dst, i, 1] = xn1
        if has_F:  # observer with y(k-1) = C x(k-1)
            h0 = xh[p, i, 0]
            h1 = xh[p, i, 1]
            innov = (C0 * xa + C1 * xb) - (C0 * h0 + C1 * h1)
            hn0 = ((A00 * h0 + A01 * h1) + bu0) + F0 * innov
            hn1 = ((A10 * h0 + A11 * h1) + bu1) + F1 * innov
        else:
            hn0 = xn0
            hn1 = xn1
        xh[q, i, 0] = hn0
        xh[q, i, 1] = hn1
        xt0 = xt[p, i, 0]
        xt1 = xt[p, i, 1]
        ax0 = A00 * xt0 + A01 * xt1  # the decoders' prediction A x~_i(k-1)
        ax1 = A10 * xt0 + A11 * xt1
        z0, o0 = _index((hn0 - ax0) / th, sigma, R, range_)  # encoder
        z1, o1 = _index((hn1 - ax1) / th, sigma, R, range_)
        step = th * (2.0 * sigma)  # decoder: x~ = A x~ + 2 sigma theta z (no packet when jammed)
        xt[q, i, 0] = ax0 if jam_k else ax0 + step * float(z0)
        xt[q, i, 1] = ax1 if jam_k else ax1 + step * float(z1)
        max_index = max(max_index, abs(z0), abs(z1))
        ovf = o0 or o1
        overflows += ovf
        if record:
            z[r, i, 0] = z0
            z[r, i, 1] = z1
            ovf_out[r, i] = ovf
    return max_index, overflows


@njit(inline="always")
def _index(chi, sigma, R, range_):
    """The uniform quantizer q_R of one component: (index z, overflow flag).

    z = sign(chi) m with m the level whose interval [(2m-1) sigma, (2m+1) sigma)
    holds |chi| (m = 0 below sigma, m = R from (2R+1) sigma on; NaN is R and
    an overflow). The closed form floor((|chi|/sigma + 1)/2) is off by at most
    one because |chi|/sigma is rounded; one comparison with each threshold,
    computed as the definition writes it, corrects it.
    """
    mag = abs(chi)
    negative = math.copysign(1.0, chi) < 0.0  # the sign bit, also of -0.0 and -NaN
    if mag < range_:
        m = int((mag / sigma + 1.0) / 2.0)
        m += int(mag >= float(2 * m + 1) * sigma) - int(mag < float(2 * m - 1) * sigma)
        overflow = False
    else:
        m = R
        overflow = not (mag <= range_)  # |chi| = (2R+1) sigma is the last level; NaN overflows
    return (-m if negative else m), overflow


def _make_kernel(parallel):
    loop = prange if parallel else range

    @njit(parallel=parallel)
    def kernel(P, has_F, indptr, indices, weights, x0, theta0, g1, g2, sigma, R, tiny, huge, jam,
               x_out, z_out, theta_out, overflow_out, record_all):
        N = x0.shape[0]
        S = jam.size
        range_ = float(2 * R + 1) * sigma
        xh = np.empty((2, N, 2))  # x^ and x~ of instants k-1 (row p) and k (row q)
        xt = np.zeros((2, N, 2))
        u = np.empty((N, 2))
        for i in range(N):
            x_out[0, i, 0] = x0[i, 0]
            x_out[0, i, 1] = x0[i, 1]
            xh[0, i, 0] = 0.0 if has_F else x0[i, 0]  # x^(0) = 0 (x0 when the state is measured)
            xh[0, i, 1] = 0.0 if has_F else x0[i, 1]
            if record_all:
                z_out[0, i, 0] = 0
                z_out[0, i, 1] = 0
                overflow_out[0, i] = False
        theta_out[0] = theta0
        th = theta0
        chunks = min(get_num_threads(), N) if parallel else 1
        size = (N + chunks - 1) // chunks
        for k in range(1, S):
            p = (k - 1) & 1
            q = k & 1
            jam_k = jam[k]
            no_u = k == 1 or jam[k - 1]  # u(0) = 0; u = 0 after a jammed instant
            r = k if record_all else 0
            for ch in loop(chunks):  # a chunk's inputs read x~(k-1) only: chunks are independent
                _instant(P, has_F, indptr, indices, weights, sigma, R, range_, ch * size, min(N, (ch + 1) * size),
                         no_u, jam_k, th, x_out, k - 1, k, xh, xt, p, q, u, z_out, overflow_out, r, record_all)
            th = (g2 if jam_k else g1) * th  # the zoom, clamped to [tiny, huge]
            if not (tiny <= th <= huge):
                th = tiny if th < tiny else huge
            theta_out[k] = th
    return kernel


_serial_kernel = _make_kernel(False)
_parallel_kernel = _make_kernel(True)


def prepare(scenario):
    """The kernels' arguments from a qcdos Scenario, converted once (float64).

    Raises ValueError unless n = 2, w = 2, v = 1 (the sizes this peer is written for).
    """
    from qcdos.scenario import theta_upper_clamp

    if (scenario.n, scenario.w, scenario.C.shape[0]) != (2, 2, 1):
        raise ValueError("the numba peer is written for n = 2, w = 2, v = 1 (the benchmark's sizes)")
    indptr, indices, weights = scenario.adjacency_lists()
    A, B, C, K = (np.asarray(m, np.float64) for m in (scenario.A, scenario.B, scenario.C, scenario.K))
    has_F = scenario.F is not None
    F = np.asarray(scenario.F, np.float64) if has_F else np.zeros((2, 1))
    P = tuple(float(v) for v in (A[0, 0], A[0, 1], A[1, 0], A[1, 1], B[0, 0], B[0, 1], B[1, 0], B[1, 1],
                                 C[0, 0], C[0, 1], F[0, 0], F[1, 0], K[0, 0], K[0, 1], K[1, 0], K[1, 1]))
    return dict(
        P=P, has_F=has_F, indptr=np.ascontiguousarray(indptr, np.int64),
        indices=np.ascontiguousarray(indices, np.int64), weights=np.ascontiguousarray(weights, np.float64),
        x0=np.ascontiguousarray(scenario.x0, np.float64), theta0=float(scenario.theta0),
        g1=float(scenario.gamma1), g2=float(scenario.gamma2), sigma=float(scenario.sigma), R=int(scenario.R),
        tiny=float(np.finfo(np.float64).tiny),
        huge=float(theta_upper_clamp(scenario.R, np.float64(scenario.sigma), np.dtype(np.float64))))


def _as_problem(problem):
    return problem if isinstance(problem, dict) else prepare(problem)


def _run(kernel, problem, jammed, record_all):
    p = _as_problem(problem)
    jam = np.ascontiguousarray(jammed, np.bool_)
    S, N = jam.size, p["x0"].shape[0]
    rows = S if record_all else 1  # z and overflow are not kept for an x-only run
    x = np.empty((S, N, 2))
    z = np.empty((rows, N, 2), np.int32)
    theta = np.empty(S)
    overflow = np.empty((rows, N), np.bool_)
    kernel(**p, jam=jam, x_out=x, z_out=z, theta_out=theta, overflow_out=overflow, record_all=record_all)
    out = {"x": x, "theta": theta}
    if record_all:
        out.update(z=z, overflow=overflow)
    return out


def run(problem, jammed, record_all=True):
    """One shared-mode run, serial. ``problem``: a Scenario or :func:`prepare`'s
    result; ``jammed``: boolean mask of length steps+1.

    Returns a dict with ``x`` (steps+1, N, 2) and ``theta``, and with
    ``record_all`` also ``z`` (int32) and ``overflow`` (as qcdos's
    ``record="all"``; False corresponds to ``record=("x",)``).
    """
    return _run(_serial_kernel, problem, jammed, record_all)


def run_parallel(problem, jammed, record_all=True, min_agents=PARALLEL_MIN_AGENTS):
    """As :func:`run`, with ``prange`` over agent chunks at each instant (the
    serial kernel below ``min_agents`` agents)."""
    p = _as_problem(problem)
    kernel = _parallel_kernel if p["x0"].shape[0] >= min_agents else _serial_kernel
    return _run(kernel, p, jammed, record_all)


@njit
def _disagreement(x):
    """max |x_ic - mean_c| with the mean summed over agents left to right, / N;
    NaN as soon as one deviation is NaN (as NumPy's max, which qcdos uses)."""
    N = x.shape[0]
    d = 0.0
    for r in range(2):
        s = 0.0
        for i in range(N):
            s += x[i, r]
        mean = s / N
        for i in range(N):
            v = abs(x[i, r] - mean)
            if v > d or v != v:  # a NaN deviation is kept: no later comparison replaces it
                d = v
    return d


def _make_batch(parallel):
    loop = prange if parallel else range

    @njit(parallel=parallel)
    def batch(P, has_F, indptr, indices, weights, x0, theta0, g1, g2, sigma, R, tiny, huge, masks, out):
        runs, S = masks.shape
        N = x0.shape[0]
        range_ = float(2 * R + 1) * sigma
        d0 = _disagreement(x0)
        chunks = min(get_num_threads(), runs) if parallel else 1
        size = (runs + chunks - 1) // chunks
        for ch in loop(chunks):
            x = np.empty((2, N, 2))  # per-chunk scratch, reused by every run of the chunk
            xh = np.empty((2, N, 2))
            xt = np.empty((2, N, 2))
            u = np.empty((N, 2))
            z_row = np.empty((1, N, 2), np.int64)  # not recorded
            ovf_row = np.empty((1, N), np.bool_)
            for run_ in range(ch * size, min(runs, (ch + 1) * size)):
                jam = masks[run_]
                for i in range(N):
                    for r in range(2):
                        x[0, i, r] = x0[i, r]
                        xh[0, i, r] = 0.0 if has_F else x0[i, r]
                        xt[0, i, r] = 0.0
                th = theta0
                theta_min = th
                theta_max = th
                max_index = 0
                overflow_count = 0
                for k in range(1, S):
                    p = (k - 1) & 1
                    q = k & 1
                    jam_k = jam[k]
                    no_u = k == 1 or jam[k - 1]
                    m, o = _instant(P, has_F, indptr, indices, weights, sigma, R, range_, 0, N, no_u, jam_k, th,
                                    x, p, q, xh, xt, p, q, u, z_row, ovf_row, 0, False)
                    max_index = max(max_index, m)
                    overflow_count += o
                    th = (g2 if jam_k else g1) * th
                    if not (tiny <= th <= huge):
                        th = tiny if th < tiny else huge
                    theta_min = min(theta_min, th)
                    theta_max = max(theta_max, th)
                df = _disagreement(x[(S - 1) & 1])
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


def run_batch(problem, masks, parallel=False):
    """Summaries of many shared-mode runs of one scenario, one per row of ``masks``.

    Parameters
    ----------
    problem : qcdos.Scenario or the result of :func:`prepare`
    masks : ndarray of bool, shape (runs, steps+1)
    parallel : bool
        ``prange`` over chunks of runs, one per thread.

    Returns
    -------
    dict of ndarray, keys :data:`BATCH_FIELDS`.
    """
    p = _as_problem(problem)
    masks = np.ascontiguousarray(masks, np.bool_)
    out = np.empty((masks.shape[0], len(BATCH_FIELDS)))
    (_parallel_batch if parallel else _serial_batch)(**p, masks=masks, out=out)
    res = {name: out[:, c] for c, name in enumerate(BATCH_FIELDS)}
    res["max_index"] = res["max_index"].astype(np.int64)
    res["overflow_count"] = res["overflow_count"].astype(np.int64)
    return res
