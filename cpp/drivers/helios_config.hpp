#pragma once

namespace fsai::drivers {

// Which of a dual-return firing's two returns a scan keeps.
enum class DualReturn : int {
  kStrongest = 0,  // the higher reflectivity of the two in range (the first on a tie)
  kLast = 1,       // the farther of the two in range
  kBoth = 2,       // both: the scan holds two layers, the packet's first returns then its second
};

// Where a packet's time comes from.
enum class TimeSource : int {
  kArrival = 0,  // the datagram's arrival stamp minus the packet's duration (host clock)
  kSensor = 1,   // the packet's own UTC timestamp (a sensor synchronised by PTP or GPS)
};

// The Helios 16P decoder's settings. Angles in degrees, as on the sensor's web page.
struct HeliosConfig {
  // Scans split where the sensor's azimuth (clockwise seen from above, 0 straight ahead, as in
  // its packets) crosses this angle, in [0, 360).
  float split_azimuth_deg = 0.0F;
  DualReturn dual_return = DualReturn::kStrongest;
  float min_range_m = 0.1F;    // nearer returns are NaN rows
  float max_range_m = 150.0F;  // farther returns are NaN rows (the datasheet's range)
  // The rotation speed until a DIFOP packet gives the sensor's (300, 600 or 1200 on a Helios):
  // it sets the scan's columns (1800 at 600 rpm) and, until DIFOP, the return-mode guess.
  int rpm = 600;
  TimeSource time_source = TimeSource::kArrival;
  // Each return starts this far out from the spin axis along its azimuth (the lens centre,
  // rs_driver's RX); 0 for a source whose rays start on the axis.
  float lens_offset_m = 0.03498F;
  // Turn each laser's azimuth on by its firing delay within the sequence (up to 0.09 deg at
  // 10 Hz), as the real sensor fires; off for a source whose lasers fire at once.
  bool laser_azimuth_offsets = true;
};

// Throws std::invalid_argument naming the first bad field, e.g.
// "split_azimuth_deg: must lie in [0, 360), got 400".
void validate(const HeliosConfig& config);

}  // namespace fsai::drivers
