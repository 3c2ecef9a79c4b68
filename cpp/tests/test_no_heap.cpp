// Proof that Agent steps allocate nothing: a counting global operator new and
// Eigen's run-time malloc check around 200 instants of the paper's network.
#define EIGEN_RUNTIME_NO_MALLOC
#include <cstdio>
#include <cstdlib>

#include "check.hpp"
#include "counting_new.hpp"
#include "paper_network.hpp"

int main() {
  static qcdos_test::PaperNetwork<double> net;  // static: no stack/heap question either
  QCDOS_CHECK(net.setup() == qcdos::Status::ok);
  // Sanity: the counter really counts.
  const long before_probe = qcdos_test::allocations.load();
  // Through a volatile pointer: at -O2 GCC may elide a `delete new int` pair
  // (new-expression elision), and the probe would count nothing.
  int* volatile probe_pointer = new int(1);
  delete probe_pointer;
  QCDOS_CHECK_EQ(qcdos_test::allocations.load() - before_probe, 1);

  const long before = qcdos_test::allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);  // Eigen asserts on any heap use
  for (int k = 1; k <= 200; ++k) QCDOS_CHECK(net.step(net.jammed_at(k % 50)) == qcdos::Status::ok);
  Eigen::internal::set_is_malloc_allowed(true);
  QCDOS_CHECK_EQ(qcdos_test::allocations.load() - before, 0);
  std::printf("allocations during 200 instants: %ld\n", qcdos_test::allocations.load() - before);
  QCDOS_TEST_MAIN_END();
}
