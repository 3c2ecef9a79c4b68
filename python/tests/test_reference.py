"""Tests of the NumPy reference model (qcdos.reference), the oracle.

The model is checked against hand arithmetic, against the paper's structural
facts (observer error independent of quantization, zooming under DoS,
consensus of the general example) and against a deliberately naive
per-agent/per-neighbour Python-loop implementation written below from the
equations, independently of the vectorised code.
"""

from __future__ import annotations

import ast
import math
import pathlib
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from qcdos.errors import ConfigError
from qcdos.reference import quantizer_index, simulate_reference
from qcdos.scenario import Scenario

# The paper's general example (Section IV), graph: star with centre node 0,
# Laplacian spectrum {0, 1, 1, 4} (reproduces the printed rho(J) = 0.8146).
A_GEN = [[1.1162, 0.1109], [0.2218, 1.1162]]
B_GEN = [[0.1052, 0.0053], [0.0, 0.1052]]
C_GEN = [[1.0, 2.0]]
K_GEN = np.diag([4.2, 4.2])
F_GEN = [[0.2757], [0.2134]]
STAR4 = np.array([[3, -1, -1, -1],
                  [-1, 1, 0, 0],
                  [-1, 0, 1, 0],
                  [-1, 0, 0, 1]], dtype=float)


def general_example(x0=None, R=5, seed=1, **kw):
    """The paper's general example with theta0 = 2, sigma = 0.5 (our choices).

    x0 is drawn in [-1, 1] and centred (zero mean): with rho(A) = 1.27 the
    common mode x_bar(k) = A^k x_bar(0) grows while theta shrinks like
    0.85^k, and a float64 x of size ~1e15 cannot resolve theta*sigma ~ 1e-11
    any more (with a non-zero mean the quantizer overflows from round-off
    around k = 100). A zero mean keeps the common mode at round-off level.
    """
    if x0 is None:
        x0 = np.random.default_rng(seed).uniform(-1, 1, (4, 2))
        x0 = x0 - x0.mean(axis=0)
    params = dict(A=A_GEN, B=B_GEN, C=C_GEN, K=K_GEN, F=F_GEN, laplacian=STAR4, x0=x0,
                  gamma1=0.85, gamma2=1.4, theta0=2.0, sigma=0.5, R=R)
    params.update(kw)
    return Scenario(**params)


# ---------------------------------------------------------------------------
# A naive implementation: loops over agents, components and neighbours, plain
# scalars, neighbours taken from the dense Laplacian (not adjacency_lists).
# ---------------------------------------------------------------------------

def naive_index(chi, R, sigma):
    """Quantizer index by linear search over the intervals of eq. (quantizer)."""
    negative = math.copysign(1.0, float(chi)) < 0
    a = abs(chi)
    if a < sigma:
        m = 0
    else:  # also NaN: every comparison below fails and m stays R
        m = R
        for mm in range(1, R + 1):
            if a < type(sigma)(2 * mm + 1) * sigma:
                m = mm
                break
    overflow = not (a <= type(sigma)(2 * R + 1) * sigma)
    return (-m if negative else m), overflow


def naive_simulate(sc: Scenario, jammed, dt=np.float64):
    """Per-agent, per-neighbour loops; every scalar is of type ``dt``."""
    def mat(M):
        return [[dt(v) for v in row] for row in np.asarray(M)]

    def mv(M, v):  # sequential over columns, products rounded before adding
        out = []
        for row in M:
            s = row[0] * v[0]
            for c in range(1, len(v)):
                s = s + row[c] * v[c]
            out.append(s)
        return out

    A, B, C, K = mat(sc.A), mat(sc.B), mat(sc.C), mat(sc.K)
    F = None if sc.F is None else mat(sc.F)
    L = sc.laplacian.toarray() if sp.issparse(sc.laplacian) else np.asarray(sc.laplacian)
    N, n, w = sc.N, sc.n, sc.w
    nbrs = [[(j, dt(-L[i, j])) for j in range(N) if j != i and L[i, j] != 0] for i in range(N)]
    g1, g2, sigma = dt(sc.gamma1), dt(sc.gamma2), dt(sc.sigma)
    tiny = dt(np.finfo(dt).tiny)
    # the firmware's upper clamp, written out here (not qcdos.scenario.theta_upper_clamp)
    cap = min(dt(np.finfo(dt).max) / dt(2 * sc.R + 1) / (dt(2) * sigma), dt(1) / tiny)
    huge = dt(cap)
    steps = len(jammed) - 1

    x = [[dt(v) for v in row] for row in sc.x0]
    xh = [list(r) for r in x] if F is None else [[dt(0)] * n for _ in range(N)]
    xt = [[dt(0)] * n for _ in range(N)]
    u = [[dt(0)] * w for _ in range(N)]
    th = dt(sc.theta0)
    hist = {"x": [x], "xhat": [xh], "xtilde": [xt], "u": [u], "theta": [th],
            "z": [[[0] * n for _ in range(N)]], "overflow": [[False] * N]}
    for k in range(1, steps + 1):
        xn, xhn, xtn, zs, ovs = [], [], [], [], []
        for i in range(N):
            Bu = mv(B, u[i])
            Ax = mv(A, x[i])
            xi = [Ax[r] + Bu[r] for r in range(n)]
            if F is None:
                xhi = list(xi)
            else:
                y, yh = mv(C, x[i]), mv(C, xh[i])
                Fe = mv(F, [y[r] - yh[r] for r in range(len(y))])
                Axh = mv(A, xh[i])
                xhi = [(Axh[r] + Bu[r]) + Fe[r] for r in range(n)]
            Axt = mv(A, xt[i])
            zi, ovi = [], False
            for r in range(n):
                zr, o = naive_index((xhi[r] - Axt[r]) / th, sc.R, sigma)
                zi.append(zr)
                ovi = ovi or o
            if jammed[k]:
                xti = Axt
            else:
                stp = th * (dt(2) * sigma)
                xti = [Axt[r] + stp * dt(zi[r]) for r in range(n)]
            xn.append(xi), xhn.append(xhi), xtn.append(xti), zs.append(zi), ovs.append(ovi)
        th = (g2 if jammed[k] else g1) * th
        th = min(max(th, tiny), huge)
        un = []
        for i in range(N):
            if jammed[k]:
                un.append([dt(0)] * w)
                continue
            c = [dt(0)] * n
            for j, a in nbrs[i]:
                for r in range(n):
                    c[r] = c[r] + a * (xtn[j][r] - xtn[i][r])
            un.append(mv(K, c))
        x, xh, xt, u = xn, xhn, xtn, un
        for key, val in (("x", x), ("xhat", xh), ("xtilde", xt), ("u", u), ("theta", th), ("z", zs),
                         ("overflow", ovs)):
            hist[key].append(val)
    return {k: np.array(v) for k, v in hist.items()}


def random_scenario(rng, N, n, observer, hub=False):
    w = int(rng.integers(1, 3))
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.9, 1.2) / max(abs(np.linalg.eigvals(A)))  # rho(A) around 1
    B = rng.normal(size=(n, w))
    K = 0.3 * rng.normal(size=(w, n)) / N
    if observer:
        v = int(rng.integers(1, 3))
        C = rng.normal(size=(v, n))
        F = 0.3 * rng.normal(size=(n, v))
    else:
        C, F = np.eye(n), None
    if hub:  # a star: the centre has more neighbours than the slot loop takes
        adj = np.zeros((N, N))
        adj[0, 1:] = adj[1:, 0] = rng.uniform(0.5, 2.0, N - 1)
    else:  # a random spanning tree plus random extra edges, random weights
        adj = np.zeros((N, N))
        for i in range(1, N):
            j = int(rng.integers(0, i))
            adj[i, j] = adj[j, i] = rng.uniform(0.2, 2.0)
        for _ in range(N):
            i, j = rng.integers(0, N, 2)
            if i != j:
                adj[i, j] = adj[j, i] = rng.uniform(0.2, 2.0)
    lap = np.diag(adj.sum(axis=1)) - adj
    if rng.random() < 0.5:
        lap = sp.csr_matrix(lap)
    return Scenario(A=A, B=B, C=C, K=K, F=F, laplacian=lap, x0=rng.uniform(-2, 2, (N, n)),
                    gamma1=rng.uniform(0.5, 0.95), gamma2=rng.uniform(1.0, 1.6),
                    theta0=rng.uniform(0.5, 3.0), sigma=rng.uniform(0.05, 1.0), R=int(rng.integers(1, 12)))


def assert_trace_matches_naive(trace, ref, dtype):
    np.testing.assert_array_equal(trace.z, ref["z"].astype(np.int32))
    np.testing.assert_array_equal(trace.overflow, ref["overflow"])
    for name in ("x", "xhat", "xtilde", "u", "theta"):
        got = getattr(trace, name)
        assert got.dtype == dtype, name
        want = ref[name].astype(dtype)
        # Same operations in the same order: bit-identical, which is stronger
        # than the 1e-12 relative agreement asked of the firmware.
        np.testing.assert_array_equal(got, want, err_msg=name)


# ---------------------------------------------------------------------------
# Quantizer
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("sigma", [0.5, 0.1, 0.3, 1e-3, 7.0])
def test_quantizer_boundaries(dtype, sigma):
    R = 5
    s = dtype(sigma)
    for m in range(1, R + 1):
        lo = dtype(2 * m - 1) * s  # threshold exactly as eq. (quantizer) writes it
        below = np.nextafter(lo, dtype(0))
        vals = np.array([lo, below, -lo, -below], dtype=dtype)
        np.testing.assert_array_equal(quantizer_index(vals, R, sigma), [m, m - 1, -m, -(m - 1)])
        hi = dtype(2 * m + 1) * s
        if m < R:  # (2m+1)sigma is the lower threshold of m+1
            assert quantizer_index(np.array([hi, np.nextafter(hi, dtype(0))], dtype=dtype), R, sigma).tolist() \
                == [m + 1, m]
    top = dtype(2 * R + 1) * s
    vals = np.array([top, np.nextafter(top, dtype(0)), np.nextafter(top, dtype(np.inf)), -top], dtype=dtype)
    np.testing.assert_array_equal(quantizer_index(vals, R, sigma), [R, R, R, -R])
    # +-sigma: first step; just below sigma and 0: dead zone
    vals = np.array([s, -s, np.nextafter(s, dtype(0)), 0.0], dtype=dtype)
    np.testing.assert_array_equal(quantizer_index(vals, R, sigma), [1, -1, 0, 0])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_quantizer_special_values(dtype):
    R, sigma = 5, 0.5
    big = np.finfo(dtype).max
    vals = np.array([0.0, -0.0, np.nan, np.copysign(np.nan, -1.0), np.inf, -np.inf, big, -big,
                     np.finfo(dtype).smallest_subnormal, -np.finfo(dtype).smallest_subnormal], dtype=dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow/invalid-cast warnings either
        z = quantizer_index(vals, R, sigma)
    assert z.dtype == np.int32
    np.testing.assert_array_equal(z, [0, 0, R, -R, R, -R, R, -R, 0, 0])


def test_quantizer_huge_values_small_sigma():
    # |chi|/sigma overflows to Inf: still saturates, no warning, no bad cast
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        z = quantizer_index([1e308, -1e308, 1.7e308], 3, 1e-3)
    np.testing.assert_array_equal(z, [3, -3, 3])


def test_quantizer_shapes_scalars_and_float32_top_range():
    z = quantizer_index(np.arange(-6.0, 7.0).reshape(13, 1), 2, 0.5)
    assert z.shape == (13, 1)
    # -6..6 with sigma 0.5: |chi| in [1.5, 2.5) -> 2, >= 2.5 -> 2 (R = 2)
    np.testing.assert_array_equal(z.ravel(), [-2] * 5 + [-1, 0, 1] + [2] * 5)
    assert quantizer_index(1.5, 5, 0.5) == 2 and isinstance(quantizer_index(1.5, 5, 0.5), np.int32)
    assert quantizer_index(-0.0, 5, 0.5) == 0
    # Largest R: thresholds up to 2^24 - 1 are exact in float32
    R = (1 << 23) - 1
    top = np.float32(2 * R - 1)  # lower threshold of m = R with sigma = 1
    assert quantizer_index(np.array([top, np.nextafter(top, np.float32(0))]), R, 1.0).tolist() == [R, R - 1]


def test_quantizer_matches_naive_on_random_values():
    rng = np.random.default_rng(7)
    for R, sigma in [(1, 0.5), (4, 0.1), (19, 0.37), (100, 1e-3)]:
        chi = rng.uniform(-1.2, 1.2, 4000) * (2 * R + 1) * sigma
        # add exact thresholds, where rounding of chi/sigma matters most
        chi = np.concatenate([chi, [(2 * m - 1) * sigma for m in range(1, R + 1)]])
        want = [naive_index(float(c), R, sigma)[0] for c in chi]
        np.testing.assert_array_equal(quantizer_index(chi, R, sigma), want)


@pytest.mark.parametrize("R", [0, -1, 1 << 23, 1.5, True, "3"])
def test_quantizer_rejects_bad_R(R):
    with pytest.raises(ConfigError) as err:
        quantizer_index([0.0], R, 0.5)
    assert err.value.field == "R"


@pytest.mark.parametrize("sigma", [0.0, -1.0, np.nan, np.inf, "0.5", 1e300])
def test_quantizer_rejects_bad_sigma(sigma):
    chi = np.zeros(2, np.float32) if sigma == 1e300 else [0.0]  # 1e300 overflows float32
    with pytest.raises(ConfigError) as err:
        quantizer_index(chi, 3, sigma)
    assert err.value.field == "sigma"


# ---------------------------------------------------------------------------
# Hand-computed example
# ---------------------------------------------------------------------------

def test_two_agent_scalar_by_hand():
    """A = 1.25, B = 1, K = 0.25, state measured (x^ = x), one edge a_12 = 1,
    x0 = (3, -1), gamma1 = 0.5, gamma2 = 2, theta0 = 1, sigma = 0.5, R = 3
    (range (2R+1) sigma = 3.5), DoS at k = 2. All numbers are dyadic, so every
    value below is exact in binary floating point.

    k=1 (ok): x = 1.25*(3, -1) + 0 = (3.75, -1.25); x^ = x; A x~ = 0
        chi = (3.75, -1.25)/1: z = (3, -1) (3.75 >= 3.5 saturates: overflow
        for agent 1; 1.25 in [0.5, 1.5) -> 1); step = 1*(2*0.5) = 1
        x~ = (3, -1); theta = 0.5*1 = 0.5
        u_1 = 0.25*(1*(-1 - 3)) = -1, u_2 = 0.25*(1*(3 - (-1))) = 1
    k=2 (DoS): x = (1.25*3.75 - 1, 1.25*(-1.25) + 1) = (3.6875, -0.5625)
        A x~ = (3.75, -1.25); chi = ((3.6875-3.75)/0.5, (-0.5625+1.25)/0.5)
        = (-0.125, 1.375): z = (0, 1) (computed, never delivered)
        x~ = A x~ = (3.75, -1.25); theta = 2*0.5 = 1; u = 0
    k=3 (ok): x = 1.25*(3.6875, -0.5625) = (4.609375, -0.703125)
        A x~ = (4.6875, -1.5625); chi = (-0.078125, 0.859375): z = (0, 1)
        step = 1*1 = 1; x~ = (4.6875, -0.5625); theta = 0.5
        u_1 = 0.25*(-0.5625 - 4.6875) = -1.3125, u_2 = 1.3125
    k=4 (ok): x = (1.25*4.609375 - 1.3125, 1.25*(-0.703125) + 1.3125)
        = (4.44921875, 0.43359375); A x~ = (5.859375, -0.703125)
        chi = (-1.41015625/0.5, 1.13671875/0.5) = (-2.8203125, 2.2734375)
        z = (-3, 2) (2.82 in [2.5, 3.5), not overflowed; 2.27 in [1.5, 2.5))
        step = 0.5*1 = 0.5; x~ = (5.859375 - 1.5, -0.703125 + 1) = (4.359375, 0.296875)
        theta = 0.25; u_1 = 0.25*(0.296875 - 4.359375) = -1.015625, u_2 = 1.015625
    """
    sc = Scenario(A=1.25, B=1.0, C=1.0, K=0.25, laplacian=[[1, -1], [-1, 1]], x0=[3.0, -1.0],
                  gamma1=0.5, gamma2=2.0, theta0=1.0, sigma=0.5, R=3)
    t = simulate_reference(sc, [False, False, True, False, False])
    np.testing.assert_array_equal(t.x[:, :, 0], [[3, -1], [3.75, -1.25], [3.6875, -0.5625],
                                                 [4.609375, -0.703125], [4.44921875, 0.43359375]])
    np.testing.assert_array_equal(t.xhat, t.x)
    np.testing.assert_array_equal(t.xtilde[:, :, 0], [[0, 0], [3, -1], [3.75, -1.25], [4.6875, -0.5625],
                                                      [4.359375, 0.296875]])
    np.testing.assert_array_equal(t.z[:, :, 0], [[0, 0], [3, -1], [0, 1], [0, 1], [-3, 2]])
    np.testing.assert_array_equal(t.u[:, :, 0], [[0, 0], [-1, 1], [0, 0], [-1.3125, 1.3125],
                                                 [-1.015625, 1.015625]])
    np.testing.assert_array_equal(t.theta, [1, 0.5, 1, 0.5, 0.25])
    np.testing.assert_array_equal(t.overflow, [[False, False], [True, False], [False, False],
                                               [False, False], [False, False]])
    np.testing.assert_array_equal(t.jammed, [False, False, True, False, False])
    assert t.z.dtype == np.int32 and t.x.shape == (5, 2, 1) and t.u.shape == (5, 2, 1)
    assert (t.backend, t.mode, t.delta_t) == ("reference", "reference", 0.1)
    assert t.meta["zoom_guard"] is None


def test_observer_initial_values():
    sc = general_example()
    t = simulate_reference(sc, np.zeros(3, bool))
    np.testing.assert_array_equal(t.x[0], sc.x0)
    np.testing.assert_array_equal(t.xhat[0], 0)  # x^(0) = 0 with an observer
    np.testing.assert_array_equal(t.xtilde[0], 0)
    np.testing.assert_array_equal(t.u[0], 0)
    assert t.theta[0] == 2.0 and not t.overflow[0].any() and not t.z[0].any()
    # x^(1) = A*0 + B*0 + F (C x0 - 0) (written out for agent 0)
    F, C = np.array(F_GEN), np.array(C_GEN)
    y0 = C[0, 0] * sc.x0[0, 0] + C[0, 1] * sc.x0[0, 1]
    np.testing.assert_allclose(t.xhat[1, 0], F[:, 0] * y0, rtol=1e-15)


# ---------------------------------------------------------------------------
# The paper's general example
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("R", [5, 1000])
def test_general_example_reaches_consensus_without_dos(R):
    t = simulate_reference(general_example(R=R), np.zeros(151, bool))
    d = t.disagreement()
    assert not t.overflow.any()
    assert np.all(np.isfinite(t.x))
    assert d[150] < 1e-6 * d[0]  # observed: 0.76 -> 5e-11
    assert d[100] < 1e-4 * d[0]
    assert np.abs(t.z).max() <= R
    np.testing.assert_allclose(t.theta, 2.0 * 0.85 ** np.arange(151), rtol=1e-13)
    assert not t.resolution_lost.any()


def test_jammed_stretch_zooms_out_and_cuts_input():
    jam = np.zeros(151, bool)
    jam[20:30] = True
    sc = general_example(R=1000)
    t = simulate_reference(sc, jam)
    A = np.array(A_GEN)
    for k in range(20, 30):
        assert t.theta[k] == np.float64(1.4) * t.theta[k - 1]  # exactly gamma2 * theta(k-1)
        np.testing.assert_array_equal(t.u[k], 0)
        np.testing.assert_allclose(t.xtilde[k], t.xtilde[k - 1] @ A.T, rtol=1e-14)  # open-loop decoders
    for k in list(range(1, 20)) + list(range(30, 151)):
        assert t.theta[k] == np.float64(0.85) * t.theta[k - 1]
    assert np.abs(t.u[19]).max() > 0 and np.abs(t.u[30]).max() > 0
    # theta(29) = theta0 * 0.85^19 * 1.4^10
    np.testing.assert_allclose(t.theta[29], 2.0 * 0.85 ** 19 * 1.4 ** 10, rtol=1e-13)
    d = t.disagreement()
    assert d[29] > d[19]  # open loop: disagreement grows under DoS
    assert d[150] < 1e-6 * d[29]  # and consensus recovers afterwards
    assert not t.overflow.any()


def test_observer_error_is_independent_of_quantization():
    """e_o(k) = x - x^ obeys e_o(k) = (A - FC) e_o(k-1) whatever the quantizer
    and the DoS do. Tolerances are relative to the magnitude of x and x^:
    e_o is their difference, so its round-off is relative to them."""
    A, F, C = np.array(A_GEN), np.array(F_GEN), np.array(C_GEN)
    Ao = A - F @ C
    jam = np.zeros(81, bool)
    jam[10:18] = True
    runs = [simulate_reference(general_example(R=5), jam),
            simulate_reference(general_example(R=1000, sigma=0.01, theta0=0.3), np.zeros(81, bool))]
    for t in runs:
        e = t.x - t.xhat
        for k in range(1, 81):
            scale = max(np.abs(t.x[k]).max(), np.abs(t.xhat[k]).max(), 1e-300)
            assert np.abs(e[k] - e[k - 1] @ Ao.T).max() <= 1e-9 * scale
        # closed form e_o(k) = (A - FC)^k x0 (x^(0) = 0)
        Ak = np.linalg.matrix_power(Ao, 40)
        assert np.abs(e[40] - t.x[0] @ Ak.T).max() <= 1e-9 * np.abs(t.x[:41]).max()
    e0, e1 = (r.x - r.xhat for r in runs)
    scale = max(np.abs(runs[0].x).max(), np.abs(runs[1].x).max())
    assert np.abs(e0 - e1).max() <= 1e-9 * scale  # same e_o, different quantization and DoS
    assert not np.array_equal(runs[0].z, runs[1].z)


# ---------------------------------------------------------------------------
# Cross-check against the naive loops
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(12))
def test_matches_naive_loops_on_random_scenarios(seed):
    rng = np.random.default_rng(1000 + seed)
    N, n = int(rng.integers(2, 8)), int(rng.integers(1, 4))
    sc = random_scenario(rng, N, n, observer=bool(seed % 3))
    steps = 30
    jam = rng.random(steps + 1) < 0.3
    jam[0] = False
    t = simulate_reference(sc, jam)
    ref = naive_simulate(sc, jam)
    assert_trace_matches_naive(t, ref, np.float64)
    assert t.z.any()  # the quantizer was actually exercised


@pytest.mark.parametrize("seed", range(3))
def test_matches_naive_loops_in_float32(seed):
    rng = np.random.default_rng(2000 + seed)
    sc = random_scenario(rng, int(rng.integers(2, 7)), int(rng.integers(1, 4)), observer=seed != 1)
    jam = rng.random(26) < 0.3
    jam[0] = False
    t = simulate_reference(sc, jam, dtype=np.float32)
    assert_trace_matches_naive(t, naive_simulate(sc, jam, dt=np.float32), np.float32)


def test_hub_agent_matches_naive_loops():
    # centre of a 45-agent star has 44 neighbours: summed by np.add.accumulate
    rng = np.random.default_rng(3)
    sc = random_scenario(rng, 45, 2, observer=True, hub=True)
    jam = np.zeros(16, bool)
    jam[5:8] = True
    assert_trace_matches_naive(simulate_reference(sc, jam), naive_simulate(sc, jam), np.float64)


# ---------------------------------------------------------------------------
# float32, zoom guard, DoS schedule objects, larger networks
# ---------------------------------------------------------------------------

def test_float32_path_general_example():
    sc = general_example()
    t32 = simulate_reference(sc, np.zeros(46, bool), dtype=np.float32)
    t64 = simulate_reference(sc, np.zeros(46, bool))
    for name in ("x", "xhat", "xtilde", "u", "theta"):
        assert getattr(t32, name).dtype == np.float32, name
    assert t32.meta["dtype"] == "float32" and t64.meta["dtype"] == "float64"
    # theta is a float32 product chain: gamma1 rounded to float32 first
    th = np.float32(2.0)
    for k in range(1, 41):
        th = np.float32(0.85) * th
        assert t32.theta[k] == th
    # early on both precisions follow the same trajectory: the same indices
    # (observed: identical up to k = 29) and states within float32 round-off
    # amplified by rho(A) = 1.27 per instant (observed 3e-5 at k = 15)
    np.testing.assert_array_equal(t32.z[:26], t64.z[:26])
    np.testing.assert_allclose(t32.x[:16], t64.x[:16], rtol=0, atol=1e-4)
    # float32 still converges for a while (observed d(45) = 8e-4 d(0)); it
    # overflows R = 5 first at k = 47 (float64 never does within 150 instants)
    assert t32.disagreement()[45] < 1e-2 * t32.disagreement()[0]
    assert not t32.overflow[:41].any()


def test_zoom_guard_underflow_and_overflow():
    base = dict(A=1.0, B=1.0, C=1.0, K=0.1, laplacian=[[1, -1], [-1, 1]], x0=[1.0, -1.0],
                theta0=1.0, sigma=0.5, R=3)
    # float32: theta = 1e-3^k reaches tiny = 1.18e-38 at k = 13 (1e-39 < tiny)
    t = simulate_reference(Scenario(gamma1=1e-3, gamma2=1.1, **base), np.zeros(16, bool), dtype=np.float32)
    tiny = np.finfo(np.float32).tiny
    assert t.meta["zoom_guard"] == 13
    assert t.theta[12] > tiny and t.theta[13] == tiny and t.theta[15] == tiny
    # float64 under permanent DoS with gamma2 = 1e10: 1e310 exceeds the upper
    # clamp max / (2R+1) / (2 sigma) = 1.797e308 / 7 = 2.57e307 (< 1/tiny) at k = 31
    jam = np.ones(36, bool)
    jam[0] = False
    t = simulate_reference(Scenario(gamma1=0.5, gamma2=1e10, **base), jam)
    huge = np.finfo(np.float64).max / 7.0 / 1.0
    assert huge < 1.0 / np.finfo(np.float64).tiny
    assert t.meta["zoom_guard"] == 31
    assert t.theta[30] == pytest.approx(1e300) and t.theta[31] == huge and t.theta[35] == huge
    assert np.all(np.isfinite(t.theta))


class _FakeSchedule:
    """Stands in for a DoS schedule: anything with .jammed(steps, delta_t)."""

    def __init__(self):
        self.calls = []

    def jammed(self, steps, delta_t):
        self.calls.append((steps, delta_t))
        out = np.zeros(steps + 1, bool)
        out[3:6] = True
        return out


def test_accepts_schedule_objects():
    sc = general_example(delta_t=0.2)
    sched = _FakeSchedule()
    t = simulate_reference(sc, sched, steps=12)
    assert sched.calls == [(12, 0.2)]
    np.testing.assert_array_equal(t.jammed, sched.jammed(12, 0.2))
    assert t.equals(simulate_reference(sc, sched.jammed(12, 0.2)))
    assert t.delta_t == 0.2
    with pytest.raises(ConfigError) as err:
        simulate_reference(sc, sched)  # steps missing
    assert err.value.field == "steps"


def test_steps_argument_and_zero_steps():
    sc = general_example()
    t = simulate_reference(sc, np.zeros(8, bool), steps=7)
    assert t.steps == 7 and t.x.shape == (8, 4, 2)
    t0 = simulate_reference(sc, [False])
    assert t0.steps == 0
    np.testing.assert_array_equal(t0.x[0], sc.x0)


def test_large_sparse_ring_runs_and_matches_small_slice():
    # 5000 agents on a ring (degree 2) with a sparse Laplacian: no dense N x N
    N = 5000
    i = np.arange(N)
    adj = sp.coo_matrix((np.ones(N), (i, (i + 1) % N)), shape=(N, N)).tocsr()
    adj = adj + adj.T
    lap = sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj
    x0 = np.random.default_rng(5).uniform(-1, 1, (N, 2))
    sc = Scenario(A=A_GEN, B=B_GEN, C=C_GEN, K=0.1 * K_GEN, F=F_GEN, laplacian=sp.csr_matrix(lap), x0=x0,
                  gamma1=0.85, gamma2=1.4, theta0=2.0, sigma=0.5, R=5)
    jam = np.zeros(21, bool)
    jam[8:10] = True
    t = simulate_reference(sc, jam)
    assert t.x.shape == (21, N, 2) and np.all(np.isfinite(t.x))
    # agent 7 recomputed by hand from its two neighbours' decoded values
    A, K = np.array(A_GEN), 0.1 * K_GEN
    k = 12
    c = (t.xtilde[k, 6] - t.xtilde[k, 7]) + (t.xtilde[k, 8] - t.xtilde[k, 7])
    np.testing.assert_allclose(t.u[k, 7], K @ c, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(t.x[k + 1, 7], A @ t.x[k, 7] + np.array(B_GEN) @ t.u[k, 7], rtol=1e-12)


# ---------------------------------------------------------------------------
# Input validation and independence from the compiled core
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("jammed, steps", [
    (np.zeros(5, bool), 5),  # length steps+1 = 6 expected
    (np.zeros(5, int), None),  # not boolean
    (np.array([True, False, False]), None),  # jammed[0] set
    (np.zeros((3, 2), bool), None),  # not 1-D
    (np.zeros(0, bool), None),  # no instant k = 0
    ([0, 1, 0], None),  # ints are not booleans
])
def test_rejects_bad_jammed(jammed, steps):
    with pytest.raises(ConfigError) as err:
        simulate_reference(general_example(), jammed, steps=steps)
    assert err.value.field == "jammed"


@pytest.mark.parametrize("steps", [-1, 1.5, True, "3"])
def test_rejects_bad_steps(steps):
    with pytest.raises(ConfigError) as err:
        simulate_reference(general_example(), np.zeros(4, bool), steps=steps)
    assert err.value.field == "steps"


@pytest.mark.parametrize("dtype", [np.int32, np.float16, "complex128", "not-a-dtype"])
def test_rejects_bad_dtype(dtype):
    with pytest.raises(ConfigError) as err:
        simulate_reference(general_example(), np.zeros(4, bool), dtype=dtype)
    assert err.value.field == "dtype"


def test_rejects_non_scenario_and_unrepresentable_theta0():
    with pytest.raises(ConfigError) as err:
        simulate_reference({"A": 1}, np.zeros(4, bool))
    assert err.value.field == "scenario"
    with pytest.raises(ConfigError) as err:
        simulate_reference(general_example(theta0=1e-40), np.zeros(4, bool), dtype=np.float32)
    assert err.value.field == "theta0"
    # the same theta0 is fine in float64
    assert simulate_reference(general_example(theta0=1e-40), np.zeros(4, bool)).theta[0] == 1e-40


def test_caller_array_is_not_aliased():
    jam = np.zeros(6, bool)
    t = simulate_reference(general_example(), jam)
    jam[2] = True
    assert not t.jammed[2]


@pytest.mark.parametrize("module, allowed", [
    ("reference.py", {"__future__", "numbers", "numpy", ".errors", ".loss", ".reference_common", ".scenario",
                      ".trace"}),
    ("reference_common.py", {"__future__", "numbers", "numpy", ".errors"}),  # the quantizer, products
    ("loss.py", {"__future__", "numbers", "numpy", "._util", ".errors", ".loss_models", ".scenario"}),  # its drops
    ("loss_models.py", {"__future__", "abc", "numbers", "numpy", "._util", ".errors", ".scenario"}),  # the loss models
])
def test_reference_never_imports_the_compiled_core(module, allowed):
    src = pathlib.Path(__file__).parents[1] / "qcdos" / module
    tree = ast.parse(src.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            imported.add("." * node.level + (node.module or ""))
    assert imported <= allowed, imported
    assert "_core" not in src.read_text().replace("qcdos._core", "")
