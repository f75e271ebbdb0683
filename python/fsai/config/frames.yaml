# The transform tree (fsai.frames): static extrinsics, each a child frame with its parent and
# the child's pose in the parent (xyz in m; roll, pitch, yaw in deg, fixed axes as in ROS).
# lidar_link comes from lidar.yaml's mount, so that it is stated once. The EKF takes the
# imu_link and gnss_link mounts from here; a test keeps them equal to the C++ defaults.
buffer_s: 10.0  # how long dynamic transforms are kept for lookups
static:
  imu_link:  # PCAN-GPS module
    parent: base_link
    xyz_m: [0.6, 0.0, 0.3]
    rpy_deg: [0.0, 0.0, 0.0]
  gnss_link:  # the GNSS antenna
    parent: base_link
    xyz_m: [0.4, 0.0, 1.0]
    rpy_deg: [0.0, 0.0, 0.0]
