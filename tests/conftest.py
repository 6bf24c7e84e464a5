"""Shared fixtures: the shipped tasks, a CLI runner, the built-in simulator with a ground station."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TASKS = REPO / "tasks"


def iterplan_exe() -> str:
    """The installed console script (beside the interpreter running the tests)."""
    exe = Path(sys.executable).parent / "iterplan"
    return str(exe) if exe.exists() else shutil.which("iterplan")


@pytest.fixture
def run_cli():
    """Run the real ``iterplan`` console script; return (exit code, stdout, stderr)."""
    def run(*args, cwd=None):
        proc = subprocess.run([iterplan_exe(), *map(str, args)], capture_output=True, text=True, cwd=cwd)
        return proc.returncode, proc.stdout, proc.stderr
    return run


def shipped_tasks() -> list[Path]:
    """Every task file in tasks/."""
    return sorted(TASKS.glob("*.yaml"))


@pytest.fixture
def make(request):
    """make(**ArduPlaneSimulator kwargs) -> (sim, gcs): the built-in ArduPlane simulator and a ground
    station on loopback, both closed after the test; speed-up and home come from the test
    module's SPEEDUP and HOME."""
    from iterplan.simulators.arduplane import ArduPlaneSimulator
    from iterplan.simulators.arduplane.testing import GroundStation

    made = []

    def factory(**kw):
        kw.setdefault("speedup", request.module.SPEEDUP)
        sim = ArduPlaneSimulator("udp:127.0.0.1:0", home=request.module.HOME, **kw).start()
        gcs = GroundStation(f"udpout:127.0.0.1:{sim.port}")
        made.append((sim, gcs))
        gcs.connect(timeout=10)
        return sim, gcs

    yield factory
    for sim, gcs in made:
        gcs.close()
        sim.stop()
        assert sim.error is None
