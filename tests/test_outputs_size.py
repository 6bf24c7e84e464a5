"""Run outputs at size (runtime.outputs): every event stays in events.jsonl, the pictures are decimated."""

from __future__ import annotations

import json

from runtime import outputs
from runtime.vehicle import Pose


def latlon(x, y):
    return -35.0 + y * 1e-5, 149.0 + x * 1e-5


def test_a_million_photos_give_a_bounded_geojson():
    n = 1_000_000
    track = [(float(t), float(t), 0.0, 100.0, 0.0) for t in range(3 * outputs.MAX_PATH_POINTS + 7)]
    photos = [{"t": float(i), "row": i // 1000, "col": i % 1000, "lat": -35.0, "lon": 149.0} for i in range(n)]
    doc = outputs.track_geojson(track, latlon, photos, photos[:10], Pose(0.0, 0.0, 0.0))
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("photo") <= outputs.MAX_MARKERS and kinds.count("arrival") == 10
    path = doc["features"][0]
    coords = path["geometry"]["coordinates"]
    assert len(coords) <= outputs.MAX_PATH_POINTS and path["properties"]["samples"] == len(track)
    assert coords[-1][0] == round(latlon(track[-1][1], 0.0)[1], 7)  # the path still ends where the UAV is
    photo = next(f for f in doc["features"] if f["properties"]["kind"] == "photo")
    assert photo["properties"]["of"] == n and photo["properties"]["one_in"] == n // outputs.MAX_MARKERS
    assert len(json.dumps(doc)) < 5_000_000


def test_small_runs_keep_every_marker():
    track = [(0.0, 0.0, 0.0, 100.0, 0.0), (1.0, 17.0, 0.0, 100.0, 0.0)]
    photos = [{"t": 1.0, "row": 0, "col": 1, "lat": -35.0, "lon": 149.0}]
    doc = outputs.track_geojson(track, latlon, photos, photos, Pose(0.0, 0.0, 0.0))
    assert len(doc["features"][0]["geometry"]["coordinates"]) == 2
    assert [f["properties"]["kind"] for f in doc["features"][1:]] == ["start", "photo", "arrival"]
    assert "one_in" not in doc["features"][2]["properties"]


def test_thin_keeps_the_ends_and_the_bound():
    for n in (0, 1, 2, 19, 20, 21, 39, 40, 41, 1000, 12345):
        kept = outputs.thin(list(range(n)), 20)
        assert len(kept) <= 20 and kept == sorted(set(kept))
        assert n == 0 or (kept[0] == 0 and kept[-1] == n - 1)
