"""MAVProxy for the tests: the one installed beside iterplan, or else a console-only MAVProxy installed
once into a cache folder (``pip install --target``: MAVProxy without its GUI dependencies, plus the
three it needs on a console), and reused by later runs.

``mavproxy()`` gives ``(argv, env)`` to start ``mavproxy.py`` with this Python (which has iterplan and
pymavlink), or calls ``pytest.skip`` with the reason when MAVProxy cannot be had.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

VERSION = "1.8.75"
CONSOLE_DEPS = ["pyserial", "defusedxml", "pynmeagps"]


def cache_dir() -> Path:
    """Where the cached MAVProxy lives ($ITERPLAN_TEST_CACHE, else ~/.cache/iterplan-tests)."""
    base = os.environ.get("ITERPLAN_TEST_CACHE") or Path.home() / ".cache" / "iterplan-tests"
    return Path(base) / f"mavproxy-{VERSION}"


def _installed_here() -> tuple[list[str], dict] | None:
    if importlib.util.find_spec("MAVProxy") is None:
        return None
    script = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
    return ([sys.executable, script], dict(os.environ)) if script else None


def _install(target: Path) -> str | None:
    """Install into ``target``; None when it worked, else why not."""
    tmp = target.with_name(target.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(tmp),
                            f"MAVProxy=={VERSION}", *CONSOLE_DEPS], capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"pip could not run: {err}"
    if r.returncode != 0:
        return f"pip install MAVProxy=={VERSION} failed: {r.stderr.strip()[-500:]}"
    shutil.rmtree(target, ignore_errors=True)
    tmp.rename(target)   # complete or absent: a killed install never leaves half a cache
    return None


def mavproxy() -> tuple[list[str], dict]:
    """``(argv, env)`` that start MAVProxy with this Python, or skip the test saying why."""
    here = _installed_here()
    if here is not None:
        return here
    target = cache_dir()
    if not (target / "bin" / "mavproxy.py").exists():
        why = _install(target)
        if why is not None:
            pytest.skip(f"MAVProxy is not installed and could not be: {why}")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), *filter(None, [env.get("PYTHONPATH")])])
    return [sys.executable, str(target / "bin" / "mavproxy.py")], env
