"""Loss models (qcdos.loss): realisations, their statistics and their validation."""

from __future__ import annotations

import numpy as np
import pytest

from qcdos import examples
from qcdos.errors import ConfigError
from qcdos.loss import (EMPTY_DROPS, ExplicitDrops, GilbertElliott, IidLoss, LossUnion, ReceiverDown, check_drops,
                        directed_links, realise)
from qcdos.scenario import Scenario

SC = examples.paper_general().scenario  # star on 4 agents, hub 0: 6 directed links


def _path(N: int) -> Scenario:
    L = np.diag([1.0] + [2.0] * (N - 2) + [1.0])
    for i in range(N - 1):
        L[i, i + 1] = L[i + 1, i] = -1.0
    return Scenario(A=1.0, B=1.0, C=1.0, K=0.3, laplacian=L, x0=np.linspace(-1, 1, N), gamma1=0.8, gamma2=1.2,
                    theta0=1.0, sigma=0.5, R=5)


def _is_valid(drops, scenario, steps):
    assert drops.dtype == np.int64 and drops.ndim == 2 and drops.shape[1] == 3
    check_drops(drops, scenario, steps)  # sorted, unique, existing links, instants in range: or it raises


def test_directed_links_follow_the_adjacency_lists():
    links = directed_links(SC)
    # receiver-major, senders ascending: the hub 0 hears 1, 2, 3; each leaf hears 0
    np.testing.assert_array_equal(links, [[1, 0], [2, 0], [3, 0], [0, 1], [0, 2], [0, 3]])


def test_iid_loss_rate_and_independence_from_links():
    steps = 4000
    d = IidLoss(0.1).drops(SC, steps, seed=3)
    _is_valid(d, SC, steps)
    n = steps * 6
    # binomial(24000, 0.1): sd = 46.5; 5 sd tolerance
    assert abs(d.shape[0] - 0.1 * n) < 5 * np.sqrt(n * 0.1 * 0.9)
    per_link = np.array([np.sum((d[:, 1] == s) & (d[:, 2] == r)) for s, r in directed_links(SC)])
    assert np.all(np.abs(per_link - 400) < 5 * np.sqrt(4000 * 0.09))
    # consecutive instants on one link are independent: P(lost at k+1 | lost at k) ~ p
    lost = np.zeros((steps + 2, 6), bool)
    lost[d[:, 0], [list(map(tuple, directed_links(SC))).index((s, r)) for s, r in d[:, 1:]]] = True
    both = np.sum(lost[1:-1] & lost[2:])
    assert abs(both / lost[1:-1].sum() - 0.1) < 0.03


def test_iid_loss_is_seeded_and_follows_its_documented_draw_order():
    a = IidLoss(0.2).drops(SC, 50, seed=7)
    np.testing.assert_array_equal(a, IidLoss(0.2).drops(SC, 50, seed=7))
    assert not np.array_equal(a, IidLoss(0.2).drops(SC, 50, seed=8))
    u = np.random.default_rng(7).random((50, 6))  # instant-major, links in directed_links order
    kk, ll = np.nonzero(u < 0.2)
    expected = np.column_stack([kk + 1, directed_links(SC)[ll]])
    np.testing.assert_array_equal(a, expected)
    assert IidLoss(0.0).drops(SC, 100).shape == (0, 3)
    assert IidLoss(1.0).drops(SC, 10).shape == (60, 3)


def test_gilbert_elliott_burst_statistics():
    ge = GilbertElliott(p_good_to_bad=0.02, p_bad_to_good=0.25)  # bursts of 4 instants on average
    assert ge.stationary_bad == pytest.approx(0.02 / 0.27)
    assert ge.loss_rate == pytest.approx(0.02 / 0.27)
    steps = 8000
    d = ge.drops(SC, steps, seed=11)
    _is_valid(d, SC, steps)
    rate = d.shape[0] / (steps * 6)
    assert abs(rate - ge.loss_rate) < 0.01
    # mean run length of consecutive losses on one link ~ 1 / p_bad_to_good = 4
    runs = []
    for s, r in directed_links(SC):
        ks = np.sort(d[(d[:, 1] == s) & (d[:, 2] == r), 0])
        breaks = np.flatnonzero(np.diff(ks) != 1)
        runs.extend(np.diff(np.concatenate([[-1], breaks, [ks.size - 1]])))
    assert abs(np.mean(runs) - 4.0) < 0.4
    # i.i.d. loss at the same rate has much shorter runs
    assert np.mean(runs) > 3 * (1 / (1 - ge.loss_rate))


def test_gilbert_elliott_draw_order_and_start():
    ge = GilbertElliott(0.3, 0.5, loss_good=0.1, loss_bad=0.9, start="good")
    d = ge.drops(SC, 30, seed=5)
    rng = np.random.default_rng(5)
    bad = np.zeros(6, bool)
    rows = []
    links = directed_links(SC)
    for k in range(1, 31):
        if k > 1:
            u = rng.random(6)
            bad = np.where(bad, ~(u < 0.5), u < 0.3)
        lost = rng.random(6) < np.where(bad, 0.9, 0.1)
        rows += [(k, *links[e]) for e in np.flatnonzero(lost)]
    np.testing.assert_array_equal(d, np.array(rows).reshape(-1, 3))
    # never bad: no loss with loss_good = 0
    assert GilbertElliott(0.0, 1.0, start="good").drops(SC, 100, seed=1).shape == (0, 3)


def test_receiver_down_loses_every_packet_to_that_agent_in_its_interval():
    d = ReceiverDown(0, 5, 8).drops(SC, 20)
    _is_valid(d, SC, 20)
    expected = [(k, s, 0) for k in (5, 6, 7) for s in (1, 2, 3)]
    np.testing.assert_array_equal(d, expected)
    assert ReceiverDown(2, 18, 40).drops(SC, 20).tolist() == [[18, 0, 2], [19, 0, 2], [20, 0, 2]]
    assert ReceiverDown(1, 4, 4).drops(SC, 20).shape == (0, 3)


def test_explicit_drops_sorted_unique_and_validated_per_triple():
    d = ExplicitDrops([(7, 0, 1), (3, 2, 0), (3, 1, 0), (7, 0, 1)]).drops(SC, 10)
    np.testing.assert_array_equal(d, [[3, 1, 0], [3, 2, 0], [7, 0, 1]])
    for bad, match in [([(0, 0, 1)], r"entry 0 \(0, 0, 1\)"), ([(1, 0)], "three integers"),
                       ([(1, 0, 1.5)], "three integers"), ([(1, -1, 0)], "numbered from 0"),
                       ([(1, 1, 1)], "itself"), (5, "iterable")]:
        with pytest.raises(ConfigError, match=match) as exc:
            ExplicitDrops(bad)
        assert exc.value.field == "drops"
    with pytest.raises(ConfigError, match=r"entry 1 \(2, 1, 2\).*not a neighbour") as exc:
        ExplicitDrops([(1, 0, 1), (2, 1, 2)]).drops(SC, 10)  # leaves 1 and 2 are not linked
    assert exc.value.field == "drops"
    with pytest.raises(ConfigError, match=r"entry 0 \(11, 0, 1\).*steps = 10"):
        ExplicitDrops([(11, 0, 1)]).drops(SC, 10)
    with pytest.raises(ConfigError, match="0..3"):
        ExplicitDrops([(1, 0, 7)]).drops(SC, 10)


def test_union_draws_members_in_order_from_one_generator():
    iid = IidLoss(0.05)
    down = ReceiverDown(3, 10, 13)
    u = (iid | down).drops(SC, 40, seed=2)
    _is_valid(u, SC, 40)
    a, b = iid.drops(SC, 40, seed=2), down.drops(SC, 40)
    expected = {tuple(r) for r in a} | {tuple(r) for r in b}
    assert {tuple(r) for r in u} == expected and len(u) == len(expected)
    # a union of unions is flat, and its realisation is that of its members in order
    three = LossUnion(iid | down, ExplicitDrops([(1, 0, 1)]))
    assert len(three.models) == 3
    assert (1, 0, 1) in {tuple(r) for r in three.drops(SC, 40, seed=2)}
    with pytest.raises(ConfigError) as exc:
        LossUnion()
    assert exc.value.field == "models"
    with pytest.raises(ConfigError, match="entry 1"):
        LossUnion(iid, "not a model")


@pytest.mark.parametrize("make, field", [
    (lambda: IidLoss(1.5), "p"), (lambda: IidLoss(-0.1), "p"), (lambda: IidLoss(True), "p"),
    (lambda: GilbertElliott(2, 0.1), "p_good_to_bad"), (lambda: GilbertElliott(0.1, -1), "p_bad_to_good"),
    (lambda: GilbertElliott(0.1, 0.1, loss_good=3), "loss_good"),
    (lambda: GilbertElliott(0.1, 0.1, loss_bad=float("nan")), "loss_bad"),
    (lambda: GilbertElliott(0.1, 0.1, start="bad"), "start"),
    (lambda: ReceiverDown(-1, 1, 2), "receiver"), (lambda: ReceiverDown(0, 0, 2), "start"),
    (lambda: ReceiverDown(0, 5, 4), "stop"), (lambda: ReceiverDown(0, 1.5, 4), "start"),
])
def test_model_parameters_are_validated_by_name(make, field):
    with pytest.raises(ConfigError) as exc:
        make()
    assert exc.value.field == field


def test_realisation_arguments_are_validated_by_name():
    with pytest.raises(ConfigError) as exc:
        ReceiverDown(4, 1, 2).drops(SC, 10)
    assert exc.value.field == "receiver"
    with pytest.raises(ConfigError) as exc:
        IidLoss(0.1).drops(SC, 10, seed=-1)
    assert exc.value.field == "seed"
    with pytest.raises(ConfigError) as exc:
        IidLoss(0.1).drops(SC, -1)
    assert exc.value.field == "steps"
    with pytest.raises(ConfigError) as exc:
        IidLoss(0.1).drops("star", 10)
    assert exc.value.field == "scenario"


@pytest.mark.parametrize("drops, match", [
    (np.array([[1, 0, 1]], float), "integer array"),
    (np.array([[1, 0]]), r"shape \(M, 3\)"),
    (np.array([[0, 0, 1]]), r"row 0 \(0, 0, 1\).*1..10"),
    (np.array([[11, 0, 1]]), "1..10"),
    (np.array([[2, 1, 2]]), "not a neighbour"),
    (np.array([[2, 0, 9]]), "0..3"),
    (np.array([[2, 0, 1], [1, 0, 1]]), "row 1 .* out of order"),
    (np.array([[2, 0, 2], [2, 0, 1]]), "out of order"),  # receiver 2 before receiver 1
    (np.array([[2, 0, 1], [2, 0, 1]]), "row 1 .* repeats"),
])
def test_check_drops_refuses_malformed_arrays(drops, match):
    with pytest.raises(ConfigError, match=match) as exc:
        check_drops(drops, SC, 10)
    assert exc.value.field == "drops"


def test_realise_accepts_models_arrays_and_none():
    assert realise(None, SC, 10) is EMPTY_DROPS
    arr = realise([[3, 2, 0], [3, 0, 1]], SC, 10)
    np.testing.assert_array_equal(arr, [[3, 2, 0], [3, 0, 1]])
    assert not arr.flags.writeable
    assert realise(np.zeros((0, 3), np.int64), SC, 10).shape == (0, 3)
    np.testing.assert_array_equal(realise(IidLoss(0.3), SC, 10, seed=4), IidLoss(0.3).drops(SC, 10, seed=4))
    with pytest.raises(ConfigError) as exc:
        realise(0.1, SC, 10)
    assert exc.value.field == "loss"


def test_models_work_on_larger_graphs():
    sc = _path(30)
    d = IidLoss(0.01).drops(sc, 300, seed=1)
    _is_valid(d, sc, 300)
    d = GilbertElliott(0.01, 0.3).drops(sc, 300, seed=1)
    _is_valid(d, sc, 300)
    d = ReceiverDown(15, 1, 301).drops(sc, 300)
    assert d.shape == (600, 3) and set(d[:, 1]) == {14, 16}


def test_a_loss_model_must_define_drops():
    from qcdos.loss_models import LossModel

    class Incomplete(LossModel):
        pass

    with pytest.raises(TypeError, match="drops"):
        Incomplete()
    with pytest.raises(TypeError):
        LossModel()
