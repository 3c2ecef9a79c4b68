"""qcdos.batch.simulate_many: same results as looping over simulate, validation."""

import numpy as np
import pytest

from qcdos import examples
from qcdos.batch import SUMMARY_FIELDS, simulate_many, summarize
from qcdos.dos import DosSchedule, periodic
from qcdos.errors import ConfigError
from qcdos.simulate import simulate


def _masks(steps):
    rng = np.random.default_rng(7)
    masks = [np.zeros(steps + 1, dtype=bool)]
    for p in (0.1, 0.3, 0.6):
        m = rng.random(steps + 1) < p
        m[0] = False
        masks.append(m)
    return masks


def _check_equal(got, expected_list):
    for r, exp in enumerate(expected_list):
        for key in SUMMARY_FIELDS:
            a, b = got[key][r], exp[key]
            assert a == b or (np.isnan(a) and np.isnan(b)), (r, key, a, b)


@pytest.mark.parametrize("mode", ["faithful", "shared"])
def test_many_masks_match_simulate(mode):
    ex = examples.paper_general()
    steps = ex.steps
    masks = _masks(steps) + [ex.dos]
    got = simulate_many(ex.scenario, masks, steps, mode=mode, threads=2)
    expected = [summarize(simulate(ex.scenario, m, steps, mode=mode)) for m in masks]
    _check_equal(got, expected)
    assert len(got["meta"]) == len(masks)
    # Values are sane, not just equal: the paper's DoS reaches consensus; 60 % jamming is worse.
    assert got["ratio"][0] < got["ratio"][3]
    assert got["consensus"][4] and got["overflow_count"][4] == 0
    # consensus is decided at the last resolved instant and tolerates overflows by default
    # (changed with the outcome fields); allow_overflow=False keeps the former "no overflow" rule.
    assert got["consensus"][0] == (got["ratio_resolved"][0] < 1e-2)
    strict = simulate_many(ex.scenario, masks, steps, mode=mode, threads=2, allow_overflow=False)
    assert np.array_equal(strict["consensus"], got["converged"] & (got["overflow_count"] == 0))
    assert got["theta_max"][0] == pytest.approx(ex.scenario.theta0)


def test_many_scenarios_and_seeds_match_simulate():
    scens = [examples.paper_general(s).scenario for s in range(2)] + [examples.paper_scalar().scenario]
    doses = [examples.paper_general(0).dos, periodic(2.0, 0.3, 30.0), None]
    got = simulate_many(scens, doses, 150, threads=2)
    expected = [summarize(simulate(s, d, 150)) for s, d in zip(scens, doses)]
    _check_equal(got, expected)
    # Seeds with per-link loss (faithful): one scenario, many seeds.
    ex = examples.paper_general()
    got = simulate_many(ex.scenario, ex.dos, ex.steps, seeds=[1, 2, 3], link_loss=0.2)
    expected = [summarize(simulate(ex.scenario, ex.dos, ex.steps, link_loss=0.2, seed=s)) for s in (1, 2, 3)]
    _check_equal(got, expected)
    assert len(set(got["disagreement_final"].tolist())) > 1


def test_traces_bit_identical_and_modes_agree():
    ex = examples.paper_general()
    masks = _masks(ex.steps)
    traces = simulate_many(ex.scenario, masks, ex.steps, summary=False, threads=2)
    shared = simulate_many(ex.scenario, masks, ex.steps, mode="shared", summary=False)
    for m, tr, sh in zip(masks, traces, shared):
        ref = simulate(ex.scenario, m, ex.steps)
        assert tr.equals(ref)
        assert sh.equals(ref)
        assert tr.meta["kernel"] == ref.meta["kernel"]
        assert np.array_equal(tr.jammed, m)


def test_summary_matches_one_thread_and_float32():
    ex = examples.paper_general()
    masks = _masks(ex.steps)
    a = simulate_many(ex.scenario, masks, ex.steps, threads=1)
    b = simulate_many(ex.scenario, masks, ex.steps, threads=2)
    for k in SUMMARY_FIELDS:
        assert np.array_equal(a[k], b[k])
    f = simulate_many(ex.scenario, masks[:2], ex.steps, dtype=np.float32)
    expected = [summarize(simulate(ex.scenario, m, ex.steps, dtype=np.float32)) for m in masks[:2]]
    _check_equal(f, expected)


def test_2d_mask_array_is_one_run_per_row():
    ex = examples.paper_general()
    masks = np.array(_masks(ex.steps))
    got = simulate_many(ex.scenario, masks, ex.steps, mode="shared")
    assert got["ratio"].shape == (masks.shape[0],)
    listed = simulate_many(ex.scenario, [m for m in masks], ex.steps, mode="shared")
    for key in SUMMARY_FIELDS:
        np.testing.assert_array_equal(got[key], listed[key], err_msg=key)
    assert len(set(got["ratio"].tolist())) > 1  # the rows are different schedules, not one broadcast


@pytest.mark.parametrize("kwargs,field", [
    (dict(steps=-1), "steps"),
    (dict(mode="fast"), "mode"),
    (dict(threads=0), "threads"),
    (dict(threads=1.5), "threads"),
    (dict(summary="yes"), "summary"),
    (dict(threshold=0.0), "threshold"),
    (dict(link_loss=2.0), "link_loss"),
    (dict(mode="shared", link_loss=0.1), "link_loss"),
    (dict(dtype=np.int32), "dtype"),
    (dict(wire="radio"), "wire"),
    (dict(seeds=[1, -2]), "seeds"),
    (dict(seeds=[1, 2, 3], dos=[None, None]), "seeds"),
    (dict(scenarios=["not a scenario"]), "scenarios"),
    (dict(scenarios=[]), "scenarios"),
    (dict(dos=np.ones(5, dtype=bool)), "dos"),
    (dict(dos=[np.zeros(3, dtype=bool)]), "dos"),
])
def test_validation_names_the_argument(kwargs, field):
    ex = examples.paper_general()
    args = dict(scenarios=ex.scenario, dos=None, steps=20)
    args.update(kwargs)
    with pytest.raises(ConfigError) as info:
        simulate_many(**args)
    assert info.value.field == field


def test_summarize_definitions():
    ex = examples.paper_general()
    tr = simulate(ex.scenario, None, 50)
    s = summarize(tr)
    d = tr.disagreement()
    assert s["disagreement0"] == pytest.approx(d[0], rel=1e-12)
    assert s["disagreement_final"] == pytest.approx(d[-1], rel=1e-12)
    assert s["ratio"] == s["disagreement_final"] / s["disagreement0"]
    assert s["max_index"] == int(np.abs(tr.z).max())
    assert s["overflow_count"] == int(tr.overflow.sum())
    assert s["theta_min"] == float(tr.theta.min())


def test_progress_chunks_give_the_same_results():
    """progress=True hands the runs to C++ in chunks; summaries and traces are unchanged."""
    import qcdos

    ex = qcdos.examples.paper_general(seed=0)
    masks = [qcdos.random_schedule(10.0, 15, 1.9, seed).jammed(100, 0.1) for seed in range(11)]
    plain = qcdos.simulate_many(ex.scenario, masks, 100, threads=2, progress=False)
    chunked = qcdos.simulate_many(ex.scenario, masks, 100, threads=2, progress=True)
    for key in ("ratio", "max_index", "overflow_count", "theta_min", "theta_max", "consensus"):
        assert np.array_equal(plain[key], chunked[key]), key
    traces = qcdos.simulate_many(ex.scenario, masks[:9], 100, threads=2, summary=False, progress=True)
    assert len(traces) == 9 and traces[8].equals(qcdos.simulate(ex.scenario, masks[8], 100))


def test_summary_tallies_match_the_traces_when_encoders_saturate():
    """summary=True keeps only two rows per run; the per-instant tallies of max |z|
    and overflow must still equal what the full traces show (R small: saturation)."""
    import qcdos

    ex = qcdos.examples.paper_general(seed=0)
    sc = ex.scenario.replace(R=1, theta0=0.05)
    masks = [qcdos.random_schedule(10.0, 15, 1.9, seed).jammed(100, 0.1) for seed in range(4)]
    res = qcdos.simulate_many(sc, masks, 100, mode="shared", threads=2)
    for r, mask in enumerate(masks):
        tr = qcdos.simulate(sc, mask, 100, mode="shared")
        assert res["overflow_count"][r] == int(tr.overflow.sum()) > 0
        assert res["max_index"][r] == int(np.abs(tr.z).max())
        assert res["ratio"][r] == qcdos.summarize(tr)["ratio"]


def test_summary_memory_does_not_grow_with_steps(peak_rss_growth):
    """A 2000-agent run over 20000 instants would need ~3 GB as a full trace; the
    summary recorder holds two rows per agent plus per-instant scalars. Measured
    in a fresh process (the peak RSS never goes down, so earlier tests would
    hide the growth)."""
    setup = """
        import networkx as nx, numpy as np
        import qcdos
        N, steps = 2000, 20000
        L = nx.laplacian_matrix(nx.cycle_graph(N)).astype(float).tocsr()
        h = 0.1
        A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
        sc = qcdos.Scenario(A, h * np.eye(2), np.eye(2), np.eye(2), L,
                            np.random.default_rng(0).uniform(-1, 1, (N, 2)), 0.999, 1.2, 1.0, 0.5, 20, F=None,
                            delta_t=h)
    """
    run = """
        res = qcdos.simulate_many(sc, [None, None], steps, mode="shared", threads=2)
        result = [float(res["theta_min"][0]), float(res["theta_max"][0])]
    """
    grown_mib, (theta_min, theta_max) = peak_rss_growth(setup, run)
    assert theta_min < theta_max
    assert grown_mib < 100, f"summary run grew the peak RSS by {grown_mib:.0f} MiB"


def test_2d_mask_fast_path_gives_the_schedules_intervals():
    """A 2-D mask array skips one DosSchedule per run: the intervals it hands to C++
    equal DosSchedule.from_steps(row).intervals bit for bit (edge cases: no DoS, a run
    reaching the last instant, single instants)."""
    from qcdos import dos_families
    from qcdos.batch import _mask_runs

    masks = dos_families.random_masks(100, 15, 1.9, 0.1, range(40))
    masks[5] = False
    masks[7, 1:] = True
    masks[7, 50] = False
    masks[9] = False
    masks[9, [1, 3, 100]] = True
    for r, (k0, length) in enumerate(_mask_runs(masks, 100)):
        for dt in (0.1, 0.3):
            ref = DosSchedule.from_steps(masks[r], dt).intervals
            assert np.array_equal(np.column_stack((k0 * dt, length * dt)).reshape(-1, 2), ref), (r, dt)
    ex = examples.paper_general()
    fast = simulate_many(ex.scenario, masks, 100, mode="shared")
    listed = simulate_many(ex.scenario, list(masks), 100, mode="shared")
    for key in SUMMARY_FIELDS:
        np.testing.assert_array_equal(fast[key], listed[key], err_msg=key)
    bad = masks.copy()
    bad[3, 0] = True
    with pytest.raises(ConfigError, match="run 3") as info:
        simulate_many(ex.scenario, bad, 100)
    assert info.value.field == "dos"


# --------------------------------------------------------------------------- the array API (simulate_runs)

from qcdos import _core  # noqa: E402
from qcdos.batch import simulate_runs  # noqa: E402
from qcdos.trace import resolution_lost  # noqa: E402


def _mask_array(steps, runs, seed=3):
    rng = np.random.default_rng(seed)
    masks = rng.random((runs, steps + 1)) < rng.uniform(0.0, 0.7, (runs, 1))
    masks[:, 0] = False
    masks[1] = False  # one run without DoS
    masks[2, -5:] = True  # one jammed up to the horizon
    return masks


def _same(a, b):
    return a == b or (np.isnan(a) and np.isnan(b))


@pytest.mark.parametrize("mode", ["faithful", "shared"])
def test_simulate_runs_masks_equal_per_run_simulate_bit_for_bit(mode):
    ex = examples.paper_general()
    masks = _mask_array(ex.steps, 12)
    got = simulate_runs(ex.scenario, ex.steps, masks, mode=mode, threads=2)
    for r, m in enumerate(masks):
        tr = simulate(ex.scenario, m, ex.steps, mode=mode)
        exp = summarize(tr)
        for key in SUMMARY_FIELDS:
            assert _same(got[key][r], exp[key]), (r, key, got[key][r], exp[key])
        assert got["meta"]["dos_events"][r] == tr.meta["dos_events"]
    assert got["meta"]["kernel"] == tr.meta["kernel"] and got["meta"]["dtype"] == "float64"
    assert set(got["outcome"]) <= {"converged", "saturated", "diverged", "resolution_lost", "not_converged"}
    assert got["ratio"][1] < got["ratio"][np.argmax(masks.sum(axis=1))]  # no DoS beats the most jammed run


def test_simulate_runs_seeds_equal_per_run_link_loss():
    ex = examples.paper_general()
    seeds = np.array([0, 1, 2, 2**64 - 1], dtype=np.uint64)
    got = simulate_runs(ex.scenario, 40, ex.dos, seeds=seeds, link_loss=0.2, threads=2)
    for r, s in enumerate(seeds):
        exp = summarize(simulate(ex.scenario, ex.dos, 40, link_loss=0.2, seed=int(s)))
        for key in SUMMARY_FIELDS:
            assert _same(got[key][r], exp[key]), (r, key)
    assert got["disagreement_final"][0] != got["disagreement_final"][1]  # the seeds matter


def test_simulate_many_mask_array_path_equals_list_path():
    ex = examples.paper_general()
    masks = _mask_array(ex.steps, 9, seed=5)
    fast = simulate_many(ex.scenario, masks, ex.steps, mode="shared", progress=False)
    slow = simulate_many(ex.scenario, list(masks), ex.steps, mode="shared", progress=False)
    for key in SUMMARY_FIELDS:
        assert all(_same(a, b) for a, b in zip(fast[key], slow[key])), key
    assert fast["meta"] == slow["meta"]


def test_simulate_runs_float32_equals_simulate():
    ex = examples.paper_general()
    masks = _mask_array(30, 4, seed=9)
    got = simulate_runs(ex.scenario, 30, masks, mode="shared", dtype=np.float32)
    for r, m in enumerate(masks):
        exp = summarize(simulate(ex.scenario, m, 30, mode="shared", dtype=np.float32))
        for key in SUMMARY_FIELDS:
            assert _same(got[key][r], exp[key]), (r, key)


def test_simulate_runs_validates_the_whole_batch_once():
    ex = examples.paper_general()
    masks = _mask_array(20, 5)
    bad = masks.copy()
    bad[3, 0] = True
    with pytest.raises(ConfigError, match="run 3: mask\\[0\\]") as e:
        simulate_runs(ex.scenario, 20, bad)
    assert e.value.field == "dos"
    with pytest.raises(ConfigError, match="steps\\+1") as e:
        simulate_runs(ex.scenario, 21, masks)
    assert e.value.field == "dos"
    with pytest.raises(ConfigError, match="same length") as e:
        simulate_runs(ex.scenario, 20, masks, seeds=[1, 2])
    assert e.value.field == "seeds"
    with pytest.raises(ConfigError, match="run 1") as e:
        simulate_runs(ex.scenario, 20, masks, seeds=np.array([1, -2, 3, 4, 5]))
    assert e.value.field == "seeds"
    with pytest.raises(ConfigError) as e:
        simulate_runs(ex.scenario, 20, np.zeros((0, 21), bool))
    assert e.value.field == "dos"
    with pytest.raises(ConfigError) as e:
        simulate_runs(ex.scenario, 20, masks, mode="shared", link_loss=0.1)
    assert e.value.field == "link_loss"
    with pytest.raises(ConfigError) as e:
        simulate_runs("not a scenario", 20, masks)
    assert e.value.field == "scenario"


def test_mask_intervals_are_those_of_from_steps_bit_for_bit():
    rng = np.random.default_rng(11)
    for steps, dt in ((1, 0.1), (50, 0.1), (300, 0.037), (1000, 1e-3)):
        for p in (0.0, 0.2, 0.5, 0.9):
            m = rng.random(steps + 1) < p
            m[0] = False
            got = _core.mask_intervals(m, dt)
            exp = DosSchedule.from_steps(m, dt).intervals
            assert got.shape == exp.shape and np.array_equal(got, exp), (steps, dt, p)
            assert np.array_equal(DosSchedule(got).jammed(steps, dt), m)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_resolution_from_moments_equals_trace_resolution_lost(dtype):
    rng = np.random.default_rng(2)
    x = rng.normal(size=(40, 5, 2)).astype(dtype)
    x[10:20] += dtype(1e18)  # common mode far above the disagreement: resolution lost
    x[25, 1, 0] = np.nan
    x[30, 2, 1] = np.inf
    x[35:] = 0.0  # all zero: mag = 0, resolved
    hi, lo = x.max(axis=1), x.min(axis=1)
    mean = (np.cumsum(x, axis=1)[:, -1] / dtype(5)).astype(dtype)
    got = _core.resolution_from_moments(hi, lo, mean)
    exp = resolution_lost(x, moments=(hi, lo, mean))
    assert got.dtype == bool and np.array_equal(got, exp)
    assert got[10:20].all() and got[25] and got[30] and not got[35:].any() and not got[:10].any()


@pytest.mark.parametrize("simd", ["default", "baseline"])
def test_mask_array_summaries_of_lost_and_nonfinite_runs_equal_summarize(simd, monkeypatch):
    """The small-network summary passes (row_scans.hpp: both SIMD copies) on
    runs that lose the float resolution and on runs that overflow to inf/NaN:
    every field as summarize() computes it from the trace."""
    import dataclasses

    if simd == "baseline":
        monkeypatch.setenv("QCDOS_SIMD", "baseline")
    else:
        monkeypatch.delenv("QCDOS_SIMD", raising=False)
    ex = examples.paper_general()
    unstable = dataclasses.replace(ex.scenario, A=np.asarray(ex.scenario.A) * 30.0)
    # 301 and 302 rows: the AVX2 pass takes two rows at a time, and an odd last one alone.
    for sc, field, steps in ((ex.scenario, "resolution_lost_from", 300), (unstable, "nonfinite_from", 301)):
        masks = np.random.default_rng(5).random((7, steps + 1)) < 0.3
        masks[:, 0] = False
        got = simulate_many(sc, masks, steps, mode="shared")
        assert (got[field] >= 0).all()  # the case under test happens in every run
        for r, m in enumerate(masks):
            exp = summarize(simulate(sc, m, steps, mode="shared"))
            for key in SUMMARY_FIELDS:
                assert _same(got[key][r], exp[key]), (r, key, got[key][r], exp[key])
