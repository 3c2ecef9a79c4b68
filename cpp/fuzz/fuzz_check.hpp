// A failed check in a fuzz target: print what failed and abort(), which
// libFuzzer reports as a crash and saves the input that caused it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#define QCDOS_FUZZ_CHECK(cond)                                                        \
  do {                                                                                \
    if (!(cond)) {                                                                    \
      std::fprintf(stderr, "%s:%d: FUZZ CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                   \
    }                                                                                 \
  } while (0)

namespace qcdos_fuzz {

/// Reads the fuzz input front to back; past the end every read returns 0, so a
/// short input is simply a run that stops early (no out-of-bounds read).
class Input {
 public:
  Input(const unsigned char* data, std::size_t size) : data_(data), size_(size) {}
  bool empty() const { return pos_ >= size_; }
  std::size_t remaining() const { return empty() ? 0 : size_ - pos_; }
  unsigned char byte() { return empty() ? 0 : data_[pos_++]; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(byte() | byte() << 8); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(u16()) | static_cast<std::uint32_t>(u16()) << 16; }
  /// Up to `n` bytes (fewer at the end of the input).
  const unsigned char* take(std::size_t& n) {
    if (n > remaining()) n = remaining();
    const unsigned char* p = data_ + pos_;
    pos_ += n;
    return p;
  }

 private:
  const unsigned char* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace qcdos_fuzz
