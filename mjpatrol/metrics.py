"""Frequency criteria and idleness of a :class:`~mjpatrol.visits.VisitLog`.

Knows nothing about how visits were produced (kinematic, fence or MuJoCo executor).
Every definition is written as a formula, with its source, in docs/metrics.md:

- visit intervals per point and the three criteria of Section 3.1 (uniformity, average
  frequency, under-bounded frequency);
- idleness as patrolling_sim computes it (gap at each visit: avg, stddev, min, max, and the
  worst average node idleness);
- idleness as SimPatrol / PettingZoo define it (instantaneous idleness ``t - last visit``,
  averaged over time and over points, and its maximum), integrated exactly from the
  piecewise-linear idleness, not sampled.

All functions are vectorized over points and visits (fence logs have ~10^5 points).

Warm-up: ``summary(log, warmup=w)`` measures on the window ``[t_start + w, t_end]``.
Intervals only pair visits that both lie in the window. Instantaneous idleness keeps the
history: at the window start a point is already idle since its last earlier visit.
"""

from __future__ import annotations

import numpy as np

from .visits import VisitLog


def _point_ids(log: VisitLog) -> np.ndarray:
    """Point index of every stored visit (visits are sorted by point, then time)."""
    return np.repeat(np.arange(log.n_points), log.counts())


def visit_intervals(log: VisitLog) -> tuple[np.ndarray, np.ndarray]:
    """All intervals between consecutive visits of the same point.

    Returns ``(point, interval)``: for each pair of consecutive visits ``v_j, v_{j+1}`` of
    point ``p``, the point and ``v_{j+1} - v_j``. A point with n visits has n - 1 intervals.
    """
    pid = _point_ids(log)
    if pid.size < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    same = pid[1:] == pid[:-1]
    return pid[1:][same], np.diff(log.time)[same]


def _segment_max(values: np.ndarray, point: np.ndarray, n: int, empty: float) -> np.ndarray:
    """Max of ``values`` grouped by sorted ``point``; ``empty`` where a point has none."""
    out = np.full(n, empty, dtype=float)
    if values.size:
        starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
        out[point[starts]] = np.maximum.reduceat(values, starts)
    return out


def interval_stats(log: VisitLog) -> dict[str, np.ndarray]:
    """Per-point interval statistics.

    Returns arrays of shape ``(n_points,)``: ``count`` (number of intervals), ``mean``,
    ``std`` (population std over time), ``max`` (NaN where a point has no interval) and
    ``frequency`` = 1 / mean interval (0 where a point has no interval).
    """
    n = log.n_points
    point, gap = visit_intervals(log)
    count = np.bincount(point, minlength=n).astype(float)
    s1 = np.bincount(point, weights=gap, minlength=n)
    has = count > 0
    mean = np.full(n, np.nan)
    mean[has] = s1[has] / count[has]
    # second moment about the mean (two-pass) to stay exact when intervals are equal
    dev = gap - mean[point] if gap.size else gap
    s2 = np.bincount(point, weights=dev * dev, minlength=n)
    std = np.full(n, np.nan)
    std[has] = np.sqrt(s2[has] / count[has])
    mx = _segment_max(gap, point, n, np.nan)
    freq = np.zeros(n)
    pos = has & (mean > 0)
    freq[pos] = 1.0 / mean[pos]
    freq[has & (mean == 0)] = np.inf
    return {"count": count, "mean": mean, "std": std, "max": mx, "frequency": freq}


def idleness_at(log: VisitLog, t: float) -> np.ndarray:
    """Instantaneous idleness of every point at time t: ``t - max(last visit <= t, t_start)``."""
    pid = _point_ids(log)
    keep = log.time <= t
    last = np.full(log.n_points, log.t_start)
    if np.any(keep):
        _max_into(last, pid[keep], log.time[keep])
    return t - last


def _max_into(out: np.ndarray, point: np.ndarray, values: np.ndarray) -> None:
    seg = _segment_max(values, point, out.size, -np.inf)
    np.maximum(out, seg, out=out)


def instantaneous_idleness(log: VisitLog, t0: float | None = None,
                           t1: float | None = None) -> dict[str, np.ndarray]:
    """Exact time integral and maximum of the instantaneous idleness on ``[t0, t1]``.

    Idleness of point p is ``I_p(t) = t - max(last visit of p at or before t, t_start)``:
    it grows with slope 1 and drops to 0 at each visit, so on ``[t0, t1]`` it is a sawtooth
    whose integral is a sum of trapezoids. Returns per-point arrays ``integral``, ``mean``
    (integral / (t1 - t0)) and ``max`` (the largest value reached).
    """
    t0 = log.t_start if t0 is None else float(t0)
    t1 = log.t_end if t1 is None else float(t1)
    n = log.n_points
    span = t1 - t0
    if span <= 0:
        raise ValueError("instantaneous idleness needs t1 > t0")
    pid = _point_ids(log)
    init = idleness_at(log, t0)            # idleness carried in from the history
    inside = (log.time >= t0) & (log.time <= t1)
    p_in, v_in = pid[inside], log.time[inside]
    cnt = np.bincount(p_in, minlength=n)
    has = cnt > 0
    first = np.full(n, t1)
    last = np.full(n, t0)
    if v_in.size:
        starts = np.flatnonzero(np.r_[True, p_in[1:] != p_in[:-1]])
        ends = np.r_[starts[1:], v_in.size] - 1
        first[p_in[starts]] = v_in[starts]
        last[p_in[ends]] = v_in[ends]
    head = first - t0                       # until the first visit (or t1 if none)
    tail = np.where(has, t1 - last, 0.0)    # after the last visit
    same = p_in[1:] == p_in[:-1] if v_in.size > 1 else np.zeros(0, bool)
    gaps = np.diff(v_in)[same] if v_in.size > 1 else np.zeros(0)
    gp = p_in[1:][same] if v_in.size > 1 else np.zeros(0, np.int64)
    integral = init * head + 0.5 * head**2 + 0.5 * tail**2 \
        + np.bincount(gp, weights=0.5 * gaps**2, minlength=n)
    mx = np.maximum(init + head, tail)
    mx = np.maximum(mx, _segment_max(gaps, gp, n, 0.0))
    return {"integral": integral, "mean": integral / span, "max": mx}


def _nan_safe_std(x: np.ndarray) -> float:
    """std that is inf (not NaN plus a warning) when some point has frequency inf."""
    return float("inf") if np.isinf(x).any() else float(x.std())


def summary(log: VisitLog, warmup: float = 0.0) -> dict[str, float]:
    """All scalar criteria of a run, as a JSON-able dict (keys in docs/metrics.md).

    ``warmup`` seconds after ``log.t_start`` are left out: intervals are measured between
    visits in ``[t_start + warmup, t_end]``; instantaneous idleness is integrated over that
    window, starting from the idleness the history gives.
    """
    if warmup < 0:
        raise ValueError("warm-up must be >= 0")
    t0 = log.t_start + warmup
    if t0 >= log.t_end:
        raise ValueError(f"warm-up {warmup} leaves no time in the run [{log.t_start}, "
                         f"{log.t_end}]")
    win = log.window(t0, log.t_end) if warmup > 0 else log
    st = interval_stats(win)
    _, gaps = visit_intervals(win)
    has = st["count"] > 0
    n = log.n_points
    inst = instantaneous_idleness(log, t0, log.t_end)

    def _f(x: float) -> float:
        return float(x)

    nan = float("nan")
    if gaps.size:
        interval_mean = _f(gaps.mean())
        interval_std = _f(gaps.std())
        interval_max = _f(gaps.max())
        interval_min = _f(gaps.min())
    else:
        interval_mean = interval_std = interval_max = interval_min = nan
    mean_p = st["mean"][has]
    std_p = st["std"][has]
    freq = st["frequency"]
    with np.errstate(divide="ignore"):
        fmin_p = np.where(has, 1.0 / np.where(has, st["max"], 1.0), 0.0)
    return {
        "n_points": n,
        "n_visits": int(len(win)),
        "t_start": _f(t0),
        "t_end": _f(log.t_end),
        "n_unrevisited": int(n - has.sum()),
        # Section 3.1 criteria
        "interval_mean": interval_mean,
        "interval_std": interval_std,
        "interval_std_within": _f(std_p.mean()) if has.any() else nan,
        "interval_std_across": _f(mean_p.std()) if has.any() else nan,
        "interval_max": interval_max,
        "interval_min": interval_min,
        "frequency_avg": _f(freq.mean()) if n else nan,
        "frequency_std": _f(_nan_safe_std(freq)) if n else nan,
        "frequency_min": _f(fmin_p.min()) if n else nan,
        # patrolling_sim (monitor.cpp): gap at each visit after the first
        "idleness_avg": interval_mean,
        "idleness_std": interval_std,
        "idleness_min": interval_min,
        "idleness_max": interval_max,
        "idleness_graph_avg": _f(mean_p.mean()) if has.any() else nan,
        "idleness_worst_avg": _f(mean_p.max()) if has.any() else nan,
        # SimPatrol / PettingZoo: instantaneous idleness t - last visit
        "idleness_time_avg": _f(inst["mean"].mean()) if n else nan,
        "idleness_time_max": _f(inst["max"].max()) if n else nan,
    }


def intervals_ending_in(log: VisitLog, t0: float, t1: float) -> dict[str, float]:
    """Interval statistics of the visits made in [t0, t1], each measured from the point's
    previous visit (which may be earlier): how a disturbance (a death, an event) shows in
    the frequencies while it lasts. Keys: n, interval_mean, interval_max, frequency_min
    (1 / interval_max), idleness_time_max (largest instantaneous idleness on [t0, t1]).
    """
    pid = _point_ids(log)
    nan = float("nan")
    if pid.size >= 2:
        same = pid[1:] == pid[:-1]
        end = log.time[1:]
        sel = same & (end >= t0) & (end <= t1)
        gaps = np.diff(log.time)[sel]
    else:
        gaps = np.zeros(0)
    out = {"n": int(gaps.size),
           "interval_mean": float(gaps.mean()) if gaps.size else nan,
           "interval_max": float(gaps.max()) if gaps.size else nan}
    out["frequency_min"] = 1.0 / out["interval_max"] if gaps.size and out["interval_max"] > 0 \
        else nan
    out["idleness_time_max"] = float(instantaneous_idleness(log, t0, t1)["max"].max()) \
        if t1 > t0 and log.n_points else nan
    return out
