// Proof that Agent steps allocate nothing: a counting global operator new and
// Eigen's run-time malloc check around 200 instants of the paper's network.
#define EIGEN_RUNTIME_NO_MALLOC
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include "check.hpp"
#include "paper_network.hpp"

static std::atomic<long> g_allocations{0};

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

int main() {
  static qcdos_test::PaperNetwork<double> net;  // static: no stack/heap question either
  QCDOS_CHECK(net.setup() == qcdos::Status::ok);
  // Sanity: the counter really counts.
  const long before_probe = g_allocations.load();
  delete new int(1);
  QCDOS_CHECK_EQ(g_allocations.load() - before_probe, 1);

  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);  // Eigen asserts on any heap use
  for (int k = 1; k <= 200; ++k) QCDOS_CHECK(net.step(net.jammed_at(k % 50)) == qcdos::Status::ok);
  Eigen::internal::set_is_malloc_allowed(true);
  QCDOS_CHECK_EQ(g_allocations.load() - before, 0);
  std::printf("allocations during 200 instants: %ld\n", g_allocations.load() - before);
  QCDOS_TEST_MAIN_END();
}
