"""The paper's studies (MODEL.md section 7)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

FACTORIAL_LEVELS: dict[str, tuple[float, ...]] = {
    "n_robots": (10, 20, 40, 80),
    "arena_side": (50.0, 100.0, 150.0, 200.0),
    "comm_radius": (5.0, 10.0, 15.0, 20.0),
    "target_speed": (0.5, 1.0, 2.0, 4.0),
}


def factorial_levels() -> Iterator[dict[str, float]]:
    """The factorial's 256 conditions, N slowest and v_t fastest."""
    names = list(FACTORIAL_LEVELS)
    for combo in itertools.product(*FACTORIAL_LEVELS.values()):
        yield dict(zip(names, combo, strict=True))
