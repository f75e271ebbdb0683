# Cone SLAM (fsai.slam): every value here is also the dataclass default in
# python/fsai/slam/config.py; a test keeps the two equal. Distances in m, angles in rad, times in s.

observation:  # one LiDAR cone's noise in base_link: sigma = base + per_m * range
  sigma_radial_m: 0.01
  sigma_radial_per_m: 0.001
  sigma_tangential_m: 0.01
  sigma_tangential_per_m: 0.0005
  min_range_m: 0.5  # cones nearer or farther are dropped
  max_range_m: 40.0
  # a scale on these covariances follows the matched cones' median chi-squared (1.386 when the
  # noise is right), up to this factor (1.0: off), with this gain per scan on its logarithm
  adaptive_scale_max: 25.0
  adaptive_gain: 0.1

motion:  # the odometry's (EKF's) wander between scans: sigma^2 = a^2 dt + (b d)^2
  sigma_xy_m_per_sqrt_s: 0.15
  sigma_xy_per_m: 0.01
  sigma_yaw_rad_per_sqrt_s: 0.006
  sigma_yaw_rad_per_m: 0.001
  max_dt_s: 1.0  # a longer gap between scans counts as this long
  initial_sigma_xy_m: 0.001  # the first scan defines the map (map = odom there)
  initial_sigma_yaw_rad: 0.0001

association:
  method: optimal  # optimal (one-to-one, ambiguity and joint checks) or nearest (baseline)
  gate_chi2: 9.21  # Mahalanobis gate, chi-squared 2 dof 99 %
  candidates: 4  # nearest landmarks examined per cone (KD-tree) ...
  search_radius_m: 2.0  # ... within this distance
  ambiguity_margin_chi2: 4.0  # a second gated landmark this close in cost: ambiguous, left out
  new_landmark_clearance_m: 0.5  # an unmatched cone starts a landmark only this far from all

pose:  # the car's pose in the map per scan: robust Gauss-Newton, the odometry as prior
  iterations: 3
  huber_k: 2.0  # sigmas
  min_matches: 2  # fewer: the odometry alone carries the pose
  min_landmark_observations: 3  # landmarks seen fewer times do not pull the pose
  # an odometry jump: more cones near a landmark unmatched than matched (and at least
  # recover_min_matches): the scan is registered to the map over this reach, then associated
  recover_search_radius_m: 1.5
  recover_inlier_radius_m: 0.2
  recover_min_matches: 4

mapping:
  confirm_observations: 3  # a tentative landmark seen this often is confirmed
  tentative_timeout_s: 1.0  # a tentative one not seen for this long is removed (spurious)
  landmark_sigma_floor_m: 0.005  # added to every landmark's variance (per axis, squared)
  merge_radius_m: 0.3  # after the loop closure, landmarks this close become one

loop_closure:  # lap 1's end: back near the first pose, the first landmarks seen again
  enabled: true
  min_distance_m: 50.0  # travelled before a loop may close
  radius_m: 6.0  # the car this near its first pose in the map ...
  heading_tolerance_rad: 1.2  # ... and heading this near its first heading
  old_gap_m: 30.0  # a landmark unseen for this much travel counts as old
  search_radius_m: 1.0  # the loop search's reach (the largest drift it can undo)
  inlier_radius_m: 0.2
  min_matches: 4  # old landmarks seen again for a loop closure
  freeze: true  # freeze the map at the loop closure: localisation only after lap 1

smoother:  # the batch least squares over lap 1 at the loop closure
  iterations: 8
  huber_k: 2.0
  max_range_m: 25.0  # farther cones left out (their centres lie ~3 cm short beyond 30 m)
  step_tolerance: 1.0e-04  # stop when no unknown moves more than this (m, rad)
  odom_prior_sigma_m: 0.0  # each pose to the odometry's (0: off, the first pose fixed)
  odom_prior_sigma_yaw_rad: 0.05
