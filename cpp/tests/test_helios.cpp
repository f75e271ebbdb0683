// The Helios 16P decoder on packets built by hand from the documented layout (the byte offsets
// below are written out from the RS-Helios-16P manual and rs_driver's structs, not taken from
// drivers/helios_protocol.hpp).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "drivers/helios_decoder.hpp"
#include "tests/config_errors.hpp"

namespace fsai::drivers {
namespace {

using Bytes = std::vector<std::uint8_t>;

constexpr double kPi = 3.14159265358979323846;
constexpr int kColumns = 1800;       // 10 Hz
constexpr int kPacketsPerTurn = 75;  // 1800 firings / 24 per single-return packet
constexpr double kPacketS = 24 * 55.56e-6;

void put16(Bytes& p, std::size_t at, unsigned v) {
  p[at] = static_cast<std::uint8_t>(v >> 8);
  p[at + 1] = static_cast<std::uint8_t>(v);
}

void put32(Bytes& p, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[at + i] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}

// MSOP: header 42 bytes, 12 blocks of 100 at byte 42, index at 1242, tail at 1246.
Bytes msop_header(std::uint64_t seconds, std::uint32_t microseconds) {
  Bytes p(1248, 0);
  p[0] = 0x55, p[1] = 0xAA, p[2] = 0x05, p[3] = 0x5A;
  for (int i = 0; i < 6; ++i) p[20 + i] = static_cast<std::uint8_t>(seconds >> (40 - 8 * i));
  put32(p, 26, microseconds);
  p[30] = 0x07;
  p[1246] = 0x00, p[1247] = 0xFF;
  return p;
}

void put_block(Bytes& p, int block, unsigned azimuth_cdeg, unsigned flag = 0xFFEE) {
  const std::size_t at = 42 + 100 * static_cast<std::size_t>(block);
  put16(p, at, flag);
  put16(p, at + 2, azimuth_cdeg % 36000);
}

void put_channel(Bytes& p, int block, int channel, unsigned distance, unsigned reflectivity) {
  const std::size_t at = 42 + 100 * static_cast<std::size_t>(block) + 4 + 3 * channel;
  put16(p, at, distance);
  p[at + 2] = static_cast<std::uint8_t>(reflectivity);
}

// Test scene: every laser sees 10 m (4000 x 0.25 cm) except laser 5, which sees nothing;
// reflectivity 10 * laser + 1.
unsigned distance_of(int laser) { return laser == 5 ? 0 : 4000; }
unsigned reflectivity_of(int laser) { return 10 * laser + 1; }

// Single-return packet n of a stream starting at azimuth 0 at t = 100 s: firing k at 0.2 k deg.
Bytes single_packet(int n, int start_firing = 0) {
  const double t = 100.0 + n * kPacketS;
  const auto seconds = static_cast<std::uint64_t>(t);
  Bytes p = msop_header(
      seconds, static_cast<std::uint32_t>(std::lround((t - static_cast<double>(seconds)) * 1e6)));
  for (int b = 0; b < 12; ++b) {
    put_block(p, b, static_cast<unsigned>(20 * (start_firing + 24 * n + 2 * b)));
    for (int c = 0; c < 32; ++c) put_channel(p, b, c, distance_of(c % 16), reflectivity_of(c % 16));
  }
  return p;
}

// DIFOP: magic, rpm at 8, ports at 24 and 28, FOV at 32, return mode at 300, angles at 468.
Bytes difop(unsigned rpm, std::uint8_t return_mode, const std::array<float, 16>& vertical_deg) {
  Bytes p(1248, 0);
  const std::uint8_t magic[8] = {0xA5, 0xFF, 0x00, 0x5A, 0x11, 0x11, 0x55, 0x55};
  std::copy(magic, magic + 8, p.begin());
  put16(p, 8, rpm);
  put16(p, 24, 6699);
  put16(p, 28, 7788);
  put16(p, 32, 0);
  put16(p, 34, 36000);
  p[300] = return_mode;
  for (int c = 0; c < 16; ++c) {
    const long cdeg = std::lround(vertical_deg[c] * 100.0F);
    p[468 + 3 * c] = cdeg < 0 ? 1 : 0;
    put16(p, 468 + 3 * c + 1, static_cast<unsigned>(std::labs(cdeg)));
    // horizontal angles stay 0 (sign 0, value 0)
  }
  return p;
}

HeliosConfig exact_config() {
  HeliosConfig c;
  c.lens_offset_m = 0.0F;
  c.laser_azimuth_offsets = false;
  c.time_source = TimeSource::kSensor;
  return c;
}

// Feeds each packet with its own sensor time as the arrival stamp.
std::vector<HeliosScan> feed(HeliosDecoder& d, const std::vector<Bytes>& packets) {
  for (const Bytes& p : packets) {
    helios::MsopRaw raw;
    const double t = helios::parse_msop(p.data(), p.size(), raw) == helios::ParseStatus::kOk
                         ? raw.timestamp_s() + kPacketS
                         : 0.0;
    d.feed(p.data(), p.size(), t);
  }
  std::vector<HeliosScan> out;
  d.take_completed(out);
  return out;
}

std::vector<Bytes> turn_packets(int first, int count) {
  std::vector<Bytes> out;
  for (int n = first; n < first + count; ++n) out.push_back(single_packet(n));
  return out;
}

std::size_t row(int ring, int column, int layer = 0) {
  return (static_cast<std::size_t>(layer) * 16 + ring) * kColumns + column;
}

// ---------------------------------------------------------------------------------------------
// Raw fields

TEST(HeliosRaw, EveryMsopFieldIsReadFromItsBytes) {
  Bytes p = msop_header(0x654321012345ULL, 987654);
  put16(p, 4, 0x0102);
  p[38] = 24 << 3, p[39] = 20;  // 664 x 0.0625 = 41.5 degC (5 low bits high in byte 38)
  for (int b = 0; b < 12; ++b) {
    put_block(p, b, 35000U + 40U * b);
    for (int c = 0; c < 32; ++c) put_channel(p, b, c, 100U * b + c + 1, (32U * b + c) % 256);
  }
  put_block(p, 11, 1234, 0xFFED);
  put32(p, 1242, 0xDEADBEEF);
  helios::MsopRaw raw;
  ASSERT_EQ(helios::parse_msop(p.data(), p.size(), raw), helios::ParseStatus::kOk);
  EXPECT_EQ(raw.protocol_version, 0x0102);
  EXPECT_EQ(raw.seconds, 0x654321012345ULL);
  EXPECT_EQ(raw.microseconds, 987654U);
  EXPECT_EQ(raw.lidar_type, 0x07);
  EXPECT_FLOAT_EQ(raw.temperature_c, 41.5F);
  for (int b = 0; b < 11; ++b) {
    EXPECT_EQ(raw.block_flag[b], 0xFFEE);
    EXPECT_EQ(raw.azimuth_cdeg[b], 35000 + 40 * b);
    for (int c = 0; c < 32; ++c) {
      EXPECT_EQ(raw.distance[b][c], 100 * b + c + 1);
      EXPECT_EQ(raw.reflectivity[b][c], (32 * b + c) % 256);
    }
  }
  EXPECT_EQ(raw.block_flag[11], 0xFFED);
  EXPECT_EQ(raw.azimuth_cdeg[11], 1234);
  EXPECT_EQ(raw.index, 0xDEADBEEFU);
  EXPECT_EQ(raw.tail, 0x00FF);
  p[39] = 0x85;  // sign bit and 5 << 5: -160 x 0.0625
  p[38] = 0;
  ASSERT_EQ(helios::parse_msop(p.data(), p.size(), raw), helios::ParseStatus::kOk);
  EXPECT_FLOAT_EQ(raw.temperature_c, -10.0F);
}

TEST(HeliosRaw, DifopFieldsAndAngleSigns) {
  std::array<float, 16> angles{};
  for (int c = 0; c < 16; ++c) angles[c] = (c % 2 ? -1.0F : 1.0F) * (0.5F + static_cast<float>(c));
  Bytes p = difop(1200, 0x00, angles);
  put16(p, 32, 24000), put16(p, 34, 8000);
  helios::DifopRaw raw;
  ASSERT_EQ(helios::parse_difop(p.data(), p.size(), raw), helios::ParseStatus::kOk);
  EXPECT_EQ(raw.rpm, 1200);
  EXPECT_EQ(raw.msop_port, 6699);
  EXPECT_EQ(raw.difop_port, 7788);
  EXPECT_EQ(raw.fov_start_cdeg, 24000);
  EXPECT_EQ(raw.fov_end_cdeg, 8000);
  EXPECT_EQ(raw.return_mode, 0x00);
  EXPECT_TRUE(raw.angles_valid);
  for (int c = 0; c < 16; ++c) EXPECT_NEAR(raw.vertical_deg[c], angles[c], 1e-5);
  p[468 + 3 * 7] = 0xFF;  // an angle not set
  ASSERT_EQ(helios::parse_difop(p.data(), p.size(), raw), helios::ParseStatus::kOk);
  EXPECT_FALSE(raw.angles_valid);
}

TEST(HeliosRaw, ClassifiesByMagicAndRejectsSizes) {
  const Bytes m = single_packet(0);
  const Bytes d = difop(600, 0x04, helios::nominal_vertical_deg());
  EXPECT_EQ(helios::classify(m.data(), m.size()), helios::PacketKind::kMsop);
  EXPECT_EQ(helios::classify(d.data(), d.size()), helios::PacketKind::kDifop);
  EXPECT_EQ(helios::classify(m.data(), 2), helios::PacketKind::kUnknown);
  helios::MsopRaw raw;
  EXPECT_EQ(helios::parse_msop(m.data(), 1247, raw), helios::ParseStatus::kWrongSize);
  EXPECT_EQ(helios::parse_msop(d.data(), d.size(), raw), helios::ParseStatus::kBadMagic);
}

// ---------------------------------------------------------------------------------------------
// Scans

TEST(HeliosScan, OneTurnMakesOneOrganisedScan) {
  HeliosDecoder d(exact_config());
  EXPECT_TRUE(feed(d, turn_packets(0, kPacketsPerTurn)).empty());  // completes on the next turn
  const auto scans = feed(d, turn_packets(kPacketsPerTurn, 1));
  ASSERT_EQ(scans.size(), 1U);
  const HeliosScan& s = scans[0];
  EXPECT_EQ(s.rows(), 16U * kColumns);
  EXPECT_EQ(s.points.size(), 4U * 16 * kColumns);
  EXPECT_EQ(s.filled_columns, kColumns);
  EXPECT_NEAR(s.stamp, 100.0, 1e-6);
  for (int k : {0, 1, 2, 451, 1799}) {  // firing k at sensor azimuth 0.2 k deg: yaw -0.2 k
    const int column = (kColumns - k) % kColumns;
    for (int laser = 0; laser < 16; ++laser) {
      const int ring = 15 - laser;  // nominal table: channel 0 highest
      const float* p = &s.points[4 * row(ring, column)];
      EXPECT_EQ(s.rings_of_rows[row(ring, column)], ring);
      if (laser == 5) {
        EXPECT_TRUE(std::isnan(p[0]) && std::isnan(p[3]));
        continue;
      }
      const double v = (15.0 - 2.0 * laser) * kPi / 180.0;
      const double yaw = -0.2 * k * kPi / 180.0;
      EXPECT_NEAR(p[0], 10.0 * std::cos(v) * std::cos(yaw), 1e-4);
      EXPECT_NEAR(p[1], 10.0 * std::cos(v) * std::sin(yaw), 1e-4);
      EXPECT_NEAR(p[2], 10.0 * std::sin(v), 1e-4);
      EXPECT_EQ(p[3], static_cast<float>(reflectivity_of(laser)));
    }
  }
  EXPECT_EQ(d.stats().scans, 1U);
  EXPECT_EQ(d.stats().zero_distance, static_cast<std::uint64_t>(kColumns + 24));
  EXPECT_EQ(d.stats().angle_source, AngleSource::kNominal);
  EXPECT_EQ(d.stats().return_mode_source, ModeSource::kInferred);
  EXPECT_FALSE(d.stats().dual_return);
}

TEST(HeliosScan, TimesFollowTheFiringOrder) {
  HeliosDecoder d(exact_config());
  feed(d, turn_packets(0, kPacketsPerTurn));
  ASSERT_EQ(d.flush(), 1);
  std::vector<HeliosScan> scans;
  d.take_completed(scans);
  const HeliosScan& s = scans[0];
  // firing k = 24 n + 2 b + q: packet n, block b, sequence q; laser l 1.73 us after it
  for (int k : {0, 1, 23, 24, 1799}) {
    const int n = k / 24, b = (k % 24) / 2, q = k % 2;
    const double packet_t = static_cast<double>(std::lround(n * kPacketS * 1e6)) * 1e-6;
    for (int laser : {0, 7, 15}) {
      const double expected = packet_t + (2 * b + q) * 55.56e-6 + laser * 1.73e-6;
      EXPECT_NEAR(s.times[row(15 - laser, (kColumns - k) % kColumns)], expected, 2e-7);
    }
  }
}

TEST(HeliosScan, ArrivalClockStampsThePacketItsDurationEarlier) {
  HeliosConfig c = exact_config();
  c.time_source = TimeSource::kArrival;
  HeliosDecoder d(c);
  const Bytes p = single_packet(0);
  d.feed(p.data(), p.size(), 5.0);
  d.flush();
  std::vector<HeliosScan> scans;
  d.take_completed(scans);
  ASSERT_EQ(scans.size(), 1U);
  EXPECT_NEAR(scans[0].stamp, 5.0 - 24 * 55.56e-6, 1e-9);
  EXPECT_EQ(scans[0].filled_columns, 24);
}

TEST(HeliosScan, SplitsWhereTheAzimuthCrossesTheSplitAngle) {
  HeliosConfig c = exact_config();
  c.split_azimuth_deg = 90.0F;
  HeliosDecoder d(c);
  const auto scans = feed(d, turn_packets(0, 2 * kPacketsPerTurn));
  ASSERT_EQ(scans.size(), 2U);
  EXPECT_EQ(scans[0].filled_columns, 450);  // 0 .. 89.8 deg: the partial first scan
  EXPECT_EQ(scans[1].filled_columns, kColumns);
  EXPECT_NEAR(scans[1].stamp, 100.0 + 450 * 55.56e-6, 2e-6);  // starts at 90 deg
  ASSERT_EQ(d.flush(), 1);
}

TEST(HeliosScan, LensOffsetAndLaserDelaysMoveThePoints) {
  HeliosConfig c = exact_config();
  c.lens_offset_m = 0.05F;
  c.laser_azimuth_offsets = true;
  HeliosDecoder d(c);
  feed(d, turn_packets(0, 1));
  d.flush();
  std::vector<HeliosScan> scans;
  d.take_completed(scans);
  const float* p = &scans[0].points[4 * row(15 - 12, 0)];  // laser 12 of firing 0 (azimuth 0)
  const double v = 15.0 - 24.0;
  const double turned = 12 * 1.73 / 55.56 * 0.2;  // deg, clockwise
  EXPECT_NEAR(std::atan2(p[1], p[0]) * 180.0 / kPi, -turned, 1e-3);
  EXPECT_NEAR(std::hypot(p[0], p[1]), 10.0 * std::cos(v * kPi / 180.0) + 0.05, 1e-4);
}

Bytes dual_packet(int n, unsigned d1, unsigned r1, unsigned d2, unsigned r2) {
  Bytes p = msop_header(100, static_cast<std::uint32_t>(n * 667));
  for (int b = 0; b < 12; ++b) {
    put_block(p, b, static_cast<unsigned>(20 * (12 * n + b)));
    for (int laser = 0; laser < 16; ++laser) {
      put_channel(p, b, laser, laser == 3 ? 0U : d1, r1);  // laser 3: no first return
      put_channel(p, b, laser + 16, d2, r2);
    }
  }
  return p;
}

HeliosScan decode_dual(DualReturn policy, unsigned d1, unsigned r1, unsigned d2, unsigned r2) {
  HeliosConfig c = exact_config();
  c.dual_return = policy;
  HeliosDecoder d(c);
  const Bytes info = difop(600, 0x00, helios::nominal_vertical_deg());
  d.feed(info.data(), info.size(), 0.0);
  for (int n = 0; n < 3; ++n) {
    const Bytes p = dual_packet(n, d1, r1, d2, r2);
    d.feed(p.data(), p.size(), 100.0 + n * 0.000667);
  }
  d.flush();
  std::vector<HeliosScan> scans;
  d.take_completed(scans);
  EXPECT_TRUE(d.stats().dual_return);
  EXPECT_EQ(d.stats().return_mode_source, ModeSource::kDifop);
  return scans.at(0);
}

double range_at(const HeliosScan& s, std::size_t r) {
  return std::sqrt(s.points[4 * r] * s.points[4 * r] + s.points[4 * r + 1] * s.points[4 * r + 1] +
                   s.points[4 * r + 2] * s.points[4 * r + 2]);
}

TEST(HeliosScan, DualReturnKeepsTheStrongestTheLastOrBoth) {
  // first return 10 m reflectivity 200, second 20 m reflectivity 50
  const HeliosScan strongest = decode_dual(DualReturn::kStrongest, 4000, 200, 8000, 50);
  EXPECT_EQ(strongest.rows(), 16U * kColumns);
  EXPECT_EQ(strongest.filled_columns, 36);  // one firing per block
  EXPECT_NEAR(range_at(strongest, row(15, 0)), 10.0, 1e-4);
  EXPECT_NEAR(range_at(strongest, row(12, 0)), 20.0, 1e-4);  // laser 3: only the second
  const HeliosScan last = decode_dual(DualReturn::kLast, 4000, 200, 8000, 50);
  EXPECT_NEAR(range_at(last, row(15, kColumns - 1)), 20.0, 1e-4);
  EXPECT_EQ(last.points[4 * row(15, kColumns - 1) + 3], 50.0F);
  const HeliosScan both = decode_dual(DualReturn::kBoth, 4000, 200, 8000, 50);
  EXPECT_EQ(both.layers, 2);
  EXPECT_EQ(both.rows(), 2U * 16 * kColumns);
  EXPECT_NEAR(range_at(both, row(15, 0, 0)), 10.0, 1e-4);
  EXPECT_NEAR(range_at(both, row(15, 0, 1)), 20.0, 1e-4);
  EXPECT_TRUE(std::isnan(both.points[4 * row(12, 0, 0)]));
  EXPECT_EQ(both.rings_of_rows[row(12, 0, 1)], 12);
}

// ---------------------------------------------------------------------------------------------
// Bad streams: counted, never fatal

int filled_after_turn(HeliosDecoder& d, std::vector<Bytes> packets) {
  auto next = turn_packets(kPacketsPerTurn, 1);
  packets.push_back(next[0]);
  const auto scans = feed(d, packets);
  return scans.size() == 1 ? scans[0].filled_columns : -1;
}

TEST(HeliosStream, ADroppedPacketIsALossAndNaNColumns) {
  HeliosDecoder d(exact_config());
  auto packets = turn_packets(0, kPacketsPerTurn);
  packets.erase(packets.begin() + 10);
  EXPECT_EQ(filled_after_turn(d, packets), kColumns - 24);
  EXPECT_EQ(d.stats().gaps, 1U);
  EXPECT_EQ(d.stats().lost_packets, 1U);
}

TEST(HeliosStream, ADuplicatedPacketIsDropped) {
  HeliosDecoder d(exact_config());
  auto packets = turn_packets(0, kPacketsPerTurn);
  packets.insert(packets.begin() + 10, packets[10]);
  EXPECT_EQ(filled_after_turn(d, packets), kColumns);
  EXPECT_EQ(d.stats().duplicates, 1U);
  EXPECT_EQ(d.stats().column_overwrites, 0U);
}

TEST(HeliosStream, AReorderedPacketIsDroppedAndItsGapCounted) {
  HeliosDecoder d(exact_config());
  auto packets = turn_packets(0, kPacketsPerTurn);
  std::swap(packets[10], packets[11]);
  EXPECT_EQ(filled_after_turn(d, packets), kColumns - 24);
  EXPECT_EQ(d.stats().out_of_order, 1U);
  EXPECT_EQ(d.stats().lost_packets, 1U);
}

TEST(HeliosStream, TruncatedAndMalformedDatagramsAreCounted) {
  HeliosDecoder d(exact_config());
  auto packets = turn_packets(0, kPacketsPerTurn);
  const Bytes truncated(packets[5].begin(), packets[5].begin() + 600);
  Bytes bad_magic = packets[6];
  bad_magic[2] = 0x06;
  Bytes bad_flag = packets[7];
  put_block(bad_flag, 5, 20 * (24 * 7 + 10), 0xEEFF);
  const Bytes empty;
  for (const Bytes* p : std::vector<const Bytes*>{&truncated, &bad_magic, &empty}) {
    d.feed(p->data(), p->size(), 1.0);
  }
  packets[7] = bad_flag;
  EXPECT_EQ(filled_after_turn(d, packets), kColumns - 14);  // blocks 5..11 of packet 7
  EXPECT_EQ(d.stats().wrong_size, 2U);
  EXPECT_EQ(d.stats().bad_magic, 1U);
  EXPECT_EQ(d.stats().bad_block_flag, 1U);
  EXPECT_EQ(d.stats().lost_packets, 0U);
  EXPECT_EQ(d.stats().datagrams, kPacketsPerTurn + 4U);
}

TEST(HeliosStream, ASilenceLongerThanATurnEndsTheScan) {
  HeliosDecoder d(exact_config());
  const Bytes a = single_packet(0), b = single_packet(1);
  d.feed(a.data(), a.size(), 10.0);
  EXPECT_EQ(d.feed(b.data(), b.size(), 10.5), 1);
  EXPECT_EQ(d.stats().silences, 1U);
}

TEST(HeliosStream, AWarmDecoderReusesReleasedBuffers) {
  HeliosDecoder d(exact_config());
  for (int turn = 0; turn < 6; ++turn) {
    for (HeliosScan& s : feed(d, turn_packets(turn * kPacketsPerTurn, kPacketsPerTurn))) {
      d.release(std::move(s));
    }
  }
  EXPECT_EQ(d.stats().scans, 5U);
  EXPECT_LE(d.pool()->allocations(), 3U);
}

// ---------------------------------------------------------------------------------------------
// Angles and configuration

TEST(HeliosAngles, DifopAnglesReorderTheRingsAndAFileWins) {
  HeliosDecoder d(exact_config());
  std::array<float, 16> up{};  // channel c at -15 + 2c: channel 0 now the lowest
  for (int c = 0; c < 16; ++c) up[c] = -15.0F + 2.0F * static_cast<float>(c);
  const Bytes info = difop(600, 0x04, up);
  d.feed(info.data(), info.size(), 0.0);
  EXPECT_EQ(d.stats().angle_source, AngleSource::kDifop);
  EXPECT_EQ(d.stats().return_mode_source, ModeSource::kDifop);
  feed(d, turn_packets(0, 1));
  d.flush();
  std::vector<HeliosScan> scans;
  d.take_completed(scans);
  EXPECT_LT(scans[0].points[4 * row(0, 0) + 2], 0.0F);  // ring 0, channel 0: below
  EXPECT_EQ(scans[0].points[4 * row(0, 0) + 3], static_cast<float>(reflectivity_of(0)));

  d.set_vertical_angles(helios::nominal_vertical_deg());
  d.feed(info.data(), info.size(), 0.0);
  EXPECT_EQ(d.stats().angle_source, AngleSource::kFile);
  EXPECT_EQ(d.vertical_deg()[0], 15.0F);
  std::array<float, 16> bad = up;
  bad[3] = 95.0F;
  EXPECT_TRUE(tests::throws_starting_with([&] { d.set_vertical_angles(bad); },
                                          "vertical_angles[3]: must lie inside (-90, 90)"));
}

TEST(HeliosConfig, ValidateNamesTheField) {
  EXPECT_NO_THROW(validate(HeliosConfig{}));
  tests::expect_each_rejected<HeliosConfig>({
      {"split_azimuth_deg: must lie in [0, 360), got 400",
       [](HeliosConfig& c) { c.split_azimuth_deg = 400.0F; }},
      {"split_azimuth_deg: must lie in [0, 360), got -1",
       [](HeliosConfig& c) { c.split_azimuth_deg = -1.0F; }},
      {"dual_return: must be STRONGEST, LAST or BOTH, got 7",
       [](HeliosConfig& c) { c.dual_return = static_cast<DualReturn>(7); }},
      {"min_range_m: must be finite and not negative, got -1",
       [](HeliosConfig& c) { c.min_range_m = -1.0F; }},
      {"max_range_m: must be finite and at most 163.8",
       [](HeliosConfig& c) { c.max_range_m = 200.0F; }},
      {"min_range_m: must be below max_range_m (5), got 10",
       [](HeliosConfig& c) { c.min_range_m = 10.0F, c.max_range_m = 5.0F; }},
      {"rpm: must lie in [60, 1200], got 0", [](HeliosConfig& c) { c.rpm = 0; }},
      {"time_source: must be ARRIVAL or SENSOR, got 3",
       [](HeliosConfig& c) { c.time_source = static_cast<TimeSource>(3); }},
      {"lens_offset_m: must be finite and inside (-0.5, 0.5) m, got 2",
       [](HeliosConfig& c) { c.lens_offset_m = 2.0F; }},
  });
  HeliosConfig bad;
  bad.rpm = 5000;
  EXPECT_THROW(HeliosDecoder{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace fsai::drivers
