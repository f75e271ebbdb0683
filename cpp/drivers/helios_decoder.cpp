#include "drivers/helios_decoder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "common/config_checks.hpp"

namespace fsai::drivers {

namespace {

using helios::kBlocks;
using helios::kFiringPeriodS;
using helios::kLasers;
using helios::kLaserSpacingS;
using helios::kOneTurnCdeg;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerCdeg = kPi / 18000.0;
// Firing azimuths in 0.005 deg: a second sequence lies half a block step (whole 0.01 degs) on.
constexpr int kTurnHalves = 2 * kOneTurnCdeg;
constexpr int kMaxBlockStepCdeg = 100;  // a larger step between blocks: the FOV's blind part
constexpr int kReorderWindowPackets = 4;

int wrap(int cdeg) { return ((cdeg % kOneTurnCdeg) + kOneTurnCdeg) % kOneTurnCdeg; }
int wrap_halves(int halves) { return ((halves % kTurnHalves) + kTurnHalves) % kTurnHalves; }

// Each channel's ring: its rank by elevation, ties broken by channel.
std::array<std::uint8_t, kLasers> rings_by_elevation(const std::array<float, kLasers>& deg) {
  std::array<std::uint8_t, kLasers> ring{};
  for (int c = 0; c < kLasers; ++c) {
    int below = 0;
    for (int o = 0; o < kLasers; ++o) {
      below += (deg[o] < deg[c] || (deg[o] == deg[c] && o < c)) ? 1 : 0;
    }
    ring[c] = static_cast<std::uint8_t>(below);
  }
  return ring;
}

}  // namespace

HeliosDecoder::HeliosDecoder(const HeliosConfig& config, std::shared_ptr<ScanPool> pool)
    : config_(checks::validated(config)),
      pool_(pool ? std::move(pool) : std::make_shared<ScanPool>()),
      split_halves_(static_cast<int>(std::lround(200.0 * config.split_azimuth_deg)) % kTurnHalves),
      cos_table_(kTurnHalves),
      sin_table_(kTurnHalves) {
  ready_.reserve(8);
  for (int i = 0; i < kTurnHalves; ++i) {
    cos_table_[i] = static_cast<float>(std::cos(0.5 * i * kRadPerCdeg));
    sin_table_[i] = static_cast<float>(std::sin(0.5 * i * kRadPerCdeg));
  }
  set_rpm(config_.rpm);
  const std::array<float, kLasers> zeros{};
  set_angles(helios::nominal_vertical_deg(), zeros, AngleSource::kNominal);
}

int HeliosDecoder::feed(const std::uint8_t* data, std::size_t size, double arrival_stamp_s) {
  ++stats_.datagrams;
  const std::size_t before = ready_.size();
  switch (helios::classify(data, size)) {
    case helios::PacketKind::kMsop:
      decode_msop(data, size, arrival_stamp_s);
      break;
    case helios::PacketKind::kDifop:
      decode_difop(data, size);
      break;
    case helios::PacketKind::kUnknown:
      ++(size == helios::kPacketBytes ? stats_.bad_magic : stats_.wrong_size);
      break;
  }
  return static_cast<int>(ready_.size() - before);
}

int HeliosDecoder::flush() {
  const std::size_t before = ready_.size();
  finish_scan();
  prev_rel_halves_ = -1;
  return static_cast<int>(ready_.size() - before);
}

void HeliosDecoder::take_completed(std::vector<HeliosScan>& out) {
  for (HeliosScan& scan : ready_) out.push_back(std::move(scan));
  ready_.clear();
}

void HeliosDecoder::set_vertical_angles(const std::array<float, kLasers>& deg) {
  for (int c = 0; c < kLasers; ++c) {
    if (!(std::isfinite(deg[c]) && std::abs(deg[c]) < 90.0F)) {
      throw std::invalid_argument("vertical_angles[" + std::to_string(c) +
                                  "]: must lie inside (-90, 90) deg, got " + checks::text(deg[c]));
    }
  }
  set_angles(deg, horizontal_deg_, AngleSource::kFile);
}

// ---------------------------------------------------------------------------------------------
// Packets

void HeliosDecoder::decode_msop(const std::uint8_t* data, std::size_t size, double arrival_s) {
  if (helios::parse_msop(data, size, raw_) != helios::ParseStatus::kOk) {
    ++stats_.wrong_size;  // classify() saw the magic, so only the size can be wrong
    return;
  }
  int valid = 0;
  while (valid < kBlocks && raw_.block_flag[valid] == helios::kBlockFlag) ++valid;
  if (valid < kBlocks) ++stats_.bad_block_flag;
  if (valid == 0) return;
  infer_return_mode(valid);
  if (!accept(arrival_s, valid)) return;
  ++stats_.msop_packets;
  stats_.temperature_c = raw_.temperature_c;
  const bool sensor_clock = config_.time_source == TimeSource::kSensor;
  decode_blocks(valid, sensor_clock ? raw_.timestamp_s() : arrival_s - packet_duration_s());
}

void HeliosDecoder::decode_difop(const std::uint8_t* data, std::size_t size) {
  if (helios::parse_difop(data, size, difop_) != helios::ParseStatus::kOk) {
    ++stats_.wrong_size;
    return;
  }
  ++stats_.difop_packets;
  if (difop_.rpm >= 60 && difop_.rpm <= 1200) set_rpm(difop_.rpm);
  set_dual(difop_.return_mode == helios::kReturnDual);
  stats_.return_mode_source = ModeSource::kDifop;
  if (difop_.angles_valid && stats_.angle_source != AngleSource::kFile) {
    set_angles(difop_.vertical_deg, difop_.horizontal_deg, AngleSource::kDifop);
  }
}

void HeliosDecoder::infer_return_mode(int valid_blocks) {
  if (stats_.return_mode_source == ModeSource::kDifop || valid_blocks < 2) return;
  const int step = wrap(raw_.azimuth_cdeg[1] - raw_.azimuth_cdeg[0]);
  if (step == 0 || step > kMaxBlockStepCdeg) return;
  set_dual(2 * step < 3 * column_step_cdeg_);
  stats_.return_mode_source = ModeSource::kInferred;
}

bool HeliosDecoder::accept(double arrival_s, int valid_blocks) {
  const int first = raw_.azimuth_cdeg[0];
  if (have_last_ && arrival_s - last_arrival_s_ > 60.0 / stats_.rpm) {
    ++stats_.silences;
    flush();
    have_last_ = false;
  }
  if (have_last_) {
    if (raw_.seconds == last_seconds_ && raw_.microseconds == last_microseconds_ &&
        first == last_first_az_) {
      ++stats_.duplicates;
      return false;
    }
    const int step = block_step_cdeg();
    const int forward = wrap(first - last_block_az_);
    if (forward == 0 || forward > kOneTurnCdeg - kReorderWindowPackets * kBlocks * step) {
      ++stats_.out_of_order;
      return false;
    }
    if (2 * forward > 3 * step) {
      ++stats_.gaps;
      const double packets = static_cast<double>(forward - step) / (kBlocks * step);
      stats_.lost_packets += static_cast<std::uint64_t>(std::max(1.0, std::round(packets)));
    }
  }
  have_last_ = true;
  // Where the packet's last block would be had no block flag been bad.
  last_block_az_ =
      wrap(raw_.azimuth_cdeg[valid_blocks - 1] + (kBlocks - valid_blocks) * block_step_cdeg());
  last_first_az_ = first;
  last_seconds_ = raw_.seconds;
  last_microseconds_ = raw_.microseconds;
  last_arrival_s_ = arrival_s;
  return true;
}

// Single return: two sequences per block, the second half-way to the next block (at the
// measured step; the nominal one across the FOV's blind part and after the last block).
void HeliosDecoder::decode_blocks(int valid_blocks, double packet_time_s) {
  int step = block_step_cdeg();
  for (int b = 0; b < valid_blocks; ++b) {
    const int azimuth = raw_.azimuth_cdeg[b];
    if (dual_) {
      put_firing(2 * azimuth, packet_time_s + b * kFiringPeriodS, b, 0);
      continue;
    }
    if (b + 1 < valid_blocks) {
      const int next = wrap(raw_.azimuth_cdeg[b + 1] - azimuth);
      step = (next > 0 && next <= kMaxBlockStepCdeg) ? next : block_step_cdeg();
    }
    const double time = packet_time_s + 2 * b * kFiringPeriodS;
    put_firing(2 * azimuth, time, b, 0);
    put_firing(2 * azimuth + step, time + kFiringPeriodS, b, kLasers);
  }
}

// ---------------------------------------------------------------------------------------------
// Firings

void HeliosDecoder::put_firing(int azimuth_halves, double time_s, int block, int first_channel) {
  const int azimuth = azimuth_halves % kTurnHalves;
  const int rel = wrap_halves(azimuth - split_halves_);
  if (prev_rel_halves_ >= 0 && prev_rel_halves_ - rel > kTurnHalves / 2) finish_scan();
  prev_rel_halves_ = rel;

  const int yaw = kTurnHalves - azimuth;  // REP-103: counter-clockwise
  const int step = 2 * column_step_cdeg_;
  const int column = ((yaw + step / 2) / step) % columns_;
  if (scan_.filled_columns == 0) scan_.stamp = time_s;
  if (column_filled_[column]) {
    ++stats_.column_overwrites;
  } else {
    column_filled_[column] = 1;
    ++scan_.filled_columns;
  }
  const float dt = static_cast<float>(time_s - scan_.stamp);
  const float cos_a = cos_table_[azimuth];
  const float sin_a = sin_table_[azimuth];
  const auto& distance = raw_.distance[block];
  const auto& reflectivity = raw_.reflectivity[block];
  for (int laser = 0; laser < kLasers; ++laser) {
    const float t = dt + static_cast<float>(laser * kLaserSpacingS);
    const int a = first_channel + laser;
    if (!dual_) {
      put_return(0, laser, column, distance[a], reflectivity[a], cos_a, sin_a, t);
      continue;
    }
    const int b = a + kLasers;
    if (config_.dual_return == DualReturn::kBoth) {
      put_return(0, laser, column, distance[a], reflectivity[a], cos_a, sin_a, t);
      put_return(1, laser, column, distance[b], reflectivity[b], cos_a, sin_a, t);
      continue;
    }
    const auto in_range = [&](int channel) {
      const float d = static_cast<float>(distance[channel] * helios::kDistanceResolutionM);
      return distance[channel] != 0 && d >= config_.min_range_m && d <= config_.max_range_m;
    };
    bool second = in_range(b) && !in_range(a);
    if (in_range(a) && in_range(b)) {
      second = config_.dual_return == DualReturn::kLast ? distance[b] > distance[a]
                                                        : reflectivity[b] > reflectivity[a];
    }
    const int ch = second ? b : a;
    put_return(0, laser, column, distance[ch], reflectivity[ch], cos_a, sin_a, t);
  }
}

void HeliosDecoder::put_return(int layer, int laser, int column, std::uint16_t distance,
                               std::uint8_t reflectivity, float cos_a, float sin_a, float dt) {
  const std::size_t row =
      (static_cast<std::size_t>(layer) * kLasers + ring_of_[laser]) * columns_ + column;
  scan_.times[row] = dt;
  scan_.rings_of_rows[row] = ring_of_[laser];
  float* p = &scan_.points[4 * row];
  const float d = static_cast<float>(distance * helios::kDistanceResolutionM);
  if (distance == 0 || d < config_.min_range_m || d > config_.max_range_m) {
    ++(distance == 0 ? stats_.zero_distance : stats_.out_of_range);
    p[0] = p[1] = p[2] = p[3] = std::numeric_limits<float>::quiet_NaN();
    return;
  }
  // The laser's azimuth a + delta (cos/sin by the sum formulas), clockwise: y = -sin.
  const float cf = cos_a * cos_final_[laser] - sin_a * sin_final_[laser];
  const float sf = sin_a * cos_final_[laser] + cos_a * sin_final_[laser];
  const float cl = cos_a * cos_lens_[laser] - sin_a * sin_lens_[laser];
  const float sl = sin_a * cos_lens_[laser] + cos_a * sin_lens_[laser];
  const float horizontal = d * cos_v_[laser];
  p[0] = horizontal * cf + config_.lens_offset_m * cl;
  p[1] = -(horizontal * sf + config_.lens_offset_m * sl);
  p[2] = d * sin_v_[laser];
  p[3] = static_cast<float>(reflectivity);
}

// ---------------------------------------------------------------------------------------------
// Scans and the sensor's settings

void HeliosDecoder::finish_scan() {
  const bool reshape = scan_.layers != layers() || scan_.columns != columns_;
  if (!scan_.empty()) {
    for (int c = 0; c < scan_.columns; ++c) {
      if (!column_filled_[c]) blank_column(scan_, c);
    }
    ++stats_.scans;
    ready_.push_back(std::move(scan_));
    scan_ = pool_->acquire(layers(), kLasers, columns_);
  } else if (reshape) {
    pool_->release(std::move(scan_));
    scan_ = pool_->acquire(layers(), kLasers, columns_);
  }
  column_filled_.assign(static_cast<std::size_t>(columns_), 0);
}

void HeliosDecoder::set_rpm(int rpm) {
  const double step = rpm / 60.0 * kOneTurnCdeg * kFiringPeriodS;
  const int column_step = std::max(1, static_cast<int>(std::lround(step)));
  stats_.rpm = rpm;
  if (column_step == column_step_cdeg_) return;
  column_step_cdeg_ = column_step;
  columns_ = static_cast<int>(std::lround(double{kOneTurnCdeg} / column_step));
  stats_.columns = columns_;
  finish_scan();
  update_trig();
}

void HeliosDecoder::set_dual(bool dual) {
  if (dual == dual_) return;
  dual_ = dual;
  stats_.dual_return = dual;
  finish_scan();
}

void HeliosDecoder::set_angles(const std::array<float, kLasers>& vertical,
                               const std::array<float, kLasers>& horizontal, AngleSource source) {
  stats_.angle_source = source;
  if (vertical == vertical_deg_ && horizontal == horizontal_deg_) return;
  const auto rings = rings_by_elevation(vertical);
  if (rings != ring_of_) finish_scan();
  vertical_deg_ = vertical;
  horizontal_deg_ = horizontal;
  ring_of_ = rings;
  update_trig();
}

void HeliosDecoder::update_trig() {
  const double stagger_per_laser =
      config_.laser_azimuth_offsets ? kLaserSpacingS / kFiringPeriodS * column_step_cdeg_ : 0.0;
  for (int c = 0; c < kLasers; ++c) {
    const double v = vertical_deg_[c] * kPi / 180.0;
    const double lens = c * stagger_per_laser * kRadPerCdeg;
    const double total = lens + horizontal_deg_[c] * kPi / 180.0;
    cos_v_[c] = static_cast<float>(std::cos(v));
    sin_v_[c] = static_cast<float>(std::sin(v));
    cos_final_[c] = static_cast<float>(std::cos(total));
    sin_final_[c] = static_cast<float>(std::sin(total));
    cos_lens_[c] = static_cast<float>(std::cos(lens));
    sin_lens_[c] = static_cast<float>(std::sin(lens));
  }
}

int HeliosDecoder::layers() const {
  return dual_ && config_.dual_return == DualReturn::kBoth ? 2 : 1;
}

double HeliosDecoder::packet_duration_s() const {
  return (dual_ ? 1 : 2) * kBlocks * kFiringPeriodS;
}

}  // namespace fsai::drivers
