"""Tests of the C++ network simulator and qcdos.simulate.simulate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from qcdos import _core
from qcdos.design import laplacian_eigenvalues, observer_gain, spectral_radius
from qcdos.dos import DosSchedule, periodic, random_schedule
from qcdos.errors import ConfigError
from qcdos.reference import simulate_reference
from qcdos.scenario import Scenario
from qcdos.loss import IidLoss, ReceiverDown
from qcdos.simulate import core_supports_drops, simulate

# ----------------------------------------------------------------- scenarios

A_PAPER = np.array([[1.1162, 0.1109], [0.2218, 1.1162]])
B_PAPER = np.array([[0.1052, 0.0053], [0.0, 0.1052]])
C_PAPER = np.array([[1.0, 2.0]])
F_PAPER = np.array([[0.2757], [0.2134]])
K_PAPER = np.diag([4.2, 4.2])
#: Star graph: Laplacian spectrum {0, 1, 1, 4} reproduces the paper's numbers (docs/reproduce.md).
STAR4 = np.array([[3, -1, -1, -1], [-1, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]], float)
X0_PAPER = np.array([[1.0, -2.0], [-1.5, 0.5], [2.0, 1.0], [-0.5, -1.0]])


def paper_general(**kw) -> Scenario:
    """Section IV general example; theta0 = 2, sigma = 0.5 are our choices (not printed)."""
    args = dict(A=A_PAPER, B=B_PAPER, C=C_PAPER, K=K_PAPER, F=F_PAPER, laplacian=STAR4, x0=X0_PAPER,
                gamma1=0.85, gamma2=1.4, theta0=2.0, sigma=0.5, R=5, delta_t=0.1)
    args.update(kw)
    return Scenario(**args)


def paper_scalar(**kw) -> Scenario:
    """Section IV scalar example (state measured, F = None); R = 19."""
    args = dict(A=[[1.1]], B=[[1.0]], C=[[1.0]], K=[[0.44]], F=None, laplacian=STAR4,
                x0=[[1.0], [-2.0], [3.0], [0.5]], gamma1=0.67, gamma2=1.0962, theta0=4.0, sigma=0.5, R=19)
    args.update(kw)
    return Scenario(**args)


def random_laplacian(N: int, p: float, rng) -> np.ndarray:
    """Connected weighted graph: a random spanning tree plus Erdos-Renyi extra edges."""
    W = np.zeros((N, N))
    perm = rng.permutation(N)
    for a in range(1, N):
        i, j = perm[a], perm[rng.integers(a)]
        W[i, j] = W[j, i] = rng.uniform(0.5, 2.0)
    extra = np.triu(rng.random((N, N)) < p, 1) & (W == 0)
    W[extra] = rng.uniform(0.5, 2.0, extra.sum())
    W = np.triu(W, 1)
    W = W + W.T
    return np.diag(W.sum(axis=1)) - W


def random_network(N: int, n: int, w: int, v: int, seed: int, p: float = 0.08) -> Scenario:
    """A random graph with gains meeting the paper's assumptions (rho(J) < 1, rho(A - FC) < 1).

    A is upper triangular: 1.02 on the w controlled directions (unstable, as in
    the paper), 0.9 on the others; B = [I_w; 0] and K = kappa [I_w 0] with
    kappa = 2.04/(lambda_2 + lambda_N), so that rho(J) = max(1.02 zeta, 0.9)
    with zeta = (lambda_N - lambda_2)/(lambda_N + lambda_2).
    """
    rng = np.random.default_rng(seed)
    L = random_laplacian(N, p, rng)
    lam = laplacian_eigenvalues(L)[1:]
    A = np.diag([1.02] * w + [0.9] * (n - w)) + np.triu(rng.uniform(-0.02, 0.02, (n, n)), 1)
    B = np.eye(n)[:, :w]
    K = 2.04 / (lam[0] + lam[-1]) * np.eye(n)[:w, :]
    C = rng.uniform(0.5, 1.5, (v, n))
    F = observer_gain(A, C, 0.5)
    x0 = rng.uniform(-2, 2, (N, n))
    rho_J = max(spectral_radius(A - l * B @ K) for l in lam)
    assert rho_J < 1 and spectral_radius(A - F @ C) < 1
    # gamma1 > rho(J), gamma2 > rho(A) (Lemma 3); R generous so that no overflow occurs
    return Scenario(A=A, B=B, C=C, K=K, F=F, laplacian=L, x0=x0, gamma1=max((1 + rho_J) / 2, 0.9),
                    gamma2=1.05 * spectral_radius(A), theta0=4.0, sigma=0.5, R=30)


def dos_schedule(horizon: float = 10.0, seed: int = 0) -> DosSchedule:
    return random_schedule(horizon, 8, 0.19 * horizon, np.random.default_rng(seed))


# ----------------------------------------------------------------- faithful == shared

SCENARIOS = {
    # name: (scenario, DoS fraction, faithful kernel, shared kernel)
    "paper_general": (lambda: paper_general(), 0.19, "faithful<double,2,2,1,nb4>", "shared<double,2,2,1>"),
    "paper_scalar": (lambda: paper_scalar(), 0.19, "faithful<double,1,1,1,nb4>", "shared<double,1,1,1>"),
    "n2_w1_v1_N50": (lambda: random_network(50, 2, 1, 1, seed=3, p=0.15), 0.1, "faithful<double,2,1,1,nb16>",
                     "shared<double,2,1,1>"),
    "n3_w2_v2_N50": (lambda: random_network(50, 3, 2, 2, seed=4, p=0.15), 0.1, "faithful<double,X,X,X,nbX>",
                     "shared<double,X,X,X>"),
    "n2_w2_v1_N50_dense": (lambda: random_network(50, 2, 2, 1, seed=5, p=0.3), 0.1, "faithful<double,2,2,1,nbX>",
                           "shared<double,2,2,1>"),
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_faithful_equals_shared_bitwise(name):
    make, fraction, faithful_kernel, shared_kernel = SCENARIOS[name]
    sc = make()
    dos = random_schedule(30.0, 45, fraction * 30.0, np.random.default_rng(len(name)))
    f = simulate(sc, dos, 300, mode="faithful")
    s = simulate(sc, dos, 300, mode="shared")
    assert f.meta["kernel"] == faithful_kernel
    assert s.meta["kernel"] == shared_kernel
    assert f.jammed.sum() > 10  # the DoS is really on
    assert f.equals(s)  # every array, bit for bit
    for field in ("x", "xhat", "xtilde", "u", "theta", "z"):
        assert np.array_equal(getattr(f, field), getattr(s, field)), field
    assert f.z.dtype == np.int32 and f.x.dtype == np.float64
    # and the run is meaningful: consensus is approached (read before double
    # loses delta, see test_resolution_loss_detected_on_paper_example)
    k_end = 300 if f.meta["resolution_lost_from"] is None else f.meta["resolution_lost_from"] - 1
    assert k_end > 80
    assert not f.overflow[:k_end + 1].any()
    assert f.disagreement()[k_end] < 1e-2 * f.disagreement()[0]
    assert f.theta[k_end] < f.theta[0]


def _pair_kernel_agents(sizes, rng, gain):
    """A, B, C, K, F for the pair kernel's sizes (n, w, v): n = 1 measures the
    state (F = None), the others use a Luenberger observer; K = gain·[I 0]."""
    n, w, v = sizes
    A = np.diag([1.05] * w + [0.9] * (n - w)) + np.triu(rng.uniform(-0.05, 0.05, (n, n)), 1)
    measured = n == 1
    C = np.eye(n) if measured else rng.uniform(0.5, 1.5, (v, n))
    return dict(A=A, B=np.eye(n)[:, :w], C=C, K=gain * np.eye(n)[:w, :],
                F=None if measured else observer_gain(A, C, 0.5))


@pytest.mark.parametrize("unit_weights", [True, False])
@pytest.mark.parametrize("sizes", [(1, 1, 1), (2, 1, 1), (2, 2, 1)])
def test_shared_pair_kernel_edge_cases(sizes, unit_weights):
    """Shared mode runs two agents per SIMD register: odd N (a padding lane),
    unit weights (no multiplication), saturating quantizers, jammed instants and
    the measured-state observer must all match faithful mode bit for bit."""
    n, w, v = sizes
    N = 7
    rng = np.random.default_rng(n * 10 + w + unit_weights)
    W = np.zeros((N, N))
    for i in range(N):  # a ring with one chord
        W[i, (i + 1) % N] = W[(i + 1) % N, i] = 1.0 if unit_weights else rng.uniform(0.5, 2.0)
    W[0, 3] = W[3, 0] = 1.0 if unit_weights else 1.7
    L = np.diag(W.sum(axis=1)) - W
    # theta0 small against x0: the first instants saturate (overflow), then the zoom catches up
    sc = Scenario(**_pair_kernel_agents(sizes, rng, 0.3), laplacian=L, x0=rng.uniform(-20, 20, (N, n)), gamma1=0.9,
                  gamma2=1.3, theta0=0.5, sigma=0.5, R=3)
    mask = rng.random(121) < 0.25
    mask[0] = False
    f = simulate(sc, mask, 120, mode="faithful")
    s = simulate(sc, mask, 120, mode="shared")
    assert s.meta["kernel"] == f"shared<double,{n},{w},{v}>"
    assert f.overflow.any() and f.jammed.sum() > 10  # saturation and DoS really happen
    assert np.abs(f.z).max() == 3
    assert f.equals(s)
    for field in ("x", "xhat", "xtilde", "u", "z", "overflow"):
        assert np.array_equal(getattr(f, field), getattr(s, field)), field


@pytest.mark.parametrize("simd", ["auto", "baseline"])
@pytest.mark.parametrize("unit_weights", [True, False])
@pytest.mark.parametrize("sizes", [(1, 1, 1), (2, 1, 1), (2, 2, 1)])
def test_shared_regular_graphs_equal_faithful(sizes, unit_weights, simd, monkeypatch):
    """On graphs where every agent has 2, 3 or 4 neighbours shared mode's
    control loop has a compile-time trip count (unrolled); it must add the
    same terms in the same slot order as faithful mode's firmware."""
    import networkx as nx

    if simd == "baseline":
        monkeypatch.setenv("QCDOS_SIMD", "baseline")
    n, w, v = sizes
    for degree, offsets in ((2, [1]), (3, [1, 6]), (4, [1, 2]), (5, [1, 2, 6])):  # 5: the general loop
        N = 12
        G = nx.circulant_graph(N, offsets)
        assert all(d == degree for _, d in G.degree())
        rng = np.random.default_rng(100 * degree + 10 * n + w + unit_weights)
        for a, b in G.edges:
            G[a][b]["weight"] = 1.0 if unit_weights else float(rng.uniform(0.5, 2.0))
        L = nx.laplacian_matrix(G, weight="weight").toarray().astype(float)
        sc = Scenario(**_pair_kernel_agents(sizes, rng, 0.4 / degree), laplacian=L, x0=rng.uniform(-5, 5, (N, n)),
                      gamma1=0.9, gamma2=1.3, theta0=2.0, sigma=0.5, R=7)
        mask = rng.random(81) < 0.2
        mask[0] = False
        f = simulate(sc, mask, 80, mode="faithful")
        s = simulate(sc, mask, 80, mode="shared")
        assert s.meta["kernel"] == f"shared<double,{n},{w},{v}>"
        assert np.abs(s.u[1:]).max() > 0  # the control really acts
        assert f.equals(s), (degree, unit_weights)


@pytest.mark.parametrize("name", ["paper_general", "paper_scalar", "n2_w1_v1_N50"])
def test_shared_avx2_and_baseline_copies_agree(name, monkeypatch):
    """The fixed-size shared loops exist as an SSE2 (baseline) and an AVX2 copy,
    chosen at run time; QCDOS_SIMD=baseline forces the former. Same bits."""
    sc = SCENARIOS[name][0]()
    dos = random_schedule(30.0, 45, 0.15 * 30.0, np.random.default_rng(3))
    wide = simulate(sc, dos, 300, mode="shared")
    monkeypatch.setenv("QCDOS_SIMD", "baseline")
    base = simulate(sc, dos, 300, mode="shared")
    assert base.meta["simd"] == "sse2"
    if wide.meta["simd"] != "avx2":
        pytest.skip(f"this CPU runs the {wide.meta['simd']} copy only")
    assert wide.equals(base)
    assert simulate(sc, dos, 300, mode="faithful").equals(base)


def test_threads_give_the_same_trace():
    """Both modes split the agents' loops over threads (>= 512 agents each);
    the trace must not depend on the count. N odd: the last pair is padded."""
    sc = random_network(1537, 2, 2, 1, seed=11, p=0.004)
    dos = random_schedule(20.0, 20, 0.15 * 20.0, np.random.default_rng(5))
    one = simulate(sc, dos, 120, mode="shared", threads=1)
    assert one.meta["threads"] == 1
    for threads in (2, 3):
        many = simulate(sc, dos, 120, mode="shared", threads=threads)
        assert many.meta["threads"] == threads
        assert many.equals(one)
    assert simulate(sc, dos, 120, mode="shared", threads=64).meta["threads"] == 3  # N // 512
    faithful = simulate(sc, dos, 120, mode="faithful", threads=1)
    assert faithful.meta["threads"] == 1 and faithful.equals(one)
    for threads in (2, 3):
        for wire in ("indices", "bytes"):
            f = simulate(sc, dos, 120, mode="faithful", threads=threads, wire=wire)
            assert f.meta["threads"] == threads
            assert f.equals(faithful)
            assert not f.copy_mismatches.any()
    # lost packets (realised in Python, the same array for any thread count)
    if core_supports_drops():
        lossy = [simulate(sc, dos, 60, mode="faithful", link_loss=0.01, seed=4, threads=t) for t in (1, 2)]
        assert lossy[0].equals(lossy[1])
        assert lossy[0].partial_deliveries.any() and lossy[0].losses.any()
    for bad in (0, 2**31, 1.5, True):
        with pytest.raises(ConfigError, match="threads"):
            simulate(sc, dos, 5, mode="shared", threads=bad)


@pytest.mark.parametrize("case", ["general_double", "general_float32", "diverging_nan"])
def test_cpp_resolution_flags_equal_the_numpy_definition(case):
    """The C++ simulator hands Trace the per-instant max/min of x (computed on its
    threads); the flags must be those of qcdos.trace.resolution_lost(x) alone,
    including NaN and infinite states."""
    from qcdos.trace import resolution_lost

    if case == "diverging_nan":
        sc = dataclasses.replace(paper_scalar(), A=np.array([[1e30]]), x0=np.array([[1.0], [2.0], [-3.0], [0.5]]))
        runs = [simulate(sc, None, 40, mode=m) for m in ("faithful", "shared")]
        assert np.isnan(runs[0].x).any() and np.isinf(runs[0].x).any()
    else:
        dtype = np.float32 if case == "general_float32" else np.float64
        runs = [simulate(paper_general(), None, 400, mode=m, dtype=dtype) for m in ("faithful", "shared")]
    for t in runs:
        assert t.resolution_lost.any() and not t.resolution_lost.all()
        assert np.array_equal(t.resolution_lost, resolution_lost(t.x))


def test_large_trace_on_threads_equals_one_thread():
    """A trace over 64 MiB is first touched by all threads (qcdos::host::prefault)
    before the run; the kernels still write every element, so the traces of 1
    and 2 threads agree in both modes."""
    N, steps = 8000, 120  # 8000 * 121 * 73 bytes: 70 MB
    ring = sp.diags([np.ones(N - 1), np.ones(N - 1)], [-1, 1], format="lil")
    ring[0, N - 1] = ring[N - 1, 0] = 1.0
    ring[0, N // 2] = ring[N // 2, 0] = 1.0
    L = sp.csr_matrix(sp.diags(np.asarray(ring.sum(axis=1)).ravel()) - ring)
    base = paper_general()
    sc = dataclasses.replace(base, laplacian=L, x0=np.random.default_rng(2).uniform(-1, 1, (N, 2)))
    dos = np.zeros(steps + 1, bool)
    dos[10:14] = True
    for mode in ("shared", "faithful"):
        one = simulate(sc, dos, steps, mode=mode, threads=1)
        two = simulate(sc, dos, steps, mode=mode, threads=2)
        assert two.meta["threads"] == 2
        assert one.equals(two), mode


def test_faithful_matches_reference_on_paper_example():
    sc = paper_general()
    dos = dos_schedule(10.0, seed=7)
    f = simulate(sc, dos, 100)
    r = simulate(sc, dos, 100, backend="reference")
    assert r.backend == "reference" and f.backend == "cpp"
    assert np.array_equal(f.z, r.z)
    assert np.array_equal(f.jammed, r.jammed)
    # Same operations in the same order: bitwise equal on this example.
    for field in ("x", "xhat", "xtilde", "u", "theta"):
        assert np.array_equal(getattr(f, field), getattr(r, field)), field


def test_fixed_size_and_runtime_size_kernels_agree():
    for sc in (paper_general(), paper_scalar(), random_network(20, 2, 1, 1, seed=9)):
        dos = dos_schedule(10.0, seed=2)
        a = simulate(sc, dos, 100)
        b = simulate(sc, dos, 100, storage="dynamic")
        assert "X,X,X" not in a.meta["kernel"] and "X,X,X" in b.meta["kernel"]
        assert a.equals(b)
        assert simulate(sc, dos, 100, mode="shared").equals(simulate(sc, dos, 100, mode="shared", storage="dynamic"))


def test_packet_bytes_path_gives_same_trace():
    sc = paper_general()
    dos = dos_schedule(10.0, seed=1)
    a = simulate(sc, dos, 100)
    b = simulate(sc, dos, 100, wire="bytes")
    assert b.meta["wire"] == "bytes"
    assert a.equals(b)


# ----------------------------------------------------------------- copy consistency

def test_copy_consistency_zero_under_global_dos():
    sc = random_network(30, 2, 2, 1, seed=11)
    dos = periodic(1.0, 0.4, 30.0, phase=0.05)
    t = simulate(sc, dos, 300)
    assert t.copy_mismatches.shape == (301,) and t.copy_mismatches.dtype == np.int64
    assert t.jammed.sum() == 120  # 4 of every 10 instants
    assert not t.copy_mismatches.any()
    assert not t.partial_deliveries.any()
    assert not t.sync_mismatches.any()
    assert t.meta["theta_mismatches"] == 0
    assert t.meta["rejected_packets"] == 0


def test_float32_runs_and_matches_reference_indices():
    sc = paper_general()
    dos = dos_schedule(10.0, seed=3)
    f = simulate(sc, dos, 60, dtype=np.float32)
    r = simulate(sc, dos, 60, backend="reference", dtype=np.float32)
    assert f.x.dtype == np.float32 and f.meta["kernel"] == "faithful<float,X,X,X,nbX>"
    assert np.array_equal(f.z, r.z)
    assert np.array_equal(f.x, r.x)
    assert simulate(sc, dos, 60, dtype=np.float32, mode="shared").equals(f)


# ----------------------------------------------------------------- per-link loss

needs_drops = pytest.mark.skipif(not core_supports_drops(),
                                 reason="qcdos._core.simulate_network has no drops= keyword (firmware side not merged)")
BACKENDS_WITH_LOSS = ["reference", pytest.param("cpp", marks=needs_drops)]


@pytest.mark.parametrize("backend", BACKENDS_WITH_LOSS)
def test_link_loss_is_reported_not_silent(backend):
    sc = paper_general()
    t = simulate(sc, None, 200, backend=backend, link_loss=0.1, seed=5)
    drops = IidLoss(0.1).drops(sc, 200, seed=5)
    assert t.losses.sum() == t.link_losses.sum() == len(drops)
    np.testing.assert_array_equal(t.losses, np.bincount(drops[:, 0], minlength=201))
    assert t.partial_deliveries.sum() > 0 and t.sync_mismatches.sum() > 0
    assert t.recoveries.sum() == t.link_recoveries.sum() > 0 and t.refreshes.sum() > 0
    # detection follows the first loss; every slot is live again at the end
    assert np.flatnonzero(t.sync_mismatches)[0] > np.flatnonzero(t.losses)[0]
    # link_loss=p, seed=s is the model IidLoss(p) realised with s, and the drops array itself
    assert simulate(sc, None, 200, backend=backend, loss=IidLoss(0.1), seed=5).equals(t)
    assert simulate(sc, None, 200, backend=backend, loss=drops).equals(t)
    # deterministic for a seed, different for another
    assert simulate(sc, None, 200, backend=backend, link_loss=0.1, seed=5).equals(t)
    assert not simulate(sc, None, 200, backend=backend, link_loss=0.1, seed=6).equals(t)


@pytest.mark.parametrize("backend", BACKENDS_WITH_LOSS)
def test_total_link_loss_equals_permanent_dos(backend):
    """link_loss = 1: no packet ever arrives, every agent sees a jammed instant."""
    sc = paper_general()
    t = simulate(sc, None, 50, backend=backend, link_loss=1.0)
    jam = np.ones(51, bool)
    jam[0] = False
    r = simulate_reference(sc, jam, 50)
    assert not t.jammed.any()  # the channel model's DoS is off ...
    assert not t.partial_deliveries.any() and not t.copy_mismatches.any() and not t.stale_links.any()
    assert t.losses[1:].tolist() == [6] * 50
    for field in ("x", "xhat", "xtilde", "u", "theta", "z"):  # ... but the agents live in permanent DoS
        assert np.array_equal(getattr(t, field), getattr(r, field)), field
    assert np.array_equal(t.theta, 2.0 * np.cumprod(np.r_[1.0, np.full(50, 1.4)]))


@pytest.mark.parametrize("backend", BACKENDS_WITH_LOSS)
def test_link_loss_zero_equals_no_loss(backend):
    sc = paper_general()
    plain = simulate(sc, None, 80, backend=backend)
    assert simulate(sc, None, 80, backend=backend, link_loss=0.0, seed=3).equals(plain)
    assert simulate(sc, None, 80, backend=backend, loss=np.zeros((0, 3), np.int64)).equals(plain)
    assert simulate(sc, None, 80, backend=backend, loss=IidLoss(0.0), packet_profile="compact").equals(plain)


@needs_drops
def test_faithful_mode_and_reference_lose_the_same_packets():
    sc = paper_general()
    model = IidLoss(0.05) | ReceiverDown(2, 30, 34)
    for profile in ("full", "compact"):
        f = simulate(sc, None, 80, loss=model, seed=9, packet_profile=profile)
        r = simulate(sc, None, 80, backend="reference", loss=model, seed=9, packet_profile=profile)
        # every array but theta_max/theta_min (faithful mode's lag there: test_conformance.py's xfail)
        from qcdos.trace import _ARRAY_FIELDS

        for name in set(_ARRAY_FIELDS) - {"theta_max", "theta_min"}:
            assert np.array_equal(np.asarray(getattr(f, name)), np.asarray(getattr(r, name))), (profile, name)
        assert f.losses.sum() > 0


# ----------------------------------------------------------------- DoS handling

@pytest.mark.parametrize("dos", [
    DosSchedule([[0.3, 0.2], [0.7, 0.0], [1.1, 0.35], [2.0, 0.05]]),  # ends on the grid, a pulse, sub-Delta
    periodic(1.0, 0.3, 10.0, phase=0.1),
    random_schedule(10.0, 12, 2.5, np.random.default_rng(4)),
])
def test_jammed_equals_schedule(dos):
    sc = paper_general()
    for mode in ("faithful", "shared"):
        t = simulate(sc, dos, 100, mode=mode)
        assert np.array_equal(t.jammed, dos.jammed(100, sc.delta_t))
        # Events processed: each interval that jams an instant in 1..100 turns on at
        # its first instant and off after its last, if that is still within the horizon
        # (its instants from the Python model, one interval at a time).
        expected = 0
        for start, length in zip(dos.starts, dos.lengths):
            hit = np.flatnonzero(DosSchedule([(start, length)]).jammed(100, sc.delta_t))
            if hit.size:
                assert np.all(np.diff(hit) == 1)  # an interval jams consecutive instants
                expected += 1 + int(hit[-1] + 1 <= 100)
        assert expected >= 2 and t.meta["dos_events"] == expected


def test_grid_boundary_rule():
    """[0.3, 0.5) jams instants 3 and 4 (3*0.1 is taken to be 0.3), not 5."""
    sc = paper_general()
    t = simulate(sc, DosSchedule([[0.3, 0.2]]), 8)
    assert t.jammed.tolist() == [False, False, False, True, True, False, False, False, False]
    assert t.meta["dos_events"] == 2


def test_mask_input_and_none():
    sc = paper_general()
    mask = np.zeros(41, bool)
    mask[[3, 4, 5, 17, 30]] = True
    t = simulate(sc, mask, 40)
    assert np.array_equal(t.jammed, mask)
    assert t.equals(simulate(sc, DosSchedule.from_steps(mask, sc.delta_t), 40))
    assert not simulate(sc, None, 40).jammed.any()


def test_cpp_refuses_intervals_that_disagree_with_mask():
    sc = paper_general()
    ip, ix, wt = sc.adjacency_lists()
    mask = np.zeros(11, bool)
    mask[4] = True  # but the interval below jams instants 3 and 4
    with pytest.raises(ConfigError, match="disagree at instant 3") as exc:
        _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R,
                               ip, ix, wt, sc.x0, 10, mask, np.array([[0.3, 0.2]]), sc.delta_t)
    assert exc.value.field == "dos"


# ----------------------------------------------------------------- argument errors

@pytest.mark.parametrize("kwargs, field", [
    (dict(steps=-1), "steps"),
    (dict(steps=2.5), "steps"),
    (dict(steps=True), "steps"),
    (dict(backend="gpu"), "backend"),
    (dict(mode="fast"), "mode"),
    (dict(link_loss=1.5), "link_loss"),
    (dict(link_loss=-0.1), "link_loss"),
    (dict(link_loss=0.1, mode="shared"), "link_loss"),
    (dict(loss=IidLoss(0.1), mode="shared"), "loss"),
    (dict(loss=np.zeros((0, 3), np.int64), mode="shared"), "loss"),
    (dict(loss=IidLoss(0.1), link_loss=0.1), "loss"),
    (dict(loss="iid"), "loss"),
    (dict(loss=[[1, 1, 2]]), "loss"),  # leaves 1 and 2 of the star are not linked
    (dict(loss=[[11, 0, 1]]), "loss"),  # beyond steps
    (dict(loss=[[1, 0, 1]], backend="reference", packet_profile="tiny"), "packet_profile"),
    (dict(packet_profile="tiny"), "packet_profile"),
    (dict(config_id=16, packet_profile="compact"), "config_id"),
    (dict(config_id=65536), "config_id"),
    (dict(config_id=-1), "config_id"),
    (dict(config_id=True), "config_id"),
    (dict(seed=-1), "seed"),
    (dict(seed=1.5), "seed"),
    (dict(dtype=np.int32), "dtype"),
    (dict(dtype="complex128"), "dtype"),
    (dict(dos=np.zeros(5, bool)), "dos"),
    (dict(dos=np.zeros(11)), "dos"),
    (dict(dos=np.r_[True, np.zeros(10, bool)]), "dos"),
    (dict(wire="json"), "wire"),
    (dict(wire="bytes", mode="shared"), "wire"),
    (dict(storage="fixed"), "storage"),
    (dict(scenario="paper"), "scenario"),
])
def test_argument_errors_name_the_argument(kwargs, field):
    args = dict(scenario=paper_general(), dos=None, steps=10)
    args.update(kwargs)
    with pytest.raises(ConfigError) as exc:
        simulate(**args)
    assert exc.value.field == field


@needs_drops
def test_shared_mode_refuses_drops_in_cpp_too():
    sc = paper_general()
    ip, ix, wt = sc.adjacency_lists()
    with pytest.raises(ConfigError) as exc:
        _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R,
                               ip, ix, wt, sc.x0, 10, np.zeros(11, bool), np.zeros((0, 2)), sc.delta_t,
                               mode="shared", drops=np.array([[1, 0, 1]], np.int64))
    assert exc.value.field == "drops"


# ----------------------------------------------------------------- large sparse graphs

@pytest.mark.slow
def test_hundred_thousand_agents_ring_bounded_memory(peak_rss_growth):
    setup = """
        import dataclasses
        import networkx as nx, numpy as np
        from qcdos import examples
        from qcdos.simulate import simulate
        N = 100_000
        L = nx.laplacian_matrix(nx.circulant_graph(N, [1, 2])).astype(float).tocsr()  # ring with chords i±1, i±2
        sc = dataclasses.replace(examples.paper_general().scenario, laplacian=L,
                                 x0=np.random.default_rng(0).uniform(-1, 1, (N, 2)))
        mask = np.array([False, False, True, False])
    """
    run = """
        f = simulate(sc, mask, 3, mode="faithful")
        s = simulate(sc, mask, 3, mode="shared")
        result = dict(kernel=f.meta["kernel"], short=bool(f.meta["short_addresses"]),
                      colours=int(f.meta["wire_id_colours"]), bytes_f=int(f.meta["bytes_per_agent"]),
                      bytes_s=int(s.meta["bytes_per_agent"]), equal=bool(f.equals(s)),
                      copies=int(f.copy_mismatches.sum()), shape=list(f.x.shape))
    """
    grown_mib, r = peak_rss_growth(setup, run)
    assert r["kernel"] == "faithful<double,2,2,1,nb4>"
    # N > 65536: 16-bit wire ids come from a distance-2 colouring (<= degree^2 + 1 ids)
    assert r["short"] and 5 <= r["colours"] <= 17
    # per-agent state (n = 2, degree 4): firmware Agent + plant in faithful mode
    # (717 bytes measured: each of the 4 slots carries the loss-recovery protocol's
    # copy of the sender's theta, its epoch, last success, guard/state/request
    # flags, about 24 bytes more per slot than before the protocol);
    # x, observer, encoder (with its cached A x~(k-1)) and u in shared mode
    assert r["bytes_f"] < 760 and r["bytes_s"] < 160
    assert r["equal"] and r["copies"] == 0
    assert r["shape"] == [4, 100_000, 2]
    # The faithful run's agents, plants and tables alone are N * bytes_f (57 MB):
    # the measurement sees them, and everything stays well under 1 GiB.
    assert 100_000 * r["bytes_f"] / 2**20 < grown_mib < 600


def test_faithful_refuses_graph_without_16bit_addressing():
    N = 70_000  # a star: the hub needs N distinct neighbour ids
    hub = np.zeros(N - 1, int)
    leaves = np.arange(1, N)
    W = sp.csr_matrix((np.ones(2 * (N - 1)), (np.r_[hub, leaves], np.r_[leaves, hub])), shape=(N, N))
    L = sp.csr_matrix(sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W)
    sc = paper_scalar(laplacian=L, x0=np.zeros((N, 1)))
    with pytest.raises(ConfigError, match="16-bit") as exc:
        simulate(sc, None, 1)
    assert exc.value.field == "mode"
    t = simulate(sc, None, 1, mode="shared")
    assert t.x.shape == (2, N, 1)


# ----------------------------------------------------------------- numerics

def test_resolution_loss_detected_on_paper_example():
    """rho(A) = 1.2731: x grows like 1.27^k while delta shrinks with theta; double loses delta."""
    sc = paper_general()
    dos = periodic(1.0, 0.19, 200.0, phase=0.05)
    t = simulate(sc, dos, 2000, mode="shared")
    assert spectral_radius(sc.A) == pytest.approx(1.2731, abs=1e-4)
    k0 = t.meta["resolution_lost_from"]
    lost = t.resolution_lost
    assert k0 is not None and k0 == int(np.flatnonzero(lost)[0])
    assert not lost[:k0].any()
    # It flickers for a few instants while delta crosses the 64-ulp threshold,
    # then stays on to the end of the run.
    for_good = t.meta["resolution_lost_for_good_from"]
    assert k0 <= for_good <= k0 + 10
    assert lost[for_good:].all()
    mag = np.abs(t.x).max(axis=(1, 2))
    dev = np.abs(t.delta).max(axis=(1, 2))
    eps = np.finfo(np.float64).eps
    assert dev[k0 - 1] > 64 * eps * mag[k0 - 1] and dev[k0] <= 64 * eps * mag[k0]
    assert 50 < k0 < 500
    assert mag[2000] > 1e200 and np.isfinite(mag[2000])  # the common mode grows like rho(A)^k
    # the reference sees the same instants
    r = simulate(sc, dos, 2000, backend="reference")
    assert r.meta["resolution_lost_from"] == k0
    assert np.array_equal(r.resolution_lost, lost)
    assert simulate(sc, dos, 100).meta["resolution_lost_from"] is None
