#pragma once

#include <cstddef>
#include <cstdint>
#include <mutex>
#include <vector>

namespace fsai::drivers {

// One organised scan: layers x rings x columns rows, row (layer * rings + ring) * columns +
// column. Ring 0 is the lowest elevation; column j holds the firing at yaw j * 360 / columns
// deg (REP-103: counter-clockwise from x). A layer is one return of a dual-return firing (one
// layer unless DualReturn::kBoth). Rows with no return (zero distance, out of range, or a
// column never fired) have NaN x, y, z and intensity; a column never fired has a NaN time too.
struct HeliosScan {
  double stamp = 0.0;  // the time of the scan's first firing (s)
  int layers = 0;
  int rings = 0;
  int columns = 0;
  int filled_columns = 0;                   // columns that got a firing
  std::vector<float> points;                // rows x (x, y, z, intensity), lidar_link, m
  std::vector<std::uint8_t> rings_of_rows;  // each row's ring
  std::vector<float> times;                 // each row's time after stamp (s)

  std::size_t rows() const { return times.size(); }
  bool empty() const { return filled_columns == 0; }
};

// Scans whose buffers are free again, so that a warm decoder allocates nothing: the decoder
// takes a scan from here, and a finished scan's owner gives it back once done with it (the
// Python bindings do when numpy drops the arrays). Thread-safe: scans come back from any thread.
class ScanPool {
 public:
  explicit ScanPool(std::size_t max_spares = 4);

  // A scan of that shape with no firing yet: a spare's buffers (as they were) when one fits,
  // new ones otherwise.
  HeliosScan acquire(int layers, int rings, int columns);
  // Keeps the scan's buffers for a later acquire (up to max_spares; the others are freed).
  void release(HeliosScan&& scan);
  std::size_t spares() const;
  std::size_t allocations() const;  // scans acquire() had to allocate

 private:
  mutable std::mutex mutex_;
  std::size_t max_spares_;
  std::vector<HeliosScan> spares_;
  std::size_t allocations_ = 0;
};

// Makes every row of a column one with no return and no time (NaN) and sets its ring.
void blank_column(HeliosScan& scan, int column);

}  // namespace fsai::drivers
