// A firmware translation unit: everything instantiated with fixed sizes under
// -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC -Wall -Wextra -Werror, for the
// scalar type QCDOS_TU_SCALAR (float or double). It also runs a short loop.
#include <cstdio>

#include "paper_network.hpp"

using Scalar = QCDOS_TU_SCALAR;

template class qcdos::Agent<Scalar, 2, 2, 1, 4>;
template class qcdos::Agent<Scalar, 1, 1, 1, 8>;
template class qcdos::LinearPlant<Scalar, 1, 1, 1>;
template class qcdos::UniformQuantizer<Scalar>;
template class qcdos::ZoomParameter<Scalar>;

int main() {
  static qcdos_test::PaperNetwork<Scalar> net;
  if (net.setup() != qcdos::Status::ok) return 1;
  for (int k = 1; k <= 60; ++k)
    if (net.step(net.jammed_at(k)) != qcdos::Status::ok) return 2;
  if (net.copy_mismatches != 0) return 3;
  std::printf("firmware TU (%s): 60 instants, theta = %g\n", sizeof(Scalar) == 4 ? "float" : "double",
              static_cast<double>(net.agents[0].theta()));
  return 0;
}
