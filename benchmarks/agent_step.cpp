// Instruction-count benchmark of the firmware Agent step (measure → prepare →
// receive × degree → finish), n = 2, w = 2, v = 1, degree 4, double, fixed
// sizes: N agents on a ring with chords (i±1, i±2), packets handed over as
// (header, indices) — the simulator's path — or as bytes (`bytes` mode: the
// radio path with bit packing and CRC). Run under
//   valgrind --tool=callgrind --instr-atstart=no ./agent_step N STEPS MODE
// only the instant loop is instrumented (callgrind client requests).
#include <valgrind/callgrind.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "qcdos/qcdos.hpp"

using Model = qcdos::AgentModel<double, 2, 2, 1>;
using AgentT = qcdos::Agent<double, 2, 2, 1, 4>;
using Plant = qcdos::LinearPlant<double, 2, 2, 1>;

int main(int argc, char** argv) {
  const int N = argc > 1 ? std::atoi(argv[1]) : 1000;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 100;
  const bool bytes = argc > 3 && std::strcmp(argv[3], "bytes") == 0;
  Model model;
  Model::StateMatrix A;
  A << 1.1162, 0.1109, 0.2218, 1.1162;
  Model::InputMatrix B;
  B << 0.1052, 0.0053, 0, 0.1052;
  Model::OutputMatrix C;
  C << 1, 2;
  Model::ObserverGain F;
  F << 0.2757, 0.2134;
  Model::FeedbackGain K;
  K << 1.0, 0, 0, 1.0;
  if (model.configure(A, B, C, F, K, qcdos::ObserverKind::luenberger, 0.85, 1.4, 2.0, 0.5, 1000) != qcdos::Status::ok)
    return 1;
  std::vector<AgentT> agents(N);
  std::vector<Plant> plants(N);
  std::vector<AgentT::Input> u(N);
  for (int i = 0; i < N; ++i) {
    const std::uint16_t nb[4] = {static_cast<std::uint16_t>((i + N - 2) % N), static_cast<std::uint16_t>((i + N - 1) % N),
                                 static_cast<std::uint16_t>((i + 1) % N), static_cast<std::uint16_t>((i + 2) % N)};
    const double w[4] = {1, 1, 1, 1};
    if (agents[i].configure(&model, static_cast<std::uint16_t>(i), nb, w, 4) != qcdos::Status::ok) return 2;
    Plant::State x0;
    x0 << std::sin(0.37 * i), std::cos(0.11 * i);
    if (plants[i].configure(A, B, C, x0) != qcdos::Status::ok || agents[i].start(plants[i].output()) != qcdos::Status::ok)
      return 2;
    u[i].setZero();
  }
  std::vector<std::array<std::uint8_t, 16>> wire(N);
  std::vector<std::size_t> len(N);
  std::size_t jammed_instants = 0;
  bool refused = false;  // a firmware loop checks every status; so does this one (one OR per call)
  CALLGRIND_START_INSTRUMENTATION;
  for (int k = 1; k <= steps; ++k) {
    const bool jammed = (k % 5) == 0;  // 20 % of instants jammed
    jammed_instants += jammed;
    for (int i = 0; i < N; ++i) {
      plants[i].step(u[i]);
      refused |= qcdos::is_error(agents[i].measure(plants[i].output()));
      refused |= qcdos::is_error(agents[i].prepare());
      if (bytes) refused |= qcdos::is_error(agents[i].write_packet(wire[i].data(), wire[i].size(), len[i]));
    }
    if (!jammed) {
      for (int i = 0; i < N; ++i)
        for (std::size_t s = 0; s < 4; ++s) {
          const int j = agents[i].neighbour(s)->id;
          if (bytes) {
            refused |= qcdos::is_error(agents[i].receive_packet(wire[j].data(), len[j]));
          } else {
            refused |= qcdos::is_error(agents[i].receive(agents[j].outgoing_header(), agents[j].outgoing_indices().data()));
          }
        }
    }
    for (int i = 0; i < N; ++i) refused |= qcdos::is_error(agents[i].finish(u[i]));
  }
  CALLGRIND_STOP_INSTRUMENTATION;
  if (refused) {
    std::printf("a firmware call was refused\n");
    return 3;
  }
  std::printf("N=%d steps=%d mode=%s jammed=%zu theta=%g\n", N, steps, bytes ? "bytes" : "direct", jammed_instants,
              agents[0].theta());
  return 0;
}
