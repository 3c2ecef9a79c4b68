"""Conformance: the C++ simulator against the NumPy reference on random scenarios.

Scenarios are drawn by hypothesis (derandomized, so the run is deterministic):
n in 1..4, v <= n, N in 2..12 agents on random connected weighted graphs,
random DoS masks, and gains that meet the paper's assumptions: B = I, K = kappa I
with rho(J) = max_{i>=2, mu in eig(A)} |mu - kappa lambda_i| < 1, an observer
gain with rho(A - FC) = 0.5 (or F = None, measured state, C = I), gamma1 > rho(J),
gamma2 > rho(A). Both backends must produce the same index streams z (exactly)
and the same states to 1e-9 relative to the largest state magnitude.

With lost packets (the loss-recovery protocol of docs/recovery.md, implemented
independently by the firmware agent in faithful mode and by the NumPy
reference): random drops from every loss model of qcdos.loss, both packet
profiles, DoS masks with long jammed runs that exceed the compact profile's
verification window; the traces must be equal bit for bit (every array,
including the protocol's counters).
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import pytest

from qcdos.design import observer_gain, spectral_radius
from qcdos.errors import DesignError
from qcdos.loss import GilbertElliott, IidLoss, ReceiverDown
from qcdos.scenario import Scenario
from qcdos.simulate import core_supports_drops, simulate

STEPS = 60
REL_TOL = 1e-9
CONFORMANCE = settings(max_examples=40, deadline=None, derandomize=True,
                       suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


def _graph(N: int, rng) -> np.ndarray:
    W = np.zeros((N, N))
    for a in range(1, N):  # random spanning tree: connected
        b = int(rng.integers(a))
        W[a, b] = W[b, a] = rng.uniform(0.5, 2.0)
    extra = np.triu(rng.random((N, N)) < 0.3, 1) & (W == 0)
    W[extra] = rng.uniform(0.5, 2.0, int(extra.sum()))
    W = np.triu(W, 1)
    W = W + W.T
    return np.diag(W.sum(axis=1)) - W


@st.composite
def cases(draw, measured: bool):
    n = draw(st.integers(1, 4))
    v = n if measured else draw(st.integers(1, n))
    N = draw(st.integers(2, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    jam_p = draw(st.sampled_from([0.0, 0.1, 0.3]))
    R = draw(st.sampled_from([3, 10, 50]))
    theta0 = draw(st.sampled_from([1.0, 5.0]))
    rng = np.random.default_rng(seed)
    L = _graph(N, rng)
    lam = np.linalg.eigvalsh(L)[1:]
    mu = rng.uniform(0.95, 1.08, n)
    A = np.diag(mu) + np.triu(rng.uniform(-0.1, 0.1, (n, n)), 1)
    kappa = 2.0 * mu.mean() / (lam[0] + lam[-1])
    rho_J = max(spectral_radius(A - l * kappa * np.eye(n)) for l in lam)
    assume(rho_J < 0.97)
    if measured:
        C, F = np.eye(n), None
    else:
        C = rng.uniform(-1.5, 1.5, (v, n))
        try:
            F = observer_gain(A, C, 0.5)
        except DesignError:
            assume(False)
        assume(spectral_radius(A - F @ C) < 1)
    sc = Scenario(A=A, B=np.eye(n), C=C, K=kappa * np.eye(n), F=F, laplacian=L, x0=rng.uniform(-3, 3, (N, n)),
                  gamma1=max((1 + rho_J) / 2, 0.8), gamma2=1.05 * spectral_radius(A), theta0=theta0,
                  sigma=0.5, R=R)
    mask = rng.random(STEPS + 1) < jam_p
    mask[0] = False
    return sc, mask


def _check(sc: Scenario, mask: np.ndarray) -> None:
    ref = simulate(sc, mask, STEPS, backend="reference")
    cpp = simulate(sc, mask, STEPS, backend="cpp", mode="faithful")
    assert np.array_equal(cpp.jammed, mask) and np.array_equal(ref.jammed, mask)
    assert np.array_equal(cpp.z, ref.z)
    assert ref.z.any()  # the quantizer really was exercised
    assert np.array_equal(cpp.overflow, ref.overflow)
    scale = max(float(np.abs(ref.x).max()), float(np.abs(ref.xhat).max()), float(np.abs(ref.xtilde).max()))
    assert np.isfinite(scale)
    for field in ("x", "xhat", "xtilde", "u"):
        diff = np.abs(getattr(cpp, field) - getattr(ref, field)).max()
        assert diff <= REL_TOL * scale, (field, diff, scale)
    assert np.array_equal(cpp.theta, ref.theta)  # theta only multiplies by gamma1/gamma2
    assert not cpp.copy_mismatches.any()
    assert simulate(sc, mask, STEPS, mode="shared").equals(cpp)


@CONFORMANCE
@given(cases(measured=False))
def test_cpp_matches_reference_with_observer(case):
    _check(*case)


@CONFORMANCE
@given(cases(measured=True))
def test_cpp_matches_reference_measured_state(case):
    _check(*case)


# ----------------------------------------------------------------- lost packets

LOSSY_CONFORMANCE = settings(max_examples=12, deadline=None, derandomize=True,
                             suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
#: Explicit detection of the compiled simulator's loss interface (docs/recovery.md, the loss contract):
#: a build without ``drops=`` cannot run these tests, and they say so instead of passing.
needs_drops = pytest.mark.skipif(not core_supports_drops(),
                                 reason="qcdos._core.simulate_network has no drops= keyword: this build "
                                        "predates the loss-recovery protocol in faithful mode")


@st.composite
def lossy_cases(draw, measured: bool):
    sc, mask = draw(cases(measured))
    seed = draw(st.integers(0, 2**32 - 1))
    if draw(st.booleans()):  # a long jammed run: around the compact window (W = 16)
        start, length = draw(st.integers(2, 30)), draw(st.sampled_from([13, 14, 15, 16, 20]))
        mask[start:start + length] = True
    kind = draw(st.sampled_from(["iid", "burst", "down", "union"]))
    receiver = draw(st.integers(0, sc.N - 1))
    down_from = draw(st.integers(1, STEPS - 5))
    down = ReceiverDown(receiver, down_from, down_from + draw(st.integers(1, 10)))
    p = draw(st.sampled_from([0.01, 0.05, 0.2]))
    model = {"iid": IidLoss(p), "burst": GilbertElliott(p, 0.3), "down": down, "union": IidLoss(p) | down}[kind]
    drops = model.drops(sc, STEPS, seed)
    profile = draw(st.sampled_from(["full", "compact"]))
    wire = draw(st.sampled_from(["indices", "bytes"]))
    return sc, mask, drops, profile, wire


#: Every array of the trace.
LOSSY_FIELDS = ("x", "xhat", "xtilde", "u", "theta", "theta_max", "theta_min", "z", "overflow", "losses", "stale_links", "recoveries",
                "refreshes", "adoptions", "partial_deliveries", "sync_mismatches", "copy_mismatches",
                "link_losses", "link_recoveries", "jammed")


def _differing(a, b, names) -> list:
    return [name for name in names if not np.array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))]


def _check_lossy(sc: Scenario, mask: np.ndarray, drops: np.ndarray, profile: str, wire: str) -> None:
    ref = simulate(sc, mask, STEPS, backend="reference", loss=drops, packet_profile=profile)
    cpp = simulate(sc, mask, STEPS, backend="cpp", mode="faithful", loss=drops, packet_profile=profile, wire=wire)
    assert ref.z.any()
    assert _differing(cpp, ref, LOSSY_FIELDS) == []


@needs_drops
@LOSSY_CONFORMANCE
@given(lossy_cases(measured=False))
def test_cpp_matches_reference_with_lost_packets_observer(case):
    _check_lossy(*case)


@needs_drops
@LOSSY_CONFORMANCE
@given(lossy_cases(measured=True))
def test_cpp_matches_reference_with_lost_packets_measured_state(case):
    _check_lossy(*case)


@needs_drops
def test_cpp_theta_extremes_match_reference():
    from qcdos import examples

    sc = examples.paper_general().scenario
    for loss in (None, IidLoss(0.05)):
        ref = simulate(sc, None, 60, backend="reference", loss=loss, seed=3)
        cpp = simulate(sc, None, 60, loss=loss, seed=3)
        assert _differing(cpp, ref, ("theta_max", "theta_min")) == []


def test_reference_with_lost_packets_exercises_the_protocol():
    """The lossy strategy is not vacuous: over its examples the reference sees losses, stale slots,
    refreshes, recoveries and adoptions (the compact window alone is tested in test_recovery.py)."""
    seen = {name: 0 for name in ("losses", "stale_links", "refreshes", "recoveries", "adoptions")}

    @LOSSY_CONFORMANCE
    @given(lossy_cases(measured=False))
    def collect(case):
        sc, mask, drops, profile, _ = case
        ref = simulate(sc, mask, STEPS, backend="reference", loss=drops, packet_profile=profile)
        for name in seen:
            seen[name] += int(getattr(ref, name).sum() > 0)

    collect()
    assert all(v > 0 for v in seen.values()), seen
