"""Figures drawn like the paper's Fig. 4: mean per point, error bars of three
standard errors of the mean; iterplan as is in solid lines, the paper mode dashed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .runner import group, mean_sem3  # noqa: E402

COLORS = {"distance": "tab:blue", "last": "tab:red", "random": "tab:green", "euclidean": "tab:purple",
          "iterator": "tab:blue", "explicit": "tab:red"}
STYLES = {"iterplan": ("-", "o"), "paper": ("--", "s"), "iterator": ("-", "o"), "explicit": ("--", "s")}


def series_plot(ax, rows, x, y, series=("mode", "sorter"), label=None, logx=False, logy=False):
    """One line per series key: mean of y against x with 3-SEM error bars."""
    for key, rs in sorted(group(rows, series).items(), key=lambda kv: str(kv[0])):
        pts = []
        for xv, g in group(rs, (x,)).items():
            m, e, n = mean_sem3([r[y] for r in g])
            if n:
                pts.append((float(xv[0]), m, e))
        if not pts:
            continue
        pts.sort()
        words = [w for k in key for w in str(k).split()]
        mode = next((w for w in words if w in STYLES), "iterplan")
        ls, mk = STYLES[mode]
        color = next((COLORS[w] for w in (str(key[-1]), *words[::-1]) if w in COLORS), None)
        ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], ls=ls, marker=mk,
                    ms=4, capsize=3, color=color, label=label(key) if label else " ".join(map(str, key)))
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)


def save(fig, path: Path, note: str = "") -> Path:
    if note:
        fig.text(0.01, 0.005, note, fontsize=6.5, va="bottom", ha="left", color="0.3", wrap=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def figure(ncols: int = 1, width: float = 6.4):
    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols / (1.4 if ncols > 1 else 1), 4.4), squeeze=False)
    fig.subplots_adjust(bottom=0.2, wspace=0.3)
    return fig, list(axes[0])
