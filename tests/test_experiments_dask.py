"""`iterplan experiment ... --dask ADDRESS`: the same rows as a local run, on a LocalCluster."""

from __future__ import annotations

import pytest
from test_experiments import read_csv, run

from iterplan.experiments.runner import MACHINE_DEPENDENT

distributed = pytest.importorskip("dask.distributed", reason="dask.distributed is not installed "
                                  "(pip install '.[dask]')")


@pytest.fixture(scope="module")
def scheduler():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=40)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_dask_run_has_the_rows_of_a_local_run(scheduler, tmp_path):
    name = "cover-overhead"
    base = [name, "--as-is-cpu-scale", "0", "--cpu-scale", "0"]
    local = read_csv(run(base + ["--workers", "1"], tmp_path / "local") / f"{name}.csv")
    remote = read_csv(run(base + ["--dask", scheduler], tmp_path / "dask") / f"{name}.csv")
    assert len(local) == len(remote) > 0
    keep = [c for c in local[0] if c not in MACHINE_DEPENDENT]
    assert [[r[c] for c in keep] for r in local] == [[r[c] for c in keep] for r in remote]
    assert all(r["outcome"] == "done" for r in remote)


def test_jobs_carry_the_files_not_their_paths(tmp_path):
    from iterplan.experiments.dask_jobs import portable

    plan, ctrl = tmp_path / "p.json", tmp_path / "c.json"
    plan.write_text("{}")
    ctrl.write_text('{"x": 1}')
    jobs = portable([{"plan": str(plan), "controller": str(ctrl), "seed": k} for k in range(3)])
    assert all(j["plan_text"] == "{}" and j["controller_text"] == '{"x": 1}' for j in jobs)
    assert not any("plan" in j or "controller" in j for j in jobs)
