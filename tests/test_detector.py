"""The camera cone detector: decode, NMS, letterbox mapping, configuration and bad input.

The models here are constant ONNX graphs (tests/onnx_models.py): the raw output is known, so
every step after the network can be checked exactly.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from fsai.config import ConfigError
from fsai.perception import onnx_session
from fsai.perception.camera import detect_with_hints
from fsai.perception.detector import (
    DETECTION_DTYPE,
    ConeDetector,
    DetectorConfig,
    DetectorModelError,
    GpuOptions,
    Letterbox,
    boxes_xyxy,
    decode,
    letterbox_blob,
    load_detector_settings,
    nms,
)
from fsai.perception.onnx_session import provider_names, provider_options, usable_providers
from onnx_models import constant_model, yolo_rows

# the constant models' boxes below are placed for the whole image in a 640 x 384 input
CONFIG = dataclasses.replace(DetectorConfig(), intra_op_threads=1, roi_top_fraction=0.0)
IMAGE = np.zeros((360, 640, 3), dtype=np.uint8)


def _detector(tmp_path: Path, output: np.ndarray, **kwargs) -> ConeDetector:
    path = constant_model(tmp_path / "m.onnx", output, **kwargs)
    return ConeDetector(CONFIG, model_path=path)


# -- decode ---------------------------------------------------------------------------------


def test_decode_gives_corners_scores_and_classes_best_first() -> None:
    raw = yolo_rows(
        [(100, 50, 20, 10), (300, 200, 40, 80), (10, 10, 4, 4)], [2, 1, 0], [0.6, 0.9, 0.2],
        pad_to=50, other_score=0.1,
    )  # fmt: skip
    boxes, scores, classes = decode(raw, 5, 0.25, 1000)
    np.testing.assert_allclose(boxes, [[280, 160, 320, 240], [90, 45, 110, 55]])
    np.testing.assert_allclose(scores, [0.9, 0.6], rtol=1e-6)
    np.testing.assert_array_equal(classes, [1, 2])


def test_decode_threshold_is_strict_and_candidates_are_capped() -> None:
    raw = yolo_rows([(50, 50, 10, 10)] * 4, [0, 1, 2, 3], [0.5, 0.7, 0.25, 0.9])
    _, _, classes = decode(raw, 5, 0.25, 1000)
    np.testing.assert_array_equal(classes, [3, 1, 0])  # 0.25 is not above 0.25
    _, _, classes = decode(raw, 5, 0.25, 2)
    np.testing.assert_array_equal(classes, [3, 1])
    assert decode(raw, 5, 0.95, 10)[0].shape == (0, 4)


def test_decode_reads_the_transposed_layout_alike() -> None:
    raw = yolo_rows([(100, 50, 20, 10), (300, 200, 40, 80)], [2, 4], [0.6, 0.9], pad_to=12)
    a = decode(raw, 5, 0.25, 100)
    b = decode(np.ascontiguousarray(raw.transpose(0, 2, 1)), 5, 0.25, 100)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def _with_non_finite() -> np.ndarray:
    """A good box (class 1, 0.9) and four that NaN or inf spoil, each scored above it."""
    raw = yolo_rows(
        [(320, 192, 100, 50), (100, 100, 20, 20), (200, 100, 20, 20), (300, 300, 20, 20),
         (500, 100, 20, 20)],
        [1, 2, 0, 2, 3], [0.9, 0.95, 0.95, 0.95, np.inf], pad_to=20,
    )  # fmt: skip
    raw[0, 0, 1] = np.nan  # cx
    raw[0, 3, 2] = np.inf  # h
    raw[0, 4 + 4, 3] = np.nan  # another class's score
    return raw


def test_decode_drops_non_finite_boxes_and_scores() -> None:
    counts: dict[str, int] = {}
    boxes, scores, classes = decode(_with_non_finite(), 5, 0.25, 1000, counts)
    np.testing.assert_allclose(boxes, [[270, 167, 370, 217]])
    np.testing.assert_allclose(scores, [0.9], rtol=1e-6)
    np.testing.assert_array_equal(classes, [1])
    assert counts == {"non_finite": 4}
    decode(yolo_rows([(10, 10, 4, 4)], [0], [0.9]), 5, 0.25, 10, counts)
    assert counts == {"non_finite": 0}


def test_a_model_that_outputs_nan_gives_only_its_finite_boxes(tmp_path: Path) -> None:
    # before: the NaN and inf boxes came out of detect() as detections
    det = _detector(tmp_path, _with_non_finite())
    with pytest.warns(RuntimeWarning, match=r"m\.onnx: the model output 4 candidate boxes"):
        dets = det.detect(IMAGE)
    assert len(dets) == 1 and int(dets["class_id"][0]) == 1
    assert np.isfinite(boxes_xyxy(dets)).all() and np.isfinite(dets["confidence"]).all()
    np.testing.assert_allclose(boxes_xyxy(dets), [[270, 155, 370, 205]])
    assert det.stats["non_finite"] == 4 and det.non_finite_total == 4
    dets = det.detect(IMAGE)  # counted again, warned once
    assert len(dets) == 1 and det.non_finite_total == 8
    all_nan = _detector(tmp_path, np.full((1, 9, 50), np.nan, dtype=np.float32))
    with pytest.warns(RuntimeWarning):
        assert len(all_nan.detect(IMAGE)) == 0
    assert all_nan.stats["non_finite"] == 50


def test_decode_refuses_an_output_of_another_class_count() -> None:
    with pytest.raises(ValueError, match="4 \\+ 5 = 9"):
        decode(np.zeros((1, 84, 8400), dtype=np.float32), 5, 0.25, 100)
    with pytest.raises(ValueError, match="must be"):
        decode(np.zeros((9, 100), dtype=np.float32), 5, 0.25, 100)


# -- NMS ------------------------------------------------------------------------------------


def test_nms_suppresses_overlaps_of_one_class_only() -> None:
    boxes = np.array(
        [[0, 0, 10, 10], [1, 0, 11, 10], [0, 0, 10, 10], [20, 20, 30, 30], [0, 1, 10, 11]],
        dtype=np.float32,
    )
    scores = np.array([0.9, 0.8, 0.7, 0.6, 0.95], dtype=np.float32)
    classes = np.array([0, 0, 1, 0, 2], dtype=np.int32)
    keep = nms(boxes, scores, classes, 0.5, 300)
    # box 1 overlaps box 0 (IoU 9/11) in class 0; boxes 2 and 4 overlap 0 but are other classes
    np.testing.assert_array_equal(keep, [4, 0, 2, 3])
    assert list(nms(boxes, scores, classes, 0.85, 300)) == [4, 0, 1, 2, 3]  # 0.82 < 0.85
    assert list(nms(boxes, scores, classes, 0.5, 2)) == [4, 0]
    assert nms(boxes[:0], scores[:0], classes[:0], 0.5, 300).shape == (0,)


def _reference_nms(boxes, scores, classes, iou_threshold):
    """The plain greedy loop: best first, drop same-class boxes overlapping more than the bar."""
    order, keep = list(np.argsort(-scores, kind="stable")), []
    while order:
        i = order.pop(0)
        keep.append(i)
        x1, y1 = np.maximum(boxes[i, :2], boxes[order, :2]).T
        x2, y2 = np.minimum(boxes[i, 2:], boxes[order, 2:]).T
        inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
        area = np.prod(boxes[:, 2:] - boxes[:, :2], axis=1)
        iou = inter / (area[i] + area[order] - inter)
        order = [
            j
            for j, v in zip(order, iou, strict=True)
            if classes[j] != classes[i] or v <= iou_threshold
        ]
    return keep


def test_nms_equals_the_plain_greedy_loop() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 300, size=(400, 2))
    boxes = np.hstack([xy, xy + rng.uniform(5, 60, size=(400, 2))]).astype(np.float32)
    scores = rng.uniform(0.3, 1.0, size=400).astype(np.float32)
    classes = rng.integers(0, 5, size=400).astype(np.int32)
    keep = nms(boxes, scores, classes, 0.5, 1000)
    assert list(keep) == _reference_nms(boxes, scores, classes, 0.5)
    assert 100 < len(keep) < 400


# -- letterbox ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image_hw", "input_hw", "resized_hw", "top", "left"),
    [
        ((360, 640), (384, 640), (360, 640), 12, 0),
        ((360, 640), (640, 640), (360, 640), 140, 0),
        ((720, 1280), (384, 640), (360, 640), 12, 0),
        ((480, 640), (384, 640), (384, 512), 0, 64),
        ((101, 203), (640, 640), (318, 640), 161, 0),  # 161 = round(322 / 2 - 0.1)
    ],
)
def test_letterbox_fits_as_ultralytics_does(image_hw, input_hw, resized_hw, top, left) -> None:
    box = Letterbox.fit(image_hw, input_hw)
    assert (box.resized_hw, box.top, box.left) == (resized_hw, top, left)


def test_letterbox_blob_is_the_image_over_grey() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, size=(360, 640, 3), dtype=np.uint8)
    blob = letterbox_blob(image, Letterbox.fit((360, 640), (384, 640)), 114)
    assert blob.shape == (1, 3, 384, 640) and blob.dtype == np.float32
    np.testing.assert_allclose(blob[0, :, :12], 114 / 255, rtol=1e-6)
    np.testing.assert_allclose(blob[0, :, 372:], 114 / 255, rtol=1e-6)
    np.testing.assert_allclose(blob[0, :, 12:372].transpose(1, 2, 0), image / 255.0, rtol=1e-6)


def test_letterbox_leaves_out_the_rows_above_the_roi() -> None:
    # the shipped detector's view: rows 150-359 of 640 x 360, 1.5 times, into 960 x 320
    box = Letterbox.fit((360, 640), (320, 960), crop_top=150)
    assert (box.resized_hw, box.top, box.left, box.crop_top) == ((315, 960), 2, 0, 150)
    corners = np.array([[100.0, 150.0, 140.0, 210.0], [0.0, 300.0, 640.0, 360.0]])
    np.testing.assert_allclose(box.to_input(corners), [[150, 2, 210, 92], [0, 227, 960, 317]])
    np.testing.assert_allclose(box.to_image(box.to_input(corners)), corners, atol=1e-4)
    # a box reaching into the grey rows above, or past the input, ends at the crop's edge
    np.testing.assert_allclose(box.to_image(np.array([[150.0, -30.0, 210.0, 92.0]])),
                               [[100, 150, 140, 210]], atol=1e-4)  # fmt: skip
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, size=(360, 640, 3), dtype=np.uint8)
    image[:150] = 255  # the sky: never in the blob
    blob = letterbox_blob(image, box, 114)
    assert blob.shape == (1, 3, 320, 960)
    np.testing.assert_allclose(blob[0, :, :2], 114 / 255, rtol=1e-6)
    np.testing.assert_allclose(blob[0, :, 317:], 114 / 255, rtol=1e-6)
    resized = cv2.resize(image[150:], (960, 315), interpolation=cv2.INTER_LINEAR)
    np.testing.assert_allclose(blob[0, :, 2:317].transpose(1, 2, 0), resized / 255.0, rtol=1e-6)
    for bad in (-1, 360):
        with pytest.raises(ValueError, match="crop_top must be in"):
            Letterbox.fit((360, 640), (320, 960), crop_top=bad)


def test_the_roi_crop_maps_boxes_back_below_it(tmp_path: Path) -> None:
    # a 60 x 30 box centred at (480, 162) of the 960 x 320 input: image x 300-340, and rows
    # (162 -+ 15 - 2) / 1.5 + 150
    raw = yolo_rows([(480, 162, 60, 30)], [2], [0.9], pad_to=20)
    path = constant_model(tmp_path / "m.onnx", raw, input_hw=(320, 960))
    config = dataclasses.replace(CONFIG, roi_top_fraction=0.4167)
    det = ConeDetector(config, model_path=path)
    np.testing.assert_allclose(boxes_xyxy(det.detect(IMAGE)), [[300, 246.6667, 340, 266.6667]],
                               rtol=1e-5)  # fmt: skip
    mirrored = np.ascontiguousarray(np.zeros((360, 640, 3), np.uint8)[:, ::-1])[:, ::-1]
    assert not mirrored.flags.c_contiguous  # a view is cropped and resized alike
    np.testing.assert_allclose(boxes_xyxy(det.detect(mirrored)), boxes_xyxy(det.detect(IMAGE)))
    # the same fraction of a 1280 x 720 image: rows 300-719, at 0.75 times into 960 x 315
    big = ConeDetector(config, model_path=path).detect(np.zeros((720, 1280, 3), np.uint8))
    np.testing.assert_allclose(boxes_xyxy(big), [[600, 493.3333, 680, 533.3333]], rtol=1e-5)


def test_boxes_map_back_to_the_image(tmp_path: Path) -> None:
    # a box 100 x 50 centred in the 384 x 640 input; the 640 x 360 image lies 12 px down
    raw = yolo_rows([(320, 192, 100, 50), (630, 380, 40, 40)], [1, 3], [0.9, 0.8], pad_to=20)
    det = _detector(tmp_path, raw)
    dets = det.detect(IMAGE)
    assert dets.dtype == DETECTION_DTYPE and len(dets) == 2
    np.testing.assert_allclose(boxes_xyxy(dets), [[270, 155, 370, 205], [610, 348, 640, 360]])
    np.testing.assert_array_equal(dets["class_id"], [1, 3])  # the second one clipped
    # a 1280 x 720 image is halved into the input: the same box is twice as large
    big = det.detect(np.zeros((720, 1280, 3), dtype=np.uint8))
    np.testing.assert_allclose(boxes_xyxy(big)[0], [540, 310, 740, 410])
    assert set(det.stats) >= {"preprocess_ms", "inference_ms", "postprocess_ms"}
    # views (mirrored, cropped) are images too
    big = np.zeros((720, 1280, 3), dtype=np.uint8)
    np.testing.assert_allclose(boxes_xyxy(det.detect(big[:, ::-1]))[0], [540, 310, 740, 410])
    np.testing.assert_allclose(boxes_xyxy(det.detect(big[:360, :640]))[0], [270, 155, 370, 205])


def test_a_square_model_and_the_transposed_layout(tmp_path: Path) -> None:
    raw = yolo_rows([(320, 320, 100, 50)], [2], [0.9], pad_to=30)
    det = _detector(tmp_path, np.ascontiguousarray(raw.transpose(0, 2, 1)), input_hw=(640, 640))
    assert det.input_hw == (640, 640) and not det.channels_first
    np.testing.assert_allclose(boxes_xyxy(det.detect(IMAGE)), [[270, 155, 370, 205]])


def test_dynamic_axes_take_the_export_size_or_the_configured_one(tmp_path: Path) -> None:
    raw = yolo_rows([(320, 192, 100, 50)], [0], [0.9], pad_to=10)
    meta = {"imgsz": "[384, 640]", "names": "{0: 'orange'}"}
    det = _detector(tmp_path, raw, input_hw=("height", "width"), batch="batch", metadata=meta)
    assert det.input_hw == (384, 640)
    np.testing.assert_allclose(boxes_xyxy(det.detect(IMAGE)), [[270, 155, 370, 205]])
    path = constant_model(tmp_path / "d.onnx", raw, input_hw=("height", "width"))
    config = dataclasses.replace(CONFIG, input_height_px=352, input_width_px=640)
    assert ConeDetector(config, model_path=path).input_hw == (352, 640)


def test_configured_thresholds_and_overrides(tmp_path: Path) -> None:
    raw = yolo_rows(
        [(100, 100, 20, 20), (102, 100, 20, 20), (300, 100, 20, 20)], [0, 0, 0], [0.9, 0.8, 0.1]
    )
    path = constant_model(tmp_path / "m.onnx", raw)
    det = ConeDetector(CONFIG, model_path=path)
    assert len(det.detect(IMAGE)) == 1  # the second is suppressed, the third below 0.25
    assert len(det.detect(IMAGE, confidence_threshold=0.05)) == 2
    loose = ConeDetector(dataclasses.replace(CONFIG, iou_threshold=0.9), model_path=path)
    assert len(loose.detect(IMAGE)) == 2


def test_faint_boxes_come_apart_as_colour_hints(tmp_path: Path) -> None:
    raw = yolo_rows(
        [(100, 100, 20, 20), (300, 100, 20, 20), (400, 100, 20, 20), (500, 100, 20, 20)],
        [1, 2, 1, 0],
        [0.9, 0.25, 0.1, 0.03],
    )
    det = ConeDetector(CONFIG, model_path=constant_model(tmp_path / "m.onnx", raw))
    strong, hints = detect_with_hints(det, IMAGE, 0.05)
    np.testing.assert_array_equal(strong, det.detect(IMAGE))  # the same boxes as without
    assert [int(c) for c in strong["class_id"]] == [1]
    assert [int(c) for c in hints["class_id"]] == [2, 1]  # 0.25 is not above 0.25; 0.03 < 0.05
    assert hints.dtype == DETECTION_DTYPE
    for off in (None, 0.25, 0.5):
        strong, hints = detect_with_hints(det, IMAGE, off)
        assert len(strong) == 1 and len(hints) == 0


def test_a_model_of_other_classes_is_refused(tmp_path: Path) -> None:
    raw = yolo_rows([(10, 10, 4, 4)], [0], [0.9], num_classes=80, pad_to=100)
    with pytest.raises(DetectorModelError, match=r"m\.onnx: .*5 configured classes"):
        _detector(tmp_path, raw)


def test_no_model_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no detector model"):
        ConeDetector(CONFIG, model_path=tmp_path / "missing.onnx")
    for junk in (b"not a model", b"", bytes(range(256)) * 64):
        (tmp_path / "junk.onnx").write_bytes(junk)
        with pytest.raises(DetectorModelError) as err:
            ConeDetector(CONFIG, model_path=tmp_path / "junk.onnx")
        assert str(err.value).startswith(f"not an ONNX model: {tmp_path / 'junk.onnx'} (")
        assert isinstance(err.value, ValueError)


# -- execution providers -------------------------------------------------------------------


def test_provider_names_resolve_aliases_and_end_on_the_cpu() -> None:
    assert provider_names(("tensorrt", "cuda")) == [
        "TensorrtExecutionProvider",
        "CUDAExecutionProvider",
        "CPUExecutionProvider",
    ]
    assert provider_names(("CPUExecutionProvider", "cpu")) == ["CPUExecutionProvider"]
    assert usable_providers(provider_names(("cuda",)), ["CPUExecutionProvider"]) == (
        ["CPUExecutionProvider"],
        ["CUDAExecutionProvider"],
    )


def test_gpu_options_reach_onnx_runtime_as_strings(tmp_path: Path) -> None:
    cache = tmp_path / "trt"
    gpu = GpuOptions(device_id=1, tensorrt_fp16=False, tensorrt_engine_cache=str(cache))
    assert provider_options("CUDAExecutionProvider", gpu) == {"device_id": "1"}
    assert provider_options("TensorrtExecutionProvider", gpu) == {
        "device_id": "1",
        "trt_fp16_enable": "False",
        "trt_engine_cache_enable": "True",
        "trt_engine_cache_path": str(cache.resolve()),
    }
    assert cache.is_dir()
    assert provider_options("CPUExecutionProvider", gpu) == {}


def test_a_missing_provider_falls_back_to_the_cpu_saying_so(tmp_path: Path) -> None:
    path = constant_model(tmp_path / "m.onnx", yolo_rows([(10, 10, 4, 4)], [0], [0.9]))
    config = dataclasses.replace(CONFIG, execution_providers=("tensorrt", "cuda"))
    with pytest.warns(
        RuntimeWarning,
        match=r"TensorrtExecutionProvider, CUDAExecutionProvider "
        r"not in this ONNX Runtime .* runs on CPUExecutionProvider",
    ):
        det = ConeDetector(config, model_path=path)
    assert det.providers == ("CPUExecutionProvider",)
    assert len(det.detect(IMAGE)) == 1


def test_a_provider_that_cannot_start_falls_back_to_the_cpu(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A provider the wheel lists but whose session fails (no CUDA library on the machine)."""
    path = constant_model(tmp_path / "m.onnx", yolo_rows([(10, 10, 4, 4)], [0], [0.9]))
    tried: list[list[str]] = []
    real = onnx_session.new_session

    def new_session(model, options, providers, gpu):
        tried.append(list(providers))
        if "CUDAExecutionProvider" in providers:
            raise RuntimeError("libcublasLt.so.12: cannot open shared object file")
        return real(model, options, providers, gpu)

    monkeypatch.setattr(
        onnx_session.ort,
        "get_available_providers",
        lambda: ["CUDAExecutionProvider", "CPUExecutionProvider"],
    )
    monkeypatch.setattr(onnx_session, "new_session", new_session)
    config = dataclasses.replace(CONFIG, execution_providers=("cuda",))
    with pytest.warns(
        RuntimeWarning,
        match=r"CUDAExecutionProvider could not start "
        r"\(libcublasLt.*runs on CPUExecutionProvider",
    ):
        det = ConeDetector(config, model_path=path)
    assert tried == [["CUDAExecutionProvider", "CPUExecutionProvider"], ["CPUExecutionProvider"]]
    assert det.providers == ("CPUExecutionProvider",)


# -- bad images -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (None, "image is None"),
        ([[1, 2, 3]], "numpy array"),
        (np.zeros((360, 640), dtype=np.uint8), "got shape \\(360, 640\\)"),
        (np.zeros((360, 640, 4), dtype=np.uint8), "\\(H, W, 3\\) RGB"),
        (np.zeros((1, 360, 640, 3), dtype=np.uint8), "\\(H, W, 3\\) RGB"),
        (np.zeros((0, 640, 3), dtype=np.uint8), "empty"),
        (np.zeros((360, 640, 3), dtype=np.float32), "uint8 \\(0..255\\), got float32$"),
        (np.full((360, 640, 3), np.nan), "float64 \\(and holds NaN"),
    ],
)
def test_bad_images_get_clear_errors(tmp_path: Path, image: object, message: str) -> None:
    det = _detector(tmp_path, yolo_rows([(10, 10, 4, 4)], [0], [0.9]))
    with pytest.raises(ValueError, match=message):
        det.detect(image)


# -- configuration --------------------------------------------------------------------------


def test_packaged_config_equals_the_defaults() -> None:
    settings = load_detector_settings()
    assert settings.inference == DetectorConfig()
    assert settings.inference.model_path.name == "cones_yolov8.onnx"
    assert settings.inference.class_names[3] == "large_orange"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("inference: {conf: 0.3}\n", "inference.conf: unknown parameter"),
        ("inference: {iou_threshold: 1.5}\n", "iou_threshold: out of range"),
        ("inference: {class_names: orange}\n", "class_names: expected a list"),
        ("inference: {max_detections: 2.5}\n", "expected an integer"),
        ("inference: {roi_top_fraction: 0.95}\n", "roi_top_fraction: out of range"),
        ("inference: {roi_top_fraction: .nan}\n", "roi_top_fraction: must be finite"),
        ("evaluation: {latency_repeat: 0}\n", "at least 1"),
        ("detector: {}\n", "detector.detector: unknown parameter"),
        ("inference: {execution_providers: [cudda]}\n", "unknown provider 'cudda'"),
        ("inference: {execution_providers: []}\n", "execution_providers: expected a list"),
        ("inference: {gpu: {device_id: -1}}\n", "gpu.device_id: out of range"),
    ],
)
def test_bad_config_names_the_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "detector.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_detector_settings(path)


# -- the shipped model ----------------------------------------------------------------------

SHIPPED = DetectorConfig().model_path
SHIPPED_CONFIG = dataclasses.replace(DetectorConfig(), intra_op_threads=1)  # with its ROI
NEAR_M, MIN_HEIGHT_PX = 12.0, 10  # a small cone is 10 px tall at 7 m (fy 224 px)


def rendered_truth(
    track_name: str, lighting: str, ahead_m: float
) -> tuple[np.ndarray, list[tuple]]:
    """A 640 x 360 left image `ahead_m` past the track's start, its near cones' (box, class).

    A cone's box is the extent of its pixels in the capture's segmentation labels; near
    cones are those within NEAR_M of the car and at least MIN_HEIGHT_PX tall.
    """
    from scipy import ndimage

    from fsai.cones import CLASS_OF_COLOUR
    from fsai.sim.camera_sensor import StereoCamera
    from fsai.sim.sensor_config import CameraConfig
    from fsai.sim.world import World
    from fsai.track.layout import Pose
    from fsai.track.track_io import load_track

    track = load_track(track_name)
    start = track.car_start
    pose = Pose(
        start.x + ahead_m * np.cos(start.yaw), start.y + ahead_m * np.sin(start.yaw), start.yaw
    )
    with World(track) as world:
        world.step_physics(0.2)
        camera = StereoCamera(world, config=CameraConfig(parallel_right_eye=False), seed=1)
        capture = camera.capture(pose, lighting)
    labels = capture.labels
    near = []
    for k, found in enumerate(ndimage.find_objects(np.where(labels >= 0, labels + 1, 0))):
        if found is None:
            continue
        rows, cols = found
        box = np.array([cols.start, rows.start, cols.stop, rows.stop], dtype=float)
        cone = track.cones[k]
        if (
            np.hypot(cone.x - pose.x, cone.y - pose.y) <= NEAR_M
            and box[3] - box[1] >= MIN_HEIGHT_PX
        ):
            near.append((box, CLASS_OF_COLOUR[cone.colour]))
    return capture.images.left, near


@pytest.mark.skipif(not SHIPPED.is_file(), reason=f"no shipped detector model at {SHIPPED}")
@pytest.mark.parametrize(
    ("track", "lighting", "ahead_m"),
    [("fssim_fsg", "noon", 15.0), ("fssim_fsg", "overcast", 15.0), ("eufs_b_shape", "dusk", 15.0)],
)
def test_the_shipped_model_finds_the_near_boundary_cones(
    track: str, lighting: str, ahead_m: float
) -> None:
    """fssim tracks and overcast light are never in the training set (dataset.py). Only the
    blue and yellow boundary cones: the large orange and grey classes are the shipped model's
    weakest (AP50 unseen 0.84 large orange, 0.85 unknown, 0.93 orange, against 0.985 yellow and
    0.99 blue; RECIPE.md)."""
    from fsai.training.detection_metrics import box_iou

    image, near = rendered_truth(track, lighting, ahead_m)
    near = [(box, cls) for box, cls in near if cls in (1, 2)]  # yellow, blue
    assert len(near) >= 4
    dets = ConeDetector(SHIPPED_CONFIG).detect(image)
    iou = box_iou(np.array([b for b, _ in near]), boxes_xyxy(dets))
    found = 0
    for i, (_, cls) in enumerate(near):
        right = (iou[i] >= 0.5) & (dets["class_id"] == cls)
        found += bool(right.any())
    assert found >= 0.75 * len(near), f"{found} of {len(near)} near cones found"
