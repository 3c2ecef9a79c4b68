// Packet wire format bindings: encode_packet / decode_packet.
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "common.hpp"
#include "strict_args.hpp"
#include "qcdos/packet.hpp"

namespace py = pybind11;
using namespace qcdos;
using qcdos::bindings::raise_config;
using qcdos::bindings::raise_error;
using qcdos::bindings::strict_bytes;
using qcdos::bindings::strict_integer;

namespace {

// The largest n the Python packet functions take (a sanity bound on the
// buffer they allocate; the firmware's n is its compile-time state size).
constexpr long long kMaxPacketStateSize = 4096;
constexpr const char* kStateSizeRange = "expected a state size in [0, 4096]";

struct PyPacket {
  std::uint16_t sender;
  std::uint32_t step;
  std::uint8_t sync;
  py::array_t<std::int32_t> indices;
};

// Integer arguments: Python ints or NumPy integers in range; bools (True would
// be 1), floats, None and ints beyond 64 bits are ConfigErrors naming the argument.
long long check_R(py::handle R) {
  return strict_integer(R, "R", 1, kMaxQuantizerR, "expected an integer in [1, " + std::to_string(kMaxQuantizerR) + "]");
}

long long check_n(py::handle n) { return strict_integer(n, "n", 0, kMaxPacketStateSize, kStateSizeRange); }

}  // namespace

void bind_packet(py::module_& m) {
  py::class_<PyPacket>(m, "Packet", "A decoded packet: sender id, instant number, sync byte and indices.")
      .def_readonly("sender", &PyPacket::sender)
      .def_readonly("step", &PyPacket::step)
      .def_readonly("sync", &PyPacket::sync)
      .def_readonly("indices", &PyPacket::indices)
      .def("__repr__", [](const PyPacket& p) {
        return "Packet(sender=" + std::to_string(p.sender) + ", step=" + std::to_string(p.step) +
               ", sync=" + std::to_string(p.sync) + ", indices=" + std::string(py::repr(p.indices)) + ")";
      });

  m.def(
      "encode_packet",
      [](py::object sender_obj, py::object step_obj, py::object indices_obj, py::object R_obj, py::object sync_obj) {
        const long long R = check_R(R_obj);
        const long long sender = strict_integer(sender_obj, "sender", 0, 0xFFFF, "expected an id in [0, 65535]");
        const long long step =
            strict_integer(step_obj, "step", 0, 0xFFFFFFFFLL, "expected an instant number in [0, 2^32 - 1]");
        const long long sync = strict_integer(sync_obj, "sync", 0, 255, "expected a byte in [0, 255]");
        // No forcecast: 1.7 must not silently become 1 (to_integer_array refuses
        // non-integer values, bools and non-numeric input with ConfigError("indices")).
        const auto idx = qcdos::bindings::to_integer_array(indices_obj, "indices");
        if (idx.shape.size() != 1) raise_config("indices", "expected a 1-D integer array of length n");
        std::vector<std::int32_t> z(idx.values.size());
        for (std::size_t i = 0; i < idx.values.size(); ++i) {
          const long long v = idx.values[i];
          if (v < -R || v > R)
            raise_error("PacketError", "index " + std::to_string(v) + " at position " + std::to_string(i) +
                                           " is outside [-R, R] = [" + std::to_string(-R) + ", " + std::to_string(R) + "]",
                        Status::packet_index_out_of_range);
          z[i] = static_cast<std::int32_t>(v);
        }
        std::vector<std::uint8_t> buffer(packet_size(z.size(), static_cast<std::int32_t>(R)));
        std::size_t written = 0;
        PacketHeader header{static_cast<std::uint16_t>(sender), static_cast<std::uint32_t>(step),
                            static_cast<std::uint8_t>(sync)};
        const Status s = encode_packet(header, z.data(), z.size(), static_cast<std::int32_t>(R), buffer.data(),
                                       buffer.size(), written);
        if (s != Status::ok) raise_error("PacketError", std::string("encode failed: ") + to_string(s), s);
        return py::bytes(reinterpret_cast<const char*>(buffer.data()), written);
      },
      py::arg("sender"), py::arg("step"), py::arg("indices"), py::arg("R"), py::arg("sync") = py::int_(0),
      "Serialise one packet (header, bit-packed indices, CRC-16) to bytes.");

  m.def(
      "decode_packet",
      [](py::object data, py::object n_obj, py::object R_obj) {
        const long long R = check_R(R_obj);
        const long long n = check_n(n_obj);
        const std::string raw = strict_bytes(data, "data");
        std::vector<std::int32_t> z(static_cast<std::size_t>(n));
        PacketHeader header;
        const Status s = decode_packet(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size(),
                                       static_cast<std::size_t>(n), static_cast<std::int32_t>(R), header, z.data());
        if (s != Status::ok) {
          std::string why = std::string("packet rejected: ") + to_string(s);
          if (s == Status::packet_wrong_length)
            why += " (got " + std::to_string(raw.size()) + " bytes, expected " +
                   std::to_string(packet_size(static_cast<std::size_t>(n), static_cast<std::int32_t>(R))) + ")";
          raise_error("PacketError", why, s);
        }
        py::array_t<std::int32_t> indices(static_cast<py::ssize_t>(n));
        for (long long i = 0; i < n; ++i) indices.mutable_data()[i] = z[static_cast<std::size_t>(i)];
        return PyPacket{header.sender, header.step, header.sync, indices};
      },
      py::arg("data"), py::arg("n"), py::arg("R"),
      "Parse bytes into a Packet; raises PacketError naming the failed check.");

  m.def("packet_size", [](py::object n_obj, py::object R_obj) {
    const long long n = check_n(n_obj);  // as decode_packet
    const long long R = check_R(R_obj);
    return packet_size(static_cast<std::size_t>(n), static_cast<std::int32_t>(R));
  }, py::arg("n"), py::arg("R"), "Length in bytes of a packet with n indices.");
  m.def("crc16", [](py::object data) {
    const std::string raw = strict_bytes(data, "data");
    return crc16_ccitt(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
  }, py::arg("data"), "CRC-16/CCITT-FALSE of bytes.");
  m.attr("PACKET_VERSION") = kPacketVersion;
}
