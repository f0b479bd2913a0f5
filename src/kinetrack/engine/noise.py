"""Normal noise drawn in compiled code: the robots' headings, the targets' turns and the
sensing noise of :mod:`kinetrack.random`'s streams, value for value what numpy draws."""

from __future__ import annotations

import numpy as np
from numba import njit


def standard_normal(generator: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """``generator.standard_normal(shape)``, drawn in compiled code: the same values, in the
    same order, leaving the generator in the same state (numba's own port of numpy's
    ziggurat), at about a third of the cost per draw of numpy's, which calls its bit
    generator through a pointer for every draw.

    Returns a new float64 array of ``shape``.
    """
    out = np.empty(shape, dtype=np.float64)
    _fill_standard_normal(generator, out.reshape(-1))
    return out


@njit(cache=True, nogil=True)  # as numpy's fill, which releases the GIL too
def _fill_standard_normal(generator, out):
    for index in range(out.shape[0]):
        out[index] = generator.standard_normal()
