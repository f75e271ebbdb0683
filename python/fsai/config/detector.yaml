# The camera cone detector (fsai.perception.detector.DetectorConfig): a YOLOv8 ONNX model run by
# ONNX Runtime. Any model ultralytics exports for these five classes drops in unchanged.

inference:
  model: models/cones_yolov8.onnx  # relative paths are taken from python/fsai/perception
  # the network's input (px) when the model's input axes are dynamic; a static model's own shape
  # (or its ultralytics 'imgsz' metadata) wins. 960 x 320 holds the crop below at 1.5 times
  input_height_px: 320
  input_width_px: 960
  pad_grey: 114  # letterbox padding, as ultralytics trains with (0..255)
  # The image's rows above this fraction of its height are not searched (0: the whole image).
  # No cone reaches above the horizon: the camera (sensors.yaml) is 1.2 m up and level, higher
  # than any cone, so on flat ground a cone's top lies below row 179 of 360 (no labelled box of
  # the training renders starts higher). 0.4167 keeps rows 150-359: 29 rows (7 deg) of margin
  # for pitch and slopes. The shipped model's 960 x 320 input holds those 210 rows at 1.5 times
  # their size, at 1.2 times the cost of the whole image at 640 x 384 (measured, same run).
  roi_top_fraction: 0.4167
  confidence_threshold: 0.25  # a box's best class score must exceed this (0..1)
  iou_threshold: 0.6  # class-aware NMS: a box overlapping a better one of its class this much goes
  max_candidates: 30000  # boxes past the threshold kept for NMS, best first (ultralytics' max_nms)
  max_detections: 300  # boxes returned at most, best first
  # ONNX Runtime on the CPU (0 = every core). Whole detect() on 640 x 360, this 2-core machine:
  # the shipped model (960 x 320) 21.5 ms median on 2 spinning threads, 30.7 ms on 1 (the same
  # network on the whole image at 640 x 384: 19.8 and 23.8 ms). Spinning threads lose badly to
  # other busy processes (68 ms against 28 ms on 1 thread at a load of 3, 640 x 384): set 1
  # where the CPU is shared.
  intra_op_threads: 2
  allow_spinning: true
  # Where the network runs, in order of preference: ONNX Runtime's provider names or cpu, cuda,
  # tensorrt, openvino. A provider this ONNX Runtime lacks (the CPU wheel has only the CPU; the
  # Jetson's, from NVIDIA's Jetson Zoo, has TensorRT and CUDA), or one that cannot start, is
  # passed over with a warning saying what runs instead; the CPU is always the last resort.
  # On the Jetson: [tensorrt, cuda, cpu].
  execution_providers: [cpu]
  gpu:  # the CUDA and TensorRT providers' options
    device_id: 0
    tensorrt_fp16: true
    tensorrt_engine_cache: build/tensorrt  # the engine TensorRT builds on its first start; '': none
  # class id -> name, the issue's order (as the seed paper's detector and the FSOCO-trained models)
  class_names: [orange, yellow, blue, large_orange, unknown]

evaluation:  # python -m fsai.bench detector
  confidence_threshold: 0.001  # boxes scored for the AP curves (ultralytics' and COCO's val)
  match_iou: 0.5  # a detection and a true box are one cone at this IoU (mAP50, class accuracy)
  latency_images: 20  # images timed, each `latency_repeat` times after one warm-up call
  latency_repeat: 5
  range_band_edges_m: [0.0, 10.0, 20.0, 30.0, 60.0]  # recall by the cone's range from the camera
  # with no --data: a small data set rendered for the run (python -m fsai.training.dataset,
  # its own seed), every seen-kind image in the test split (~12 images/s on one core)
  render_test_images: 60
  render_unseen_images: 60
  render_hard_images: 60  # domain-randomised, every lighting (fsai.training.randomisation)
