"""Wrong behaviours found by reading and probing, each fixed: a fixed arrival heading is honoured,
a second stay at a location circles again, taking a vehicle event is charged to the mission clock,
the polygon reference does not overflow, and track.png is drawn right at every size."""

from __future__ import annotations

import json
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

from iterplan.cli import main
from runtime.geometry import Grid
from runtime.outputs import track_png, workspace_outline_xy

from conftest import TASKS
from polygon_reference import points_in_polygon
from runtime_helpers import prepared, sim_vehicle

FIRE = (TASKS / "fire_patrol.yaml").read_text()


def arrival_bearings(rundir) -> list[float]:
    events = [json.loads(line) for line in (rundir / "events.jsonl").read_text().splitlines()]
    return [e["pose"][3] for e in events if e.get("label") == "arrived"]


def test_a_fixed_arrival_heading_is_honoured(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "t.yaml").write_text(FIRE.replace("arrival: free", "arrival: {heading: 45}"))
    result = CliRunner().invoke(main, ["sim", "t.yaml", "-o", "r", "--quiet"])
    assert result.exit_code == 0, result.output
    bearings = arrival_bearings(tmp_path / "r")
    assert len(bearings) >= 6
    off = [abs((b - 45.0 + 180.0) % 360.0 - 180.0) for b in bearings]
    assert max(off) <= 10.0, bearings


def test_a_grid_axis_arrival_is_honoured(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["sim", str(TASKS / "cover.yaml"), "-o", "r", "--quiet"])
    assert result.exit_code == 0, result.output
    # rows: along a column of cells, north or south (bearing 0 or 180)
    off = [min(abs((b - a + 180.0) % 360.0 - 180.0) for a in (0.0, 180.0)) for b in arrival_bearings(tmp_path / "r")]
    assert len(off) == 61 and max(off) <= 10.0


class CirclingVehicle:
    """The kinematic vehicle, counting the stays it is asked to circle (a real vehicle, watched)."""

    def __init__(self, vehicle):
        self.__dict__["_v"] = vehicle
        self.__dict__["circled"] = []

    def circle(self, centre):
        self.circled.append(tuple(round(c, 3) for c in centre))
        self._v.circle(centre)

    def __getattr__(self, name):
        return getattr(self._v, name)


def test_a_second_stay_at_a_location_circles_again(tmp_path):
    from runtime.layer import HybridLayer

    plan, _ = prepared(TASKS / "fire_patrol.yaml", tmp_path / "w")
    vehicle = CirclingVehicle(sim_vehicle(plan))
    layer = HybridLayer(plan, vehicle)
    it = layer.iterator
    it.has_next()
    layer._go_next()
    a = layer.target
    for _ in range(3):          # a stay at a: the fire sensor asked three times, one circle
        layer._pace("fire", a)
    assert vehicle.circled == [(round(float(layer.locations.x[a]), 3), round(float(layer.locations.y[a]), 3))]
    it.remove_next()
    it.has_next()
    layer._go_next()            # leave for another location
    assert layer.target != a
    for _ in range(2):          # a second stay at a: it must circle again
        layer._pace("fire", a)
    assert len(vehicle.circled) == 2, vehicle.circled


def test_taking_a_vehicle_event_is_charged(tmp_path):
    from runtime.interpreter import Interpreter
    from runtime.layer import HybridLayer
    from runtime.log import EventLog

    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp_path / "w")
    vehicle = sim_vehicle(plan)
    layer = HybridLayer(plan, vehicle)
    interp = Interpreter(controller, layer, EventLog(tmp_path / "events.jsonl"))
    assert interp.step() == "takeoff"
    vehicle.wait_event()
    assert list(vehicle.events) == ["airborne"]
    before = interp.cpu_seconds
    assert interp.step() == "airborne"
    assert interp.cpu_seconds > before


def test_polygon_reference_does_not_overflow_on_a_near_horizontal_edge():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inside = points_in_polygon([5.0, 5.0, 50.0], [0.5, 20.0, 0.5],
                                   [0.0, 10.0, 10.0, 0.0, 0.0], [0.0, 1e-310, 10.0, 10.0, 0.0])
    assert inside.tolist() == [True, False, False]


@pytest.mark.parametrize("rows, cols, heading", [(3, 40, 90.0), (40, 3, 90.0), (5, 17, 30.0)])
def test_the_workspace_outline_holds_every_cell_centre(rows, cols, heading):
    g = Grid(-35.37, 149.15, 50.0, rows, cols, heading)
    ox, oy = workspace_outline_xy(g)
    r, c = np.divmod(np.arange(rows * cols), cols)
    x, y = g.centres(r, c)
    assert points_in_polygon(x, y, ox, oy).all()
    assert math.isclose(np.ptp(ox) * np.ptp(oy) if heading == 90.0 else 1.0,
                        rows * cols * 2500.0 if heading == 90.0 else 1.0)


def _image(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)[:, :, :3]


def _red_fraction(img) -> float:
    red = (img[:, :, 0] > 0.8) & (img[:, :, 1] < 0.2) & (img[:, :, 2] < 0.2)
    return float(red.mean())


@pytest.fixture
def cover_layer(tmp_path):
    """The cover task's locations (23 x 31) and a start pose."""
    from runtime.workspace import Locations

    plan, _ = prepared(TASKS / "cover.yaml", tmp_path / "w")
    return Locations.from_plan(plan), SimpleNamespace(x=0.0, y=0.0, heading=0.0)


def test_many_photos_are_a_density_not_a_red_square(cover_layer, tmp_path):
    locations, start = cover_layer
    rng = np.random.default_rng(1)
    photos = [{"x": float(x), "y": float(y)} for x, y in rng.uniform(0, 1100, size=(40000, 2))]
    track_png(tmp_path / "many.png", locations, {}, [], photos, start, "many")
    img = _image(tmp_path / "many.png")
    reddish = img[(img[:, :, 0] > 0.5) & (img[:, :, 1] < img[:, :, 0] - 0.2)]
    shades = {tuple(np.round(p, 2)) for p in reddish}
    assert len(shades) > 10, "a density has shades; 40 000 stars were one solid red"


def test_no_fly_regions_are_drawn(cover_layer, tmp_path):
    from shapely.geometry import box

    from runtime.nofly import NoFlyMap

    locations, start = cover_layer
    nofly = NoFlyMap([box(200, 200, 500, 400)], rho=50, names=("tower",))
    track_png(tmp_path / "plain.png", locations, {}, [], [], start, "plain")
    track_png(tmp_path / "nofly.png", locations, {}, [], [], start, "nofly", no_fly=nofly)
    assert _red_fraction(_image(tmp_path / "plain.png")) == 0.0
    assert _red_fraction(_image(tmp_path / "nofly.png")) > 0.001

