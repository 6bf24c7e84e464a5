"""Child process of synthesis-scaling: load one spec, solve one composite, print JSON.

    python -m iterplan.experiments.synth_probe SPEC.lts COMPOSITE

The parent sets the time and memory limits; this prints seconds (load_spec + solve),
the verdict, plant and game states and the peak resident memory.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path


def main() -> None:
    from iterplan_compiler.fsp import load_spec
    from iterplan_compiler.synthesis.api import solve

    text = Path(sys.argv[1]).read_text()
    t0 = time.perf_counter()
    spec = load_spec(text, sys.argv[1])
    res = solve(spec.synthesis_problem(sys.argv[2]), explain_failure=False)
    dt = time.perf_counter() - t0
    print(json.dumps({"seconds": dt, "verdict": res.verdict, "plant_states": res.stats.get("plant_states"),
                      "game_states": res.stats.get("game_states"),
                      "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


if __name__ == "__main__":
    main()
