"""Firmware agents driven from Python: fixed vs run-time sizes, decoder copies,
call order and admission checks, shape validation."""

import numpy as np
import pytest

import qcdos

A2 = np.array([[1.1162, 0.1109], [0.2218, 1.1162]])
B2 = np.array([[0.1052, 0.0053], [0.0, 0.1052]])
C2 = np.array([[1.0, 2.0]])
K2 = 4.2 * np.eye(2)
F2 = np.array([[0.2757], [0.2134]])
STAR = {0: [1, 2, 3], 1: [0], 2: [0], 3: [0]}


def paper_model(storage="auto", **kw):
    params = dict(gamma1=0.85, gamma2=1.4, theta0=2.0, sigma=0.5, R=5)
    params.update(kw)
    return qcdos.AgentModel(A2, B2, C2, K2, F2, storage=storage, **params)


def run_network(model, graph, plants, steps, jammed, drop=None, rng=None):
    """Drive firmware agents with real packet bytes; returns per-instant records."""
    agents = {i: qcdos.Agent(model, i, nbs, [1.0] * len(nbs)) for i, nbs in graph.items()}
    for i, a in agents.items():
        a.start(plants[i].output)
    u = {i: np.zeros(model.w) for i in agents}
    packets_log, copies_ok, outcomes = [], True, []
    for k in range(1, steps + 1):
        packets = {}
        for i, a in agents.items():
            plants[i].step(u[i])
            a.measure(plants[i].output)
            a.prepare()
            packets[i] = a.packet()
        packets_log.append(packets)
        if not jammed[k]:
            for i, a in agents.items():
                for j in graph[i]:
                    if drop is None or not drop(k, i, j):
                        try:
                            received = a.receive(packets[j])
                            if received != "ok":  # heard without z: slot_stale, packet_sync_mismatch
                                outcomes.append(received)
                        except qcdos.PacketError as err:  # recorded, the agent stays consistent
                            outcomes.append(err.status)
        for i, a in agents.items():
            outcome, u[i] = a.finish()
            outcomes.append(outcome)
        for i, a in agents.items():
            for j in graph[i]:
                copies_ok &= np.array_equal(a.decoded(j), agents[j].own_decoded)
    return agents, packets_log, copies_ok, outcomes


def plants_for(x0, storage="auto"):
    return {i: qcdos.LinearPlant(A2, B2, C2, x0[i], storage=storage) for i in range(len(x0))}


X0 = np.array([[1.0, -2.0], [-1.5, 0.5], [2.0, 1.0], [-0.5, -1.0]])


def test_fixed_and_dynamic_give_identical_packets():
    jammed = np.zeros(101, bool)
    jammed[[5, 6, 7, 20, 21, 40, 41, 42, 43]] = True
    fixed = paper_model("fixed")
    dynamic = paper_model("dynamic")
    assert type(fixed).fixed_size and not type(dynamic).fixed_size
    _, log_f, ok_f, out_f = run_network(fixed, STAR, plants_for(X0, "fixed"), 100, jammed)
    agents_d, log_d, ok_d, out_d = run_network(dynamic, STAR, plants_for(X0, "dynamic"), 100, jammed)
    assert ok_f and ok_d
    assert out_f == out_d
    assert log_f == log_d  # byte-identical packet streams
    assert all(a.overflow_count == 0 for a in agents_d.values())


def test_scalar_fixed_and_dynamic_identical_measured_state():
    graph = {0: [1], 1: [0, 2], 2: [1]}
    x0 = [[1.0], [-0.7], [0.3]]
    logs = []
    for storage in ("fixed", "dynamic"):
        m = qcdos.AgentModel(1.1, 1.0, 1.0, 0.44, None, gamma1=0.67, gamma2=1.0962, theta0=1.0, sigma=0.5, R=19,
                             storage=storage)
        assert m.measured_state
        plants = {i: qcdos.LinearPlant(1.1, 1.0, 1.0, x0[i], storage=storage) for i in graph}
        jammed = np.zeros(61, bool)
        jammed[10:14] = True
        agents, log, ok, _ = run_network(m, graph, plants, 60, jammed)
        assert ok
        # x^ = x in the measured-state variant
        assert np.array_equal(agents[1].estimate, plants[1].state)
        logs.append(log)
    assert logs[0] == logs[1]


def test_decoder_copies_identical_over_long_random_runs():
    rng = np.random.default_rng(2024)
    n_agents = 8
    for trial in range(3):
        # random connected graph: a ring plus random chords
        graph = {i: {(i - 1) % n_agents, (i + 1) % n_agents} for i in range(n_agents)}
        for _ in range(4):
            i, j = rng.choice(n_agents, 2, replace=False)
            graph[i].add(j), graph[j].add(i)
        graph = {i: sorted(v) for i, v in graph.items()}
        model = paper_model("dynamic", theta0=5.0, R=7)
        x0 = rng.uniform(-3, 3, size=(n_agents, 2))
        plants = {i: qcdos.LinearPlant(A2, B2, C2, x0[i]) for i in range(n_agents)}
        jammed = rng.random(401) < 0.15
        jammed[0] = False
        agents, _, ok, outcomes = run_network(model, graph, plants, 400, jammed)
        assert ok, f"trial {trial}: decoder copies diverged"
        assert outcomes.count("jammed") == n_agents * int(jammed[1:].sum())
        thetas = {a.theta for a in agents.values()}
        assert len(thetas) == 1  # θ identical everywhere


def test_lost_packet_is_detected_refreshed_and_copies_realign():
    """docs/recovery.md on the star: the packet leaf 1 -> centre of instant 3 is lost. The leaf's copy of
    the centre guessed right; the centre's copy of the leaf is detected stale at instant 4, kept out of
    the control law, refreshed, and from then on every copy and every theta agree bit for bit."""
    model = paper_model()
    jammed = np.zeros(61, bool)
    agents, log, ok, outcomes = run_network(model, STAR, plants_for(X0), 60, jammed,
                                            drop=lambda k, i, j: (k, i, j) == (3, 0, 1))
    assert "partial_delivery" in outcomes
    assert agents[0].sync_mismatch_count == 1  # detected at the next packet, once
    assert agents[0].refresh_received_count >= 1 and agents[1].refresh_sent_count >= 1
    assert ok is False  # the one-instant wrong guess of the leaf (it stored z_0(3)) was visible
    assert agents[0].slot_states == ["live"] * 3 and agents[0].not_live_count == 0
    assert len({a.theta for a in agents.values()}) == 1
    for i, a in agents.items():
        for j, theta_j in zip(STAR[i], a.neighbour_thetas):
            assert np.array_equal(a.decoded(j), agents[j].own_decoded) and theta_j == agents[j].theta
    sizes = {len(p) for packets in log for p in packets.values()}
    assert sizes == {18, 44}  # normal and refresh packets (float64, full profile)


def test_compact_profile_agents_exchange_8_byte_packets():
    model = paper_model()
    a = qcdos.Agent(model, 0, [1], [1.0], profile="compact", config_id=6)
    b = qcdos.Agent(model, 1, [0], [1.0], profile="compact", config_id=6)
    full = qcdos.Agent(model, 2, [0], [1.0])
    assert (a.profile, a.config_id, a.verification_window, full.verification_window) == ("compact", 6, 16, 256)
    for ag in (a, b, full):
        ag.start([0.5])
        ag.measure([0.4])
        ag.prepare()
    assert len(a.packet()) == 8 and len(full.packet()) == 18
    assert b.receive(a.packet()) == "ok"
    with pytest.raises(qcdos.PacketError) as e:
        full.receive(a.packet())
    assert e.value.status == "packet_profile_mismatch"
    other = qcdos.Agent(model, 3, [0], [1.0], profile="compact", config_id=7)
    other.start([0.5])
    other.measure([0.4])
    other.prepare()
    with pytest.raises(qcdos.PacketError) as e:
        other.receive(a.packet())
    assert e.value.status == "packet_config_mismatch"
    for kw, field in [(dict(profile="compact", config_id=16), "config_id"), (dict(profile="big"), "profile"),
                      (dict(config_id=-1), "config_id")]:
        with pytest.raises(qcdos.ConfigError) as e:
            qcdos.Agent(model, 0, [1], [1.0], **kw)
        assert e.value.field == field
    with pytest.raises(qcdos.ConfigError) as e:
        qcdos.Agent(model, 300, [1], [1.0], profile="compact")
    assert e.value.field == "id"


def test_admission_rejections_and_call_order():
    model = paper_model()
    a = qcdos.Agent(model, 0, [1, 2], [1.0, 2.0])
    b = qcdos.Agent(model, 1, [0], [1.0])
    c = qcdos.Agent(model, 7, [0], [1.0])
    with pytest.raises(qcdos.AgentStateError) as e:
        a.prepare()
    assert e.value.status == "wrong_phase"  # configured by the constructor, but not started
    for ag in (a, b, c):
        ag.start([0.5])
    with pytest.raises(qcdos.AgentStateError):
        a.finish()
    for ag in (a, b, c):
        ag.measure([1.0])
        ag.prepare()
    with pytest.raises(qcdos.AgentStateError) as e:
        a.measure([1.0])
    assert e.value.status == "wrong_phase"
    pb = b.packet()
    longer = bytearray(pb + b"\0")
    crc = qcdos._core.crc16(bytes(longer[:-2]))
    longer[-2], longer[-1] = crc >> 8, crc & 0xFF
    checks = {
        "packet_unknown_sender": c.packet(),
        "packet_wrong_length": bytes(longer),
        "packet_bad_crc": pb[:-1] + bytes([pb[-1] ^ 1]),
        "packet_stale_step": qcdos.encode_packet(1, 5, b.outgoing_indices, 5),
        "packet_config_mismatch": qcdos.encode_packet(1, 1, b.outgoing_indices, 5, config_id=3),
        "packet_range_mismatch": qcdos.encode_packet(1, 1, [0, 0], 6),
    }
    for status, data in checks.items():
        with pytest.raises(qcdos.PacketError) as e:
            a.receive(data)
        assert e.value.status == status
    assert a.slot_states == ["live", "live"]  # refusals change nothing but the counter
    # Heard, but the age of its last success is not the one the copy expects: the slot becomes stale.
    assert a.receive(qcdos.encode_packet(1, 1, b.outgoing_indices, 5, last_success_age=1)) == "packet_sync_mismatch"
    assert a.slot_states == ["stale", "live"] and a.not_live_count == 1
    with pytest.raises(qcdos.PacketError) as e:
        a.receive(pb)
    assert e.value.status == "packet_repeated"
    assert a.rejected_count == len(checks) + 1 and a.sync_mismatch_count == 1
    outcome, u = a.finish()  # heard 1 of 2, stored none: a success, nothing in the control law
    assert outcome == "partial_delivery" and np.array_equal(u, np.zeros(2))
    assert a.slot_states == ["stale", "doubtful"] and a.last_success == 1


def test_packet_from_an_older_instant_is_stale():
    """Instant 2's packet held back by the channel and delivered at instant 3 is refused
    as packet_stale_step (not repeated: the receiver never accepted instant 2's packet,
    and its epoch and age would still verify for instant 2)."""
    model = paper_model()
    a = qcdos.Agent(model, 0, [1], [1.0])
    b = qcdos.Agent(model, 1, [0], [1.0])
    for ag, y in ((a, 0.5), (b, -0.5)):
        ag.start([y])

    def begin(k):
        for ag, y in ((a, 0.4), (b, -0.4)):
            ag.measure([y])
            ag.prepare()
        assert a.step == b.step == k
        return a.packet(), b.packet()

    pa1, pb1 = begin(1)
    a.receive(pb1)
    b.receive(pa1)
    assert a.finish()[0] == "ok" and b.finish()[0] == "ok"
    _, pb2 = begin(2)  # jammed: nothing delivered, the bytes of instant 2 are kept
    assert a.finish()[0] == "jammed" and b.finish()[0] == "jammed"
    pa3, pb3 = begin(3)
    assert (qcdos.decode_packet(pb2, 2, 5).step, qcdos.decode_packet(pb3, 2, 5).step) == (2, 3)
    rejected = a.rejected_count
    with pytest.raises(qcdos.PacketError) as e:
        a.receive(pb2)
    assert e.value.status == "packet_stale_step"
    # instant 1's packet was accepted at instant 1: the repeated check comes first
    with pytest.raises(qcdos.PacketError) as e:
        a.receive(pb1)
    assert e.value.status == "packet_repeated"
    assert a.rejected_count == rejected + 2 and a.sync_mismatch_count == 0
    a.receive(pb3)  # the current packet is still admitted: nothing changed on refusal
    b.receive(pa3)
    assert a.finish()[0] == "ok" and b.finish()[0] == "ok"
    np.testing.assert_array_equal(a.decoded(1), b.own_decoded)  # copies still agree


def test_shapes_are_checked_at_the_boundary():
    with pytest.raises(qcdos.ConfigError, match=r"A: expected shape \(2, 2\), got \(2, 3\)"):
        qcdos.AgentModel(np.ones((2, 3)), B2, C2, K2, F2, gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3)
    with pytest.raises(qcdos.ConfigError, match=r"B: expected shape \(2, any\), got \(3, 2\)"):
        qcdos.AgentModel(A2, np.ones((3, 2)), C2, K2, F2, gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3,
                         storage="dynamic")
    with pytest.raises(qcdos.ConfigError, match=r"K: expected shape \(2, 2\)"):
        qcdos.AgentModel(A2, B2, C2, np.ones((1, 2)), F2, gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3)
    with pytest.raises(qcdos.ConfigError, match=r"F: expected shape \(2, 1\)"):
        qcdos.AgentModel(A2, B2, C2, K2, np.ones((1, 2)), gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3)
    with pytest.raises(qcdos.ConfigError, match="C must be the identity"):
        qcdos.AgentModel(A2, B2, C2, K2, None, gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3)
    with pytest.raises(qcdos.ConfigError) as e:
        qcdos.AgentModel(A2, B2, C2, K2, F2, gamma1=1.2, gamma2=1.4, theta0=1, sigma=1, R=3)
    assert e.value.field == "gamma1"
    with pytest.raises(qcdos.ConfigError, match="NaN"):
        qcdos.AgentModel(A2 * np.nan, B2, C2, K2, F2, gamma1=0.5, gamma2=1.4, theta0=1, sigma=1, R=3)
    with pytest.raises(qcdos.ConfigError, match="storage"):
        qcdos.AgentModel(np.eye(3), np.eye(3), np.eye(3), np.eye(3), None, gamma1=0.5, gamma2=1.4, theta0=1,
                         sigma=1, R=3, storage="fixed")
    model = paper_model()
    agent = qcdos.Agent(model, 0, [1], [1.0])
    with pytest.raises(qcdos.ConfigError, match=r"y0: expected shape \(1, 1\), got \(2, 1\)"):
        agent.start([1.0, 2.0])
    with pytest.raises(qcdos.ConfigError) as e:
        qcdos.Agent(model, 0, [0], [1.0])
    assert e.value.field == "neighbours"
    with pytest.raises(qcdos.ConfigError) as e:
        qcdos.Agent(model, 0, [1, 2], [1.0])
    assert e.value.field == "weights"
    with pytest.raises(qcdos.ConfigError, match="more than 16"):
        qcdos.Agent(model, 0, list(range(1, 18)), [1.0] * 17)
    plant = qcdos.LinearPlant(A2, B2, C2, [1.0, 0.0])
    with pytest.raises(qcdos.ConfigError, match=r"u: expected shape \(2, 1\)"):
        plant.step([1.0])
