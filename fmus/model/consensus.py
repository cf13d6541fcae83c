"""Consensus along the line graph: what one estimate adds to the partial sums that travel
along the line, and the average taken from the full sums.
"""
from __future__ import annotations

import math


SUM_TERMS = ("n_est", "sum_alpha", "sum_k", "sum_omega", "sum_cos_phi", "sum_sin_phi")


def estimate_terms(params):
    """What one estimate (alpha, k, omega, phi) adds to the line's partial sums (``SUM_TERMS``):
    a count, the three parameters, and phi as a unit vector (so the phase averages on the circle)."""
    alpha, k, omega, phi = params
    return (1.0, alpha, k, omega, math.cos(phi), math.sin(phi))


def average_of_terms(total):
    """The average estimate from summed ``estimate_terms``: the mean of alpha, k, omega, and the
    direction of the mean unit vector for phi (in (-pi, pi]; the circular mean)."""
    n, alpha, k, omega, c, s = total
    return (alpha / n, k / n, omega / n, math.atan2(s, c))
