"""ONNX Runtime sessions on the execution providers asked for, in order, the CPU the last resort.

`execution_providers` names them in order of preference (ONNX Runtime's names, or cpu, cuda,
tensorrt, openvino). A provider this ONNX Runtime lacks, or one whose session cannot start (a
missing CUDA library), is passed over with a RuntimeWarning naming it and what runs instead. A
name ONNX Runtime does not know at all is a ConfigError (a typo); a file it cannot load, a
DetectorModelError naming the file.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import onnxruntime as ort

from fsai.config import ConfigError

CPU_PROVIDER = "CPUExecutionProvider"
PROVIDER_ALIASES = {
    "cpu": CPU_PROVIDER,
    "cuda": "CUDAExecutionProvider",
    "tensorrt": "TensorrtExecutionProvider",
    "openvino": "OpenVINOExecutionProvider",
}


class DetectorModelError(ValueError):
    """A model file the detector cannot use (not an ONNX model, or one of another input or
    output shape): the message names the file and what is wrong."""


@dataclass
class GpuOptions:
    """The GPU providers' options (section inference.gpu): ONNX Runtime's CUDA and TensorRT."""

    device_id: int = 0
    tensorrt_fp16: bool = True  # TensorRT builds its engine in half precision
    # where TensorRT keeps the engine it builds (the first start on a Jetson takes minutes); ''
    # builds it again at every start. Relative paths are taken from the working directory.
    tensorrt_engine_cache: str = "build/tensorrt"


def provider_names(requested: tuple[str, ...]) -> list[str]:
    """ONNX Runtime's names for the configured providers (aliases resolved, order kept, the CPU
    appended as the last resort); a name ONNX Runtime does not know is a ConfigError."""
    known = set(ort.get_all_providers())
    names: list[str] = []
    for name in requested:
        full = PROVIDER_ALIASES.get(name.lower(), name)
        if full not in known:
            raise ConfigError(
                f"inference.execution_providers: unknown provider {name!r} (ONNX Runtime's "
                f"names: {sorted(known)}; or one of {sorted(PROVIDER_ALIASES)})"
            )
        if full not in names:
            names.append(full)
    if CPU_PROVIDER not in names:
        names.append(CPU_PROVIDER)
    return names


def provider_options(name: str, gpu: GpuOptions) -> dict[str, str]:
    """ONNX Runtime's options for one provider (strings, as it takes them)."""
    if name == "CUDAExecutionProvider":
        return {"device_id": str(gpu.device_id)}
    if name == "TensorrtExecutionProvider":
        options = {"device_id": str(gpu.device_id), "trt_fp16_enable": str(gpu.tensorrt_fp16)}
        if gpu.tensorrt_engine_cache:
            Path(gpu.tensorrt_engine_cache).mkdir(parents=True, exist_ok=True)
            options["trt_engine_cache_enable"] = "True"
            options["trt_engine_cache_path"] = str(Path(gpu.tensorrt_engine_cache).resolve())
        return options
    return {}


def usable_providers(wanted: list[str], available: list[str]) -> tuple[list[str], list[str]]:
    """The wanted providers this ONNX Runtime has (order kept; the CPU always), and the ones it
    lacks."""
    usable = [p for p in wanted if p in available or p == CPU_PROVIDER]
    return usable, [p for p in wanted if p not in usable]


def _fallback_warning(message: str) -> None:
    warnings.warn(message, RuntimeWarning, stacklevel=5)


def session_options(threads: int, spinning: bool) -> ort.SessionOptions:
    """Sequential execution on `threads` intra-op threads (0: every core)."""
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
    return options


def new_session(
    path: Path, options: ort.SessionOptions, providers: list[str], gpu: GpuOptions
) -> ort.InferenceSession:
    """A session on exactly these providers, each with its options."""
    with_options = [(p, provider_options(p, gpu)) for p in providers]
    return ort.InferenceSession(str(path), options, providers=with_options)


def open_session(
    path: Path, options: ort.SessionOptions, requested: tuple[str, ...], gpu: GpuOptions
) -> ort.InferenceSession:
    """A session of the model at `path` on the first of the `requested` providers that this
    ONNX Runtime has and that starts; the CPU at the last (each fallback warned)."""
    wanted = provider_names(requested)
    providers, missing = usable_providers(wanted, ort.get_available_providers())
    if missing:
        _fallback_warning(
            f"inference.execution_providers: {', '.join(missing)} not in this ONNX Runtime "
            f"({ort.__version__}, {ort.get_device()}: it has "
            f"{', '.join(ort.get_available_providers())}); the detector runs on "
            f"{', '.join(providers)}"
        )
    try:
        session = new_session(path, options, providers, gpu)
    except Exception as e:  # onnxruntime raises its own types
        if providers == [CPU_PROVIDER]:
            raise _not_a_model(path, e) from e
        _fallback_warning(
            f"inference.execution_providers: {', '.join(providers[:-1])} could not start "
            f"({e}); the detector runs on {CPU_PROVIDER}"
        )
        try:
            return new_session(path, options, [CPU_PROVIDER], gpu)
        except Exception as e2:  # onnxruntime raises its own types for a bad file
            raise _not_a_model(path, e2) from e2
    if session.get_providers()[0] != providers[0]:  # ONNX Runtime dropped it itself
        _fallback_warning(
            f"inference.execution_providers: ONNX Runtime did not start {providers[0]}; the "
            f"detector runs on {', '.join(session.get_providers())}"
        )
    return session


def _not_a_model(path: Path, e: Exception) -> DetectorModelError:
    return DetectorModelError(f"not an ONNX model: {path} (ONNX Runtime cannot load it: {e})")
