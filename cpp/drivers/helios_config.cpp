#include "drivers/helios_config.hpp"

#include <cmath>
#include <string>

#include "common/config_checks.hpp"
#include "drivers/helios_protocol.hpp"

namespace fsai::drivers {

namespace {

using checks::below;
using checks::non_negative;
using checks::require;
using checks::text;

void half_open_degrees(float deg, const char* name) {
  require(std::isfinite(deg) && deg >= 0.0F && deg < 360.0F, name,
          "must lie in [0, 360), got " + text(deg));
}

}  // namespace

void validate(const HeliosConfig& c) {
  half_open_degrees(c.split_azimuth_deg, "split_azimuth_deg");
  const int policy = static_cast<int>(c.dual_return);
  require(policy >= 0 && policy <= 2, "dual_return",
          "must be STRONGEST, LAST or BOTH, got " + std::to_string(policy));
  non_negative(c.min_range_m, "min_range_m");
  require(std::isfinite(c.max_range_m) && c.max_range_m <= helios::kMaxEncodableRangeM,
          "max_range_m",
          "must be finite and at most " + text(helios::kMaxEncodableRangeM) +
              " m (the packet's largest distance), got " + text(c.max_range_m));
  below(c.min_range_m, c.max_range_m, "min_range_m", "max_range_m");
  require(c.rpm >= 60 && c.rpm <= 1200, "rpm",
          "must lie in [60, 1200], got " + std::to_string(c.rpm));
  const int source = static_cast<int>(c.time_source);
  require(source == 0 || source == 1, "time_source",
          "must be ARRIVAL or SENSOR, got " + std::to_string(source));
  require(std::isfinite(c.lens_offset_m) && std::abs(c.lens_offset_m) < 0.5F, "lens_offset_m",
          "must be finite and inside (-0.5, 0.5) m, got " + text(c.lens_offset_m));
}

}  // namespace fsai::drivers
