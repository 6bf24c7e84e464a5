"""A task's workspace and regions, resolved and checked: the plan's ``Workspace`` and ``Region``s.

Nothing is listed: a grid stays its parameters, a polygon its ring, and cells
are counted in blocks (``runtime.geometry.count_cells_in_ring``), so a
workspace of 10^7 cells resolves in the time of a small one. Which cells lie
in a polygon is decided by the one rule compiler and runtime share
(``runtime.geometry.ring_grid_mask``: a cell is in when its centre is).
Every problem is a located ``TaskError`` at the node to fix.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from runtime.errors import InputError
from runtime.geometry import Grid, bounding_grid, count_cells_in_ring, ring_grid_mask, ring_window
from runtime.plan import Region, RegionKind, Workspace
from runtime.safe_files import read_text

from .errors import TaskError
from .limits import max_cells, max_geojson_bytes, max_vertices
from .yamlsource import Located


def workspace_of(src: Located, spec: dict, base: Path) -> Workspace:
    """The task's ``workspace``: a grid, or the cells of a GeoJSON polygon's bounding grid."""
    if "grid" in spec:
        g = spec["grid"]
        _check_cell_count(src, int(g["rows"]), int(g["cols"]), ("workspace", "grid"))
        grid = Grid(g["origin"]["lat"], g["origin"]["lon"], float(g["cell_size"]),
                    int(g["rows"]), int(g["cols"]), float(g.get("heading", 90.0)))
        return Workspace(grid, grid.n_cells)
    path = ("workspace", "geojson")
    if "cell_size" not in spec:
        raise src.error("missing key 'cell_size' (a GeoJSON workspace needs a cell size)", ("workspace",))
    ring = _geojson_ring(src, spec["geojson"], base, path)
    grid = bounding_grid([p[0] for p in ring], [p[1] for p in ring], float(spec["cell_size"]),
                         float(spec.get("heading", 90.0)))
    _check_cell_count(src, grid.rows, grid.cols, ("workspace", "cell_size"), bounding=True)
    count = count_cells_in_ring(grid, ring)
    if count == 0:
        raise src.error("the polygon covers no cell centre: expected a larger polygon or smaller cells", path)
    return Workspace(grid, count, tuple(ring))


def _check_cell_count(src: Located, rows: int, cols: int, path: tuple, bounding: bool = False) -> None:
    """A workspace may have at most ``limits.max_cells()`` cells (its polygon's bounding grid, if any)."""
    cap = max_cells()
    if rows * cols > cap:
        what = "the polygon's bounding grid" if bounding else "the grid"
        hint = "larger cells or a smaller polygon" if bounding else "fewer rows or columns"
        raise src.error(f"{what} has {rows} x {cols} = {rows * cols:.3g} cells, more than the cap of "
                        f"{cap:.3g}: expected {hint} (set ITERPLAN_MAX_CELLS to raise the cap)", path)


def _check_vertex_count(count: int, error) -> None:
    cap = max_vertices()
    if count > cap:
        raise error(f"the polygon has {count} points, more than the cap of {cap} "
                    "(set ITERPLAN_MAX_VERTICES to raise the cap)")


def regions_of(src: Located, specs: dict, workspace: Workspace, base: Path) -> dict[str, Region]:
    """The task's ``regions``, by name, in the task's order (unions resolved after plain regions)."""
    regions: dict[str, Region] = {}
    for name, spec in specs.items():
        if "union" not in spec:
            regions[name] = _region(src, name, spec, workspace, base)
    for name, spec in specs.items():
        if "union" in spec:
            regions[name] = _union(src, name, spec["union"], regions, specs, workspace)
    return {name: regions[name] for name in specs}


def _region(src: Located, name: str, spec: dict, ws: Workspace, base: Path) -> Region:
    path = ("regions", name)
    grid = ws.grid
    if "all" in spec:
        return Region(RegionKind.ALL, count=ws.locations)
    if "rect" in spec:
        return _rect(src, spec["rect"], ws, path)
    if "cells" in spec:
        cells = spec["cells"]
        if not cells:
            raise src.error("empty region: expected at least one cell", path + ("cells",))
        check_cells_inside(src, cells, ws, path + ("cells",))
        unique = tuple(sorted({(int(r), int(c)) for r, c in cells}))
        return Region(RegionKind.CELLS, cells=unique, count=len(unique))
    if "polygon" in spec:
        ring = [(float(a), float(b)) for a, b in spec["polygon"]]
        _check_ring(src, ring, path + ("polygon",))
    else:
        ring = _geojson_ring(src, spec["geojson"], base, path + ("geojson",))
    count = count_cells_in_ring(grid, ring, within=ws.ring)
    if count == 0:
        raise src.error("empty region: the polygon holds no location of the workspace", path)
    return Region(RegionKind.POLYGON, ring=tuple(ring), count=count)


def _rect(src: Located, rect: dict, ws: Workspace, path: tuple) -> Region:
    grid = ws.grid
    (r0, r1), (c0, c1) = rect["rows"], rect["cols"]
    for axis, lo, hi, size in (("rows", r0, r1, grid.rows), ("cols", c0, c1, grid.cols)):
        if lo > hi:
            raise src.error(f"expected [first, last] with first <= last, got [{lo}, {hi}]", path + ("rect", axis))
        if hi >= size:
            raise src.error(f"{axis} {hi} is outside the workspace (it has {size} {axis}: 0..{size - 1})",
                            path + ("rect", axis))
    count = (r1 - r0 + 1) * (c1 - c0 + 1)
    if ws.ring:
        count = count_cells_in_ring(grid, ws.ring, rows=(r0, r1), cols=(c0, c1))
        if count == 0:
            raise src.error("the rectangle holds no location of the polygon workspace", path)
    return Region(RegionKind.RECT, rows=(r0, r1), cols=(c0, c1), count=count)


def _union(src: Located, name: str, members: list[str], regions: dict[str, Region], specs: dict,
           ws: Workspace) -> Region:
    path = ("regions", name, "union")
    for i, m in enumerate(members):
        if m not in specs:
            raise src.error(f"unknown region '{m}' (regions: {', '.join(specs)})", path + (i,))
        if m not in regions:
            raise src.error(f"region '{m}' is itself a union: expected plain regions", path + (i,))
    count = _union_count(ws, [regions[m] for m in members])
    return Region(RegionKind.UNION, members=tuple(members), count=count)


def _union_count(ws: Workspace, parts: list[Region]) -> int:
    """Cells in a union of regions, counted on a mask over their bounding box."""
    if any(p.kind is RegionKind.ALL for p in parts):
        return ws.locations
    g = ws.grid
    boxes = [_bbox(g, p) for p in parts]
    r0, c0 = min(b[0] for b in boxes), min(b[2] for b in boxes)
    r1, c1 = max(b[1] for b in boxes), max(b[3] for b in boxes)
    mask = np.zeros((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
    for p in parts:
        if p.kind is RegionKind.RECT:
            mask[p.rows[0] - r0:p.rows[1] - r0 + 1, p.cols[0] - c0:p.cols[1] - c0 + 1] = True
        elif p.kind is RegionKind.CELLS:
            cells = np.asarray(p.cells)
            mask[cells[:, 0] - r0, cells[:, 1] - c0] = True
        else:
            mask |= ring_grid_mask(g, p.ring, (r0, r1), (c0, c1))
    if ws.ring:
        mask &= ring_grid_mask(g, ws.ring, (r0, r1), (c0, c1))
    return int(mask.sum())


def _bbox(g: Grid, p: Region) -> tuple[int, int, int, int]:
    if p.kind is RegionKind.RECT:
        return p.rows[0], p.rows[1], p.cols[0], p.cols[1]
    if p.kind is RegionKind.CELLS:
        rows, cols = [c[0] for c in p.cells], [c[1] for c in p.cells]
        return min(rows), max(rows), min(cols), max(cols)
    (r0, r1), (c0, c1) = ring_window(g, p.ring)  # not None: the region holds a location
    return r0, r1, c0, c1


def check_cells_inside(src: Located, cells, ws: Workspace, path: tuple) -> None:
    """Every [row, col] of ``cells`` must be a location of the workspace."""
    for i, (r, c) in enumerate(cells):
        if r > 10**8 or c > 10**8:  # far outside any workspace, and not to overflow int64 below
            raise src.error(f"cell [{r}, {c}] is outside the workspace", path + (i,))
    arr = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    ok = ws.contains_cells(arr[:, 0], arr[:, 1])
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        r, c = cells[i]
        g = ws.grid
        why = (f"the workspace has rows 0..{g.rows - 1} and cols 0..{g.cols - 1}"
               if not (0 <= r < g.rows and 0 <= c < g.cols) else "its centre is outside the workspace polygon")
        raise src.error(f"cell [{r}, {c}] is outside the workspace ({why})", path + (i,))


def check_no_fly(src: Located, doc: dict, workspace: Workspace, regions: dict[str, Region],
                 visited: dict[tuple, str], cells: dict[tuple, list]) -> list[str]:
    """Cells in no-fly regions are never offered: warnings saying how many of which visited region
    are dropped; a visited region entirely no-fly, or a given cell in one, is a located error.

    ``visited``: path in the task -> name of a region a sensor sends the UAV to; ``cells``: path
    -> [row, col] cells the UAV is sent to (the ordered patrol's locations). The cells are those
    the runtime drops (``runtime.workspace.Locations.from_plan``): the same region masks.
    """
    names = list(doc.get("no_fly") or [])
    if not names:
        return []
    from runtime.workspace import Locations

    loc = Locations.from_workspace(workspace, regions)
    no_fly = np.zeros(loc.n, dtype=bool)
    for name in names:
        no_fly |= loc.region_mask(name)
    what = ", ".join(f"'{n}'" for n in names)
    warnings = []
    for _path, region in visited.items():
        mask = loc.region_mask(region)
        total, dropped = int(mask.sum()), int((mask & no_fly).sum())
        if dropped and dropped == total:
            raise src.error(f"region '{region}' lies entirely in the no-fly region(s) {what}: nothing of it "
                            "can be visited (expected a region outside them)", ("regions", region))
        if dropped:
            line, col = src.where(("regions", region))
            warnings.append(f"{src.file}:{line}:{col}: warning: {dropped} of the {total} cells of region "
                            f"'{region}' lie in the no-fly region(s) {what}: they are dropped, never visited")
    for path, given in cells.items():
        arr = np.asarray(given, dtype=np.int64).reshape(-1, 2)
        idx = loc.indices_of_cells(arr[:, 0], arr[:, 1])
        for i, k in enumerate(idx):
            if k >= 0 and no_fly[k]:
                raise src.error(f"cell {list(map(int, arr[i]))} lies in the no-fly region(s) {what}: expected a "
                                "cell outside them", path + (i,))
    return warnings


def _check_valid_polygon(ring, error) -> None:
    """A ring must make a valid polygon (no self-intersection, no spike): shapely's validity."""
    import shapely
    from shapely.geometry import Polygon

    poly = Polygon([(b, a) for a, b in ring])
    if not poly.is_valid:
        why = shapely.is_valid_reason(poly)
        raise error(f"invalid polygon ({why}): expected a simple ring that does not cross itself")


def _check_ring(src: Located, ring, path: tuple) -> None:
    _check_vertex_count(len(ring), lambda m: src.error(m, path))
    if len(ring) < 4:
        raise src.error(f"expected a closed ring of at least 4 points (3 corners and the first again), "
                        f"got {len(ring)}", path)
    if ring[0] != ring[-1]:
        raise src.error("open polygon: expected the last point to repeat the first "
                        f"({list(ring[0])}), got {list(ring[-1])}", path)
    _check_valid_polygon(ring, lambda m: src.error(m, path))


def _geojson_ring(src: Located, rel: str, base: Path, path: tuple) -> list[tuple[float, float]]:
    file = (base / rel) if not Path(rel).is_absolute() else Path(rel)
    try:
        text = read_text(file, max_geojson_bytes(), "GeoJSON file", "ITERPLAN_MAX_GEOJSON_BYTES")
    except InputError as err:
        reason = err.message.removeprefix("cannot read the GeoJSON file: ")
        raise src.error(f"cannot read GeoJSON file '{rel}': {reason}", path) from None
    try:
        gj = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise TaskError(f"malformed GeoJSON: {err.msg}", str(file), err.lineno, err.colno) from None
    except RecursionError:
        raise TaskError("malformed GeoJSON: nested too deeply", str(file), 1, 1) from None
    except ValueError as err:
        raise TaskError(f"malformed GeoJSON: {err}", str(file), 1, 1) from None
    geom = _single_polygon(gj)
    if geom is None:
        raise TaskError("expected GeoJSON holding exactly one Polygon (a Polygon geometry, a Feature, "
                        "or a FeatureCollection of one Feature)", str(file), 1, 1)
    try:
        outer = geom["coordinates"][0]
        _check_vertex_count(len(outer), lambda m: TaskError(m, str(file), 1, 1))
        ring = [(_coord(p[1], 90), _coord(p[0], 180)) for p in outer]  # GeoJSON is [lon, lat]
    except (KeyError, IndexError, TypeError, ValueError):
        raise TaskError("malformed GeoJSON Polygon: expected coordinates [[[lon, lat], ...]] with "
                        "longitudes in -180..180 and latitudes in -90..90", str(file), 1, 1) from None
    if len(ring) < 4 or ring[0] != ring[-1]:
        raise TaskError("open polygon: a GeoJSON ring must have at least 4 positions and end where "
                        "it starts", str(file), 1, 1)
    _check_valid_polygon(ring, lambda m: TaskError(f"{m} (in the GeoJSON file)", str(file), 1, 1))
    return ring


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number GeoJSON allows")


def _coord(value, bound: float) -> float:
    """A GeoJSON coordinate: a JSON number (not a string, not a boolean) within +-``bound``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not -bound <= value <= bound:
        raise ValueError(value)
    return float(value)


def _single_polygon(gj):
    if not isinstance(gj, dict):
        return None
    if gj.get("type") == "Polygon":
        return gj
    if gj.get("type") == "Feature":
        return _single_polygon(gj.get("geometry"))
    if gj.get("type") == "FeatureCollection" and len(gj.get("features") or []) == 1:
        return _single_polygon(gj["features"][0])
    return None
