"""Run a study on a Dask cluster. Here the cluster is local (two worker processes on
127.0.0.1); on a real one, pass its scheduler's address instead."""

from distributed import LocalCluster

from kinetrack.studies import make_study, run_study
from kinetrack.studies.executors import DaskExecutor

study = make_study(
    {
        "name": "dask-demo",
        "replicates": 2,
        "protocols": ["none", "pairwise"],
        "base": {"duration": 50.0},
        "sweeps": {"n_robots": [10, 20, 40]},
    }
)

if __name__ == "__main__":  # workers are separate processes: guard the entry point
    with LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        executor = DaskExecutor(scheduler=cluster.scheduler_address)
        table = run_study(study, "runs/dask-demo", executor, progress=False)
    print(table.groupby(["n_robots", "protocol"])["error"].mean().round(3))
