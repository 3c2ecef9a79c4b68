// Packet wire format bindings (packet format version 2, docs/recovery.md):
// encode_packet / decode_packet / packet_size in the full and compact profiles,
// normal and refresh packets.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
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

struct PyPacket {
  std::uint16_t sender;
  std::uint32_t step;
  std::uint8_t epoch;
  std::uint8_t last_success_age;
  bool request;
  py::array_t<std::int32_t> indices;
  py::object refresh;  ///< None or (xtilde ndarray, theta float, guard bool)
};

PacketProfile check_profile(const std::string& profile) {
  if (profile == "full") return PacketProfile::full;
  if (profile == "compact") return PacketProfile::compact;
  raise_config("profile", "expected 'full' or 'compact', got '" + profile + "'");
}

/// Scalar width of a refresh body: "float64" (host) or "float32" (firmware).
std::size_t check_scalar(const std::string& scalar) {
  if (scalar == "float64") return 8;
  if (scalar == "float32") return 4;
  raise_config("scalar", "expected 'float64' or 'float32', got '" + scalar + "'");
}

// Integer arguments: Python ints or NumPy integers in range; bools (True would
// be 1), floats, None and ints beyond 64 bits are ConfigErrors naming the
// argument. The ranges are the profile's fields.
long long check_R(py::handle R, PacketProfile profile) {
  if (profile == PacketProfile::full)
    return strict_integer(R, "R", 1, kFullMaxR, "expected an integer in [1, 65535] (the full profile's two-byte R)");
  return strict_integer(R, "R", 1, 32767, "expected an integer in [1, 32767] (the compact profile's indices have at most 16 bits)");
}

long long check_n(py::handle n, PacketProfile profile) {
  if (profile == PacketProfile::full)
    return strict_integer(n, "n", 0, static_cast<long long>(kFullMaxStateSize), "expected a state size in [0, 255] (the full profile's one-byte n)");
  return strict_integer(n, "n", 1, static_cast<long long>(kCompactMaxStateSize), "expected a state size in [1, 16] (compact profile)");
}

long long check_config(py::handle c, PacketProfile profile) {
  const long long hi = profile == PacketProfile::full ? 65535 : kCompactMaxConfigId;
  return strict_integer(c, "config_id", 0, hi, "expected an integer in [0, " + std::to_string(hi) + "] for this profile");
}

template <class Scalar>
py::bytes encode_with(const PacketFormat& format, const PacketHeader& header, const std::vector<std::int32_t>& z,
                      std::int32_t R, const std::vector<double>* xtilde, double theta, bool guard) {
  std::vector<Scalar> x;
  RefreshView<Scalar> view;
  if (xtilde != nullptr) {
    for (double v : *xtilde) x.push_back(static_cast<Scalar>(v));
    view = RefreshView<Scalar>{x.data(), static_cast<Scalar>(theta), guard};
  }
  std::vector<std::uint8_t> buffer(packet_size(z.size(), R, format.profile, xtilde != nullptr, sizeof(Scalar)));
  std::size_t written = 0;
  const Status s = encode_packet<Scalar>(format, header, z.data(), z.size(), R, xtilde != nullptr ? &view : nullptr,
                                         buffer.data(), buffer.size(), written);
  if (s != Status::ok) raise_error("PacketError", std::string("encode failed: ") + to_string(s), s);
  return py::bytes(reinterpret_cast<const char*>(buffer.data()), written);
}

template <class Scalar>
PyPacket decode_with(const std::string& raw, std::size_t n, std::int32_t R, const PacketFormat& format) {
  std::vector<std::int32_t> z(n);
  std::vector<Scalar> x(n);
  RefreshOutput<Scalar> body{x.data(), Scalar(0), false};
  PacketHeader header;
  const Status s = decode_packet<Scalar>(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size(), n, R, format,
                                         header, z.data(), &body);
  if (s != Status::ok) {
    std::string why = std::string("packet rejected: ") + to_string(s);
    if (s == Status::packet_wrong_length)
      why += " (got " + std::to_string(raw.size()) + " bytes; a normal packet of this format has " +
             std::to_string(packet_size(n, R, format.profile)) + ")";
    raise_error("PacketError", why, s);
  }
  py::array_t<std::int32_t> indices(static_cast<py::ssize_t>(n));
  for (std::size_t i = 0; i < n; ++i) indices.mutable_data()[i] = z[i];
  py::object refresh = py::none();
  if (header.refresh) {
    py::array_t<Scalar> xt(static_cast<py::ssize_t>(n));
    for (std::size_t i = 0; i < n; ++i) xt.mutable_data()[i] = x[i];
    refresh = py::make_tuple(xt, static_cast<double>(body.theta), body.guard);
  }
  return PyPacket{header.sender, header.step, header.epoch, header.age, header.request, indices, refresh};
}

}  // namespace

void bind_packet(py::module_& m) {
  py::class_<PyPacket>(m, "Packet",
                       "A decoded packet (format version 2): sender id, instant number (k mod 256 in the compact "
                       "profile), epoch field, last-success age, request flag, indices, and the refresh body "
                       "(None, or (xtilde, theta, guard)).")
      .def_readonly("sender", &PyPacket::sender)
      .def_readonly("step", &PyPacket::step)
      .def_readonly("epoch", &PyPacket::epoch)
      .def_readonly("last_success_age", &PyPacket::last_success_age)
      .def_readonly("request", &PyPacket::request)
      .def_readonly("indices", &PyPacket::indices)
      .def_readonly("refresh", &PyPacket::refresh)
      .def("__repr__", [](const PyPacket& p) {
        return "Packet(sender=" + std::to_string(p.sender) + ", step=" + std::to_string(p.step) +
               ", epoch=" + std::to_string(p.epoch) + ", last_success_age=" + std::to_string(p.last_success_age) +
               ", request=" + (p.request ? "True" : "False") + ", indices=" + std::string(py::repr(p.indices)) +
               ", refresh=" + std::string(py::repr(p.refresh)) + ")";
      });

  m.def(
      "encode_packet",
      [](py::object sender_obj, py::object step_obj, py::object indices_obj, py::object R_obj, const std::string& profile_s,
         py::object config_obj, py::object epoch_obj, py::object age_obj, py::object request_obj, py::object refresh_obj) {
        const PacketProfile profile = check_profile(profile_s);
        const bool compact = profile == PacketProfile::compact;
        const long long R = check_R(R_obj, profile);
        const long long sender = compact ? strict_integer(sender_obj, "sender", 0, 255, "expected an id in [0, 255] (compact profile)")
                                         : strict_integer(sender_obj, "sender", 0, 0xFFFF, "expected an id in [0, 65535]");
        const long long step =
            strict_integer(step_obj, "step", 0, 0xFFFFFFFFLL, "expected an instant number in [0, 2^32 - 1]");
        const long long field_max = compact ? 15 : 255;
        const std::string field_range = "expected an integer in [0, " + std::to_string(field_max) + "] for this profile";
        const long long epoch = strict_integer(epoch_obj, "epoch", 0, field_max, field_range);
        const long long age = strict_integer(age_obj, "last_success_age", 0, field_max, field_range);
        const long long config = check_config(config_obj, profile);
        if (!py::isinstance<py::bool_>(request_obj)) raise_config("request", "expected True or False");
        // No forcecast: 1.7 must not silently become 1 (to_integer_array refuses
        // non-integer values, bools and non-numeric input with ConfigError("indices")).
        const auto idx = qcdos::bindings::to_integer_array(indices_obj, "indices");
        if (idx.shape.size() != 1) raise_config("indices", "expected a 1-D integer array of length n");
        const std::size_t n = idx.values.size();
        if (compact ? (n < 1 || n > kCompactMaxStateSize) : n > kFullMaxStateSize)
          raise_config("indices", compact ? "the compact profile carries 1 to 16 indices" : "the full profile carries at most 255 indices");
        std::vector<std::int32_t> z(n);
        for (std::size_t i = 0; i < n; ++i) {
          const long long v = idx.values[i];
          if (v < -R || v > R)
            raise_error("PacketError", "index " + std::to_string(v) + " at position " + std::to_string(i) +
                                           " is outside [-R, R] = [" + std::to_string(-R) + ", " + std::to_string(R) + "]",
                        Status::packet_index_out_of_range);
          z[i] = static_cast<std::int32_t>(v);
        }
        PacketHeader header;
        header.sender = static_cast<std::uint16_t>(sender);
        header.step = static_cast<std::uint32_t>(step);
        header.epoch = static_cast<std::uint8_t>(epoch);
        header.age = static_cast<std::uint8_t>(age);
        header.request = request_obj.cast<bool>();
        const PacketFormat format{profile, static_cast<std::uint16_t>(config)};
        if (refresh_obj.is_none())
          return encode_with<double>(format, header, z, static_cast<std::int32_t>(R), nullptr, 0.0, false);
        // refresh = (xtilde, theta, guard, scalar)
        if (!py::isinstance<py::tuple>(refresh_obj) || py::len(refresh_obj) != 4)
          raise_config("refresh", "expected None or a tuple (xtilde, theta, guard, scalar)");
        const py::tuple body = refresh_obj.cast<py::tuple>();
        qcdos::bindings::require_real_array(body[0], "refresh");
        py::array_t<double, py::array::c_style | py::array::forcecast> xt = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(body[0]);
        if (!xt || xt.ndim() != 1 || static_cast<std::size_t>(xt.shape(0)) != n)
          raise_config("refresh", "xtilde must be a 1-D real array of length n = " + std::to_string(n));
        std::vector<double> x(xt.data(), xt.data() + n);
        const double theta = qcdos::bindings::strict_real(body[1], "refresh");
        if (!py::isinstance<py::bool_>(body[2])) raise_config("refresh", "guard must be True or False");
        const bool guard = body[2].cast<bool>();
        if (!py::isinstance<py::str>(body[3])) raise_config("refresh", "scalar must be 'float64' or 'float32'");
        const std::size_t width = check_scalar(body[3].cast<std::string>());
        for (double v : x)
          if (!std::isfinite(v)) raise_config("refresh", "xtilde must be finite");
        if (!std::isfinite(theta) || !(theta > 0)) raise_config("refresh", "theta must be finite and > 0");
        if (width == 4) return encode_with<float>(format, header, z, static_cast<std::int32_t>(R), &x, theta, guard);
        return encode_with<double>(format, header, z, static_cast<std::int32_t>(R), &x, theta, guard);
      },
      py::arg("sender"), py::arg("step"), py::arg("indices"), py::arg("R"), py::kw_only(), py::arg("profile") = "full",
      py::arg("config_id") = 0, py::arg("epoch") = 0, py::arg("last_success_age") = 0, py::arg("request") = false,
      py::arg("refresh") = py::none(),
      "Serialise one packet (format version 2: header, bit-packed indices, optional refresh body, CRC-16) to "
      "bytes. refresh: None or (xtilde, theta, guard, scalar) with scalar 'float64' or 'float32'.");

  m.def(
      "decode_packet",
      [](py::object data, py::object n_obj, py::object R_obj, const std::string& profile_s, py::object config_obj,
         const std::string& scalar) {
        const PacketProfile profile = check_profile(profile_s);
        const long long R = check_R(R_obj, profile);
        const long long n = check_n(n_obj, profile);
        const long long config = check_config(config_obj, profile);
        const std::size_t width = check_scalar(scalar);
        const std::string raw = strict_bytes(data, "data");
        const PacketFormat format{profile, static_cast<std::uint16_t>(config)};
        if (width == 4) return decode_with<float>(raw, static_cast<std::size_t>(n), static_cast<std::int32_t>(R), format);
        return decode_with<double>(raw, static_cast<std::size_t>(n), static_cast<std::int32_t>(R), format);
      },
      py::arg("data"), py::arg("n"), py::arg("R"), py::kw_only(), py::arg("profile") = "full", py::arg("config_id") = 0,
      py::arg("scalar") = "float64",
      "Parse bytes into a Packet for a receiver of this format; raises PacketError whose status names the failed "
      "check (e.g. packet_range_mismatch, packet_state_size_mismatch, packet_config_mismatch).");

  m.def(
      "packet_size",
      [](py::object n_obj, py::object R_obj, const std::string& profile_s, bool refresh, const std::string& scalar) {
        const PacketProfile profile = check_profile(profile_s);
        const long long n = check_n(n_obj, profile);  // as decode_packet
        const long long R = check_R(R_obj, profile);
        const std::size_t width = check_scalar(scalar);
        return packet_size(static_cast<std::size_t>(n), static_cast<std::int32_t>(R), profile, refresh, width);
      },
      py::arg("n"), py::arg("R"), py::kw_only(), py::arg("profile") = "full", py::arg("refresh") = false,
      py::arg("scalar") = "float64", "Length in bytes of a packet with n indices (a refresh packet with refresh=True).");
  m.def("crc16", [](py::object data) {
    const std::string raw = strict_bytes(data, "data");
    return crc16_ccitt(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
  }, py::arg("data"), "CRC-16/CCITT-FALSE of bytes.");
  m.attr("PACKET_VERSION") = kPacketVersion;
}
