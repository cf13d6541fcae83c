"""The sensor model: what a drifter measures of its own state, with seeded noise
(docs/estimation.md).  Used alike by the controller FMU and the reference.
"""
from __future__ import annotations

import math

import numpy as np

SIGNALS = ("x", "z", "v", "a", "fz")  #: what a drifter senses of itself, in the order noise is drawn


def signal_scales(H, alpha, k, omega, peaks=None):
    """Scale of each measured signal for the true wave, the unit of the noise model [SI units].

    v: the largest |fx| (alpha pi / H: surface and bottom);  fz: alpha |k|, the largest |fz|
    (where |W| = 1: mid-depth);  a: omega times v's scale, the largest |dfx/dt| at a fixed point
    (the size of a drifter's acceleration);  x: 1 / |k|, the distance over which the wave phase
    changes by 1 rad;  z: H / pi, the height over which pi z / H changes by 1 rad.  The flow
    depends on x and z only through k x and pi z / H, so "noise of 1 % of the scale" means, for
    every signal alike, an error of 1 % of the wave's amplitude (v, fz, a) or of 0.01 rad in its
    argument (x, z).  One scale per signal for the whole water column (not the local amplitude at
    the drifter's depth), so the noise is a property of the sensor, not of where the drifter is.

    ``peaks``: in a stratified column, (max |W|, max |W'|) of its mode 1 (``modes.Mode.peaks``;
    W normalised to a nodal max |W| of 1), which take the places of 1 and pi / H: v = alpha
    max |W'|, a = omega alpha max |W'|, fz = alpha |k| max |W|, z = max |W| / max |W'| (the
    height over which W changes by its whole amplitude where it is steepest), x as above (omega
    the mode's).  None: the uniform column's formulas.

    Water that is not one wave of one mode (a two-layer or several-wave ``[blocks.ocean]``) gets
    no peaks: its noise is sized by the mission's [wave] as a uniform wave (1), i.e. by the first
    wave of a superposition, and in a two-layer block by the mode-1 wave that [wave] states (the
    examples set it so that alpha pi / H is the upper layer's speed; fz and z then are that
    wave's, not the layers' a omega and interface).
    """
    if peaks is None:
        return {"x": 1.0 / abs(k), "z": H / math.pi, "v": alpha * math.pi / H,
                "fz": alpha * abs(k), "a": omega * alpha * math.pi / H}
    W, dW = peaks
    return {"x": 1.0 / abs(k), "z": W / dW, "v": alpha * dW, "fz": alpha * abs(k) * W,
            "a": omega * alpha * dW}


def add_noise(rng, signals, level, scales):
    """Measured signals: each signal named in ``scales`` plus level * scale * N(0, 1), independent
    per sample and per signal (rng: numpy Generator); other signals (t) are returned unchanged.

    signals: dict name -> float or array (x, z, v, a, fz, ...); level: e.g. 0.01 for 1 %;
    scales: dict name -> scale, normally ``signal_scales`` of the true wave.
    """
    out = {}
    for name, value in signals.items():
        if name in scales and level:
            noise = level * scales[name] * rng.standard_normal(np.shape(value))
            out[name] = value + (float(noise) if np.ndim(value) == 0 else noise)
        else:
            out[name] = value
    return out


class Sensors:
    """One drifter's own sensors as its estimator sees them: each sample of ``SIGNALS`` plus
    ``noise`` * scale * N(0, 1), drawn from a generator seeded once (noise 0: exact values).

    The controller FMU and the monolithic reference both build it from the drifter's Settings,
    so with the same seed they draw the same noise.
    """

    def __init__(self, noise: float, seed: int, scales: dict):
        self.noise = float(noise)
        self.scales = dict(scales)
        self._rng = np.random.default_rng(seed) if self.noise > 0 else None

    def measure(self, x, z, v, a, fz):
        """(x, z, v, a, fz) as measured."""
        if self._rng is None:
            return x, z, v, a, fz
        m = add_noise(self._rng, dict(x=x, z=z, v=v, a=a, fz=fz), self.noise, self.scales)
        return m["x"], m["z"], m["v"], m["a"], m["fz"]
