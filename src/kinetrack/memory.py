"""Memory a run or a study needs, checked against what the machine has before anything is
allocated.

The estimates count the arrays the engine allocates (per robot, from the field list of
:mod:`kinetrack.engine.fields`, in :func:`kinetrack.engine.plan.run_bytes`; the target's
path, noise blocks, the optional series) and what a study keeps per run (its id
while it runs, its record when the table is finalised). They are deliberately generous;
a refusal names the estimate and the limit. ``KINETRACK_MEMORY_LIMIT`` (bytes, or with a
``K``/``M``/``G`` suffix) lowers the limit, for example on a shared machine.
"""

from __future__ import annotations

from kinetrack.resources import (  # noqa: F401  (the public home of these names is here too)
    FIXED_OVERHEAD,
    SMALL,
    available_memory,
    describe_bytes,
    require_memory,
)

BYTES_PER_CONTACT = 5 * 8  # one contact log entry (pair, start, end, open list)
BYTES_PER_TARGET_STEP = 64  # target positions and velocities, its turn draws, waypoints
BYTES_PER_SERIES_STEP = 3 * 8  # team AoI, error, informed fraction
BYTES_PER_SERIES_ROW = 6 * 8 * 3  # the long series table and its concatenation copies
BYTES_PER_RECORD = 2_000  # one run's record in a table, with its strings (two copies)
BYTES_PER_RUN_ID = 200  # one done run's id in the resume set
NOISE_DRAWS_PER_BLOCK = 1 << 19  # noise values the engine draws at a time: bounds memory for any N
BYTES_PER_WORKER = 160 << 20  # one spawned worker: interpreter, numpy, numba, the kernels


def check_study(n_runs: int, largest_run: int, workers: int) -> None:
    """Refuse a study whose bookkeeping, worker processes or largest runs cannot fit."""
    needed = n_runs * (BYTES_PER_RUN_ID + BYTES_PER_RECORD)
    needed += workers * (largest_run + BYTES_PER_WORKER)
    require_memory(
        f"a study of {n_runs} runs on {workers} worker process{'es' if workers > 1 else ''}",
        needed,
        "use fewer workers, or split the study, or use fewer replicates",
    )
