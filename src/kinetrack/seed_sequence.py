"""The children of a run's ``numpy.random.SeedSequence``, their words made in compiled code.

A run draws from the children ``SeedSequence(seed, spawn_key=(condition, replicate, i))``
(:mod:`kinetrack.random`). numpy assembles a child's entropy in Python-level code, about
18 us a child, and a short run makes three: two fifths of a 2-step run. numpy has no call
that makes many at once, so :func:`run_pools` mixes the pools of all of a run's children
in one compiled call, with the hash of ``numpy.random.SeedSequence`` (O'Neill's
``seed_seq`` with numpy's constants, which numpy keeps fixed for stream compatibility),
and :class:`ChildSequence` hands a pool's words to numpy's own bit generators through
numpy's ``ISeedSequence`` interface.

:func:`agrees_with_numpy` compares the words with numpy's SeedSequence for keys of one and
of several 32-bit words; :mod:`kinetrack.random` uses these children only where it does,
and numpy's own otherwise, so the draws are numpy's either way.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit
from numpy.random.bit_generator import ISeedSequence

POOL_SIZE = 4  # numpy's DEFAULT_POOL_SIZE, in 32-bit words
MASK_32 = np.uint64(0xFFFFFFFF)
INIT_A = np.uint64(0x43B0D7E5)
MULT_A = np.uint64(0x931E8875)
INIT_B = np.uint64(0x8B51F9DD)
MULT_B = np.uint64(0x58F38DED)
MIX_MULT_L = np.uint64(0xCA01F9DD)
MIX_MULT_R = np.uint64(0x4973F715)
XSHIFT = np.uint64(16)
STATE_WORDS = 4
"""64-bit words a PCG64 asks of its seed sequence, made with each pool."""


def entropy_words(value: int) -> list[int]:
    """``value`` (an int >= 0) as 32-bit words, least significant first, ``[0]`` for 0:
    how SeedSequence reads an integer of its entropy or spawn key (and, as it does,
    refuses a negative one: ``ValueError``)."""
    value = int(value)
    if value < 0:
        raise ValueError("expected non-negative integer")
    if value < 2**32:
        return [value]
    words = []
    while value:
        words.append(value & 0xFFFFFFFF)
        value >>= 32
    return words


def run_pools(
    seed: int, condition: int, replicate: int, children: int
) -> tuple[np.ndarray, np.ndarray]:
    """The pools of children ``0 .. children - 1`` of ``SeedSequence(seed,
    spawn_key=(condition, replicate))``, (children, POOL_SIZE) uint32, and the first
    :data:`STATE_WORDS` 64-bit words each generates, (children, STATE_WORDS) uint64."""
    run = entropy_words(seed)
    if len(run) < POOL_SIZE:  # numpy pads the entropy of a spawned sequence
        run += [0] * (POOL_SIZE - len(run))
    prefix = np.array(run + entropy_words(condition) + entropy_words(replicate), np.uint64)
    return _mixed_pools(prefix, children)


class ChildSequence(ISeedSequence):
    """One child of a run's sequence, as numpy's ``ISeedSequence``: a bit generator
    seeded with it (``np.random.PCG64(child)``) is the one seeded with numpy's own child.

    ``pool`` and ``state`` are the child's rows of :func:`run_pools`.
    """

    __slots__ = ("_pool", "_state")

    def __init__(self, pool: np.ndarray, state: np.ndarray) -> None:
        self._pool = pool
        self._state = state

    @property
    def pool(self) -> np.ndarray:
        """The mixed entropy pool, (POOL_SIZE,) uint32, as ``SeedSequence.pool``."""
        return self._pool.copy()

    def generate_state(self, n_words: int, dtype: type = np.uint32) -> np.ndarray:
        """``SeedSequence.generate_state``: ``n_words`` words of ``dtype`` (uint32 or
        uint64) from the pool."""
        if dtype is np.uint64 and n_words == STATE_WORDS:  # PCG64's: made with the pool
            return self._state.copy()
        wide = np.dtype(dtype)
        if wide not in (np.dtype(np.uint32), np.dtype(np.uint64)):
            raise ValueError("only support uint32 or uint64")
        if wide == np.dtype(np.uint32):
            return _state_words(self._pool, int(n_words))
        return _wide_state_words(self._pool, int(n_words))


@functools.cache
def agrees_with_numpy() -> bool:
    """Whether :func:`run_pools` and :class:`ChildSequence` give numpy's SeedSequence's
    pools and words, for keys of one word and of several (checked once a process)."""
    for seed, condition, replicate in ((0, 0, 0), (2026, 3, 17), (2**63 - 1, 2**33 + 5, 2**40)):
        pools, states = run_pools(seed, condition, replicate, 3)
        for index in range(3):
            numpy_child = np.random.SeedSequence(seed, spawn_key=(condition, replicate, index))
            ours = ChildSequence(pools[index], states[index])
            same = np.array_equal(ours.pool, numpy_child.pool) and all(
                np.array_equal(ours.generate_state(n, dtype), numpy_child.generate_state(n, dtype))
                for n, dtype in ((1, np.uint64), (4, np.uint64), (5, np.uint64), (9, np.uint32))
            )
            if not same:
                return False
    return True


@njit(cache=True)
def _hash(value, hash_const):
    """numpy's ``hashmix``: ``value`` hashed and the updated hash constant."""
    value = value ^ hash_const
    hash_const = (hash_const * MULT_A) & MASK_32
    value = (value * hash_const) & MASK_32
    return value ^ (value >> XSHIFT), hash_const


@njit(cache=True)
def _mix(x, y):
    """numpy's ``mix`` of two pool words."""
    result = ((MIX_MULT_L * x) - (MIX_MULT_R * y)) & MASK_32
    return result ^ (result >> XSHIFT)


@njit(cache=True)
def _mixed_pools(prefix, children):
    """:func:`run_pools` of the entropy ``prefix`` (uint64 words holding 32-bit values)
    followed by each child's index."""
    pools = np.empty((children, POOL_SIZE), dtype=np.uint32)
    states = np.empty((children, STATE_WORDS), dtype=np.uint64)
    size = prefix.shape[0] + 1
    entropy = np.zeros(max(size, POOL_SIZE), dtype=np.uint64)
    entropy[: prefix.shape[0]] = prefix
    mixer = np.empty(POOL_SIZE, dtype=np.uint64)
    for child in range(children):
        entropy[size - 1] = child
        hash_const = INIT_A
        for i in range(POOL_SIZE):  # the entropy, then zeros, up to the pool's size
            value = entropy[i] if i < size else np.uint64(0)
            mixer[i], hash_const = _hash(value, hash_const)
        for i_src in range(POOL_SIZE):  # every word into every other
            for i_dst in range(POOL_SIZE):
                if i_src != i_dst:
                    hashed, hash_const = _hash(mixer[i_src], hash_const)
                    mixer[i_dst] = _mix(mixer[i_dst], hashed)
        for i_src in range(POOL_SIZE, size):  # the entropy past the pool's size
            for i_dst in range(POOL_SIZE):
                hashed, hash_const = _hash(entropy[i_src], hash_const)
                mixer[i_dst] = _mix(mixer[i_dst], hashed)
        for i in range(POOL_SIZE):
            pools[child, i] = mixer[i]
        states[child] = _wide_state_words(pools[child], STATE_WORDS)
    return pools, states


@njit(cache=True)
def _state_words(pool, n_words):
    """numpy's ``generate_state(n_words)``: ``n_words`` uint32 words from ``pool``."""
    out = np.empty(n_words, dtype=np.uint32)
    hash_const = INIT_B
    for i in range(n_words):
        value = np.uint64(pool[i % pool.shape[0]]) ^ hash_const
        hash_const = (hash_const * MULT_B) & MASK_32
        value = (value * hash_const) & MASK_32
        out[i] = value ^ (value >> XSHIFT)
    return out


@njit(cache=True)
def _wide_state_words(pool, n_words):
    """numpy's ``generate_state(n_words, np.uint64)``: twice as many uint32 words, taken
    in little-endian pairs (numpy views them so on every machine)."""
    words = _state_words(pool, 2 * n_words)
    out = np.empty(n_words, dtype=np.uint64)
    for i in range(n_words):
        out[i] = np.uint64(words[2 * i]) | (np.uint64(words[2 * i + 1]) << np.uint64(32))
    return out
