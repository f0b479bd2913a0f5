"""Figures written in worker processes while the report's analyses go on.

A section builds its figure and hands it over (:meth:`FigureWriter.submit`); the figure is
pickled, closed here, and drawn to PNG and SVG by a worker process with matplotlib's Agg
backend (:func:`kinetrack.plots.save`). The documents wait for every figure before they
embed them (:meth:`FigureWriter.wait`). Writing is most of a report's time (each figure
is drawn twice, with constrained layout), so the other cores draw while this one
analyses. The workers are made by :class:`FigureWriter` itself, on entry, never at
import; with one core, or ``workers = 0``, figures are written in this process.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

WORKERS_DEFAULT = None  # every core but this one's share: os.cpu_count()


def _load_plots() -> None:
    """In a new worker: load matplotlib and the plots once, before the first figure."""
    import kinetrack.plots  # noqa: F401


def _draw(data: bytes, stem: str) -> list[str]:
    """In a worker: unpickle a figure and write it (:func:`kinetrack.plots.save`)."""
    from kinetrack import plots

    fig = pickle.loads(data)
    return [str(path) for path in plots.save(fig, Path(stem))]


class FigureWriter:
    """Writes report figures in a pool of worker processes (``workers``: how many;
    default the machine's cores; 0 writes them here, one after another)."""

    def __init__(self, workers: int | None = WORKERS_DEFAULT) -> None:
        count = (os.cpu_count() or 1) if workers is None else workers
        self.workers = count if count > 1 else 0
        self._pool: ProcessPoolExecutor | None = None
        self._pending: list[tuple[Future, bytes, Path]] = []

    def __enter__(self) -> FigureWriter:
        if self.workers:
            # spawn: clean workers (neither this process's threads nor its state come
            # along), started by pipes alone: no socket file outside the report, as a
            # forkserver would leave in the temporary directory while it runs
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=_load_plots
            )
            self._pool.submit(_load_plots)  # start the workers now, while analyses run
        return self

    def __exit__(self, *exc) -> None:
        try:
            if exc[0] is None:
                self.wait()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def submit(self, fig, stem: Path) -> list[Path]:
        """Write ``fig`` to ``stem.png`` and ``stem.svg``; return their paths (written
        by the time :meth:`wait` returns). A figure with no title is refused here."""
        import matplotlib.pyplot as plt

        from kinetrack import plots
        from kinetrack.plots.style import figure_title

        if self._pool is None:
            return plots.save(fig, stem)
        if not figure_title(fig):
            return plots.save(fig, stem)  # refuses it, with the message plots.save gives
        try:
            data = pickle.dumps(fig)
        except (pickle.PicklingError, TypeError, AttributeError):  # an artist that cannot
            return plots.save(fig, stem)  # travel is drawn here instead
        plt.close(fig)
        try:
            future = self._pool.submit(_draw, data, str(stem))
        except BrokenProcessPool:  # the workers are gone: draw it here
            return [Path(p) for p in _draw(data, str(stem))]
        self._pending.append((future, data, stem))
        return [stem.with_suffix(".png"), stem.with_suffix(".svg")]

    def wait(self) -> None:
        """Wait for every figure handed over; raise the first failure. A figure whose
        worker died (a script that starts a report at import, without ``if __name__ ==
        "__main__"``, breaks a spawned process's start) is drawn here instead."""
        pending, self._pending = self._pending, []
        for future, data, stem in pending:
            try:
                future.result()
            except BrokenProcessPool:
                _draw(data, str(stem))
