"""``[fleet]`` in a mission file: many drifters without writing each ``[[drifters]]`` table.

    [fleet]                          [fleet]
    layout = "line"                  layout = "random"
    n = 64                           n = 64
    x0 = 0.0      # [m] first x      seed = 1
    dx = 20.0     # [m] spacing      x_range = [0.0, 1000.0]   # [m]
    z = -50.0     # [m], or a list   z_range = [-95.0, -5.0]   # [m], inside [-H, 0]
                  # cycled: [-95.0, -5.0]

Expanded into the same starts the rest of the code uses, after any ``[[drifters]]`` of the file,
in order of increasing x (drifter i of a fleet is its i-th from the left; ``random`` draws
uniformly in the box with numpy's PCG64 generator seeded by ``seed``, so a seed is one fleet).
Every value is checked here, naming the key, before anything runs.
"""
from __future__ import annotations

import numpy as np

from .values import finite_number

LAYOUTS = ("line", "random")
MAX_DRIFTERS = 10_000  #: 3 FMU instances each; beyond this a fleet is a typo, not a mission
KEYS = {"line": {"layout", "n", "x0", "dx", "z", "v"},
        "random": {"layout", "n", "seed", "x_range", "z_range", "v"}}


class FleetError(ValueError):
    """A ``[fleet]`` that cannot be expanded; the message names the key."""


def _number(key: str, value) -> float:
    return finite_number(f"fleet.{key}", value, FleetError)


def _depth(key: str, value: float, H: float) -> float:
    if not -H <= value <= 0:
        raise FleetError(f"fleet.{key}: must lie in the water column [-H, 0] = [{-H:g}, 0], "
                         f"got {value!r}")
    return value


def _range(key: str, value) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise FleetError(f"fleet.{key}: expected [low, high], got {value!r}")
    lo, hi = (_number(key, v) for v in value)
    if not lo <= hi:
        raise FleetError(f"fleet.{key}: low must not exceed high, got {value!r}")
    return lo, hi


def expand(table, H: float) -> list[dict]:
    """``[fleet]`` -> [{"x", "z", "v"}, ...] in increasing x; H is the water depth [m]."""
    if not isinstance(table, dict):
        raise FleetError("fleet: expected a table [fleet] with layout = \"line\" or \"random\"")
    layout = table.get("layout")
    if layout not in LAYOUTS:
        raise FleetError(f"fleet.layout: expected one of {list(LAYOUTS)}, got {layout!r}")
    unknown = sorted(set(table) - KEYS[layout])
    if unknown:
        raise FleetError(f"fleet.{unknown[0]}: unknown key for layout = {layout!r} "
                         f"(known: {', '.join(sorted(KEYS[layout]))})")
    n = table.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_DRIFTERS:
        raise FleetError(f"fleet.n: expected a whole number of drifters in [1, {MAX_DRIFTERS}], "
                         f"got {n!r}")
    v = _number("v", table.get("v", 0.0))
    if layout == "line":
        for key in ("x0", "dx", "z"):
            if key not in table:
                raise FleetError(f"fleet.{key}: missing (a line needs n, x0, dx, z)")
        x0, dx = _number("x0", table["x0"]), _number("dx", table["dx"])
        if not dx > 0:
            raise FleetError(f"fleet.dx: the spacing must be > 0, got {table['dx']!r}")
        zs = table["z"] if isinstance(table["z"], list) else [table["z"]]
        if not zs:
            raise FleetError("fleet.z: expected a depth or a non-empty list of depths")
        zs = [_depth("z", _number("z", z), H) for z in zs]
        x = x0 + dx * np.arange(n)
        if not np.all(np.isfinite(x)) or (n > 1 and not np.all(np.diff(x) > 0)):
            raise FleetError(f"fleet.dx: {dx!r} m is too small to tell {n} drifters apart "
                             f"from x0 = {x0!r} m")
        z = [zs[i % len(zs)] for i in range(n)]
    else:
        seed = table.get("seed")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise FleetError(f"fleet.seed: expected a whole number >= 0, got {seed!r}")
        for key in ("x_range", "z_range"):
            if key not in table:
                raise FleetError(f"fleet.{key}: missing (a random box needs n, seed, x_range, "
                                 f"z_range)")
        (xlo, xhi), (zlo, zhi) = _range("x_range", table["x_range"]), \
            _range("z_range", table["z_range"])
        _depth("z_range", zlo, H), _depth("z_range", zhi, H)
        rng = np.random.default_rng(seed)
        x = np.sort(rng.uniform(xlo, xhi, n)) if xhi > xlo else np.full(n, xlo)
        z = list(rng.uniform(zlo, zhi, n) if zhi > zlo else np.full(n, zlo))
    return [{"x": float(xi), "z": float(zi), "v": v} for xi, zi in zip(x, z)]
