"""Values derived once from a scenario object and kept for its later runs.

A study runs one scenario many times over; what a run derives from the scenario alone
(its plan, its settings, its arrays before the first draw) is the same every time, so it
is derived once and remembered by scenario object. Each value is held with its scenario,
so that the object's id is not reused while the value is remembered.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np


class ScenarioMemo:
    """The ``kept`` most recently used values, by scenario object and key.

    Safe to share between threads (:func:`~kinetrack.engine.simulate.simulate` steps
    runs on several): two threads may both build a missing value, and one of them is
    kept.
    """

    def __init__(self, kept: int) -> None:
        self._kept = kept
        self._values: collections.OrderedDict = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, scenario: Any, key: tuple[Hashable, ...], build: Callable[[], Any]) -> Any:
        """The value of ``key`` for ``scenario``: ``build()`` the first time."""
        full = (id(scenario), *key)
        with self._lock:
            known = self._values.get(full)
            if known is not None and known[0] is scenario:
                self._values.move_to_end(full)
                return known[1]
        value = build()
        with self._lock:
            self._values[full] = (scenario, value)
            if len(self._values) > self._kept:
                self._values.popitem(last=False)
        return value


BLANK_ENTRIES = 1024
"""Robots times targets up to which a scenario's arrays before the first draw are built
once and copied for each run (:func:`fresh_arrays`): a small team's two dozen arrays,
made field by field, cost more than its first steps. Larger teams build theirs each run:
their steps dwarf the cost, and a blank would hold their memory twice."""

_BLANKS = ScenarioMemo(64)


def fresh_arrays(
    scenario: Any, key: tuple[Hashable, ...], size: int, build: Callable[[], dict]
) -> dict[str, np.ndarray]:
    """``build()``'s arrays, each a new copy: built once per scenario and ``key`` and
    copied after, where ``size`` (robots times targets) is at most
    :data:`BLANK_ENTRIES`. The copies have the blanks' values, dtypes and shapes."""
    if size > BLANK_ENTRIES:
        return build()
    blank = _BLANKS.get(scenario, key, build)
    return {name: array.copy() for name, array in blank.items()}


def unwritten_arrays(
    scenario: Any, key: tuple[Hashable, ...], size: int, build: Callable[[], Any]
) -> Any:
    """``build()``'s arrays (a container or a dict) that no run writes, such as the
    placeholders of draws a run does not make: built once per scenario and ``key``, and
    the same objects handed to every run, where ``size`` (robots times targets) is at
    most :data:`BLANK_ENTRIES`; built afresh for larger teams."""
    if size > BLANK_ENTRIES:
        return build()
    return _BLANKS.get(scenario, key, build)
