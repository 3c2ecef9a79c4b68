"""qcdos.adversary: budgets checked by qcdos.dos, reproducible searches, bit-for-bit replays, a planted weakness."""

from __future__ import annotations

import itertools
import json
import pathlib

import numpy as np
import pytest

import qcdos
from qcdos import cli
from qcdos.adversary import (Budget, Effort, attack, compare_random, load_attack, load_schedule, periodic_candidates, replay,
                             save_schedule, scores)
from qcdos.dos_families import budget_masks, fraction_masks
from qcdos.errors import ConfigError
from qcdos.examples import paper_general
from qcdos.scenario import Scenario

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
SMALL = Effort(max_period=8, population=64, generations=2, elite=4, threads=2, local_steps=1)


def planted_pair():
    """Two scalar agents x(k+1) = 1.2 x(k) + u(k), state measured, gamma2 = 1 < a: a jammed instant lets
    the encoder input grow by a/gamma2 = 1.2 while the zoom stands still. With x0 = (3, -2) the first
    instants carry the large initial disagreement: jamming k = 1 and 2 (and only that placement, see
    test_the_planted_weakness_is_unique) drives |chi(3)| = 1.2^3 * 3 = 5.18 past (2R+1) sigma = 4.5."""
    return Scenario(A=1.2, B=1.0, C=1.0, K=0.3, F=None, laplacian=[[1.0, -1.0], [-1.0, 1.0]], x0=[3.0, -2.0],
                    gamma1=0.9, gamma2=1.0, theta0=1.0, sigma=0.5, R=4, delta_t=0.1)


PLANT_STEPS = 40


def all_masks_with_two_jammed(steps):
    masks = [np.zeros(steps + 1, bool)]
    for jam in itertools.chain(((k,) for k in range(1, steps + 1)), itertools.combinations(range(1, steps + 1), 2)):
        m = np.zeros(steps + 1, bool)
        m[list(jam)] = True
        masks.append(m)
    return np.array(masks)


def test_the_planted_weakness_is_unique():
    # Brute force over every schedule the budget allows (at most 2 of 40 instants jammed).
    sc = planted_pair()
    masks = all_masks_with_two_jammed(PLANT_STEPS)
    traces = qcdos.simulate_many(sc, masks, PLANT_STEPS, mode="shared", summary=False, record=("xhat", "xtilde"),
                                 threads=2)
    peak, _, d = scores("saturation", traces, sc)
    saturating = np.flatnonzero(d["overflows"] > 0)
    assert [list(np.flatnonzero(masks[i])) for i in saturating] == [[1, 2]]
    assert peak[saturating[0]] > 1 and np.sort(peak)[-2] < 1


@pytest.mark.parametrize("periodic", [True, False])
def test_the_search_finds_the_planted_weakness_within_the_default_effort(periodic):
    sc = planted_pair()
    budget = Budget.fraction(2 / PLANT_STEPS, PLANT_STEPS, sc.delta_t)
    res = attack(sc, budget, "saturation", effort=Effort(periodic=periodic, threads=2))
    assert res.jammed_instants == [1, 2]
    assert res.details["overflows"] >= 1 and res.score > 1
    assert res.verification["admissible"] and res.verification["jammed_instants"] == 2
    # Random DoS at the same budget almost never finds it.
    rnd = compare_random(res, sc, 200, burst=1.0)
    assert rnd["max"] < 1 and rnd["reached"] == 0


def test_vectorised_budget_check_agrees_with_qcdos_dos():
    steps, dt = 100, 0.1
    paper = Budget.paper(2.0, 10 / 15, 0.5, 10 / 1.9, steps, dt)
    frac = Budget.fraction(0.19, steps, dt)
    rng = np.random.default_rng(3)
    masks = np.concatenate([
        fraction_masks(steps, 0.19, range(60), burst=1.5), fraction_masks(steps, 0.25, range(60), burst=4.0),
        budget_masks(steps, 2.0, 10 / 15, 0.5, 10 / 1.9, dt, range(40), p_start=0.6, p_continue=0.9),
        budget_masks(steps, 3.0, 10 / 15, 1.0, 10 / 1.9, dt, range(40), p_start=0.6, p_continue=0.9),
        rng.random((60, steps + 1)) < 0.2])
    masks[:, 0] = False
    masks[-5:, -3:] = True  # runs that reach the horizon (clipped there)
    for budget in (paper, frac):
        fast = budget.admissible(masks)
        slow = np.array([budget.verify(m)["admissible"] for m in masks])
        np.testing.assert_array_equal(fast, slow)
        assert fast.any() and not fast.all()
    # The greedy attacker of the budget family spends the budget exactly.
    greedy = budget_masks(steps, 2.0, 10 / 15, 0.5, 10 / 1.9, dt, [0])[0]
    assert paper.verify(greedy)["admissible"]


def test_periodic_candidates_are_admissible_distinct_and_labelled():
    budget = Budget.fraction(0.1, 50, 0.1)
    masks, labels = periodic_candidates(budget, 10)
    assert len(masks) == len(labels) and budget.admissible(masks).all()
    assert len(np.unique(np.packbits(masks, axis=1), axis=0)) == len(masks)
    k = np.arange(51)
    for m, lab in zip(masks[:: max(1, len(masks) // 50)], labels[:: max(1, len(masks) // 50)]):
        if "period" in lab:
            want = ((k - lab["phase"]) % lab["period"] < lab["burst"]) & (k >= 1)
        else:
            want = (k >= lab["start"]) & (k < lab["start"] + lab["length"])
        np.testing.assert_array_equal(m, want)


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["disagreement", "saturation", "time"])
def test_attack_is_reproducible_admissible_and_replays_bit_for_bit(objective):
    ex = paper_general()
    budget = Budget.fraction(0.19, ex.steps, ex.scenario.delta_t)
    a = attack(ex.scenario, budget, objective, effort=SMALL)
    b = attack(ex.scenario, budget, objective, effort=SMALL)
    np.testing.assert_array_equal(a.mask, b.mask)
    assert a.score == b.score and a.candidates == b.candidates
    assert budget.verify(a.mask)["admissible"] and a.mask.sum() <= 19
    # The search never loses what stage 1 found, and the history does not decrease.
    assert np.all(np.diff(a.history) >= 0) and a.score >= a.periodic["score"]
    one = replay(a, ex.scenario)
    batch = qcdos.simulate_many(ex.scenario, a.mask[None, :], ex.steps, mode="shared", summary=False)[0]
    assert one.equals(batch)
    # The score the search reports is the replay's.
    p, _, _ = scores(objective, [one], ex.scenario)
    if objective == "disagreement":
        assert a.score == pytest.approx(np.log10(qcdos.summarize(one)["ratio_resolved"]), rel=1e-12)
    else:
        assert a.score == p[0]


def test_open_loop_scores_the_mean_over_initial_states_and_unquantized_runs():
    ex = paper_general()
    budget = Budget.fraction(0.1, 60, ex.scenario.delta_t)
    eff = Effort(max_period=4, population=16, generations=1, elite=2, x0_samples=3, threads=2)
    res = attack(ex.scenario, budget, "time", closed_loop=False, effort=eff, C_x0=1.0)
    assert res.simulations > res.candidates  # three runs per schedule
    un = attack(ex.scenario, budget, "disagreement", mode="unquantized", effort=eff)
    assert un.details["overflows"] == 0 and np.isnan(un.details["peak"])
    assert replay(un, ex.scenario).mode == "unquantized"


def test_saved_schedule_round_trips(tmp_path):
    ex = paper_general()
    res = attack(ex.scenario, Budget.fraction(0.05, 40, 0.1), "saturation",
                 effort=Effort(max_period=4, population=8, generations=1, elite=2, threads=2))
    save_schedule(res, tmp_path / "w.toml")
    np.testing.assert_array_equal(load_schedule(tmp_path / "w.toml"), res.mask)


def test_bad_inputs_name_the_argument():
    ex = paper_general()
    b = Budget.fraction(0.1, 50, 0.1)
    with pytest.raises(ConfigError, match="objective"):
        attack(ex.scenario, b, "chaos")
    with pytest.raises(ConfigError, match="objective"):
        attack(ex.scenario, b, "saturation", mode="unquantized")
    with pytest.raises(ConfigError, match="budget.fraction"):
        Budget.fraction(1.5, 50, 0.1)
    with pytest.raises(ConfigError, match="budget.T"):
        Budget.paper(1.0, 1.0, 0.5, 0.5, 50, 0.1)
    with pytest.raises(ConfigError, match="attack.population"):
        Effort(population=1)
    with pytest.raises(ConfigError, match="budget"):
        attack(ex.scenario, Budget.fraction(0.1, 50, 0.2), "time")


def test_cli_attack_writes_and_replays(tmp_path, capsys):
    scen = tmp_path / "scen.toml"
    scen.write_text((EXAMPLES / "paper_general.toml").read_text())
    cfg = tmp_path / "a.toml"
    cfg.write_text('scenario = "scen.toml"\nname = "a"\nsteps = 50\n[budget]\nfraction = 0.1\n'
                   '[attack]\nobjective = "time"\nmax_period = 4\npopulation = 16\ngenerations = 1\nelite = 2\n'
                   '[random]\nseeds = 20\n')
    assert cli.main(["attack", str(cfg), "--out", str(tmp_path / "o")]) == 0
    data = json.loads((tmp_path / "o" / "report.json").read_text())
    assert data["replay_identical"] and data["saved_mask_matches"]
    assert (tmp_path / "o" / "worst.npz").exists() and "adversary" in (tmp_path / "o" / "report.md").read_text()
    cfg.write_text('scenario = "scen.toml"\n[budget]\nfraction = 0.1\n[attack]\nobjective = "nope"\n')
    assert cli.main(["attack", str(cfg), "--out", str(tmp_path / "p")]) == 1
    assert "attack.objective" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("attack_*.toml")), ids=lambda p: p.name)
def test_shipped_attack_files_load(path):
    spec = load_attack(path)
    assert spec.budget.steps == spec.steps and spec.example.scenario.N >= 4


def test_objectives_match_hand_computed_values():
    # Time to consensus of an unquantized scalar pair without DoS: D(k)/D(0) = a (a - 2K)^(k-1)
    # (test_unquantized.py derives it) = 1.1 * 0.5^(k-1), first below 1e-2 at k = 8, and stays there.
    pair = Scenario(A=1.1, B=1.0, C=1.0, K=0.3, F=None, laplacian=[[1.0, -1.0], [-1.0, 1.0]], x0=[1.0, -1.0],
                    gamma1=0.8, gamma2=1.2, theta0=1.0, sigma=0.5, R=3, delta_t=0.1)
    tr = qcdos.simulate(pair, np.zeros(21, bool), 20, mode="unquantized")
    t, _, d = scores("time", [tr], pair)
    assert t[0] == 8 and d["ratio"][0] == pytest.approx(1.1 * 0.5 ** 19, rel=1e-9)
    # Saturation of the planted pair under the burst at k = 1, 2: u = 0 and theta = theta0 gamma2^2 = 1
    # until k = 3, so chi(3) = a^3 x0_1 / 1 = 1.2^3 * 3 and the peak is 5.184 / ((2R + 1) sigma) = 1.152.
    sc = planted_pair()
    m = np.zeros(PLANT_STEPS + 1, bool)
    m[[1, 2]] = True
    peak, overflows, _ = scores("saturation", [qcdos.simulate(sc, m, PLANT_STEPS, mode="shared")], sc)
    assert peak[0] == pytest.approx(1.2 ** 3 * 3 / 4.5, rel=1e-12) and overflows[0] >= 1
