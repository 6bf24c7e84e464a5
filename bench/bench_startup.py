"""Start-up of the ``iterplan`` command line: whole-process time per command, and what it imports.

    .venv/bin/python bench/bench_startup.py                    # every command, 10 runs each
    .venv/bin/python bench/bench_startup.py --repeat 20 --only synth
    .venv/bin/python bench/bench_startup.py --baseline /tmp/old-checkout   # the same commands on another tree

Each command runs in a fresh process, as a user types it: the ``iterplan`` console script next to
this interpreter (``python -c 'from iterplan.cli import main; main()'`` without one). One warm-up
run per command fills the caches every later run finds (``.pyc`` files, the FSP parser's tables).
The tables give the wall-clock time and the CPU time (user + system) of the child, the best and
the median of ``--repeat`` runs: on a loaded machine the CPU time is the steadier figure.

Then, for each command, one run under ``python -X importtime``: how many modules it loads, whether
it loads pymavlink, matplotlib or the simulators (``compile``, ``validate`` and ``synth`` must not;
``tests/test_cli.py`` checks it), and the packages whose imports cost most (self time,
summed per top-level package; ``-X importtime`` itself slows imports down by about a third).

The commands run the ``iterplan`` installed in this interpreter's environment ("installed").
``--baseline DIR`` also runs them with ``PYTHONPATH=DIR`` (a checkout of another commit, e.g.
``git worktree add /tmp/old main``), interleaved run by run, so that the two are measured on the
same machine at the same moment. The baseline's package data (patterns, templates) still come
from the installed package, so use an editable install (``pip install -e .``) of a tree whose
patterns and templates are the baseline's.

``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment: with it, Python compiles
every module of an editable install again at every start, which no user's installation does.
Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import collections
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TASK = REPO / "tasks" / "fire_patrol.yaml"
HEAVY = ("pymavlink", "matplotlib", "iterplan.simulators")


def commands(out: Path) -> dict[str, list[str]]:
    """The command lines measured, by name."""
    return {
        "--help": ["--help"],
        "patterns": ["patterns"],
        "validate": ["validate", str(TASK)],
        "compile": ["compile", str(TASK), "-o", str(out)],
        "synth": ["synth", str(TASK), "-o", str(out)],
        "fly --help": ["fly", "--help"],
    }


def launcher() -> list[str]:
    """How a user starts iterplan with this interpreter."""
    script = Path(sys.executable).parent / "iterplan"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from iterplan.cli import main; sys.argv[0] = 'iterplan'; main()"]


def environment(pythonpath: str | None) -> dict[str, str]:
    """The children's environment: bytecode written, the tree under test first on the path."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    return env


def run_once(argv: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float, int]:
    """(wall seconds, CPU seconds of the child, exit code) of one run."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    return wall, usage.ru_utime + usage.ru_stime, os.waitstatus_to_exitcode(status)


def import_profile(args: list[str], env: dict[str, str], cwd: Path) -> tuple[int, list[str], list[tuple[str, float]]]:
    """(modules loaded, heavy modules loaded, [(top-level package, self ms)] most costly first)."""
    code = "import sys; from iterplan.cli import main; sys.argv[0] = 'iterplan'; main()"
    # cwd is not the repository: `python -c` puts the working directory first on sys.path
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code, *args], env=env, cwd=cwd,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    cost: collections.Counter[str] = collections.Counter()
    names = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        self_us, _, name = line[len("import time:"):].split("|")
        name = name.strip()
        names.append(name)
        top = name.split(".")[0]
        if top in ("iterplan", "iterplan_compiler", "runtime"):
            top = ".".join(name.split(".")[:2])
        cost[top] += int(self_us) / 1000
    heavy = sorted({h for h in HEAVY for n in names if n == h or n.startswith(h + ".")})
    return len(names), heavy, cost.most_common()


def timing_table(trees: dict[str, str | None], cmds: dict[str, list[str]], repeat: int, cwd: Path) -> None:
    """Best and median wall and CPU time per command and tree, runs interleaved."""
    base = launcher()
    envs = {tree: environment(path) for tree, path in trees.items()}
    samples = {(tree, name): [] for tree in trees for name in cmds}
    for tree in trees:  # warm-up: .pyc files and the parser cache
        for args in cmds.values():
            run_once(base + args, envs[tree], cwd)
    codes = {}
    for _ in range(repeat):
        for name, args in cmds.items():
            for tree in trees:
                wall, cpu, code = run_once(base + args, envs[tree], cwd)
                samples[tree, name].append((wall, cpu))
                codes[tree, name] = code
    print(f"Whole-process time, {repeat} runs each (ms; load average {os.getloadavg()[0]:.1f} at the end)\n")
    print("| command | tree | exit | wall best | wall median | CPU best | CPU median |")
    print("|---|---|---|---|---|---|---|")
    for name in cmds:
        for tree in trees:
            walls = [w for w, _ in samples[tree, name]]
            cpus = [c for _, c in samples[tree, name]]
            print(f"| `iterplan {name}` | {tree} | {codes[tree, name]} | {min(walls) * 1000:.0f} | "
                  f"{statistics.median(walls) * 1000:.0f} | {min(cpus) * 1000:.0f} | "
                  f"{statistics.median(cpus) * 1000:.0f} |")
    print()


def import_table(trees: dict[str, str | None], cmds: dict[str, list[str]], top: int, cwd: Path) -> None:
    """Modules loaded per command, the heavy ones among them, and the costliest packages."""
    print("Imports, one run under `python -X importtime` (self time in ms, summed per package)\n")
    print("| command | tree | modules | pymavlink / matplotlib / simulators | costliest imports |")
    print("|---|---|---|---|---|")
    for name, args in cmds.items():
        for tree, path in trees.items():
            count, heavy, cost = import_profile(args, environment(path), cwd)
            costly = ", ".join(f"{pkg} {ms:.0f}" for pkg, ms in cost[:top])
            print(f"| `iterplan {name}` | {tree} | {count} | {', '.join(heavy) or 'none'} | {costly} |")
    print()


def main() -> None:
    """Parse the options and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=10, help="runs per command (default 10)")
    ap.add_argument("--only", nargs="*", default=None, help="command names, e.g. synth validate")
    ap.add_argument("--baseline", metavar="DIR", help="also measure the tree in DIR (PYTHONPATH=DIR)")
    ap.add_argument("--top", type=int, default=6, help="packages listed per command (default 6)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cmds = commands(Path(tmp))
        if args.only:
            cmds = {k: v for k, v in cmds.items() if k in args.only or k.lstrip("-") in args.only}
        trees: dict[str, str | None] = {"installed": None}
        if args.baseline:
            trees["baseline"] = str(Path(args.baseline).resolve())
        timing_table(trees, cmds, args.repeat, Path(tmp))
        import_table(trees, cmds, args.top, Path(tmp))


if __name__ == "__main__":
    main()
