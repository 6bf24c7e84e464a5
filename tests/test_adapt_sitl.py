"""``iterplan adapt`` on real ArduPlane SITL: fire patrol switched in flight to the missing-person
search (tasks/missing_person.yaml), as a user runs it. Skipped without $ITERPLAN_SITL (tests/sitl.py).
Nothing here asserts how fast anything is."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from iterplan.commands.adapt import adapt

import sitl as sitl_mod
from conftest import TASKS
from test_sitl import arrived, events, flying, start_sitl, summary, task_path, wait_for  # noqa: F401

pytestmark = pytest.mark.skipif(sitl_mod.skip_reason() is not None, reason=sitl_mod.skip_reason() or "")

ROI = {(r, c) for r in range(1, 4) for c in range(3, 6)}


def test_patrol_switched_to_the_search_on_sitl(start_sitl, tmp_path):  # noqa: F811 (the fixture, imported)
    task = task_path("fire_patrol")
    s = start_sitl(task)
    rundir = tmp_path / "run"
    proc, _ = flying(s, task, rundir)
    try:
        wait_for(lambda: len(arrived(rundir)) >= 2, what="two arrivals", proc=proc)
        res = CliRunner().invoke(adapt, [str(rundir), str(TASKS / "adapt" / "missing_person.yaml")])
        assert res.exit_code == 0, res.output
        out, err = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err[-3000:]
    s_ = summary(rundir)
    assert s_["task"] == "missing_person" and s_["outcome"] == "done"
    [switch] = s_["adaptations"]
    ev = events(rundir)
    k = next(i for i, e in enumerate(ev) if "switched" in e)
    before = [e["label"] for e in ev[:k] if "label" in e]
    assert before.count("go_next") == before.count("arrived") >= 2     # between locations
    after = ev[k + 1:]
    visited = {(e["loc"]["row"], e["loc"]["col"]) for e in after if e.get("label") == "arrived"}
    assert ROI <= visited and not any(e.get("label") == "fire" for e in after)
    assert switch["from_plan"] == "fire_patrol" and (rundir / "adapt.png").is_file()
