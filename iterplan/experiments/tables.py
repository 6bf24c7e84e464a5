"""Markdown tables of the experiments' results (mean and 3 x SEM per point)."""

from __future__ import annotations

import math
from pathlib import Path

from .runner import group, mean_sem3


def fmt(v, digits: int = 1) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    return str(v)


def summary_table(rows, keys, metrics, digits: int = 1, headers=None) -> str:
    """One line per key tuple: n and, for every metric, mean ± 3 SEM."""
    head = list(headers or keys) + ["runs"] + [f"{m} (mean ± 3 SEM)" for m in metrics]
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]

    def sort_key(kv):
        return tuple(float(k) if _num(k) else str(k) for k in kv[0])

    for key, rs in sorted(group(rows, keys).items(), key=lambda kv: tuple(str(type(k)) for k in kv[0]) + sort_key(kv)):
        cells = [str(k) for k in key]
        n = 0
        vals = []
        for m in metrics:
            mean, e, n = mean_sem3([r[m] for r in rs])
            d = digits.get(m, 1) if isinstance(digits, dict) else digits
            vals.append(f"{fmt(mean, d)} ± {fmt(e, d)}" if n else "-")
        cells += [str(len(rs))] + vals
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _num(v) -> bool:
    try:
        float(v)
        return True
    except (TypeError, ValueError):
        return False


def write_md(path: Path, title: str, parts: list[str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# {title}\n\n" + "\n\n".join(parts) + "\n")
    return path
