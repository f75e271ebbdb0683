#pragma once

#include <cstddef>
#include <vector>

namespace fsai::perception {

// One LiDAR return: position (m) and intensity (sensor units, 0 when the sensor gives none).
struct PointXYZI {
  float x = 0.0F;
  float y = 0.0F;
  float z = 0.0F;
  float intensity = 0.0F;
};

// A read-only view of a scan laid out as N rows of (x, y, z, intensity) float32, row-major:
// exactly a C-contiguous numpy array of shape (N, 4). It never owns or copies the memory.
class ScanView {
 public:
  ScanView() = default;
  ScanView(const float* data, std::size_t rows) : data_(data), rows_(rows) {}

  std::size_t size() const { return rows_; }
  bool empty() const { return rows_ == 0; }
  float x(std::size_t i) const { return data_[4 * i]; }
  float y(std::size_t i) const { return data_[4 * i + 1]; }
  float z(std::size_t i) const { return data_[4 * i + 2]; }
  float intensity(std::size_t i) const { return data_[4 * i + 3]; }

 private:
  const float* data_ = nullptr;
  std::size_t rows_ = 0;
};

using PointVector = std::vector<PointXYZI>;

}  // namespace fsai::perception
