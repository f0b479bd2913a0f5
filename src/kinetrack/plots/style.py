"""The rules every kinetrack figure follows, in one place, so that a new figure gets them
by calling these helpers:

- labels are words and symbols with units (:func:`label`, :func:`value_label`), never
  column names;
- a fitted curve is drawn only over the data it was fitted to and inside the metric's
  domain, and never moves the axis limits (:func:`draw_fit`);
- error bars and bands say what they are (:func:`bars_legend`, ``BARS_*``);
- small integer or sweep axes get plain ticks at the values (:func:`value_ticks`), log
  axes plain numbers (:func:`plain_log_ticks`);
- every figure has a title (:func:`figure_title`, checked by :func:`save`), and a quick
  or partial figure carries its mark on every panel (:func:`stamp`).

Colours are the Okabe-Ito palette and the cividis colormap, both safe for colour-blind
readers. Nothing here computes on data beyond masking what must not be drawn.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.fonttype"] = "none"  # SVG text stays text: smaller, searchable, faster

import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from kinetrack.config import PARAMETER_UNITS  # noqa: E402
from kinetrack.metric_names import METRIC_UNITS  # noqa: E402
from kinetrack.outputs import atomic_file  # noqa: E402

OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
CMAP = "cividis"
MARK_COLOUR = "#D55E00"

TITLE_GID = "kinetrack-title"
"""SVG id prefix of every title (the figure's and each panel's): what a test reads."""
MARK_GID = "kinetrack-mark"
"""SVG id prefix of a quick or partial figure's marks."""

BARS_SE = "bars: ±1 standard error of the mean"
BARS_BOOTSTRAP_95 = "bars: 95% bootstrap interval"
BARS_90 = "bars: 90% interval"

ERROR_DOMAIN = (0.0, 1.0)
"""Where a normalized error can lie: a distance over the arena's diagonal."""
AOI_DOMAIN = (0.0, math.inf)
"""Where an age of information can lie [s]."""

QUANTITIES: dict[str, tuple[str, str]] = {
    "n_robots": ("team size", "N"),
    "arena_side": ("arena side", "L"),
    "comm_radius": ("communication radius", "r_c"),
    "sense_radius": ("sensing radius", "r_s"),
    "robot_speed": ("robot speed", "v_r"),
    "target_speed": ("target speed", "v_t"),
    "n_targets": ("targets", "K"),
    "link_success": ("link success", "p"),
    "failure_rate": ("failure rate", r"\lambda_f"),
    "alive_fraction": ("working share", ""),
    "bandwidth": ("bandwidth", ""),
    "coverage": ("coverage", r"\Lambda"),
    "log10_coverage": ("coverage", r"\log_{10}\Lambda"),
    "staleness": ("staleness", r"\mathcal{X}"),
    "error": ("normalized error", r"\hat e"),
    "aoi": ("age of information", r"\mathrm{AoI}"),
    "informed_fraction": ("informed share", ""),
    "relays": ("relays", ""),
    "map_name": ("map", ""),
    "layout": ("map", ""),
    "line_of_sight": ("line of sight", ""),
    "time": ("time", "t"),
}
"""The words and the paper's symbol (TeX, without ``$``) of each quantity a figure may
show; units come from :data:`~kinetrack.config.PARAMETER_UNITS` and
:data:`~kinetrack.metric_names.METRIC_UNITS`."""

_COUNT_UNITS = {"1", "robots", "targets", "seed", "hops", "onsets", "estimates/step"}


def unit(name: str) -> str:
    """The unit of a quantity as a label shows it (``""`` for counts and ratios; the
    arena's diagonal as :math:`d_{max}`)."""
    found = PARAMETER_UNITS.get(name) or METRIC_UNITS.get(name) or ("s" if name == "time" else "")
    if found == "d_max":
        return r"$d_{\max}$"
    return "" if found in _COUNT_UNITS else found


def label(name: str) -> str:
    """An axis or colourbar label: ``"target speed $v_t$ [m/s]"`` for ``target_speed``;
    a name not in :data:`QUANTITIES` gets its words back with underscores as spaces."""
    words, symbol = QUANTITIES.get(name, (name.replace("_", " "), ""))
    text = f"{words} ${symbol}$" if symbol else words
    return f"{text} [{unit(name)}]" if unit(name) else text


def value_label(name: str, value) -> str:
    """A legend entry for one value of a quantity: ``"N = 20"``, ``"v_t = 2 m/s"``,
    ``"map cave"``, ``"cave, sight"`` (a layout names itself)."""
    if name == "layout":
        return str(value)
    words, symbol = QUANTITIES.get(name, (name.replace("_", " "), ""))
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        value = int(value)
    shown = f"{value:g}" if isinstance(value, (float, np.floating)) else str(value)
    if isinstance(value, (bool, np.bool_)):
        return f"{words}: {'on' if value else 'off'}"
    if not symbol:
        return f"{words} {shown}"
    suffix = f" {unit(name)}" if unit(name) else ""
    return f"${symbol}$ = {shown}{suffix}"


def axes(ax=None, size: tuple[float, float] = (5.5, 4.0)):
    """``ax``, or the axes of a new figure of ``size`` inches (constrained layout)."""
    if ax is None:
        _, ax = plt.subplots(figsize=size, constrained_layout=True)
    return ax


def draw_fit(
    ax,
    x: Iterable[float],
    y: Iterable[float],
    data_range: tuple[float, float],
    domain: tuple[float, float] = ERROR_DOMAIN,
    **style,
):
    """Draw a fitted curve only where ``x`` lies in ``data_range`` (the fitted data's)
    and ``y`` in ``domain`` (the metric's; elsewhere the line breaks), without moving the
    axis limits: the data set them, not the fit."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    from matplotlib.lines import Line2D

    inside = (x >= data_range[0]) & (x <= data_range[1]) & (y >= domain[0]) & (y <= domain[1])
    line = Line2D(x, np.where(inside, y, np.nan), **style)
    ax.add_artist(line)  # unlike ax.plot, it leaves the data limits to the data
    line.set_clip_path(ax.patch)
    return [line]


def bars_legend(ax, bars: str | None = None, **options):
    """The legend, titled with what the bars or bands are (``BARS_SE`` ...)."""
    options.setdefault("fontsize", 7)
    if bars is not None:
        options.setdefault("title", bars)
        options.setdefault("title_fontsize", 7)
    return ax.legend(**options)


def value_ticks(axis, values: Iterable[float]) -> None:
    """Major ticks at ``values`` (a sweep's or small integers), plain numbers, no minor
    labels: ``1 2 4 8``, not ``10^0 2x10^0 ...``."""
    values = sorted({float(v) for v in values if np.isfinite(v)})
    axis.set_ticks(values, [f"{v:.3g}" for v in values])
    axis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def plain_number(value: float, _position=None) -> str:
    """A tick label as a plain number (``0.5``, ``20``): a module-level function, so that
    a figure using it can be pickled to a worker that writes it."""
    return f"{value:g}"


def plain_log_ticks(axis) -> None:
    """Plain numbers at a log axis's decades and at 2 and 5 between them (``0.5 1 2``),
    no minor labels: fewer and shorter than matplotlib's ``2x10^0`` minor labels."""
    axis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(matplotlib.ticker.FuncFormatter(plain_number))
    axis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def ticks_for(axis, values: Iterable[float], log: bool) -> None:
    """Value ticks for a few values (at most 8), plain log ticks otherwise."""
    values = [v for v in values if np.isfinite(v)]
    if len(set(values)) <= 8:
        value_ticks(axis, values)
    elif log:
        plain_log_ticks(axis)


def panels(fig) -> list:
    """The figure's data axes: colourbars and insets left out."""
    return [
        ax for ax in fig.axes if ax.get_label() != "<colorbar>" and not hasattr(ax, "_colorbar")
    ]


def _marks(fig) -> list[str]:
    return getattr(fig, "_kinetrack_marks", [])


def _overall_title(fig) -> str:
    """The figure's own title (``suptitle``), less any quick or partial mark."""
    if fig._suptitle is None:
        return ""
    lines = fig._suptitle.get_text().strip().splitlines()
    return "\n".join(line for line in lines if line not in _marks(fig)).strip()


def figure_title(fig) -> str:
    """What the figure says it shows: its overall title (less any quick or partial mark),
    or its one panel's title."""
    if _overall_title(fig):
        return _overall_title(fig)
    titled = [ax.get_title().strip() for ax in panels(fig) if ax.get_title().strip()]
    return titled[0] if len(panels(fig)) == 1 and titled else ""


def stamp(fig, marks: Iterable[str | None]) -> None:
    """Mark a quick or partial figure: the marks under its title, and a faint word across
    every panel, so that a PNG copied out of a report still says what it is."""
    marks = [m for m in marks if m]
    if not marks:
        return
    title = _overall_title(fig)
    fig._kinetrack_marks = marks
    fig.suptitle("\n".join([title, *marks] if title else marks), color=MARK_COLOUR, fontsize=9)
    word = "QUICK" if any(m.lower().startswith("quick") for m in marks) else "PARTIAL"
    for index, ax in enumerate(panels(fig)):
        watermark = ax.text(
            0.5,
            0.5,
            word,
            transform=ax.transAxes,
            ha="center",
            va="center",
            rotation=25,
            fontsize=30,
            color=MARK_COLOUR,
            alpha=0.13,
            zorder=0.5,
            fontweight="bold",
        )
        watermark.set_gid(f"{MARK_GID}-{index}")


def _tag_titles(fig) -> str:
    """Give the titles (and a suptitle of marks only) their SVG ids; return the figure's
    title."""
    title = figure_title(fig)
    if fig._suptitle is not None:
        lines = fig._suptitle.get_text().strip().splitlines()
        only_marks = bool(lines) and all(line in _marks(fig) for line in lines)
        fig._suptitle.set_gid(f"{MARK_GID}-figure" if only_marks else f"{TITLE_GID}-figure")
    for index, ax in enumerate(panels(fig)):
        if ax.get_title():
            ax.title.set_gid(f"{TITLE_GID}-{index}")
    return title


def _wrap_suptitle(fig) -> None:
    """Wrap the figure's title to its width, so that no line runs off the picture."""
    import textwrap

    if fig._suptitle is None:
        return
    text = fig._suptitle
    columns = max(20, int(fig.get_figwidth() * 72 / (text.get_fontsize() * 0.58)))
    lines = text.get_text().splitlines()
    text.set_text("\n".join(piece for line in lines for piece in textwrap.wrap(line, columns)))
    if _marks(fig):  # a wrapped mark is still a mark, not a title
        fig._kinetrack_marks = [p for m in _marks(fig) for p in textwrap.wrap(m, columns)]


PNG_DPI = 130
"""Resolution of every PNG figure [dots per inch]."""


def save(fig, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg`` (the title in their metadata) and close the
    figure; return both paths. A figure with no title is refused (``ValueError``): a
    figure must say what it shows."""
    title = _tag_titles(fig)
    if not title:
        plt.close(fig)
        raise ValueError(f"figure {stem.name!r} has no title: every figure says what it shows")
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    _settle_layout(fig, PNG_DPI)
    save_figure_file(fig, paths[0], dpi=PNG_DPI, metadata={"Title": title})
    save_figure_file(fig, paths[1], metadata={"Title": title})
    plt.close(fig)
    return paths


def _settle_layout(fig, dpi: float) -> None:
    """Lay ``fig`` out once, as a save at ``dpi`` would, and take its layout engine away.

    ``savefig`` on a figure with a layout engine draws it twice, once only for the engine
    to run in; with none, once. Both files then keep the layout settled here (the SVG's
    positions differ from its own layout's by under a point), and the PNG is the one a
    plain ``savefig(dpi=dpi)`` writes, byte for byte. Drawing (text layout above all) is
    most of a figure's cost: a report's jobs take about an eighth less CPU time.
    """
    _wrap_suptitle(fig)
    engine = fig.get_layout_engine()
    if engine is not None and fig.axes:
        saved_dpi = fig.dpi
        fig.set_dpi(dpi)
        try:
            engine.execute(fig)
        finally:
            fig.set_dpi(saved_dpi)
    with plt.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # not "none": its placeholder still costs the extra draw


def save_figure_file(fig, path: Path, **options) -> Path:
    """``fig.savefig`` through :func:`kinetrack.outputs.atomic_file` (format from the
    suffix): never half a file, never through a link. The figure's title is wrapped to
    its width first."""
    _wrap_suptitle(fig)
    _tag_titles(fig)
    with atomic_file(Path(path)) as handle:
        fig.savefig(handle, format=Path(path).suffix.lstrip(".").lower(), **options)
    return Path(path)
