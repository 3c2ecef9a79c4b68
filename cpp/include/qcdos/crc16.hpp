// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor):
// the common radio-link CRC; check value for "123456789" is 0x29B1.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qcdos {

namespace detail {

// The CRC register's change for each value of its top four bits shifted out:
// four steps of the bitwise algorithm at once. Sixteen entries (32 bytes of
// flash) take two table steps per byte instead of eight conditional shifts,
// which made the CRC most of a packet's decoding on a Cortex-M4F.
struct Crc16Nibbles {
  std::uint16_t value[16];
};

constexpr Crc16Nibbles make_crc16_nibbles() noexcept {
  Crc16Nibbles t{};
  for (unsigned n = 0; n < 16; ++n) {
    std::uint16_t crc = static_cast<std::uint16_t>(n << 12);
    for (int bit = 0; bit < 4; ++bit)
      crc = (crc & 0x8000u) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021u) : static_cast<std::uint16_t>(crc << 1);
    t.value[n] = crc;
  }
  return t;
}

inline constexpr Crc16Nibbles kCrc16Nibbles = make_crc16_nibbles();

}  // namespace detail

constexpr std::uint16_t crc16_ccitt(const std::uint8_t* data, std::size_t length,
                                    std::uint16_t crc = 0xFFFFu) noexcept {
  for (std::size_t i = 0; i < length; ++i) {
    const unsigned byte = data[i];
    crc = static_cast<std::uint16_t>((crc << 4) ^ detail::kCrc16Nibbles.value[(crc >> 12) ^ (byte >> 4)]);
    crc = static_cast<std::uint16_t>((crc << 4) ^ detail::kCrc16Nibbles.value[(crc >> 12) ^ (byte & 0x0Fu)]);
  }
  return crc;
}

namespace detail {
constexpr std::uint8_t kCrc16Check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
static_assert(crc16_ccitt(kCrc16Check, 9) == 0x29B1u, "CRC-16/CCITT-FALSE check value");
}  // namespace detail

}  // namespace qcdos
