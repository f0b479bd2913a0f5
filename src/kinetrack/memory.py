"""Memory a run or a study needs, checked against what the machine has before anything is
allocated.

The estimates count the arrays the engine allocates (robot state and workspace, the
target's path, noise blocks, the optional series) and what a study keeps per run (its id
while it runs, its record when the table is finalised). They are deliberately generous;
a refusal names the estimate and the limit. ``KINETRACK_MEMORY_LIMIT`` (bytes, or with a
``K``/``M``/``G`` suffix) lowers the limit, for example on a shared machine.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

from kinetrack.errors import ConfigError

if TYPE_CHECKING:
    from kinetrack.config import Scenario

BYTES_PER_ROBOT = 480  # state, previous positions, cell-list workspace, estimates
BYTES_PER_ESTIMATE = 120  # each further target: estimate, stamp, hops and exchange workspace
BYTES_PER_CONTACT = 5 * 8  # one contact log entry (pair, start, end, open list)
BYTES_PER_TARGET_STEP = 64  # target positions and velocities, its turn draws, waypoints
BYTES_PER_SERIES_STEP = 3 * 8  # team AoI, error, informed fraction
BYTES_PER_SERIES_ROW = 6 * 8 * 3  # the long series table and its concatenation copies
BYTES_PER_RECORD = 2_000  # one run's record in a table, with its strings (two copies)
BYTES_PER_RUN_ID = 200  # one done run's id in the resume set
NOISE_DRAWS_PER_BLOCK = 1 << 19  # noise values the engine draws at a time: bounds memory for any N
FIXED_OVERHEAD = 64 << 20  # interpreter, numba and libraries, per process
BYTES_PER_WORKER = 160 << 20  # one spawned worker: interpreter, numpy, numba, the kernels
SMALL = 64 << 20  # below this, a request is not checked


def _parse_bytes(text: str) -> int:
    """``KINETRACK_MEMORY_LIMIT`` in bytes: a finite, positive count with an optional
    ``K``, ``M``, ``G`` or ``T`` suffix."""
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    shown = text.strip()[:40]
    text = text.strip().upper().removesuffix("B")
    scale = units.get(text[-1:], 1)
    number = text[:-1] if text[-1:] in units else text
    try:
        value = float(number) * scale
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 1):
        raise ConfigError(
            "KINETRACK_MEMORY_LIMIT must be a finite, positive byte count such as 4G or "
            f"512M (got {shown!r})"
        )
    return int(value)


def _address_space_left() -> int | None:
    """What ``ulimit -v`` (RLIMIT_AS) still lets this process map, if it is limited."""
    import resource

    import psutil

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    return max(0, soft - psutil.Process().memory_info().vms)


def _cgroup_limit() -> int | None:
    """What this process's cgroup still allows: its limit less its current use."""
    versions = (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
        ),
    )
    for limit_path, usage_path in versions:
        try:
            text = Path(limit_path).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 1 << 60:
            try:
                used = int(Path(usage_path).read_text().strip())
            except (OSError, ValueError):
                used = 0
            return max(0, int(text) - used)
    return None


def available_memory() -> int:
    """Bytes this process may still allocate: the machine's available memory, lowered by a
    cgroup limit, by the address space ``ulimit -v`` leaves, and by
    ``KINETRACK_MEMORY_LIMIT`` when set."""
    import psutil

    limits = [psutil.virtual_memory().available]
    for limit in (_cgroup_limit(), _address_space_left()):
        if limit is not None:
            limits.append(limit)
    if os.environ.get("KINETRACK_MEMORY_LIMIT"):
        limits.append(_parse_bytes(os.environ["KINETRACK_MEMORY_LIMIT"]))
    return min(limits)


def run_bytes(scenario: Scenario, series: bool = False, contacts: int = 0) -> int:
    """Estimated peak bytes of one run of ``scenario`` (with its series table and a
    contact log of ``contacts`` entries, if asked)."""
    n = scenario.n_robots
    k = scenario.n_targets
    steps = scenario.n_steps
    block_rows = max(1, min(steps, NOISE_DRAWS_PER_BLOCK // n))
    noise = 8 * block_rows * n * (1 + (2 * k if scenario.obs_noise > 0 else 0))
    total = BYTES_PER_ROBOT * n + BYTES_PER_ESTIMATE * n * (k - 1)
    total += k * BYTES_PER_TARGET_STEP * (steps + 1) + noise + BYTES_PER_CONTACT * contacts
    if series:
        total += (BYTES_PER_SERIES_STEP + BYTES_PER_SERIES_ROW) * steps
    return total


def describe_bytes(count: float) -> str:
    """``count`` bytes in a readable unit (``1.5 GiB``)."""
    for unit, scale in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{int(count)} B"


def require_memory(what: str, needed: int, hint: str = "") -> None:
    """Refuse (``ConfigError``) when ``needed`` bytes do not fit the available memory."""
    if needed < SMALL and not os.environ.get("KINETRACK_MEMORY_LIMIT"):
        return  # not worth asking the operating system
    limit = available_memory()
    if needed + FIXED_OVERHEAD > limit:
        raise ConfigError(
            f"{what} needs about {describe_bytes(needed)} of memory, more than the "
            f"{describe_bytes(limit)} available{'; ' + hint if hint else ''}"
        )


def check_simulation(
    scenario: Scenario, replicates: int, workers: int, series: bool = False
) -> None:
    """Refuse a :func:`~kinetrack.engine.simulate.simulate` call that cannot fit."""
    concurrent = run_bytes(scenario) * max(1, min(workers, replicates))
    kept = replicates * BYTES_PER_RECORD
    if series:
        kept += replicates * (BYTES_PER_SERIES_STEP + BYTES_PER_SERIES_ROW) * scenario.n_steps
    require_memory(
        f"a simulation of {replicates} replicates of N = {scenario.n_robots} robots over "
        f"{scenario.n_steps} steps",
        concurrent + kept,
        "use fewer robots, steps or replicates",
    )


def check_study(n_runs: int, largest_run: int, workers: int) -> None:
    """Refuse a study whose bookkeeping, worker processes or largest runs cannot fit."""
    needed = n_runs * (BYTES_PER_RUN_ID + BYTES_PER_RECORD)
    needed += workers * (largest_run + BYTES_PER_WORKER)
    require_memory(
        f"a study of {n_runs} runs on {workers} worker process{'es' if workers > 1 else ''}",
        needed,
        "use fewer workers, or split the study, or use fewer replicates",
    )
