"""Array-shape aliases used in type hints across ergoprobe.

The aliases document the expected shape in their names; numpy does not check them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: ``(n,)`` a single point or state.
Vector = NDArray[np.float64]
#: ``(m, n)`` a batch of points, one per row.
Points = NDArray[np.float64]
#: ``(K_1, ..., K_n)`` Fourier coefficients in tensor layout.
Coeffs = NDArray[np.float64]
#: ``(N_1, ..., N_n)`` values on a cell-centred tensor grid.
GridValues = NDArray[np.float64]
