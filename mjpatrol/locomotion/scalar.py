"""Plain-Python scalar helpers for the per-tick control loops.

numpy's ``clip`` and ``interp`` cost ~2-3 µs on one scalar (array conversion and
dispatch); a gait tick calls them a dozen times per robot, so these return the same
values for Python floats at a tenth of the cost.
"""

from __future__ import annotations


def clip(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` (``np.clip`` for one float)."""
    return lo if x < lo else hi if x > hi else x


def interp(x: float, xs: list[float], ys: list[float]) -> float:
    """``np.interp(x, xs, ys)`` for one float on a short increasing table (clamped ends)."""
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            u = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return ys[i - 1] + u * (ys[i] - ys[i - 1])
    return ys[-1]
