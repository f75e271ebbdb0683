#pragma once

// The Robosense Helios 16P decoder: MSOP and DIFOP datagrams in, organised scans out. The layout
// followed is rs_driver's (RoboSense-LiDAR/rs_driver, decoder_RSHELIOS_16P.hpp with the
// RSHELIOSMsopPkt / RSHELIOSDifopPkt structs of decoder_RSHELIOS.hpp) and the RS-Helios-16P
// manual's; drivers/helios_protocol.hpp has it byte by byte. Key numbers: 1248-byte datagrams,
// 12 blocks of 32 channels (two 16-laser firings in single return, two returns of one in
// dual), distance 0.25 cm (u16), azimuth 0.01 deg (u16, clockwise), a firing every 55.56 us,
// lasers 1.73 us apart, timestamp u48 s + u32 us, DIFOP angles sign byte + u16 0.01 deg at
// byte 468 (vertical) and 564 (horizontal), return mode at byte 300, rpm at byte 8.
//
// - Points are in lidar_link, REP-103 (x forward, y left, z up). The sensor's azimuth turns
//   clockwise seen from above (rs_driver: y = -d cos(v) sin(a)), so a firing at sensor
//   azimuth a lies at yaw -a; its column is round(yaw / step) (HeliosScan).
// - Scan stamp: the time of the scan's first firing (its laser 0), from the packet's timestamp
//   or arrival (TimeSource); each row's time is its laser's firing time after the stamp.
// - A scan completes when a firing's azimuth crosses config.split_azimuth_deg, when the rotation
//   speed, the return mode or the rings' order changes, after a silence longer than a turn, or
//   on flush(). The first scan after start begins mid-turn: its missing columns are NaN rows.
// - Packets are checked against the last one accepted: the same timestamp and azimuth is a
//   duplicate (dropped); an azimuth behind it, within four packets' sweep, is out of order
//   (dropped: its columns stay as they were); a forward jump of more than 1.5 blocks' sweep is
//   a gap (lost packets estimated from its size; the columns stay NaN). Wrong sizes, unknown
//   magic bytes and bad block flags (decoding stops at the first) are counted. Nothing throws.
// - Vertical angles: the datasheet's nominal table until a DIFOP packet brings the calibrated
//   ones; angles set by set_vertical_angles (a calibration file) win over DIFOP's.
// - The return mode comes from DIFOP; until then it is guessed from the blocks' azimuth step
//   (one column per block: dual; two: single) at config.rpm.
// - Warm, feed() allocates nothing: the scan buffers come from a ScanPool, to which a consumer
//   gives finished scans back. A pooled buffer is not cleared: every row of a fired column is
//   written, and the columns never fired are blanked when the scan completes.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "drivers/helios_config.hpp"
#include "drivers/helios_protocol.hpp"
#include "drivers/helios_scan.hpp"

namespace fsai::drivers {

enum class AngleSource : int { kNominal = 0, kDifop = 1, kFile = 2 };
enum class ModeSource : int { kAssumed = 0, kInferred = 1, kDifop = 2 };

struct HeliosStats {
  std::uint64_t datagrams = 0;
  std::uint64_t msop_packets = 0;   // decoded
  std::uint64_t difop_packets = 0;  // decoded
  std::uint64_t wrong_size = 0;
  std::uint64_t bad_magic = 0;
  std::uint64_t bad_block_flag = 0;  // packets decoded only up to a block without FF EE
  std::uint64_t duplicates = 0;
  std::uint64_t out_of_order = 0;
  std::uint64_t gaps = 0;               // forward azimuth jumps between two packets
  std::uint64_t lost_packets = 0;       // estimated from the gaps' sizes
  std::uint64_t silences = 0;           // pauses longer than a turn (the scan so far is emitted)
  std::uint64_t scans = 0;              // completed
  std::uint64_t zero_distance = 0;      // returns with no echo
  std::uint64_t out_of_range = 0;       // returns outside [min_range_m, max_range_m]
  std::uint64_t column_overwrites = 0;  // firings landing on a column already filled
  AngleSource angle_source = AngleSource::kNominal;
  ModeSource return_mode_source = ModeSource::kAssumed;
  bool dual_return = false;
  int rpm = 0;
  int columns = 0;
  float temperature_c = 0.0F;  // of the last MSOP packet
};

class HeliosDecoder {
 public:
  explicit HeliosDecoder(const HeliosConfig& config, std::shared_ptr<ScanPool> pool = nullptr);

  // Decodes one datagram (MSOP or DIFOP, told apart by its magic bytes) that arrived at
  // `arrival_stamp_s`; returns how many scans it completed (take them with take_completed).
  int feed(const std::uint8_t* data, std::size_t size, double arrival_stamp_s);
  // Completes the scan under assembly, if it has any firing (the end of a capture).
  int flush();
  // Moves the completed scans to the back of `out`.
  void take_completed(std::vector<HeliosScan>& out);
  // Gives a finished scan's buffers back for reuse.
  void release(HeliosScan&& scan) { pool_->release(std::move(scan)); }

  // Calibrated elevations (deg) by channel, e.g. from a calibration file; they win over DIFOP's.
  // Throws std::invalid_argument for an angle outside (-90, 90).
  void set_vertical_angles(const std::array<float, helios::kLasers>& deg);

  const HeliosStats& stats() const { return stats_; }
  const HeliosConfig& config() const { return config_; }
  const std::array<float, helios::kLasers>& vertical_deg() const { return vertical_deg_; }
  const std::shared_ptr<ScanPool>& pool() const { return pool_; }

 private:
  void decode_msop(const std::uint8_t* data, std::size_t size, double arrival_stamp_s);
  void decode_difop(const std::uint8_t* data, std::size_t size);
  void infer_return_mode(int valid_blocks);
  bool accept(double arrival_stamp_s, int valid_blocks);
  void decode_blocks(int valid_blocks, double packet_time_s);
  void put_firing(int azimuth_halves, double time_s, int block, int first_channel);
  void put_return(int layer, int laser, int column, std::uint16_t distance,
                  std::uint8_t reflectivity, float cos_a, float sin_a, float dt);
  void finish_scan();
  void set_rpm(int rpm);
  void set_dual(bool dual);
  void set_angles(const std::array<float, helios::kLasers>& vertical,
                  const std::array<float, helios::kLasers>& horizontal, AngleSource source);
  void update_trig();
  int layers() const;
  int block_step_cdeg() const { return dual_ ? column_step_cdeg_ : 2 * column_step_cdeg_; }
  double packet_duration_s() const;

  HeliosConfig config_;
  std::shared_ptr<ScanPool> pool_;
  helios::MsopRaw raw_;
  helios::DifopRaw difop_;
  HeliosScan scan_;
  std::vector<std::uint8_t> column_filled_;
  std::vector<HeliosScan> ready_;
  HeliosStats stats_;

  int column_step_cdeg_ = 0;  // azimuth per firing sequence (0.01 deg), from the rpm
  int columns_ = 0;
  bool dual_ = false;
  int split_halves_ = 0;  // the split azimuth in 0.005 deg
  std::array<float, helios::kLasers> vertical_deg_{};
  std::array<float, helios::kLasers> horizontal_deg_{};
  std::array<std::uint8_t, helios::kLasers> ring_of_{};
  std::array<float, helios::kLasers> cos_v_{}, sin_v_{};
  std::array<float, helios::kLasers> cos_final_{}, sin_final_{};  // stagger + horizontal angle
  std::array<float, helios::kLasers> cos_lens_{}, sin_lens_{};    // stagger only
  std::vector<float> cos_table_, sin_table_;                      // by azimuth in 0.005 deg

  // The last packet accepted and the last firing placed.
  bool have_last_ = false;
  int last_block_az_ = 0;
  int last_first_az_ = 0;
  std::uint64_t last_seconds_ = 0;
  std::uint32_t last_microseconds_ = 0;
  double last_arrival_s_ = 0.0;
  int prev_rel_halves_ = -1;  // last firing's azimuth past the split (0.005 deg); < 0: none
};

}  // namespace fsai::drivers
