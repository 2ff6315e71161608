"""Dwell padding (issue 13): stands on a covering walk that keep k equidistant robots from
meeting where no role exchange helps (docs/area-planner.md, "Dwell padding").

On a covering walk, k robots equidistant in time (P = L/k apart) may cross at a junction:
two roles in one cell where neither goes next to where the other came from, which
:mod:`mjpatrol.sim.roles` cannot resolve (:func:`mjpatrol.area.walk.walk_conflicts`).
Whether they do depends only on the walk's timing: the entry offsets o_i of the revisited
cells and edges modulo P. A robot may stand in cell i for ``dwell[i]`` >= 0 seconds
before moving on (``Cycle.edge_cost[i]`` = move cost + dwell); that moves the offsets of
every later step by the dwell and the period to P' = L'/k, L' = move cost + total dwell,
so the revisits' relative offsets leave the multiples of P'. Theorem 5 on walks holds for
any edge costs, so every cell's intervals are still ``cell_intervals`` of the padded walk
and the worst interval is exactly L'/k: the price of padding is L'/L.

:func:`pad_walk` searches dwells for which ``walk_conflicts(padded, k')`` is empty for
every required team size k' (all of 1..k at plan time, so that every death is safe too).
What is exact: the test of a padding (the exchange is run, :func:`walk_meetings`). What is
heuristic: the search, a seeded first-improvement local search over (step, amount)
candidates at and next to the steps entering the cells where robots still meet,
smallest amounts first; a move is taken when it lowers the number of meetings over the
team sizes that still meet and makes no safe team size unsafe. Then every dwell is
lowered (to 0, else halved) while all team sizes stay safe. A walk that is already safe
gets no dwell (``pad_walk`` returns it unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .types import Cycle
from .walk import role_conflicts, walk_conflicts

#: The dwell scan's totals: the walk's median move cost times 0.25 * GROWTH**j.
GROWTH = 1.1
#: Dwell patterns tried per total (the first unjittered).
JITTERS = 4
#: The scan gives up beyond this padded cost over the unpadded one (L'/L).
MAX_OVERHEAD = 6.0


@dataclass(frozen=True)
class Padding:
    """The result of :func:`pad_walk`."""

    cycle: Cycle             # the padded walk (the input itself when nothing was needed)
    dwell: np.ndarray        # (L,) seconds per step
    unsafe: tuple[int, ...]  # team sizes of ``ks`` the result does not hold (empty: done)
    evaluations: int         # walk_meetings calls made


def padded(cycle: Cycle, move: np.ndarray, dwell: np.ndarray) -> Cycle:
    """``cycle`` with move costs ``move`` and stands ``dwell`` (None where all are 0)."""
    any_dwell = bool(np.any(dwell > 0))
    return Cycle(cycle.cells, move + dwell, cycle.direction, cycle.tree,
                 dwell.copy() if any_dwell else None)


def move_costs(cycle: Cycle) -> np.ndarray:
    """The walk's move costs (``edge_cost`` less any dwell)."""
    return cycle.edge_cost - (0.0 if cycle.dwell is None else cycle.dwell)


def pad_walk(cycle: Cycle, ks, width: int, seed: int = 0,
             max_overhead: float = MAX_OVERHEAD) -> Padding:
    """Nonnegative dwells that make ``cycle`` safe for every team size in ``ks``
    (module docstring). Deterministic given ``seed``.

    Returns a :class:`Padding`; ``unsafe`` lists the team sizes of ``ks`` that the result
    does not hold (then the input walk is returned unchanged)."""
    ks = sorted({int(k) for k in ks if k > 1}, reverse=True)   # the largest fail first
    move = move_costs(cycle)
    n = len(cycle)
    evals = 0

    def unsafe(d: np.ndarray, first: list[int] | None = None, stop: bool = True
               ) -> list[int]:
        nonlocal evals
        cyc = padded(cycle, move, d)
        out = []
        for k in (first or []) + [k for k in ks if k not in (first or [])]:
            if role_conflicts(cyc, k, width):
                evals += 1
                if walk_conflicts(cyc, k, width):
                    out.append(k)
                    if stop:
                        break
        return out

    zero = np.zeros(n)
    bad = unsafe(zero, stop=False)
    if not bad:
        return Padding(cycle, zero, (), evals)
    flat = cycle.cells[:, 0].astype(np.int64) * width + cycle.cells[:, 1]
    once = np.bincount(flat)[flat] == 1
    rng = np.random.default_rng(seed)
    # the scan pads the steps of cells the walk enters once (no revisit of theirs moves
    # against another of the same cell), each by its share of the total, jittered (seeded:
    # JITTERS patterns per total)
    base = np.where(once if once.any() else np.ones(n, dtype=bool), move, 0.0)
    weights = [base / base.sum()]
    for _ in range(JITTERS - 1):
        wj = base * rng.uniform(0.5, 1.5, n)
        weights.append(wj / wj.sum())
    unit = float(np.median(move[move > 0])) if np.any(move > 0) else 1.0
    L = float(move.sum())
    total, found = 0.25 * unit, None
    while found is None and total <= (max_overhead - 1.0) * L:
        for wj in weights:
            d = total * wj
            got = unsafe(d, bad)
            if not got:
                found = d
                break
            bad = got
        total *= GROWTH
    if found is None:
        return Padding(cycle, zero, tuple(sorted(unsafe(zero, stop=False))), evals)
    d = found
    # lower every dwell (largest first) while every team size stays safe
    for i in np.argsort(-d, kind="stable").tolist():
        if d[i] <= 0:
            break
        for new in (0.0, d[i] / 2):
            trial = d.copy()
            trial[i] = new
            got = unsafe(trial, bad)
            if not got:
                d = trial
                break
            bad = got
    return Padding(padded(cycle, move, d), d, (), evals)
