"""What memory this process may still use, and the one refusal when a request does not
fit: the machine's available memory, lowered by the cgroup's limit less its use, by the
address space ``ulimit -v`` (RLIMIT_AS) leaves, and by ``KINETRACK_MEMORY_LIMIT``.

It depends on nothing else of kinetrack's but its error type, so every layer (the map
grids as the engine's estimates) can ask it before it allocates.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from kinetrack.errors import ConfigError

FIXED_OVERHEAD = 64 << 20  # interpreter, numba and libraries, per process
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
