"""Seeding (docs/model.md section 8) and the draw plan of one run.

Run ``(condition i, replicate r)`` of a study with seed ``s`` draws everything from
``numpy.random.SeedSequence(s, spawn_key=(i, r))``. That sequence is split into five
independent child streams (and a sixth child gives the link key), always in this order,
so that changing one sub-model (say the robots' motion) never shifts the draws of another
(the target's path):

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
 4    observation   sensing noise ``standard_normal((steps, N, K, 2))`` when ``obs_noise > 0``
 5    link          one 64-bit key, ``generate_state(1, uint64)``, for the link hash
 6    failure       failure times ``standard_exponential(N)`` (only when some robot's
                    ``failure_rate > 0``), divided by each robot's rate
====  ============  =====================================================================

With K targets, the target stream draws target 0 as above, then target 1 the same way,
and so on; the uniform prior draws ``uniform(0, L, (N, K, 2))``. For K = 1 every draw is
the single-target one. Robot groups draw as one team (see ``engine/state.py``).

Link failures draw from no stream at all: each in-range pair's success at a step is a
counter-based hash of the link key, the step and the two robot ids, so lossy runs keep the
trajectories of lossless ones. Because the exchange protocol draws nothing, runs that
differ only in ``protocol`` (or estimator, prior handling, metrics) see identical robot and
target trajectories.
"""

from __future__ import annotations

import numpy as np
from numpy.random.bit_generator import ISeedSequence

N_STREAMS = 5  # streams 0-4 below; children 5 (link) and 6 (failures) have no stream object
LINK_STREAM = 5  # spawn index of the link key's sequence (no generator is made for it)
FAILURE_STREAM = 6  # spawn index of the failure times' sequence (made only when needed)
CHILDREN = 7  # the run's children: the streams, the link key's and the failures'


def seed_key(seed: int, condition: int, replicate: int) -> str:
    """Printable key of a run's seed: ``"seed/condition/replicate"``."""
    return f"{seed}/{condition}/{replicate}"


def _child(seed: int, condition: int, replicate: int, index: int) -> np.random.SeedSequence:
    """Child ``index`` of the run's sequence, as ``SeedSequence.spawn`` makes it."""
    return np.random.SeedSequence(seed, spawn_key=(condition, replicate, index))


class RunStreams:
    """The five independent generators of one run, and its link key (module docstring).

    Each generator is made on first use (a run without sensing noise never makes the
    observation stream): child ``i`` of ``SeedSequence(seed, spawn_key=(condition,
    replicate))`` is exactly what ``spawn`` gives, so the draws are the same either way.
    """

    def __init__(self, seed: int, condition: int = 0, replicate: int = 0) -> None:
        self.key = (int(seed), int(condition), int(replicate))
        self._made: list[np.random.Generator | None] = [None] * N_STREAMS
        self._words: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def for_run(cls, seed: int, condition: int = 0, replicate: int = 0) -> RunStreams:
        """Streams of run ``(condition, replicate)`` of a study with seed ``seed``."""
        return cls(seed, condition, replicate)

    def _stream(self, index: int) -> np.random.Generator:
        """Stream ``index``, made on first use (a plain list, not ``cached_property``,
        whose lock costs a run more than its first steps on Python 3.11)."""
        made = self._made[index]
        if made is None:
            made = self._made[index] = np.random.Generator(np.random.PCG64(self.child(index)))
        return made

    def child(self, index: int) -> ISeedSequence:
        """Child ``index`` of the run's sequence: the one ``spawn`` gives, as numpy's
        ``SeedSequence`` or as its compiled twin (:mod:`kinetrack.seed_sequence`; the
        pools of all the run's children are mixed at once, on first use), whichever
        :func:`~kinetrack.seed_sequence.agrees_with_numpy` allows: the same words."""
        from kinetrack import seed_sequence

        if not seed_sequence.agrees_with_numpy():
            return _child(*self.key, index)
        words = self._words
        if words is None:
            words = self._words = seed_sequence.run_pools(*self.key, CHILDREN)
        return seed_sequence.ChildSequence(words[0][index], words[1][index])

    @property
    def robot_init(self) -> np.random.Generator:
        """Stream 0: the robots' start."""
        return self._stream(0)

    @property
    def robot_turn(self) -> np.random.Generator:
        """Stream 1: the robots' heading noise."""
        return self._stream(1)

    @property
    def target(self) -> np.random.Generator:
        """Stream 2: the targets' paths."""
        return self._stream(2)

    @property
    def prior(self) -> np.random.Generator:
        """Stream 3: uniform prior guesses."""
        return self._stream(3)

    @property
    def observation(self) -> np.random.Generator:
        """Stream 4: sensing noise."""
        return self._stream(4)

    def link_key(self) -> np.uint64:
        """The run's 64-bit key for link-success draws: the first word of the state of
        the sequence's child number ``LINK_STREAM``."""
        return self.child(LINK_STREAM).generate_state(1, np.uint64)[0]

    def failure_times(self, rates: np.ndarray) -> np.ndarray:
        """Each robot's failure time [s], (N,): ``standard_exponential(N)`` of the
        sequence's child number ``FAILURE_STREAM``, divided by ``rates`` [1/s] (inf
        where a rate is 0). A new child, so the five streams above draw as without
        failures."""
        failure = np.random.Generator(np.random.PCG64(self.child(FAILURE_STREAM)))
        unit = failure.standard_exponential(len(rates))
        with np.errstate(divide="ignore"):
            return unit / np.asarray(rates, dtype=np.float64)


def link_key(seed: int, condition: int, replicate: int) -> np.uint64:
    """The link key of run ``(condition, replicate)`` (:meth:`RunStreams.link_key`)."""
    return RunStreams(seed, condition, replicate).link_key()
