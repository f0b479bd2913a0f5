"""Write src/kinetrack/studies/bundled/heterogeneous.toml (run once; the file is committed).

Two groups on a 100 m arena, N = 40 in all: fast scouts (3 m/s) with short radios and
slow relays (1 m/s) whose radio reaches twice as far. At each coverage level the total
footprint sum(pi r_c,i^2) / A is the same for every split; the split is the number of
relays (0 and 40 are one-group teams).
"""

from __future__ import annotations

import math
from pathlib import Path

ARENA = 100.0
TEAM = 40
COVERAGE = (0.1, 0.2, 0.35, 0.6, 1.0, 1.7, 3.0)
RELAYS = (0, 10, 20, 30, 40)
RADIO_RATIO = 2.0
SCOUT = {"robot_speed": 3.0}
RELAY = {"robot_speed": 1.0}


def condition(coverage: float, relays: int) -> str:
    scouts = TEAM - relays
    weight = scouts + RADIO_RATIO**2 * relays
    r_scout = math.sqrt(coverage * ARENA**2 / (math.pi * weight))
    groups = []
    for name, count, radius, fields in (
        ("scouts", scouts, r_scout, SCOUT),
        ("relays", relays, RADIO_RATIO * r_scout, RELAY),
    ):
        if count:
            groups.append(
                f'{{ name = "{name}", count = {count}, comm_radius = {radius:.6f}, '
                f"robot_speed = {fields['robot_speed']} }}"
            )
    return "\n[[conditions]]\ngroups = [\n  " + ",\n  ".join(groups) + ",\n]\n"


def main() -> None:
    description = (
        f"Mixed teams at fixed footprint: {TEAM} robots, fast scouts (3 m/s) and slow relays "
        "(1 m/s) with twice the radio range, 0 to 40 relays, at coverage "
        f"{COVERAGE[0]} to {COVERAGE[-1]} (made by tools/make_heterogeneous.py)."
    )
    head = f'''name = "heterogeneous"
description = "{description}"
seed = 2026
replicates = 10
protocols = ["pairwise"]

[base]
arena_side = {ARENA}
n_robots = {TEAM}
sense_radius = 5.0
'''
    body = "".join(condition(c, r) for c in COVERAGE for r in RELAYS)
    out = Path(__file__).parents[1] / "src/kinetrack/studies/bundled/heterogeneous.toml"
    out.write_text(head + body)


if __name__ == "__main__":
    main()
