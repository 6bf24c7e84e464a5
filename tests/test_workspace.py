"""runtime.workspace: locations, index <-> cell, region masks, neighbourhoods, home pose."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iterplan_compiler.compile import compile_task, compile_task_file
from iterplan_compiler.task import load_task_text
from runtime.geometry import Grid, bounding_grid, ring_grid_mask
from runtime.workspace import Locations, grid_of, home_pose

from conftest import shipped_tasks
from plan_helpers import make_plan, region
from plan_helpers import regions as regions_of
from polygon_reference import points_in_polygon

LAT0, LON0 = -35.37, 149.15


def grid_plan(rows, cols, heading=90.0, cell=50.0, regions=None, home=None):
    """A plan over a grid workspace (regions as plan JSON)."""
    return make_plan(workspace={"kind": "grid", "origin": {"lat": LAT0, "lon": LON0}, "cell_size": cell,
                                "rows": rows, "cols": cols, "heading": heading},
                     regions=regions or {}, vehicle={} if home is None else {"home": home})


def ring_from_grid(grid: Grid, pts):
    """A closed (lat, lon) ring through points given in continuous (row, col) grid coordinates."""
    u_col, u_row = grid.axes()
    ring = []
    for r, c in list(pts) + [pts[0]]:
        e, n = (c * u_col + r * u_row) * grid.cell_size
        lat, lon = grid.to_latlon(e, n)
        ring.append([float(lat), float(lon)])
    return ring


def polygon_plan(ring, cell=50.0, heading=90.0, regions=None):
    """A plan over a polygon workspace on the ring's bounding grid (regions as plan JSON)."""
    g = bounding_grid([p[0] for p in ring], [p[1] for p in ring], cell, heading)
    return make_plan(workspace={"kind": "polygon", "origin": {"lat": g.lat0, "lon": g.lon0}, "cell_size": cell,
                                "rows": g.rows, "cols": g.cols, "heading": heading, "ring": ring},
                     regions=regions or {})


def brute_inside(grid: Grid, ring, rows, cols):
    """The compiler's rule, one cell at a time: centre (row + 1/2, col + 1/2) inside the ring."""
    e, n = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    rr, rc = grid.to_grid(e, n)
    return np.array([bool(points_in_polygon([c + 0.5], [r + 0.5], rc, rr)[0]) for r, c in zip(rows, cols)],
                    dtype=bool)


def brute_region(loc: Locations, region, regions):
    """Per-location membership of a region, computed one location at a time."""
    if isinstance(region, str):
        region = regions[region]
    rows, cols = loc.row_col(np.arange(loc.n))
    kind = region.kind
    if kind == "all":
        return np.ones(loc.n, dtype=bool)
    if kind == "union":
        out = np.zeros(loc.n, dtype=bool)
        for m in region.members:
            out |= brute_region(loc, m, regions)
        return out
    if kind == "rect":
        (r0, r1), (c0, c1) = region.rows, region.cols
        return np.array([r0 <= r <= r1 and c0 <= c <= c1 for r, c in zip(rows, cols)], dtype=bool)
    if kind == "cells":
        cells = {tuple(c) for c in region.cells}
        return np.array([(r, c) in cells for r, c in zip(rows, cols)], dtype=bool)
    return brute_inside(loc.grid, region.ring, rows, cols)


def sample_regions(grid: Grid):
    """One region of every kind, plus a union of them, on a small grid."""
    ring = ring_from_grid(grid, [(0.7, 1.2), (grid.rows - 1.3, 2.1), (grid.rows - 2.0, grid.cols - 0.4),
                                 (2.5, grid.cols - 1.5), (3.0, 4.0)])
    return {
        "box": {"kind": "rect", "rows": [1, 3], "cols": [2, grid.cols - 2]},
        "dots": {"kind": "cells", "cells": [[0, 0], [grid.rows - 1, grid.cols - 1], [2, 3], [2, 3]]},
        "lake": {"kind": "polygon", "ring": ring},
        "everything": {"kind": "all"},
        "some": {"kind": "union", "members": ["box", "dots", "lake"]},
    }


# ---------------------------------------------------------------- grid workspace


@pytest.mark.parametrize("heading", [90.0, 0.0, 37.5, -120.0])
def test_region_masks_match_brute_force_on_a_grid(heading):
    plan = grid_plan(9, 11, heading)
    plan = grid_plan(9, 11, heading, regions=sample_regions(grid_of(plan)))
    loc = Locations.from_plan(plan)
    assert loc.n == 99
    assert np.array_equal(loc.cell, np.arange(99))
    for name, r in plan.regions.items():
        mask = loc.region_mask(name)
        assert mask.dtype == bool and mask.shape == (loc.n,)
        assert np.array_equal(mask, brute_region(loc, name, plan.regions)), name
        assert np.array_equal(loc.region_mask(r), mask)  # by Region as well as by name


def test_union_can_take_an_explicit_regions_dict():
    loc = Locations.from_plan(grid_plan(4, 4))
    regions = regions_of({"a": {"kind": "cells", "cells": [[0, 0]]},
                          "b": {"kind": "rect", "rows": [3, 3], "cols": [0, 3]}})
    mask = loc.region_mask(region({"kind": "union", "members": ["a", "b"]}), regions)
    assert sorted(np.flatnonzero(mask)) == [0, 12, 13, 14, 15]
    with pytest.raises(KeyError, match="unknown region 'a'"):
        loc.region_mask("a")


def test_positions_are_float32_cell_centres():
    plan = grid_plan(5, 7, heading=30.0)
    loc = Locations.from_plan(plan)
    assert loc.x.dtype == np.float32 and loc.y.dtype == np.float32 and loc.cell.dtype == np.int64
    r, c = loc.row_col(np.arange(loc.n))
    e, n = loc.grid.centres(r, c)
    assert np.allclose(loc.x, e, atol=1e-3) and np.allclose(loc.y, n, atol=1e-3)
    # With heading 90 cell (0, 0)'s centre is half a cell east and north of the origin.
    loc90 = Locations.from_plan(grid_plan(3, 3, cell=10.0))
    assert (float(loc90.x[0]), float(loc90.y[0])) == pytest.approx((5.0, 5.0), abs=1e-4)
    assert (float(loc90.x[1]), float(loc90.y[1])) == pytest.approx((15.0, 5.0), abs=1e-4)
    assert (float(loc90.x[3]), float(loc90.y[3])) == pytest.approx((5.0, 15.0), abs=1e-4)


def test_index_and_cell_round_trip_on_a_grid():
    loc = Locations.from_plan(grid_plan(4, 6))
    assert loc.row_col(13) == (2, 1)
    assert loc.index_of_cell(2, 1) == 13
    for rc in [(-1, 0), (0, -1), (4, 0), (0, 6)]:
        assert loc.index_of_cell(*rc) == -1
    got = loc.indices_of_cells([2, 4, 0, -1], [1, 0, 5, 3])
    assert got.tolist() == [13, -1, 5, -1]


def test_latlon_inverts_the_projection():
    loc = Locations.from_plan(grid_plan(3, 3))
    lat, lon = loc.latlon(float(loc.x[4]), float(loc.y[4]))
    assert isinstance(lat, float)
    e, n = loc.grid.to_local(lat, lon)
    assert (float(e), float(n)) == pytest.approx((float(loc.x[4]), float(loc.y[4])), abs=1e-6)
    assert loc.latlon(0.0, 0.0) == pytest.approx((LAT0, LON0))
    lats, lons = loc.latlon(loc.x, loc.y)
    assert lats.shape == (9,)


def test_latlon_of_one_position_is_the_array_conversion_bit_for_bit():
    # the plain-float path (every logged pose) must give exactly the numpy path's numbers
    loc = Locations.from_plan(grid_plan(3, 3))
    rng = np.random.default_rng(2)
    xs, ys = rng.uniform(-6e4, 6e4, (2, 2000))
    lats, lons = loc.grid.to_latlon(xs, ys)
    for x, y, lat, lon in zip(xs.tolist(), ys.tolist(), lats.tolist(), lons.tolist()):
        assert loc.latlon(x, y) == (lat, lon)
        assert loc.latlon(np.float64(x), y) == (lat, lon)  # not a plain float: the numpy path


def brute_neighbours(loc: Locations, indices):
    cells = {loc.row_col(int(i)) for i in indices}
    out = np.zeros(loc.n, dtype=bool)
    for i in range(loc.n):
        r, c = loc.row_col(i)
        out[i] = any(abs(r - a) <= 1 and abs(c - b) <= 1 for a, b in cells)
    return out


def test_neighbours_mask_including_grid_edges():
    loc = Locations.from_plan(grid_plan(5, 6))
    for idx in ([0], [5], [29], [14], [0, 29], [7, 8], []):
        mask = loc.neighbours_mask(idx)
        assert mask.dtype == bool and mask.shape == (loc.n,)
        assert np.array_equal(mask, brute_neighbours(loc, idx)), idx
    assert loc.neighbours_mask([0]).sum() == 4       # corner
    assert loc.neighbours_mask([2]).sum() == 6       # edge
    assert loc.neighbours_mask([14]).sum() == 9      # interior
    assert sorted(loc.neighbour_indices(0)) == [0, 1, 6, 7]


# ---------------------------------------------------------------- polygon workspace


def test_polygon_workspace_locations_and_masks_match_brute_force():
    g0 = Grid(LAT0, LON0, 50.0, 12, 14, 63.0)
    ring = ring_from_grid(g0, [(0.2, 3.3), (11.6, 0.4), (9.1, 13.7), (5.5, 8.0), (1.0, 12.9)])
    grid = grid_of(polygon_plan(ring, heading=63.0))
    plan = polygon_plan(ring, heading=63.0, regions=sample_regions(grid))
    loc = Locations.from_plan(plan)
    rows, cols = np.divmod(np.arange(grid.n_cells), grid.cols)
    inside = brute_inside(grid, ring, rows, cols)
    assert np.array_equal(loc.cell, np.flatnonzero(inside))
    assert 0 < loc.n < grid.n_cells
    for name in plan.regions:
        assert np.array_equal(loc.region_mask(name), brute_region(loc, name, plan.regions)), name
    # index <-> cell for locations and for cells that are not locations
    for i in range(loc.n):
        assert loc.index_of_cell(*loc.row_col(i)) == i
    outside = np.flatnonzero(~inside)
    assert all(loc.index_of_cell(int(c) // grid.cols, int(c) % grid.cols) == -1 for c in outside)
    r, c = np.divmod(np.arange(grid.n_cells), grid.cols)
    got = loc.indices_of_cells(r, c)
    assert np.array_equal(got >= 0, inside)
    assert np.array_equal(got[inside], np.arange(loc.n))
    # neighbourhoods stay inside the workspace
    for i in (0, loc.n // 2, loc.n - 1):
        assert np.array_equal(loc.neighbours_mask([i]), brute_neighbours(loc, [i]))


def test_masks_agree_with_the_compilers_counts(tmp_path):
    """A GeoJSON workspace with polygon, rect, cells and union regions: our counts are the compiler's."""
    lat, lon = -35.36, 149.16
    area = [[lon, lat], [lon + 0.02, lat + 0.001], [lon + 0.017, lat + 0.015], [lon + 0.004, lat + 0.011],
            [lon, lat]]
    (tmp_path / "area.geojson").write_text(json.dumps({"type": "Polygon", "coordinates": [area]}))
    text = f"""
pattern: cover
name: poly_cover
workspace: {{geojson: area.geojson, cell_size: 40, heading: 75}}
regions:
  pond:
    polygon: [[{lat + 0.003}, {lon + 0.003}], [{lat + 0.004}, {lon + 0.012}], [{lat + 0.01}, {lon + 0.008}],
              [{lat + 0.003}, {lon + 0.003}]]
  strip: {{rect: {{rows: [3, 6], cols: [0, 30]}}}}
  field: {{union: [pond, strip]}}
sensors:
  cover: {{about: next, region: field}}
actions:
  take_photo: {{camera: mavlink}}
vehicle: {{speed: 17, min_turn_radius: 50, altitude: 100}}
parameters: {{end: land}}
"""
    plan = compile_task(load_task_text(text, "poly.yaml", tmp_path)).plan
    loc = Locations.from_plan(plan)
    assert loc.n == plan.workspace.locations
    for name, r in plan.regions.items():
        assert int(loc.region_mask(name).sum()) == r.count, name


@pytest.mark.parametrize("task", shipped_tasks(), ids=lambda p: p.stem)
def test_shipped_plans_region_counts(task):
    plan = compile_task_file(task).plan
    loc = Locations.from_plan(plan)
    assert loc.n == plan.workspace.locations
    for name, r in plan.regions.items():
        assert int(loc.region_mask(name).sum()) == r.count, name


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-2.0, 12.0), st.floats(-2.0, 14.0)), min_size=3, max_size=9),
       st.floats(-180.0, 180.0), st.booleans())
def test_scanline_polygon_rule_is_points_in_polygon(pts, heading, snap):
    # Snapped vertices sit on cell-centre lines and columns: the rule's tie cases.
    if snap:
        pts = [(round(r * 2) / 2, round(c * 2) / 2) for r, c in pts]
    grid = Grid(LAT0, LON0, 30.0, 10, 12, heading)
    ring = ring_from_grid(grid, pts)
    rows, cols = np.divmod(np.arange(grid.n_cells), grid.cols)
    want = brute_inside(grid, ring, rows, cols).reshape(grid.rows, grid.cols)
    assert np.array_equal(ring_grid_mask(grid, ring), want)
    assert np.array_equal(ring_grid_mask(grid, ring, (2, 7), (3, 9)), want[2:8, 3:10])


# ---------------------------------------------------------------- scale


def test_ten_million_cells_build_as_compact_arrays():
    ring = [[LAT0 + 0.1, LON0 + 0.1], [LAT0 + 0.1, LON0 + 0.9], [LAT0 + 1.0, LON0 + 0.5], [LAT0 + 0.1, LON0 + 0.1]]
    regions = {"r": {"kind": "rect", "rows": [100, 2000], "cols": [5, 3900]},
               "p": {"kind": "polygon", "ring": ring},
               "c": {"kind": "cells", "cells": [[0, 0], [2499, 3999]]},
               "a": {"kind": "all"},
               "u": {"kind": "union", "members": ["r", "p", "c"]}}
    loc = Locations.from_plan(grid_plan(2500, 4000, cell=30.0, regions=regions))
    assert loc.n == 10_000_000
    assert loc.x.dtype == np.float32 and loc.x.nbytes == 4 * loc.n
    assert loc.y.nbytes == 4 * loc.n and loc.cell.nbytes == 8 * loc.n
    for name in regions:
        mask = loc.region_mask(name)
        assert mask.dtype == bool and mask.nbytes == loc.n
    u = loc.region_mask("u")
    assert u[loc.index_of_cell(2499, 3999)] and u[loc.region_mask("r")].all() and u[loc.region_mask("p")].all()
    assert loc.region_mask("c").sum() == 2


# ---------------------------------------------------------------- home pose


def test_home_pose():
    # No home: the grid origin, headed along the column axis (east: 0 rad).
    assert home_pose(grid_plan(3, 3)) == pytest.approx((0.0, 0.0, 0.0))
    assert home_pose(grid_plan(3, 3, heading=0.0)) == pytest.approx((0.0, 0.0, math.pi / 2))
    # Bearing 180 (south) is -pi/2 in ENU; the home's position is projected.
    x, y, h = home_pose(grid_plan(3, 3, home={"lat": LAT0 + 0.001, "lon": LON0, "heading": 180}))
    assert x == pytest.approx(0.0) and y == pytest.approx(111.19, abs=0.1) and h == pytest.approx(-math.pi / 2)
    assert home_pose(grid_plan(3, 3, home={"lat": LAT0, "lon": LON0, "heading": 0}))[2] == pytest.approx(math.pi / 2)
    assert home_pose(grid_plan(3, 3, home={"lat": LAT0, "lon": LON0, "heading": 270}))[2] == pytest.approx(math.pi)
    assert home_pose(grid_plan(3, 3, heading=45.0, home={"lat": LAT0, "lon": LON0}))[2] == pytest.approx(math.pi / 4)
