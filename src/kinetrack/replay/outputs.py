"""What a replay of logged tracks leaves behind: its per-step series (CSV), its title and
its figure, and :func:`replay_log`, the verb ``kinetrack tracks`` calls."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from kinetrack.config import Scenario
from kinetrack.engine.simulate import RunResult
from kinetrack.outputs import write_csv
from kinetrack.replay.tracks import Tracks, analyze_tracks

SERIES_COLUMNS = ("t", "aoi", "error", "informed_fraction", "present_fraction")
"""Columns of a replay's series: replay time [s] after each step, team AoI [s], error
[d_max], informed and present shares."""


def series_table(scenario: Scenario, result: RunResult) -> pd.DataFrame:
    """The per-step series of a replay run with ``series=True``, as a table."""
    times = np.arange(1, scenario.n_steps + 1) * scenario.dt
    return pd.DataFrame(np.column_stack([times, result.series]), columns=list(SERIES_COLUMNS))


def replay_title(name: str, scenario: Scenario) -> str:
    """``replay of FILE: N robots, T s, dt = D s``, and ``, on MAP (line of sight)``
    for a replay on a map."""
    where = ""
    if scenario.map_file is not None:
        where = f", on {Path(scenario.map_file).name}"
        where += " (line of sight)" if scenario.line_of_sight else ""
    return (
        f"replay of {name}: {scenario.n_robots} robots, {scenario.duration:g} s, "
        f"dt = {scenario.dt:g} s{where}"
    )


def plot_replay(
    scenario: Scenario,
    result: RunResult,
    name: str,
    path: str | Path,
    target_pauses: Sequence[tuple[float, float]] = (),
) -> Path:
    """Write the figure of a replay (PNG, PDF or SVG by suffix): its team AoI, error,
    informed and present shares over time (the target's ``target_pauses`` [s] hatched),
    and its point on the regime map."""
    import matplotlib.pyplot as plt

    from kinetrack import plots
    from kinetrack.design.diagnose import regime_points
    from kinetrack.design.surrogate import Surrogate
    from kinetrack.plots.replay import replay_series

    fig = plt.figure(figsize=(11, 5.2), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.25, 1))
    left = [fig.add_subplot(grid[0, 0])]
    left += [fig.add_subplot(grid[row, 0], sharex=left[0]) for row in (1, 2)]
    window_start = (scenario.n_steps - scenario.window_steps) * scenario.dt
    replay_series(series_table(scenario, result), window_start, left, target_pauses)
    regime = fig.add_subplot(grid[:, 1])
    band = Surrogate.load().access_band
    plots.regime_map(
        regime_points(),
        (band["interval_low"], band["interval_high"]),
        ax=regime,
        title="on the regime map (factorial study's conditions)",
    )
    metrics = result.metrics
    plots.mark_design(
        regime,
        metrics["coverage"],
        metrics["staleness"],
        f"this replay (error {metrics['error']:.2f})",
    )
    fig.suptitle(replay_title(name, scenario), fontsize=11)
    plots.save_figure_file(fig, Path(path), dpi=plots.PNG_DPI)
    plt.close(fig)
    return Path(path)


def replay_log(
    path: str | Path,
    target_id: str | None,
    settings: dict[str, Any] | None = None,
    *,
    series_path: str | Path | None = None,
    plot_path: str | Path | None = None,
    **options: Any,
) -> tuple[Scenario, RunResult, Tracks]:
    """:func:`analyze_tracks`, then write the series (CSV) to ``series_path`` and the
    figure (:func:`plot_replay`) to ``plot_path``; both are checked before the replay
    runs, and written whole or not at all."""
    from kinetrack.outputs import check_output_file

    if series_path is not None:
        series_path = check_output_file(Path(series_path), (".csv",), "series")
    if plot_path is not None:
        plot_path = check_output_file(Path(plot_path), (".png", ".pdf", ".svg"), "plot")
    wanted = series_path is not None or plot_path is not None
    scenario, result, tracks = analyze_tracks(path, target_id, settings, series=wanted, **options)
    if series_path is not None:
        write_csv(series_table(scenario, result), series_path)
    if plot_path is not None:
        plot_replay(scenario, result, Path(path).name, plot_path, tracks.target_pauses)
    return scenario, result, tracks
