"""Plans for unit tests: a complete plan document with only the parts a test cares about given."""

from __future__ import annotations

import copy

from runtime.plan import PLAN_FORMAT, Plan, Region, parse

BASE = {
    "format": PLAN_FORMAT, "name": "t", "pattern": "fire_patrol", "description": "", "spec": "t.lts",
    "spec_sha256": "", "controller_composite": "C", "end": "none", "labels": {},
    "workspace": {"kind": "grid", "origin": {"lat": -35.365, "lon": 149.163}, "cell_size": 50.0, "rows": 4,
                  "cols": 6, "heading": 90.0, "locations": 24, "location_id": "row * cols + col"},
    "regions": {}, "no_fly": [], "sensors": {}, "actions": {},
    "vehicle": {"speed": 17, "min_turn_radius": 50, "altitude": 100, "takeoff": "automatic",
                "landing": "automatic", "acceptance_radius": 25.0},
    "iterator": {"sorter": "distance", "arrival": "free", "words": "csc"},
    "parameters": {}, "done": {"label": "end_mission", "count": 1, "doc": ""}, "ideal": None,
}


def plan_doc(**over) -> dict:
    """A complete plan document: BASE with ``over``'s top-level keys.

    ``workspace`` and ``vehicle`` are merged into BASE's (give only what
    differs); a workspace without ``locations`` counts rows * cols, a region
    without ``count`` gets 0.
    """
    doc = copy.deepcopy(BASE)
    for key, value in over.items():
        if key in ("workspace", "vehicle"):
            doc[key].update(copy.deepcopy(value))
        else:
            doc[key] = copy.deepcopy(value)
    ws = doc["workspace"]
    if "workspace" in over and "locations" not in over["workspace"]:
        ws["locations"] = ws["rows"] * ws["cols"]
    for region in doc["regions"].values():
        region.setdefault("count", 0)
    return doc


def make_plan(**over) -> Plan:
    """``plan_doc(**over)`` loaded as ``Plan.load`` would."""
    return Plan.from_json(plan_doc(**over), "test.plan.json")


def region(doc: dict) -> Region:
    """A Region from its plan JSON (``count`` defaults to 0)."""
    return parse(Region, {"count": 0, **doc})


def regions(docs: dict) -> dict[str, Region]:
    """Regions by name from their plan JSON."""
    return {name: region(d) for name, d in docs.items()}
