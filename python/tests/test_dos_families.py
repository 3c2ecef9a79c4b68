"""DoS families: exact statistics, budgets kept, reproducible per seed, uniform."""

import itertools

import numpy as np
import pytest
from scipy import stats

from qcdos import DosSchedule
from qcdos import dos_families as F
from qcdos.errors import ConfigError


def test_fraction_and_level_hit_their_targets_exactly():
    m = F.fraction_masks(200, 0.25, range(50), burst=4.0)
    st = F.mask_statistics(m)
    assert m.shape == (50, 201) and not m[:, 0].any()
    assert np.all(st["jammed_instants"] == 50) and np.all(st["bursts"] == round(50 / 4.0))
    assert len({r.tobytes() for r in m}) == 50  # different seeds, different masks
    lv = F.level_masks(200, 0.34, range(20), burst=19 / 15)
    st = F.mask_statistics(lv)
    assert np.all(st["level"] == 68 / 200)
    # The instant view agrees with the continuous-time measurement of DosSchedule.
    for row in lv[:5]:
        s = DosSchedule.from_steps(row, 0.1).statistics(20.0, 0.1)
        assert s.n == F.mask_statistics(row)["bursts"][0]


def test_random_family_has_the_papers_statistics():
    m = F.random_masks(100, 15, 1.9, 0.1, range(30))
    st = F.mask_statistics(m)
    assert np.all(st["bursts"] == 15) and np.all(st["jammed_instants"] == 19)
    assert np.allclose(st["level"], 0.34)
    with pytest.raises(ConfigError) as info:
        F.random_masks(100, 15, 1.95, 0.1, [0])
    assert info.value.field == "jammed_time"


def test_masks_depend_on_their_own_seed_only():
    a = F.fraction_masks(120, 0.3, [5, 6, 7])
    b = F.fraction_masks(120, 0.3, [7])
    assert np.array_equal(a[2], b[0])
    assert np.array_equal(F.budget_masks(80, 2, 1.0, 0.5, 3.0, 0.1, [9, 1], p_start=0.3)[0],
                          F.budget_masks(80, 2, 1.0, 0.5, 3.0, 0.1, [9], p_start=0.3)[0])


def test_compositions_are_uniform():
    # 6 instants, 2 jammed in 1 or 2 bursts: every such mask equally likely (chi-square).
    m = F.fraction_masks(6, 2 / 6, range(3000), burst=1.0)  # Q = 2 bursts of 1
    keys = [tuple(np.flatnonzero(r)) for r in m]
    expected = [c for c in itertools.combinations(range(1, 7), 2) if c[1] - c[0] > 1]
    counts = np.array([keys.count(c) for c in expected])
    assert counts.sum() == 3000  # nothing outside the support
    assert stats.chisquare(counts).pvalue > 1e-3


def test_periodic_masks():
    m = F.periodic_masks(20, 5, 2, [0], phase=1)[0]
    assert np.flatnonzero(m).tolist() == [1, 2, 6, 7, 11, 12, 16, 17]
    r = F.periodic_masks(50, 10, 3, range(40), phase=-1)
    assert len({row.tobytes() for row in r}) == 10  # every phase appears
    assert np.all(F.mask_statistics(r)["jammed_instants"] >= 12)


@pytest.mark.parametrize("eta,tau_D,kappa,T,p", [(1.0, 0.5, 0.3, 4.0, 1.0), (3.0, 0.8, 1.0, 2.5, 0.4),
                                                  (1.0, np.inf, 0.5, np.inf, 1.0)])
def test_budget_masks_keep_assumptions_1_and_2(eta, tau_D, kappa, T, p):
    dt, steps = 0.1, 300
    masks = F.budget_masks(steps, eta, tau_D, kappa, T, dt, range(10), p_start=p, p_continue=p)
    assert masks[:, 1:].any()
    for row in masks:
        fit = DosSchedule.from_steps(row, dt).fit(tau_D, T, horizon=steps * dt, delta_t=dt)
        assert fit.eta <= eta + 1e-9 and fit.kappa <= kappa + 1e-9
    if p == 1.0:  # the greedy attacker uses its whole time budget: more would break Assumption 2
        st = F.mask_statistics(masks[0])
        if np.isfinite(T):
            assert st["jammed_fraction"][0] > 1 / T - 0.05


@pytest.mark.parametrize("call,field", [
    (lambda: F.fraction_masks(100, 1.0, [0]), "fraction"),
    (lambda: F.fraction_masks(0, 0.1, [0]), "steps"),
    (lambda: F.fraction_masks(100, 0.1, [-1]), "seeds"),
    (lambda: F.level_masks(100, 1.2, [0]), "level"),
    (lambda: F.periodic_masks(100, 4, 5), "jammed"),
    (lambda: F.budget_masks(100, 1, 1, 1, 1.0, 0.1, [0]), "T"),
    (lambda: F.family_masks("bursty", {}, 10, 0.1, [0]), "dos.family"),
    (lambda: F.family_masks("fraction", {}, 10, 0.1, [0]), "dos.fraction"),
    (lambda: F.family_masks("fraction", {"fraction": 0.1, "phase": 2}, 10, 0.1, [0]), "dos.phase"),
    (lambda: F.family_masks("level", {"level": -0.1}, 10, 0.1, [0]), "dos.level"),
])
def test_bad_parameters_name_the_field(call, field):
    with pytest.raises(ConfigError) as info:
        call()
    assert info.value.field == field
