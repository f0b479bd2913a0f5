"""Agents that come and go: a crowd crossing a plaza while one person walks around in it.

Each pedestrian enters at a random time at one edge, walks straight across at about
1.3 m/s and leaves at another edge, so it is logged for about a minute. The "target" is a
person who stays for the whole log. The replay says how well the crowd, passing what it
saw to whoever it meets, knows where that person is (docs/howto/come-and-go.md).

Run ``python examples/crowd.py`` (writes ``crowd.parquet`` here and replays it); the
benchmark ``benchmarks/bench_crowd.py`` uses :func:`crowd_log` at full size.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

SIDE = 80.0  # plaza side [m]


def _fold(values: np.ndarray, side: float) -> np.ndarray:
    """Unbounded coordinates folded into [0, side] (a walk reflected at the walls)."""
    period = np.mod(values, 2.0 * side)
    return np.where(period > side, 2.0 * side - period, period)


def _on_edge(edge: int, along: float) -> np.ndarray:
    """The point ``along`` [m] on edge 0 (x = 0), 1 (y = 0), 2 (x = L) or 3 (y = L)."""
    fixed = 0.0 if edge < 2 else SIDE
    return np.array([fixed, along] if edge % 2 == 0 else [along, fixed])


def crowd_log(
    path: str | Path,
    agents: int = 60,
    duration: float = 600.0,
    rate: float = 10.0,
    seed: int = 1,
) -> pd.DataFrame:
    """Write a crowd log (``t, id, x, y``; Parquet or CSV by suffix) and return it.

    ``agents`` pedestrians each cross the plaza once during ``duration`` [s]; every id
    is sampled at ``rate`` [Hz]; the target (id ``person``) walks the whole time."""
    rng = np.random.default_rng(seed)
    step = 1.0 / rate
    times = np.arange(0.0, duration + step / 2, step)
    heading = np.cumsum(rng.normal(0.0, 0.3 * np.sqrt(step), times.size)) + rng.uniform(0, 6.3)
    walk = np.cumsum(0.8 * step * np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)
    person = _fold(walk + rng.uniform(0.0, SIDE, 2), SIDE)
    frames = [pd.DataFrame({"t": times, "id": "person", "x": person[:, 0], "y": person[:, 1]})]
    entry_edge = rng.integers(0, 4, agents)  # left, bottom, right, top
    along = rng.uniform(0.0, SIDE, (agents, 2))
    for a in range(agents):
        ends = [_on_edge((entry_edge[a] + 2 * e) % 4, along[a, e]) for e in range(2)]
        start, stop = ends
        length = float(np.hypot(*(stop - start)))
        crossing = max(length / rng.uniform(1.1, 1.5), 10 * step)
        enter = rng.uniform(0.0, max(duration - crossing, step))
        stamps = np.arange(enter, min(enter + crossing, duration), step)
        share = ((stamps - enter) / crossing)[:, None]
        xy = start + (stop - start) * share
        frames.append(pd.DataFrame({"t": stamps, "id": f"p{a:04d}", "x": xy[:, 0], "y": xy[:, 1]}))
    frame = pd.concat(frames, ignore_index=True)
    path = Path(path)
    if path.suffix in (".parquet", ".pq"):
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return frame


if __name__ == "__main__":
    from kinetrack.replay.tracks import analyze_tracks

    log = Path("crowd.parquet")
    crowd_log(log)
    scenario, result, tracks = analyze_tracks(
        log, "person", {"comm_radius": 10.0, "sense_radius": 5.0}, dt=0.5, arena_side=SIDE
    )
    counts = tracks.replay.present_counts()
    print(
        f"{scenario.n_robots} pedestrians over {scenario.duration:g} s; on average "
        f"{counts.mean():.1f} in the plaza at once (at most {counts.max()})"
    )
    m = result.metrics
    print(
        f"AoI {m['aoi']:.1f} s, error {m['error']:.3f} d_max, informed "
        f"{m['informed_fraction']:.2f}, present {m['present_fraction']:.3f}"
    )
