#pragma once

#include "perception/cone_geometry.hpp"

namespace fsai::perception {

// One cone found in one scan, in base_link.
struct LidarCone {
  float x = 0.0F;  // centre of the cone's base (m)
  float y = 0.0F;
  float z = 0.0F;         // ground height at the cone (m)
  float width_m = 0.0F;   // lateral extent of its returns
  float height_m = 0.0F;  // its highest return above the ground
  float range_m = 0.0F;   // horizontal range from the sensor
  int num_points = 0;
  float confidence = 0.0F;  // 0..1
  ConeSize size = ConeSize::kUnknown;
};

// Why a cluster is not reported as a cone.
enum class Rejection : int {
  kAccepted = 0,
  kTooManyPoints,    // a wall, a fence, a car: never a cone
  kTooFewPoints,     // fewer than the range-dependent minimum
  kTooWide,          // lateral extent over the large cone's body
  kTooDeep,          // radial extent over the large cone's body
  kTooTall,          // higher than the large cone
  kUnderTallObject,  // taller returns above it: a post, a person, a barrier
  kLowConfidence,
};
inline constexpr int kRejectionCount = 8;

}  // namespace fsai::perception
