"""Summary outcomes: saturation, lost resolution, divergence told apart (C++ and summarize agree)."""

import numpy as np
import pytest

import qcdos
from qcdos import dos_families, examples
from qcdos.batch import MEASURED_FIELDS, OUTCOMES, SUMMARY_FIELDS, classify, simulate_many, summarize
from qcdos.errors import ConfigError


def _same(a, b):
    return a == b or (isinstance(a, float) and np.isnan(a) and np.isnan(b))


def _check_against_trace(sc, mask, steps, **kw):
    got = simulate_many(sc, mask[None, :], steps, mode="shared", **kw)
    dtype = kw.get("dtype", np.float64)
    tr = qcdos.simulate(sc, mask, steps, mode="shared", dtype=dtype)
    ref = summarize(tr, **{k: v for k, v in kw.items() if k != "dtype"})
    for key in SUMMARY_FIELDS:
        assert _same(got[key][0].item(), ref[key]), (key, got[key][0], ref[key])
    return ref, tr


def test_a_run_that_saturates_once_is_saturated_not_diverged():
    ex = examples.paper_general()
    mask = dos_families.fraction_masks(100, 0.2, [2])[0]
    s, tr = _check_against_trace(ex.scenario, mask, 100)
    # One encoder saturated at one instant, and the run converged anyway.
    assert s["overflow_count"] == 1 and np.flatnonzero(tr.overflow.any(axis=1)).tolist() == [s["overflow_first"]]
    assert s["outcome"] == "saturated" and s["saturated"] and s["converged"]
    assert not s["diverged"] and not s["not_converged"]
    assert s["consensus"]  # by default a converged run counts whatever its overflows
    strict = summarize(tr, allow_overflow=False)
    assert strict["consensus"] is False and strict["outcome"] == "saturated"


def test_a_run_that_loses_resolution_is_classified_as_such():
    # Level 0.4 (30 % of the instants jammed, periodically): the disagreement neither
    # converges nor grows while the common mode grows like rho(A)^k, until double
    # precision no longer resolves it (k ~ 134); afterwards the raw final ratio is
    # rounding noise (here 0: every agent rounds to the same number).
    ex = examples.paper_general()
    mask = dos_families.periodic_masks(300, 10, 3)[0]
    s, tr = _check_against_trace(ex.scenario, mask, 300)
    assert s["resolution_lost_from"] == int(np.flatnonzero(tr.resolution_lost)[0]) > 100
    assert s["resolution_lost_final"] and s["resolution_lost"]
    assert s["last_resolved"] == int(np.flatnonzero(~tr.resolution_lost)[-1])
    assert s["ratio"] == 0.0  # the trap: the raw ratio claims perfect consensus
    assert 1e-2 < s["ratio_resolved"] < 1.0  # measured where the disagreement is resolved
    assert s["outcome"] == "resolution_lost"
    assert not s["diverged"] and not s["converged"] and not s["consensus"]


def test_float32_loses_resolution_earlier_and_the_fields_agree():
    ex = examples.paper_general()
    mask = dos_families.periodic_masks(150, 10, 3)[0]
    s, _ = _check_against_trace(ex.scenario, mask, 150, dtype=np.float32)
    assert 0 <= s["resolution_lost_from"] < 100
    assert s["ratio"] > 1e6 and not s["diverged"]  # a huge raw ratio from rounding noise is no divergence


def test_divergence_and_nonfinite_states():
    ex = examples.paper_general()
    mask = dos_families.fraction_masks(100, 0.6, [0], burst=10.0)[0]
    s, _ = _check_against_trace(ex.scenario, mask, 100)
    assert s["diverged"] and s["outcome"] == "diverged" and s["ratio_resolved"] > 1
    measured = {k: s[k] for k in MEASURED_FIELDS}
    measured["nonfinite_from"] = 7
    measured["disagreement_resolved"] = 0.0
    v = classify(measured)
    assert v["diverged"] and v["outcome"] == "diverged"


def test_classify_precedence_and_vectorised_form():
    base = dict(disagreement0=1.0, last_resolved=10, overflow_count=0, nonfinite_from=-1,
                resolution_lost_from=-1, resolution_lost_final=False)
    cases = {
        "converged": dict(disagreement_resolved=1e-3),
        "saturated": dict(disagreement_resolved=1e-3, overflow_count=2),
        "not_converged": dict(disagreement_resolved=0.5),
        "diverged": dict(disagreement_resolved=5.0, overflow_count=3),
        "resolution_lost": dict(disagreement_resolved=0.5, resolution_lost_from=11, resolution_lost_final=True),
    }
    rows = [dict(base, **c) for c in cases.values()]
    for label, row in zip(cases, rows):
        assert classify(row)["outcome"] == label
    vec = classify({k: np.array([r[k] for r in rows]) for k in rows[0]})
    assert vec["outcome"].tolist() == list(cases)
    assert set(vec["outcome"]) <= set(OUTCOMES)
    # a tighter verdict moves the converged run to not_converged
    assert classify(rows[0], threshold=1e-4)["outcome"] == "not_converged"
    assert classify(dict(base, disagreement_resolved=0.0, disagreement0=0.0))["ratio_resolved"] == 0.0
    assert np.isnan(classify(dict(base, last_resolved=-1, disagreement_resolved=np.nan))["ratio_resolved"])


@pytest.mark.parametrize("kw,field", [(dict(divergence=1e-3), "divergence"), (dict(allow_overflow="no"), "allow_overflow"),
                                      (dict(threshold=-1.0), "threshold")])
def test_verdict_validation(kw, field):
    ex = examples.paper_general()
    with pytest.raises(ConfigError) as info:
        simulate_many(ex.scenario, None, 10, **kw)
    assert info.value.field == field


def test_runs_beyond_the_summary_budget_are_checked_at_both_ends_only():
    """A run whose full x/z rows exceed 32 MiB keeps two rows: resolution and
    finiteness are then known at k = 0 and k = steps only, and say so."""
    import networkx as nx

    N, steps = 1000, 1400  # 1401 instants x 1000 agents x (2 x 12 + 1) bytes > 32 MiB
    L = nx.laplacian_matrix(nx.cycle_graph(N)).astype(float).tocsr()
    h = 0.1
    A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    sc = qcdos.Scenario(A, h * np.eye(2), np.eye(2), np.eye(2), L, np.random.default_rng(0).uniform(-1, 1, (N, 2)),
                        0.9, 1.2, 1.0, 0.5, 20, F=None, delta_t=h)
    big = simulate_many(sc, None, steps, mode="shared", threads=1)
    small = simulate_many(sc, None, 1000, mode="shared", threads=1)  # 1001 instants fit: every one checked
    assert not big["every_instant"][0] and small["every_instant"][0]
    ref = summarize(qcdos.simulate(sc, None, steps, mode="shared"))
    for key in ("disagreement0", "disagreement_final", "overflow_count", "overflow_first", "max_index",
                "resolution_lost_final", "outcome", "consensus"):
        assert big[key][0] == ref[key], key
    assert big["last_resolved"][0] == steps and big["resolution_lost_from"][0] == -1
