"""Tests of qcdos.dos: the time-constrained DoS model of the paper's Section II-C.

Expected numbers are worked by hand in the comments; tolerances are stated.
"""

import json
import math
import tomllib

import numpy as np
import pytest

from qcdos.dos import DosFit, DosSchedule, DosStatistics, periodic, random_schedule
from qcdos.errors import ConfigError

DT = 0.1


def idx(mask):
    return np.flatnonzero(mask).tolist()


# --------------------------------------------------------------------------- construction


def test_pulses_are_points():
    s = DosSchedule([(0.3, 0.0), (0.75, 0.0)])
    # 0.3 = instant 3 (3*0.1 = 0.30000000000000004 is within the 1e-9*Delta tolerance);
    # 0.75 lies between instants 7 and 8, so the pulse jams no instant.
    assert idx(s.jammed(10, DT)) == [3]
    assert s.transitions(0.0, 1.0) == 2
    assert s.transitions(0.3, 0.3) == 1          # closed window holds the point
    assert s.transitions(0.31, 1.0) == 1
    assert s.jammed_time(0.0, 1.0) == 0.0        # pulses have zero measure
    assert len(s) == 2


def test_pulse_on_float_grid_point():
    # 7 * 0.1 = 0.7000000000000001 != 0.7, still the same instant by the tolerance rule
    assert idx(DosSchedule([(0.7, 0.0)]).jammed(10, DT)) == [7]


def test_interval_ends_floating_point():
    # [0.3, 0.5): instants 3, 4 (5*0.1 = 0.5 is the open end); 3*0.1 = 0.30000000000000004
    assert idx(DosSchedule([(0.3, 0.2)]).jammed(10, DT)) == [3, 4]
    # [0.1, 0.3): instants 1, 2 — 3*0.1 > 0.3 in floating point but is *on* the open end
    assert idx(DosSchedule([(0.1, 0.2)]).jammed(10, DT)) == [1, 2]
    # 0.7 - 0.4 = 0.29999999999999993: the end 0.4 + 0.3 is still instant 7 (excluded)
    assert idx(DosSchedule([(0.4, 0.7 - 0.4)]).jammed(10, DT)) == [4, 5, 6]


def test_instant_zero_never_jammed():
    s = DosSchedule([(0.0, 0.25)])
    assert s.jammed(5, DT).tolist() == [False, True, True, False, False, False]
    assert DosSchedule([(0.0, 0.0)]).jammed(3, DT).tolist() == [False] * 4
    assert DosSchedule.none().jammed(0, DT).tolist() == [False]


def test_back_to_back_intervals_merge():
    s = DosSchedule([(1.5, 0.5), (1.0, 0.5)])    # unsorted on purpose
    assert len(s) == 1
    np.testing.assert_allclose(s.intervals, [[1.0, 1.0]])
    assert s.transitions(0.0, 3.0) == 1          # DoS stays on at 1.5: no off/on there
    assert s.jammed_time(0.0, 3.0) == pytest.approx(1.0, abs=1e-15)
    assert idx(s.jammed(30, DT)) == list(range(10, 20))


def test_back_to_back_with_float_rounding_merges():
    # 0.1 + 0.2 = 0.30000000000000004 touches 0.3 within the 1e-12 relative tolerance
    s = DosSchedule([(0.1, 0.2), (0.3, 0.1)])
    assert len(s) == 1
    assert s.intervals[0, 1] == pytest.approx(0.3, abs=1e-15)
    assert s.transitions(0.0, 1.0) == 1


def test_intervals_ends_and_repr():
    s = DosSchedule.from_intervals([(1.0, 1.0), (3.0, 0.5)])
    assert s.intervals.shape == (2, 2)
    np.testing.assert_array_equal(s.ends, [2.0, 3.5])
    np.testing.assert_array_equal(s.starts, [1.0, 3.0])
    np.testing.assert_array_equal(s.lengths, [1.0, 0.5])
    assert repr(s) == "DosSchedule([(1.0, 1.0), (3.0, 0.5)])"
    assert "8 intervals" in repr(periodic(1.0, 0.5, 8.0))
    assert len(DosSchedule.none()) == 0 and DosSchedule.none().intervals.shape == (0, 2)
    s.intervals[0, 0] = 99.0                     # a copy: the schedule is unchanged
    assert s.starts[0] == 1.0
    with pytest.raises(ValueError):
        s.starts[0] = 5.0                        # read-only view


def test_union_and_scaled():
    a = DosSchedule([(1.0, 0.5)])
    b = DosSchedule([(1.5, 0.5), (4.0, 0.0)])
    u = a.union(b)
    np.testing.assert_allclose(u.intervals, [[1.0, 1.0], [4.0, 0.0]])
    np.testing.assert_allclose(a.scaled(2.0).intervals, [[2.0, 1.0]])
    with pytest.raises(ConfigError):
        a.union(DosSchedule([(1.2, 0.1)]))


# --------------------------------------------------------------------------- measurements


def test_windows_across_edges_and_inside():
    s = DosSchedule([(1.0, 1.0), (3.0, 0.5)])
    # [1.5, 3.2]: 0.5 s of the first interval, 0.2 s of the second; only h=3.0 inside
    assert s.jammed_time(1.5, 3.2) == pytest.approx(0.7, abs=1e-12)
    assert s.transitions(1.5, 3.2) == 1
    # window strictly inside an interval: all DoS, no transition
    assert s.jammed_time(1.2, 1.7) == pytest.approx(0.5, abs=1e-12)
    assert s.transitions(1.2, 1.7) == 0
    # [2, 3]: the open end 2 and the start point 3 have measure 0; h=3 counts
    assert s.jammed_time(2.0, 3.0) == 0.0
    assert s.transitions(2.0, 3.0) == 1
    assert s.transitions(1.0, 1.0) == 1 and s.jammed_time(1.0, 1.0) == 0.0
    assert s.jammed_time(0.0, 10.0) == pytest.approx(1.5, abs=1e-12)


def test_statistics_paper_general_example():
    # Hand-made: 15 bursts, 1.9 s of DoS in [0, 10]: 14 bursts of 0.1 s and one of 0.5 s.
    iv = [(0.5 + 0.6 * q, 0.1) for q in range(14)] + [(9.0, 0.5)]
    s = DosSchedule(iv)
    st = s.statistics(10.0, DT)
    assert isinstance(st, DosStatistics)
    assert st.n == 15
    assert st.jammed_time == pytest.approx(1.9, abs=1e-12)
    assert st.tau_D == pytest.approx(0.6667, abs=5e-5)   # 10/15
    assert 1.0 / st.T == pytest.approx(0.19, abs=1e-12)   # 1.9/10
    assert DT / st.tau_D == pytest.approx(0.15, abs=1e-12)
    assert st.level == pytest.approx(0.34, abs=1e-12)
    assert s.level(DT, 10.0) == pytest.approx(0.34, abs=1e-12)
    assert st.steps == 100
    # each 0.1 s burst starts at 0.5 + 0.6q = an instant, covers exactly one instant; the
    # 0.5 s burst [9.0, 9.5) covers 90..94: 14 + 5 = 19 instants
    assert st.jammed_instants == 19 and st.jammed_fraction == pytest.approx(0.19)
    assert st.max_consecutive_jammed == 5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_statistics_paper_scalar_example(seed):
    s = random_schedule(25.0, 28, 20.5, seed, DT)
    st = s.statistics(25.0, DT)
    assert st.n == 28
    assert st.jammed_time == pytest.approx(20.5, abs=1e-9)
    assert st.tau_D == pytest.approx(0.8929, abs=5e-5)   # 25/28
    assert st.T == pytest.approx(1.2195, abs=5e-5)       # 25/20.5
    assert st.level == pytest.approx(0.9320, abs=1e-9)   # 2.8/25 + 20.5/25
    assert st.steps == 250


def test_no_dos_statistics():
    st = DosSchedule.none().statistics(10.0, DT)
    assert st.n == 0 and st.jammed_time == 0.0
    assert math.isinf(st.tau_D) and math.isinf(st.T) and st.level == 0.0
    assert st.jammed_instants == 0 and st.max_consecutive_jammed == 0
    f = DosSchedule.none().fit(horizon=10.0, delta_t=DT)
    assert (f.eta, f.kappa) == (0.0, 0.0)


def test_max_consecutive_jammed():
    # [0.3,0.45) -> 3,4 ; [0.48,0.53) -> 5 ; [0.7,0.9) -> 7,8. Two bursts, one run of 3.
    s = DosSchedule([(0.3, 0.15), (0.48, 0.05), (0.7, 0.2)])
    assert idx(s.jammed(10, DT)) == [3, 4, 5, 7, 8]
    assert s.max_consecutive_jammed(10, DT) == 3
    assert s.transitions(0, 1) == 3
    assert s.max_consecutive_jammed(4, DT) == 2  # truncated at instant 4


# --------------------------------------------------------------------------- from_steps


def test_from_steps_hand_case():
    j = [False, True, True, False, True]
    s = DosSchedule.from_steps(j, DT)
    # runs 1..2 and 4..4 -> [0.1, 0.3) and [0.4, 0.5)
    np.testing.assert_allclose(s.intervals, [[0.1, 0.2], [0.4, 0.1]], atol=1e-15)
    assert s.transitions(0, 0.5) == 2
    assert s.jammed(4, DT).tolist() == j
    assert s.jammed_time(0, 0.5) == pytest.approx(0.3, abs=1e-15)
    assert len(DosSchedule.from_steps([False, False], DT)) == 0
    assert len(DosSchedule.from_steps(np.array([0, 1, 1]), DT)) == 1   # 0/1 ints accepted


@pytest.mark.parametrize("dt", [0.1, 0.01, 0.3, 1 / 3, 0.07, 2.5])
def test_from_steps_round_trip(dt):
    rng = np.random.default_rng(1234)
    for p in (0.1, 0.5, 0.9):
        j = rng.random(5001) < p
        j[0] = False
        s = DosSchedule.from_steps(j, dt)
        np.testing.assert_array_equal(s.jammed(5000, dt), j)
        # one interval per run of jammed instants, each charged one period per instant
        runs = int(np.sum(np.diff(np.concatenate(([0], j.astype(int)))) == 1))
        assert len(s) == runs
        assert s.jammed_time(0, 5001 * dt) == pytest.approx(dt * j.sum(), rel=1e-12)


# --------------------------------------------------------------------------- fitting


def test_fit_eta_hand_worked():
    # pulses at 1, 2, 2.5, 2.6; tau_D = 1. Excess (b-a+1) - (h_b - h_a):
    #   singles: 1;  [2,2.5]: 2-0.5 = 1.5;  [2.5,2.6]: 2-0.1 = 1.9;  [2,2.6]: 3-0.6 = 2.4
    #   [1,2]: 2-1 = 1;  [1,2.5]: 3-1.5 = 1.5;  [1,2.6]: 4-1.6 = 2.4   -> eta = 2.4
    s = DosSchedule([(1.0, 0.0), (2.0, 0.0), (2.5, 0.0), (2.6, 0.0)])
    assert s.fit_eta(1.0, 10.0, DT) == pytest.approx(2.4, abs=1e-12)
    # tau_D = inf: eta is the number of transitions in [Delta, horizon]
    assert s.fit_eta(math.inf, 10.0, DT) == 4.0
    # horizon 2.5 drops h=2.6: best is [2, 2.5] -> 1.5
    assert s.fit_eta(1.0, 2.5, DT) == pytest.approx(1.5, abs=1e-12)
    # a transition before Delta is in no window tau >= Delta: unchanged
    s2 = s.union(DosSchedule([(0.05, 0.0)]))
    assert s2.fit_eta(1.0, 10.0, DT) == pytest.approx(2.4, abs=1e-12)
    # an interval starting before Delta: its transition never counts
    assert DosSchedule([(0.0, 0.5), (1.0, 0.1)]).fit_eta(1.0, 10.0, DT) == 1.0


def test_fit_kappa_hand_worked():
    # [1,2), [2.5,3.5), [6,6.5); T = 2: gains len*(1-1/2) = 0.5, 0.5, 0.25; gap costs
    # gap/T = 0.25 (2 -> 2.5) and 1.25 (3.5 -> 6). Kadane: 0.5, 0.5+0.25 = 0.75,
    # 0.25 + max(0, 0.75-1.25) = 0.25 -> kappa = 0.75 (window [1, 3.5]: 2 - 2.5/2).
    s = DosSchedule([(1.0, 1.0), (2.5, 1.0), (6.0, 0.5)])
    assert s.fit_kappa(2.0, 10.0, DT) == pytest.approx(0.75, abs=1e-12)
    # T = inf: kappa is all the DoS time in [Delta, horizon] = 2.5
    assert s.fit_kappa(math.inf, 10.0, DT) == pytest.approx(2.5, abs=1e-12)
    # T <= 1: no window has positive excess (slope 1 - 1/T <= 0 inside DoS)
    assert s.fit_kappa(1.0, 10.0, DT) == 0.0
    # clipping: [0, 0.5) counts only from Delta (0.4 s -> 0.2); [9.8, 10.8) only to
    # the horizon 10 (0.2 s -> 0.1); the 9.3 s gap makes joining them worse -> 0.2
    c = DosSchedule([(0.0, 0.5), (9.8, 1.0)])
    assert c.fit_kappa(2.0, 10.0, DT) == pytest.approx(0.2, abs=1e-12)


def test_fit_defaults_use_own_averages():
    s = DosSchedule([(1.0, 1.0), (2.5, 1.0), (6.0, 0.5)])
    f = s.fit(horizon=10.0, delta_t=DT)
    assert isinstance(f, DosFit)
    assert f.tau_D == pytest.approx(10 / 3) and f.T == pytest.approx(4.0)
    # eta with tau_D = 10/3: [1, 6] gives 3 - 5*0.3 = 1.5; [1, 2.5]: 2 - 0.45 = 1.55 (max)
    assert f.eta == pytest.approx(1.55, abs=1e-12)
    # kappa with T = 4: gains 0.75, 0.75, 0.375; gap costs 0.125, 0.625
    # -> 0.75, 0.75 + 0.625 = 1.375, 0.375 + 0.75 = 1.125 -> 1.375
    assert f.kappa == pytest.approx(1.375, abs=1e-12)
    # explicit tau_D = 1: [1, 2.5] gives 2 - 1.5 = 0.5, [1, 6] 3 - 5 < 0 -> a single h: 1
    g = s.fit(1.0, 2.0, horizon=10.0, delta_t=DT)
    assert (g.eta, g.kappa) == (pytest.approx(1.0), pytest.approx(0.75))


def _dense_windows(s, horizon, dt, step):
    """n(tau,t) and |Xi(tau,t)| on all grid windows dt <= tau <= t <= horizon, by brute force."""
    grid = np.arange(dt, horizon + step / 2, step)
    h = s.starts
    le = np.searchsorted(h, grid, side="right")      # #h <= t
    lt = np.searchsorted(h, grid, side="left")       # #h < tau
    # cumulative DoS measure from 0 up to x, by direct summation
    X = np.array([np.sum(np.clip(np.minimum(s.ends, x) - s.starts, 0, None)) for x in grid])
    n = le[None, :] - lt[:, None]
    xi = X[None, :] - X[:, None]
    length = grid[None, :] - grid[:, None]
    valid = length >= -1e-12
    return n, xi, length, valid


@pytest.mark.parametrize("seed", range(6))
def test_fit_against_dense_sampling(seed):
    horizon, step = 6.0, 0.004
    s = random_schedule(horizon, 9, 2.2, seed, DT)
    # exercise the clipping at Delta: an interval [0.03, 0.13) straddling Delta = 0.1 when
    # there is room before the first burst, else a pulse at 0.02 (never in a window)
    extra = [(0.03, 0.1)] if s.starts[0] > 0.14 else [(0.02, 0.0)]
    s = s.union(DosSchedule(extra))
    n, xi, length, valid = _dense_windows(s, horizon, DT, step)
    for tau_D, T in [(0.4, 1.5), (0.8, 3.0), (horizon / 9, horizon / 2.2)]:
        eta = s.fit_eta(tau_D, horizon, DT)
        kappa = s.fit_kappa(T, horizon, DT)
        ex_n = np.where(valid, n - length / tau_D, -np.inf)
        ex_x = np.where(valid, xi - length / T, -np.inf)
        # exact sup dominates every sample (up to rounding) ...
        assert ex_n.max() <= eta + 1e-9
        assert ex_x.max() <= kappa + 1e-9
        # ... and the best sample is within the grid's reach: moving tau/t by < step
        # changes the excess by at most step/tau_D (n) or step (Xi) per end.
        assert ex_n.max() >= eta - 2 * step / tau_D - 1e-9
        assert ex_x.max() >= kappa - 2 * step - 1e-9
        # the assumptions hold with the fitted constants on every sampled window
        assert np.all(~valid | (n <= eta + length / tau_D + 1e-9))
        assert np.all(~valid | (xi <= kappa + length / T + 1e-9))


@pytest.mark.parametrize("seed", range(4))
def test_fit_equals_best_breakpoint_window(seed):
    # O(Q^2) check with the public measurement methods over all breakpoint windows
    horizon = 25.0
    s = random_schedule(horizon, 28, 20.5, seed, DT)
    tau_D, T = horizon / 28, horizon / 20.5
    pts = np.unique(np.clip(np.concatenate((s.starts, s.ends, [DT, horizon])), DT, horizon))
    best_n = best_x = 0.0
    for i, a in enumerate(pts):
        for b in pts[i:]:
            best_n = max(best_n, s.transitions(a, b) - (b - a) / tau_D)
            best_x = max(best_x, s.jammed_time(a, b) - (b - a) / T)
    assert s.fit_eta(tau_D, horizon, DT) == pytest.approx(best_n, abs=1e-9)
    assert s.fit_kappa(T, horizon, DT) == pytest.approx(best_x, abs=1e-9)


# --------------------------------------------------------------------------- generators


def test_periodic():
    s = periodic(1.0, 0.25, 5.0, phase=0.1)
    np.testing.assert_allclose(s.starts, [0.1, 1.1, 2.1, 3.1, 4.1])
    np.testing.assert_allclose(s.lengths, 0.25)
    assert s.transitions(0, 5) == 5 and s.jammed_time(0, 5) == pytest.approx(1.25)
    # instants: 0.1..0.35 -> 1,2,3 per period
    assert idx(s.jammed(20, DT)) == [1, 2, 3, 11, 12, 13]
    # duty 1 merges into one interval: no off/on transitions between periods
    full = periodic(1.0, 1.0, 3.0)
    assert len(full) == 1 and full.intervals[0, 1] == pytest.approx(3.0)
    pulses = periodic(0.5, 0.0, 2.0)
    np.testing.assert_allclose(pulses.intervals, [[0, 0], [0.5, 0], [1.0, 0], [1.5, 0]])
    assert len(periodic(1.0, 0.5, 1.0, phase=2.0)) == 0


SETTINGS = [(10.0, 15, 1.9), (25.0, 28, 20.5), (5.0, 1, 0.0), (3.0, 4, 0.0), (10.0, 40, 7.5)]


@pytest.mark.parametrize("horizon,q,J,placement",
                         [(*s, "continuous") for s in SETTINGS] + [(*s, "grid") for s in SETTINGS[:4]])
def test_random_schedule_hits_targets(horizon, q, J, placement):
    for seed in range(40):
        s = random_schedule(horizon, q, J, seed, DT, placement=placement)
        assert len(s) == q                           # nothing merged
        assert s.transitions(0, horizon) == q
        assert s.jammed_time(0, horizon) == pytest.approx(J, abs=1e-9)
        assert s.starts[0] >= DT and s.ends[-1] <= horizon
        assert np.all(s.starts[1:] > s.ends[:-1])    # disjoint and not touching
        x = s.lengths / DT
        if placement == "grid":
            # starts on the half grid; each burst covers round(l/Delta) instants (ties down)
            frac = s.starts / DT - 0.5
            np.testing.assert_allclose(frac, np.rint(frac), atol=1e-9)
            expect = np.ceil(x - 0.5 - 1e-9).astype(int)
        for k, (a, l) in enumerate(s.intervals):
            hits = int(DosSchedule([(a, l)]).jammed(int(horizon / DT) + 2, DT).sum())
            if placement == "grid":
                assert hits == expect[k]
            else:
                assert math.floor(x[k]) <= hits <= math.floor(x[k]) + 1


@pytest.mark.parametrize("horizon,q,J", [(10.0, 15, 1.9), (25.0, 28, 20.5)])
def test_random_schedule_grid_quantized(horizon, q, J):
    for seed in range(40):
        s = random_schedule(horizon, q, J, seed, DT, placement="grid", quantize_lengths=True)
        st = s.statistics(horizon, DT)
        assert st.n == q and st.jammed_time == pytest.approx(J, abs=1e-9)
        # exactly J/Delta jammed instants: 19 of 100, 205 of 250 (= 1/T exactly)
        assert st.jammed_instants == round(J / DT)
        np.testing.assert_allclose(s.lengths / DT, np.rint(s.lengths / DT), atol=1e-9)
        # a full Delta between bursts: runs of jammed instants == bursts with length > 0
        runs = int(np.sum(np.diff(np.concatenate(([0], s.jammed(st.steps, DT).astype(int)))) == 1))
        assert runs == int(np.count_nonzero(s.lengths > 0))


def test_random_schedule_without_delta_starts_at_zero_or_later():
    for seed in range(20):
        s = random_schedule(2.0, 5, 1.0, seed)
        assert s.starts[0] >= 0.0 and s.ends[-1] <= 2.0 and len(s) == 5
        assert s.jammed_time(0, 2.0) == pytest.approx(1.0, abs=1e-9)


def test_random_schedule_min_length_and_gap():
    s = random_schedule(25.0, 28, 20.5, 7, DT, min_length=0.3, min_gap=0.05)
    assert np.all(s.lengths >= 0.3 - 1e-12)
    assert np.all(s.starts[1:] - s.ends[:-1] >= 0.05 - 1e-12)
    g = random_schedule(25.0, 10, 5.0, 7, DT, placement="grid", min_gap=0.25)
    assert np.all(g.starts[1:] - g.ends[:-1] >= 0.25)


def test_random_schedule_reproducible():
    a = random_schedule(25.0, 28, 20.5, 42, DT)
    b = random_schedule(25.0, 28, 20.5, 42, DT)
    c = random_schedule(25.0, 28, 20.5, np.random.default_rng(42), DT)
    d = random_schedule(25.0, 28, 20.5, 43, DT)
    assert a == b == c
    assert a != d
    assert hash(a) == hash(b) and len({a, b, d}) == 2
    assert random_schedule(25.0, 28, 20.5, 42, DT, placement="grid") == \
        random_schedule(25.0, 28, 20.5, 42, DT, placement="grid")
    assert random_schedule(3.0, 0, 0.0, 1, DT) == DosSchedule.none()


# --------------------------------------------------------------------------- serialisation


def test_dict_json_toml_round_trip():
    s = random_schedule(10.0, 15, 1.9, 3, DT)
    d = s.to_dict()
    assert DosSchedule.from_dict(json.loads(json.dumps(d))) == s
    t = tomllib.loads("intervals = [[0.3, 0.2], [1.0, 0.0]]\n")
    assert DosSchedule.from_dict(t) == DosSchedule([(0.3, 0.2), (1.0, 0.0)])
    assert DosSchedule.from_dict({}) == DosSchedule.none()
    assert DosSchedule.none().to_dict() == {"intervals": []}


# --------------------------------------------------------------------------- validation


def _field(exc_info):
    assert isinstance(exc_info.value, ValueError)
    return exc_info.value.field


@pytest.mark.parametrize("intervals", [
    "abc",                              # not numbers
    [[1.0, 2.0, 3.0]],                  # wrong shape
    [1.0, 2.0],                         # 1-D
    [(math.nan, 1.0)],                  # start NaN
    [(-0.1, 1.0)],                      # negative start
    [(math.inf, 0.0)],                  # infinite start
    [(1.0, -0.5)],                      # negative length
    [(1.0, math.inf)],                  # infinite length
    [(1.0, 0.5), (1.2, 0.5)],           # overlap
    [(1.0, 0.5), (1.0, 0.2)],           # same start
    [(1.0, 0.0), (1.0, 0.5)],           # pulse at an interval's start
    [(1.0, 0.0), (1.0, 0.0)],           # duplicate pulse
    [(1.0, 0.5), (1.5, 0.0)],           # pulse on the open end
    [(1.0, 2.0), (1.5, 0.0)],           # pulse inside
])
def test_bad_intervals(intervals):
    with pytest.raises(ConfigError) as e:
        DosSchedule(intervals)
    assert _field(e) == "intervals"


def test_bad_interval_message_names_the_pair_and_plain_value():
    with pytest.raises(ConfigError, match=r"interval 2: length must be finite and >= 0, got -1\.0$"):
        DosSchedule([(0.0, 1.0), (2.0, 0.5), (4.0, -1.0)])
    with pytest.raises(ConfigError, match=r"interval 1: start must be finite and >= 0, got nan$"):
        DosSchedule([(0.0, 1.0), (math.nan, 0.5)])


def test_bad_discrete_arguments():
    s = DosSchedule([(0.3, 0.2)])
    cases = [
        (lambda: s.jammed(10, 0.0), "delta_t"),
        (lambda: s.jammed(10, -0.1), "delta_t"),
        (lambda: s.jammed(10, math.nan), "delta_t"),
        (lambda: s.jammed(-1, DT), "steps"),
        (lambda: s.jammed(2.5, DT), "steps"),
        (lambda: s.max_consecutive_jammed(True, DT), "steps"),
        (lambda: DosSchedule.from_steps([True, False], DT), "jammed"),
        (lambda: DosSchedule.from_steps([[False, True]], DT), "jammed"),
        (lambda: DosSchedule.from_steps([0, 2], DT), "jammed"),
        (lambda: DosSchedule.from_steps([False, True], 0.0), "delta_t"),
        (lambda: s.transitions(2.0, 1.0), "t"),
        (lambda: s.jammed_time(math.nan, 1.0), "tau"),
        (lambda: s.jammed_time(0.0, "1"), "t"),
        (lambda: s.statistics(0.0, DT), "horizon"),
        (lambda: s.level(DT, -1.0), "horizon"),
        (lambda: s.fit_eta(0.0, 10.0, DT), "tau_D"),
        (lambda: s.fit_kappa(-2.0, 10.0, DT), "T"),
        (lambda: s.fit_kappa(2.0, 0.05, DT), "horizon"),
        (lambda: s.fit(horizon=10.0, delta_t=0.0), "delta_t"),
        (lambda: s.scaled(0.0), "factor"),
        (lambda: s.union([(1.0, 1.0)]), "other"),
        (lambda: DosSchedule.from_dict({"intervals": [], "extra": 1}), "dos"),
        (lambda: DosSchedule.from_dict([[0.3, 0.2]]), "dos"),
        (lambda: DosSchedule.from_dict({"intervals": [[-1.0, 0.2]]}), "intervals"),
    ]
    for call, field in cases:
        with pytest.raises(ConfigError) as e:
            call()
        assert _field(e) == field


def test_bad_generator_arguments():
    cases = [
        (lambda: periodic(0.0, 0.5, 10.0), "period"),
        (lambda: periodic(1.0, 1.5, 10.0), "duty_cycle"),
        (lambda: periodic(1.0, -0.1, 10.0), "duty_cycle"),
        (lambda: periodic(1.0, 0.5, 0.0), "horizon"),
        (lambda: periodic(1.0, 0.5, 10.0, phase=-1.0), "phase"),
        (lambda: random_schedule(10.0, 15, 1.9, None, DT), "rng"),
        (lambda: random_schedule(10.0, 15, 1.9, -3, DT), "rng"),
        (lambda: random_schedule(10.0, 15, 1.9, 1.5, DT), "rng"),
        (lambda: random_schedule(0.0, 15, 1.9, 1, DT), "horizon"),
        (lambda: random_schedule(0.1, 1, 0.0, 1, DT), "horizon"),
        (lambda: random_schedule(10.0, -1, 1.9, 1, DT), "n_intervals"),
        (lambda: random_schedule(10.0, 2.0, 1.9, 1, DT), "n_intervals"),
        (lambda: random_schedule(10.0, 15, -1.0, 1, DT), "jammed_time"),
        (lambda: random_schedule(10.0, 15, 9.9, 1, DT), "jammed_time"),
        (lambda: random_schedule(10.0, 0, 1.0, 1, DT), "jammed_time"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, placement="uniform"), "placement"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, placement="grid"), "delta_t"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, 0.0), "delta_t"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, quantize_lengths=True), "quantize_lengths"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, placement="grid", quantize_lengths=1),
         "quantize_lengths"),
        (lambda: random_schedule(10.0, 15, 1.95, 1, DT, placement="grid", quantize_lengths=True),
         "jammed_time"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, min_gap=1.0), "n_intervals"),
        (lambda: random_schedule(10.0, 60, 5.0, 1, DT, placement="grid"), "n_intervals"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, min_length=0.2), "min_length"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, min_length=-0.2), "min_length"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, min_gap=-1.0), "min_gap"),
        (lambda: random_schedule(10.0, 15, 1.9, 1, DT, concentration=0.0), "concentration"),
    ]
    for i, (call, field) in enumerate(cases):
        with pytest.raises(ConfigError) as e:
            call()
        assert _field(e) == field, (i, field)


def test_grid_feasibility_is_deterministic():
    # worst case 75 + 39 + 2.5 = 116.5 slots > 100: rejected for every seed, before drawing
    for seed in range(5):
        with pytest.raises(ConfigError) as e:
            random_schedule(10.0, 40, 7.5, seed, DT, placement="grid")
        assert _field(e) == "n_intervals"
    # paper scalar setting: 205 + 27 + 2.5 = 234.5 <= 250 slots: accepted for every seed
    for seed in range(100):
        assert len(random_schedule(25.0, 28, 20.5, seed, DT, placement="grid")) == 28
