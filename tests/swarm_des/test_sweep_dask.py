"""Sweeps on Dask distributed: the same rows as the process pool, results back to the client."""

import pytest

pytest.importorskip("distributed")

import swarm_des  # noqa: E402
from swarm_des.experiment import close_client, dask_client, plan, run_sweep  # noqa: E402

PROVENANCE = ["wall_s"]  # the only column allowed to differ between executors


@pytest.mark.slow
def test_local_cluster_gives_the_process_pool_rows(tmp_path):
    from distributed import Client, LocalCluster

    grid = {"loss": [0.0, 0.2]}
    pool = swarm_des.sweep("gossip", grid=grid, seeds=2, robots=12, workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            on_dask = swarm_des.sweep("gossip", grid=grid, seeds=2, robots=12, executor=client,
                                      out=tmp_path / "D", batch=2)  # fmt: skip
            assert client.status == "running"  # a client we were given stays open
    assert list(on_dask.columns) == list(pool.columns)
    assert on_dask.drop(columns=PROVENANCE).equals(pool.drop(columns=PROVENANCE))
    assert (tmp_path / "D" / "results.parquet").is_file()  # written by the client


@pytest.mark.slow
def test_dask_local_client_is_closed():
    client = dask_client(local_workers=1)
    records = run_sweep(plan("gossip", grid={"robots": [8]}, seeds=1), client=client)
    close_client(client)
    assert client.status == "closed"
    assert records[0]["status"] == "ok"
