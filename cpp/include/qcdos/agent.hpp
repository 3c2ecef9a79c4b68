// One network node running the paper's scheme (Section III-A).
//
// Instant k (k = 1, 2, …) is four calls, always in this order:
//   measure(y(k))        read the sensor
//   prepare()            advance the observer, encode z(k), emit the packet for k
//   receive(packet)…     zero or more neighbour packets for instant k
//   finish(u)            success if every neighbour's packet arrived, jammed if
//                        none did; update decoders and θ; return u(k)
//
// Receiving from only some neighbours is outside the paper's model (its DoS is
// global). It is reported as Status::partial_delivery and handled
// conservatively as a jammed instant (u = 0, θ zooms out, decoders predict), so
// the agent stays deterministic; the neighbours whose view differed now hold
// different decoder copies, which the sync byte reveals on the next packets.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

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

  struct Neighbour {
    std::uint16_t id = 0;
    Scalar weight = Scalar(0);
    StateDecoder<Scalar, StateSize> decoder;
    Indices z;                ///< indices received for the current instant
    /// Last instant a packet from this sender was accepted: it arrived for the
    /// current instant exactly when last_step == step() (instants start at 1).
    std::uint32_t last_step = 0;
  };

  /// Binds the agent to a configured model (which must outlive it) and its
  /// neighbour list (ids and weights a_ij > 0, distinct, not `id` itself). On
  /// error the agent keeps its previous configuration.
  Status configure(const Model* model, std::uint16_t id, const std::uint16_t* neighbour_ids,
                   const Scalar* weights, std::size_t count) {
    if (model == nullptr) return Status::invalid_argument;
    if (!model->configured()) return Status::not_configured;
    if (count > Slots::capacity()) return Status::too_many_neighbours;
    for (std::size_t a = 0; a < count; ++a) {
      if (!(weights[a] > Scalar(0)) || !std::isfinite(weights[a])) return Status::invalid_argument;
      if (neighbour_ids[a] == id) return Status::invalid_argument;
      for (std::size_t b = 0; b < a; ++b)
        if (neighbour_ids[a] == neighbour_ids[b]) return Status::invalid_argument;
    }
    model_ = model;
    id_ = id;
    const Eigen::Index n = model->state_size();
    neighbours_.clear();
    for (std::size_t a = 0; a < count; ++a) {
      Neighbour slot;
      slot.id = neighbour_ids[a];
      slot.weight = weights[a];
      slot.decoder.resize(n);
      slot.z.setZero(n);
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

  /// Instant 0: x̂(0), x̃(0) = 0, u(0) = 0, θ(0) = θ0; y0 = y(0).
  Status start(const Output& y0) noexcept {
    if (phase_ == Phase::unconfigured) return Status::not_configured;
    if (y0.size() != model_->output_size()) return Status::dimension_mismatch;
    zoom_ = model_->zoom();
    zoom_.reset();
    encoder_.reset();
    for (Neighbour& nb : neighbours_) {
      nb.decoder.reset();
      nb.z.setZero();
      nb.last_step = 0;
    }
    observer_.start(*model_, y0);
    u_.setZero();
    step_ = 0;
    arrived_count_ = 0;
    overflow_ = false;
    overflow_count_ = partial_count_ = sync_mismatch_count_ = rejected_count_ = 0;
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

  /// Advances to instant k+1: observer, encoder. Returns quantizer_overflow
  /// (the packet is still produced, with saturated indices) or ok.
  Status prepare() noexcept {
    if (phase_ != Phase::measured) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    if (step_ == UINT32_MAX) return Status::invalid_argument;  // the wire's instant counter would wrap
    ++step_;
    observer_.advance(*model_, y_now_, u_);
    overflow_ = encoder_.encode(model_->A(), observer_.estimate(), zoom_.theta(), model_->quantizer());
    if (overflow_) ++overflow_count_;
    arrived_count_ = 0;
    phase_ = Phase::prepared;
    return overflow_ ? Status::quantizer_overflow : Status::ok;
  }

  /// Header of the packet prepared for the current instant.
  PacketHeader outgoing_header() const noexcept { return PacketHeader{id_, step_, sync_byte_for_current()}; }
  const Indices& outgoing_indices() const noexcept { return encoder_.indices(); }

  /// Serialises the prepared packet into `buffer` (see packet.hpp).
  Status write_packet(std::uint8_t* buffer, std::size_t capacity, std::size_t& written) const noexcept {
    if (phase_ != Phase::prepared) return Status::wrong_phase;
    return encode_packet(outgoing_header(), encoder_.indices().data(), static_cast<std::size_t>(encoder_.indices().size()),
                         model_->quantizer().R(), buffer, capacity, written);
  }

  /// Admits a decoded packet for the current instant. Refusals leave the agent
  /// unchanged except for the rejection counters.
  Status receive(const PacketHeader& header, const std::int32_t* indices) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    Neighbour* slot = find(header.sender);
    if (slot == nullptr) {
      ++rejected_count_;
      return Status::packet_unknown_sender;
    }
    return admit(*slot, header, indices);
  }

  /// Same as receive() for a caller that already knows which neighbour slot the
  /// packet belongs to (a simulator, or a radio with per-link channels): skips
  /// the search by id but still checks that the sender matches the slot.
  Status receive_from_slot(std::size_t slot, const PacketHeader& header, const std::int32_t* indices) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    if (slot >= neighbours_.size() || neighbours_[slot].id != header.sender) {
      ++rejected_count_;
      return Status::packet_unknown_sender;
    }
    return admit(neighbours_[slot], header, indices);
  }

  /// Parses bytes from the radio and admits them (decode_packet, then receive).
  Status receive_packet(const std::uint8_t* data, std::size_t length) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    PacketHeader header;
    Indices z = encoder_.indices();  // correctly sized scratch (fixed: on the stack)
    const Status s = decode_packet(data, length, static_cast<std::size_t>(z.size()), model_->quantizer().R(), header, z.data());
    if (s != Status::ok) {
      ++rejected_count_;
      return s;
    }
    return receive(header, z.data());
  }

  /// Closes instant k and writes u(k). Returns ok (success), jammed, or
  /// partial_delivery (treated as jammed, see the file comment).
  Status finish(Input& u_out) noexcept {
    if (phase_ != Phase::prepared) return phase_ == Phase::unconfigured ? Status::not_configured : Status::wrong_phase;
    const std::size_t arrived = arrived_count_;
    // An agent without neighbours cannot observe the channel; it counts as success.
    const bool success = arrived == neighbours_.size();
    const Status outcome = success ? Status::ok : (arrived == 0 ? Status::jammed : Status::partial_delivery);
    if (outcome == Status::partial_delivery) ++partial_count_;
    const auto& A = model_->A();
    if (success) {
      const Scalar step = zoom_.theta() * model_->two_sigma();  // θ(k−1)·2σ
      encoder_.update(A, step);
      if constexpr (StateSize != Eigen::Dynamic) {
        // A local accumulator stays in registers (the member could alias the
        // decoder copies being written); same operations in the same order.
        State coupling;
        update_neighbours(A, step, coupling);
        coupling_ = coupling;
      } else {
        update_neighbours(A, step, coupling_);  // run-time size: no temporary (no heap)
      }
      equations::control<EigenArithmetic>(model_->K(), coupling_, u_);
    } else {
      encoder_.predict(A);
      for (Neighbour& nb : neighbours_) nb.decoder.predict(A);
      u_.setZero();
    }
    // A clamp of theta is not an error of this instant: it stays visible through
    // zoom().guard_engaged(), and finish reports the channel's outcome.
    (void)zoom_.update(success);
    phase_ = Phase::idle;
    u_out = u_;
    return outcome;
  }

  // Observation.
  std::uint16_t id() const noexcept { return id_; }
  std::uint32_t step() const noexcept { return step_; }
  Phase phase() const noexcept { return phase_; }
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
  const Input& input() const noexcept { return u_; }
  Scalar theta() const noexcept { return zoom_.theta(); }
  const ZoomParameter<Scalar>& zoom() const noexcept { return zoom_; }
  bool overflowed() const noexcept { return overflow_; }
  std::uint32_t overflow_count() const noexcept { return overflow_count_; }
  std::uint32_t partial_count() const noexcept { return partial_count_; }
  std::uint32_t sync_mismatch_count() const noexcept { return sync_mismatch_count_; }
  std::uint32_t rejected_count() const noexcept { return rejected_count_; }
  const Model& model() const noexcept { return *model_; }

 private:
  using Slots = BoundedVector<Neighbour, MaxNeighbours>;

  // Admission shared by receive() and receive_from_slot(). The common case (an
  // on-time, in-sync packet with valid indices) is tested first with a few
  // comparisons, so that this stays small enough to be inlined into the
  // per-packet call; every refusal is classified by refuse() in the documented
  // order. Same verdicts as the ordered checks: in the prepared phase step_ ≥ 1,
  // so header.step == step_ makes "repeated" exactly slot.last_step == step_.
  Status admit(Neighbour& slot, const PacketHeader& header, const std::int32_t* indices) noexcept {
    const std::uint32_t step = step_;
    if (header.step == step && slot.last_step != step && header.sync == sync_byte_for_current()) {
      if constexpr (StateSize != Eigen::Dynamic) {
        // Read the indices once into registers: the stores below (int32 and
        // uint32) could alias them and the header, and would force reloads.
        const Indices z = Eigen::Map<const Indices>(indices);
        if (indices_in_range(z.data())) {
          slot.z = z;
          slot.last_step = step;
          ++arrived_count_;
          return Status::ok;
        }
      } else if (indices_in_range(indices)) {  // run-time size: no temporary (no heap)
        slot.z = Eigen::Map<const Indices>(indices, slot.z.size());
        slot.last_step = step;
        ++arrived_count_;
        return Status::ok;
      }
    }
    return refuse(slot, header);
  }

  // Why a packet is refused: repeated, stale, sync byte, index range — in that
  // order (only called when admit's test failed, so if none of the first three
  // applies it was the index range); nothing changes except the counters.
  Status refuse(const Neighbour& slot, const PacketHeader& header) noexcept {
    Status verdict = Status::packet_index_out_of_range;
    if (header.step == slot.last_step && header.step != 0) {  // again this instant, or a replay of the last accepted one
      verdict = Status::packet_repeated;
    } else if (header.step != step_) {
      verdict = Status::packet_stale_step;
    } else if (header.sync != sync_byte_for_current()) {
      verdict = Status::packet_sync_mismatch;
      ++sync_mismatch_count_;
    }
    ++rejected_count_;
    return verdict;
  }

  // z ∈ [−R, R] ⇔ z + R ∈ [0, 2R]; unsigned arithmetic wraps instead of
  // overflowing. The trip count is a constant for fixed sizes (unrolled).
  bool indices_in_range(const std::int32_t* indices) const noexcept {
    const Eigen::Index n = StateSize != Eigen::Dynamic ? Eigen::Index{StateSize} : model_->state_size();
    const std::uint32_t R = static_cast<std::uint32_t>(model_->quantizer().R());
    bool out_of_range = false;
    for (Eigen::Index c = 0; c < n; ++c) out_of_range |= static_cast<std::uint32_t>(indices[c]) + R > 2u * R;
    return !out_of_range;
  }

  // Successful instant: every neighbour's decoder copy advances with its z(k),
  // and coupling = Σ_j a_ij (x̃_j − x̃_i) in slot order.
  void update_neighbours(const typename Model::StateMatrix& A, Scalar step, State& coupling) noexcept {
    coupling.setZero();
    for (Neighbour& nb : neighbours_) {
      nb.decoder.update(A, step, nb.z);
      equations::couple(coupling, nb.weight, nb.decoder.value(), encoder_.value());
    }
  }

  // The sync byte of the packet for instant k counts the successes before k.
  std::uint8_t sync_byte_for_current() const noexcept { return zoom_.sync_byte(); }

  Neighbour* find(std::uint16_t sender) noexcept {
    for (Neighbour& nb : neighbours_)
      if (nb.id == sender) return &nb;
    return nullptr;
  }

  const Model* model_ = nullptr;
  std::uint16_t id_ = 0;
  Slots neighbours_;
  StateEncoder<Scalar, StateSize> encoder_;
  Observer<Scalar, StateSize, InputSize, OutputSize> observer_;
  ZoomParameter<Scalar> zoom_;
  Output y_now_;
  Input u_;
  State coupling_;
  std::uint32_t step_ = 0;
  std::size_t arrived_count_ = 0;  ///< neighbour packets admitted for the current instant
  Phase phase_ = Phase::unconfigured;
  bool overflow_ = false;
  std::uint32_t overflow_count_ = 0, partial_count_ = 0, sync_mismatch_count_ = 0, rejected_count_ = 0;
};

}  // namespace qcdos
