"""One number a user typed (mission, sweep, [fleet], [site]): finite and not a bool, or one
readable line naming where it was; written once so every table refuses the same inputs alike
(a TOML integer too large for a float, nan, inf, true, a string)."""
from __future__ import annotations

import math


def show(value, limit: int = 40) -> str:
    """repr of a user's value, cut short: a message stays one readable line."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def finite_number(where: str, value, error: type[Exception] = ValueError) -> float:
    """``value`` as a finite float, else ``error("<where>: ...")``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{where}: expected a number, got {show(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise error(f"{where}: {show(value)} is too large for a number") from None
    if not math.isfinite(number):
        raise error(f"{where}: must be finite, got {number!r}")
    return number
