"""Normal noise drawn in compiled code: the robots' headings, the targets' turns and the
sensing noise of :mod:`kinetrack.random`'s streams, value for value what numpy draws."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

COMPILED_DRAWS = 16_384
"""Draws from which :func:`standard_normal` fills the array in compiled code. Handing a
generator to numba costs about 25-35 us (its bit generator's ctypes interface is built
the first time, and every run's streams are new), and the compiled draw is only about a
tenth cheaper than numpy's, so smaller draws are numpy's own: the same values either
way."""


def standard_normal(generator: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """``generator.standard_normal(shape)``: the same values, in the same order, leaving
    the generator in the same state. From :data:`COMPILED_DRAWS` values on they are drawn
    in compiled code (numba's own port of numpy's ziggurat), which avoids numpy's call to
    its bit generator through a pointer for every draw.

    Returns a new float64 array of ``shape``.
    """
    if math.prod(shape) < COMPILED_DRAWS:
        return generator.standard_normal(shape)
    out = np.empty(shape, dtype=np.float64)
    _fill_standard_normal(generator, out.reshape(-1))
    return out


@njit(cache=True, nogil=True)  # as numpy's fill, which releases the GIL too
def _fill_standard_normal(generator, out):
    for index in range(out.shape[0]):
        out[index] = generator.standard_normal()
