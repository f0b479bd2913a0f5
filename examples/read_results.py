"""Read a study's results with pandas, polars or DuckDB: every store is Parquet."""

import duckdb
import polars as pl

import kinetrack
from kinetrack.analysis.tables import condition_means
from kinetrack.studies import make_study, run_study

study = make_study(
    {
        "name": "readers",
        "replicates": 3,
        "base": {"duration": 40.0},
        "grid": {"n_robots": [10, 40], "comm_radius": [5.0, 15.0]},
    }
)

if __name__ == "__main__":
    run_study(study, "runs/readers", workers=1, progress=False)

    runs = kinetrack.load_results("runs/readers")  # pandas, one row per run
    print(condition_means(runs)[["n_robots", "comm_radius", "error", "error_se"]])

    lazy = pl.scan_parquet("runs/readers/results.parquet")  # polars
    print(lazy.group_by("n_robots").agg(pl.col("aoi").mean()).sort("n_robots").collect())

    print(  # DuckDB, straight from the file
        duckdb.sql(
            "SELECT comm_radius, avg(coverage) AS lambda, avg(error) AS error "
            "FROM 'runs/readers/results.parquet' GROUP BY comm_radius ORDER BY comm_radius"
        )
    )
