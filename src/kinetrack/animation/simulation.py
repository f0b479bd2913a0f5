"""Animation of one run: robots coloured by AoI, the target, sensing and communication
disks, encounter links, a clock, and live team AoI and error.

Frames are drawn by blitting (the static figure once, then only the moving artists) and
written with Pillow (GIF, one 64-colour palette) or imageio-ffmpeg (MP4, H.264; its
wheel ships ffmpeg).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from kinetrack.config import ConfigError, Scenario, check_seed
from kinetrack.engine.plan import run_bytes
from kinetrack.engine.simulate import iterate_run
from kinetrack.memory import require_memory
from kinetrack.outputs import atomic_path, check_output_file


def record_frames(scenario: Scenario, seed: int, every: int) -> dict[str, np.ndarray]:
    """Positions, ages, the links that can carry an exchange (in range, and with
    ``line_of_sight`` in clear sight) and the engine's own team AoI and error every
    ``every`` steps."""

    pos, ages, target, times, aoi, error, links = [], [], [], [], [], [], []
    for run in iterate_run(scenario, seed, series=True):
        if run.step % every:
            continue
        k = run.step
        age = (k - np.maximum(run.state.stamp, 0)) * scenario.dt
        p = run.state.pos.copy()
        links.append(_links(scenario, p))
        pos.append(p)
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
        "links": links,
    }


def _links(scenario: Scenario, p: np.ndarray) -> np.ndarray:
    """(L, 2, 2) segments between robots in range (and, with line of sight, in clear
    sight) at positions ``p`` (N, 2); NaN rows (absent robots) have none."""
    from scipy.spatial import cKDTree

    from kinetrack.models.sight import segments_clear

    radius = np.array([g.comm_radius for g in scenario.team_groups for _ in range(g.count)])
    grid = scenario.occupancy
    placed = np.flatnonzero(np.isfinite(p).all(axis=1))
    # candidates from a k-d tree (memory in the pairs, not N^2), a hair wider than the
    # largest radius; then the exact rule, d^2 <= min(r_i, r_j)^2, in (a, b) order
    pairs = cKDTree(p[placed]).query_pairs(radius.max() * (1 + 1e-9), output_type="ndarray")
    a, b = placed[pairs].T if len(pairs) else (np.zeros(0, int),) * 2  # each pair i < j
    keep = ((p[a] - p[b]) ** 2).sum(-1) <= np.minimum(radius[a], radius[b]) ** 2
    order = np.lexsort((b[keep], a[keep]))
    a, b = a[keep][order], b[keep][order]
    if scenario.line_of_sight and grid is not None and len(a):
        clear = segments_clear(grid.occupied, grid.resolution, p[a], p[b])
        a, b = a[clear], b[clear]
    return np.stack([p[a], p[b]], axis=1)


MAX_DEFAULT_FRAMES = 120
FIGURE_SIZE = (9, 5.2)
"""An animation's figure [inches]; a GIF keeps every frame, one byte a pixel, until it is
written."""


def animate(
    scenario: Scenario,
    out: str | Path,
    seed: int = 2026,
    every: int | None = None,
    fps: int = 20,
    dpi: int = 80,
    record: Callable[[Scenario, int, int], dict[str, np.ndarray]] | None = None,
    title: str | None = None,
) -> Path:
    """Write an animation of one run to ``out`` (``.gif`` or ``.mp4``; ``.png`` writes its
    last frame as a still). ``record(scenario,
    seed, every)`` gives the frames (default :func:`record_frames`, a simulation; a
    replay's come from :func:`kinetrack.animation.replay.replay_frames`, absent
    robots hidden), and ``title`` heads the figure.

    One frame every ``every`` steps (default: about ``MAX_DEFAULT_FRAMES`` frames in all;
    matplotlib renders roughly 4 frames per second here). Robots are coloured by the age
    of their estimate; the target, sensing disks and links are drawn, with the team's
    AoI and error as the run goes.

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> from kinetrack.animation.simulation import animate
    >>> animate(make_scenario(duration=4.0), "run.gif", every=4).name
    'run.gif'
    """
    check_seed(seed)
    if every is None:
        every = max(1, -(-scenario.n_steps // MAX_DEFAULT_FRAMES))
    if not 1 <= every <= scenario.n_steps:  # past the last step, no frame would be drawn
        raise ConfigError(
            f"every must be in [1, {scenario.n_steps}], the run's steps (got {every})",
            param="every",
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = check_output_file(Path(out), ANIMATION_SUFFIXES, "out")
    suffix = out.suffix.lower()
    frames_kept = scenario.n_steps // every
    width, height = FIGURE_SIZE
    images = frames_kept * int(width * dpi) * int(height * dpi) if suffix == ".gif" else 0
    require_memory(
        f"the animation ({frames_kept} frames)",
        run_bytes(scenario, series=True) + frames_kept * scenario.n_robots * 24 + images,
        "use fewer robots or a larger `every`" + (" (or an .mp4: it streams)" if images else ""),
    )
    if fps < 1:
        raise ConfigError(f"fps must be >= 1 (got {fps})")
    frames = (record or record_frames)(scenario, seed, every)
    replay = record is not None  # a replay's robots come and go: count who is present
    fig, artists, draw = _figure(scenario, frames, dpi, title, replay)
    try:
        count = len(frames["t"])
        shown = [count - 1] if suffix == ".png" else range(count)
        with atomic_path(out) as tmp:
            writer = WRITERS[suffix](tmp, fig, fps)
            for image in _render(fig, artists, draw, shown):
                writer.add(image)
            writer.close()
    finally:
        plt.close(fig)
    return out


def _render(fig, artists, draw, shown):
    """Frames ``shown`` (indices) as (height, width, 3) uint8 arrays: the static figure is
    drawn once, then each frame restores it and redraws only the artists that move
    (blitting)."""
    for artist in artists:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for i in shown:
        canvas.restore_region(background)
        draw(i)
        for artist in artists:
            fig.draw_artist(artist)
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


class _StillWriter:
    """One frame as a PNG through Pillow (a still for documents and slides)."""

    def __init__(self, path: Path, fig, fps: int) -> None:
        self.path, self.image = path, None

    def add(self, image: np.ndarray) -> None:
        self.image = image

    def close(self) -> None:
        import matplotlib
        import PIL
        from PIL import Image
        from PIL.PngImagePlugin import PngInfo

        drawn_by = PngInfo()  # what drew it: the same versions draw the same pixels
        drawn_by.add_text(
            "Software", f"matplotlib {matplotlib.__version__}, Pillow {PIL.__version__}"
        )
        Image.fromarray(self.image).save(self.path, format="PNG", optimize=True, pnginfo=drawn_by)


class _GifWriter:
    """GIF through Pillow, on one adaptive palette of 64 colours (small files)."""

    def __init__(self, path: Path, fig, fps: int) -> None:
        self.path, self.fps, self.images = path, fps, []

    def add(self, image: np.ndarray) -> None:
        from PIL import Image

        picture = Image.fromarray(image)
        if not self.images:
            self.palette = picture.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
        self.images.append(picture.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.images
        first.save(
            self.path,
            format="GIF",
            save_all=True,
            append_images=rest,
            duration=round(1000 / self.fps),
            loop=0,
            optimize=True,
        )


class _Mp4Writer:
    """MP4 (H.264) through imageio-ffmpeg, whose wheel ships its own ffmpeg."""

    def __init__(self, path: Path, fig, fps: int) -> None:
        import imageio_ffmpeg

        width, height = fig.canvas.get_width_height()
        self.frames = imageio_ffmpeg.write_frames(
            str(path),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            output_params=["-f", "mp4"],
        )
        self.frames.send(None)

    def add(self, image: np.ndarray) -> None:
        self.frames.send(np.ascontiguousarray(image))

    def close(self) -> None:
        self.frames.close()


def run_title(scenario: Scenario) -> str:
    """The heading of a simulated run's animation: its team, arena (and map), radio and
    target."""
    where = ""
    if scenario.map_name is not None or scenario.map_file is not None:
        where = f" ({scenario.map_name or Path(scenario.map_file).name} map"
    elif scenario.obstacles is not None:
        count = len(scenario.obstacles)
        where = f" ({count} obstacle{'' if count == 1 else 's'}"
    if where:
        where += ", line of sight)" if scenario.line_of_sight else ")"
    return (
        f"Simulated run: N = {scenario.n_robots} robots, L = {scenario.arena_side:g} m{where}, "
        f"r_c = {scenario.comm_radius:g} m, v_t = {scenario.target_speed:g} m/s, "
        f"{scenario.protocol} exchange"
    )


def _figure(
    scenario: Scenario,
    frames: dict[str, np.ndarray],
    dpi: int,
    title: str | None = None,
    replay: bool = False,
):
    """The figure, the artists that move, and the function that updates them to frame i;
    a replay (``replay``) shows how many robots are present, absent ones hidden."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    side = scenario.arena_side
    fig = plt.figure(figsize=FIGURE_SIZE, dpi=dpi)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.2, 1), height_ratios=(1, 1, 0.55))
    arena = fig.add_subplot(grid[:, 0])
    ax_aoi = fig.add_subplot(grid[0, 1])
    ax_err = fig.add_subplot(grid[1, 1])
    ax_key = fig.add_subplot(grid[2, 1])
    ax_key.axis("off")
    if scenario.occupancy is not None:
        from kinetrack.plots.maps import floor_plan

        floor_plan(scenario.occupancy.occupied, scenario.occupancy.resolution, ax=arena)
    arena.set_xlim(0, side)
    arena.set_ylim(0, side)
    arena.set_aspect("equal")
    arena.set_xlabel("x [m]")
    arena.set_ylabel("y [m]")
    vmax = max(float(np.nan_to_num(np.nanpercentile(frames["age"], 95))), scenario.dt)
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
    sighted = scenario.line_of_sight and scenario.occupancy is not None
    walls = []
    if scenario.occupancy is not None:
        from kinetrack.plots.maps import WALL_COLOUR

        walls = [Patch(facecolor=WALL_COLOUR, label="wall")]
    ax_key.legend(
        handles=[
            *walls,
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
            Line2D([], [], color="#009E73", label="link in sight" if sighted else "encounter link"),
        ],
        loc="center",
        ncol=2,
        fontsize=7,
        frameon=False,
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
    for ax, key, label in (
        (ax_aoi, "aoi", "team AoI [s]"),
        (ax_err, "error", r"team error [$d_{\max}$]"),
    ):
        ax.set_xlim(0, scenario.duration)
        ax.set_ylim(0, max(float(np.nan_to_num(np.nanmax(frames[key]))) * 1.1, 1e-6))
        ax.set_ylabel(label)
    ax_err.set_xlabel("t [s]")
    (aoi_line,) = ax_aoi.plot([], [], color="#0072B2")
    (err_line,) = ax_err.plot([], [], color="#D55E00")

    def draw(i: int):
        p = frames["pos"][i]
        robots.set_offsets(p)
        robots.set_array(frames["age"][i])
        comm.set_offsets(p)
        sensing_disks.set_offsets(p)
        links.set_segments(frames["links"][i] if len(frames["links"][i]) else [])
        target.set_data([frames["target"][i, 0]], [frames["target"][i, 1]])
        sensing.center = tuple(frames["target"][i])
        present = ""
        if replay:
            present = f"   present {int(np.isfinite(p[:, 0]).sum())}/{scenario.n_robots}"
        clock.set_text(
            f"t = {frames['t'][i]:.1f} s   AoI = {frames['aoi'][i]:.1f} s   "
            f"error = {frames['error'][i]:.3f}{present}"
        )
        aoi_line.set_data(frames["t"][: i + 1], frames["aoi"][: i + 1])
        err_line.set_data(frames["t"][: i + 1], frames["error"][: i + 1])
        return robots, links, target, sensing, sensing_disks, clock, aoi_line, err_line

    fig.suptitle(title or run_title(scenario), fontsize=10)
    fig.tight_layout()  # once, before the background is drawn
    moving = [comm, sensing_disks, links, robots, target, sensing, clock, aoi_line, err_line]
    return fig, moving, draw


WRITERS = {".gif": _GifWriter, ".mp4": _Mp4Writer, ".png": _StillWriter}
ANIMATION_SUFFIXES = tuple(WRITERS)
"""What ``animate`` writes: a GIF, an MP4, or the last frame as a PNG still."""
