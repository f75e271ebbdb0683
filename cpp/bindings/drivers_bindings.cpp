// fsai._core.drivers: the Robosense Helios 16P decoder. Datagrams go in as bytes (any 1-D
// buffer of bytes) and are decoded with the GIL released. A finished scan's buffers are handed
// to numpy without a copy: the arrays share one capsule that owns the scan, and when numpy
// drops the last of them the capsule gives the buffers back to the decoder's pool, so that a
// warm decoder allocates nothing (the decoder starts each new scan on a pooled buffer; it never
// writes into one numpy still holds).
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bindings.hpp"
#include "drivers/helios_config.hpp"
#include "drivers/helios_decoder.hpp"
#include "drivers/helios_protocol.hpp"

namespace py = pybind11;

namespace fsai::bindings {

namespace {

using drivers::HeliosScan;
using drivers::ScanPool;
namespace helios = drivers::helios;

// The decoder and the lock that keeps two Python threads from sharing it.
struct Decoder {
  explicit Decoder(const drivers::HeliosConfig& config) : decoder(config) {}
  drivers::HeliosDecoder decoder;
  std::mutex mutex;
};

// A finished scan while numpy holds its arrays.
struct HandedScan {
  HeliosScan scan;
  std::shared_ptr<ScanPool> pool;
};

void give_back(void* pointer) {
  std::unique_ptr<HandedScan> handed(static_cast<HandedScan*>(pointer));
  handed->pool->release(std::move(handed->scan));
}

py::dict scan_to_dict(HeliosScan&& scan, const std::shared_ptr<ScanPool>& pool) {
  auto owned = std::make_unique<HandedScan>(HandedScan{std::move(scan), pool});
  HeliosScan& s = owned->scan;
  const auto rows = static_cast<py::ssize_t>(s.rows());
  py::capsule base(owned.get(), &give_back);
  owned.release();  // the capsule owns it now
  py::dict d;
  d["stamp"] = s.stamp;
  d["points"] = py::array_t<float>({rows, py::ssize_t{4}},
                                   {py::ssize_t{4 * sizeof(float)}, py::ssize_t{sizeof(float)}},
                                   s.points.data(), base);
  d["rings"] = py::array_t<std::uint8_t>({rows}, {py::ssize_t{1}}, s.rings_of_rows.data(), base);
  d["times"] = py::array_t<float>({rows}, {py::ssize_t{sizeof(float)}}, s.times.data(), base);
  d["layers"] = s.layers;
  d["rings_count"] = s.rings;
  d["columns"] = s.columns;
  d["filled_columns"] = s.filled_columns;
  return d;
}

// The completed scans as dicts (`done` stays empty, and allocates nothing, but when one is).
py::list to_list(std::vector<HeliosScan>& done, const std::shared_ptr<ScanPool>& pool) {
  py::list out;
  for (HeliosScan& scan : done) out.append(scan_to_dict(std::move(scan), pool));
  return out;
}

// A contiguous 1-D view of the datagram's bytes.
py::buffer_info bytes_of(const py::object& datagram) {
  if (!PyObject_CheckBuffer(datagram.ptr())) {
    throw py::type_error("datagram must be bytes (or a contiguous 1-D buffer of bytes)");
  }
  py::buffer_info info = py::reinterpret_borrow<py::buffer>(datagram).request();
  if (info.ndim != 1 || info.itemsize != 1 || (info.shape[0] > 1 && info.strides[0] != 1)) {
    throw py::type_error("datagram must be bytes (or a contiguous 1-D buffer of bytes)");
  }
  return info;
}

void feed_bytes(Decoder& self, const std::uint8_t* data, std::size_t size, double stamp,
                std::vector<HeliosScan>& done) {
  py::gil_scoped_release release;
  const std::lock_guard<std::mutex> lock(self.mutex);
  self.decoder.feed(data, size, stamp);
  self.decoder.take_completed(done);
}

// bytes (what a socket gives) are read in place; another buffer through the buffer protocol.
py::list feed(Decoder& self, const py::object& datagram, double arrival_stamp) {
  std::vector<HeliosScan> done;
  if (PyBytes_Check(datagram.ptr())) {
    const auto* data = reinterpret_cast<const std::uint8_t*>(PyBytes_AS_STRING(datagram.ptr()));
    const auto size = static_cast<std::size_t>(PyBytes_GET_SIZE(datagram.ptr()));
    feed_bytes(self, data, size, arrival_stamp, done);
  } else {
    const py::buffer_info info = bytes_of(datagram);
    feed_bytes(self, static_cast<const std::uint8_t*>(info.ptr),
               static_cast<std::size_t>(info.size), arrival_stamp, done);
  }
  return to_list(done, self.decoder.pool());
}

py::list flush(Decoder& self) {
  std::vector<HeliosScan> done;
  {
    const std::lock_guard<std::mutex> lock(self.mutex);
    self.decoder.flush();
    self.decoder.take_completed(done);
  }
  return to_list(done, self.decoder.pool());
}

const char* angle_source(drivers::AngleSource s) {
  switch (s) {
    case drivers::AngleSource::kDifop:
      return "difop";
    case drivers::AngleSource::kFile:
      return "file";
    default:
      return "nominal";
  }
}

const char* mode_source(drivers::ModeSource s) {
  switch (s) {
    case drivers::ModeSource::kDifop:
      return "difop";
    case drivers::ModeSource::kInferred:
      return "inferred";
    default:
      return "assumed";
  }
}

py::dict stats_to_dict(const drivers::HeliosStats& s, const ScanPool& pool) {
  py::dict d;
  d["datagrams"] = s.datagrams;
  d["msop_packets"] = s.msop_packets;
  d["difop_packets"] = s.difop_packets;
  d["wrong_size"] = s.wrong_size;
  d["bad_magic"] = s.bad_magic;
  d["bad_block_flag"] = s.bad_block_flag;
  d["duplicates"] = s.duplicates;
  d["out_of_order"] = s.out_of_order;
  d["gaps"] = s.gaps;
  d["lost_packets"] = s.lost_packets;
  d["silences"] = s.silences;
  d["scans"] = s.scans;
  d["zero_distance"] = s.zero_distance;
  d["out_of_range"] = s.out_of_range;
  d["column_overwrites"] = s.column_overwrites;
  d["angle_source"] = angle_source(s.angle_source);
  d["return_mode"] = s.dual_return ? "dual" : "single";
  d["return_mode_source"] = mode_source(s.return_mode_source);
  d["rpm"] = s.rpm;
  d["columns"] = s.columns;
  d["temperature_c"] = s.temperature_c;
  d["scan_allocations"] = pool.allocations();
  return d;
}

template <typename T, std::size_t N>
py::array_t<T> array_of(const std::array<T, N>& values) {
  py::array_t<T> out(static_cast<py::ssize_t>(N));
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

py::dict msop_fields(const py::object& datagram) {
  const py::buffer_info info = bytes_of(datagram);
  helios::MsopRaw raw;
  const auto status = helios::parse_msop(static_cast<const std::uint8_t*>(info.ptr),
                                         static_cast<std::size_t>(info.size), raw);
  if (status == helios::ParseStatus::kWrongSize) {
    throw py::value_error("an MSOP packet has 1248 bytes, got " + std::to_string(info.size));
  }
  if (status != helios::ParseStatus::kOk) throw py::value_error("not an MSOP packet (magic)");
  py::array_t<std::uint16_t> distance({helios::kBlocks, helios::kChannelsPerBlock});
  py::array_t<std::uint8_t> reflectivity({helios::kBlocks, helios::kChannelsPerBlock});
  for (int b = 0; b < helios::kBlocks; ++b) {
    for (int c = 0; c < helios::kChannelsPerBlock; ++c) {
      distance.mutable_at(b, c) = raw.distance[b][c];
      reflectivity.mutable_at(b, c) = raw.reflectivity[b][c];
    }
  }
  py::dict d;
  d["protocol_version"] = raw.protocol_version;
  d["seconds"] = raw.seconds;
  d["microseconds"] = raw.microseconds;
  d["timestamp_s"] = raw.timestamp_s();
  d["lidar_type"] = raw.lidar_type;
  d["temperature_c"] = raw.temperature_c;
  d["block_flag"] = array_of(raw.block_flag);
  d["azimuth_cdeg"] = array_of(raw.azimuth_cdeg);
  d["distance"] = distance;
  d["reflectivity"] = reflectivity;
  d["index"] = raw.index;
  d["tail"] = raw.tail;
  return d;
}

py::dict difop_fields(const py::object& datagram) {
  const py::buffer_info info = bytes_of(datagram);
  helios::DifopRaw raw;
  const auto status = helios::parse_difop(static_cast<const std::uint8_t*>(info.ptr),
                                          static_cast<std::size_t>(info.size), raw);
  if (status == helios::ParseStatus::kWrongSize) {
    throw py::value_error("a DIFOP packet has 1248 bytes, got " + std::to_string(info.size));
  }
  if (status != helios::ParseStatus::kOk) throw py::value_error("not a DIFOP packet (magic)");
  py::dict d;
  d["rpm"] = raw.rpm;
  d["msop_port"] = raw.msop_port;
  d["difop_port"] = raw.difop_port;
  d["fov_start_cdeg"] = raw.fov_start_cdeg;
  d["fov_end_cdeg"] = raw.fov_end_cdeg;
  d["return_mode"] = raw.return_mode;
  d["serial"] = py::bytes(reinterpret_cast<const char*>(raw.serial.data()), raw.serial.size());
  d["vertical_deg"] = array_of(raw.vertical_deg);
  d["horizontal_deg"] = array_of(raw.horizontal_deg);
  d["angles_valid"] = raw.angles_valid;
  return d;
}

void define_config(py::module_& m) {
  using drivers::HeliosConfig;
  py::enum_<drivers::DualReturn>(m, "DualReturn", "Which of a dual-return firing's returns to keep")
      .value("STRONGEST", drivers::DualReturn::kStrongest)
      .value("LAST", drivers::DualReturn::kLast)
      .value("BOTH", drivers::DualReturn::kBoth);
  py::enum_<drivers::TimeSource>(m, "TimeSource", "Where a packet's time comes from")
      .value("ARRIVAL", drivers::TimeSource::kArrival)
      .value("SENSOR", drivers::TimeSource::kSensor);
  py::class_<HeliosConfig>(m, "HeliosConfig", "The Helios 16P decoder's settings")
      .def(py::init<>()) FSAI_FIELD(HeliosConfig, split_azimuth_deg)
          FSAI_FIELD(HeliosConfig, dual_return) FSAI_FIELD(HeliosConfig, min_range_m)
              FSAI_FIELD(HeliosConfig, max_range_m) FSAI_FIELD(HeliosConfig, rpm)
                  FSAI_FIELD(HeliosConfig, time_source) FSAI_FIELD(HeliosConfig, lens_offset_m)
                      FSAI_FIELD(HeliosConfig, laser_azimuth_offsets);
  m.def("validate", py::overload_cast<const HeliosConfig&>(&drivers::validate), py::arg("config"),
        "Checks every field's range; raises ValueError naming the first bad one, e.g. "
        "'split_azimuth_deg: must lie in [0, 360), got 400'. HeliosDecoder does it too.");
}

}  // namespace

void define_drivers(py::module_& m) {
  define_config(m);
  m.attr("PACKET_BYTES") = helios::kPacketBytes;
  m.attr("NOMINAL_VERTICAL_DEG") = helios::nominal_vertical_deg();
  m.def("decode_msop_packet", &msop_fields, py::arg("datagram"),
        "Every field of one MSOP packet as sent (raw units), as a dict; ValueError if it is not "
        "one.");
  m.def("decode_difop_packet", &difop_fields, py::arg("datagram"),
        "The fields of one DIFOP packet the decoder uses, as a dict; ValueError if it is not one.");

  py::class_<Decoder>(m, "HeliosDecoder",
                      "MSOP and DIFOP datagrams in, organised scans out (see fsai.drivers.helios).")
      .def(py::init<const drivers::HeliosConfig&>(), py::arg("config") = drivers::HeliosConfig{})
      .def("feed", &feed, py::arg("datagram"), py::arg("arrival_stamp"),
           "Decodes one datagram (GIL released). Returns the scans it completed, each a dict of "
           "stamp, points (N, 4) float32, rings (N,) uint8, times (N,) float32 (s after stamp), "
           "layers, rings_count, columns and filled_columns; the arrays share the decoder's "
           "buffer, no copy.")
      .def("flush", &flush, "Completes the scan under assembly; returns it as feed() does.")
      .def(
          "set_vertical_angles",
          [](Decoder& self, const std::array<float, helios::kLasers>& deg) {
            const std::lock_guard<std::mutex> lock(self.mutex);
            self.decoder.set_vertical_angles(deg);  // std::invalid_argument: ValueError
          },
          py::arg("vertical_deg"),
          "The 16 channels' elevations (deg, channel order), e.g. from a calibration file; they "
          "win over DIFOP's.")
      .def_property_readonly("vertical_angles",
                             [](Decoder& self) {
                               const std::lock_guard<std::mutex> lock(self.mutex);
                               return self.decoder.vertical_deg();
                             })
      .def_property_readonly("stats",
                             [](Decoder& self) {
                               const std::lock_guard<std::mutex> lock(self.mutex);
                               return stats_to_dict(self.decoder.stats(), *self.decoder.pool());
                             })
      .def_property_readonly("config", [](Decoder& self) { return self.decoder.config(); });
}

}  // namespace fsai::bindings
