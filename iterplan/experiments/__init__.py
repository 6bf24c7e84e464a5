"""The paper's experiments (section V-C and Fig. 4) as ``iterplan experiment NAME``.

One module per experiment; each has ``run(settings) -> dict of written paths``.
"""

EXPERIMENTS = {
    "synthesis-scaling": "synthesis_scaling",
    "ordered-patrol-overhead": "ordered_patrol_overhead",
    "cover-overhead": "cover_overhead",
    "cover-universe": "cover_universe",
    "sorter-throughput": "sorter_throughput",
}


def get(name: str):
    import importlib

    return importlib.import_module(f"{__name__}.{EXPERIMENTS[name]}")
