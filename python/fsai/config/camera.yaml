# The camera stage (fsai.perception.camera.CameraStageConfig): what runs on each stereo pair. The
# detector's settings are detector.yaml's, the matcher's and the per-cone depth's stereo.yaml's.
# With the stereo matcher's depth in the per-cone depth (false: the box's ground position and its
# size only, half the stage's time).
use_stereo: true
# The fusion's colour hints (the detector's boxes at 0.05-0.25) in the loop. Off: with them
# fssim_thin's trackdrive hit its right hairpin's exit cone (lap 1 passed it at 3 cm, the
# hairpin arc planned on the extra colours), though the fusion's colours are better with them
# (python -m fsai.bench fusion: 0.985 against 0.949 within 15 m).
colour_hints: false
# Driving with the camera alone (--sensors camera): the camera's cones tracked in odom
# (fsai.perception.camera_tracking). A cone unseen in view this many frames in a row is dropped;
# out of view (beyond max_range_m, or at the image's sides) it is kept.
tracking:
  gate_sigma: 3.0  # association: Mahalanobis distance with both covariances
  min_gate_m: 0.3  # never tighter than this
  window: 6  # confirmed once seen in confirm_hits of the last window frames
  confirm_hits: 3
  max_misses: 4
  max_unseen_frames: 300
  max_range_m: 20.0  # the camera's reliable range (the per-cone depth's: python -m fsai.bench stereo)
  view_margin_rad: 0.05  # the image's sides, where a cone's box is cut
  process_sigma_m: 0.02  # per frame: cones get pushed
