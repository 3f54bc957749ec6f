"""The random stream of :class:`~stgmm_lib.rl.kernel.RandomStream`, read inside compiled loops.

A compiled loop that runs many trials (a whole learning procedure, all episodes of a Mountain Car run) cannot go back
to Python for more random numbers, so it keeps them in a :class:`GeneratorStream`: the numpy Generator itself (numba
calls its bit generator directly) and a buffer of fixed size. :func:`reserve` refills the buffer exactly as
:meth:`RandomStream.reserve <stgmm_lib.rl.kernel.RandomStream.reserve>` does: when fewer than ``n`` numbers are
unread, the unread ones move to the front and ``max(4 n, block)`` fresh numbers follow them. So the k-th number a
loop reads is the k-th number ``generator.random()`` returns, and the generator is left where a
:class:`~stgmm_lib.rl.kernel.RandomStream` would have left it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jit import njit
from .kernel import Uniforms, draw

__all__ = ["GeneratorStream", "new_stream", "reserve", "uniform"]

BLOCK = 4096
"""Numbers drawn from the generator at a time, at least (the default block of RandomStream)."""


class GeneratorStream(NamedTuple):
    """Uniform random numbers in [0, 1) from a numpy Generator, buffered for compiled loops.

    Attributes
    ----------
    generator : numpy.random.Generator
    values : ndarray, shape (capacity,)
        The buffer; ``values[position[0]:size[0]]`` are drawn and not yet read.
    size : ndarray of int64, shape (1,)
        Numbers in the buffer.
    position : ndarray of int64, shape (1,)
        Next number to read.
    largest : int
        Largest ``n`` :func:`reserve` may be asked for.
    """

    generator: np.random.Generator
    values: np.ndarray
    size: np.ndarray
    position: np.ndarray
    largest: int


def new_stream(random_state: int | np.random.SeedSequence | np.random.Generator | None, largest: int
               ) -> GeneratorStream:
    """An empty stream of the generator ``numpy.random.default_rng(random_state)``.

    Parameters
    ----------
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
    largest : int
        Largest number of unread values a loop will :func:`reserve` at once (>= 1).
    """
    largest = int(largest)
    if largest < 1:
        raise ValueError(f"largest must be >= 1, got {largest}")
    capacity = largest - 1 + max(4 * largest, BLOCK)
    return GeneratorStream(np.random.default_rng(random_state), np.zeros(capacity), np.zeros(1, dtype=np.int64),
                           np.zeros(1, dtype=np.int64), largest)


@njit
def reserve(stream: GeneratorStream, n: int) -> Uniforms:
    """The stream with at least ``n`` unread numbers (``n <= stream.largest``) as the kernels read it."""
    if n > stream.largest:
        raise ValueError("more random numbers reserved at once than the stream was made for")
    start, size = stream.position[0], stream.size[0]
    unread = size - start
    if unread < n:
        values = stream.values
        for k in range(unread):
            values[k] = values[start + k]
        fresh = max(4 * n, BLOCK)
        for k in range(unread, unread + fresh):
            values[k] = stream.generator.random()
        stream.size[0] = unread + fresh
        stream.position[0] = 0
    return Uniforms(stream.values[: stream.size[0]], stream.position)


@njit
def uniform(stream: GeneratorStream) -> float:
    """The next number of the stream."""
    return draw(reserve(stream, 1))
