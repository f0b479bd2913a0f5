"""Seeding (docs/model.md section 8) and the draw plan of one run.

Run ``(condition i, replicate r)`` of a study with seed ``s`` draws everything from
``numpy.random.SeedSequence(s, spawn_key=(i, r))``. That sequence is split into five
independent child streams, always in this order, so that changing one sub-model (say the
robots' motion) never shifts the draws of another (the target's path):

====  ============  =====================================================================
 #    stream        draws, in order
====  ============  =====================================================================
 0    robot_init    crw: positions ``uniform(0, L, (N, 2))``, headings ``uniform(0, 2pi, N)``;
                    lawnmower: axis ``integers(0, 2, N)``, offset ``uniform(0, 2 r_s, N)``,
                    direction ``integers(0, 2, N)``, phase fraction ``random(N)``
 1    robot_turn    crw heading noise, ``standard_normal((steps, N))`` in step order
 2    target        position ``uniform(0, L, 2)``, heading ``uniform(0, 2pi)``, then
                    ``standard_normal(steps)`` turn noise, then waypoints
                    ``uniform(0, L, (steps + 1, 2))`` (waypoint motion only)
 3    prior         ``uniform`` prior guesses ``uniform(0, L, (N, 2))``
 4    observation   sensing noise ``standard_normal((steps, N, 2))`` when ``obs_noise > 0``
====  ============  =====================================================================

Because the exchange protocol draws nothing, runs that differ only in ``protocol`` (or
estimator, prior handling, metrics) see identical robot and target trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_STREAMS = 5


def seed_key(seed: int, condition: int, replicate: int) -> str:
    """Printable key of a run's seed: ``"seed/condition/replicate"``."""
    return f"{seed}/{condition}/{replicate}"


@dataclass(frozen=True)
class RunStreams:
    """The five independent generators of one run (see module docstring)."""

    robot_init: np.random.Generator
    robot_turn: np.random.Generator
    target: np.random.Generator
    prior: np.random.Generator
    observation: np.random.Generator

    @classmethod
    def for_run(cls, seed: int, condition: int = 0, replicate: int = 0) -> RunStreams:
        """Streams of run ``(condition, replicate)`` of a study with seed ``seed``."""
        sequence = np.random.SeedSequence(int(seed), spawn_key=(int(condition), int(replicate)))
        return cls(*(np.random.default_rng(child) for child in sequence.spawn(N_STREAMS)))
