# The simulated world and its sensors (fsai.sim.sensor_config). Every value here is also the
# default of the dataclass of the same name; unknown keys are errors. The sensors' mounts and the
# car's body outline are in frames.yaml (stated once, for the stack and the simulator alike).

world:
  time_step_s: 0.004166666666666667  # 1/240 s, pybullet's default and stable for 0.7 kg cones
  gravity_mps2: 9.81
  ground_half_size_m: 500.0  # a flat static box whose top is z = 0
  ground_friction: 0.8  # dry asphalt against rubber
  ground_rgb: [0.33, 0.33, 0.34]
  # Cone masses: the figures this project's brief gives for the FS small (228 x 228 x 325 mm)
  # and large (285 x 285 x 505 mm) cones; no public datasheet was found to confirm them:
  # check against the supplier's sheet before relying on knock-over dynamics.
  small_cone_mass_kg: 0.7
  large_cone_mass_kg: 1.5
  cone_com_height_fraction: 0.25  # hollow body on a heavy base plate: low centre of mass
  cone_lateral_friction: 0.6
  cone_rolling_friction: 0.001
  cone_restitution: 0.05
  cone_mesh_segments: 24  # sides of the body's polygon: <= 0.9 mm off the true circle
  cone_texture_rows: 128  # vertical resolution of the stripe texture
  colours:  # linear RGB 0..1; FS rules: blue/white, yellow/black, orange/white stripes
    blue: {body_rgb: [0.05, 0.20, 0.75], stripe_rgb: [0.95, 0.95, 0.95]}
    yellow: {body_rgb: [0.95, 0.80, 0.05], stripe_rgb: [0.05, 0.05, 0.05]}
    orange: {body_rgb: [0.95, 0.40, 0.05], stripe_rgb: [0.95, 0.95, 0.95]}
    big_orange: {body_rgb: [0.95, 0.40, 0.05], stripe_rgb: [0.95, 0.95, 0.95]}
    unknown: {body_rgb: [0.50, 0.50, 0.50], stripe_rgb: [0.80, 0.80, 0.80]}
  car:  # the car's body: one box (its outline in frames.yaml), driven kinematically, pushes cones
    mass_kg: 300.0  # heavy against a cone, so contacts push cones and barely move the car
    rgb: [0.15, 0.15, 0.18]
    # the box stands for the whole car's volume (LiDAR returns, cone contacts); drawn, it
    # would fill the camera's lowest rows where the real, narrow nose does not: hidden
    visible: false

lidar:  # Robosense Helios 16P; its mount is in frames.yaml
  rate_hz: 10.0
  # The range model shared with the analytic ray caster (synthetic_lidar.LidarModel); its rings
  # (16 over -15..+15 deg, 0.2 deg azimuth steps: 28,800 rays a scan) are lidar.yaml's
  # detector.sensor, one description of the sensor for the simulator and the detector.
  model:
    min_range_m: 0.2
    max_range_m: 150.0
    range_noise_std_m: 0.02  # Helios 16P datasheet: +-2 cm typical
    dropout_prob: 0.005  # per ray, a return lost (dark or specular surfaces, rain)
  bound_margin_m: 0.05  # fast scan: padding of each body's bounding sphere
  ray_batch_max: 16000  # pybullet's rayTestBatch limit per call
  ray_threads: 0  # rayTestBatch threads: 0 lets Bullet use every core
  intensity:  # uniform ranges, 0..1
    ground: [0.05, 0.15]
    car: [0.2, 0.4]
    cone: [0.25, 0.35]
    stripe: [0.7, 0.9]  # the stripes are retro-reflective
    other: [0.2, 0.4]

camera:  # Stereolabs ZED2i; camera_left's mount is in frames.yaml
  rate_hz: 15.0
  baseline_m: 0.12
  # a ZED video mode sets each eye's size (VGA 672 x 376 at 15, 30, 60 or 100 fps; HD 1280 x 720
  # at 15, 30 or 60; FHD; 2K), rate_hz one of its rates; '': width_px x height_px (640 x 360: the
  # detector's training renders). The stereo matcher's pixel sizes follow the focal length
  # (stereo.yaml, focal_scaling).
  mode: ""
  width_px: 640
  height_px: 360
  hfov_deg: 110.0  # ZED2i: 110 deg (H) x 70 deg (V) at 16:9; square pixels give 77 deg (V)
  near_m: 0.1
  far_m: 100.0
  shadows: false  # TinyRenderer shadows cost a second render pass
  noise_field_pad_px: 64  # sensor noise: random windows of one (H + pad, W + pad) field
  # render camera_right in a persistent second process (its own pybullet world, the cones
  # mirrored before each frame) while this one renders camera_left: false renders both here
  parallel_right_eye: true

lighting:  # presets, chosen per run; sun direction in the track frame
  noon:
    sun_azimuth_deg: 0.0
    sun_elevation_deg: 60.0
    ambient: 0.6
    diffuse: 0.4
    specular: 0.05
    exposure: 1.0
    contrast: 1.0
    gamma: 1.0
    noise_std: 0.01
    glare_strength: 0.0
    glare_width_deg: 20.0
    visibility_m: 10000.0
    haze_rgb: [0.8, 0.8, 0.82]
    sky_top_rgb: [0.35, 0.55, 0.9]
    sky_horizon_rgb: [0.75, 0.85, 0.95]
  low_sun:
    sun_azimuth_deg: 20.0
    sun_elevation_deg: 8.0
    ambient: 0.45
    diffuse: 0.55
    specular: 0.05
    exposure: 0.8
    contrast: 0.85
    gamma: 1.1
    noise_std: 0.015
    glare_strength: 0.5
    glare_width_deg: 15.0
    visibility_m: 400.0
    haze_rgb: [0.9, 0.8, 0.65]
    sky_top_rgb: [0.45, 0.55, 0.75]
    sky_horizon_rgb: [0.95, 0.8, 0.6]
  dusk:
    sun_azimuth_deg: 180.0
    sun_elevation_deg: 2.0
    ambient: 0.35
    diffuse: 0.2
    specular: 0.05
    exposure: 0.45
    contrast: 0.8
    gamma: 1.2
    noise_std: 0.04
    glare_strength: 0.0
    glare_width_deg: 20.0
    visibility_m: 150.0
    haze_rgb: [0.3, 0.3, 0.38]
    sky_top_rgb: [0.1, 0.12, 0.25]
    sky_horizon_rgb: [0.4, 0.3, 0.35]
  # grey sky, no sun to see: soft light from above, no glare, mild haze. The detector's
  # training never uses it, so its held-out "unseen" images test a lighting it never saw.
  overcast:
    sun_azimuth_deg: 90.0
    sun_elevation_deg: 75.0
    ambient: 0.75
    diffuse: 0.15
    specular: 0.0
    exposure: 0.9
    contrast: 0.85
    gamma: 1.0
    noise_std: 0.02
    glare_strength: 0.0
    glare_width_deg: 20.0
    visibility_m: 250.0
    haze_rgb: [0.72, 0.73, 0.75]
    sky_top_rgb: [0.62, 0.64, 0.68]
    sky_horizon_rgb: [0.78, 0.79, 0.8]

# IMU, GNSS and wheel speeds: rates, noise, latency (the sensor's stamp to its delivery),
# dropouts. Mounts: frames.yaml.
imu:  # PEAK PCAN-GPS module (its MEMS IMU)
  rate_hz: 100.0
  accel_sigma_mps2: 0.05  # white noise per sample
  gyro_sigma_rad_s: 0.002
  accel_bias_mps2: [0.05, -0.03, 0.0]
  gyro_bias_rad_s: [0.0, 0.0, 0.003]
  gyro_bias_walk_rad_s_rts: 2.0e-5
  latency_s: 0.0
  dropout_probability: 0.0
gnss:  # presets, chosen per run (fsai.run --gnss)
  rtk:  # RTK fix: 2 cm
    rate_hz: 10.0
    sigma_m: 0.02
    vertical_sigma_m: 0.04
    speed_sigma_mps: 0.05
    course_sigma_deg: 0.5
    latency_s: 0.05
    dropout_probability: 0.0
  standard:  # the PCAN-GPS's own receiver: 1.5 m
    rate_hz: 10.0
    sigma_m: 1.5
    vertical_sigma_m: 3.0
    speed_sigma_mps: 0.1
    course_sigma_deg: 1.0
    latency_s: 0.05
    dropout_probability: 0.0
wheels:  # VCU2AI_Speeds (integer rpm) and VCU2AI_Steer (0.1 deg)
  rate_hz: 50.0
  rpm_sigma_fraction: 0.005
  steering_sigma_deg: 0.1
  rpm_step: 1.0
  steering_step_deg: 0.1
  latency_s: 0.01
  dropout_probability: 0.0
