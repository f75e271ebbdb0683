"""`python -m fsai.bench STAGE [--json FILE]`: the stack's benchmarks, each against its baseline.

    python -m fsai.bench lidar [--json FILE] [--scans N] [--repeat R] [--seed S]
    python -m fsai.bench lidar --dump-scans FILE   (scans for the C++ replay tool)

Each stage is a module fsai.benchmarks.<stage> with `add_arguments(parser)` and
`run_from_args(args) -> dict | None` (a flat result, or None when it only wrote files).
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys
from datetime import date
from pathlib import Path

STAGES = {
    "lidar": "LiDAR cone detection: C++ against the paper's method",
    "ekf": "State estimation EKF: accuracy on simulated drives, C++ against filterpy",
    "sim": "Simulator: real-time factor with and without stereo, fast LiDAR against ray tests",
    "can": "ADS-DV CAN loop: AI2VCU rate, jitter, CPU and round trip on the virtual bus",
}


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {platform.system()} {platform.machine()}, Python {platform.python_version()}"


def print_table(title: str, result: dict[str, object]) -> None:
    """A result as a two-column table."""
    print(title)
    width = max(len(k) for k in result)
    for key, value in result.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {text}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fsai.bench", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="stage", required=True)
    modules = {}
    for stage, help_text in STAGES.items():
        module = importlib.import_module(f"fsai.benchmarks.{stage}")
        stage_parser = sub.add_parser(stage, help=help_text)
        stage_parser.add_argument("--json", type=Path, help="write the flat result object here")
        module.add_arguments(stage_parser)
        modules[stage] = module
    args = parser.parse_args(argv)
    result = modules[args.stage].run_from_args(args)
    if result is None:
        return 0
    result["date"] = date.today().isoformat()
    result["machine"] = _machine()
    print_table(f"{args.stage}: {STAGES[args.stage]}", result)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
