"""The layout's rules: the stack never imports the simulator (nor the offline tooling or the
benches), sim/ and can/ import one way only, no module is too long, the composition is short."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "fsai"

# What the car runs: the stack's stages, its messages and configuration, the CAN link, the
# track format, the sensor drivers and the car's runner. (fsai.run, the command, imports the
# simulator only when asked for a simulated run: the test below loads it without the simulator.)
STACK = [
    "msgs.py", "cones.py", "events.py", "stack.py", "frames", "config", "perception", "fusion",
    "estimation", "slam", "planning", "control", "mission", "can", "track", "drivers",
    "runners/options.py", "runners/car.py", "runners/can_link.py", "runners/gate.py",
    "runners/sensors.py", "runners/latency.py", "stopping.py",
]  # fmt: skip
NOT_FOR_THE_STACK = ("fsai.sim", "fsai.training", "fsai.benchmarks", "fsai.runners.simulation",
                     "fsai.runners.sim_can", "pybullet", "ultralytics", "torch")  # fmt: skip


def _files(names: list[str]) -> list[Path]:
    out = []
    for name in names:
        path = PACKAGE / name
        out += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return out


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at the top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def _forbidden(path: Path, prefixes: tuple[str, ...]) -> list[str]:
    return sorted(
        m for m in _imports(path) if any(m == p or m.startswith(p + ".") for p in prefixes)
    )


@pytest.mark.parametrize("path", _files(STACK), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_of_the_stack_imports_the_simulator(path: Path):
    assert _forbidden(path, NOT_FOR_THE_STACK) == []


def test_the_car_s_commands_load_no_simulator_module():
    """Importing the stack and the commands leaves fsai.sim unloaded, with pybullet missing."""
    code = (
        "import sys; sys.modules['pybullet'] = None\n"
        "import fsai.stack, fsai.run, fsai.can.monitor, fsai.runners.car\n"
        "import fsai.drivers.helios, fsai.drivers.nmea, fsai.drivers.zed, fsai.runners.sensors\n"
        "from fsai.config.stack import load_stack_config; load_stack_config()\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('fsai.sim', 'fsai.training')))\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_can_never_imports_the_simulator():
    for path in _files(["can"]):
        assert _forbidden(path, ("fsai.sim", "fsai.runners")) == [], path


def test_the_simulator_never_imports_the_stack_s_stages():
    """The simulator sits beside the stack: it may speak the stack's messages, frames, cones,
    tracks and the car's CAN protocol, never reach into a stage."""
    stages = ("fsai.perception", "fsai.fusion", "fsai.estimation", "fsai.slam", "fsai.planning",
              "fsai.control", "fsai.mission", "fsai.stack", "fsai.runners")  # fmt: skip
    for path in _files(["sim"]):
        assert _forbidden(path, stages) == [], path


def test_no_python_file_is_over_about_500_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 510}  # fmt: skip
    assert long == {}


def test_the_composition_is_short():
    assert len((PACKAGE / "stack.py").read_text().splitlines()) <= 300
