"""simulate(record=...): traces that keep only some per-agent arrays.

The kernels still compute every field (control reads x~(k), deliveries read
z(k)); a field not kept lives in two rows the simulator cycles through. The
kept arrays must be the same bits as in a full trace, on every backend, mode,
storage and thread count, and the C++ per-instant moments behind
Trace.resolution_lost must equal their NumPy definition.
"""

from __future__ import annotations

import itertools

import tracemalloc

import numpy as np
import pytest
import scipy.sparse as sp

from qcdos import _core, examples
from qcdos.batch import simulate_many, summarize
from qcdos.errors import ConfigError
from qcdos.scenario import Scenario
from qcdos.simulate import simulate
from qcdos.trace import OPTIONAL_FIELDS, Trace, record_fields, sequential_mean

KEPT_ALWAYS = ("x", "overflow", "theta", "jammed", "partial_deliveries", "sync_mismatches", "copy_mismatches",
               "resolution_lost")


def ring(N: int, seed: int = 3) -> Scenario:
    """N >= 1024 agents (two threads of >= 512), n = 2, degree 4 (i±1, i±5), unit
    and non-unit weights; a Luenberger observer; a quantizer that saturates now and then."""
    h = 0.1
    A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    rows, cols, vals = [], [], []
    for i in range(N):
        for d in (1, 5):
            j = (i + d) % N
            w = 1.0 if (i + d) % 3 else 1.5
            rows += [i, j]
            cols += [j, i]
            vals += [w, w]
    W = sp.csr_matrix((vals, (rows, cols)), shape=(N, N))
    L = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    x0 = np.random.default_rng(seed).uniform(-1, 1, (N, 2))
    return Scenario(A=A, B=h * np.eye(2), C=np.array([[1.0, 0.0]]), K=0.15 * np.eye(2),
                    F=np.array([[0.5], [0.1]]), laplacian=L.tocsr(), x0=x0, gamma1=0.9, gamma2=1.4, theta0=0.05,
                    sigma=0.5, R=3, delta_t=0.1)


def mask(steps: int) -> np.ndarray:
    m = np.zeros(steps + 1, bool)
    m[4:7] = True
    m[13:14] = True
    return m


SUBSETS = [(), ("x",), ("z",), ("xhat", "u"), ("xtilde",), ("xhat", "xtilde", "u", "z")]


def assert_kept_equal(part: Trace, full: Trace, record: tuple) -> None:
    for name in KEPT_ALWAYS:
        assert np.array_equal(getattr(part, name), getattr(full, name), equal_nan=True), name
    for name in OPTIONAL_FIELDS:
        if name in record:
            assert np.array_equal(getattr(part, name), getattr(full, name)), name
        else:
            assert getattr(part, name) is None, name
    assert part.recorded == tuple(f for f in ("x",) + OPTIONAL_FIELDS + ("overflow",)
                                  if f in ("x", "overflow") or f in record)


@pytest.fixture(scope="module")
def big():
    sc = ring(1100)
    steps = 24
    full = simulate(sc, mask(steps), steps, backend="reference")
    assert full.overflow.any() and not full.overflow.all()  # saturation is exercised
    return sc, steps, full


@pytest.mark.parametrize("mode", ["faithful", "shared"])
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("storage", ["auto", "dynamic"])
def test_cpp_kept_arrays_equal_the_full_trace(big, mode, threads, storage):
    sc, steps, ref = big
    full = simulate(sc, mask(steps), steps, mode=mode, threads=threads, storage=storage)
    assert full.equals(ref)
    for record in SUBSETS:
        part = simulate(sc, mask(steps), steps, mode=mode, threads=threads, storage=storage, record=record)
        assert_kept_equal(part, full, record_fields(record))
        if threads == 2 and (mode == "faithful" or storage == "auto"):
            assert part.meta["threads"] == 2  # the cycled rows are shared between threads


def test_reference_kept_arrays_equal_the_full_trace(big):
    sc, steps, full = big
    for record in SUBSETS:
        part = simulate(sc, mask(steps), steps, backend="reference", record=record)
        assert_kept_equal(part, full, record_fields(record))
        cpp = simulate(sc, mask(steps), steps, mode="shared", record=record)
        assert part.equals(cpp)


def test_faithful_wire_bytes_and_link_loss_keep_the_same_arrays():
    sc = examples.paper_general().scenario
    for kw in (dict(wire="bytes"), dict(link_loss=0.3, seed=11)):
        full = simulate(sc, None, 60, **kw)
        part = simulate(sc, None, 60, record=("x",), **kw)
        assert_kept_equal(part, full, ())
        if "link_loss" in kw:
            assert full.copy_mismatches.any()  # the copy check still reads the cycled x~ rows


def test_float32_and_steps_zero_and_one():
    sc = examples.paper_general().scenario
    for steps in (0, 1, 2, 3):
        for dtype in (np.float64, np.float32):
            full = simulate(sc, None, steps, dtype=dtype)
            part = simulate(sc, None, steps, dtype=dtype, record=("u",))
            assert_kept_equal(part, full, ("u",))


def test_simulate_many_traces_with_record():
    sc = examples.paper_general().scenario
    masks = [None, mask(40)]
    traces = simulate_many(sc, masks, 40, summary=False, record=("z",), mode="shared")
    for m, t in zip(masks, traces):
        assert t.equals(simulate(sc, m, 40, mode="shared", record=("z",)))
        assert t.xhat is None and t.z is not None
        assert summarize(t)["max_index"] >= 1
    with pytest.raises(ConfigError) as e:
        simulate_many(sc, masks, 40, summary=True, record=("x",))
    assert e.value.field == "record"


@pytest.mark.parametrize("bad", ["bogus", ("x", "theta"), (1,), 5, ("xhat", None)])
def test_bad_record_is_refused(bad):
    sc = examples.paper_general().scenario
    for backend in ("cpp", "reference"):
        with pytest.raises(ConfigError) as e:
            simulate(sc, None, 5, backend=backend, record=bad)
        assert e.value.field == "record"


def test_core_takes_one_name_or_a_sequence():
    sc = examples.paper_general().scenario
    indptr, indices, weights = sc.adjacency_lists()
    args = (sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R, indptr, indices, weights,
            sc.x0, 5, np.zeros(6, bool), np.zeros((0, 2)), sc.delta_t)
    one = _core.simulate_network(*args, record="xhat")
    assert one["xhat"] is not None and one["z"] is None
    two = _core.simulate_network(*args, record=["z", "u"])
    assert two["xhat"] is None and two["z"] is not None and two["u"] is not None
    only_x = _core.simulate_network(*args, record=("x", "overflow"))  # always recorded: accepted, no-ops
    assert all(only_x[f] is None for f in ("xhat", "xtilde", "u", "z")) and only_x["x"] is not None
    for bad in (("x", "y"), None, 5):
        with pytest.raises(ConfigError) as e:
            _core.simulate_network(*args, record=bad)
        assert e.value.field == "record"


def test_record_spellings():
    assert record_fields("all") == OPTIONAL_FIELDS
    assert record_fields(None) == OPTIONAL_FIELDS
    assert record_fields("z") == ("z",)
    assert record_fields(["u", "xhat", "x", "overflow"]) == ("xhat", "u")
    assert record_fields(()) == ()


def test_consumers_of_missing_fields_name_them(tmp_path):
    ex = examples.paper_general()
    part = simulate(ex.scenario, ex.dos, 50, record=("x",))
    with pytest.raises(ConfigError, match="'z'") as e:
        summarize(part)
    assert e.value.field == "record"
    part.require("x", "overflow")  # always there: no error
    # What needs only x still works.
    full = simulate(ex.scenario, ex.dos, 50)
    assert np.array_equal(part.disagreement(), full.disagreement(), equal_nan=True)
    # npz round trip keeps the Nones.
    path = tmp_path / "part.npz"
    part.to_npz(path)
    back = Trace.from_npz(path)
    assert back.equals(part) and back.xhat is None and back.z is None
    assert not back.equals(full) and not full.equals(back)


def test_cpp_moments_equal_their_numpy_definition():
    """x_moments from C++ (state_moments, on threads, rows in blocks of four)
    against max/min and the left-to-right mean computed in NumPy, bit for bit;
    N large enough for two threads and rows not a multiple of four."""
    sc = ring(1100)
    # shared mode computes them on its threads during the run (rows in groups
    # of four), faithful mode after it: both must be the definition's bits
    for mode, dtype, steps in itertools.product(("shared", "faithful"), ("float64", "float32"), (0, 2, 3, 5, 22)):
        indptr, indices, weights = sc.adjacency_lists()
        out = _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma,
                                     sc.R, indptr, indices, weights, sc.x0, steps, np.zeros(steps + 1, bool),
                                     np.zeros((0, 2)), sc.delta_t, mode=mode, dtype=dtype, threads=2,
                                     record=())
        hi, lo, mean = out["x_moments"]
        x = out["x"]
        assert out["xhat"] is None and out["z"] is None
        assert np.array_equal(hi, x.max(axis=1)) and np.array_equal(lo, x.min(axis=1))
        for c in range(2):
            assert mean.dtype == x.dtype
            expected = sequential_mean(x[:, :, c])
            assert np.array_equal(mean[:, c], expected)
            assert np.array_equal(np.signbit(mean[:, c]), np.signbit(expected))  # -0 too
        # The order matters: NumPy's mean of one strided component sums
        # pairwise and rounds differently somewhere (else this test could not
        # tell the orders apart).
        if steps == 22 and dtype == "float32":
            assert not np.array_equal(mean[:, 0], x[:, :, 0].mean(axis=1))
        # (shared float32 runs the Eigen kernel, one thread: the pair kernel is double only)
        assert out["meta"]["threads"] == (1 if (mode, dtype) == ("shared", "float32") else 2)


def test_cpp_moments_keep_negative_zero():
    """All-(-0) states: the left-to-right sum starts at the first element (as
    np.cumsum does), so the mean is -0, not 0 + (-0) = +0."""
    sc = examples.paper_general().scenario
    indptr, indices, weights = sc.adjacency_lists()
    out = _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R,
                                 indptr, indices, weights, np.full_like(sc.x0, -0.0), 3, np.zeros(4, bool),
                                 np.zeros((0, 2)), sc.delta_t)
    mean = out["x_moments"][2]
    assert np.signbit(mean[0]).all() and np.signbit(sequential_mean(out["x"][:, :, 0])[0])


def test_cpp_moments_propagate_nan():
    import dataclasses

    sc = dataclasses.replace(examples.paper_scalar().scenario, A=np.array([[1e30]]))
    full = simulate(sc, None, 40, mode="shared")
    assert np.isnan(full.x).any()
    part = simulate(sc, None, 40, mode="shared", record=())
    assert np.array_equal(part.resolution_lost, full.resolution_lost)
    from qcdos.trace import resolution_lost

    assert np.array_equal(part.resolution_lost, resolution_lost(part.x))


def test_fields_not_recorded_cost_no_memory():
    """NumPy reports its allocations to tracemalloc: the peak of a run keeping x
    only is the x and overflow arrays plus small scratch, not the full trace."""
    sc = ring(1100)
    steps = 200

    def peak(record):
        tracemalloc.start()
        t = simulate(sc, None, steps, mode="shared", record=record)
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        del t
        return top

    full, x_only = peak("all"), peak(("x",))
    S, N = steps + 1, sc.N
    x_bytes = S * N * 2 * 8 + S * N  # x and overflow
    full_bytes = S * N * (4 * 2 * 8 + 2 * 4 + 1)
    assert full > 0.95 * full_bytes
    assert x_only < x_bytes + 0.05 * full_bytes
