"""Trace: npz round trip (arrays and meta), resolution-lost masking, and the report's use of it."""

import dataclasses
import json
import math

import numpy as np
import pytest

import qcdos
from qcdos.report import build_report
from qcdos.trace import _ARRAY_FIELDS, Trace


@pytest.fixture(scope="module")
def general():
    return qcdos.examples.paper_general()


@pytest.fixture(scope="module")
def trace100(general):
    return qcdos.simulate(general.scenario, general.dos, 100)


@pytest.fixture(scope="module")
def trace300(general):
    # rho(A) = 1.27: the common mode outgrows delta and double loses it (from k = 111 here).
    return qcdos.simulate(general.scenario, general.dos, 300)


def test_npz_round_trip_keeps_every_array_and_meta(trace100, tmp_path):
    t = trace100
    assert t.meta  # the simulator records kernel, dtype, wire, ...
    path = tmp_path / "t.npz"
    t.to_npz(path)
    r = Trace.from_npz(path)
    for name in _ARRAY_FIELDS:
        a, b = getattr(t, name), getattr(r, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b, equal_nan=True), name
    assert (r.delta_t, r.backend, r.mode) == (t.delta_t, t.backend, t.mode)
    assert r.meta == t.meta
    assert r.meta["kernel"] == t.meta["kernel"] and r.meta["resolution_lost_from"] is None
    assert r.equals(t)
    # every dataclass field is covered: arrays, the scalars above, and meta
    covered = set(_ARRAY_FIELDS) | {"delta_t", "backend", "mode", "meta"}
    assert {f.name for f in dataclasses.fields(Trace)} == covered


def test_npz_meta_numpy_values_are_converted(trace100, tmp_path):
    t = dataclasses.replace(trace100, meta={"i": np.int64(7), "f": np.float32(0.5), "b": np.bool_(True),
                                            "a": np.arange(3), "t": (1, 2), "n": None, "inf": math.inf,
                                            "nested": {"k": np.uint8(3)}})
    path = tmp_path / "m.npz"
    t.to_npz(path)
    meta = Trace.from_npz(path).meta
    derived = {"resolution_lost_from": None, "resolution_lost_for_good_from": None}  # Trace adds these
    assert meta == {"i": 7, "f": 0.5, "b": True, "a": [0, 1, 2], "t": [1, 2], "n": None, "inf": math.inf,
                    "nested": {"k": 3}, **derived}
    assert type(meta["i"]) is int and type(meta["b"]) is bool
    with np.load(path, allow_pickle=False) as data:
        assert json.loads(str(data["meta"]))["i"] == 7  # stored as plain JSON text
    bad = dataclasses.replace(trace100, meta={"obj": object()})
    with pytest.raises(TypeError, match="obj"):
        bad.to_npz(tmp_path / "bad.npz")


def test_npz_without_meta_loads_empty_meta(trace100, tmp_path):
    path = tmp_path / "old.npz"
    arrays = {name: getattr(trace100, name) for name in _ARRAY_FIELDS}
    np.savez_compressed(path, **arrays, delta_t=np.float64(0.1), backend=np.str_("cpp"), mode=np.str_("faithful"))
    r = Trace.from_npz(path)
    # only what a Trace derives from its own arrays
    assert r.meta == {"resolution_lost_from": None, "resolution_lost_for_good_from": None} and r.equals(trace100)


def test_equals_compares_arrays_only(trace100):
    other = dataclasses.replace(trace100, meta={"different": 1}, backend="elsewhere", delta_t=0.2)
    assert trace100.equals(other)
    x = trace100.x.copy()
    x[5, 0, 0] = np.nextafter(x[5, 0, 0], np.inf)
    assert not trace100.equals(dataclasses.replace(trace100, x=x))


def test_disagreement_is_nan_where_resolution_is_lost(trace300):
    t = trace300
    lost = np.asarray(t.resolution_lost, bool)
    assert lost.any() and not lost.all() and lost[-1]
    raw = t.disagreement(masked=False)
    masked = t.disagreement()
    assert np.isnan(masked[lost]).all()
    assert np.array_equal(masked[~lost], raw[~lost])
    assert np.isfinite(raw).all()
    np.testing.assert_array_equal(raw, np.abs(t.x - t.x.mean(axis=1, keepdims=True)).max(axis=(1, 2)))
    # delta stays raw; delta_resolved masks whole instants
    np.testing.assert_array_equal(t.delta, t.x - t.x.mean(axis=1, keepdims=True))
    dr = t.delta_resolved
    assert dr.shape == t.delta.shape
    assert np.isnan(dr[lost]).all()
    np.testing.assert_array_equal(dr[~lost], t.delta[~lost])
    assert not np.isnan(t.delta).any()  # the property does not modify delta in place


def test_disagreement_unchanged_where_resolved(trace100):
    assert not trace100.resolution_lost.any()
    np.testing.assert_array_equal(trace100.disagreement(), trace100.disagreement(masked=False))


def test_report_says_when_the_final_instant_is_not_resolved(general, trace300):
    rep = build_report(general, trace300)
    o = rep["outcome"]
    assert o["final_resolution_lost"] is True and o["resolution_lost"] is True
    assert o["resolution_lost_from"] == trace300.meta["resolution_lost_from"]
    assert isinstance(o["disagreement_ratio"], float)  # raw number, never silently NaN
    assert o["last_resolved_instant"] == int(np.flatnonzero(~trace300.resolution_lost)[-1])
    d = trace300.disagreement(masked=False)
    assert o["last_resolved_ratio"] == pytest.approx(d[o["last_resolved_instant"]] / d[0], rel=1e-12)
    assert o["consensus"] is False and o["diverged"] is False
    v = rep["verdict"]
    assert v[0].startswith("Consensus cannot be judged at the horizon")
    assert "rounding noise" in v[0] and f"k = {o['last_resolved_instant']}" in v[0]
    assert any("(rounding noise: final instant not resolved)" in s for s in v)
    json.dumps(rep)  # still JSON-ready


def test_report_flags_loss_before_a_resolved_final_instant(general, trace100):
    lost = np.zeros(trace100.steps + 1, bool)
    lost[50:53] = True
    t = dataclasses.replace(trace100, resolution_lost=lost)
    rep = build_report(general, t)
    o = rep["outcome"]
    assert o["final_resolution_lost"] is False and o["resolution_lost_from"] == 50
    assert o["resolution_lost_instants"] == 3 and o["last_resolved_instant"] == 100
    assert o["consensus"] is False  # unchanged rule: any loss forbids claiming consensus
    assert any("lost at 3 instant(s) (first k = 50)" in s for s in rep["verdict"])
    # a resolved run reports no loss and keeps its verdict
    r = build_report(general, trace100)
    assert r["outcome"]["final_resolution_lost"] is False and r["outcome"]["resolution_lost_from"] is None
    assert r["verdict"][0].startswith("Consensus reached")
    assert not any("resolution" in s for s in r["verdict"])


def test_resolution_lost_equals_its_definition():
    """The three-reduction implementation flags exactly the instants the
    definition max_i |x_i - mean| <= 64 eps max_i |x_i| flags (rounding is monotone)."""
    from qcdos.trace import resolution_lost

    def definition(x, ulps=64.0):
        # max over agents i and components c of |x_ic - mean_c| (the mean of each
        # component over the agents: x_0c + x_1c + ... left to right, in the
        # dtype, divided by N), against 64 ulps of max |x|
        eps = np.finfo(x.dtype).eps
        mag = np.abs(x).max(axis=(1, 2))
        with np.errstate(over="ignore", invalid="ignore"):
            sums = x[:, 0, :].copy()
            for i in range(1, x.shape[1]):
                sums += x[:, i, :]
            means = sums / x.dtype.type(x.shape[1])
            dev = np.abs(x - means[:, None, :]).max(axis=(1, 2))
        return ((dev <= ulps * eps * mag) & (mag > 0)) | ~np.isfinite(mag)

    rng = np.random.default_rng(5)
    flagged = 0
    for trial in range(150):
        k, N, n = rng.integers(1, 30), rng.integers(2, 20), rng.integers(1, 4)
        common = rng.normal(size=(k, 1, n)) * 10.0 ** rng.integers(-5, 300)
        x = common + rng.normal(size=(k, N, n)) * 10.0 ** rng.integers(-320, 5)
        if trial % 7 == 0:
            x[rng.integers(k)] = np.inf
        if trial % 11 == 0:
            x[rng.integers(k), 0, 0] = np.nan
        for dtype in (np.float64, np.float32):
            with np.errstate(over="ignore"):
                xx = x.astype(dtype)
            expected = definition(xx)
            assert np.array_equal(resolution_lost(xx), expected), trial
            flagged += int(expected.sum())
    assert flagged > 100  # the cases exercise both outcomes


# ----------------------------------------------------------------- loss-recovery fields

@pytest.fixture(scope="module")
def lossy(general):
    return qcdos.simulate(general.scenario, general.dos, 100, backend="reference", link_loss=0.05, seed=2)


def test_loss_recovery_fields_round_trip_and_count_in_equals(lossy, tmp_path):
    from qcdos.trace import LINK_COUNTERS, RECOVERY_COUNTERS

    assert lossy.losses.sum() > 0 and lossy.link_losses.sum() == lossy.losses.sum()
    assert lossy.link_recoveries.flags.writeable  # real counts: a dense array
    path = tmp_path / "lossy.npz"
    lossy.to_npz(path)
    r = Trace.from_npz(path)
    assert r.equals(lossy)
    for name in RECOVERY_COUNTERS + LINK_COUNTERS + ("theta_max", "theta_min"):
        np.testing.assert_array_equal(getattr(r, name), getattr(lossy, name), err_msg=name)
        changed = np.array(getattr(lossy, name), copy=True)
        changed.flat[-1] += 1
        assert not lossy.equals(dataclasses.replace(lossy, **{name: changed})), name


def test_loss_recovery_fields_default_to_what_global_dos_records(trace100):
    from qcdos.trace import no_link_counts

    t = Trace(x=trace100.x, xhat=None, xtilde=None, u=None, theta=trace100.theta, z=None,
              jammed=trace100.jammed, overflow=trace100.overflow)
    for name in ("losses", "stale_links", "recoveries", "refreshes", "adoptions"):
        assert getattr(t, name).dtype == np.int64 and getattr(t, name).shape == (101,) and not getattr(t, name).any()
    np.testing.assert_array_equal(t.theta_max, trace100.theta)
    np.testing.assert_array_equal(t.theta_min, trace100.theta)
    assert t.link_losses.shape == (4, 4) and not t.link_losses.any()
    # zeros of 10^5 agents cost nothing, compare without being expanded, and equal real zeros
    big = no_link_counts(100_000)
    assert big.shape == (100_000, 100_000) and big.strides == (0, 0) and not big.flags.writeable
    dense = np.zeros((4, 4), np.int64)
    assert t.equals(dataclasses.replace(t, link_losses=dense))
    dense[1, 0] = 1
    assert not t.equals(dataclasses.replace(t, link_losses=dense))
    assert not dataclasses.replace(t, link_losses=dense).equals(t)
