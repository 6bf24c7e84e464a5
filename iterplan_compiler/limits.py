"""The caps on what a task may ask for, each documented and each with an override.

A cap turns a mistake (``rows: 1e23``) or a hostile file (an alias bomb, a
FIFO, ``/dev/zero``) into one located message instead of a hang, a crash or
gigabytes of memory. Each cap is read when it is used, so an environment
variable set by the user raises it:

====================  =============================  ==========================================
cap                   default                        override
====================  =============================  ==========================================
cells of a workspace  10^8 (grid or bounding grid)   ``ITERPLAN_MAX_CELLS``
polygon vertices      10^5 per ring                  ``ITERPLAN_MAX_VERTICES``
task file size        16 MiB                         ``ITERPLAN_MAX_TASK_BYTES``
GeoJSON file size     64 MiB                         ``ITERPLAN_MAX_GEOJSON_BYTES``
YAML nodes            20 x the file's size in bytes  (an alias may repeat a part, not explode it)
YAML nesting depth    64                             none: no task nests deeper than 6
====================  =============================  ==========================================
"""

from __future__ import annotations

from runtime.errors import InputError
from runtime.safe_files import MIB, limit_from_env

from .errors import TaskError

DEFAULT_MAX_CELLS = 10**8
DEFAULT_MAX_VERTICES = 10**5
DEFAULT_MAX_TASK_BYTES = 16 * MIB
DEFAULT_MAX_GEOJSON_BYTES = 64 * MIB
YAML_NODES_PER_BYTE = 20
YAML_MIN_NODES = 10_000
YAML_MAX_DEPTH = 64


def _cap(name: str, default: int) -> int:
    try:
        return limit_from_env(name, default)
    except InputError as err:  # the compiler's commands report TaskErrors
        raise TaskError(err.message) from None


def max_cells() -> int:
    """Cells a workspace may have (its grid, or the bounding grid of its polygon)."""
    return _cap("ITERPLAN_MAX_CELLS", DEFAULT_MAX_CELLS)


def max_vertices() -> int:
    """Vertices a polygon ring (a region's ``polygon`` or a GeoJSON ring) may have."""
    return _cap("ITERPLAN_MAX_VERTICES", DEFAULT_MAX_VERTICES)


def max_task_bytes() -> int:
    """Bytes a task file may have."""
    return _cap("ITERPLAN_MAX_TASK_BYTES", DEFAULT_MAX_TASK_BYTES)


def max_geojson_bytes() -> int:
    """Bytes a GeoJSON file may have."""
    return _cap("ITERPLAN_MAX_GEOJSON_BYTES", DEFAULT_MAX_GEOJSON_BYTES)


def yaml_node_budget(text_bytes: int) -> int:
    """YAML nodes a document of ``text_bytes`` may expand to (aliases included): linear in its size."""
    return max(YAML_MIN_NODES, YAML_NODES_PER_BYTE * text_bytes)
