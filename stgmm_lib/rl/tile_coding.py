"""Tile coding of continuous states into sparse binary features (Sutton and Barto 2018, section 9.5.4).

A state ``x`` of ``d`` continuous variables is scaled so that one tile spans ``1`` unit in every dimension, then
covered by ``n_tilings`` grids, each displaced by a fraction of a tile. The displacement of tiling ``t`` in
dimension ``k`` is ``t * (2k + 1) / n_tilings`` tile widths: the asymmetric "1, 3, 5, ..." offsets Sutton and Barto
recommend (and that Sutton's ``tiles3`` software uses) instead of a uniform diagonal shift. Each tiling contributes
exactly one active tile, so a state is represented by ``n_tilings`` integer feature indices.

Two index spaces are offered:

* dense grids (``hash_size=None``): every tile of every tiling has its own index, ``n_features =
  n_tilings * prod(n_tiles + 1)`` (one extra tile per dimension holds the displaced edge);
* hashing (``hash_size=H``): the integer tile coordinates are hashed into ``H`` indices with a fixed multiplicative
  hash, like ``tiles3`` used with an integer table size; collisions are possible but the memory is bounded and the
  state range need not be bounded.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .kernel import TileGrid

__all__ = ["TileCoder"]

_HASH_MULTIPLIERS = np.array(
    [0x9E3779B1, 0x85EBCA77, 0xC2B2AE3D, 0x27D4EB2F, 0x165667B1, 0xD3A2646C, 0xFD7046C5, 0xB55A4F09],
    dtype=np.int64,
)


class TileCoder:
    """Sutton's tile coding with asymmetric offsets, on dense grids or hashed.

    Parameters
    ----------
    low, high : sequence of float, length d
        Range of each state variable (same units as the states). States outside are clipped to the range on dense
        grids; with hashing they are coded as they are.
    n_tiles : int or sequence of int
        Tiles per dimension in one tiling (the tile width is ``(high - low) / n_tiles``).
    n_tilings : int
        Number of displaced tilings (= number of active features per state). Sutton recommends a power of two
        ``>= 4 d``.
    hash_size : int, optional
        Number of feature indices when hashing; ``None`` for dense grids.

    Attributes
    ----------
    n_features : int
        Size of the feature index space.

    Examples
    --------
    >>> coder = TileCoder(low=[-1.2, -0.07], high=[0.6, 0.07], n_tiles=8, n_tilings=8)
    >>> coder(np.array([-0.5, 0.0])).shape
    (8,)
    """

    def __init__(
        self,
        *,
        low: Sequence[float],
        high: Sequence[float],
        n_tiles: int | Sequence[int],
        n_tilings: int,
        hash_size: int | None = None,
    ) -> None:
        low_arr = np.asarray(low, dtype=float).ravel()
        high_arr = np.asarray(high, dtype=float).ravel()
        if low_arr.shape != high_arr.shape or low_arr.size == 0:
            raise ValueError(f"low and high must be non-empty and of equal length, got {low_arr.size} and {high_arr.size}")
        if not np.all(high_arr > low_arr):
            raise ValueError(f"every high must exceed its low, got low={low_arr.tolist()} high={high_arr.tolist()}")
        tiles = np.broadcast_to(np.asarray(n_tiles, dtype=np.int64), low_arr.shape).copy()
        if np.any(tiles < 1):
            raise ValueError(f"n_tiles must be >= 1 in every dimension, got {tiles.tolist()}")
        if int(n_tilings) < 1:
            raise ValueError(f"n_tilings must be >= 1, got {n_tilings}")
        if hash_size is not None and int(hash_size) < 1:
            raise ValueError(f"hash_size must be a positive integer or None, got {hash_size}")
        if low_arr.size > _HASH_MULTIPLIERS.size - 1:
            raise ValueError(f"at most {_HASH_MULTIPLIERS.size - 1} state dimensions are supported, got {low_arr.size}")
        self.low = low_arr
        self.high = high_arr
        self.n_tiles = tiles
        self.n_tilings = int(n_tilings)
        self.hash_size = None if hash_size is None else int(hash_size)
        self.dim = low_arr.size
        self._scale = tiles * self.n_tilings / (high_arr - low_arr)
        tiling = np.arange(self.n_tilings, dtype=np.int64)[:, None]
        # displacement of tiling t in dimension k, in units of 1/n_tilings tile: t*(2k+1), reduced modulo one tile
        self._offsets = (tiling * (2 * np.arange(self.dim, dtype=np.int64) + 1)) % self.n_tilings
        self._grid = tiles + 1
        self._strides = np.concatenate([np.cumprod(self._grid[::-1])[::-1][1:], [1]]).astype(np.int64)
        self._tiling_base = tiling.ravel() * int(np.prod(self._grid))
        self._max_q = tiles * self.n_tilings
        self.n_features = self.hash_size if self.hash_size is not None else int(self.n_tilings * np.prod(self._grid))

    def grid(self) -> TileGrid:
        """The dense tile coding as the arrays the compiled kernel reads (:func:`stgmm_lib.rl.kernel.active_tiles`).

        Raises
        ------
        ValueError
            If the coder hashes (the kernel codes dense grids only).
        """
        if self.hash_size is not None:
            raise ValueError("the compiled kernel codes dense grids only; create the TileCoder with hash_size=None")
        return TileGrid(low=self.low.copy(), scale=self._scale.astype(float), top=self._max_q.astype(np.int64),
                        offsets=np.ascontiguousarray(self._offsets, dtype=np.int64),
                        strides=self._strides.astype(np.int64), tiling_base=self._tiling_base.astype(np.int64),
                        n_tilings=self.n_tilings)

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """Active feature indices of one state.

        Parameters
        ----------
        state : ndarray, shape (d,)
            The state, in the units of ``low``/``high``.

        Returns
        -------
        ndarray of int64, shape (n_tilings,)
            One index per tiling, in ``[0, n_features)``.
        """
        return self.encode(np.asarray(state, dtype=float).reshape(1, -1))[0]

    def encode(self, states: np.ndarray) -> np.ndarray:
        """Active feature indices of many states.

        Parameters
        ----------
        states : ndarray, shape (N, d)

        Returns
        -------
        ndarray of int64, shape (N, n_tilings)
        """
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != self.dim:
            raise ValueError(f"states must have shape (N, {self.dim}), got {states.shape}")
        if not np.all(np.isfinite(states)):
            raise ValueError(f"state {states[~np.isfinite(states).all(axis=1)][0].tolist()} is not finite: a NaN or "
                             "infinite state has no tile (check the environment's state computation)")
        quantised = np.floor((states - self.low) * self._scale).astype(np.int64)
        if self.hash_size is None:
            quantised = np.clip(quantised, 0, self._max_q)
        coords = (quantised[:, None, :] + self._offsets[None, :, :]) // self.n_tilings  # (N, tilings, d)
        if self.hash_size is None:
            return self._tiling_base[None, :] + coords @ self._strides
        tiling = np.broadcast_to(np.arange(self.n_tilings, dtype=np.int64)[None, :, None], coords.shape[:2] + (1,))
        keyed = np.concatenate([tiling, coords], axis=2)
        mixed = (keyed * _HASH_MULTIPLIERS[: self.dim + 1]).sum(axis=2)
        mixed ^= mixed >> 29
        return mixed % self.hash_size
