"""`python -m fsai.bench`: every benchmark of the stack, each against its baseline in one run.

python -m fsai.bench lidar [--json FILE] [--scans N] [--repeat R] [--seed S]
python -m fsai.bench lidar --dump-scans FILE   (scans for the C++ replay tool)
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from datetime import date
from pathlib import Path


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fsai.bench", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="stage", required=True)
    lidar = sub.add_parser("lidar", help="LiDAR cone detection: C++ against the paper's method")
    lidar.add_argument("--json", type=Path, help="write the flat result object here")
    lidar.add_argument("--scans", type=int, default=20, help="scans, each its own scene")
    lidar.add_argument("--repeat", type=int, default=5, help="timed C++ runs per scan")
    lidar.add_argument("--seed", type=int, default=7)
    lidar.add_argument("--dump-scans", type=Path, help="only write scans for fsai_lidar_replay")
    args = parser.parse_args(argv)

    from fsai.benchmarks import lidar as lidar_bench  # heavy imports only when asked

    if args.scans < 1 or args.repeat < 1:
        parser.error("--scans and --repeat must be at least 1")
    if args.dump_scans is not None:
        lidar_bench.dump_scans(args.dump_scans, args.scans, args.seed)
        print(f"wrote {args.scans} scans to {args.dump_scans}")
        return 0
    result = lidar_bench.run(n_scans=args.scans, repeat=args.repeat, seed=args.seed)
    result["date"] = date.today().isoformat()
    result["machine"] = _machine()
    print("LiDAR cone detection (fsai C++ vs the seed paper's method in Python)")
    lidar_bench.print_table(result)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
