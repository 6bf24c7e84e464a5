"""Loading and validating task files.

Validation runs in three passes, each reporting the first problem at the node
a user has to fix: the JSON Schema of the task format, then the pattern's own
schema for ``parameters``, then the checks no schema can express (region cells
inside the workspace, sensors bound to the pattern's roles, closed polygons).
The result is a ``Task``: plain data, with the workspace kept as grid
parameters so that a workspace of 10^7 cells is never listed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jinja2
import jsonschema
import numpy as np

from .errors import TaskError
from runtime.geometry import Grid, bounding_grid, points_in_polygon
from .mtsa_words import KEYWORDS
from .patterns import Pattern, load_pattern, pattern_names
from .yamlsource import Located, load_yaml_file, load_yaml_text


@dataclass
class Region:
    """A named cell set, kept as the user described it (never listed when large)."""

    name: str
    kind: str  # rect, cells, polygon, all, union
    rows: tuple[int, int] | None = None
    cols: tuple[int, int] | None = None
    cells: list[tuple[int, int]] | None = None
    ring: list[tuple[float, float]] | None = None  # (lat, lon)
    members: list[str] | None = None
    count: int = 0

    def to_json(self) -> dict:
        """The region as it is written into plan.json."""
        out: dict = {"kind": self.kind, "count": self.count}
        if self.kind == "union":
            out["members"] = list(self.members)
        if self.kind == "rect":
            out.update(rows=list(self.rows), cols=list(self.cols))
        elif self.kind == "cells":
            out["cells"] = [list(c) for c in self.cells]
        elif self.kind == "polygon":
            out["ring"] = [list(p) for p in self.ring]
        return out


@dataclass
class Workspace:
    """The discretised area: a grid, optionally masked by a polygon."""

    grid: Grid
    ring: list[tuple[float, float]] | None = None  # (lat, lon); None = the whole grid
    locations: int = 0

    def to_json(self) -> dict:
        """The workspace as it is written into plan.json."""
        g = self.grid
        out = {
            "kind": "polygon" if self.ring else "grid",
            "origin": {"lat": g.lat0, "lon": g.lon0},
            "cell_size": g.cell_size, "rows": g.rows, "cols": g.cols, "heading": g.heading,
            "locations": self.locations,
            "location_id": "row * cols + col",
        }
        if self.ring:
            out["ring"] = [list(p) for p in self.ring]
        return out

    def contains_cells(self, cells: np.ndarray) -> np.ndarray:
        """Which (row, col) cells are locations of this workspace."""
        r, c = cells[:, 0], cells[:, 1]
        ok = (r >= 0) & (r < self.grid.rows) & (c >= 0) & (c < self.grid.cols)
        if self.ring and ok.any():
            inside = _cells_in_ring(self.grid, self.ring, r[ok], c[ok])
            ok[np.flatnonzero(ok)] = inside
        return ok


@dataclass
class Task:
    """A validated task: what the compiler needs, as plain data."""

    file: str
    doc: dict
    pattern: Pattern
    workspace: Workspace
    regions: dict[str, Region]
    warnings: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The task's name."""
        return self.doc["name"]


def task_schema() -> dict:
    """The JSON Schema of the task format, as shipped in the package."""
    text = (resources.files("iterplan_compiler") / "schema" / "task.schema.json").read_text("utf-8")
    return json.loads(text)


def load_task_file(path: str | Path) -> Task:
    """Read, parse and validate a task file; every problem is a TaskError."""
    return validate(load_yaml_file(str(path)), Path(path).parent)


def load_task_text(text: str, file: str = "<task>", base: Path | None = None) -> Task:
    """Parse and validate a task given as text (files it names are relative to ``base``)."""
    return validate(load_yaml_text(text, file), base or Path.cwd())


def validate(src: Located, base: Path) -> Task:
    """Validate a loaded task document and resolve its workspace and regions."""
    doc = src.data
    if not isinstance(doc, dict):
        raise src.error("expected a mapping of task keys (pattern, name, workspace, ...)", ())
    _check_schema(src, task_schema(), doc, ())
    pattern = _pattern_of(src, doc)
    _check_schema(src, pattern.parameters, doc.get("parameters", {}), ("parameters",))
    workspace = _workspace(src, doc["workspace"], base)
    regions: dict[str, Region] = {}
    specs = doc.get("regions") or {}
    for name, spec in specs.items():
        if "union" not in spec:
            regions[name] = _region(src, name, spec, workspace, base)
    for name, spec in specs.items():
        if "union" in spec:
            regions[name] = _union(src, name, spec["union"], regions, specs, workspace)
    regions = {name: regions[name] for name in specs}
    task = Task(src.file, doc, pattern, workspace, regions)
    _check_references(src, task)
    _check_pattern_rules(src, task)
    return task


# ---- schema errors -------------------------------------------------------

def _check_schema(src: Located, schema: dict, instance, prefix: tuple) -> None:
    validator = jsonschema.Draft202012Validator(schema)
    errors = list(validator.iter_errors(instance))
    if not errors:
        return
    err = min(errors, key=_error_rank)
    raise _schema_error(src, err, prefix)


def _error_rank(err: jsonschema.ValidationError):
    # Report the deepest, most specific problem first: that is the node to fix.
    return (-len(err.absolute_path), err.validator in ("oneOf", "anyOf"), str(err.absolute_path))


def _schema_error(src: Located, err: jsonschema.ValidationError, prefix: tuple) -> TaskError:
    path = prefix + tuple(err.absolute_path)
    v, value = err.validator, err.instance
    if v == "required":
        missing = [k for k in err.validator_value if k not in value]
        return src.error(f"missing key '{missing[0]}'", path)
    if v == "additionalProperties" and err.validator_value is False:
        allowed = sorted((err.schema.get("properties") or {}).keys())
        extra = sorted(set(value) - set(allowed))
        hint = f" (expected one of: {', '.join(allowed)})" if allowed else ""
        return src.error(f"unknown key '{extra[0]}'{hint}", path + (extra[0],), key=True)
    if v == "type":
        want = err.validator_value
        want = " or ".join(want) if isinstance(want, list) else want
        return src.error(f"expected {_article(want)}, got {_show(value)}", path)
    if v == "enum":
        opts = ", ".join(str(o) for o in err.validator_value)
        return src.error(f"expected one of {opts}, got {_show(value)}", path)
    if v == "const":
        return src.error(f"expected {_show(err.validator_value)}, got {_show(value)}", path)
    if v in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        rel = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}[v]
        return src.error(f"expected a number {rel} {err.validator_value}, got {_show(value)}", path)
    if v in ("minItems", "maxItems"):
        n = err.validator_value
        rel = "at least" if v == "minItems" else "at most"
        return src.error(f"expected {rel} {n} item{'s' if n != 1 else ''}, got {len(value)}", path)
    if v in ("minProperties", "maxProperties"):
        keys = ", ".join(sorted((err.schema.get("properties") or {}).keys()))
        return src.error(f"expected exactly one of: {keys}", path)
    if v == "pattern":
        return src.error(f"{_show(value)} does not match the expected form {err.validator_value}", path)
    if v == "uniqueItems":
        return src.error("expected items without repetition", path)
    if v == "oneOf" and isinstance(value, dict) and "workspace" in path[-1:]:
        return src.error("expected exactly one of 'grid' or 'geojson'", path)
    if v == "oneOf":
        return src.error(f"{_show(value)} is not a valid value here"
                         f"{': ' + err.schema['description'] if 'description' in err.schema else ''}", path)
    return src.error(err.message, path)


def _article(word: str) -> str:
    names = {"object": "a mapping", "array": "a list", "string": "a string", "integer": "an integer",
             "number": "a number", "boolean": "true or false", "null": "nothing"}
    return names.get(word, word)


def _show(value) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing"
    return repr(value)


# ---- pattern --------------------------------------------------------------

def _pattern_of(src: Located, doc: dict) -> Pattern:
    name = doc["pattern"]
    try:
        return load_pattern(name)
    except KeyError:
        known = ", ".join(pattern_names())
        raise src.error(f"unknown pattern '{name}' (expected one of: {known})", ("pattern",)) from None


# ---- workspace and regions -----------------------------------------------

def _workspace(src: Located, spec: dict, base: Path) -> Workspace:
    if "grid" in spec:
        g = spec["grid"]
        grid = Grid(g["origin"]["lat"], g["origin"]["lon"], float(g["cell_size"]),
                    int(g["rows"]), int(g["cols"]), float(g.get("heading", 90.0)))
        return Workspace(grid, None, grid.n_cells)
    path = ("workspace", "geojson")
    if "cell_size" not in spec:
        raise src.error("missing key 'cell_size' (a GeoJSON workspace needs a cell size)", ("workspace",))
    ring = _geojson_ring(src, spec["geojson"], base, path)
    grid = bounding_grid([p[0] for p in ring], [p[1] for p in ring], float(spec["cell_size"]),
                         float(spec.get("heading", 90.0)))
    count = _count_cells_in_ring(grid, ring)
    if count == 0:
        raise src.error("the polygon covers no cell centre: expected a larger polygon or smaller cells", path)
    return Workspace(grid, ring, count)


def _region(src: Located, name: str, spec: dict, ws: Workspace, base: Path) -> Region:
    path = ("regions", name)
    grid = ws.grid
    if "all" in spec:
        return Region(name, "all", count=ws.locations)
    if "rect" in spec:
        (r0, r1), (c0, c1) = spec["rect"]["rows"], spec["rect"]["cols"]
        for axis, lo, hi, size in (("rows", r0, r1, grid.rows), ("cols", c0, c1, grid.cols)):
            if lo > hi:
                raise src.error(f"expected [first, last] with first <= last, got [{lo}, {hi}]",
                                path + ("rect", axis))
            if hi >= size:
                raise src.error(f"{axis} {hi} is outside the workspace (it has {size} {axis}: 0..{size - 1})",
                                path + ("rect", axis))
        count = (r1 - r0 + 1) * (c1 - c0 + 1)
        if ws.ring:
            count = _count_rect_in_ring(grid, ws.ring, r0, r1, c0, c1)
            if count == 0:
                raise src.error("the rectangle holds no location of the polygon workspace", path)
        return Region(name, "rect", rows=(r0, r1), cols=(c0, c1), count=count)
    if "cells" in spec:
        cells = spec["cells"]
        if not cells:
            raise src.error("empty region: expected at least one cell", path + ("cells",))
        _check_cells_inside(src, cells, ws, path + ("cells",))
        unique = sorted({(int(r), int(c)) for r, c in cells})
        return Region(name, "cells", cells=unique, count=len(unique))
    if "polygon" in spec:
        ring = [(float(a), float(b)) for a, b in spec["polygon"]]
        _check_ring(src, ring, path + ("polygon",))
    else:
        ring = _geojson_ring(src, spec["geojson"], base, path + ("geojson",))
    count = _count_cells_in_ring(grid, ring, ws.ring)
    if count == 0:
        raise src.error("empty region: the polygon holds no location of the workspace", path)
    return Region(name, "polygon", ring=ring, count=count)


def _union(src: Located, name: str, members: list[str], regions: dict[str, Region], specs: dict,
           ws: Workspace) -> Region:
    path = ("regions", name, "union")
    for i, m in enumerate(members):
        if m not in specs:
            raise src.error(f"unknown region '{m}' (regions: {', '.join(specs)})", path + (i,))
        if m not in regions:
            raise src.error(f"region '{m}' is itself a union: expected plain regions", path + (i,))
    count = _union_count(ws, [regions[m] for m in members])
    return Region(name, "union", members=list(members), count=count)


def _union_count(ws: Workspace, parts: list[Region]) -> int:
    """Cells in a union of regions, counted on a mask over their bounding box."""
    if any(p.kind == "all" for p in parts):
        return ws.locations
    g = ws.grid
    boxes = [_bbox(g, p) for p in parts]
    r0, c0 = min(b[0] for b in boxes), min(b[2] for b in boxes)
    r1, c1 = max(b[1] for b in boxes), max(b[3] for b in boxes)
    mask = np.zeros((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
    for p in parts:
        if p.kind == "rect":
            mask[p.rows[0] - r0:p.rows[1] - r0 + 1, p.cols[0] - c0:p.cols[1] - c0 + 1] = True
        elif p.kind == "cells":
            cells = np.asarray(p.cells)
            mask[cells[:, 0] - r0, cells[:, 1] - c0] = True
        else:
            rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
            mask |= _cells_in_ring(g, p.ring, rr.ravel(), cc.ravel()).reshape(mask.shape)
    if ws.ring:
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        mask &= _cells_in_ring(g, ws.ring, rr.ravel(), cc.ravel()).reshape(mask.shape)
    return int(mask.sum())


def _bbox(g: Grid, p: Region) -> tuple[int, int, int, int]:
    if p.kind == "rect":
        return p.rows[0], p.rows[1], p.cols[0], p.cols[1]
    if p.kind == "cells":
        rows, cols = [c[0] for c in p.cells], [c[1] for c in p.cells]
        return min(rows), max(rows), min(cols), max(cols)
    rr, rc = _ring_local(g, p.ring)
    return (max(0, math.floor(float(np.min(rr)))), min(g.rows - 1, math.ceil(float(np.max(rr)))),
            max(0, math.floor(float(np.min(rc)))), min(g.cols - 1, math.ceil(float(np.max(rc)))))


def _check_cells_inside(src: Located, cells, ws: Workspace, path: tuple) -> None:
    arr = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    ok = ws.contains_cells(arr)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        r, c = cells[i]
        g = ws.grid
        why = (f"the workspace has rows 0..{g.rows - 1} and cols 0..{g.cols - 1}"
               if not (0 <= r < g.rows and 0 <= c < g.cols) else "its centre is outside the workspace polygon")
        raise src.error(f"cell [{r}, {c}] is outside the workspace ({why})", path + (i,))


def _check_ring(src: Located, ring, path: tuple) -> None:
    if len(ring) < 4:
        raise src.error(f"expected a closed ring of at least 4 points (3 corners and the first again), "
                        f"got {len(ring)}", path)
    if ring[0] != ring[-1]:
        raise src.error("open polygon: expected the last point to repeat the first "
                        f"({list(ring[0])}), got {list(ring[-1])}", path)


def _geojson_ring(src: Located, rel: str, base: Path, path: tuple) -> list[tuple[float, float]]:
    file = (base / rel) if not Path(rel).is_absolute() else Path(rel)
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or "not UTF-8 text"
        raise src.error(f"cannot read GeoJSON file '{rel}': {reason}", path) from None
    try:
        gj = json.loads(text)
    except json.JSONDecodeError as err:
        raise TaskError(f"malformed GeoJSON: {err.msg}", str(file), err.lineno, err.colno) from None
    geom = _single_polygon(gj)
    if geom is None:
        raise TaskError("expected GeoJSON holding exactly one Polygon (a Polygon geometry, a Feature, "
                        "or a FeatureCollection of one Feature)", str(file), 1, 1)
    try:
        outer = geom["coordinates"][0]
        ring = [(float(p[1]), float(p[0])) for p in outer]  # GeoJSON is [lon, lat]
    except (KeyError, IndexError, TypeError, ValueError):
        raise TaskError("malformed GeoJSON Polygon: expected coordinates [[[lon, lat], ...]]",
                        str(file), 1, 1) from None
    if len(ring) < 4 or ring[0] != ring[-1]:
        raise TaskError("open polygon: a GeoJSON ring must have at least 4 positions and end where "
                        "it starts", str(file), 1, 1)
    return ring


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


def _ring_local(grid: Grid, ring):
    east, north = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    return grid.to_grid(east, north)  # (row, col) continuous


def _cells_in_ring(grid: Grid, ring, rows, cols) -> np.ndarray:
    rr, rc = _ring_local(grid, ring)
    return points_in_polygon(np.asarray(cols) + 0.5, np.asarray(rows) + 0.5, rc, rr)


def _count_rect_in_ring(grid: Grid, ring, r0, r1, c0, c1, block: int = 1 << 20) -> int:
    # Blocks of rows keep memory bounded for 10^7-cell workspaces.
    total = 0
    cols = np.arange(c0, c1 + 1)
    rows_per_block = max(1, block // max(1, len(cols)))
    for start in range(r0, r1 + 1, rows_per_block):
        rows = np.arange(start, min(r1 + 1, start + rows_per_block))
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        total += int(_cells_in_ring(grid, ring, rr.ravel(), cc.ravel()).sum())
    return total


def _count_cells_in_ring(grid: Grid, ring, mask_ring=None) -> int:
    rr, rc = _ring_local(grid, ring)
    r0, r1 = max(0, math.floor(float(np.min(rr)))), min(grid.rows - 1, math.ceil(float(np.max(rr))))
    c0, c1 = max(0, math.floor(float(np.min(rc)))), min(grid.cols - 1, math.ceil(float(np.max(rc))))
    if r0 > r1 or c0 > c1:
        return 0
    if mask_ring is None:
        return _count_rect_in_ring(grid, ring, r0, r1, c0, c1)
    total = 0
    for r in range(r0, r1 + 1):
        cols = np.arange(c0, c1 + 1)
        rows = np.full_like(cols, r)
        inside = _cells_in_ring(grid, ring, rows, cols) & _cells_in_ring(grid, mask_ring, rows, cols)
        total += int(inside.sum())
    return total


# ---- cross references -------------------------------------------------------

def _check_references(src: Located, task: Task) -> None:
    doc, pattern = task.doc, task.pattern
    regions = task.regions
    for i, name in enumerate(doc.get("no_fly") or []):
        if name not in regions:
            raise src.error(f"unknown region '{name}' (regions: {', '.join(regions) or 'none'})", ("no_fly", i))
    sensors = doc.get("sensors") or {}
    wanted = {r: s for r, s in pattern.sensors.items() if not s.indexed_by}
    for role in sensors:
        if role not in wanted:
            hint = ", ".join(wanted) or "none"
            raise src.error(f"unknown sensor '{role}': pattern {pattern.name} has sensors: {hint}",
                            ("sensors", role), key=True)
    for role, need in wanted.items():
        if role not in sensors:
            raise src.error(f"missing sensor '{role}' (about {need.about}: {need.doc})",
                            ("sensors",) if "sensors" in doc else ())
        _check_sensor(src, task, role, sensors[role], need)
    actions = doc.get("actions") or {}
    for name in actions:
        if name not in pattern.actions:
            hint = ", ".join(pattern.actions) or "none"
            raise src.error(f"unknown action '{name}': pattern {pattern.name} has actions: {hint}",
                            ("actions", name), key=True)
    it = doc.get("iterator") or {}
    if it.get("sorter") == "given" and not it.get("order"):
        raise src.error("the given sorter needs an 'order': a list of [row, col] cells", ("iterator",))
    if it.get("order"):
        _check_cells_inside(src, it["order"], task.workspace, ("iterator", "order"))


def _check_sensor(src: Located, task: Task, role: str, spec: dict, need) -> None:
    path = ("sensors", role)
    if spec["about"] != need.about:
        raise src.error(f"sensor '{role}' must be about: {need.about} in pattern {task.pattern.name} "
                        f"({need.doc}), got about: {spec['about']}", path + ("about",))
    sources = [k for k in ("region", "adjacent_to", "scenario", "hook") if k in spec]
    allowed = ("region", "adjacent_to", "hook") if need.about == "next" else ("region", "scenario", "hook")
    if len(sources) != 1 or sources[0] not in allowed:
        raise src.error(f"expected exactly one source for a sensor about {need.about}: "
                        f"{', '.join(allowed)}", path)
    kind = sources[0]
    if spec.get("label") in KEYWORDS:
        raise src.error(f"label '{spec['label']}' is a word MTSA reserves; expected another label stem",
                        path + ("label",))
    if kind == "region" and spec["region"] not in task.regions:
        raise src.error(f"unknown region '{spec['region']}' (regions: {', '.join(task.regions) or 'none'})",
                        path + ("region",))
    if kind == "adjacent_to":
        other = (task.doc.get("sensors") or {}).get(spec["adjacent_to"])
        if not other or other.get("about") != "current":
            raise src.error(f"adjacent_to must name a sensor about current, got '{spec['adjacent_to']}'",
                            path + ("adjacent_to",))
    if kind == "scenario":
        sc = spec["scenario"]
        if "cells" in sc:
            _check_cells_inside(src, sc["cells"], task.workspace, path + ("scenario", "cells"))
        if "region" in sc and sc["region"] not in task.regions:
            raise src.error(f"unknown region '{sc['region']}'", path + ("scenario", "region"))
        if "cells" not in sc and "region" not in sc and not sc.get("appear_rate"):
            raise src.error("expected the scenario's 'cells' or 'region' (where it is), or an 'appear_rate'",
                            path + ("scenario",))


def _check_pattern_rules(src: Located, task: Task) -> None:
    """Run the pattern's own checks: Jinja expressions over the task document."""
    env = jinja2.Environment(undefined=jinja2.StrictUndefined)
    params = task.doc.get("parameters") or {}
    defaults = {k: v.get("default") for k, v in (task.pattern.parameters.get("properties") or {}).items()
                if "default" in v}
    context = {"task": task.doc, "parameters": {**defaults, **params},
               "rows": task.workspace.grid.rows, "cols": task.workspace.grid.cols}
    for check in task.pattern.checks:
        if not env.compile_expression(check["when"])(**context):
            continue
        path = tuple(p for p in check.get("path", "").split(".") if p)
        message = env.from_string(check.get("error") or check.get("warning")).render(**context)
        if "error" in check:
            raise src.error(message, path)
        line, col = src.where(path)
        task.warnings.append(f"{src.file}:{line}:{col}: warning: {message}")
    for key, sch in (task.pattern.parameters.get("properties") or {}).items():
        if sch.get("x-cells") and key in params:
            _check_cells_inside(src, params[key], task.workspace, ("parameters", key))
