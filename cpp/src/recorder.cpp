// prefault: the first touch of fresh output pages, split over threads.
#include <cstddef>
#include <cstdint>

#include "qcdos_host/simulator.hpp"
#include "thread_team.hpp"

namespace qcdos::host {

template <class Scalar>
void prefault(const SimOutputs<Scalar>& out, std::int64_t rows, std::int64_t N, int n, int w, int threads) {
  if (threads < 2) return;
  const std::size_t cells = static_cast<std::size_t>(rows) * static_cast<std::size_t>(N);
  struct Span {
    unsigned char* data;
    std::size_t bytes;
  };
  // Arrays not kept are two rows that the kernel touches itself.
  const auto kept = [cells](bool keep) { return keep ? cells : std::size_t{0}; };
  const Span spans[] = {{reinterpret_cast<unsigned char*>(out.x), cells * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.xhat), kept(out.keep_xhat) * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.xtilde), kept(out.keep_xtilde) * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.u), kept(out.keep_u) * w * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.z), kept(out.keep_z) * n * sizeof(std::int32_t)},
                        {reinterpret_cast<unsigned char*>(out.overflow), cells * sizeof(bool)}};
  std::size_t total = 0;
  for (const Span& s : spans) total += s.bytes;
  if (total < (std::size_t{64} << 20)) return;  // small traces: not worth starting threads
  int team = threads;
  auto touch = [&](int t) {
    for (const Span& s : spans) {
      const std::size_t begin = s.bytes * t / team, end = s.bytes * (t + 1) / team;
      // Writing zero is harmless (the kernel writes every element later) and
      // volatile keeps the compiler from dropping the stores.
      for (std::size_t b = begin; b < end; b += 4096) static_cast<volatile unsigned char*>(s.data)[b] = 0;
    }
  };
  detail::run_on_team(team, touch);
}

template void prefault(const SimOutputs<double>&, std::int64_t, std::int64_t, int, int, int);
template void prefault(const SimOutputs<float>&, std::int64_t, std::int64_t, int, int, int);

}  // namespace qcdos::host
