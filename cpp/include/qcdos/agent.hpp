// One network node running the paper's scheme (Section III-A) with the
// loss-recovery protocol of docs/recovery.md (normative; the step numbers
// below refer to it).
//
// Instant k (k = 1, 2, …) is four calls, always in this order:
//   measure(y(k))        read the sensor
//   prepare()            advance the observer, encode z(k), emit the packet for k
//                        (a refresh if one is due; the request flag if a slot is
//                        not live)
//   receive(packet)…     zero or more neighbour packets for instant k: each is
//                        heard, resets the copy if it is a refresh, and is
//                        verified (epoch and last-success age) unless the slot
//                        is stale (receive_all: one packet for every slot)
//   finish(u)            success if at least one packet was heard; update the
//                        own stream, every non-stale copy (with the copy's own
//                        θ_j), the control over the slots that stored a z, θ
//                        adoption; return u(k)
//
// With the paper's global DoS only, every packet is heard by all or by none, no
// slot leaves `live`, all θ stay equal and no refresh is sent: the agent
// computes exactly the paper's scheme.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include <Eigen/Core>

#include "qcdos/agent_equations.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/fixed_vector.hpp"
#include "qcdos/observer.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/state_coder.hpp"
#include "qcdos/status.hpp"
#include "qcdos/zoom_parameter.hpp"

namespace qcdos {

/// A neighbour slot's state (docs/recovery.md, "Slot state machine").
enum class SlotState : std::uint8_t {
  live,      ///< the copy is verified up to its last packet; it enters the control law when its z arrives
  doubtful,  ///< the agent succeeded without this neighbour's packet: its copy guesses "jammed"
  stale,     ///< verification failed: the copy is frozen until a refresh
};

constexpr const char* to_string(SlotState s) noexcept {
  switch (s) {
    case SlotState::live: return "live";
    case SlotState::doubtful: return "doubtful";
    case SlotState::stale: return "stale";
  }
  return "unknown";
}

template <class Scalar, int StateSize, int InputSize, int OutputSize, int MaxNeighbours>
class Agent {
 public:
  using Dims = Dimensions<Scalar, StateSize, InputSize, OutputSize>;
  using Model = AgentModel<Scalar, StateSize, InputSize, OutputSize>;
  using State = typename Dims::State;
  using Input = typename Dims::Input;
  using Output = typename Dims::Output;
  using Indices = typename Dims::Indices;

  enum class Phase : std::uint8_t { unconfigured, idle, measured, prepared };

  // Members ordered by alignment (the decoder's fixed-size vector may need 16
  // bytes), so that the slot has no padding inside: 64 bytes for double and
  // n = 2, 48 for float.
  struct Neighbour {
    StateDecoder<Scalar, StateSize> decoder;  ///< x̃_j, the copy of j's decoder state
    Indices z;                                ///< indices received for the current instant
    Scalar weight = Scalar(0);
    Scalar theta = Scalar(1);  ///< θ_j, the copy of j's own scale
    /// The verification word (header bytes step … refresh, see
    /// verification_word) that a packet of the current instant (of the next
    /// one, between finish and prepare) must carry to take admit's fast path:
    /// this slot's instant, epoch field and expected age, no refresh. A slot
    /// that cannot verify (not live, or outside the window) holds a word whose
    /// refresh byte is 0xFF, which no header carries, so that its packets take
    /// the full checks. Derived state: recomputed whenever last_success, epoch
    /// or state may have changed. Fields in PacketHeader's order (4-aligned,
    /// so it does not raise the slot's alignment to 8 for float agents), so
    /// that finish writes single fields and admit reads it as one word.
    ExpectedHeader expected;
    /// Last instant a packet from this sender was accepted (heard): it arrived
    /// for the current instant exactly when last_step == step() (instants start
    /// at 1). It stored a z this instant exactly when also state == live.
    std::uint32_t last_step = 0;
    std::uint32_t last_success = 0;  ///< ℓ_j': the last success the copy believes j had (0 = none)
    std::uint16_t id = 0;
    std::uint8_t epoch = 0;  ///< e_j': the epoch field (e mod W) the copy expects
    bool guard = false;      ///< θ_j's guard flag
    /// The request flag of the packet heard this instant (some slot of its
    /// sender was not live). Observation only: the flag asks for refreshes and
    /// does not change the zoom (docs/recovery.md, "The zoom is the paper's").
    bool request = false;
    SlotState state = SlotState::live;
  };

  /// Binds the agent to a configured model (which must outlive it), its
  /// neighbour list (ids and weights a_ij > 0, distinct, not `id` itself) and
  /// the packet format. The format must fit the model (packet_format_fits:
  /// full profile n ≤ 255 and R ≤ 65535; compact n ≤ 16, index width ≤ 16 bits)
  /// and, compact, ids ≤ 255 and configuration id ≤ 15 (invalid_argument
  /// otherwise). On error the agent keeps its previous configuration.
  Status configure(const Model* model, std::uint16_t id, const std::uint16_t* neighbour_ids,
                   const Scalar* weights, std::size_t count, PacketFormat format = PacketFormat{}) {
    if (model == nullptr) return Status::invalid_argument;
    if (!model->configured()) return Status::not_configured;
    if (count > Slots::capacity()) return Status::too_many_neighbours;
    if (count > 0 && (neighbour_ids == nullptr || weights == nullptr)) return Status::invalid_argument;
    if (format.profile != PacketProfile::full && format.profile != PacketProfile::compact) return Status::invalid_argument;
    if (!packet_format_fits(format.profile, static_cast<std::size_t>(model->state_size()), model->quantizer().R()))
      return Status::invalid_argument;
    const bool compact = format.profile == PacketProfile::compact;
    if (compact && (format.config_id > kCompactMaxConfigId || id > kCompactMaxSender)) return Status::invalid_argument;
    for (std::size_t a = 0; a < count; ++a) {
      if (!(weights[a] > Scalar(0)) || !std::isfinite(weights[a])) return Status::invalid_argument;
      if (neighbour_ids[a] == id) return Status::invalid_argument;
      if (compact && neighbour_ids[a] > kCompactMaxSender) return Status::invalid_argument;
      for (std::size_t b = 0; b < a; ++b)
        if (neighbour_ids[a] == neighbour_ids[b]) return Status::invalid_argument;
    }
    model_ = model;
    id_ = id;
    format_ = format;
    window_ = qcdos::verification_window(format.profile);
    step_mask_ = compact ? 0xFFu : 0xFFFFFFFFu;
    {
      // The bits of the verification word that admit's fast path compares:
      // the step bits the profile carries, epoch, age and the refresh flag
      // (a bool's byte is 0 or 1); not the request flag, which any packet may carry.
      // All eight bits of the refresh byte: a slot that cannot verify
      // expects 0xFF there, which no header carries (a bool's byte is 0 or 1).
      PacketHeader compared;
      compared.step = step_mask_;
      compared.epoch = compared.age = 0xFF;
      compared.request = false;
      const std::uint64_t bits = verification_word(compared);
      std::memcpy(compared_bits_, &bits, sizeof bits);
      compared_bits_[kRefreshByte] = 0xFF;
    }
    const Eigen::Index n = model->state_size();
    neighbours_.clear();
    for (std::size_t a = 0; a < count; ++a) {
      Neighbour slot;
      slot.id = neighbour_ids[a];
      slot.weight = weights[a];
      slot.decoder.resize(n);
      slot.z.setZero(n);
      slot.theta = model->zoom().theta0();
      set_expected(slot, 1);
      neighbours_.push_back(slot);
    }
    encoder_.resize(n);
    observer_.resize(n, model->output_size());
    y_now_.setZero(model->output_size());
    u_.setZero(model->input_size());
    coupling_.setZero(n);
    phase_ = Phase::idle;
    zoom_ = model->zoom();
    step_ = 0;
    return Status::ok;
  }

  /// Instant 0: x̂(0), x̃(0) = 0, u(0) = 0, θ(0) = θ0 (own and every copy),
  /// epochs and last successes 0, every slot live; y0 = y(0).
  Status start(const Output& y0) noexcept {
    if (phase_ == Phase::unconfigured) return Status::not_configured;
    if (y0.size() != model_->output_size()) return Status::dimension_mismatch;
    zoom_ = model_->zoom();
    zoom_.reset();
    encoder_.reset();
    for (Neighbour& nb : neighbours_) {
      nb.decoder.reset();
      nb.z.setZero();
      nb.theta = zoom_.theta();
      nb.guard = false;
      nb.last_step = nb.last_success = 0;
      nb.epoch = 0;
      nb.state = SlotState::live;
      set_expected(nb, 1);
    }
    observer_.start(*model_, y0);
    u_.setZero();
    step_ = 0;
    epoch_ = last_success_ = 0;
    refresh_due_ = sending_refresh_ = request_out_ = request_heard_ = adopted_ = false;
    uniform_ = true;  // every copy starts at θ0 with its guard clear, like the own θ
    heard_only_count_ = stored_count_ = not_live_count_ = 0;
    overflow_ = false;
    overflow_count_ = partial_count_ = sync_mismatch_count_ = rejected_count_ = 0;
    refresh_sent_count_ = refresh_received_count_ = adoption_count_ = 0;
    phase_ = Phase::idle;
    return Status::ok;
  }

  Status measure(const Output& y) noexcept {
    if (phase_ == Phase::unconfigured) return Status::not_configured;
    if (phase_ != Phase::idle) return Status::wrong_phase;
    if (y.size() != model_->output_size()) return Status::dimension_mismatch;
    y_now_ = y;
    phase_ = Phase::measured;
    return Status::ok;
  }

  /// Advances to instant k+1: observer, encoder, and the packet's protocol
  /// fields (Prepare). Returns quantizer_overflow (the packet is still
  /// produced, with saturated indices) or ok.
  Status prepare() noexcept {
    if (phase_ != Phase::measured) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    if (step_ == UINT32_MAX) return Status::invalid_argument;  // the wire's instant counter would wrap
    ++step_;
    observer_.advance(*model_, y_now_, u_);
    overflow_ = encoder_.encode(model_->A(), observer_.estimate(), zoom_.theta(), model_->quantizer());
    if (overflow_) ++overflow_count_;
    sending_refresh_ = refresh_due_;
    refresh_due_ = false;
    if (sending_refresh_) ++refresh_sent_count_;
    request_out_ = not_live_count_ != 0;
    heard_only_count_ = stored_count_ = 0;
    request_heard_ = false;
    phase_ = Phase::prepared;
    return overflow_ ? Status::quantizer_overflow : Status::ok;
  }

  /// Header of the packet prepared for the current instant: epoch e mod W and
  /// the age k − ℓ of the last success before k (0 when none or ≥ W).
  PacketHeader outgoing_header() const noexcept {
    PacketHeader h;
    h.sender = id_;
    h.step = step_;
    h.epoch = static_cast<std::uint8_t>(epoch_ & (window_ - 1));
    const std::uint32_t age = step_ - last_success_;
    h.age = static_cast<std::uint8_t>(last_success_ != 0 && age < window_ ? age : 0);
    h.request = request_out_;
    h.refresh = sending_refresh_;
    return h;
  }
  const Indices& outgoing_indices() const noexcept { return encoder_.indices(); }
  /// The refresh body of the prepared packet (meaningful when
  /// outgoing_header().refresh): x̃_i(k−1), θ_i(k−1) and θ's guard flag, the
  /// state the encoder used for z_i(k). Valid until finish().
  RefreshView<Scalar> outgoing_refresh() const noexcept {
    return RefreshView<Scalar>{encoder_.value().data(), zoom_.theta(), zoom_.guard_engaged()};
  }

  /// Serialises the prepared packet into `buffer` (see packet.hpp), in the
  /// configured format; a refresh packet when one is due.
  Status write_packet(std::uint8_t* buffer, std::size_t capacity, std::size_t& written) const noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    const RefreshView<Scalar> body = outgoing_refresh();
    return encode_packet<Scalar>(format_, outgoing_header(), encoder_.indices().data(),
                                 static_cast<std::size_t>(encoder_.indices().size()), model_->quantizer().R(),
                                 sending_refresh_ ? &body : nullptr, buffer, capacity, written);
  }
  /// Length of the packet write_packet() produces now (prepared phase), or of a
  /// normal packet otherwise.
  std::size_t packet_bytes() const noexcept {
    return packet_size(static_cast<std::size_t>(model_->state_size()), model_->quantizer().R(), format_.profile,
                       phase_ == Phase::prepared && sending_refresh_, sizeof(Scalar));
  }

  /// Admits a decoded packet for the current instant (Receive). `refresh` is
  /// the body of a refresh packet (header.refresh), null otherwise. Returns ok
  /// (z stored for the close), slot_stale (heard; the slot waits for a
  /// refresh), packet_sync_mismatch (heard; verification failed, the slot is
  /// now stale) or a refusal, which leaves the agent unchanged except for the
  /// rejection counter.
  Status receive(const PacketHeader& header, const std::int32_t* indices,
                 const RefreshView<Scalar>* refresh = nullptr) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    Neighbour* slot = find(header.sender);
    if (slot == nullptr) {
      ++rejected_count_;
      return Status::packet_unknown_sender;
    }
    return admit(*slot, header, indices, refresh);
  }

  /// Same as receive() for a caller that already knows which neighbour slot the
  /// packet belongs to (a simulator, or a radio with per-link channels): skips
  /// the search by id but still checks that the sender matches the slot.
  QCDOS_ALWAYS_INLINE Status receive_from_slot(std::size_t slot, const PacketHeader& header, const std::int32_t* indices,
                                               const RefreshView<Scalar>* refresh = nullptr) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    if (slot >= neighbours_.size() || neighbours_[slot].id != header.sender) {
      ++rejected_count_;
      return Status::packet_unknown_sender;
    }
    return admit(neighbours_[slot], header, indices, refresh);
  }

  /// One packet for every slot, in slot order, from `source` (a round in
  /// which every link delivered: a simulator, or a radio with a frame per
  /// neighbour): the same as receive_from_slot(s, source.header(s),
  /// source.indices(s), source.refresh(s) if the header is a refresh) for
  /// s = 0, 1, …, with the phase check once. `source.refresh(s)` returns a
  /// RefreshView and is called only for refresh packets. Returns ok when every
  /// packet stored its z, else the first status other than ok.
  template <class Source>
  QCDOS_ALWAYS_INLINE Status receive_all(const Source& source) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    const std::uint32_t step = step_, R = range();
    const std::uint64_t compared = compared_word();
    const std::size_t count = neighbours_.size();
    Status outcome = Status::ok;
    for (std::size_t s = 0; s < count; ++s) {
      Neighbour& slot = neighbours_[s];
      const PacketHeader& header = source.header(s);
      if (slot.id == header.sender && admit_fast(slot, header, source.indices(s), step, compared, R)) continue;
      const Status status = admit_other(s, source);
      if (outcome == Status::ok) outcome = status;
    }
    return outcome;
  }

  /// Parses bytes from the radio in the configured format and admits them
  /// (decode_packet, then receive).
  Status receive_packet(const std::uint8_t* data, std::size_t length) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    PacketHeader header;
    Indices z = encoder_.indices();       // correctly sized scratch (fixed: on the stack)
    State xtilde = encoder_.value();      // room for a refresh body's x̃
    RefreshOutput<Scalar> body{xtilde.data(), Scalar(0), false};
    const Status s = decode_packet<Scalar>(data, length, static_cast<std::size_t>(z.size()), model_->quantizer().R(),
                                           format_, header, z.data(), &body);
    if (s != Status::ok) {
      ++rejected_count_;
      return s;
    }
    if (!header.refresh) return receive(header, z.data());
    const RefreshView<Scalar> view{xtilde.data(), body.theta, body.guard};
    return receive(header, z.data(), &view);
  }

  /// Closes instant k (Finish) and writes u(k). Returns ok (every neighbour's z
  /// entered the control law), jammed (nothing heard) or partial_delivery
  /// (success, but some slot is not in the control law).
  QCDOS_ALWAYS_INLINE Status finish(Input& u_out) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    // 1. An agent without neighbours cannot observe the channel; it counts as success.
    const std::size_t heard = heard_count();
    const bool success = heard != 0 || neighbours_.empty();
    const auto& A = model_->A();
    // 2. The own stream with θ_i(k−1), then θ_i(k).
    const Scalar theta_prev = zoom_.theta();
    if (success) {
      encoder_.update(A, theta_prev * model_->two_sigma());
      last_success_ = step_;
    } else {
      encoder_.predict(A);
    }
    // The paper's zoom: in on success, out when jammed, whatever the request
    // flag (a zoom-out at instants with a slot not live cost one jammed
    // instant's worth of θ per lost packet and more, docs/reliability.md). A
    // clamp of θ is not an error of this instant: it stays visible through
    // zoom().guard_engaged(), and finish reports the channel's outcome.
    (void)zoom_.update(success);
    // 3.–4. Every copy, and the coupling over the slots that stored a z.
    // The common case — every slot live with θ_j, guard_j equal to the own
    // ones (uniform_), and every slot stored a z or none was heard — takes a
    // loop without the per-slot θ rule: each θ_j would get the own θ's update
    // from the same value, so it gets its result (the same bits), no slot
    // changes state and no adoption can happen.
    const bool all_stored = stored_count_ == neighbours_.size();
    const bool fast = uniform_ && (all_stored || heard == 0);
    Largest largest;  // the largest θ_j over the live slots, and the guard flags of the slots holding it
    if constexpr (StateSize != Eigen::Dynamic) {
      // A local accumulator stays in registers (the member could alias the
      // decoder copies being written); same operations in the same order.
      State coupling;
      if (fast) update_uniform(A, all_stored, theta_prev, coupling);
      else largest = update_neighbours(A, success, coupling);
      coupling_ = coupling;
    } else if (fast) {  // run-time size: no temporary (no heap)
      update_uniform(A, all_stored, theta_prev, coupling_);
    } else {
      largest = update_neighbours(A, success, coupling_);
    }
    if (success) equations::control<EigenArithmetic>(model_->K(), coupling_, u_);
    else u_.setZero();
    // 5. Adoption of the largest θ over the live slots; 6. a heard request.
    adopted_ = false;
    if (!fast) {
      if (largest.any && largest.theta > zoom_.theta()) adopt(largest);
      uniform_ = copies_uniform();
    }
    // A refresh sent for this instant already answers a request heard in it:
    // the requester reset its copy from it (or, if it was lost, asks again at
    // the next instant). Answering again would only cost another refresh round.
    if (request_heard_ && !sending_refresh_) refresh_due_ = true;
    // 7. The instant's status.
    const Status outcome = stored_count_ == neighbours_.size() ? Status::ok
                           : heard == 0                       ? Status::jammed
                                                              : Status::partial_delivery;
    if (outcome == Status::partial_delivery) ++partial_count_;
    phase_ = Phase::idle;
    u_out = u_;
    return outcome;
  }

  // Observation.
  std::uint16_t id() const noexcept { return id_; }
  std::uint32_t step() const noexcept { return step_; }
  Phase phase() const noexcept { return phase_; }
  const PacketFormat& format() const noexcept { return format_; }
  /// W of docs/recovery.md for the configured profile (256 or 16).
  std::uint32_t verification_window() const noexcept { return window_; }
  const State& estimate() const noexcept { return observer_.estimate(); }
  const State& own_decoded() const noexcept { return encoder_.value(); }
  std::size_t neighbour_count() const noexcept { return neighbours_.size(); }
  /// The neighbour in `slot` (0 ≤ slot < neighbour_count(), in configure's
  /// order), or nullptr for any other slot: never an out-of-range read.
  const Neighbour* neighbour(std::size_t slot) const noexcept {
    return slot < neighbours_.size() ? &neighbours_[slot] : nullptr;
  }
  /// All neighbour slots, [begin, end) in configure's order: for loops over
  /// every slot (the simulator's copy check), which need no per-slot test.
  const Neighbour* neighbours_begin() const noexcept { return neighbours_.begin(); }
  const Neighbour* neighbours_end() const noexcept { return neighbours_.end(); }
  /// Slots that are doubtful or stale (0: every copy is live).
  std::size_t not_live_count() const noexcept { return not_live_count_; }
  const Input& input() const noexcept { return u_; }
  Scalar theta() const noexcept { return zoom_.theta(); }
  const ZoomParameter<Scalar>& zoom() const noexcept { return zoom_; }
  /// e_i: the number of adoptions so far (the wire carries it mod W).
  std::uint32_t epoch() const noexcept { return epoch_; }
  /// ℓ_i: the last instant this agent decided success (0 = none).
  std::uint32_t last_success() const noexcept { return last_success_; }
  /// The next packet prepared will be a refresh.
  bool refresh_due() const noexcept { return refresh_due_; }
  /// The last finish() adopted a larger θ from a neighbour.
  bool adopted() const noexcept { return adopted_; }
  /// Packets heard / z stored for the current instant (since prepare()).
  std::size_t heard_count() const noexcept { return stored_count_ + heard_only_count_; }
  std::size_t stored_count() const noexcept { return stored_count_; }
  bool overflowed() const noexcept { return overflow_; }
  std::uint32_t overflow_count() const noexcept { return overflow_count_; }
  std::uint32_t partial_count() const noexcept { return partial_count_; }
  /// Verification failures (a live or doubtful slot became stale).
  std::uint32_t sync_mismatch_count() const noexcept { return sync_mismatch_count_; }
  std::uint32_t rejected_count() const noexcept { return rejected_count_; }
  std::uint32_t refresh_sent_count() const noexcept { return refresh_sent_count_; }
  std::uint32_t refresh_received_count() const noexcept { return refresh_received_count_; }
  std::uint32_t adoption_count() const noexcept { return adoption_count_; }
  const Model& model() const noexcept { return *model_; }

 private:
  using Slots = BoundedVector<Neighbour, MaxNeighbours>;

  // Admission shared by receive() and receive_from_slot(): the common case
  // first (admit_fast), everything else through admit_slow() in the
  // documented order.
  QCDOS_ALWAYS_INLINE Status admit(Neighbour& slot, const PacketHeader& header, const std::int32_t* indices,
                                   const RefreshView<Scalar>* refresh) noexcept {
    if (admit_fast(slot, header, indices, step_, compared_word(), range())) return Status::ok;
    return admit_slow(slot, header, indices, refresh);
  }

  // The common case: an on-time normal packet for a live slot whose epoch and
  // age verify (one comparison with slot.expected, `compared` its bits), not a
  // repeat, with indices in [−R, R]: stores z (Receive steps 1 and 4) and
  // returns true. Otherwise changes nothing and returns false. Small, so that
  // it is inlined into the per-packet call.
  QCDOS_ALWAYS_INLINE bool admit_fast(Neighbour& slot, const PacketHeader& header, const std::int32_t* indices,
                                      std::uint32_t step, std::uint64_t compared, std::uint32_t R) noexcept {
    if (((verification_word(header) ^ expected_word_of(slot)) & compared) != 0 || slot.last_step == step) return false;
    if constexpr (StateSize != Eigen::Dynamic) {
      // Read the indices once into registers: the stores below (int32 and
      // uint32) could alias them and the header, and would force reloads.
      const Indices z = Eigen::Map<const Indices>(indices);
      if (!in_range(z.data(), StateSize, R)) return false;
      slot.z = z;
    } else {  // run-time size: no temporary (no heap)
      if (!in_range(indices, slot.z.size(), R)) return false;
      slot.z = Eigen::Map<const Indices>(indices, slot.z.size());
    }
    slot.last_step = step;
    ++stored_count_;  // heard too: heard_count() adds the heard-only ones
    slot.request = header.request;
    request_heard_ |= header.request;
    return true;
  }

  // receive_all's packets that admit_fast does not take: receive_from_slot's
  // sender check, then admit_slow.
  template <class Source>
  QCDOS_COLD Status admit_other(std::size_t s, const Source& source) noexcept {
    Neighbour& slot = neighbours_[s];
    const PacketHeader& header = source.header(s);
    if (slot.id != header.sender) {
      ++rejected_count_;
      return Status::packet_unknown_sender;
    }
    if (!header.refresh) return admit_slow(slot, header, source.indices(s), nullptr);
    const RefreshView<Scalar> body = source.refresh(s);
    return admit_slow(slot, header, source.indices(s), &body);
  }

  std::uint64_t compared_word() const noexcept {
    std::uint64_t compared;
    std::memcpy(&compared, compared_bits_, sizeof compared);
    return compared;
  }
  std::uint32_t range() const noexcept { return static_cast<std::uint32_t>(model_->quantizer().R()); }

  // The checks of the wire format in order — repeated, stale instant, index
  // range, refresh body — then Receive steps 1–4 of docs/recovery.md.
  QCDOS_COLD Status admit_slow(Neighbour& slot, const PacketHeader& header, const std::int32_t* indices,
                               const RefreshView<Scalar>* refresh) noexcept {
    Status verdict = Status::ok;
    if (((header.step ^ slot.last_step) & step_mask_) == 0 && slot.last_step != 0) {
      verdict = Status::packet_repeated;  // again this instant, or a replay of the last accepted one
    } else if (((header.step ^ step_) & step_mask_) != 0) {
      verdict = Status::packet_stale_step;
    } else if (!indices_in_range(indices)) {
      verdict = Status::packet_index_out_of_range;
    } else if (header.refresh && !refresh_acceptable(header, refresh)) {
      verdict = refresh == nullptr ? Status::invalid_argument : Status::packet_bad_refresh;
    }
    if (verdict != Status::ok) {
      ++rejected_count_;
      return verdict;
    }
    // 1. Heard, whatever the slot's state. (The copies may now differ from
    // the own scale or leave `live`: finish takes its general path.)
    uniform_ = false;
    slot.last_step = step_;
    slot.request = header.request;
    request_heard_ |= header.request;
    // 2. A refresh resets the copy.
    if (header.refresh) {
      State x = slot.decoder.value();
      for (Eigen::Index c = 0; c < x.size(); ++c) x(c) = refresh->xtilde[c];
      slot.decoder.set(x);
      slot.theta = refresh->theta;
      slot.guard = refresh->guard;
      slot.epoch = header.epoch;
      slot.last_success = header.age == 0 ? 0u : step_ - header.age;
      set_state(slot, SlotState::live);
      ++refresh_received_count_;
    }
    // 3. A stale slot ignores z.
    if (slot.state == SlotState::stale) {
      ++heard_only_count_;
      return Status::slot_stale;
    }
    // 4. Verification.
    if (!verifies(slot, header)) {
      set_state(slot, SlotState::stale);
      ++heard_only_count_;
      ++sync_mismatch_count_;
      // j decided otherwise than this copy guessed, so j's copy of this agent
      // is most likely wrong too: announce the own state at the next instant
      // rather than wait for j's request (one instant less without control).
      refresh_due_ = true;
      return Status::packet_sync_mismatch;
    }
    set_state(slot, SlotState::live);
    slot.z = Eigen::Map<const Indices>(indices, slot.z.size());
    ++stored_count_;
    return Status::ok;
  }

  // The copy is right exactly when the packet's epoch and last-success age are
  // the ones the copy expects, inside the verification window W.
  bool verifies(const Neighbour& slot, const PacketHeader& header) const noexcept {
    const std::uint32_t ls = slot.last_success, k = step_;
    const std::uint32_t age = k - ls;
    const bool in_window = ls != 0 ? age < window_ : k < window_;
    const std::uint32_t expected_age = ls != 0 ? age : 0u;
    return in_window && header.age == expected_age && header.epoch == (slot.epoch & (window_ - 1));
  }

  // Header bytes step, epoch, age, request, refresh as one word (adjacent in
  // PacketHeader, checked in packet.hpp): admit's fast path compares them at
  // once with the slot's expected word. Both words are read from the same
  // struct layout, so the comparison does not depend on byte order.
  static std::uint64_t verification_word(const PacketHeader& h) noexcept {
    std::uint64_t word;
    std::memcpy(&word, reinterpret_cast<const unsigned char*>(&h) + offsetof(PacketHeader, step), sizeof word);
    return word;
  }

  static std::uint64_t expected_word_of(const Neighbour& slot) noexcept {
    std::uint64_t word;
    std::memcpy(&word, &slot.expected, sizeof word);
    return word;
  }

  // Offset of the refresh flag in the verification word.
  static constexpr std::size_t kRefreshByte = offsetof(PacketHeader, refresh) - offsetof(PacketHeader, step);

  // What a packet of instant k must carry to pass verifies() for this slot
  // (and the fast path's other conditions: slot live, no refresh): k's step
  // bits, the epoch field, the expected age and a zero refresh byte. For a
  // slot that cannot pass at k (not live, or outside the window) the refresh
  // byte is 0xFF, which no header carries, so that every packet takes the
  // full checks. (finish's common path, a live slot that stored a z at k − 1,
  // only sets step := k and age := 1: its last success is k − 1.)
  void set_expected(Neighbour& slot, std::uint32_t k) const noexcept {
    const std::uint32_t ls = slot.last_success;
    const std::uint32_t age = k - ls;
    const bool in_window = ls != 0 ? age < window_ : k < window_;
    ExpectedHeader& e = slot.expected;
    e.step = k;
    e.epoch = static_cast<std::uint8_t>(slot.epoch & (window_ - 1));
    e.age = static_cast<std::uint8_t>(ls != 0 ? age : 0u);
    e.request = 0;
    e.refresh = in_window && slot.state == SlotState::live ? 0 : 0xFF;
  }

  // A refresh body the copy can take: finite x̃, θ within the clamp, an age
  // that names an instant before this one.
  bool refresh_acceptable(const PacketHeader& header, const RefreshView<Scalar>* refresh) const noexcept {
    if (refresh == nullptr || (model_->state_size() > 0 && refresh->xtilde == nullptr)) return false;
    for (Eigen::Index c = 0; c < model_->state_size(); ++c)
      if (!std::isfinite(refresh->xtilde[c])) return false;
    const Scalar theta = refresh->theta;
    if (!(theta >= ZoomParameter<Scalar>::min_theta() && theta <= zoom_.upper_clamp())) return false;
    return header.age < step_ && header.age < window_ && header.epoch < window_;
  }

  void set_state(Neighbour& slot, SlotState next) noexcept {
    const bool was_live = slot.state == SlotState::live, now_live = next == SlotState::live;
    if (was_live && !now_live) ++not_live_count_;
    if (!was_live && now_live) --not_live_count_;
    slot.state = next;
  }

  // z ∈ [−R, R] ⇔ z + R ∈ [0, 2R]; unsigned arithmetic wraps instead of
  // overflowing. The trip count is a constant for fixed sizes (unrolled).
  static bool in_range(const std::int32_t* indices, Eigen::Index n, std::uint32_t R) noexcept {
    bool out_of_range = false;
    for (Eigen::Index c = 0; c < n; ++c) out_of_range |= static_cast<std::uint32_t>(indices[c]) + R > 2u * R;
    return !out_of_range;
  }
  bool indices_in_range(const std::int32_t* indices) const noexcept {
    return in_range(indices, StateSize != Eigen::Dynamic ? Eigen::Index{StateSize} : model_->state_size(), range());
  }

  // Finish steps 3–4 when uniform_ holds and every slot stored a z (success)
  // or none was heard (jammed): the general loop's operations on the copies,
  // with θ_j(k) := θ_i(k) and guard_j := guard_i (what ZoomParameter::advance
  // gives from θ_j(k−1) = θ_i(k−1)). `theta_prev` is θ_i(k−1).
  QCDOS_ALWAYS_INLINE void update_uniform(const typename Model::StateMatrix& A, bool stored, Scalar theta_prev,
                                          State& coupling) noexcept {
    coupling.setZero();
    const Scalar theta = zoom_.theta();
    const bool guard = zoom_.guard_engaged();
    const std::uint32_t step = step_;
    if (stored) {
      const Scalar decode_step = theta_prev * model_->two_sigma();
      for (Neighbour& nb : neighbours_) {
        nb.decoder.update(A, decode_step, nb.z);
        nb.last_success = step;
        nb.theta = theta;
        nb.guard = guard;
        nb.expected.step = step + 1;  // set_expected(nb, step + 1): the same epoch, age 1
        nb.expected.age = 1;
        equations::couple(coupling, nb.weight, nb.decoder.value(), encoder_.value());
      }
    } else {
      for (Neighbour& nb : neighbours_) {
        nb.decoder.predict(A);
        nb.theta = theta;
        nb.guard = guard;
        set_expected(nb, step + 1);
      }
    }
  }

  // Every slot live and its θ_j and guard flag equal to the own (bit for bit).
  bool copies_uniform() const noexcept {
    if (not_live_count_ != 0) return false;
    const Scalar theta = zoom_.theta();
    const bool guard = zoom_.guard_engaged();
    for (const Neighbour& nb : neighbours_)
      if (!(nb.theta == theta) || nb.guard != guard || std::signbit(nb.theta) != std::signbit(theta)) return false;
    return true;
  }

  struct Largest {
    Scalar theta = Scalar(0);
    bool guard = false;  ///< or of the guard flags of every live slot holding `theta`
    bool any = false;
  };

  // Finish step 3: each slot in slot order. A slot that stored a z decodes it
  // with its copy θ_j (zoom in, ℓ_j' := k) and enters the coupling
  // Σ_j a_ij (x̃_j − x̃_i); a live or doubtful slot without one predicts (zoom
  // out) and, if the agent succeeded, becomes doubtful; a stale one is frozen.
  // Returns the largest θ_j over the slots live after the step, for step 5.
  Largest update_neighbours(const typename Model::StateMatrix& A, bool success, State& coupling) noexcept {
    coupling.setZero();
    const ZoomParameter<Scalar>& rule = model_->zoom();
    const Scalar two_sigma = model_->two_sigma();
    const std::uint32_t step = step_;
    Largest largest;
    for (Neighbour& nb : neighbours_) {
      if (nb.state == SlotState::live && nb.last_step == step) {
        nb.decoder.update(A, nb.theta * two_sigma, nb.z);
        // The copy guesses that j succeeded (zoom in); a clamp shows in
        // nb.guard, as for the own θ.
        (void)rule.advance(nb.theta, nb.guard, true);
        nb.last_success = step;
        equations::couple(coupling, nb.weight, nb.decoder.value(), encoder_.value());
      } else if (nb.state != SlotState::stale) {
        nb.decoder.predict(A);
        (void)rule.advance(nb.theta, nb.guard, false);
        if (success && nb.state == SlotState::live) set_state(nb, SlotState::doubtful);
      }
      set_expected(nb, step + 1);
      if (nb.state != SlotState::live) continue;
      if (!largest.any || nb.theta > largest.theta) {
        largest = Largest{nb.theta, nb.guard, true};
      } else if (nb.theta == largest.theta) {
        largest.guard = largest.guard || nb.guard;
      }
    }
    return largest;
  }

  // Finish step 5: θ_i adopts a larger θ_j of the live slots (the guard flag
  // or-ed with those of the copies holding it); the epoch counts the change
  // and the next packet is a refresh that announces it.
  void adopt(const Largest& from) noexcept {
    zoom_.adopt(from.theta, from.guard);
    ++epoch_;
    ++adoption_count_;
    refresh_due_ = true;
    adopted_ = true;
  }

  Neighbour* find(std::uint16_t sender) noexcept {
    for (Neighbour& nb : neighbours_)
      if (nb.id == sender) return &nb;
    return nullptr;
  }

  const Model* model_ = nullptr;
  std::uint16_t id_ = 0;
  PacketFormat format_;
  std::uint32_t window_ = 256;
  std::uint32_t step_mask_ = 0xFFFFFFFFu;  ///< bits of k the packets carry (compact: k mod 256)
  /// The verification-word bits admit's fast path compares (bytes, like
  /// Neighbour::expected: a uint64_t member would make the agent 8-aligned).
  unsigned char compared_bits_[8] = {};
  Slots neighbours_;
  StateEncoder<Scalar, StateSize> encoder_;
  Observer<Scalar, StateSize, InputSize, OutputSize> observer_;
  ZoomParameter<Scalar> zoom_;
  Output y_now_;
  Input u_;
  State coupling_;
  std::uint32_t step_ = 0;
  std::uint32_t epoch_ = 0;         ///< e_i
  std::uint32_t last_success_ = 0;  ///< ℓ_i
  std::size_t heard_only_count_ = 0;  ///< neighbour packets heard for the current instant that stored no z
  std::size_t stored_count_ = 0;    ///< of which stored a z for the close
  std::size_t not_live_count_ = 0;  ///< slots doubtful or stale
  Phase phase_ = Phase::unconfigured;
  bool refresh_due_ = false;      ///< the next prepared packet is a refresh
  bool sending_refresh_ = false;  ///< the prepared packet is a refresh
  bool request_out_ = false;      ///< the prepared packet's request flag
  bool request_heard_ = false;    ///< a packet heard this instant carried the request flag
  bool adopted_ = false;
  bool uniform_ = true;  ///< every slot live, every θ_j and guard_j equal to the own: finish's common path
  bool overflow_ = false;
  std::uint32_t overflow_count_ = 0, partial_count_ = 0, sync_mismatch_count_ = 0, rejected_count_ = 0;
  std::uint32_t refresh_sent_count_ = 0, refresh_received_count_ = 0, adoption_count_ = 0;
};

}  // namespace qcdos
