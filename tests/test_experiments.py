"""`iterplan experiment NAME`: every experiment in its smallest (hidden --tiny) mode writes
well-formed CSV, PNG and Markdown; the same seeds give the same CSV with 1 and 2 workers;
the explicit-location encoding synthesises and refuses large workspaces. No timing
assertions: wall-clock columns are machine dependent (see runner.MACHINE_DEPENDENT)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from click.testing import CliRunner

from iterplan.commands.experiment import experiment
from iterplan.experiments import EXPERIMENTS
from iterplan.experiments.runner import CLOCK_COLUMNS, MACHINE_DEPENDENT, seed_for

REPO = Path(__file__).resolve().parents[1]

EXPECTED = {  # experiment -> (columns that must be present, minimum rows)
    "synthesis-scaling": ({"task", "encoding", "locations", "status", "seconds", "game_states"}, 8),
    "ordered-patrol-overhead": ({"mode", "sorter", "locations", "measured_time", "ideal_time",
                                 "overhead_percent", "seed"}, 3 * 2 * 2 + 3),
    "cover-overhead": ({"mode", "sorter", "targets", "overhead_percent", "ideal_time"}, 3 * 2 * 2 + 3 * 2),
    "cover-universe": ({"mode", "sorter", "locations", "measured_time"}, 3 * 2 * 2 + 3),
    "sorter-throughput": ({"sorter", "locations", "seconds", "rate"}, 3 * 2 * 2),
}


def run(args, tmp_path) -> Path:
    out = tmp_path / "out"
    res = CliRunner().invoke(experiment, [*args, "--tiny", "--quiet", "-o", str(out)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_experiment_writes_csv_png_md(name, tmp_path):
    args = [name, "--workers", "2"]
    if name != "synthesis-scaling":
        args += ["--as-is-cpu-scale", "0"]
    out = run(args, tmp_path)
    rows = read_csv(out / f"{name}.csv")
    columns, minimum = EXPECTED[name]
    assert columns <= set(rows[0]), set(rows[0])
    assert len(rows) >= minimum
    assert all(len(r) == len(rows[0]) and None not in r.values() for r in rows)
    png = (out / f"{name}.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and 10_000 < len(png) < 200_000
    md = (out / f"{name}.md").read_text()
    assert md.startswith("# ") and "\n| " in md and "|---" in md


def test_mission_rows_are_complete(tmp_path):
    out = run(["ordered-patrol-overhead", "--workers", "1", "--as-is-cpu-scale", "0", "--cpu-scale", "0"], tmp_path)
    rows = read_csv(out / "ordered-patrol-overhead.csv")
    assert {r["mode"] for r in rows} == {"iterplan", "paper"}
    assert {r["sorter"] for r in rows} == {"distance", "last", "random"}
    assert all(r["outcome"] == "done" and float(r["ideal_time"]) > 0 for r in rows)
    assert {r["skip_fast"] for r in rows if r["mode"] == "paper"} == {"False"}


def test_seeds_are_deterministic():
    assert seed_for("x", 1000, 3) == seed_for("x", 1000, 3)
    assert len({seed_for("x", p, k) for p in range(10) for k in range(10)}) == 100


@pytest.mark.parametrize("name", ["ordered-patrol-overhead", "cover-overhead"])
def test_same_csv_with_one_and_two_workers(name, tmp_path):
    """With no CPU time charged to the mission clock the deterministic columns match byte for byte."""
    base = [name, "--as-is-cpu-scale", "0", "--cpu-scale", "0"]
    one = read_csv(run(base + ["--workers", "1"], tmp_path / "1") / f"{name}.csv")
    two = read_csv(run(base + ["--workers", "2"], tmp_path / "2") / f"{name}.csv")
    assert len(one) == len(two)
    keep = [c for c in one[0] if c not in MACHINE_DEPENDENT]
    assert set(CLOCK_COLUMNS) & set(keep)
    assert [[r[c] for c in keep] for r in one] == [[r[c] for c in keep] for r in two]


def test_explicit_encoding_synthesises_and_refuses_large(tmp_path):
    from iterplan.cli import main
    from iterplan_compiler.explicit import render
    from iterplan_compiler.fsp import load_spec
    from iterplan_compiler.synthesis.api import solve

    small = {}
    for pattern in ("fire_patrol", "cover"):
        for r, c in ((1, 2), (2, 2), (2, 3)):
            res = solve(load_spec(render(r, c, list(range(r * c)), pattern), "x").synthesis_problem("C"))
            assert res.verdict == "realizable", (pattern, r, c)
            small[(pattern, r * c)] = res.stats["game_states"]
    assert small[("cover", 6)] > 3 * small[("cover", 4)]  # grows faster than the number of locations
    runner = CliRunner()
    res = runner.invoke(main, ["compile", str(REPO / "tasks" / "cover.yaml"), "--explicit", "-o", str(tmp_path)])
    assert res.exit_code == 2 and "limited to" in res.output
    task = tmp_path / "small.yaml"
    text = (REPO / "tasks" / "fire_patrol.yaml").read_text()
    text = text.replace("rows: 7 ", "rows: 3 ").replace("cols: 7 ", "cols: 3 ")
    text = text.replace("cells: [[2, 2], [5, 0], [5, 1], [4, 4], [4, 5], [3, 5]]", "cells: [[0, 1], [2, 2]]")
    text = text.replace("cells: [[5, 1]]", "cells: [[0, 1]]")
    task.write_text(text)
    res = runner.invoke(main, ["compile", str(task), "--explicit", "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    spec = (tmp_path / "fire_patrol.explicit.lts").read_text()
    assert "AT[8]" in spec and "VISITED_1" in spec and "VISITED_8" in spec
    assert solve(load_spec(spec, "x").synthesis_problem("C")).verdict == "realizable"
