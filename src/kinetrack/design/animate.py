"""Animation of one run: robots coloured by AoI, the target, sensing and communication
disks, encounter links, a clock, and live team AoI and error.

Uses matplotlib's animation writers: Pillow for GIF, ffmpeg for MP4 (when installed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kinetrack.config import ConfigError, Scenario, check_seed
from kinetrack.engine.simulate import iterate_run
from kinetrack.memory import require_memory, run_bytes
from kinetrack.outputs import check_output_file


def record_frames(scenario: Scenario, seed: int, every: int) -> dict[str, np.ndarray]:
    """Positions, ages and the engine's own team AoI and error every ``every`` steps."""
    pos, ages, target, times, aoi, error = [], [], [], [], [], []
    for run in iterate_run(scenario, seed, series=True):
        if run.step % every:
            continue
        k = run.step
        age = (k - np.maximum(run.state.stamp, 0)) * scenario.dt
        pos.append(run.state.pos.copy())
        ages.append(age)
        target.append(tuple(run.target_pos[k]))
        times.append(k * scenario.dt)
        team_aoi, team_error, _ = run.series[k - 1]
        aoi.append(team_aoi)
        error.append(team_error)
    return {
        "pos": np.array(pos),
        "age": np.array(ages),
        "target": np.array(target),
        "t": np.array(times),
        "aoi": np.array(aoi),
        "error": np.array(error),
    }


MAX_DEFAULT_FRAMES = 120


def animate(
    scenario: Scenario,
    out: str | Path,
    seed: int = 2026,
    every: int | None = None,
    fps: int = 20,
    dpi: int = 80,
) -> Path:
    """Write an animation of one run to ``out`` (``.gif`` or ``.mp4``).

    One frame every ``every`` steps (default: about ``MAX_DEFAULT_FRAMES`` frames in all;
    matplotlib renders roughly 4 frames per second here).
    """
    check_seed(seed)
    if every is None:
        every = max(1, -(-scenario.n_steps // MAX_DEFAULT_FRAMES))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    out = check_output_file(Path(out), (".gif", ".mp4"), "out")
    suffix = out.suffix.lower()
    frames_kept = -(-scenario.n_steps // max(every, 1))
    require_memory(
        "the animation",
        run_bytes(scenario, series=True) + frames_kept * scenario.n_robots * 24,
        "use fewer robots or a larger --every",
    )
    if every < 1:
        raise ConfigError(f"every must be >= 1 (got {every})")
    if fps < 1:
        raise ConfigError(f"fps must be >= 1 (got {fps})")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ConfigError(
            "writing .mp4 needs ffmpeg on PATH (not found); install ffmpeg or write a .gif"
        )
    frames = record_frames(scenario, seed, every)
    side = scenario.arena_side
    fig = plt.figure(figsize=(9, 5.2), dpi=dpi)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.2, 1))
    arena = fig.add_subplot(grid[:, 0])
    ax_aoi = fig.add_subplot(grid[0, 1])
    ax_err = fig.add_subplot(grid[1, 1])
    arena.set_xlim(0, side)
    arena.set_ylim(0, side)
    arena.set_aspect("equal")
    arena.set_xlabel("x [m]")
    arena.set_ylabel("y [m]")
    vmax = max(float(np.percentile(frames["age"], 95)), scenario.dt)
    robots = arena.scatter(
        frames["pos"][0, :, 0],
        frames["pos"][0, :, 1],
        c=frames["age"][0],
        cmap="cividis_r",
        vmin=0,
        vmax=vmax,
        s=22,
        zorder=3,
    )
    fig.colorbar(robots, ax=arena, label="AoI [s]", shrink=0.8)

    def disks(radius: float, **style) -> EllipseCollection:
        """One circle of ``radius`` [m] around every robot, in data units."""
        size = np.full(scenario.n_robots, 2 * radius)
        collection = EllipseCollection(
            size,
            size,
            np.zeros(scenario.n_robots),
            units="xy",
            offsets=frames["pos"][0],
            offset_transform=arena.transData,
            **style,
        )
        arena.add_collection(collection)
        return collection

    comm = disks(
        scenario.comm_radius, facecolors="none", edgecolors="#56B4E9", linewidths=0.4, alpha=0.6
    )
    sensing_disks = disks(
        scenario.sense_radius, facecolors="#999999", edgecolors="none", alpha=0.25
    )
    links = LineCollection([], colors="#009E73", linewidths=1.0, zorder=2)
    arena.add_collection(links)
    (target,) = arena.plot([], [], marker="*", ms=14, color="#D55E00", zorder=4, ls="")
    sensing = Circle((0, 0), scenario.sense_radius, fill=False, lw=1.0, color="#D55E00")
    arena.add_patch(sensing)
    arena.legend(
        handles=[
            Line2D([], [], marker="*", ls="", color="#D55E00", ms=10, label="target"),
            Patch(
                facecolor="#999999",
                alpha=0.25,
                label=f"sensing disk r_s = {scenario.sense_radius:g} m",
            ),
            Patch(
                facecolor="none",
                edgecolor="#56B4E9",
                label=f"comm. disk r_c = {scenario.comm_radius:g} m",
            ),
            Line2D([], [], color="#009E73", label="encounter link"),
        ],
        loc="lower right",
        fontsize=7,
        framealpha=0.8,
    )
    clock = arena.text(
        0.02,
        0.97,
        "",
        transform=arena.transAxes,
        va="top",
        fontsize=9,
        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
    )
    for ax, key, label in ((ax_aoi, "aoi", "team AoI [s]"), (ax_err, "error", "team error")):
        ax.set_xlim(0, scenario.duration)
        ax.set_ylim(0, max(float(frames[key].max()) * 1.1, 1e-6))
        ax.set_ylabel(label)
    ax_err.set_xlabel("t [s]")
    (aoi_line,) = ax_aoi.plot([], [], color="#0072B2")
    (err_line,) = ax_err.plot([], [], color="#D55E00")
    rc2 = scenario.comm_radius**2

    def draw(i: int):
        p = frames["pos"][i]
        robots.set_offsets(p)
        robots.set_array(frames["age"][i])
        comm.set_offsets(p)
        sensing_disks.set_offsets(p)
        d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
        a, b = np.nonzero(np.triu(d2 <= rc2, 1))
        links.set_segments(np.stack([p[a], p[b]], axis=1) if len(a) else [])
        target.set_data([frames["target"][i, 0]], [frames["target"][i, 1]])
        sensing.center = tuple(frames["target"][i])
        clock.set_text(
            f"t = {frames['t'][i]:.1f} s   AoI = {frames['aoi'][i]:.1f} s   "
            f"error = {frames['error'][i]:.3f}"
        )
        aoi_line.set_data(frames["t"][: i + 1], frames["aoi"][: i + 1])
        err_line.set_data(frames["t"][: i + 1], frames["error"][: i + 1])
        return robots, links, target, sensing, sensing_disks, clock, aoi_line, err_line

    fig.tight_layout()  # once: constrained layout on every frame is slow
    movie = animation.FuncAnimation(fig, draw, frames=len(frames["t"]), blit=False)
    writer = (
        animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".part" + suffix)
    movie.save(tmp, writer=writer)
    plt.close(fig)
    tmp.replace(out)
    return out
