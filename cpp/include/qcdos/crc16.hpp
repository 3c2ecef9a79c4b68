// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor):
// the common radio-link CRC; check value for "123456789" is 0x29B1.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qcdos {

constexpr std::uint16_t crc16_ccitt(const std::uint8_t* data, std::size_t length,
                                    std::uint16_t crc = 0xFFFFu) noexcept {
  for (std::size_t i = 0; i < length; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (static_cast<std::uint16_t>(data[i]) << 8));
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000u) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021u) : static_cast<std::uint16_t>(crc << 1);
    }
  }
  return crc;
}

}  // namespace qcdos
