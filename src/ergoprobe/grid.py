"""The box workspace and cell-centred tensor grids over it.

Every gridded quantity (target density, estimate, evaluation masks) lives on a :class:`Grid`.
Depends on numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ergoprobe._types import Array, Points
from ergoprobe.errors import ConfigError


def as_bounds(bounds: object) -> Array:
    """Validate workspace bounds.

    Parameters
    ----------
    bounds
        ``(n, 2)`` rows ``[l_i, u_i]`` with ``l_i < u_i``.

    Returns
    -------
    numpy.ndarray
        ``(n, 2)`` float64 copy.
    """
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] not in (1, 2, 3):
        raise ConfigError(f"bounds must be a list of n [low, high] pairs with n in 1..3, got {bounds!r}")
    if not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
        raise ConfigError(f"bounds need finite low < high on every axis, got {b.tolist()}")
    return b


@dataclass(frozen=True, eq=False)
class Grid:
    """A cell-centred tensor grid over the box ``bounds``.

    Parameters
    ----------
    bounds
        ``(n, 2)`` workspace box ``[l_i, u_i]``.
    shape
        ``(N_1, ..., N_n)`` number of cells per axis.
    """

    bounds: Array
    shape: tuple[int, ...]
    _axes: tuple[Array, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        b = as_bounds(self.bounds)
        shape = tuple(int(s) for s in self.shape)
        if len(shape) != b.shape[0] or min(shape) < 1:
            raise ConfigError(f"grid shape {self.shape} does not match {b.shape[0]} dimensions")
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "shape", shape)
        axes = tuple(b[i, 0] + (np.arange(shape[i]) + 0.5) * (b[i, 1] - b[i, 0]) / shape[i] for i in range(len(shape)))
        object.__setattr__(self, "_axes", axes)

    @classmethod
    def regular(cls, bounds: object, cells: int) -> Grid:
        """A grid with ``cells`` cells along the longest axis and square-ish cells."""
        b = as_bounds(bounds)
        L = b[:, 1] - b[:, 0]
        shape = tuple(max(2, int(round(cells * Li / L.max()))) for Li in L)
        return cls(b, shape)

    @property
    def n(self) -> int:
        """Number of dimensions."""
        return len(self.shape)

    @property
    def axes(self) -> tuple[Array, ...]:
        """Cell-centre coordinates per axis, each ``(N_i,)``."""
        return self._axes

    @property
    def spacing(self) -> Array:
        """``(n,)`` cell widths."""
        return (self.bounds[:, 1] - self.bounds[:, 0]) / np.asarray(self.shape)

    @property
    def cell_volume(self) -> float:
        """Volume (area in 2D) of one cell."""
        return float(np.prod(self.spacing))

    @property
    def size(self) -> int:
        """Total number of cells."""
        return int(np.prod(self.shape))

    @cached_property
    def points(self) -> Points:
        """``(size, n)`` all cell centres in C order."""
        mesh = np.meshgrid(*self.axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def cell_index(self, x: Points) -> np.ndarray:
        """Flat C-order cell index of each point, clipped into the grid.

        Parameters
        ----------
        x
            ``(m, n)`` points.

        Returns
        -------
        numpy.ndarray
            ``(m,)`` int64 indices in ``[0, size)``.
        """
        x = np.atleast_2d(x)
        idx = np.floor((x - self.bounds[:, 0]) / self.spacing).astype(np.int64)
        idx = np.clip(idx, 0, np.asarray(self.shape) - 1)
        return np.ravel_multi_index(tuple(idx.T), self.shape)
