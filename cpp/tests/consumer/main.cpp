// Steps a two-agent scalar network with the installed headers.
#include <cstdio>

#include <qcdos/qcdos.hpp>

int main() {
  using Model = qcdos::AgentModel<double, 1, 1, 1>;
  using AgentT = qcdos::Agent<double, 1, 1, 1, 2>;
  using qcdos::Status;
  Model model;
  Model::StateMatrix A;
  A << 1.1;
  Model::InputMatrix B;
  B << 1.0;
  Model::OutputMatrix C;
  C << 1.0;
  Model::ObserverGain F;
  F << 0.0;
  Model::FeedbackGain K;
  K << 0.44;
  if (model.configure(A, B, C, F, K, qcdos::ObserverKind::measured_state, 0.67, 1.0962, 1.0, 0.5, 19) != Status::ok)
    return 1;
  AgentT agents[2];
  const std::uint16_t nb0[1] = {1}, nb1[1] = {0};
  const double w[1] = {1.0};
  if (agents[0].configure(&model, 0, nb0, w, 1) != Status::ok || agents[1].configure(&model, 1, nb1, w, 1) != Status::ok)
    return 1;
  double x[2] = {1.0, -1.0};
  AgentT::Input u[2];
  for (int i = 0; i < 2; ++i) {
    if (agents[i].start(AgentT::Output::Constant(x[i])) != Status::ok) return 1;
    u[i].setZero();
  }
  for (int k = 1; k <= 80; ++k) {
    std::uint8_t buf[2][48];  // a normal packet is 18 bytes here (n = 1, R = 19), a refresh 36
    std::size_t len[2];
    for (int i = 0; i < 2; ++i) {
      x[i] = 1.1 * x[i] + u[i](0);
      if (agents[i].measure(AgentT::Output::Constant(x[i])) != Status::ok) return 2;
      if (qcdos::is_error(agents[i].prepare())) return 2;
      if (agents[i].write_packet(buf[i], sizeof buf[i], len[i]) != Status::ok) return 2;
    }
    if (agents[0].receive_packet(buf[1], len[1]) != Status::ok || agents[1].receive_packet(buf[0], len[0]) != Status::ok)
      return 2;
    for (int i = 0; i < 2; ++i)
      if (agents[i].finish(u[i]) != Status::ok) return 2;
  }
  const double gap = x[0] - x[1];
  std::printf("consumer: |x0 - x1| after 80 instants = %g\n", gap < 0 ? -gap : gap);
  return (gap < 1e-3 && gap > -1e-3) ? 0 : 3;
}
