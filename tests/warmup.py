"""Compile the engine's kernels once before the test workers start (``python warmup.py
PART``; tests/conftest.py runs the parts side by side).

numba's ``cache=True`` keeps what it compiles, but in a fresh clone nothing is cached, and
two pytest-xdist workers that reach the same kernel together would both compile it. Each
part runs tiny scenarios that reach a disjoint set of kernels; the results are not used.
"""

from __future__ import annotations

import sys

PARTS = {
    "paper": [
        {},
        {"protocol": "flood"},
        {"protocol": "none", "target_motion": "billiard"},
        {"protocol": "oracle", "target_motion": "waypoint", "robot_motion": "lawnmower"},
        {"obs_noise": 1.0, "estimator": "constant_velocity", "prior": "briefed"},
    ],
    "options": [
        {"n_targets": 2, "bandwidth": 1},
        {"link_success": 0.5, "robot_motion": "rendezvous"},
        {"groups": [{"name": "a", "count": 4}, {"name": "b", "count": 4, "robot_speed": 1.0}]},
    ],
    "maps": [
        {"map_name": "cave"},
        {"map_name": "cave", "line_of_sight": True, "robot_motion": "lawnmower"},
        {"map_name": "office", "robot_motion": "rendezvous", "target_motion": "waypoint"},
    ],
}


def main(part: str) -> None:
    from kinetrack import make_scenario, simulate_run
    from kinetrack.engine import plan as engine_plan

    for fields in PARTS[part]:
        scenario = make_scenario({"n_robots": 8, "duration": 1.0, **fields})
        simulate_run(scenario, seed=1, series=True)
        simulate_run(scenario, seed=1, contacts=True, hop_counts=True)
    if part == "paper":  # large teams kept in cell order, at a small size
        engine_plan.SORT_THRESHOLD = 1
        simulate_run(make_scenario({"n_robots": 8, "duration": 1.0}), seed=1)


if __name__ == "__main__":
    main(sys.argv[1])
