"""``iterplan experiment NAME``: the paper's experiments (section V-C, Fig. 4b-d, sorting rate)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from iterplan.experiments import EXPERIMENTS
from iterplan.experiments.runner import PAPER_CPU_SCALE, Settings, default_workers


@click.command("experiment")
@click.argument("name", type=click.Choice(list(EXPERIMENTS) + ["all"]))
@click.option("--quick", is_flag=True, help="Fewer sizes and runs (minutes, not an hour).")
@click.option("--tiny", is_flag=True, hidden=True, help="Smallest sizes (tests).")
@click.option("--workers", type=int, default=None, help="Worker processes for the simulation runs "
              "(default: the number of cores).")
@click.option("--cpu-scale", type=float, default=PAPER_CPU_SCALE, show_default=True,
              help="Slow-down of the runtime's computation in the paper mode (emulates the paper's Raspberry "
                   "Pi 3B+; see docs/results.md).")
@click.option("--as-is-cpu-scale", type=float, default=1.0, hidden=True,
              help="cpu_scale of iterplan as is (1: its real CPU time is charged; 0: deterministic, for tests).")
@click.option("-o", "--output", "outdir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("experiments"), show_default=True, help="Directory for the CSV, PNG and Markdown files.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--dask", "dask_address", metavar="ADDRESS", default=None,
              help="Run the missions on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786); "
                   "needs pip install 'iterplan[dask]'. Default: local worker processes.")
def experiment(name, quick, tiny, workers, cpu_scale, as_is_cpu_scale, outdir, quiet, dask_address) -> None:
    """Run experiment NAME (or all) and write NAME.csv, NAME.png and NAME.md into -o DIR."""
    from iterplan.experiments import get

    if os.environ.get("ITERPLAN_EXPERIMENT_TINY") == "1":
        tiny = True
    names = list(EXPERIMENTS) if name == "all" else [name]
    if dask_address:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise click.UsageError("--dask needs dask.distributed: pip install 'iterplan[dask]'") from None
    for n in names:
        settings = Settings(n, outdir, quick=quick or tiny, tiny=tiny, workers=workers or default_workers(),
                            cpu_scale=cpu_scale, as_is_cpu_scale=as_is_cpu_scale, progress=not quiet,
                            dask=dask_address)
        t0 = time.perf_counter()
        from iterplan.experiments.dask_jobs import DaskUnavailable

        try:
            out = get(n).run(settings)
        except DaskUnavailable as err:
            raise click.ClickException(str(err)) from None
        click.echo(f"{n}: {time.perf_counter() - t0:.0f} s; wrote "
                   + " ".join(str(out[k]) for k in ("csv", "png", "md")))


if __name__ == "__main__":  # pragma: no cover - `python -m iterplan.commands.experiment NAME`
    experiment(prog_name="iterplan experiment")
