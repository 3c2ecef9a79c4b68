"""The per-call fast paths of simulate() and simulate_many() give what the general paths give.

simulate() keeps a scenario's converted arrays (a ``_core.PreparedNetwork``)
and, in shared mode, its network's setup between calls, and builds the Trace
from its attribute dict made in C++; simulate_many's array path builds the
per-run meta dicts in C++. These tests compare each against the path without
the shortcut (``_core.simulate_network``, a fresh run each time; the per-run
path of simulate_many) on the same inputs.
"""

import threading

import numpy as np
import pytest

import qcdos
from qcdos import _core, examples
from qcdos.simulate import simulate
from qcdos.trace import Trace

#: The order of Trace.meta's keys after a C++ run (as before the fast path).
META_ORDER = ["kernel", "simd", "threads", "dos_events", "zoom_guard", "rejected_packets", "theta_mismatches",
              "wire_id_colours", "short_addresses", "bytes_per_agent", "dtype", "wire", "resolution_lost_from",
              "resolution_lost_for_good_from", "packet_profile"]


def _reference_trace(sc, mask, steps, mode, **kw):
    """The same run through _core.simulate_network (no kept setup), as a Trace built from keywords."""
    ip, ix, wt = sc.adjacency_lists()
    out = _core.simulate_network(sc.A, sc.B, sc.C, sc.F, sc.K, sc.gamma1, sc.gamma2, sc.theta0, sc.sigma, sc.R,
                                 ip, ix, wt, sc.x0, steps, mask, None, sc.delta_t, mode=mode, **kw)
    meta = out.pop("meta")
    del out["x_moments"]
    return Trace(**out, delta_t=sc.delta_t, backend="cpp", mode=mode, meta=meta)


def _masks(steps, count, seed):
    rng = np.random.default_rng(seed)
    masks = rng.random((count, steps + 1)) < 0.3
    masks[:, 0] = False
    return masks


@pytest.mark.parametrize("mode", ["shared", "faithful", "unquantized"])
def test_repeated_calls_equal_fresh_runs(mode):
    sc = examples.paper_general().scenario
    # Different lengths and masks in turn: the kept setup must not carry anything from one run to the next.
    for steps, mask in [(40, m) for m in _masks(40, 3, 1)] + [(7, _masks(7, 1, 2)[0]), (60, _masks(60, 1, 3)[0])]:
        tr = simulate(sc, mask, steps, mode=mode)
        ref = _reference_trace(sc, mask, steps, mode)
        assert tr.equals(ref)
        assert np.array_equal(tr.jammed, mask)
        for key in META_ORDER[:10]:
            assert tr.meta[key] == ref.meta[key], key
        assert list(tr.meta) == META_ORDER


def test_resolution_keys_made_in_cpp_equal_the_traces_own():
    # rho(A) > 1: the common mode outgrows the disagreement, float32 loses resolution within the run.
    sc = examples.paper_general().scenario
    for dtype, steps in ((np.float32, 400), (np.float64, 5)):
        tr = simulate(sc, None, steps, mode="shared", dtype=dtype)
        again = Trace(**{f: getattr(tr, f) for f in ("x", "xhat", "xtilde", "u", "theta", "z", "jammed", "overflow",
                                                     "resolution_lost")}, meta={})
        assert tr.meta["resolution_lost_from"] == again.meta["resolution_lost_from"]
        assert tr.meta["resolution_lost_for_good_from"] == again.meta["resolution_lost_for_good_from"]
    assert tr.meta["resolution_lost_from"] is None
    lost = simulate(sc, None, 400, mode="shared", dtype=np.float32)
    assert lost.meta["resolution_lost_from"] is not None and lost.resolution_lost.any()


def test_kept_setup_follows_the_simd_choice_and_the_storage(monkeypatch):
    monkeypatch.delenv("QCDOS_SIMD", raising=False)  # `first` is the default choice, whatever the caller's environment
    sc = examples.paper_general().scenario
    mask = _masks(30, 1, 4)[0]
    first = simulate(sc, mask, 30, mode="shared")
    monkeypatch.setenv("QCDOS_SIMD", "baseline")
    base = simulate(sc, mask, 30, mode="shared")
    assert base.meta["simd"] == "sse2" and base.equals(first)
    dynamic = simulate(sc, mask, 30, mode="shared", storage="dynamic")
    assert dynamic.meta["kernel"].startswith("shared<double,X") and dynamic.equals(first)
    monkeypatch.delenv("QCDOS_SIMD")
    assert simulate(sc, mask, 30, mode="shared").meta["simd"] == first.meta["simd"]


def test_concurrent_calls_on_one_scenario():
    sc = examples.paper_general().scenario
    masks = _masks(50, 8, 5)
    expected = [simulate(sc, m, 50, mode="shared") for m in masks]
    got = [None] * len(masks)

    def work(i):
        for _ in range(5):
            got[i] = simulate(sc, masks[i], 50, mode="shared")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(masks))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(g.equals(e) for g, e in zip(got, expected))


def test_a_replaced_scenario_is_not_served_from_the_old_ones_cache():
    sc = examples.paper_general().scenario
    mask = _masks(20, 1, 6)[0]
    one = simulate(sc, mask, 20, mode="shared")
    other = sc.replace(x0=-sc.x0)
    two = simulate(other, mask, 20, mode="shared")
    assert np.array_equal(two.x[0], -sc.x0) and not np.array_equal(one.x, two.x)
    assert simulate(sc, mask, 20, mode="shared").equals(one)


def test_bad_arguments_still_name_the_argument_on_the_fast_path():
    sc = examples.paper_general().scenario
    simulate(sc, None, 3, mode="shared")  # the scenario's setup is kept from here on
    for kwargs, field in [(dict(steps=-1), "steps"), (dict(steps=2**32), "steps"), (dict(mode="Shared"), "mode"),
                          (dict(backend=["cpp"]), "backend"), (dict(wire=b"bytes"), "wire"),
                          (dict(storage=None), "storage"), (dict(packet_profile="FULL"), "packet_profile"),
                          (dict(record="everything"), "record"), (dict(threads=0), "threads")]:
        args = dict(scenario=sc, dos=None, steps=3, mode="shared")
        args.update(kwargs)
        with pytest.raises(qcdos.errors.ConfigError) as exc:
            simulate(**args)
        assert exc.value.field == field


def test_simulate_many_meta_of_the_array_path_equals_the_per_run_path():
    ex = examples.paper_general()
    masks = _masks(ex.steps, 40, 7)
    fast = qcdos.simulate_many(ex.scenario, masks, ex.steps, mode="shared", threads=2)
    slow = qcdos.simulate_many(ex.scenario, list(masks), ex.steps, mode="shared", threads=2)
    assert isinstance(fast["meta"], list) and len(fast["meta"]) == len(masks)
    assert fast["meta"] == slow["meta"]
    assert all(m["zoom_guard"] is None or isinstance(m["zoom_guard"], int) for m in fast["meta"])
    for name in qcdos.batch.SUMMARY_FIELDS:
        assert np.array_equal(np.asarray(fast[name]), np.asarray(slow[name])), name


def test_the_kept_setup_goes_with_its_scenario():
    import gc
    import importlib
    import weakref

    simulate_module = importlib.import_module("qcdos.simulate")

    sc = examples.paper_general().scenario.replace()
    simulate(sc, None, 3, mode="shared")
    network = weakref.ref(simulate_module._prepared(sc)["network"])
    assert network() is not None
    del sc
    gc.collect()
    assert network() is None  # neither the per-scenario cache nor the last-scenario shortcut keeps it


def test_simulate_many_per_run_path_with_a_mask_array():
    # A list of scenarios takes the per-run path, which reads the runs of the 2-D mask array's rows.
    ex = examples.paper_general()
    masks = _masks(ex.steps, 6, 8)
    fast = qcdos.simulate_many(ex.scenario, masks, ex.steps, mode="shared")
    per_run = qcdos.simulate_many([ex.scenario] * len(masks), masks, ex.steps, mode="shared")
    assert fast["meta"] == per_run["meta"]
    for name in qcdos.batch.SUMMARY_FIELDS:
        assert np.array_equal(np.asarray(fast[name]), np.asarray(per_run[name])), name


def test_the_fast_trace_has_what_a_constructed_trace_has():
    # simulate's usual call takes the Trace's attributes from C++ as they are
    # (qcdos.trace.trace_from_attributes): the same attributes, in field order,
    # each array its own writable array, as Trace(...) leaves them.
    import dataclasses

    sc = examples.paper_general().scenario
    tr = simulate(sc, _masks(12, 1, 4)[0], 12, mode="shared")
    names = [f.name for f in dataclasses.fields(Trace)]
    assert list(vars(tr)) == names
    rebuilt = Trace(**{name: getattr(tr, name) for name in names})
    assert rebuilt.equals(tr) and rebuilt.meta == tr.meta
    assert dataclasses.replace(tr).equals(tr)
    arrays = [getattr(tr, name) for name in names if isinstance(getattr(tr, name), np.ndarray)]
    per_trace = [a for a in arrays if a is not tr.link_losses and a is not tr.link_recoveries]
    assert len({id(a) for a in per_trace}) == len(per_trace)
    for a in per_trace:
        assert a.flags.writeable and a.flags.c_contiguous
        assert not any(np.shares_memory(a, b) for b in per_trace if b is not a)
        # its own memory: an array kept from a short run (theta of many runs)
        # must not keep the rest of that run's trace alive
        assert a.base is None and a.flags.owndata
    # all-zero per-link counts: the read-only zero view Trace itself would put there
    assert tr.link_losses.shape == (sc.N, sc.N) and not tr.link_losses.flags.writeable and not tr.link_losses.any()
    tr.x[0, 0, 0] = 42.0  # writable, and nothing else changes with it
    assert rebuilt.x[0, 0, 0] == 42.0 and tr.xhat[0, 0, 0] != 42.0


def test_threads_none_on_a_small_network_runs_as_every_cpu_would():
    # threads=None does not ask the OS for the affinity mask when the network
    # is too small for threads: the run and its meta are those of available_cpus().
    sc = examples.paper_general().scenario
    mask = _masks(30, 1, 5)[0]
    for mode in ("shared", "faithful"):
        auto = simulate(sc, mask, 30, mode=mode)
        # every CPU of this machine, and two (so that the check means something on one CPU too)
        for threads in sorted({_available_cpus(), 2}):
            every = simulate(sc, mask, 30, mode=mode, threads=threads)
            assert auto.equals(every) and auto.meta == every.meta, threads


def _available_cpus():
    from qcdos.simulate import available_cpus

    return available_cpus()


def test_the_memory_limit_follows_the_environment_between_calls(monkeypatch):
    # The unset variable is tested without os.environ.get (environment_has):
    # setting and removing it between calls must still be seen at once.
    from qcdos._util import environment_has

    sc = examples.paper_general().scenario
    monkeypatch.delenv("QCDOS_MAX_MEMORY", raising=False)
    assert not environment_has("QCDOS_MAX_MEMORY")
    assert simulate(sc, None, 50, mode="shared").steps == 50
    monkeypatch.setenv("QCDOS_MAX_MEMORY", "1K")
    assert environment_has("QCDOS_MAX_MEMORY")
    with pytest.raises(qcdos.ConfigError, match="above the memory limit of 1 KiB"):
        simulate(sc, None, 50, mode="shared")
    monkeypatch.delenv("QCDOS_MAX_MEMORY")
    assert not environment_has("QCDOS_MAX_MEMORY")
    assert simulate(sc, None, 50, mode="shared").steps == 50


def test_small_network_batch_flags_equal_summarize_through_divergence():
    # simulate_many's summaries of small networks take the resolution and
    # finiteness flags from x in one pass after the run (no kernel moments):
    # equal to summarize(simulate(...)) also when resolution is lost and x
    # becomes non-finite (rho(A) > 1 over a few thousand instants).
    from qcdos.batch import SUMMARY_FIELDS, summarize

    sc = examples.paper_general().scenario
    steps = 3100
    masks = np.zeros((3, steps + 1), dtype=bool)
    masks[1, 5:40] = True
    masks[2, 1::3] = True
    res = qcdos.simulate_many(sc, masks, steps, mode="shared")
    assert (res["nonfinite_from"] >= 0).all() and (res["resolution_lost_from"] >= 0).all()
    for r in range(masks.shape[0]):
        one = summarize(simulate(sc, masks[r], steps, mode="shared"))
        for key in SUMMARY_FIELDS:
            got, want = np.asarray(res[key][r]), np.asarray(one[key])
            assert got.tolist() == want.tolist() or (got.dtype.kind == "f" and np.isnan(got) and np.isnan(want)), key
