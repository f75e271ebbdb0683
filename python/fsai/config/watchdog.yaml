# The stack's watchdog (fsai.mission.watchdog.WatchdogConfig): a fault brakes the car to rest and
# says why. Times in s, speeds in m/s.
imu_stale_s: 0.5  # no IMU sample for this long
lidar_stale_s: 0.5
wheels_stale_s: 0.5
gnss_stale_s: 1.0
camera_stale_s: 0.5  # no stereo pair for this long (with the camera)
# A MEMS IMU's noise never repeats all six values for long: this many samples in a row, each
# bit-identical to the one before, while the wheels turn (above moving_mps), mean the IMU is
# frozen (its samples still arrive: not stale). 10: 0.1 s at 100 Hz.
imu_frozen_samples: 10
no_path_s: 0.5  # driving without a fresh path for longer
estimator_start_s: 2.0  # the EKF must have started (a good GNSS fix) by then
stuck_s: 5.0  # meant to drive but at rest this long: the car is stuck
moving_mps: 0.3  # below this the car is at rest
wants_to_move_mps: 1.0  # a target speed above this means the car should move
# The steering actuator follows its request at 60 deg/s (vehicle.yaml) and pure pursuit asks for
# no faster: a measured angle this far (rad, 5 deg) from the request for this long is a fault.
steering_error_rad: 0.087
steering_error_s: 0.5
# The pose must move continuously: a step beyond what the car's speed covers in a cycle, by this
# much (m) and by this many of the estimate's own position sigmas, means the estimator jumped (it
# took the GNSS again after rejecting a jump of its fixes): every cone tracked in odom is then
# wrong. While the estimate converges its sigma is large (a standard GNSS moves it a metre).
pose_jump_m: 1.0
pose_jump_sigmas: 5.0
