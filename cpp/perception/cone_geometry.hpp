#pragma once

namespace fsai::perception {

// The shape of a Formula Student cone as the LiDAR sees it: a square base plate and a
// truncated-cone body (fs-rules: small 228 x 228 x 325 mm, large 285 x 285 x 505 mm).
struct ConeGeometry {
  float base_width_m = 0.228F;   // square base plate
  float plate_height_m = 0.02F;  // top of the base plate
  float body_bottom_diameter_m = 0.200F;
  float body_top_diameter_m = 0.040F;
  float height_m = 0.325F;

  // Body radius at a height above the ground (m); 0 above the top.
  float radius_at(float height_above_ground_m) const {
    if (height_above_ground_m > height_m) return 0.0F;
    if (height_above_ground_m <= plate_height_m) return 0.5F * base_width_m;
    const float t = (height_above_ground_m - plate_height_m) / (height_m - plate_height_m);
    return 0.5F * (body_bottom_diameter_m + t * (body_top_diameter_m - body_bottom_diameter_m));
  }
};

inline constexpr ConeGeometry kSmallCone{0.228F, 0.020F, 0.200F, 0.040F, 0.325F};
inline constexpr ConeGeometry kLargeCone{0.285F, 0.025F, 0.260F, 0.050F, 0.505F};

enum class ConeSize : int { kSmall = 0, kLarge = 1, kUnknown = 2 };

}  // namespace fsai::perception
