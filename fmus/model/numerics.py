"""Math for floats and arrays alike, and the paper's sgn and sat (Section II, ERRATA 1).

Every model function takes Python floats (fast path, ``math``) or numpy arrays (vectorised
path, used by the reference) alike: ``math_for`` picks the namespace.
"""
from __future__ import annotations

import math

import numpy as np


class ScalarMath:
    sin, cos, tanh, sqrt, exp, log = math.sin, math.cos, math.tanh, math.sqrt, math.exp, math.log

    @staticmethod
    def clip(x, lo, hi):
        return lo if x < lo else hi if x > hi else x

    @staticmethod
    def maximum(x, lo):
        return lo if x < lo else x


class ArrayMath:
    sin, cos, tanh, sqrt, exp, log = np.sin, np.cos, np.tanh, np.sqrt, np.exp, np.log
    clip, maximum = staticmethod(np.clip), staticmethod(np.maximum)


def math_for(*values):
    """math for plain floats, numpy as soon as one argument is an array."""
    for v in values:
        if type(v) is not float and isinstance(v, np.ndarray):  # a float: no numpy lookup
            return ArrayMath
    return ScalarMath


def clip(x, lo, hi):
    """x clipped to [lo, hi], float or array (ScalarMath.clip, np.clip)."""
    if type(x) is float:  # the FMUs' per-step path: no namespace lookup
        return lo if x < lo else hi if x > hi else x
    return math_for(x).clip(x, lo, hi)


def sgn(x):
    """sgn(x) = 1, -1, 0 for x > 0, x < 0, x = 0 (the paper's sign function, sgn(0) = 0)."""
    return (x > 0) * 1.0 - (x < 0) * 1.0


def sat(x, M):
    """sat(x, M) = M if x > M, -M if x < -M, else x (ERRATA 1 fixes the printed x < M)."""
    if type(x) is float:  # the FMUs' per-step path: no namespace lookup
        return -M if x < -M else M if x > M else x
    return math_for(x).clip(x, -M, M)


TINY_ROOT = 1e-12  # floor for sqrt(1 - d^2) at the surface and the bottom, where (12) divides by zero
