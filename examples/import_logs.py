"""Import robot logs: write a ROS 2 bag (here from a simulated run, standing in for your
recording), then replay it through sensing and exchange."""

from pathlib import Path

import numpy as np

from kinetrack import iterate_run, make_scenario
from kinetrack.replay.bags import write_bag
from kinetrack.replay.tracks import analyze_tracks

scenario = make_scenario(n_robots=8, duration=30.0)
robots, target = [], []
for run in iterate_run(scenario, seed=7):
    robots.append(run.state.pos.copy())
    target.append(run.target_pos[run.step].copy())
robots, target = np.array(robots), np.array(target)
times_ns = 1_700_000_000 * 10**9 + np.arange(len(robots), dtype=np.int64) * 100_000_000
topics = {f"/robot{i}/odom": robots[:, i] for i in range(scenario.n_robots)}
topics["/target/pose"] = target
bag = Path("team_log")
if not bag.exists():
    write_bag(bag, times_ns, topics, msgtype="nav_msgs/msg/Odometry", storage="mcap")

replayed, result, tracks = analyze_tracks(
    bag,
    None,
    {"comm_radius": 10.0, "sense_radius": 5.0},
    dt=0.1,
    arena_side=100.0,
    robots=["/robot*/odom"],
    target="/target/pose",
)
print(f"{replayed.n_robots} robots over {replayed.duration:g} s")
print(f"AoI {result.metrics['aoi']:.2f} s, error {result.metrics['error']:.3f} d_max")
