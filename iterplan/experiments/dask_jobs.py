"""The experiments' missions on a Dask cluster (``iterplan experiment ... --dask ADDRESS``).

Without ``--dask`` the jobs run in local processes (``runner.run_jobs``). With it,
every job is submitted to the ``dask.distributed`` scheduler at ADDRESS
(``tcp://host:8786``, as ``dask scheduler`` prints) and the results are put back
in job order, so the CSV has the same rows as a local run: seeds come from
``runner.seed_for`` (experiment, point, run), never from the worker.

A worker on another machine cannot read the client's temporary files, so each
job carries the compiled plan and the controller as text (read once per file)
instead of their paths. Workers need iterplan installed (the same version) in
the environment ``dask worker`` runs in; ``pip install 'iterplan[dask]'`` brings
dask.distributed.
"""

from __future__ import annotations

from pathlib import Path


class DaskUnavailable(RuntimeError):
    """dask.distributed is not installed, or the scheduler cannot be reached."""


def portable(jobs: list[dict]) -> list[dict]:
    """The jobs with ``plan`` and ``controller`` paths replaced by the files' text."""
    texts: dict[str, str] = {}

    def text(path: str) -> str:
        if path not in texts:
            texts[path] = Path(path).read_text(encoding="utf-8")
        return texts[path]

    out = []
    for job in jobs:
        job = dict(job)
        for key in ("plan", "controller"):
            if key in job:
                job[f"{key}_text"] = text(job.pop(key))
        out.append(job)
    return out


def run_on_dask(fn, jobs: list, address: str, step=None) -> list:
    """``fn(job)`` for every job on the Dask scheduler at ``address``; results in job order.

    ``step()`` is called as each job finishes (a progress bar), in whatever order they finish.
    """
    try:
        from dask.distributed import Client, as_completed
    except ImportError:  # pragma: no cover - depends on the environment
        raise DaskUnavailable("--dask needs dask.distributed: pip install 'iterplan[dask]'") from None
    try:
        client = Client(address, timeout="30s")
    except (OSError, TimeoutError) as err:
        raise DaskUnavailable(f"cannot reach the Dask scheduler at {address}: {err}") from None
    with client:
        futures = client.map(fn, portable(jobs), pure=False)
        for _ in as_completed(futures):
            if step is not None:
                step()
        return client.gather(futures)
