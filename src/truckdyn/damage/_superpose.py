"""The compiled superposition of :meth:`truckdyn.damage.pavement.ResponseTable.wheel_tables`
(no allocation per tyre; the same arithmetic, in the same order, as the array form it replaced)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def superpose(packed: np.ndarray, r: np.ndarray, d: np.ndarray, lo: int, hi: int
              ) -> np.ndarray:
    """``sum_i (1 - f_i) packed[j_i, lo:hi] + f_i packed[j_i + 1, lo:hi]``: the responses
    ``packed`` (R, K, C) on the radii ``r`` (R,), interpolated linearly at the distances ``d``
    (m, each in ``[r[0], r[-1]]``) and summed over them, for the loads ``lo:hi``; (hi - lo, C)."""
    nr = r.size
    nc = packed.shape[2]
    out = np.zeros((hi - lo, nc))
    for di in d:
        j = min(np.searchsorted(r, di, side="right") - 1, nr - 2)
        f = (di - r[j]) / (r[j + 1] - r[j])
        g = 1.0 - f
        for k in range(lo, hi):
            for c in range(nc):
                out[k - lo, c] += g * packed[j, k, c] + f * packed[j + 1, k, c]
    return out
