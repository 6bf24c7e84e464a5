"""Cover task variants: k contiguous cells (rows of 10 cells, filled row by row, as the
shipped 61-cell field) in a rows x cols universe."""

from __future__ import annotations

from .runner import load_task

WIDTH = 10


def cells(k: int, rows: int, cols: int, anchor: tuple[int, int] | None = None) -> list[list[int]]:
    """k cells in rows of 10, centred in the universe, or from ``anchor`` (row, col) of the first."""
    width = min(WIDTH, cols)
    nrows = -(-k // width)
    r0 = max(0, (rows - nrows) // 2)
    c0 = max(0, (cols - width) // 2)
    if anchor is not None:
        r0, c0 = anchor
    out = [[r0 + i // width, c0 + i % width] for i in range(k)]
    assert out[-1][0] < rows, (k, rows, cols)
    return out


def cover_task(k: int, rows: int, cols: int, anchor: tuple[int, int] | None = None) -> dict:
    doc = load_task("cover")
    doc["workspace"]["grid"]["rows"], doc["workspace"]["grid"]["cols"] = rows, cols
    doc["regions"]["field"]["cells"] = cells(k, rows, cols, anchor)
    doc["name"] = f"cover_{k}_of_{rows * cols}"
    return doc
