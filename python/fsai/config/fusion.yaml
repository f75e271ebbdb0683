# LiDAR-camera fusion (fsai.fusion): the C++ config of cpp/fusion/fusion_config.hpp. Every value
# here is also the C++ default; a test keeps the two equal. Distances in m, pixels in px.

association:  # each LiDAR cone to at most one camera cone (Hungarian), within the gates
  box_margin_px: 4.0  # added to each half of a box before the offset is normalised
  box_gate: 1.6  # normalised offset of the projected LiDAR cone from the box centre (1: its edge)
  depth_sigma_m: 0.3  # depth agreement: sigma = a + b * LiDAR depth
  depth_sigma_per_m: 0.06
  depth_gate_sigma: 3.0  # |LiDAR depth - camera depth| / sigma above this: no match
  weight_pixel: 1.0  # cost = w_px e^2 + w_depth (dz / sigma)^2 + w_conf (1 - c_lidar c_camera)
  weight_depth: 0.5
  weight_confidence: 0.5
  small_cone_centre_m: 0.16  # the height of a small / large cone's projected point
  large_cone_centre_m: 0.25
  # an unmatched box is a second box on a matched cone (the detector's NMS is per class) when
  # it overlaps a matched box this much or lies this close to a LiDAR cone: dropped
  duplicate_iou: 0.5
  duplicate_radius_m: 0.5
  # FS rules: the only large cones are orange; a cone the LiDAR sizes as large is large orange
  # (the detector confuses large orange with yellow)
  large_cones_are_orange: true

weights:  # P = (P_cam w_cam + P_lidar w_lidar) / (w_cam + w_lidar), the covariance likewise
  lidar_weight: 1.0  # w_lidar = lidar_weight c_lidar / (1 + (r / lidar_range_m)^2)
  lidar_range_m: 40.0
  # w_cam = camera_weight c_cam light / (1 + (r / camera_range_m)^2): the camera's position error
  # is 5-30 times the LiDAR's (python -m fsai.bench fusion), so it weighs little
  camera_weight: 0.05
  camera_range_m: 4.0
  # light = clamp((brightness - dark) / (bright - dark), min_light, 1), brightness = the image's
  # mean luma (0..1) measured from the image itself
  dark_brightness: 0.05
  bright_brightness: 0.30
  min_light: 0.15
  lidar_only_confidence: 0.8  # a LiDAR cone in the camera's view that no box matched
  camera_only_confidence: 0.5  # a box that no LiDAR cone matched

depth_correction:  # the camera's depth bias, LiDAR depth / camera depth of matched pairs, online
  # off: the simulator's camera has no scale error to learn, and with it on no fused F1 band
  # of python -m fsai.bench fusion was higher (it learnt 0.997); for a real camera's drift
  enabled: false
  gain: 0.05  # per pair, on the log of the ratio
  min_depth_m: 2.0  # pairs used: LiDAR depth within these; a camera depth beyond max_depth_m
  max_depth_m: 20.0  # is left as it is (the ratio was not learnt there)
  max_ratio: 1.3  # a pair further from 1 is an outlier; also the correction's clamp

colour:  # per-track colour votes (LiDAR track ids)
  vote_range_m: 6.0  # a vote's weight = c_cam light / (1 + (r / vote_range_m)^2)
  max_votes: 10.0  # the total is rescaled to this when it grows past it
  min_votes: 0.01  # a decided colour needs this much weight ...
  min_share: 0.6  # ... and this share of it
  max_tracks: 4096  # the longest-unseen tracks are forgotten beyond this
  # Colour hints: the detector's boxes scored below its camera-cone threshold (detector.yaml).
  # They only colour LiDAR cones no camera cone matched, within this normalised offset of the
  # box (1: its edge, with box_margin_px); a hint that matches no LiDAR cone is dropped. The
  # camera stage runs the detector down to hint_min_confidence for them.
  hint_min_confidence: 0.05
  hint_box_gate: 1.0


points:  # the scan's returns in the cone-height band, projected into the image
  # A box no LiDAR cone matched, with returns in it that agree with it, is placed at them: where
  # the 16 rings cross a cone too few times for the LiDAR detector (beyond 14 m on flat ground).
  enabled: true
  box_margin_px: 2.0  # added to each side of the box
  depth_gate_m: 1.0  # a camera cone: |return depth - its depth| < max(gate_m, fraction * depth)
  depth_gate_fraction: 0.15
  foot_gate_px: 2.5  # a hint (no depth): the return's ground point within max(px, fraction *
  foot_gate_box_fraction: 0.25  # box height) rows of the box's bottom edge; a new cone
  cluster_radius_m: 0.3  # the returns this near their median give the position
  sigma_m: 0.1  # its standard deviation, each axis
  confidence: 0.8  # the box's confidence times this
