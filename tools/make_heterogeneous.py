"""Write src/kinetrack/studies/bundled/heterogeneous.toml (run once; the file is committed).

Mixed teams of 20 robots: fast scouts (3 m/s) with short radios and slow relays (1 m/s)
whose radio reaches twice as far. Every split has the same total footprint
sum(pi r_c,i^2), that of 20 robots with r_c = 10 m; the split is the number of relays
(0 and 20 are one-group teams). Coverage Lambda = footprint / L^2 runs from 0.04 to 2.5
over the arena sides, as the factorial's does.
"""

from __future__ import annotations

import math
from pathlib import Path

TEAM = 20
FOOTPRINT_RADIUS = 10.0  # every split's footprint equals TEAM robots with this radius
ARENA_SIDES = (50.0, 75.0, 100.0, 150.0, 200.0, 300.0, 400.0)
RELAYS = (0, 5, 10, 15, 20)
RADIO_RATIO = 2.0
SPEEDS = {"scouts": 3.0, "relays": 1.0}


def condition(arena_side: float, relays: int) -> str:
    scouts = TEAM - relays
    r_scout = FOOTPRINT_RADIUS * math.sqrt(TEAM / (scouts + RADIO_RATIO**2 * relays))
    groups = []
    for name, count, radius in (
        ("scouts", scouts, r_scout),
        ("relays", relays, RADIO_RATIO * r_scout),
    ):
        if count:
            groups.append(
                f'{{ name = "{name}", count = {count}, comm_radius = {radius:.6f}, '
                f"robot_speed = {SPEEDS[name]} }}"
            )
    return (
        f"\n[[conditions]]\narena_side = {arena_side}\ngroups = [\n  "
        + ",\n  ".join(groups)
        + ",\n]\n"
    )


def main() -> None:
    description = (
        f"Mixed teams at fixed footprint: {TEAM} robots, fast scouts (3 m/s) and slow relays "
        "(1 m/s) with twice the radio range, 0 to 20 relays, on arenas of 50 to 400 m "
        "(coverage 0.04 to 2.5; docs/model.md section 15)."
    )
    head = f'''name = "heterogeneous"
description = "{description}"
seed = 2026
replicates = 10
protocols = ["pairwise"]

[base]
n_robots = {TEAM}
sense_radius = 5.0
'''
    body = "".join(condition(side, r) for side in ARENA_SIDES for r in RELAYS)
    out = Path(__file__).parents[1] / "src/kinetrack/studies/bundled/heterogeneous.toml"
    out.write_text(head + body)


if __name__ == "__main__":
    main()
