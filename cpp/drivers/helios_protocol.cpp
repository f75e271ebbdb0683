#include "drivers/helios_protocol.hpp"

#include <algorithm>
#include <cmath>

namespace fsai::drivers::helios {

namespace {

std::uint16_t u16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

std::uint32_t u32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

std::uint64_t u48(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 6; ++i) v = (v << 8) | p[i];
  return v;
}

template <std::size_t N>
bool starts_with(const std::uint8_t* data, std::size_t size, const std::array<std::uint8_t, N>& m) {
  return size >= N && std::equal(m.begin(), m.end(), data);
}

// rs_driver parseTempInLe: byte 0 holds the 5 low bits in its top bits, byte 1 the sign and the
// 7 high bits.
float temperature(const std::uint8_t* p) {
  const int low = p[0] >> 3;
  const int high = p[1] & 0x7F;
  const int magnitude = (high << 5) + low;
  const int value = (p[1] & 0x80) ? -magnitude : magnitude;
  return static_cast<float>(value * kTemperatureResolutionC);
}

// One calibration angle: a sign byte (0 positive, 0xFF not set, else negative), then 0.01 deg.
bool angle(const std::uint8_t* p, float& deg) {
  if (p[0] == 0xFF) return false;
  const int cdeg = u16(p + 1);
  deg = 0.01F * static_cast<float>(p[0] == 0 ? cdeg : -cdeg);
  return std::abs(deg) < 90.0F;
}

void parse_block(const std::uint8_t* block, int b, MsopRaw& out) {
  out.block_flag[b] = u16(block);
  out.azimuth_cdeg[b] = u16(block + 2);
  const std::uint8_t* channel = block + 4;
  for (int c = 0; c < kChannelsPerBlock; ++c, channel += kChannelBytes) {
    out.distance[b][c] = u16(channel);
    out.reflectivity[b][c] = channel[2];
  }
}

}  // namespace

std::array<float, kLasers> nominal_vertical_deg() {
  std::array<float, kLasers> deg{};
  for (int c = 0; c < kLasers; ++c) deg[c] = 15.0F - 2.0F * static_cast<float>(c);
  return deg;
}

PacketKind classify(const std::uint8_t* data, std::size_t size) {
  if (starts_with(data, size, kMsopMagic)) return PacketKind::kMsop;
  if (starts_with(data, size, kDifopMagic)) return PacketKind::kDifop;
  return PacketKind::kUnknown;
}

ParseStatus parse_msop(const std::uint8_t* data, std::size_t size, MsopRaw& out) {
  if (size != kPacketBytes) return ParseStatus::kWrongSize;
  if (!starts_with(data, size, kMsopMagic)) return ParseStatus::kBadMagic;
  out.protocol_version = u16(data + kMsopProtocolOffset);
  out.seconds = u48(data + kMsopTimestampOffset);
  out.microseconds = u32(data + kMsopTimestampOffset + 6);
  out.lidar_type = data[kMsopLidarTypeOffset];
  out.temperature_c = temperature(data + kMsopTemperatureOffset);
  for (int b = 0; b < kBlocks; ++b) {
    parse_block(data + kMsopFirstBlockOffset + kBlockBytes * b, b, out);
  }
  out.index = u32(data + kMsopIndexOffset);
  out.tail = u16(data + kMsopTailOffset);
  return ParseStatus::kOk;
}

ParseStatus parse_difop(const std::uint8_t* data, std::size_t size, DifopRaw& out) {
  if (size != kPacketBytes) return ParseStatus::kWrongSize;
  if (!starts_with(data, size, kDifopMagic)) return ParseStatus::kBadMagic;
  out.rpm = u16(data + kDifopRpmOffset);
  out.msop_port = u16(data + kDifopMsopPortOffset);
  out.difop_port = u16(data + kDifopDifopPortOffset);
  out.fov_start_cdeg = u16(data + kDifopFovOffset);
  out.fov_end_cdeg = u16(data + kDifopFovOffset + 2);
  out.return_mode = data[kDifopReturnModeOffset];
  std::copy_n(data + kDifopSerialOffset, out.serial.size(), out.serial.begin());
  bool valid = true;
  for (int c = 0; c < kLasers; ++c) {
    valid = angle(data + kDifopVerticalOffset + kAngleBytes * c, out.vertical_deg[c]) && valid;
    valid = angle(data + kDifopHorizontalOffset + kAngleBytes * c, out.horizontal_deg[c]) && valid;
  }
  out.angles_valid = valid;
  return ParseStatus::kOk;
}

}  // namespace fsai::drivers::helios
