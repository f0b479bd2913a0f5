"""Logs where every robot is present throughout, and the settings they are replayed with,
for ``tracks.json``: the numbers ``kinetrack tracks`` gave before presence (robots that
come and go) was added. Re-baseline only on purpose: ``python tracks_fixture.py``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
SETTINGS = [
    {},
    {"protocol": "flood", "link_success": 0.6},
    {"protocol": "oracle"},
    {"protocol": "none"},
    {"obs_noise": 1.0, "estimator": "constant_velocity"},
    {"bandwidth": 1},
    {"prior": "uniform"},
    {"prior": "briefed", "comm_radius": 15.0},
]
FILES = ("common.csv", "uneven.parquet")


def make_logs(folder: Path) -> None:
    """A 25-robot simulated run, logged on every step and on a random half of them."""
    from kinetrack import make_scenario
    from kinetrack.engine.run import Run
    from kinetrack.replay.tracks import write_tracks

    sc = make_scenario(duration=60.0, n_robots=25)
    run = Run(sc, 3, 0, 0, series=False)
    positions = [run.state.pos.copy()]
    while run.step < sc.n_steps:
        run.advance(1)
        positions.append(run.state.pos.copy())
    t, r, g = np.arange(sc.n_steps + 1) * sc.dt, np.array(positions), run.target_pos
    write_tracks(folder / FILES[0], t, r, g)
    chosen = np.random.default_rng(1).choice(len(t), len(t) // 2, replace=False)
    keep = np.union1d(np.sort(chosen), [0, len(t) - 1])
    write_tracks(folder / FILES[1], t[keep], r[keep], g[keep])


def compute(folder: Path) -> dict[str, dict]:
    from kinetrack.replay.tracks import analyze_tracks

    numbers = {}
    for name in FILES:
        for index, settings in enumerate(SETTINGS):
            for dt in (0.1, 0.25):
                result = analyze_tracks(folder / name, "target", settings, dt=dt)[1]
                numbers[f"{name}|{index}|{dt}"] = {
                    k: (None if v != v else float(v))
                    for k, v in result.metrics.items()
                    if k != "present_fraction"
                }
    return numbers


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        make_logs(Path(folder))
        (HERE / "tracks.json").write_text(json.dumps(compute(Path(folder)), indent=1) + "\n")
    sys.exit(0)
