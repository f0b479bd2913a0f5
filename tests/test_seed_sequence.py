"""The compiled children of a run's seed sequence are numpy's SeedSequence children."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from kinetrack import make_scenario, seed_sequence, simulate_run
from kinetrack.random import CHILDREN, FAILURE_STREAM, RunStreams, link_key

WORDS = st.one_of(  # keys of one word, of its edges, and of several words
    st.integers(0, 2**32 - 1), st.sampled_from([0, 2**32 - 1, 2**32]), st.integers(0, 2**80)
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(seed=WORDS.filter(lambda s: s < 2**63), condition=WORDS, replicate=WORDS)
@example(seed=2026, condition=0, replicate=0)
@example(seed=2**63 - 1, condition=2**64, replicate=2**32)
def test_children_give_numpys_pools_words_and_draws(seed, condition, replicate):
    pools, states = seed_sequence.run_pools(seed, condition, replicate, CHILDREN)
    for index in range(CHILDREN):
        numpy_child = np.random.SeedSequence(seed, spawn_key=(condition, replicate, index))
        ours = seed_sequence.ChildSequence(pools[index], states[index])
        assert np.array_equal(ours.pool, numpy_child.pool)
        for n_words, dtype in ((1, np.uint64), (4, np.uint64), (3, np.uint64), (7, np.uint32)):
            assert np.array_equal(
                ours.generate_state(n_words, dtype), numpy_child.generate_state(n_words, dtype)
            )
        draws = np.random.Generator(np.random.PCG64(ours)).standard_normal(5)
        assert np.array_equal(draws, np.random.default_rng(numpy_child).standard_normal(5))


def test_the_spawned_children_are_those_of_spawn():
    """Child ``i`` of the run is numpy's ``spawn``'s child ``i``: docs/model.md's plan."""
    spawned = np.random.SeedSequence(7, spawn_key=(3, 11)).spawn(CHILDREN)
    streams = RunStreams(7, 3, 11)
    for index, numpy_child in enumerate(spawned):
        assert np.array_equal(streams.child(index).generate_state(4, np.uint64),
                              numpy_child.generate_state(4, np.uint64))  # fmt: skip
    assert streams.robot_init.random() == np.random.default_rng(spawned[0]).random()
    assert link_key(7, 3, 11) == spawned[5].generate_state(1, np.uint64)[0]
    rates = np.array([0.5, 0.0])
    unit = np.random.default_rng(spawned[FAILURE_STREAM]).standard_exponential(2)
    assert np.array_equal(streams.failure_times(rates), [unit[0] / 0.5, np.inf])


def test_a_child_refuses_what_numpy_refuses():
    pools, states = seed_sequence.run_pools(1, 0, 0, 1)
    with pytest.raises(ValueError, match="uint32 or uint64"):
        seed_sequence.ChildSequence(pools[0], states[0]).generate_state(2, np.int64)
    with pytest.raises(ValueError, match="non-negative"):
        np.random.SeedSequence(1, spawn_key=(-1, 0))
    with pytest.raises(ValueError, match="non-negative"):
        seed_sequence.run_pools(1, -1, 0, 1)


def test_a_stream_pickles_and_copies_with_its_state():
    import copy
    import pickle

    stream = RunStreams(5, 1, 2).target
    stream.random(5)  # a state away from the seed's
    for twin in (pickle.loads(pickle.dumps(stream)), copy.deepcopy(stream)):
        assert np.array_equal(twin.random(3), copy.deepcopy(stream).random(3))


def test_the_check_against_numpy_can_fail(monkeypatch):
    assert seed_sequence.agrees_with_numpy()
    right = seed_sequence.run_pools

    def one_bit_off(*key):
        pools, states = right(*key)
        pools[0, 0] ^= 1
        return pools, states

    monkeypatch.setattr(seed_sequence, "run_pools", one_bit_off)
    assert not seed_sequence.agrees_with_numpy.__wrapped__()


def test_runs_are_the_same_on_numpys_own_children(monkeypatch):
    """Where the check fails, the streams are numpy's SeedSequence's: the same run."""
    scenario = make_scenario(n_robots=12, duration=3.0, obs_noise=0.5, prior="uniform")
    compiled = simulate_run(scenario, seed=5, replicate=2).metrics
    monkeypatch.setattr(seed_sequence, "agrees_with_numpy", lambda: False)
    assert isinstance(RunStreams(5, 0, 2).child(0), np.random.SeedSequence)
    assert simulate_run(scenario, seed=5, replicate=2).metrics == compiled
