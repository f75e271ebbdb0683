# The camera detector's training images (fsai.training.dataset_config.DatasetConfig): left-camera
# renders of random and built-in tracks, with YOLO boxes from the renderer's segmentation mask.
# Every value here is also the dataclass default; unknown keys are errors.

images: 2500  # train + val + test, split by split_fractions
unseen_images: 300  # the held-out split: unseen_tracks under unseen_lighting only
hard_images: 0  # the randomised held-out split: unseen_tracks, hard_lighting (all four)
split_fractions: [0.8, 0.1, 0.1]  # train, val, test (the seed paper's split)
images_per_world: 8  # car poses rendered per built world (track + distractors + ground)
png_compress_level: 1  # 0..9: 1 writes a 640 x 360 image in ~25 ms, 6 in ~70 ms (5 % smaller)

labels:  # which visible cones become YOLO boxes (all of them are listed in meta.json)
  min_box_height_px: 6.0  # a small cone is 6 px tall at ~12 m, a large one at ~19 m
  min_box_width_px: 3.0
  min_visible_pixels: 12
  # visible pixels / pixels of the cone's whole silhouette inside the image (occlusion only;
  # a cone cut by the image border keeps its box)
  min_visible_fraction: 0.3

scenes:
  # where a train/val/test world's track comes from; the rest are train_tracks
  random_track_probability: 0.6
  acceleration_probability: 0.07  # the generators' acceleration and skidpad layouts
  skidpad_probability: 0.07
  random_track_length_range_m: [150.0, 450.0]
  # built-in tracks: training uses train_tracks; unseen uses unseen_tracks, never trained on
  train_tracks: [eufs_acceleration, eufs_b_shape, eufs_bm_long_straight, eufs_fsds_training,
                 eufs_hairpin, eufs_peanut, eufs_qr_nov_2022, eufs_rand, eufs_skidpad,
                 eufs_small_oval, eufs_small_track]
  unseen_tracks: [fssim_acceleration, fssim_fsg, fssim_fsi, fssim_skidpad, fssim_thin]
  train_lighting: [noon, low_sun, dusk]  # presets of sensors.yaml, jittered per image
  unseen_lighting: [overcast]
  hard_lighting: [noon, low_sun, dusk, overcast]
  # distractors, per world: grey cones of unknown colour (class 4) and loose small orange cones
  # (grey cones are 9 % of the boxes of seed 7's 4000 images with these ranges, orange 8 %)
  unknown_cones_range: [4.0, 20.0]  # uniform count, rounded down
  orange_cones_range: [0.0, 10.0]
  distractor_distance_range_m: [1.0, 6.0]  # from a random track cone, in a random direction
  distractor_clearance_m: 1.0  # from every other cone
  fallen_cone_probability: 0.02  # per cone: knocked over, then settled by the physics
  fallen_tilt_range_deg: [75.0, 95.0]  # its tilt when dropped (deg from upright)
  settle_time_s: 1.0  # physics time that fallen cones get to come to rest
  ground_grey_range: [0.24, 0.44]  # asphalt shade (linear RGB, all three channels)

poses:  # the car along the track's centre path
  lateral_offset_std_m: 0.6
  lateral_offset_max_m: 1.8
  heading_offset_std_deg: 10.0
  reverse_probability: 0.1  # facing back along the track
  random_pose_probability: 0.08  # anywhere in the track's bounding box, any heading
  boundary_pair_max_m: 8.0  # centre path: a left cone's nearest right cone, if this close
  # the camera's mount jittered per image (the car's pitch and roll on its springs)
  camera_height_jitter_m: 0.04
  camera_pitch_jitter_deg: 1.5
  camera_roll_jitter_deg: 1.0

lighting:  # per image, around the chosen preset
  sun_azimuth_random: true  # any sun azimuth (uniform), else the preset's
  sun_elevation_jitter_deg: 8.0  # uniform +-, clipped to 1..85 deg
  ambient_scale_range: [0.85, 1.15]
  diffuse_scale_range: [0.8, 1.2]
  exposure_scale_range: [0.8, 1.25]
  contrast_scale_range: [0.9, 1.1]
  gamma_scale_range: [0.92, 1.08]
  noise_scale_range: [0.5, 1.6]
  glare_scale_range: [0.0, 1.5]
  visibility_scale_range: [0.6, 1.6]

randomisation:  # domain randomisation (fsai.training.randomisation): worlds and images
  probability: 0.5  # of a train, val or test world being randomised; hard: always; unseen: never
  ground_tint_range: [0.85, 1.15]  # per channel, on the asphalt grey
  cone_wear_range: [0.0, 0.35]  # a colour's body mixed towards dirt, per world
  stripe_wear_range: [0.0, 0.4]
  marks_range: [0.0, 14.0]  # painted lines and tar patches on the ground, per world
  grass_patches_range: [0.0, 6.0]  # grass and gravel beyond the track
  people_range: [0.0, 4.0]
  barriers_range: [0.0, 6.0]
  cars_range: [0.0, 2.0]
  object_distance_range_m: [2.5, 14.0]  # from a random track cone
  object_clearance_m: 1.5  # from every cone
  sky_jitter: 0.15  # each sky and haze channel scaled by 1 +- this
  white_balance_range: [0.85, 1.15]  # per channel gain
  vignetting_range: [0.0, 0.4]  # brightness lost at the corners
  distortion_k1_range: [-0.06, 0.03]  # residual radial distortion after rectification
  motion_blur_probability: 0.3
  motion_blur_max_px: 7.0
  noise_std_range: [0.0, 0.03]  # of full scale, added
  jpeg_probability: 0.5
  jpeg_quality_range: [35.0, 95.0]
