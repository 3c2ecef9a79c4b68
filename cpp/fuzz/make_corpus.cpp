// Writes the seed corpus of the fuzz targets (cpp/fuzz/corpus/<target>/):
//
//   make_corpus <corpus-dir>
//
// (scripts/fuzz.sh --make-corpus builds and runs it). Seeds are valid inputs in
// each target's input format, built from packets the firmware itself encodes:
// valid packets for every (n, R) class of the decoder, the genuine packets of
// agent_fixture.hpp's network for every receiver (delivered, repeated, from a
// stranger, corrupted) and a C API session of a few instants. The fuzzer
// mutates from there; it does not need them to be independent of the code.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "agent_fixture.hpp"
#include "qcdos/packet.hpp"

namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

void write(const fs::path& dir, int index, const Bytes& bytes) {
  fs::create_directories(dir);
  char name[32];
  std::snprintf(name, sizeof name, "seed_%03d", index);
  std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                                     static_cast<std::streamsize>(bytes.size()));
}

void decode_packet_seeds(const fs::path& dir) {
  int index = 0;
  // Indices of fuzz_decode_packet.cpp's R table: 1, 5, 255, 32767, 65535.
  const int r_index[] = {0, 3, 7, 9, 11};
  const std::int32_t r_value[] = {1, 5, 255, 32767, 65535};
  // Flags of byte 0 (fuzz_decode_packet.cpp): bit 3 compact, bit 4 float, bit 5 a configuration id.
  for (const unsigned profile_bits : {0x00u, 0x08u | 0x20u})
    for (int n = 0; n <= 5; ++n)
      for (int r = 0; r < 5; ++r) {
        const bool compact = profile_bits != 0;
        const std::int32_t R = r_value[r];
        if (!qcdos::packet_format_fits(compact ? qcdos::PacketProfile::compact : qcdos::PacketProfile::full,
                                       static_cast<std::size_t>(n), R))
          continue;
        const qcdos::PacketFormat f{compact ? qcdos::PacketProfile::compact : qcdos::PacketProfile::full,
                                    static_cast<std::uint16_t>(compact ? 9 : 0)};
        std::vector<std::int32_t> z(static_cast<std::size_t>(n));
        for (int c = 0; c < n; ++c) z[static_cast<std::size_t>(c)] = (c % 3 == 0) ? R : (c % 3 == 1 ? -R : c - 2);
        qcdos::PacketHeader h;
        h.sender = static_cast<std::uint16_t>(n + 1);
        h.step = static_cast<std::uint32_t>(100 * n + r);
        h.epoch = static_cast<std::uint8_t>(r);
        h.age = static_cast<std::uint8_t>(n);
        h.request = r % 2 == 1;
        const bool refresh = (n + r) % 2 == 1;  // every other seed carries a refresh body (double)
        const std::vector<double> x(static_cast<std::size_t>(n), 0.5);
        const qcdos::RefreshView<double> body{x.data(), 0.25, false};
        Bytes packet(qcdos::packet_size(static_cast<std::size_t>(n), R, f.profile, refresh, 8));
        std::size_t written = 0;
        if (qcdos::encode_packet<double>(f, h, z.data(), static_cast<std::size_t>(n), R, refresh ? &body : nullptr,
                                         packet.data(), packet.size(), written) != qcdos::Status::ok)
          std::abort();
        Bytes seed{static_cast<std::uint8_t>(static_cast<unsigned>(n) | profile_bits), static_cast<std::uint8_t>(r_index[r])};
        seed.insert(seed.end(), packet.begin(), packet.end());
        write(dir, index++, seed);
      }
}

// The seeds of one fixture history (bits 4-5 of every seed's flags byte).
template <class S, bool RunTime>
void agent_seeds_of(const fs::path& dir, const qcdos_fuzz::AgentFixture<S, RunTime>& f, int& index) {
  if (!f.ok) std::abort();
  const unsigned h = static_cast<unsigned>(f.history) << 4;
  for (int receiver = 0; receiver < 4; ++receiver) {
    const auto& a = f.agents[static_cast<std::size_t>(receiver)];
    auto genuine = [&](std::size_t slot) { return static_cast<std::uint8_t>(0x80u | (a.neighbour(slot)->id << 4)); };
    Bytes all{static_cast<std::uint8_t>(receiver | 8 | h)};  // every neighbour's packet, then finish
    for (std::size_t slot = 0; slot < a.neighbour_count(); ++slot) all.push_back(genuine(slot));
    write(dir, index++, all);
    Bytes repeated = all;  // the first one twice
    repeated.push_back(genuine(0));
    write(dir, index++, repeated);
    Bytes own{static_cast<std::uint8_t>(receiver | 8 | h), static_cast<std::uint8_t>(0x80u | (receiver << 4))};
    write(dir, index++, own);  // its own packet: unknown sender, then a jammed close
    Bytes corrupted{static_cast<std::uint8_t>(receiver | 4 | 8 | h), static_cast<std::uint8_t>(genuine(0) | 9)};
    for (int i = 0; i < 15; ++i) corrupted.push_back(i == 9 ? 1 : (i == 14 ? 3 : 0));  // instant 7 → 6, another age
    write(dir, index++, corrupted);
    const auto& p = f.packets[a.neighbour(0)->id];
    Bytes raw{static_cast<std::uint8_t>(receiver | h), static_cast<std::uint8_t>(p.size())};
    raw.insert(raw.end(), p.begin(), p.end());  // the same bytes as a raw record
    write(dir, index++, raw);
    // A refresh from the first neighbour for this instant (its own x~, theta and
    // header), as a raw record: resets the copy, verifies, stores z.
    const auto& sender = f.agents[a.neighbour(0)->id];
    std::vector<S> x(2);
    x[0] = sender.own_decoded()(0);
    x[1] = sender.own_decoded()(1);
    const qcdos::RefreshView<S> body{x.data(), sender.theta(), false};
    Bytes refresh(qcdos::packet_size(2, 5, qcdos::PacketProfile::full, true, sizeof(S)));
    std::size_t written = 0;
    if (qcdos::encode_packet<S>(qcdos::PacketFormat{}, sender.outgoing_header(), sender.outgoing_indices().data(), 2, 5,
                                &body, refresh.data(), refresh.size(), written) != qcdos::Status::ok)
      std::abort();
    Bytes with_refresh{static_cast<std::uint8_t>(receiver | 8 | h), static_cast<std::uint8_t>(refresh.size())};
    with_refresh.insert(with_refresh.end(), refresh.begin(), refresh.end());
    write(dir, index++, with_refresh);
  }
}

template <class S, bool RunTime>
void agent_seeds(const fs::path& dir) {
  int index = 0;
  using Fixture = qcdos_fuzz::AgentFixture<S, RunTime>;
  for (int history = 0; history < Fixture::kHistories; ++history)
    agent_seeds_of<S, RunTime>(dir, Fixture(history), index);
}
// The C API session: fuzz_capi.cpp's opcodes, one byte each, then arguments.
void capi_seeds(const fs::path& dir) {
  Bytes s(8, 0x5A);                // garbage seed
  s.insert(s.end(), {0});          // model_init
  s.insert(s.end(), {1, 0xFF, 0}); // model_configure: no parameter perturbed, Luenberger
  s.insert(s.end(), {2});          // agent_init
  s.insert(s.end(), {3, 0, 1, 1, 0});  // agent_configure: id 0, one neighbour (1), weight 1
  s.insert(s.end(), {4, 0, 8});    // start, y0 = 8/16
  write(dir, 0, s);
  for (std::uint8_t k = 1; k <= 3; ++k) {
    s.insert(s.end(), {5, 0, 8, 0});  // measure y = 0.5
    s.insert(s.end(), {6});           // prepare
    s.insert(s.end(), {7, 40});       // write_packet, capacity 40
    // receive a crafted packet from agent 1 for instant k: age 1 (k >= 2) or 0, epoch 0, a refresh at k = 3
    s.insert(s.end(), {8, 0, 1, k, static_cast<std::uint8_t>((k >= 2 ? 1 : 0) | (k == 3 ? 0x20 : 0)), 2, 0xFE, 4, 8, 8, 8});
    s.insert(s.end(), {9});           // finish
    write(dir, k, s);
  }
  Bytes refused(8, 0x11);  // every call before init
  for (std::uint8_t op = 1; op <= 9; ++op) refused.insert(refused.end(), {op, 0, 0, 0, 0});
  write(dir, 4, refused);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_corpus <corpus-dir>\n");
    return 2;
  }
  const fs::path root(argv[1]);
  decode_packet_seeds(root / "decode_packet");
  agent_seeds<float, false>(root / "agent_fixed_float");
  agent_seeds<double, false>(root / "agent_fixed_double");
  agent_seeds<float, true>(root / "agent_dynamic_float");
  agent_seeds<double, true>(root / "agent_dynamic_double");
  capi_seeds(root / "capi");
  std::printf("seed corpus written to %s\n", root.string().c_str());
  return 0;
}
