// Agent behaviour: a full network run (consensus, copies identical, θ
// zooming), call-order errors and every admission (receive) rejection path.
#include <algorithm>
#include <array>
#include <cmath>

#include <cstdio>

#include "check.hpp"
#include "paper_network.hpp"

using qcdos::Status;

// Float runs are shorter: the common mode grows like rho(A)^k = 1.27^k and by
// k ~ 75 float no longer resolves x^ - A x~ at the scale theta (docs/reliability.md).
template <class S>
void network_run(int steps, S shrink) {
  qcdos_test::PaperNetwork<S> net;
  QCDOS_CHECK(net.setup() == Status::ok);
  const S d0 = (net.plants[0].state() - net.plants[1].state()).norm();
  S theta_prev = net.agents[0].theta();
  for (int k = 1; k <= steps; ++k) {
    const bool jammed = net.jammed_at(k);
    QCDOS_CHECK(net.step(jammed) == Status::ok);
    const S expected = theta_prev * (jammed ? S(1.4) : S(0.85));
    QCDOS_CHECK(net.agents[0].theta() == expected);
    theta_prev = net.agents[0].theta();
    for (int i = 0; i < 4; ++i) QCDOS_CHECK(net.agents[i].theta() == net.agents[0].theta());
  }
  QCDOS_CHECK_EQ(net.copy_mismatches, 0);
  const S d1 = (net.plants[0].state() - net.plants[1].state()).norm();
  if (!(d1 < shrink * d0)) std::printf("disagreement ratio %g\n", static_cast<double>(d1 / d0));
  QCDOS_CHECK(d1 < shrink * d0);
  for (int i = 0; i < 4; ++i) QCDOS_CHECK_EQ(net.agents[i].overflow_count(), 0u);
}

void rejections() {
  qcdos_test::PaperNetwork<double> net;
  QCDOS_CHECK(net.setup() == Status::ok);
  auto& centre = net.agents[0];
  typename qcdos_test::PaperNetwork<double>::AgentT::Input u;
  // Call order.
  QCDOS_CHECK(centre.prepare() == Status::wrong_phase);
  QCDOS_CHECK(centre.finish(u) == Status::wrong_phase);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), 12) == Status::wrong_phase);
  QCDOS_CHECK(net.step(false) == Status::ok);  // instant 1
  for (int i = 0; i < 4; ++i) {
    net.plants[i].step(net.u[i]);
    QCDOS_CHECK(net.agents[i].measure(net.plants[i].output()) == Status::ok);
    QCDOS_CHECK(!qcdos::is_error(net.agents[i].prepare()));
    QCDOS_CHECK(net.agents[i].write_packet(net.packets[i].data(), net.packets[i].size(), net.packet_length[i]) == Status::ok);
  }
  QCDOS_CHECK(centre.measure(net.plants[0].output()) == Status::wrong_phase);
  const std::uint32_t k = centre.step();
  QCDOS_CHECK_EQ(k, 2u);
  std::int32_t z[2] = {0, 0};
  // The leaf's packet for instant 2: epoch 0, its last success (instant 1) one instant ago.
  const qcdos::PacketHeader good = net.agents[1].outgoing_header();
  QCDOS_CHECK(good.epoch == 0 && good.age == 1 && !good.request && !good.refresh);
  auto with = [&](std::uint16_t sender, std::uint32_t step, std::uint8_t age) {
    qcdos::PacketHeader h = good;
    h.sender = sender;
    h.step = step;
    h.age = age;
    return h;
  };
  QCDOS_CHECK(centre.receive(with(9, k, 1), z) == Status::packet_unknown_sender);
  QCDOS_CHECK(centre.receive(with(1, k - 1, 1), z) == Status::packet_repeated);  // instant 1 already accepted
  QCDOS_CHECK(centre.receive(with(1, k + 5, 1), z) == Status::packet_stale_step);
  std::int32_t big[2] = {6, 0};
  QCDOS_CHECK(centre.receive(with(1, k, 1), big) == Status::packet_index_out_of_range);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), net.packet_length[1] - 1) == Status::packet_bad_crc);
  qcdos::PacketHeader refresh_header = with(1, k, 1);
  refresh_header.refresh = true;
  QCDOS_CHECK(centre.receive(refresh_header, z) == Status::invalid_argument);  // a refresh without its body
  // A packet of another network configuration or format is refused by name.
  std::array<std::uint8_t, 48> foreign{};
  std::size_t other_length = 0;
  const qcdos::PacketFormat other_config{qcdos::PacketProfile::full, 7};
  QCDOS_CHECK(qcdos::encode_packet<double>(other_config, with(2, k, 1), z, 2, 5, nullptr, foreign.data(), foreign.size(),
                                           other_length) == Status::ok);
  QCDOS_CHECK(centre.receive_packet(foreign.data(), other_length) == Status::packet_config_mismatch);
  QCDOS_CHECK(qcdos::encode_packet<double>(qcdos::PacketFormat{qcdos::PacketProfile::compact, 0}, with(2, k, 1), z, 2,
                                           5, nullptr, foreign.data(), foreign.size(), other_length) == Status::ok);
  QCDOS_CHECK(centre.receive_packet(foreign.data(), other_length) == Status::packet_profile_mismatch);
  QCDOS_CHECK(qcdos::encode_packet<double>(qcdos::PacketFormat{}, with(2, k, 1), z, 2, 6, nullptr, foreign.data(),
                                           foreign.size(), other_length) == Status::ok);
  QCDOS_CHECK(centre.receive_packet(foreign.data(), other_length) == Status::packet_range_mismatch);
  std::array<std::uint8_t, 48> longer{};  // one byte more behind a valid CRC: the wrong length
  std::copy(net.packets[1].begin(), net.packets[1].begin() + static_cast<std::ptrdiff_t>(net.packet_length[1]), longer.begin());
  const std::size_t longer_length = net.packet_length[1] + 1;
  const std::uint16_t crc = qcdos::crc16_ccitt(longer.data(), longer_length - 2);
  longer[longer_length - 2] = static_cast<std::uint8_t>(crc >> 8);
  longer[longer_length - 1] = static_cast<std::uint8_t>(crc & 0xFF);
  QCDOS_CHECK(centre.receive_packet(longer.data(), longer_length) == Status::packet_wrong_length);
  QCDOS_CHECK_EQ(centre.rejected_count(), 10u);
  QCDOS_CHECK(centre.heard_count() == 0 && centre.not_live_count() == 0);  // refusals change nothing else
  // Heard, but its age says the copy missed something: the slot becomes stale (not an error).
  QCDOS_CHECK(centre.receive(with(1, k, 2), z) == Status::packet_sync_mismatch);
  QCDOS_CHECK(!qcdos::is_error(Status::packet_sync_mismatch));
  QCDOS_CHECK(centre.neighbour(0)->state == qcdos::SlotState::stale);
  QCDOS_CHECK_EQ(centre.sync_mismatch_count(), 1u);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), net.packet_length[1]) == Status::packet_repeated);
  QCDOS_CHECK_EQ(centre.rejected_count(), 11u);
  QCDOS_CHECK(centre.heard_count() == 1 && centre.stored_count() == 0);
  // Heard one of three, stored none: a success (theta zooms in), but nothing
  // enters the control law (u = 0); the slots without a packet are doubtful.
  const double theta = centre.theta();
  QCDOS_CHECK(centre.finish(u) == Status::partial_delivery);
  QCDOS_CHECK(u.isZero(0.0));
  QCDOS_CHECK(centre.theta() == theta * 0.85);
  QCDOS_CHECK_EQ(centre.partial_count(), 1u);
  QCDOS_CHECK(centre.neighbour(1)->state == qcdos::SlotState::doubtful &&
              centre.neighbour(2)->state == qcdos::SlotState::doubtful);
  QCDOS_CHECK_EQ(centre.not_live_count(), 3u);
  QCDOS_CHECK_EQ(centre.last_success(), 2u);
  // A leaf that got its only neighbour's packet succeeds.
  QCDOS_CHECK(net.agents[1].receive_packet(net.packets[0].data(), net.packet_length[0]) == Status::ok);
  QCDOS_CHECK(net.agents[1].finish(u) == Status::ok);
  // Configuration refusals leave the agent as it was (a leaf, mid-instant).
  auto& leaf = net.agents[2];
  const auto phase = leaf.phase();
  const std::size_t count = leaf.neighbour_count();
  const std::uint16_t nb_id = leaf.neighbour(0)->id;
  const double nb_weight = leaf.neighbour(0)->weight, theta2 = leaf.theta();
  const auto nb_copy = leaf.neighbour(0)->decoder.value();
  const auto own = leaf.own_decoded();
  const auto estimate = leaf.estimate();
  const std::uint16_t self[1] = {2};
  const double w[1] = {1.0};
  const double wneg[1] = {-1.0};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, self, w, 1) == Status::invalid_argument);
  const std::uint16_t other[1] = {0};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, other, wneg, 1) == Status::invalid_argument);
  const std::uint16_t many[5] = {0, 1, 3, 4, 5};
  const double w5[5] = {1, 1, 1, 1, 1};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, many, w5, 5) == Status::too_many_neighbours);
  QCDOS_CHECK_EQ(leaf.step(), 2u);
  QCDOS_CHECK(leaf.phase() == phase);
  QCDOS_CHECK_EQ(leaf.id(), 2u);
  QCDOS_CHECK_EQ(leaf.neighbour_count(), count);
  QCDOS_CHECK_EQ(leaf.neighbour(0)->id, nb_id);
  QCDOS_CHECK(leaf.neighbour(0)->weight == nb_weight && leaf.theta() == theta2);
  QCDOS_CHECK(leaf.neighbour(0)->decoder.value() == nb_copy && leaf.own_decoded() == own && leaf.estimate() == estimate);
  // A slot past the last neighbour (and far past the capacity) is nullptr, not a read out of range.
  QCDOS_CHECK(leaf.neighbour(count) == nullptr && leaf.neighbour(1000) == nullptr);
  QCDOS_CHECK(leaf.neighbours_end() - leaf.neighbours_begin() == static_cast<std::ptrdiff_t>(count));
  // …and it still closes the instant normally with its centre's packet.
  QCDOS_CHECK(leaf.receive_packet(net.packets[0].data(), net.packet_length[0]) == Status::ok);
  QCDOS_CHECK(leaf.finish(u) == Status::ok);
}


// The case: two agents, the packet b -> a of instant 5 dropped. The
// loss is detected at the next packet (instant 6, both ways: a's copy of b and
// b's copy of a both guessed wrong), the stale slots stay out of the control
// law, each failed verification makes the detecting agent's own refresh due
// (instant 7, with the request flag; the zoom is the paper's, in on every
// success), b adopts a's larger theta at 7 (a was jammed at 5) and announces it
// with its refresh at 8, and the requests heard at 7 ask for nothing more (each
// side's packet of 7 was a refresh); from then on
// every copy equals its sender's state bit for bit and both theta are equal,
// within the bound of docs/recovery.md (D + 4 = 5 non-jammed instants after
// the loss, D = 1).
void recovery_after_one_lost_packet() {
  using Net = qcdos_test::PaperNetwork<double>;
  using AgentT = Net::AgentT;
  Net net;
  QCDOS_CHECK(net.setup() == Status::ok);  // the model; agents 0 and 1 are reconfigured as a pair below
  AgentT a, b;
  const std::uint16_t to_b[1] = {1}, to_a[1] = {0};
  const double one[1] = {1.0};
  QCDOS_CHECK(a.configure(&net.model, 0, to_b, one, 1) == Status::ok);
  QCDOS_CHECK(b.configure(&net.model, 1, to_a, one, 1) == Status::ok);
  // The plants of agents 0 and 1 of the fixture (x(0) = (1, -2) and (-1.5, 0.5)), not stepped yet.
  Net::Plant& pa = net.plants[0];
  Net::Plant& pb = net.plants[1];
  QCDOS_CHECK(a.start(pa.output()) == Status::ok && b.start(pb.output()) == Status::ok);
  AgentT::Input ua, ub;
  ua.setZero();
  ub.setZero();
  const double d0 = (pa.state() - pb.state()).norm();
  std::array<std::uint8_t, 48> bytes_a{}, bytes_b{};
  std::size_t len_a = 0, len_b = 0;
  auto copies_equal = [&]() {
    const auto& ca = *a.neighbour(0);  // a's copy of b
    const auto& cb = *b.neighbour(0);
    return ca.decoder.value() == b.own_decoded() && ca.theta == b.theta() && cb.decoder.value() == a.own_decoded() &&
           cb.theta == a.theta();
  };
  for (std::uint32_t k = 1; k <= 80; ++k) {
    pa.step(ua);
    pb.step(ub);
    QCDOS_CHECK(a.measure(pa.output()) == Status::ok && b.measure(pb.output()) == Status::ok);
    QCDOS_CHECK(!qcdos::is_error(a.prepare()) && !qcdos::is_error(b.prepare()));
    QCDOS_CHECK(a.write_packet(bytes_a.data(), bytes_a.size(), len_a) == Status::ok);
    QCDOS_CHECK(b.write_packet(bytes_b.data(), bytes_b.size(), len_b) == Status::ok);
    const qcdos::PacketHeader ha = a.outgoing_header(), hb = b.outgoing_header();
    // A request while a slot is stale at prepare (7); refreshes after each
    // failed verification (7) and b's adoption at 7 (8). The requests heard at
    // 7 ask for nothing more: each side's own packet of 7 was a refresh.
    QCDOS_CHECK(ha.refresh == (k == 7) && hb.refresh == (k == 7 || k == 8));
    QCDOS_CHECK(ha.request == (k == 7) && hb.request == (k == 7));
    QCDOS_CHECK_EQ(len_a, qcdos::packet_size(2, 5, qcdos::PacketProfile::full, ha.refresh));
    const Status ra = k == 5 ? Status::ok : a.receive_packet(bytes_b.data(), len_b);  // b -> a lost at 5
    const Status rb = b.receive_packet(bytes_a.data(), len_a);
    if (k == 6) QCDOS_CHECK(ra == Status::packet_sync_mismatch && rb == Status::packet_sync_mismatch);
    else QCDOS_CHECK(ra == Status::ok && rb == Status::ok);
    const Status fa = a.finish(ua), fb = b.finish(ub);
    if (k == 5) QCDOS_CHECK(fa == Status::jammed && fb == Status::ok);
    else if (k == 6) QCDOS_CHECK(fa == Status::partial_delivery && fb == Status::partial_delivery);
    else QCDOS_CHECK(fa == Status::ok && fb == Status::ok);
    // Stale slots stay out of the control law: nothing stored, u = 0.
    if (k == 6) QCDOS_CHECK(ua.isZero(0.0) && ub.isZero(0.0));
    const bool stale = k == 6;
    QCDOS_CHECK(a.not_live_count() == (stale ? 1u : 0u) && b.not_live_count() == (stale ? 1u : 0u));
    QCDOS_CHECK(b.adopted() == (k == 7) && !a.adopted());
    if (k < 5 || k >= 8) QCDOS_CHECK(copies_equal());
    if (k >= 8) QCDOS_CHECK(a.theta() == b.theta() && a.epoch() == 0u && b.epoch() == 1u);
    if (k == 5) QCDOS_CHECK(a.theta() > b.theta());  // a zoomed out, b in: the scales drifted apart
  }
  QCDOS_CHECK(a.sync_mismatch_count() == 1u && b.sync_mismatch_count() == 1u);
  QCDOS_CHECK(a.refresh_sent_count() == 1u && b.refresh_sent_count() == 2u);
  QCDOS_CHECK(a.refresh_received_count() == 2u && b.refresh_received_count() == 1u);
  QCDOS_CHECK(a.rejected_count() == 0u && b.rejected_count() == 0u);
  // theta stayed bounded (it zooms in from instant 8 on) and the pair reached consensus.
  QCDOS_CHECK(a.theta() < 2.0 * std::pow(0.85, 60));
  const double d1 = (pa.state() - pb.state()).norm();
  if (!(d1 < 1e-3 * d0)) std::printf("two agents after a loss: disagreement ratio %g\n", d1 / d0);
  QCDOS_CHECK(d1 < 1e-3 * d0);
}

// With global DoS only the protocol is the paper's scheme: the same z streams,
// x~, theta, u and plant states bit for bit as a direct transcription of the
// paper's equations (observer, encoder/decoder with one common theta, control
// over every neighbour on success, u = 0 and open-loop prediction on DoS).
void global_dos_is_the_paper_scheme() {
  using Net = qcdos_test::PaperNetwork<double>;
  Net net;
  QCDOS_CHECK(net.setup() == Status::ok);
  const auto& m = net.model;
  using State = Net::Plant::State;
  using Input = Net::AgentT::Input;
  using Output = Net::Plant::Output;
  const int N = 4;
  const int nbs[4][3] = {{1, 2, 3}, {0, -1, -1}, {0, -1, -1}, {0, -1, -1}};
  std::array<State, 4> x, xhat, xt;
  std::array<Output, 4> y_prev;
  std::array<Input, 4> u;
  std::array<Net::AgentT::Indices, 4> z;
  for (int i = 0; i < N; ++i) {
    x[i] = net.plants[i].state();
    y_prev[i] = m.C() * x[i];
    xhat[i].setZero();
    xt[i].setZero();
    u[i].setZero();
  }
  double theta = m.zoom().theta0();
  const double two_sigma = m.two_sigma();
  for (int k = 1; k <= 60; ++k) {
    const bool jammed = Net::jammed_at(k);
    QCDOS_CHECK(net.step(jammed) == Status::ok);
    for (int i = 0; i < N; ++i) {  // plant, observer (one-step predictor), encoder
      State next = m.A() * x[i];
      next += m.B() * u[i];
      x[i] = next;
      const Output y = m.C() * x[i];
      Output innovation = y_prev[i];
      innovation -= m.C() * xhat[i];
      State xh = m.A() * xhat[i];
      xh += m.B() * u[i];
      xh += m.F() * innovation;
      xhat[i] = xh;
      y_prev[i] = y;
      const State prediction = m.A() * xt[i];
      State chi = xhat[i] - prediction;
      chi /= theta;
      (void)m.quantizer().index(chi, z[i]);
      QCDOS_CHECK(z[i] == net.agents[i].outgoing_indices());
    }
    for (int i = 0; i < N; ++i) {  // decoders: every copy is x~_i itself under global DoS
      const State prediction = m.A() * xt[i];
      for (int c = 0; c < 2; ++c) xt[i](c) = jammed ? prediction(c) : prediction(c) + theta * two_sigma * z[i](c);
    }
    for (int i = 0; i < N; ++i) {
      State coupling = State::Zero();
      for (int s = 0; s < 3 && nbs[i][s] >= 0 && !jammed; ++s) coupling += xt[nbs[i][s]] - xt[i];
      u[i] = jammed ? Input(Input::Zero()) : Input(m.K() * coupling);
    }
    theta *= jammed ? m.zoom().gamma2() : m.zoom().gamma1();
    for (int i = 0; i < N; ++i) {
      QCDOS_CHECK(x[i] == net.plants[i].state() && xhat[i] == net.agents[i].estimate());
      QCDOS_CHECK(xt[i] == net.agents[i].own_decoded() && u[i] == net.agents[i].input());
      QCDOS_CHECK(net.agents[i].theta() == theta && net.agents[i].not_live_count() == 0u);
      QCDOS_CHECK(net.agents[i].epoch() == 0u && !net.agents[i].refresh_due());
    }
  }
  QCDOS_CHECK_EQ(net.copy_mismatches, 0);
}

// A slot that cannot verify (here doubtful: its packet was lost while another
// neighbour's arrived) must send every packet through the full checks: a
// packet whose instant field is not the current one is refused as stale even
// when its epoch and age are what the slot expects (admission's fast path
// compares a whole header word; its "cannot verify" mark must not be a value
// a header can carry). Both profiles: the compact one compares k mod 256.
void doubtful_slot_refuses_another_instant() {
  using Net = qcdos_test::PaperNetwork<double>;
  using AgentT = Net::AgentT;
  for (const qcdos::PacketProfile profile : {qcdos::PacketProfile::full, qcdos::PacketProfile::compact}) {
    Net net;
    QCDOS_CHECK(net.setup() == Status::ok);
    const qcdos::PacketFormat format{profile, 0};
    AgentT a, b, c;
    const std::uint16_t to_bc[2] = {1, 2}, to_a[1] = {0};
    const double ones[2] = {1.0, 1.0};
    QCDOS_CHECK(a.configure(&net.model, 0, to_bc, ones, 2, format) == Status::ok);
    QCDOS_CHECK(b.configure(&net.model, 1, to_a, ones, 1, format) == Status::ok);
    QCDOS_CHECK(c.configure(&net.model, 2, to_a, ones, 1, format) == Status::ok);
    AgentT* all[3] = {&a, &b, &c};
    for (int i = 0; i < 3; ++i) QCDOS_CHECK(all[i]->start(net.plants[i].output()) == Status::ok);
    AgentT::Input u;
    const std::int32_t z[2] = {0, 0};
    for (std::uint32_t k = 1; k <= 2; ++k) {
      for (int i = 0; i < 3; ++i) {
        QCDOS_CHECK(all[i]->measure(net.plants[i].output()) == Status::ok);
        QCDOS_CHECK(!qcdos::is_error(all[i]->prepare()));
      }
      if (k == 1) {  // b -> a lost: a succeeds through c, so its copy of b becomes doubtful
        QCDOS_CHECK(a.receive(c.outgoing_header(), c.outgoing_indices().data()) == Status::ok);
        for (int i = 0; i < 3; ++i) (void)all[i]->finish(u);
        QCDOS_CHECK(a.neighbour(0)->state == qcdos::SlotState::doubtful);
        continue;
      }
      // Instant 2: a header from b with the epoch and age a's doubtful copy expects
      // (no success known: age 0), but an instant field other than 2.
      qcdos::PacketHeader forged = b.outgoing_header();
      forged.epoch = 0;
      forged.age = 0;
      forged.request = false;
      forged.refresh = false;
      forged.step = profile == qcdos::PacketProfile::full ? ~2u : (2u ^ 0xFFu);
      const std::uint32_t rejected = a.rejected_count();
      QCDOS_CHECK(a.receive(forged, z) == Status::packet_stale_step);
      QCDOS_CHECK_EQ(a.rejected_count(), rejected + 1);
      QCDOS_CHECK_EQ(a.heard_count(), 0u);
      QCDOS_CHECK_EQ(a.stored_count(), 0u);
      // b's real packet of instant 2 is still heard (not refused as a repeat).
      QCDOS_CHECK(a.receive(b.outgoing_header(), b.outgoing_indices().data()) != Status::packet_repeated);
      QCDOS_CHECK_EQ(a.heard_count(), 1u);
    }
  }
}

int main() {
  network_run<double>(120, 1e-3);
  network_run<float>(70, 1e-2f);
  rejections();
  recovery_after_one_lost_packet();
  global_dos_is_the_paper_scheme();
  doubtful_slot_refuses_another_instant();
  QCDOS_TEST_MAIN_END();
}
