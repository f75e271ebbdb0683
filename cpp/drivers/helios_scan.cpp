#include "drivers/helios_scan.hpp"

#include <algorithm>
#include <limits>
#include <utility>

namespace fsai::drivers {

namespace {

bool fits(const HeliosScan& s, int layers, int rings, int columns) {
  return s.layers == layers && s.rings == rings && s.columns == columns;
}

HeliosScan allocate(int layers, int rings, int columns) {
  HeliosScan scan;
  scan.layers = layers;
  scan.rings = rings;
  scan.columns = columns;
  const std::size_t rows = static_cast<std::size_t>(layers) * rings * columns;
  scan.points.resize(4 * rows);
  scan.rings_of_rows.resize(rows);
  scan.times.resize(rows);
  return scan;
}

}  // namespace

void blank_column(HeliosScan& scan, int column) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int layer = 0; layer < scan.layers; ++layer) {
    for (int ring = 0; ring < scan.rings; ++ring) {
      const std::size_t row =
          (static_cast<std::size_t>(layer) * scan.rings + ring) * scan.columns + column;
      std::fill_n(&scan.points[4 * row], 4, nan);
      scan.times[row] = nan;
      scan.rings_of_rows[row] = static_cast<std::uint8_t>(ring);
    }
  }
}

ScanPool::ScanPool(std::size_t max_spares) : max_spares_(max_spares) {
  spares_.reserve(max_spares_);
}

HeliosScan ScanPool::acquire(int layers, int rings, int columns) {
  HeliosScan scan;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    const auto it = std::find_if(spares_.begin(), spares_.end(), [&](const HeliosScan& s) {
      return fits(s, layers, rings, columns);
    });
    if (it != spares_.end()) {
      scan = std::move(*it);
      spares_.erase(it);
    } else {
      ++allocations_;
    }
  }
  if (!fits(scan, layers, rings, columns)) scan = allocate(layers, rings, columns);
  scan.stamp = 0.0;
  scan.filled_columns = 0;
  return scan;
}

void ScanPool::release(HeliosScan&& scan) {
  if (scan.points.empty()) return;
  const std::lock_guard<std::mutex> lock(mutex_);
  if (spares_.size() < max_spares_) {
    spares_.push_back(std::move(scan));
    return;
  }
  // Full: the scan replaces a spare of another shape (one left from before an rpm change).
  const auto stale = std::find_if(spares_.begin(), spares_.end(), [&](const HeliosScan& s) {
    return !fits(s, scan.layers, scan.rings, scan.columns);
  });
  if (stale != spares_.end()) *stale = std::move(scan);
}

std::size_t ScanPool::spares() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return spares_.size();
}

std::size_t ScanPool::allocations() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return allocations_;
}

}  // namespace fsai::drivers
