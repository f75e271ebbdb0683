#pragma once

// The Robosense RS-Helios-16P wire format: MSOP (point data, UDP port 6699) and DIFOP (device
// information, UDP port 7788), both 1248-byte datagrams, all multi-byte fields big-endian unless
// said otherwise. The layout follows RoboSense-LiDAR/rs_driver (BSD-3), files
//   src/rs_driver/driver/decoder/decoder_RSHELIOS_16P.hpp  (constants, timing, return modes)
//   src/rs_driver/driver/decoder/decoder_RSHELIOS.hpp      (RSHELIOSMsopPkt, RSHELIOSDifopPkt)
//   src/rs_driver/driver/decoder/decoder.hpp               (RSChannel, RSEthNetV2, RSFOV, ...)
//   src/rs_driver/driver/decoder/basic_attr.hpp            (RSTimestampUTC, parseTempInLe)
//   src/rs_driver/driver/decoder/chan_angles.hpp           (RSCalibrationAngle decoding)
// and the RS-Helios-16P user manual (sections 6.2 and 6.3, appendix B). This file holds the
// facts only; the code that reads them is ours.
//
// MSOP (1248 bytes)
//   0   magic 55 AA 05 5A            4   protocol version (u16)    6  reserved (14)
//   20  timestamp: seconds (u48) then microseconds (u32): the first firing of the packet
//   30  lidar type (u8, 0x07: Helios 16P)   31 reserved (7)
//   38  temperature, little-endian bits (lsb:5, pad:3 | sign:1, msb:7), 0.0625 degC per step
//   40  reserved (2)
//   42  12 blocks of 100 bytes: flag FF EE, azimuth (u16, 0.01 deg, clockwise seen from above),
//       32 channels of distance (u16, 0.25 cm) and reflectivity (u8)
//   1242 index (u32: rs_driver's name; the manual's reserved)   1246 tail 00 FF
//   Single return: a block holds two firing sequences of the 16 lasers (channels 0..15 and
//   16..31); the block's azimuth is the first sequence's, the second's is half-way to the next
//   block (manual 6.2.2.3). Dual return: a block is one firing sequence, channels 0..15 its
//   first return and 16..31 its second (rs_driver Rs16DualReturnBlockIterator: chan % 16).
// DIFOP (1248 bytes)
//   0   magic A5 FF 00 5A 11 11 55 55    8   rpm (u16)
//   10  lidar ip (4), destination ip (4), mac (6), msop port (u16) @24, difop port (u16) @28
//   32  FOV start, end (u16, 0.01 deg)   292 serial number (6)
//   300 return mode: 0x00 dual, 0x04 strongest, 0x05 last, 0x06 nearest
//   468 vertical angles, 32 x 3 bytes (sign byte: 0 positive, else negative, 0xFF not set;
//       then u16 in 0.01 deg); the 16P uses the first 16   564 horizontal angles, same form
//   1246 tail
// Timing: one firing sequence every 55.56 us, its 16 lasers 1.73 us apart (rs_driver's
// blk_ts and firing_tss); 12 blocks x 2 sequences = one packet per 1.333 ms, 750 packets/s
// at 10 Hz in single return (1500 in dual). Where the sources differ: rs_driver's 16P decoder
// (Rs16SingleReturnBlockIterator::calcChannel) times channels 16..31 at firing_tss[16..31] =
// 27.68..53.63 us and puts them firing_tss / (2 x 55.56) = 0.25 of the way to the next block;
// the manual (6.2.2.3) puts the second sequence half-way, which is what 1800 columns of 0.2 deg
// at 10 Hz need. fsai follows the manual: the second sequence 55.56 us after the first, its
// laser l at 55.56 + 1.73 l us. Lens centre 0.03498 m out from the spin axis
// (rs_driver RX). Distances 0.1 .. 180 m in rs_driver, but a u16 of 0.25 cm ends at 163.8375 m;
// the datasheet's range is 150 m.

#include <array>
#include <cstddef>
#include <cstdint>

namespace fsai::drivers::helios {

inline constexpr std::size_t kPacketBytes = 1248;
inline constexpr std::array<std::uint8_t, 4> kMsopMagic{0x55, 0xAA, 0x05, 0x5A};
inline constexpr std::array<std::uint8_t, 8> kDifopMagic{0xA5, 0xFF, 0x00, 0x5A,
                                                         0x11, 0x11, 0x55, 0x55};
inline constexpr std::uint16_t kBlockFlag = 0xFFEE;
inline constexpr std::uint8_t kLidarType = 0x07;

inline constexpr int kLasers = 16;
inline constexpr int kBlocks = 12;
inline constexpr int kChannelsPerBlock = 32;
inline constexpr int kOneTurnCdeg = 36000;  // azimuths in 0.01 deg

inline constexpr double kDistanceResolutionM = 0.0025;
inline constexpr double kTemperatureResolutionC = 0.0625;
inline constexpr double kFiringPeriodS = 55.56e-6;  // one 16-laser firing sequence
inline constexpr double kLaserSpacingS = 1.73e-6;   // between two lasers of a sequence
inline constexpr float kLensOffsetM = 0.03498F;
inline constexpr float kMaxEncodableRangeM = 65535 * 0.0025F;

// MSOP byte offsets.
inline constexpr std::size_t kMsopProtocolOffset = 4;
inline constexpr std::size_t kMsopTimestampOffset = 20;
inline constexpr std::size_t kMsopLidarTypeOffset = 30;
inline constexpr std::size_t kMsopTemperatureOffset = 38;
inline constexpr std::size_t kMsopFirstBlockOffset = 42;
inline constexpr std::size_t kBlockBytes = 100;
inline constexpr std::size_t kChannelBytes = 3;
inline constexpr std::size_t kMsopIndexOffset = 1242;
inline constexpr std::size_t kMsopTailOffset = 1246;

// DIFOP byte offsets.
inline constexpr std::size_t kDifopRpmOffset = 8;
inline constexpr std::size_t kDifopMsopPortOffset = 24;
inline constexpr std::size_t kDifopDifopPortOffset = 28;
inline constexpr std::size_t kDifopFovOffset = 32;
inline constexpr std::size_t kDifopSerialOffset = 292;
inline constexpr std::size_t kDifopReturnModeOffset = 300;
inline constexpr std::size_t kDifopVerticalOffset = 468;
inline constexpr std::size_t kDifopHorizontalOffset = 564;
inline constexpr std::size_t kAngleBytes = 3;

// DIFOP return-mode byte.
inline constexpr std::uint8_t kReturnDual = 0x00;
inline constexpr std::uint8_t kReturnStrongest = 0x04;
inline constexpr std::uint8_t kReturnLast = 0x05;
inline constexpr std::uint8_t kReturnNearest = 0x06;

// The datasheet's nominal elevations until DIFOP gives the calibrated ones: 16 rings 2 deg apart
// over -15..+15 deg, channel 0 the highest (the manual's DIFOP example reads 14.95 deg for
// channel 1).
std::array<float, kLasers> nominal_vertical_deg();

enum class PacketKind { kMsop, kDifop, kUnknown };

// MSOP or DIFOP by the datagram's magic bytes (its size is not looked at).
PacketKind classify(const std::uint8_t* data, std::size_t size);

enum class ParseStatus { kOk, kWrongSize, kBadMagic };

// Every field of one MSOP packet, as sent (raw units).
struct MsopRaw {
  std::uint16_t protocol_version = 0;
  std::uint64_t seconds = 0;  // 48 bits
  std::uint32_t microseconds = 0;
  std::uint8_t lidar_type = 0;
  float temperature_c = 0.0F;
  std::array<std::uint16_t, kBlocks> block_flag{};
  std::array<std::uint16_t, kBlocks> azimuth_cdeg{};
  std::array<std::array<std::uint16_t, kChannelsPerBlock>, kBlocks> distance{};  // 0.25 cm
  std::array<std::array<std::uint8_t, kChannelsPerBlock>, kBlocks> reflectivity{};
  std::uint32_t index = 0;
  std::uint16_t tail = 0;

  double timestamp_s() const { return static_cast<double>(seconds) + 1e-6 * microseconds; }
};

// The DIFOP fields the decoder uses, and a few for the record.
struct DifopRaw {
  std::uint16_t rpm = 0;
  std::uint16_t msop_port = 0;
  std::uint16_t difop_port = 0;
  std::uint16_t fov_start_cdeg = 0;
  std::uint16_t fov_end_cdeg = 0;
  std::uint8_t return_mode = 0;
  std::array<std::uint8_t, 6> serial{};
  std::array<float, kLasers> vertical_deg{};
  std::array<float, kLasers> horizontal_deg{};
  bool angles_valid = false;  // every angle set (sign byte not 0xFF) and inside (-90, 90) deg
};

ParseStatus parse_msop(const std::uint8_t* data, std::size_t size, MsopRaw& out);
ParseStatus parse_difop(const std::uint8_t* data, std::size_t size, DifopRaw& out);

}  // namespace fsai::drivers::helios
