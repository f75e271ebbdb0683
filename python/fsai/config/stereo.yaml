# Stereo depth (fsai.perception.stereo) and the depth of each detected cone
# (fsai.perception.cone_depth). matcher: every value is also the default of the C++ struct
# StereoConfig (cpp/perception/stereo_depth.hpp); a test keeps the two equal. cone_depth: every
# value is also the default of the dataclass ConeDepthConfig. Units are in the names.

matcher:
  # The mode, by measurement: python -m fsai.bench stereo, its sweep_* keys (36 simulator pairs
  # of 640 x 360 in three lightings, one core, one OpenCV thread, Debian's OpenCV 4.6; the times
  # on a shared 2-core Xeon, so only their ratios count):
  #   mode        ms    abs-rel <= 20 m (density)   cone pixels   final cone depth, median
  #   sgbm       28.6   0.92 (0.25)                 0.045         0.135 m
  #   hh         36.8   0.71 (0.18)                 0.041         0.130 m
  #   sgbm_3way  21.1   0.64 (0.31)                 0.050         0.159 m
  #   hh4        36.7   0.70 (0.22)                 0.046         0.142 m
  #   bm         12.8   0.10 (0.02)                 0.020         0.061 m
  #   bm, half    2.6   0.18 (0.05)                 0.030         0.102 m
  # StereoBM is the fastest and the most accurate: the simulator's ground has no texture (one
  # colour, independent noise per eye), where BM's speckle filter leaves no match and the SGBM
  # family fills in wrong depths; on the cones, where the depth is used, BM's matches are twice as
  # accurate. It answers on about half of each cone's pixels (SGBM: nearly all), enough for the
  # robust sample near; beyond 10 m the cone depth rests on the bottom edge. Retest on real
  # (textured) asphalt, where SGBM_3WAY is the runner-up (it misses the 15 ms budget here).
  mode: bm  # sgbm | hh | sgbm_3way | hh4 | bm
  min_disparity_px: 0
  # 32 px: depth down to fx * baseline / 32 = 0.84 m (the nearest cones beside the nose)
  num_disparities_px: 32
  block_size_px: 9  # BM: 9 gives more cone pixels than 5 or 7 at the same error
  p1: 0  # SGBM only; 0: 8 * block^2
  p2: 0  # SGBM only; 0: 32 * block^2
  disp12_max_diff_px: 1
  pre_filter_cap: 63
  uniqueness_ratio_pct: 10
  speckle_window_size_px: 100  # the speckle filter drops the matches of the textureless ground
  speckle_range_px: 2
  texture_threshold: 10  # BM only
  downscale: 1  # 2 halves the disparity resolution: cone depth worse (sweep_*_half)
  row_begin_px: 0  # the horizon crop below raises it
  row_end_px: 0  # 0: to the last row
  min_depth_m: 0.3
  max_depth_m: 20.0  # the ZED2i's range
  threads: 1  # OpenCV threads while matching (0: OpenCV's own setting)

# Rows more than margin_deg above the flat ground's horizon are not matched: for a camera above
# the cones (1.2 m) they hold sky, or nothing nearer than max_depth_m that a cone could be.
horizon_crop:
  enabled: true
  margin_deg: 8.0  # the car's pitch under braking is a few degrees

# The matcher's pixel sizes above are for a camera of this focal length (640 x 360 at 110 deg);
# another (the ZED's VGA or HD mode) scales them by its focal length over this one, so the
# nearest depth (fx * baseline / num_disparities), the block's size on a cone and the speckle
# filter's area stay. 0: the sizes as they are.
focal_scaling:
  reference_focal_px: 224.07

cone_depth:
  box_pixel_offset_px: 0.5  # boxes have pixel i on [i, i + 1); the intrinsics put it at i
  # the stereo sample: this part of the box (fractions of width and height from the top left)
  sample_x_fraction: [0.3, 0.7]
  sample_y_fraction: [0.35, 0.9]
  sample_percentile: 50.0  # 30 and 40 were worse (they pick the ground's matches in front)
  min_valid_pixels: 3
  window_frames: 5  # temporal smoothing: 3 and 10 were no better
  window_max_age_s: 1.0
  association_gate_m: 0.6  # boxes to cones without track ids, in odom
  association_gate_per_m: 0.08
  track_max_age_s: 1.0
  # final: inverse_variance (each estimate by its error model below, the position estimate
  # smoothed over the window too) or paper (the weights below)
  combine: inverse_variance
  smooth_position: true  # inverse_variance: the position estimate over the window too
  # error models, sigma(z) = hypot(floor, z^2 * sigma_px / (f * lever)), the lever the baseline
  # (stereo), the camera's height (position) or the cone's (box size); sigma_px and the floor as
  # python -m fsai.bench stereo measures them on the shipped detector's boxes (its
  # cone_*_sigma_px_detector and _sigma_floor_m_detector keys; the segmentation's exact boxes
  # give the position 0.35 px and 0.024 m)
  stereo_sigma_px: 0.14
  stereo_sigma_floor_m: 0.04
  position_sigma_px: 0.40
  position_sigma_floor_m: 0.037
  box_size_sigma_px: 0.29
  box_size_sigma_floor_m: 0.15
  # combine: paper: final = weighted mean of the estimates there are (0.5 smoothed + 0.5 position)
  weight_smoothed: 0.5
  weight_position: 0.5
  weight_box_size: 0.0
  # without a smoothed stereo depth (most cones beyond 10 m for BM): the position alone; the
  # box size is 3 to 4 times worse than the position in every band (the bench's box_size keys)
  fallback_weight_position: 1.0
  fallback_weight_box_size: 0.0
  min_depth_m: 0.5
  max_depth_m: 20.0
  ground_z_m: 0.0
  small_cone_ground_to_axis_m: 0.15
  large_cone_ground_to_axis_m: 0.185
  small_cone_surface_to_axis_m: 0.06
  large_cone_surface_to_axis_m: 0.075
  range_sigma_m: 0.05
  range_sigma_per_m2: 0.004
  lateral_sigma_m: 0.03
  lateral_sigma_px: 1.0
