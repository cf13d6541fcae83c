"""Smoothing of noisy tracks before the zero-crossing detector.
"""
from __future__ import annotations

import numpy as np


def savgol_smooth(y, half):
    """Cubic Savitzky-Golay smoothing over 2 half + 1 samples: each sample replaced by the value at
    its centre of the least-squares cubic through its window (exact for cubics, so a smooth track
    keeps its shape while white noise shrinks by about sqrt(2.1 / (2 half + 1))).  The first and
    last ``half`` samples take the cubic fitted to the first and last window."""
    y = np.asarray(y, float)
    m = int(half)
    if m < 2 or y.size < 2 * m + 1:
        return y.copy()
    j = np.arange(-m, m + 1, dtype=float)
    w = 3.0 * (3 * m * m + 3 * m - 1 - 5 * j * j) / ((2 * m + 1) * (4 * m * m + 4 * m - 3))
    out = np.empty_like(y)
    out[m:-m] = np.convolve(y, w, mode="valid")  # w is symmetric
    for sl, at in ((slice(0, 2 * m + 1), slice(0, m)), (slice(-2 * m - 1, None), slice(-m, None))):
        c = np.polyfit(j, y[sl], 3)
        out[at] = np.polyval(c, j[:m] if at.start == 0 else j[-m:])
    return out
