// Replays scans through the LiDAR cone detector: the C++-only hot path, for profiling with
// callgrind or perf (make profile) and for timing without Python.
//
// Usage: fsai_lidar_replay SCANS.bin [REPEAT]
// SCANS.bin: a sequence of records, each a uint32 point count N, then 16 float32 of the
// row-major lidar_link -> base_link transform, then N x 4 float32 (x, y, z, intensity).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <vector>

#include <Eigen/Core>

#include "perception/lidar_cone_detector.hpp"

namespace {

struct Scan {
  Eigen::Matrix4f base_T_lidar;
  std::vector<float> points;
};

bool read_scans(const char* path, std::vector<Scan>& scans) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::uint32_t n = 0;
  while (in.read(reinterpret_cast<char*>(&n), sizeof(n))) {
    Scan scan;
    float t[16];
    if (!in.read(reinterpret_cast<char*>(t), sizeof(t))) return false;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) scan.base_T_lidar(r, c) = t[4 * r + c];
    }
    scan.points.resize(static_cast<std::size_t>(n) * 4);
    if (!in.read(reinterpret_cast<char*>(scan.points.data()),
                 static_cast<std::streamsize>(scan.points.size() * sizeof(float)))) {
      return false;
    }
    scans.push_back(std::move(scan));
  }
  return !scans.empty();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: fsai_lidar_replay SCANS.bin [REPEAT]\n";
    return 2;
  }
  std::vector<Scan> scans;
  if (!read_scans(argv[1], scans)) {
    std::cerr << "cannot read scans from " << argv[1] << "\n";
    return 1;
  }
  const int repeat = argc > 2 ? std::max(1, std::atoi(argv[2])) : 10;
  fsai::perception::LidarConeDetector detector;
  std::vector<double> times;
  std::size_t cones = 0;
  for (int r = 0; r < repeat; ++r) {
    for (const Scan& scan : scans) {
      const fsai::perception::ScanView view(scan.points.data(), scan.points.size() / 4);
      cones += detector.detect(view, scan.base_T_lidar).size();
      times.push_back(detector.stats().total_ms);
    }
  }
  std::sort(times.begin(), times.end());
  std::printf("scans %zu x %d, cones per scan %.1f, median %.3f ms, p95 %.3f ms\n", scans.size(),
              repeat, static_cast<double>(cones) / static_cast<double>(times.size()),
              times[times.size() / 2], times[times.size() * 95 / 100]);
  return 0;
}
