// fsai._core.perception: LiDAR cone detection and tracking. Types in, types out: scans cross as
// (N, 4) float32 numpy arrays without a copy, cones come back as structured numpy arrays, and
// the GIL is released while the C++ works.
#include <cmath>
#include <cstdint>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <Eigen/Core>

#include "bindings/bindings.hpp"
#include "perception/beam_model.hpp"
#include "perception/cone_tracker.hpp"
#include "perception/deskew.hpp"
#include "perception/lidar_cone_detector.hpp"
#include "perception/lidar_config.hpp"

namespace py = pybind11;

namespace fsai::bindings {

namespace {

using perception::ConeSize;
using perception::LidarCone;
using perception::TrackedCone;

// One row of the cones array (numpy structured dtype).
struct ConeRecord {
  float x;
  float y;
  float z;
  float width;
  float height;
  float range;
  float confidence;
  std::int32_t num_points;
  std::int32_t size_class;  // 0 small, 1 large, 2 unknown
};

// One row of the tracks array.
struct TrackRecord {
  std::int32_t id;
  float x_odom;
  float y_odom;
  float x;  // base_link, at the last update's pose
  float y;
  float var_x;
  float var_y;
  float cov_xy;
  float confidence;
  std::int32_t size_class;
  std::int32_t hits;
  std::int32_t age;
  std::int32_t misses;
  bool confirmed;
};

std::string shape_of(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

// The scan's buffer as a view: no copy, so the array must already be float32 and C-contiguous.
perception::ScanView scan_view(const py::array& points) {
  if (points.ndim() != 2 || points.shape(1) != 4) {
    throw py::value_error("points must have shape (N, 4) = x, y, z, intensity; got shape " +
                          shape_of(points));
  }
  if (!points.dtype().is(py::dtype::of<float>())) {
    throw py::type_error("points must be float32, got " + std::string(py::str(points.dtype())) +
                         "; convert with points.astype(np.float32)");
  }
  const auto address = reinterpret_cast<std::uintptr_t>(points.data());
  if (!(points.flags() & py::array::c_style) || address % alignof(float) != 0) {
    throw py::value_error(
        "points must be C-contiguous and aligned; use np.ascontiguousarray(points)");
  }
  return perception::ScanView(static_cast<const float*>(points.data()),
                              static_cast<std::size_t>(points.shape(0)));
}

Eigen::Matrix4f transform_of(const py::array& array, const char* name) {
  const auto t = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(array);
  if (!t || t.ndim() != 2 || t.shape(0) != 4 || t.shape(1) != 4) {
    throw py::value_error(std::string(name) + " must be a 4 x 4 homogeneous transform");
  }
  Eigen::Matrix4f m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = static_cast<float>(t.at(r, c));
  }
  perception::check_rigid_transform(m, name);
  return m;
}

py::array_t<ConeRecord> cones_to_array(const std::vector<LidarCone>& cones) {
  py::array_t<ConeRecord> out(static_cast<py::ssize_t>(cones.size()));
  ConeRecord* rows = out.mutable_data();
  for (std::size_t i = 0; i < cones.size(); ++i) {
    const LidarCone& c = cones[i];
    rows[i] = ConeRecord{c.x,          c.y,          c.z,
                         c.width_m,    c.height_m,   c.range_m,
                         c.confidence, c.num_points, static_cast<std::int32_t>(c.size)};
  }
  return out;
}

std::vector<LidarCone> cones_from_array(const py::array& array) {
  const auto a = py::array_t<ConeRecord, py::array::c_style>::ensure(array);
  if (!a || a.ndim() != 1) {
    throw py::type_error("cones must be the 1-D structured array that detect() returns");
  }
  std::vector<LidarCone> cones(static_cast<std::size_t>(a.shape(0)));
  const ConeRecord* rows = a.data();
  for (std::size_t i = 0; i < cones.size(); ++i) {
    const ConeRecord& r = rows[i];
    const bool finite = std::isfinite(r.x) && std::isfinite(r.y) && std::isfinite(r.z) &&
                        std::isfinite(r.width) && std::isfinite(r.height) &&
                        std::isfinite(r.range) && std::isfinite(r.confidence);
    if (!finite || r.num_points < 0 || r.size_class < 0 || r.size_class > 2) {
      throw py::value_error("cones[" + std::to_string(i) +
                            "] has a non-finite field, a negative num_points or a bad size_class");
    }
    cones[i] = LidarCone{r.x,          r.y,          r.z,
                         r.width,      r.height,     r.range,
                         r.num_points, r.confidence, static_cast<ConeSize>(r.size_class)};
  }
  return cones;
}

py::array_t<TrackRecord> tracks_to_array(const std::vector<TrackedCone>& tracks,
                                         bool confirmed_only) {
  std::vector<TrackRecord> rows;
  rows.reserve(tracks.size());
  for (const TrackedCone& t : tracks) {
    if (confirmed_only && !t.confirmed) continue;
    rows.push_back(TrackRecord{t.id, t.position_odom.x(), t.position_odom.y(), t.position_base.x(),
                               t.position_base.y(), t.covariance(0, 0), t.covariance(1, 1),
                               t.covariance(0, 1), t.confidence, static_cast<std::int32_t>(t.size),
                               t.hits, t.age, t.misses, t.confirmed});
  }
  py::array_t<TrackRecord> out(static_cast<py::ssize_t>(rows.size()));
  std::copy(rows.begin(), rows.end(), out.mutable_data());
  return out;
}

py::dict stats_to_dict(const perception::DetectionStats& s) {
  static const char* const kOutcomes[perception::kRejectionCount] = {
      "accepted", "too_many_points", "too_few_points",    "too_wide",
      "too_deep", "too_tall",        "under_tall_object", "low_confidence"};
  py::dict outcomes;
  for (int i = 0; i < perception::kRejectionCount; ++i) {
    outcomes[kOutcomes[i]] = s.clusters_by_outcome[static_cast<std::size_t>(i)];
  }
  py::dict d;
  d["input_points"] = s.input_points;
  d["non_finite"] = s.non_finite;
  d["ego"] = s.ego;
  d["out_of_window"] = s.out_of_window;
  d["kept_points"] = s.kept_points;
  d["ground_plane"] = py::make_tuple(s.ground.plane.a, s.ground.plane.b, s.ground.plane.c);
  d["ground_support"] = s.ground.support;
  d["ground_from_prior"] = s.ground.from_prior;
  d["sensor_height_m"] = s.sensor_height_m;
  d["candidate_points"] = s.candidate_points;
  d["column_points"] = s.column_points;
  d["clusters"] = s.clusters;
  d["clusters_by_outcome"] = outcomes;
  d["cones"] = s.cones;
  d["crop_ms"] = s.crop_ms;
  d["ground_ms"] = s.ground_ms;
  d["cluster_ms"] = s.cluster_ms;
  d["validate_ms"] = s.validate_ms;
  d["total_ms"] = s.total_ms;
  return d;
}

// The detector and the lock that keeps two Python threads from sharing its buffers.
struct Detector {
  explicit Detector(const perception::LidarDetectorConfig& config) : detector(config) {}
  perception::LidarConeDetector detector;
  std::mutex mutex;
};

struct Tracker {
  Tracker(const perception::TrackerConfig& config, const perception::LidarDetectorConfig& detector)
      : tracker(config, detector) {}
  perception::ConeTracker tracker;
  std::mutex mutex;
};

void define_configs(py::module_& m);

py::array_t<float> deskew(const py::array& points, const py::array& times_s, float reference_s,
                          float vx, float vy, float yaw_rate, const py::array& base_T_lidar) {
  const perception::ScanView view = scan_view(points);
  const auto times = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(times_s);
  if (!times || times.ndim() != 1 || static_cast<std::size_t>(times.shape(0)) != view.size()) {
    throw py::value_error("times_s must have shape (N,) for points of shape (N, 4); got " +
                          shape_of(times_s));
  }
  const Eigen::Matrix4f mount = transform_of(base_T_lidar, "base_T_lidar");
  py::array_t<float> out({static_cast<py::ssize_t>(view.size()), py::ssize_t{4}});
  float* data = out.mutable_data();
  {
    py::gil_scoped_release release;
    perception::deskew_scan(view, times.data(), reference_s, {vx, vy, yaw_rate}, mount, data);
  }
  return out;
}

}  // namespace

void define_perception(py::module_& m) {
  PYBIND11_NUMPY_DTYPE(ConeRecord, x, y, z, width, height, range, confidence, num_points,
                       size_class);
  PYBIND11_NUMPY_DTYPE(TrackRecord, id, x_odom, y_odom, x, y, var_x, var_y, cov_xy, confidence,
                       size_class, hits, age, misses, confirmed);
  define_configs(m);
  m.def("deskew", &deskew, py::arg("points"), py::arg("times_s"), py::arg("reference_s"),
        py::arg("vx"), py::arg("vy"), py::arg("yaw_rate"), py::arg("base_T_lidar"),
        "An (N, 4) float32 scan in lidar_link with each point moved from where the sensor was "
        "when it fired (times_s after the stamp) to where it is at reference_s (after the "
        "stamp), by the car's twist (vx, vy in base_link, yaw_rate); a new array.");
  m.def("validate",
        py::overload_cast<const perception::LidarDetectorConfig&>(&perception::validate),
        py::arg("config"),
        "Checks every field's range; raises ValueError naming the first bad one by its path, e.g. "
        "'crop.max_range_m: must be finite and positive, got -5'. LidarConeDetector does it too.");
  m.def("validate", py::overload_cast<const perception::TrackerConfig&>(&perception::validate),
        py::arg("config"),
        "Checks every field's range; raises ValueError naming the first bad one, e.g. "
        "'confirm_hits: must not be above window (5), got 6'. ConeTracker does it too.");

  m.attr("CONE_DTYPE") = py::dtype::of<ConeRecord>();
  m.attr("TRACK_DTYPE") = py::dtype::of<TrackRecord>();

  py::class_<perception::BeamModel>(m, "BeamModel", "Where a multi-beam LiDAR's rings meet a cone.")
      .def(py::init<const perception::SensorModel&>(), py::arg("sensor"))
      .def("ring_height", &perception::BeamModel::ring_height, py::arg("ring"), py::arg("range_m"),
           py::arg("sensor_height_m"))
      .def("expected_returns", &perception::BeamModel::expected_returns, py::arg("cone"),
           py::arg("range_m"), py::arg("sensor_height_m"), py::arg("min_height_m"))
      .def("ring_crosses", &perception::BeamModel::ring_crosses, py::arg("range_m"),
           py::arg("sensor_height_m"), py::arg("low_m"), py::arg("high_m"))
      .def_property_readonly("channels", &perception::BeamModel::channels);

  py::class_<Detector>(m, "LidarConeDetector",
                       "Cones in base_link from one LiDAR scan (see fsai.perception.lidar).")
      .def(py::init<const perception::LidarDetectorConfig&>(),
           py::arg("config") = perception::LidarDetectorConfig{})
      .def(
          "detect",
          [](Detector& self, const py::array& points, const py::array& base_T_lidar) {
            const perception::ScanView view = scan_view(points);
            const Eigen::Matrix4f transform = transform_of(base_T_lidar, "base_T_lidar");
            std::vector<LidarCone> cones;
            {
              py::gil_scoped_release release;
              const std::lock_guard<std::mutex> lock(self.mutex);
              cones = self.detector.detect(view, transform);
            }
            return cones_to_array(cones);
          },
          py::arg("points"), py::arg("base_T_lidar"),
          "Detects cones in an (N, 4) float32 scan in lidar_link. Returns a CONE_DTYPE array.")
      .def_property_readonly("stats",
                             [](Detector& self) {
                               const std::lock_guard<std::mutex> lock(self.mutex);
                               return stats_to_dict(self.detector.stats());
                             })
      .def(
          "candidate_points",
          [](Detector& self) {
            const std::lock_guard<std::mutex> lock(self.mutex);
            const perception::PointVector& pts = self.detector.candidate_points();
            py::array_t<float> out({static_cast<py::ssize_t>(pts.size()), py::ssize_t{4}});
            std::copy_n(reinterpret_cast<const float*>(pts.data()), 4 * pts.size(),
                        out.mutable_data());
            return out;
          },
          "The last scan's cone-height band in base_link, (M, 4) float32.")
      .def(
          "min_points",
          [](const Detector& self, float range_m, float sensor_height_m) {
            return self.detector.validator().min_points(range_m, sensor_height_m);
          },
          py::arg("range_m"), py::arg("sensor_height_m"))
      .def_property_readonly("config", [](const Detector& self) { return self.detector.config(); });

  py::class_<Tracker>(m, "ConeTracker", "Multi-frame cone tracking in the odom frame.")
      .def(py::init<const perception::TrackerConfig&, const perception::LidarDetectorConfig&>(),
           py::arg("config") = perception::TrackerConfig{},
           py::arg("detector_config") = perception::LidarDetectorConfig{})
      .def(
          "update",
          [](Tracker& self, const py::array& cones, const py::array& odom_T_base,
             const py::array& base_T_lidar, bool confirmed_only) {
            const std::vector<LidarCone> detections = cones_from_array(cones);
            const Eigen::Matrix4f pose = transform_of(odom_T_base, "odom_T_base");
            const Eigen::Matrix4f mount = transform_of(base_T_lidar, "base_T_lidar");
            std::vector<TrackedCone> tracks;
            {
              py::gil_scoped_release release;
              const std::lock_guard<std::mutex> lock(self.mutex);
              self.tracker.update(detections, pose, mount);
              tracks = self.tracker.tracks();
            }
            return tracks_to_array(tracks, confirmed_only);
          },
          py::arg("cones"), py::arg("odom_T_base"), py::arg("base_T_lidar"),
          py::arg("confirmed_only") = true,
          "Updates the tracks with one scan's cones; returns the tracks as a TRACK_DTYPE array.")
      .def("reset", [](Tracker& self) {
        const std::lock_guard<std::mutex> lock(self.mutex);
        self.tracker.reset();
      });
}

namespace {

void define_configs(py::module_& m) {
  using namespace perception;  // NOLINT: a .cpp file, for the long list below
  py::enum_<GroundMethod>(m, "GroundMethod")
      .value("GRID_PLANE", GroundMethod::kGridPlane)
      .value("RANSAC_PLANE", GroundMethod::kRansacPlane)
      .value("LOWEST_FLAT", GroundMethod::kLowestFlat);
  py::enum_<ClusterMethod>(m, "ClusterMethod")
      .value("GRID_EUCLIDEAN", ClusterMethod::kGridEuclidean)
      .value("DBSCAN", ClusterMethod::kDbscan)
      .value("PCL_EUCLIDEAN", ClusterMethod::kPclEuclidean);
  py::enum_<ConeSize>(m, "ConeSize")
      .value("SMALL", ConeSize::kSmall)
      .value("LARGE", ConeSize::kLarge)
      .value("UNKNOWN", ConeSize::kUnknown);

  py::class_<ConeGeometry>(m, "ConeGeometry")
      .def(py::init<>())
      .def("radius_at", &ConeGeometry::radius_at, py::arg("height_above_ground_m"))
          FSAI_FIELD(ConeGeometry, base_width_m) FSAI_FIELD(ConeGeometry, plate_height_m)
              FSAI_FIELD(ConeGeometry, body_bottom_diameter_m)
                  FSAI_FIELD(ConeGeometry, body_top_diameter_m) FSAI_FIELD(ConeGeometry, height_m);
  m.attr("SMALL_CONE") = kSmallCone;
  m.attr("LARGE_CONE") = kLargeCone;
  py::class_<SensorModel>(m, "SensorModel")
      .def(py::init<>()) FSAI_FIELD(SensorModel, channels)
          FSAI_FIELD(SensorModel, elevation_min_deg) FSAI_FIELD(SensorModel, elevation_max_deg)
              FSAI_FIELD(SensorModel, azimuth_step_deg);
  py::class_<CropConfig>(m, "CropConfig")
      .def(py::init<>()) FSAI_FIELD(CropConfig, min_range_m) FSAI_FIELD(CropConfig, max_range_m)
          FSAI_FIELD(CropConfig, max_abs_z_m) FSAI_FIELD(CropConfig, ego_min_x_m)
              FSAI_FIELD(CropConfig, ego_max_x_m) FSAI_FIELD(CropConfig, ego_min_y_m)
                  FSAI_FIELD(CropConfig, ego_max_y_m) FSAI_FIELD(CropConfig, ego_min_z_m)
                      FSAI_FIELD(CropConfig, ego_max_z_m);
  py::class_<GroundConfig>(m, "GroundConfig")
      .def(py::init<>()) FSAI_FIELD(GroundConfig, method) FSAI_FIELD(GroundConfig, cell_size_m)
          FSAI_FIELD(GroundConfig, candidate_base_m) FSAI_FIELD(GroundConfig, candidate_max_slope)
              FSAI_FIELD(GroundConfig, coarse_tolerance_m)
                  FSAI_FIELD(GroundConfig, fine_tolerance_m) FSAI_FIELD(GroundConfig, iterations)
                      FSAI_FIELD(GroundConfig, refine_band_m) FSAI_FIELD(GroundConfig, prior_weight)
                          FSAI_FIELD(GroundConfig, prior_length_m)
                              FSAI_FIELD(GroundConfig, refine_iterations)
                                  FSAI_FIELD(GroundConfig, min_cells)
                                      FSAI_FIELD(GroundConfig, ransac_distance_m)
                                          FSAI_FIELD(GroundConfig, ransac_max_iterations)
                                              FSAI_FIELD(GroundConfig, lowest_percentile);
  py::class_<CandidateConfig>(m, "CandidateConfig")
      .def(py::init<>()) FSAI_FIELD(CandidateConfig, min_height_m)
          FSAI_FIELD(CandidateConfig, max_height_m) FSAI_FIELD(CandidateConfig, column_min_height_m)
              FSAI_FIELD(CandidateConfig, column_max_height_m);
  py::class_<ClusterConfig>(m, "ClusterConfig")
      .def(py::init<>()) FSAI_FIELD(ClusterConfig, method) FSAI_FIELD(ClusterConfig, tolerance_m)
          FSAI_FIELD(ClusterConfig, dbscan_min_samples)
              FSAI_FIELD(ClusterConfig, max_cluster_points);
  py::class_<ValidationConfig>(m, "ValidationConfig")
      .def(py::init<>()) FSAI_FIELD(ValidationConfig, width_tolerance_m)
          FSAI_FIELD(ValidationConfig, depth_tolerance_m)
              FSAI_FIELD(ValidationConfig, height_tolerance_m)
                  FSAI_FIELD(ValidationConfig, min_points_fraction)
                      FSAI_FIELD(ValidationConfig, min_points_floor)
                          FSAI_FIELD(ValidationConfig, min_points_cap)
                              FSAI_FIELD(ValidationConfig, column_radius_m);
  py::class_<ConfidenceConfig>(m, "ConfidenceConfig")
      .def(py::init<>()) FSAI_FIELD(ConfidenceConfig, count_weight)
          FSAI_FIELD(ConfidenceConfig, shape_weight) FSAI_FIELD(ConfidenceConfig, intensity_weight)
              FSAI_FIELD(ConfidenceConfig, shape_sigma_m)
                  FSAI_FIELD(ConfidenceConfig, intensity_reference)
                      FSAI_FIELD(ConfidenceConfig, min_expected_returns)
                          FSAI_FIELD(ConfidenceConfig, min_confidence);
  py::class_<TrackerConfig>(m, "TrackerConfig")
      .def(py::init<>()) FSAI_FIELD(TrackerConfig, gate_m) FSAI_FIELD(TrackerConfig, window)
          FSAI_FIELD(TrackerConfig, confirm_hits) FSAI_FIELD(TrackerConfig, max_misses)
              FSAI_FIELD(TrackerConfig, max_unseen_scans)
                  FSAI_FIELD(TrackerConfig, position_sigma_m)
                      FSAI_FIELD(TrackerConfig, position_sigma_per_m)
                          FSAI_FIELD(TrackerConfig, process_sigma_m)
                              FSAI_FIELD(TrackerConfig, min_expected_returns)
                                  FSAI_FIELD(TrackerConfig, confidence_smoothing);
  py::class_<LidarDetectorConfig>(m, "LidarDetectorConfig")
      .def(py::init<>()) FSAI_FIELD(LidarDetectorConfig, sensor)
          FSAI_FIELD(LidarDetectorConfig, crop) FSAI_FIELD(LidarDetectorConfig, ground)
              FSAI_FIELD(LidarDetectorConfig, candidates) FSAI_FIELD(LidarDetectorConfig, cluster)
                  FSAI_FIELD(LidarDetectorConfig, validation)
                      FSAI_FIELD(LidarDetectorConfig, confidence)
                          FSAI_FIELD(LidarDetectorConfig, small_cone)
                              FSAI_FIELD(LidarDetectorConfig, large_cone);
}

}  // namespace

}  // namespace fsai::bindings
