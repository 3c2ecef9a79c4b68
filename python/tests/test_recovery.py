"""The loss-recovery protocol (docs/recovery.md) in the NumPy reference model.

Hand-derived cases (the issue's two agents with one lost packet, a receiver
whose radio is down, θ adoption, the compact profile's verification window),
the bound of docs/recovery.md on random runs, the reduction to the paper's
scheme without lost packets, and a second, naive implementation of the
protocol written below from the specification (one object per agent, plain
Python loops) that the vectorised reference must match bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import qcdos
from qcdos import examples
from qcdos.batch import CONSENSUS_THRESHOLD
from qcdos.errors import ConfigError
from qcdos.loss import ExplicitDrops, GilbertElliott, IidLoss, ReceiverDown, check_drops
from qcdos.reference import simulate_reference
from qcdos.scenario import Scenario

from golden_cases import GOLDEN

COUNTERS = ("losses", "stale_links", "recoveries", "refreshes", "adoptions", "partial_deliveries",
            "sync_mismatches", "copy_mismatches")


def two_agents(**kw) -> Scenario:
    """Agents a = 0 and b = 1, x(k+1) = x(k) + u(k), state measured; every scale is a power of two."""
    params = dict(A=1.0, B=1.0, C=1.0, K=0.25, laplacian=[[1, -1], [-1, 1]], x0=[3.0, -1.0],
                  gamma1=0.5, gamma2=2.0, theta0=4.0, sigma=0.5, R=5)
    params.update(kw)
    return Scenario(**params)


def counts(trace, k0, k1):
    return {name: getattr(trace, name)[k0:k1].tolist() for name in COUNTERS}


# ---------------------------------------------------------------------------
# Hand-derived cases
# ---------------------------------------------------------------------------

def test_two_agents_one_packet_b_to_a_lost_at_k5():
    """The issue's case, step by step (a = 0, b = 1; drop (k=5, sender b, receiver a)).

    k=5: a hears nothing: jammed (u_a = 0, theta_a zooms out to 0.5, its copy
         of b predicts and stays live); b hears a: success, theta_b = 0.125,
         its copy of a stores z_a(5) and guesses "a succeeded". Both copies are
         now wrong: 2 copy mismatches (used once, never again).
    k=6: a's header says last success 4 (b's copy believes 5), b's says 5
         (a's copy believes 4): both verifications fail -> both slots stale,
         2 sync mismatches, and each makes its own refresh due; both heard a
         packet: success with no slot in the control law (partial_delivery,
         u = 0); their packets of 6 had no request flag: theta zooms in.
    k=7: both packets are refreshes carrying the request flag: both copies
         reset to the sender's x~(6), theta(6) (theta_a = 0.25, theta_b =
         0.0625) and verified -> live again (2 recoveries), control resumes.
         The request flag does not change the zoom: every theta zooms in, own
         and copies (theta_a = 0.125, theta_b = 0.03125). b's copy of a holds
         theta_a = 0.125 > theta_b: b adopts it (epoch 1, refresh due); a's
         copy of b still holds b's old theta (1 copy mismatch until b's
         refresh). Each heard the other's request, but its own packet of 7
         was a refresh, which answered it: no refresh is due at a.
    k=8: b's refresh (its adoption) is the only one: every copy equals its
         sender, theta_a = theta_b = 0.0625, zooming in from then on.
    Bound: L = 5, D = 1: by the 5th non-jammed instant after L (k=10).
    """
    sc = two_agents()
    steps = 30
    t = simulate_reference(sc, np.zeros(steps + 1, bool), drops=[[5, 1, 0]])
    assert counts(t, 4, 11) == {
        "losses": [0, 1, 0, 0, 0, 0, 0],
        "stale_links": [0, 0, 2, 0, 0, 0, 0],
        "recoveries": [0, 0, 0, 2, 0, 0, 0],
        "refreshes": [0, 0, 0, 2, 1, 0, 0],
        "adoptions": [0, 0, 0, 1, 0, 0, 0],
        "partial_deliveries": [0, 0, 2, 0, 0, 0, 0],
        "sync_mismatches": [0, 0, 2, 0, 0, 0, 0],
        "copy_mismatches": [0, 2, 0, 1, 0, 0, 0],
    }
    for name in COUNTERS:  # nothing else happens in the run
        assert getattr(t, name).sum() == sum(counts(t, 4, 11)[name]), name
    theta_a = [4, 2, 1, 0.5, 0.25, 0.5, 0.25, 0.125, 0.0625, 0.03125]
    theta_b = [4, 2, 1, 0.5, 0.25, 0.125, 0.0625, 0.125, 0.0625, 0.03125]
    np.testing.assert_array_equal(t.theta[:10], theta_a)  # agent 0 = a
    np.testing.assert_array_equal(t.theta_max[:10], np.maximum(theta_a, theta_b))
    np.testing.assert_array_equal(t.theta_min[:10], np.minimum(theta_a, theta_b))
    np.testing.assert_array_equal(t.theta_max[7:], t.theta_min[7:])
    # one zoom-out (a's jammed instant 5) and zoom-ins otherwise: 4 * 2 * 0.5^7 at k = 8
    np.testing.assert_array_equal(t.theta[8:], 0.0625 * 0.5 ** np.arange(steps - 7))
    # a is jammed at 5 (u = 0) and has no slot in its control law at 6; so has b at 6
    np.testing.assert_array_equal(t.u[5:7, 0, 0], [0, 0])
    assert t.u[6, 1, 0] == 0
    assert t.u[5, 1, 0] != 0 and np.all(t.u[7, :, 0] != 0)
    # a's encoder predicted at 5 (jammed): x~_a(5) = A x~_a(4)
    assert t.xtilde[5, 0, 0] == t.xtilde[4, 0, 0]
    np.testing.assert_array_equal(t.link_losses, [[0, 1], [0, 0]])  # [receiver, sender]
    np.testing.assert_array_equal(t.link_recoveries, [[0, 1], [1, 0]])
    # the scheme then reaches consensus as without the loss (here exactly: delta = 0, which the
    # masked disagreement would hide as unresolved)
    d = t.disagreement(masked=False)
    assert d[-1] < CONSENSUS_THRESHOLD * d[0]


def test_receiver_down_hub_of_the_star():
    """The hub 0 of the paper's star hears nothing for 20 <= k < 25; the leaves hear it.

    k=20: the hub is jammed (u_0 = 0, theta_0 zooms out), its three slots
          stay live and predict ("the leaves were jammed too"); the leaves
          succeed and store the hub's z ("the hub succeeded"): all 6 copies
          are wrong (6 copy mismatches; the hub uses none: it is jammed).
    k=21: the hub's header says last success 19, the leaves' copies believe
          20: the leaves' 3 slots go stale (3 sync mismatches, 3 partial
          deliveries); each leaf makes its own refresh due (sent at 22, lost
          at the hub) and requests one from k=22 on, which the hub cannot
          hear until its radio is back.
    k=25: the hub hears the leaves (last success 24, its copies believe 19):
          its 3 slots go stale (6 stale slots; partial deliveries at the hub
          and the 3 leaves); it hears their requests, and its failed
          verifications make its own refresh due.
    k=26: the hub's refresh (with the request flag) brings the leaves' 3
          slots back; their copy holds the hub's larger theta (5 jammed
          instants), which the 3 leaves adopt. The hub still has no live slot
          (partial delivery). Every theta zoomed in: the request flags do not
          change the zoom. The leaves heard the hub's request and sent no
          refresh at 26: their refresh is due (also by their adoption).
    k=27: the leaves' refreshes bring the hub's 3 slots back (its packet of 27
          carries the request flag, which the leaves' own refreshes of 27
          answer: no further refresh). Every theta zooms in from the same
          value: every slot live, every copy equal, no adoption.
    Bound: L = 24, D = 2, so by the 6th non-jammed instant after L (k = 30).
    """
    ex = examples.paper_general()
    sc, steps = ex.scenario, 60
    t = simulate_reference(sc, np.zeros(steps + 1, bool), drops=ReceiverDown(0, 20, 25).drops(sc, steps))
    assert counts(t, 20, 30) == {
        "losses": [3, 3, 3, 3, 3, 0, 0, 0, 0, 0],
        "stale_links": [0, 3, 3, 3, 3, 6, 3, 0, 0, 0],
        "recoveries": [0, 0, 0, 0, 0, 0, 3, 3, 0, 0],
        "refreshes": [0, 0, 3, 0, 0, 0, 1, 3, 0, 0],
        "adoptions": [0, 0, 0, 0, 0, 0, 3, 0, 0, 0],
        "partial_deliveries": [0, 3, 3, 3, 3, 4, 1, 0, 0, 0],
        "sync_mismatches": [0, 3, 0, 0, 0, 3, 0, 0, 0, 0],
        "copy_mismatches": [6, 3, 3, 3, 3, 0, 0, 0, 0, 0],
    }
    for name in COUNTERS:
        assert getattr(t, name).sum() == sum(counts(t, 20, 30)[name]), name
    np.testing.assert_array_equal(t.u[20:25, 0], 0)
    assert np.all(t.theta[20:26] == t.theta_max[20:26])  # the hub zoomed out, above the leaves
    assert np.all(t.theta_max[20:26] > t.theta_min[20:26])
    assert np.all(t.theta_max[26:] == t.theta_min[26:])
    assert t.link_losses[0].tolist() == [0, 5, 5, 5] and t.link_losses[1:].sum() == 0
    np.testing.assert_array_equal(t.link_recoveries, [[0, 1, 1, 1], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]])
    d = t.disagreement()
    assert d[60] < CONSENSUS_THRESHOLD * d[0]


def test_adoption_zooms_out_to_the_largest_scale_around():
    """Leaf 1 misses the hub at 10..13 (receiver down): its theta zooms out above the others;
    the hub and then the other leaves adopt it (zoom out, never in), so the largest theta moves
    hop by hop before every theta ends equal, within the bound (last loss 13, D = 2: by k = 19)."""
    sc = examples.paper_general().scenario
    t = simulate_reference(sc, np.zeros(41, bool), drops=ReceiverDown(1, 10, 14).drops(sc, 40))
    assert t.adoptions.sum() >= 3  # at least the hub, then leaves 2 and 3
    # after the adoptions every theta is the largest one, zoomed in from then on
    settle = int(np.flatnonzero(t.adoptions)[-1]) + 1
    assert settle <= 13 + 2 + 4
    assert np.all(t.theta_max[settle:] == t.theta_min[settle:])
    # theta only ever left the zoom-in sequence upward: nobody's scale is below the no-loss one
    plain = simulate_reference(sc, np.zeros(41, bool))
    assert np.all(t.theta_min >= plain.theta)


def test_compact_profile_window():
    """A global DoS of W - 2 = 14 instants is the paper's scheme in the compact profile; 15 is not.

    After jammed 2..15 the first packet (k = 16) has age 15 < 16: verified.
    After jammed 2..16 the age at k = 17 is 16 = W: the verification window
    is exceeded, every slot goes stale and is refreshed (no packet was lost).
    The full profile (W = 256) stays the paper's scheme for both.
    """
    sc = examples.paper_general().scenario
    for last_jammed, compact_differs in ((15, False), (16, True)):
        jam = np.zeros(41, bool)
        jam[2:last_jammed + 1] = True
        full = simulate_reference(sc, jam, packet_profile="full")
        compact = simulate_reference(sc, jam, packet_profile="compact")
        assert full.sync_mismatches.sum() == 0 and full.stale_links.sum() == 0
        assert compact.equals(full) is not compact_differs
        if compact_differs:
            assert compact.sync_mismatches[last_jammed + 1] == 6
            assert compact.losses.sum() == 0
            # every agent failed a verification: each refreshes its own state at the next instant
            assert compact.stale_links[last_jammed + 1: last_jammed + 3].tolist() == [6, 0]
            assert compact.stale_links[last_jammed + 2:].sum() == 0


def test_drops_at_jammed_instants_change_nothing():
    sc = examples.paper_general().scenario
    jam = np.zeros(31, bool)
    jam[5:8] = True
    drops = [[6, 1, 0], [6, 0, 2], [7, 0, 3]]
    t = simulate_reference(sc, jam, drops=drops)
    assert t.equals(simulate_reference(sc, jam)) and t.losses.sum() == 0


def test_no_drops_is_the_stored_paper_scheme():
    """With drops empty the reference is the pre-protocol reference, bit for bit (stored traces)."""
    for name in ("paper_general", "paper_scalar"):
        ex = getattr(examples, name)(seed=0)
        stored = qcdos.Trace.from_npz(GOLDEN / f"{name}_reference.npz")
        t = simulate_reference(ex.scenario, ex.dos, ex.steps, drops=np.zeros((0, 3), np.int64))
        assert t.equals(stored)
        for c in COUNTERS:
            assert not getattr(t, c).any(), c
        np.testing.assert_array_equal(t.theta_max, t.theta)
        np.testing.assert_array_equal(t.theta_min, t.theta)


def test_reference_validates_drops_and_profile():
    sc = examples.paper_general().scenario
    with pytest.raises(ConfigError) as exc:
        simulate_reference(sc, np.zeros(11, bool), drops=[[3, 1, 2]])  # leaves 1, 2 not linked
    assert exc.value.field == "drops"
    with pytest.raises(ConfigError) as exc:
        simulate_reference(sc, np.zeros(11, bool), packet_profile="tiny")
    assert exc.value.field == "packet_profile"


# ---------------------------------------------------------------------------
# The bound, on random runs
# ---------------------------------------------------------------------------

def _diameter(sc: Scenario) -> int:
    indptr, indices, _ = sc.adjacency_lists()
    best = 0
    for s in range(sc.N):
        dist = {s: 0}
        frontier = [s]
        while frontier:
            nxt = []
            for i in frontier:
                for j in indices[indptr[i]:indptr[i + 1]]:
                    if int(j) not in dist:
                        dist[int(j)] = dist[i] + 1
                        nxt.append(int(j))
            frontier = nxt
        best = max(best, max(dist.values()))
    return best


def recovered_by(trace, D: int):
    """(instant by which the bound requires recovery, first instant from which all is in sync) or None."""
    lossy = np.flatnonzero(trace.losses)
    if not lossy.size:
        return None
    L = int(lossy[-1])
    open_ = np.flatnonzero(~trace.jammed[L + 1:]) + L + 1
    bound = int(open_[D + 3]) if open_.size > D + 3 else None
    synced = (trace.stale_links == 0) & (trace.copy_mismatches == 0) & (trace.theta_max == trace.theta_min)
    bad_after = np.flatnonzero(~synced[L:]) + L
    first_sync = int(bad_after[-1]) + 1 if bad_after.size else L
    return bound, first_sync


@pytest.mark.parametrize("model", [IidLoss(0.02), GilbertElliott(0.01, 0.3), ReceiverDown(2, 10, 30)],
                         ids=["iid", "burst", "down"])
def test_bound_holds_on_random_runs(model):
    ex = examples.paper_general()
    sc, steps = ex.scenario, 80
    D = _diameter(sc)
    assert D == 2
    for seed in range(8):
        dos = ex.dos if seed % 2 else np.zeros(steps + 1, bool)
        drops = model.drops(sc, 50, seed)  # losses stop at 50: the run must resync before 80
        drops = drops[drops[:, 0] <= 50]
        t = simulate_reference(sc, dos, steps, drops=drops)
        r = recovered_by(t, D)
        if r is None:
            continue
        bound, first_sync = r
        assert bound is not None and first_sync <= bound, (seed, bound, first_sync)


# ---------------------------------------------------------------------------
# The issue's first snippet
# ---------------------------------------------------------------------------

def _backends():
    return ["reference"] + (["cpp"] if _cpp_has_drops() else [])


@pytest.mark.parametrize("backend", ["reference", "cpp"])
def test_issue_snippet_link_loss_reaches_consensus_and_theta_stays_bounded(backend):
    """The issue's first snippet: ratio < 1e-2 by instant 85, theta bounded over 400 instants, and the
    trace reports losses and recoveries. (IidLoss(0.002) with seed 1 loses no packet of this 6-link
    star in the first 100 instants and one, 0 -> 1, at k = 222.)"""
    if backend not in _backends():
        pytest.skip("qcdos._core.simulate_network has no drops= keyword (firmware side not merged)")
    sc = examples.paper_general().scenario
    t = qcdos.simulate(sc, None, 100, backend=backend, link_loss=0.002, seed=1)
    d = t.disagreement()
    assert d[85] < CONSENSUS_THRESHOLD * d[0]
    t = qcdos.simulate(sc, None, 400, backend=backend, link_loss=0.002, seed=1)
    assert np.all(np.isfinite(t.theta_max)) and t.theta_max.max() == sc.theta0
    assert t.theta_max[400] < 1e-20
    assert t.losses.tolist() == [1 if k == 222 else 0 for k in range(401)]
    assert t.link_losses[1, 0] == 1 and t.link_losses.sum() == 1
    assert t.recoveries.sum() == t.link_recoveries.sum() > 0
    assert t.stale_links[230:].sum() == 0 and t.copy_mismatches[230:].sum() == 0
    assert np.all(t.theta_max[230:] == t.theta_min[230:])


@pytest.mark.parametrize("backend", ["reference", "cpp"])
def test_single_loss_at_45_still_reaches_consensus(backend):
    """One packet 0 -> 3 lost at k = 45: in the protocol's first version (no own refresh after a
    failed verification, so the leaf's copy of the hub stayed stale one instant longer) the
    disagreement outgrew the shrinking quantizer range after the resync, the encoders saturated
    from k = 50 and the run diverged; now the run recovers and reaches consensus. The zoom is the
    paper's (no zoom-out for the stale instants), so the leaf's correcting input saturates one
    index once, at k = 48 (this example runs at the edge of its range: without the loss it
    saturates at k = 83 and 100), and never again."""
    if backend not in _backends():
        pytest.skip("qcdos._core.simulate_network has no drops= keyword")
    sc = examples.paper_general().scenario
    t = qcdos.simulate(sc, None, 100, backend=backend, loss=[[45, 0, 3]])
    assert t.stale_links[52:].sum() == 0  # the protocol recovered ...
    assert np.argwhere(t.overflow).tolist() == [[48, 3]]  # one saturated instant, at the leaf, not the old run's
    d = t.disagreement()
    assert d[85] < CONSENSUS_THRESHOLD * d[0]  # ... and consensus is kept


def _cpp_has_drops() -> bool:
    from qcdos.simulate import core_supports_drops

    return core_supports_drops()


# ---------------------------------------------------------------------------
# A naive second implementation of docs/recovery.md
# ---------------------------------------------------------------------------

class _Slot:
    def __init__(self, sender, weight, n, theta0):
        self.sender, self.weight = sender, weight
        self.xt, self.theta, self.guard = [0.0] * n, theta0, False
        self.epoch, self.last, self.state = 0, 0, "live"


def naive_protocol(sc: Scenario, jammed, drops, profile="full"):
    """One dict per agent and one _Slot per neighbour, plain floats, loops in slot order."""
    W = {"full": 256, "compact": 16}[profile]
    A, B, C, K = (np.asarray(m, float).tolist() for m in (sc.A, sc.B, sc.C, sc.K))
    F = None if sc.F is None else np.asarray(sc.F, float).tolist()
    n, w, N = sc.n, sc.w, sc.N
    lap = np.asarray(sc.laplacian.toarray() if hasattr(sc.laplacian, "toarray") else sc.laplacian)
    g1, g2, sigma, R = sc.gamma1, sc.gamma2, sc.sigma, sc.R
    tiny = float(np.finfo(np.float64).tiny)
    huge = min(float(np.finfo(np.float64).max) / (2 * R + 1) / (2 * sigma), 1 / tiny)
    two_sigma = 2 * sigma
    lost = {tuple(r) for r in np.asarray(drops).reshape(-1, 3).tolist()}

    def mv(M, v):
        out = []
        for row in M:
            s = row[0] * v[0]
            for c in range(1, len(v)):
                s = s + row[c] * v[c]
            out.append(s)
        return out

    def clamp(t):
        return min(max(t, tiny), huge)

    def index(chi):
        from qcdos.reference import quantizer_index

        return int(quantizer_index(chi, R, sigma))

    agents = []
    for i in range(N):
        agents.append(dict(x=list(map(float, sc.x0[i])), xh=(list(map(float, sc.x0[i])) if F is None else [0.0] * n),
                           xt=[0.0] * n, u=[0.0] * w, theta=sc.theta0, guard=False, epoch=0, last=0, due=False,
                           slots=[_Slot(j, -lap[i, j], n, sc.theta0) for j in range(N) if j != i and lap[i, j] != 0]))
    steps = len(jammed) - 1
    out = {name: np.zeros(steps + 1, np.int64) for name in COUNTERS}
    xs, thetas = [], []
    for k in range(1, steps + 1):
        packets = []
        for i, ag in enumerate(agents):
            Bu = mv(B, ag["u"])
            xn = [a + b for a, b in zip(mv(A, ag["x"]), Bu)]
            if F is None:
                xhn = list(xn)
            else:
                innov = [a - b for a, b in zip(mv(C, ag["x"]), mv(C, ag["xh"]))]
                xhn = [(a + b) + c for a, b, c in zip(mv(A, ag["xh"]), Bu, mv(F, innov))]
            ag["x"], ag["xh"] = xn, xhn
            ag["Axt"] = mv(A, ag["xt"])
            ag["z"] = [index((xhn[c] - ag["Axt"][c]) / ag["theta"]) for c in range(n)]
            age = 0 if ag["last"] == 0 or k - ag["last"] >= W else k - ag["last"]
            ag["requesting"] = any(s.state != "live" for s in ag["slots"])
            pk = dict(z=ag["z"], epoch=ag["epoch"] % W, age=age, request=ag["requesting"],
                      refresh=(list(ag["xt"]), ag["theta"], ag["guard"]) if ag["due"] else None)
            out["refreshes"][k] += pk["refresh"] is not None
            ag["due"] = False
            packets.append(pk)
        for i, ag in enumerate(agents):  # receive
            ag["heard"], ag["req"], ag["mismatch"] = False, False, False
            for s in ag["slots"]:
                s.stored = False
                if jammed[k] or (k, s.sender, i) in lost:
                    out["losses"][k] += (not jammed[k])
                    continue
                pk = packets[s.sender]
                ag["heard"] = True
                ag["req"] |= pk["request"]
                if pk["refresh"] is not None:
                    s.xt, s.theta, s.guard = list(pk["refresh"][0]), pk["refresh"][1], pk["refresh"][2]
                    s.epoch, s.last, s.state = pk["epoch"], (k - pk["age"] if pk["age"] else 0), "live"
                if s.state == "stale":
                    continue
                window_ok = (k - s.last < W) if s.last else (k < W)
                if window_ok and (0 if s.last == 0 else k - s.last) == pk["age"] and s.epoch % W == pk["epoch"]:
                    s.state, s.stored = "live", True
                else:
                    s.state = "stale"
                    ag["mismatch"] = True
                    out["sync_mismatches"][k] += 1
        for i, ag in enumerate(agents):  # finish
            ok = ag["heard"]
            if ok:
                step = ag["theta"] * two_sigma
                ag["xt"] = [ag["Axt"][c] + step * ag["z"][c] for c in range(n)]
                ag["last"] = k
                ag["theta"] = clamp(g1 * ag["theta"])  # the request flag does not change the zoom
            else:
                ag["xt"] = ag["Axt"]
                ag["theta"] = clamp(g2 * ag["theta"])
            for s in ag["slots"]:
                if s.stored:
                    Ax = mv(A, s.xt)
                    step = s.theta * two_sigma
                    s.xt = [Ax[c] + step * packets[s.sender]["z"][c] for c in range(n)]
                    s.theta, s.last = clamp(g1 * s.theta), k
                elif s.state != "stale":
                    s.xt, s.theta = mv(A, s.xt), clamp(g2 * s.theta)
                    if ok:
                        s.state = "doubtful"
            if ok:
                c_ = [0.0] * n
                for s in ag["slots"]:
                    if s.stored:
                        c_ = [c_[r] + s.weight * (s.xt[r] - ag["xt"][r]) for r in range(n)]
                ag["u"] = mv(K, c_)
            else:
                ag["u"] = [0.0] * w
            live = [s.theta for s in ag["slots"] if s.state == "live"]
            if live and max(live) > ag["theta"]:
                ag["theta"] = max(live)
                ag["epoch"] += 1
                ag["due"] = True
                out["adoptions"][k] += 1
            # a request heard at k is answered by the own refresh of k if there was one
            ag["due"] |= (ag["req"] and packets[i]["refresh"] is None) or ag["mismatch"]
            stored = sum(s.stored for s in ag["slots"])
            out["partial_deliveries"][k] += ok and stored < len(ag["slots"])
        for i, ag in enumerate(agents):
            for s in ag["slots"]:
                out["stale_links"][k] += s.state != "live"
                out["recoveries"][k] += s.state == "live" and getattr(s, "was_not_live", False)
                s.was_not_live = s.state != "live"
                src = agents[s.sender]
                out["copy_mismatches"][k] += s.state == "live" and (s.xt != src["xt"] or s.theta != src["theta"])
        xs.append([list(ag["x"]) for ag in agents])
        thetas.append([ag["theta"] for ag in agents])
    return out, np.array(xs), np.array(thetas)


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_reference_matches_naive_protocol(seed):
    rng = np.random.default_rng(seed)
    ex = examples.paper_general()
    sc, steps = ex.scenario, 40
    if seed % 3 == 2:  # a path of 5 scalar agents, state measured
        L = np.diag([1.0, 2, 2, 2, 1])
        for i in range(4):
            L[i, i + 1] = L[i + 1, i] = -1.0
        sc = Scenario(A=1.05, B=1.0, C=1.0, K=0.3, laplacian=L, x0=rng.uniform(-1, 1, 5), gamma1=0.8,
                      gamma2=1.2, theta0=1.0, sigma=0.5, R=4)
    jam = rng.random(steps + 1) < 0.15
    jam[0] = False
    model = [IidLoss(0.08), GilbertElliott(0.05, 0.3), IidLoss(0.02) | ReceiverDown(1, 12, 17)][seed % 3]
    drops = model.drops(sc, steps, seed)
    profile = "compact" if seed % 2 else "full"
    t = simulate_reference(sc, jam, drops=drops, packet_profile=profile)
    naive, xs, thetas = naive_protocol(sc, jam, check_drops(drops, sc, steps), profile)
    assert t.losses.sum() > 0
    for name in COUNTERS:
        np.testing.assert_array_equal(getattr(t, name), naive[name], err_msg=name)
    np.testing.assert_array_equal(t.x[1:], xs)
    np.testing.assert_array_equal(t.theta_max[1:], thetas.max(axis=1))
    np.testing.assert_array_equal(t.theta_min[1:], thetas.min(axis=1))
    np.testing.assert_array_equal(t.theta[1:], thetas[:, 0])
