"""Tiny ONNX models for the detector's tests, built with onnx.helper (no ultralytics, no torch).

Each ignores its input's values and answers a constant output, so a test knows exactly what
the network "saw": raw YOLOv8 rows (cx, cy, w, h in input pixels, then class scores).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

NUM_CLASSES = 5


def yolo_rows(
    boxes_cxcywh: Sequence[Sequence[float]], class_ids: Sequence[int], scores: Sequence[float],
    num_classes: int = NUM_CLASSES, pad_to: int = 0, other_score: float = 0.0,
) -> np.ndarray:  # fmt: skip
    """A raw output (1, 4 + nc, N): one column per box, its class scored, the others `other_score`.

    `pad_to` appends empty columns (zero box, zero scores) up to N candidates.
    """
    n = max(len(boxes_cxcywh), pad_to)
    out = np.zeros((1, 4 + num_classes, n), dtype=np.float32)
    for j, (box, cls, score) in enumerate(zip(boxes_cxcywh, class_ids, scores, strict=True)):
        out[0, :4, j] = box
        out[0, 4:, j] = other_score
        out[0, 4 + cls, j] = score
    return out


def constant_model(
    path: Path, output: np.ndarray, input_hw: tuple[int | str, int | str] = (384, 640),
    metadata: dict[str, str] | None = None, batch: int | str = 1,
) -> Path:  # fmt: skip
    """Writes a model with input `images` (batch, 3, H, W) float32 that outputs `output`.

    A string in `input_hw` or `batch` makes that axis dynamic (as an ultralytics dynamic export).
    The output is the constant plus 0 x the input's mean, so the input stays part of the graph.
    """
    images = helper.make_tensor_value_info("images", TensorProto.FLOAT, [batch, 3, *input_hw])
    result = helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))
    const = numpy_helper.from_array(output.astype(np.float32), "constant")
    zero = numpy_helper.from_array(np.zeros((), dtype=np.float32), "zero")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
        helper.make_node("Add", ["constant", "nothing"], ["output0"]),
    ]
    graph = helper.make_graph(nodes, "constant_yolo", [images], [result], [const, zero])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for key, value in (metadata or {}).items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path
