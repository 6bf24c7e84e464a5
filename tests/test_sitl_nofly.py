"""No-fly regions on real ArduPlane SITL (ArduPilot's own flight code): the block across the way home and
the pond inside a cover (``tests/nofly_tasks.py``) set up and flown through the CLI as a user would, every position the autopilot
reported checked against the no-fly polygon. Skipped without $ITERPLAN_SITL (see tests/test_sitl.py)."""

from __future__ import annotations

import json

import pytest

from runtime.plan import Plan

import sitl as sitl_mod
from conftest import iterplan_exe
from nofly_tasks import COVER, HOME, positions_inside

pytestmark = pytest.mark.skipif(sitl_mod.skip_reason() is not None, reason=sitl_mod.skip_reason() or "")

SPEEDUP = 20.0
TIMEOUT = 900.0   # wall seconds: a bound, never a measurement


@pytest.mark.parametrize("name, text, photos", [("cover_home", HOME, 9), ("cover_pond", COVER, None)])
def test_sitl_flies_round_no_fly_regions(tmp_path, name, text, photos):
    from test_sitl import CI_PARAMS, task_home

    task = tmp_path / f"{name}.yaml"
    task.write_text(text)
    rundir = tmp_path / "run"
    s = sitl_mod.Sitl(tmp_path / "sitl", home=task_home(task), speedup=SPEEDUP, params=[CI_PARAMS])
    try:
        s.start()
        r = s.run([iterplan_exe(), "setup", task, "--connect", s.url, "--write", "--reboot"], timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        r = s.run([iterplan_exe(), "fly", task, "--connect", s.url, "--speedup", SPEEDUP, "-o", rundir, "--quiet"],
                  timeout=TIMEOUT)
    finally:
        s.stop()
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done"
    # every cell offered is photographed, but those skipped as unreachable (reported)
    assert summary["photos"] == (photos if photos is not None else 96 - 6 - summary["unreachable"])
    reported, inside = positions_inside(rundir, Plan.load(rundir / f"{name}.plan.json"))
    assert reported > 100
    assert inside == 0, f"{inside} reported positions inside the no-fly block"
