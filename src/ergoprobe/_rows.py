"""A growing block of rows in one contiguous array: what a long run accumulates (the samples
the estimator received, the surface contacts) without one small array object per update,
whose headers cost more than the numbers they hold. Depends on numpy.
"""

from __future__ import annotations

import numpy as np

#: Rows a buffer starts with; it then grows by half its size when full.
START_ROWS = 1024


class Rows:
    """Rows of shape ``shape`` and dtype ``dtype``, appended one block at a time.

    Parameters
    ----------
    shape
        The shape of one row (``()`` for scalars, ``(n,)`` for points).
    dtype
        The rows' dtype.
    """

    def __init__(self, shape: tuple[int, ...] = (), dtype: type | np.dtype = float):
        self._data = np.empty((START_ROWS, *shape), dtype=dtype)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def extend(self, block: np.ndarray) -> None:
        """Append the rows of ``block`` ``(m, *shape)``."""
        m = len(block)
        if self._n + m > len(self._data):
            grown = np.empty((max(self._n + m, len(self._data) * 3 // 2), *self._data.shape[1:]), self._data.dtype)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        self._data[self._n : self._n + m] = block
        self._n += m

    def append(self, row: np.ndarray) -> None:
        """Append one row ``shape``."""
        self.extend(np.asarray(row)[None])

    def view(self) -> np.ndarray:
        """``(len(self), *shape)`` the rows so far, read only (later appends never change them)."""
        out = self._data[: self._n]
        out.flags.writeable = False
        return out

    @property
    def nbytes(self) -> int:
        """Bytes held (the filled rows and the room ahead)."""
        return int(self._data.nbytes)
