"""Analytic visit-interval series of fence patrol (Chapters 5 and 6), vectorized over points.

One derivation covers the three motion models of the dissertation: naive (eq 5.1, series
5.2/5.8), turning time (eq 6.1, series 6.2-6.4) and motion error (eq 6.7, series 6.8).
Instead of transcribing the printed cases (which carry slips, see docs/fence-model.md) we
compute the *visit times* of a point within one period of FOP (Algorithm 9), as the
executor produces them, and take their differences:

For a point x in segment i (0-based) the visiting robots are ``j = i - k``,
``k = 0 .. s_i - 1`` with ``s_i = min(i + 1, o)``. Robot j turns at ``a_j`` (base) and
``e_j`` (end of step 1); with ``x_j = clip(x, a_j, e_j)`` (robot size, section 8.2) and the
period starting when all robots leave their bases:

- rightward visit ``R_jk = tau(x_j) - tau(a_j) + d(x_j - a_j)``;
- right barrier ``B = max_j [tau(e_j) - tau(a_j) + d(e_j - a_j)]``, turn ends ``D1 = B + t``;
- leftward departure ``dep_j = D1``, except steps 3-4: a robot cut short at the right end
  leaves when its left neighbour passes the checkpoint c one segment farther,
  ``dep_j = max(D1, dep_{j-1} + tau(e) - tau(c) + d(e - c))``;
- leftward visit ``L_jk = dep_j + tau(e_j) - tau(x_j) + d(e_j - x_j)``;
- period ``P = max_j [dep_j + tau(e_j) - tau(a_j) + d(e_j - a_j)] + t``.

The series (paper order, starting after the left turn) is
``R_0 + P - L_0, R_1 - R_0, ..., L_{s-1} - R_{s-1}, L_{s-2} - L_{s-1}, ..., L_0 - L_1``.
With a straight fence, d = 0 and w = 0 this is exactly series 6.4 (5.8 when t = 0).

Criteria: per point the mean, max and (population) std of its 2 s_i intervals; per segment
and for the whole fence the same statistics pooled over all intervals of all points, with
points spread uniformly along the fence (eq 6.11-6.13: each interval weighs the same),
integrated by composite Gauss-Legendre quadrature (exact for the naive and turning models,
whose intervals are linear in p).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from .motion import MotionModel
from .polyline import FenceLayout

CRITERIA = ("std", "mean", "max", "std_within")


@dataclass(frozen=True)
class Series:
    """The cyclic interval series of ``n`` points, NaN-padded to ``(n, 2 o)``.

    ``visits`` holds the visit times within one period (same layout: R_0..R_{s-1}, then
    L_{s-1}..L_0), relative to a moment when all robots leave their bases (t = 0 of a run
    that starts at the bases; then visits of point q are ``visits[q] + n * period``).
    """

    x: np.ndarray
    segment: np.ndarray
    p: np.ndarray
    s: np.ndarray
    period: np.ndarray          # (n,): equal for all points in FOP, per robot in nonsync
    intervals: np.ndarray       # (n, 2 o)
    visits: np.ndarray          # (n, 2 o)

    def stats(self) -> dict[str, np.ndarray]:
        """Per-point mean, max and population std of the series."""
        iv = self.intervals
        cnt = 2 * self.s
        mean = np.nansum(iv, axis=1) / cnt
        var = np.nansum((iv - mean[:, None]) ** 2, axis=1) / cnt
        return {"mean": mean, "max": np.nanmax(iv, axis=1), "std": np.sqrt(var),
                "min": np.nanmin(iv, axis=1)}


def _robot_schedule(layout: FenceLayout, motion: MotionModel, o: int,
                    synchronized: bool) -> dict[str, np.ndarray]:
    """Per-robot turning points, departure times and period (see the module docstring)."""
    r = layout.r
    tm, d, t = layout.time, motion.d, motion.turn_time
    o_eff = o if synchronized else 1
    a = np.array([layout.base(j) for j in range(r)])
    e = np.array([layout.end(j, o_eff) for j in range(r)])
    trip = tm.tau(e) - tm.tau(a) + d(e - a)
    if synchronized:
        d1 = np.full(r, trip.max() + t)
        dep = d1.copy()
        if o > 1:
            c = layout.edge_checkpoint()
            e_end = e[-1]
            lead = float(tm.tau(e_end) - tm.tau(c) + d(e_end - c))
            for j in range(r - o + 1, r):
                dep[j] = max(d1[j], dep[j - 1] + lead)
        period = np.full(r, (dep + trip).max() + t)
    else:
        dep = trip + t
        period = 2 * trip + 2 * t
    return {"a": a, "e": e, "dep": dep, "period": period}


def series(layout: FenceLayout, motion: MotionModel, o: int, x: np.ndarray,
           synchronized: bool = True) -> Series:
    """Interval series of FOP with overlap ``o`` (``synchronized=False``: the
    non-synchronized patrol, o ignored) at fence coordinates ``x``."""
    r = layout.r
    if not 1 <= o <= r:
        raise UserError(f"overlap factor must be in 1..{r}, got {o}")
    if layout.robot_size != motion.robot_size:
        raise ValueError("layout and motion model disagree on the robot size")
    x = np.asarray(x, dtype=float).ravel()
    if np.any((x < 0) | (x > layout.length)):
        raise UserError(f"sample points must lie on the fence, in [0, {layout.length:g}] m")
    tm, d = layout.time, motion.d
    sch = _robot_schedule(layout, motion, o, synchronized)
    seg, p = layout.segment_of(x)
    oo = o if synchronized else 1
    s = np.minimum(seg + 1, oo)
    k = np.arange(oo)
    valid = k[None, :] < s[:, None]
    j = np.where(valid, seg[:, None] - k[None, :], 0)
    a, e, dep = sch["a"][j], sch["e"][j], sch["dep"][j]
    xj = np.clip(x[:, None], a, e)
    rv = tm.tau(xj) - tm.tau(a) + d(xj - a)
    lv = dep + tm.tau(e) - tm.tau(xj) + d(e - xj)
    rv = np.where(valid, rv, np.nan)
    lv = np.where(valid, lv, np.nan)
    period = sch["period"][seg]
    # order of visits in a period: R_0 .. R_{s-1}, then L_{s-1} .. L_0
    q = np.arange(2 * oo)[None, :]
    two_s = 2 * s[:, None]
    inside = q < two_s
    is_r = q < s[:, None]
    src = np.clip(np.where(is_r, q, two_s - 1 - q), 0, oo - 1)
    rows = np.arange(x.size)[:, None]
    vis = np.where(is_r, rv[rows, src], lv[rows, src])
    vis = np.where(inside, vis, np.nan)
    iv = np.full_like(vis, np.nan)
    iv[:, 1:] = np.diff(vis, axis=1)
    last = vis[np.arange(x.size), 2 * s - 1]
    iv[:, 0] = vis[:, 0] + period - last
    return Series(x, seg, p, s, period, iv, vis)


def _quadrature(layout: FenceLayout, nodes: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes/weights (metres) along the fence, split at every
    segment boundary and at the robot-size clip points (the integrands' kinks)."""
    w2 = layout.robot_size / 2
    b = layout.boundaries
    brk = np.unique(np.clip(np.r_[b, b + w2, b - w2], 0, layout.length))
    g, gw = np.polynomial.legendre.leggauss(nodes)
    lo, hi = brk[:-1], brk[1:]
    x = (lo[:, None] + hi[:, None]) / 2 + (hi - lo)[:, None] / 2 * g[None, :]
    w = (hi - lo)[:, None] / 2 * gw[None, :]
    return x.ravel(), w.ravel()


def criteria(layout: FenceLayout, motion: MotionModel, o: int, synchronized: bool = True,
             nodes: int = 16) -> dict[str, object]:
    """Segment- and fence-level criteria (pooled over the intervals of all points).

    Returns ``{"segments": {"mean", "max", "std", "std_within"} arrays (r,), "fence":
    dict of floats}``. ``std`` is the spread of all intervals about the pooled mean
    (eq 6.13 read as the pooled std); ``std_within`` the root of the mean per-point
    variance; ``max`` the sup over the segment (under-bounded frequency 1/max).
    """
    x, w = _quadrature(layout, nodes)
    ser = series(layout, motion, o, x, synchronized)
    st = ser.stats()
    cnt = 2.0 * ser.s
    wi = w * cnt                                   # each interval weighs the same
    s1 = np.nansum(ser.intervals, axis=1) * w
    r = layout.r
    seg = ser.segment
    # sup of the max interval: it is reached at a segment end (p -> 0 or p -> 1)
    b = layout.boundaries
    ends = np.r_[b[:-1], np.nextafter(b[1:], -np.inf)]
    ends = np.clip(ends, 0, layout.length)
    sup = series(layout, motion, o, ends, synchronized).stats()["max"]
    out_seg: dict[str, np.ndarray] = {}
    wsum = np.bincount(seg, weights=wi, minlength=r)
    mean_seg = np.bincount(seg, weights=s1, minlength=r) / wsum
    dev2 = np.nansum((ser.intervals - mean_seg[seg][:, None]) ** 2, axis=1) * w
    out_seg["mean"] = mean_seg
    out_seg["std"] = np.sqrt(np.bincount(seg, weights=dev2, minlength=r) / wsum)
    out_seg["std_within"] = np.sqrt(np.bincount(seg, weights=st["std"] ** 2 * wi,
                                                minlength=r) / wsum)
    mx = np.full(r, -np.inf)
    np.maximum.at(mx, seg, st["max"])
    np.maximum.at(mx, np.r_[np.arange(r), np.arange(r)], sup)
    out_seg["max"] = mx
    fmean = float(s1.sum() / wi.sum())
    fdev2 = np.nansum((ser.intervals - fmean) ** 2, axis=1) * w
    fence = {"mean": fmean, "std": float(np.sqrt(fdev2.sum() / wi.sum())),
             "std_within": float(np.sqrt((st["std"] ** 2 * wi).sum() / wi.sum())),
             "max": float(mx.max())}
    return {"segments": out_seg, "fence": fence}


def best_overlap(layout: FenceLayout, motion: MotionModel, criterion: str = "std",
                 overlaps: range | None = None) -> tuple[int, dict[int, float]]:
    """The overlap o in 1..r minimizing a fence-level criterion (``std`` = uniformity,
    ``mean`` = average frequency, ``max`` = under-bounded frequency, ``std_within``).
    Ties go to the smaller o. Returns (best o, {o: value})."""
    if criterion not in CRITERIA:
        raise UserError(f"unknown criterion {criterion!r}", f"use one of {', '.join(CRITERIA)}")
    overlaps = overlaps or range(1, layout.r + 1)
    vals = {o: float(criteria(layout, motion, o)["fence"][criterion]) for o in overlaps}
    best = min(vals, key=lambda o: (round(vals[o], 12), o))
    return best, vals


# ---------------------------------------------------------------------------------------
# Closed forms (straight fence, d = 0, w = 0), derived in docs/fence-model.md from the
# series; T = l / (r v) is the segment time.
def closed_form_point(T: float, t: float, o: int, s, p) -> dict[str, np.ndarray]:
    """Per-point mean, max and std of series 6.4 (5.8 for t = 0)."""
    s = np.asarray(s, dtype=float)
    p = np.asarray(p, dtype=float)
    q = o - s
    mean = (o * T + t) / s
    A = 2 * (1 - p + q) * T + t
    B = 2 * p * T + t
    mx = np.maximum(np.maximum(A, B), np.where(s > 1, T, -np.inf))
    var = ((s - 1) * 2 * T**2 + A**2 + B**2) / (2 * s) - mean**2
    return {"mean": mean, "max": mx, "std": np.sqrt(np.maximum(var, 0.0))}


def sigma_edge_naive(T: float, o: int, s, p) -> np.ndarray:
    """Lemma 22, re-derived: std of series 5.8 at p in an edge segment (s < o), t = 0:
    ``(T / sqrt(s)) * sqrt((1 - 2p + (o - s))**2 + (1 - 1/s) (o - s)**2)``."""
    s = np.asarray(s, dtype=float)
    q = o - s
    return T / np.sqrt(s) * np.sqrt((1 - 2 * np.asarray(p) + q) ** 2 + (1 - 1 / s) * q**2)


def sigma_middle_turning(T: float, t: float, o: int, p) -> np.ndarray:
    """Lemma 26, re-derived: std of series 6.2 in a middle segment (s = o):
    ``sqrt((1 - 2p)^2 T^2 / o + (o - 1) t^2 / o^2)``."""
    p = np.asarray(p, dtype=float)
    return np.sqrt((1 - 2 * p) ** 2 * T**2 / o + (o - 1) * t**2 / o**2)


def printed_series_6_8(T: float, L: float, t: float, o: int, s: int, p: float, d) -> np.ndarray:
    """Series 6.8 exactly as printed (its leftward terms reuse the rightward distances),
    kept to show where it departs from the executor (docs/fence-model.md)."""
    first = 2 * p * T + t + d(o * L) - d((o - p) * L) + d(p * L)
    mid = [T + d((k + p) * L) - d((k - 1 + p) * L) for k in range(1, s)]
    turn = (2 * (1 - p) * T + 2 * (o - s) * T + t + d(o * L) - d((s + p - 1) * L)
            + d((1 - p + o - s) * L))
    return np.array([first, *mid, turn, *mid], dtype=float)
