"""The unquantized baseline (mode="unquantized"): exact communication, the same controller and DoS.

Checked against a closed form derived by hand for a scalar agent pair, and the
C++ mode against the NumPy oracle qcdos.reference_unquantized (bit for bit for
the fixed-size double kernels, which perform the same operations in the same
order; run-time sizes go through Eigen's GEMV, whose summation order is its
own, so they are compared to a relative 1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest

import qcdos
from qcdos.errors import ConfigError
from qcdos.examples import paper_general
from qcdos.reference_unquantized import simulate_unquantized_reference
from qcdos.scenario import Scenario


def pair(a=1.1, K=0.3, x0=(1.0, -0.5)):
    """x_i(k+1) = a x_i(k) + u_i(k), state measured, two agents joined by one edge."""
    return Scenario(A=a, B=1.0, C=1.0, K=K, F=None, laplacian=[[1.0, -1.0], [-1.0, 1.0]], x0=list(x0),
                    gamma1=0.8, gamma2=1.2, theta0=1.0, sigma=0.5, R=3, delta_t=0.1)


def closed_form_pair(a, K, x0, jammed):
    """Hand derivation. With x^ = x and exact delivery, x~_i(k) = x_i(k) at a successful k, so
    u_1(k) = K (x_2 - x_1) = -K d(k) and u_2(k) = +K d(k) with d = x_1 - x_2, and u(k) = 0 when k
    is jammed (u(0) = 0: nothing is sent at k = 0). Hence, with s = x_1 + x_2:

        s(k) = a^k s(0)                                    (u_1 + u_2 = 0),
        d(k) = a d(k-1) - 2K d(k-1) [k-1 successful],       i.e.
        d(k) = a * (a - 2K)^S(k-1) * a^J(k-1) * d(0)       (k >= 1),

    S(k-1), J(k-1) the successful and jammed instants among 1..k-1. At a jammed k the decoders
    predict: x~(k) = a x~(k-1)."""
    steps = len(jammed) - 1
    s0, d0 = x0[0] + x0[1], x0[0] - x0[1]
    x = np.zeros((steps + 1, 2))
    xt = np.zeros((steps + 1, 2))
    x[0] = x0
    S = J = 0
    for k in range(1, steps + 1):
        s = a ** k * s0
        d = a * (a - 2 * K) ** S * a ** J * d0
        x[k] = [(s + d) / 2, (s - d) / 2]
        xt[k] = a * xt[k - 1] if jammed[k] else x[k]
        if jammed[k]:
            J += 1
        else:
            S += 1
    return x, xt


@pytest.mark.parametrize("backend", ["cpp", "reference"])
def test_scalar_pair_matches_the_hand_derived_closed_form(backend):
    a, K, x0 = 1.1, 0.3, (1.0, -0.5)
    rng = np.random.default_rng(4)
    jammed = np.zeros(41, bool)
    jammed[1:] = rng.random(40) < 0.4
    jammed[5:9] = True  # a burst: the decoders predict 4 instants in a row
    tr = qcdos.simulate(pair(a, K, x0), jammed, 40, backend=backend, mode="unquantized")
    x, xt = closed_form_pair(a, K, x0, jammed)
    np.testing.assert_allclose(tr.x[:, :, 0], x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(tr.xtilde[:, :, 0], xt, rtol=1e-12, atol=1e-14)
    assert not tr.overflow.any() and not tr.z.any()
    assert np.isnan(tr.theta).all()
    # The disagreement contracts by (a - 2K) = 0.5 per successful instant and grows by a per
    # jammed one: this is what the quantized scheme is measured against.
    assert abs(tr.x[-1, 0, 0] - tr.x[-1, 1, 0]) < 1e-6


def test_unquantized_differs_from_the_quantized_scheme_only_through_the_channel():
    # Same schedule: the plant, observer and control law are shared, the decoded values are not.
    ex = paper_general()
    q = qcdos.simulate(ex.scenario, ex.dos, ex.steps, mode="shared")
    u = qcdos.simulate(ex.scenario, ex.dos, ex.steps, mode="unquantized")
    np.testing.assert_array_equal(q.jammed, u.jammed)
    np.testing.assert_array_equal(q.x[:2], u.x[:2])  # k = 1 depends on x0 only (u(0) = 0)
    assert not np.array_equal(q.x, u.x)
    # At a successful instant the exact decoder holds the estimate itself.
    ok = ~u.jammed
    np.testing.assert_array_equal(u.xtilde[ok][1:], u.xhat[ok][1:])


@pytest.mark.parametrize("storage", ["auto", "dynamic"])
@pytest.mark.parametrize("which", ["general", "pair"])
def test_cpp_agrees_with_the_numpy_oracle(storage, which):
    if which == "general":
        ex = paper_general(3)
        sc, dos, steps = ex.scenario, ex.dos, ex.steps
    else:
        sc, steps = pair(), 60
        dos = np.zeros(61, bool)
        dos[10:25] = True
    c = qcdos.simulate(sc, dos, steps, mode="unquantized", storage=storage)
    r = qcdos.simulate(sc, dos, steps, backend="reference", mode="unquantized")
    assert c.mode == "unquantized" and c.meta["kernel"].startswith("unquantized<")
    if storage == "auto":
        assert c.equals(r), "fixed-size double kernels must agree with the oracle bit for bit"
    else:
        for f in ("x", "xhat", "xtilde", "u"):
            np.testing.assert_allclose(getattr(c, f), getattr(r, f), rtol=1e-12, atol=1e-300)


def test_batch_summaries_equal_simulate_and_refusals():
    ex = paper_general()
    masks = qcdos.dos_families.fraction_masks(ex.steps, 0.3, range(6))
    many = qcdos.simulate_many(ex.scenario, masks, ex.steps, mode="unquantized", threads=2)
    for r in range(6):
        one = qcdos.batch.summarize(qcdos.simulate(ex.scenario, masks[r], ex.steps, mode="unquantized"))
        assert many["disagreement_final"][r] == one["disagreement_final"]
        assert many["overflow_count"][r] == 0
    with pytest.raises(ConfigError, match="link_loss"):
        qcdos.simulate(ex.scenario, None, 10, mode="unquantized", link_loss=0.1)
    with pytest.raises(ConfigError, match="jammed"):
        simulate_unquantized_reference(ex.scenario, np.ones(11, bool))


def test_a_study_selects_the_unquantized_baseline_on_the_same_masks(tmp_path):
    pytest.importorskip("pandas")
    from pathlib import Path

    from qcdos.study import parse_study, run_study

    examples = Path(__file__).resolve().parents[2] / "examples"
    data = {"name": "u", "scenario": "paper_general.toml", "study": {"steps": 60, "seeds": 8},
            "grid": {"R": [1, 5]}, "dos": {"family": "fraction", "fraction": [0.3], "burst": 2.0}}
    quantized = run_study(parse_study(data, "u.toml", base_dir=examples), tmp_path / "q", progress=False).table
    data["study"]["mode"] = "unquantized"
    exact = run_study(parse_study(data, "u.toml", base_dir=examples), tmp_path / "u", progress=False).table
    assert (exact["overflow_count"] == 0).all() and (quantized.loc[quantized["R"] == 1, "overflow_count"] > 0).any()
    # Same DoS masks in both; without a quantizer R plays no part.
    assert list(exact["dos_jammed_fraction"]) == list(quantized["dos_jammed_fraction"])
    r1, r5 = exact[exact["R"] == 1], exact[exact["R"] == 5]
    assert list(r1["disagreement_final"]) == list(r5["disagreement_final"])
