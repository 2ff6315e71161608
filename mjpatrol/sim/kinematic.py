"""Continuous-time kinematic executor: timelines in, :class:`~mjpatrol.visits.VisitLog` out.

Robots move cell to cell; crossing a fine edge takes its directional cost (seconds), and
nothing else takes time. Phases of an area patrol (Section 3.3-3.4):

1. every robot walks its placement path (Initialization) to its goal cell, planned
   against the others' walks so that none meet (:mod:`mjpatrol.sim.reservation`; a walk
   may wait, so it can arrive after ``arrival_time``);
2. at T0 = the last arrival (the bottleneck, later if a walk waited) all start together:
   robot j stands ``start_wait`` at its goal cell, then follows the cycle, so that they are exactly
   cycle_cost / k apart in time (Theorem 5);
3. deaths and events re-plan the robots' futures (:mod:`mjpatrol.sim.area_scheduler`).

A *visit* is the time a robot enters a cell; points of the log are the cycle cells in
raster order (``positions`` holds their fine [row, col]; :func:`cycle_points`).
Occupancy and the collision rule are in :mod:`mjpatrol.sim.schedule`; :func:`execute`
checks them on every run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..area.types import AreaPlan, Cycle
from ..errors import SimulationError
from ..visits import VisitLog
from .schedule import (
    Collision,
    Swap,
    Timeline,
    along_cycle,
    along_path,
    collisions_sorted,
    find_swaps,
    group_by_cell,
    occupancy_records,
    path_costs,
)


def flat_of_cycle(cycle: Cycle, width: int) -> np.ndarray:
    """Flat index ``r * W + c`` of every cycle cell, in cycle order."""
    return cycle.cells[:, 0].astype(np.int64) * width + cycle.cells[:, 1]


def patrol_start(plan: AreaPlan, reserve: bool = True) -> float:
    """T0: when the last robot reaches its goal cell and the patrol starts.

    With ``reserve`` (the default, what the scheduler executes) the walks are the
    collision-free ones of :func:`mjpatrol.sim.reservation.placement_walks`, so T0 is the
    last reserved arrival (>= the plan's bottleneck); else the plan's bottleneck.
    """
    if not reserve:
        return plan.bottleneck
    from .reservation import placement_walks
    return placement_walks(plan)[1]


def placement_legs(plan: AreaPlan, reserve: bool = True, graph=None
                   ) -> list[tuple[Timeline, float]]:
    """Each robot's placement walk as a timeline ending on its goal cell, and the wait
    there until it starts following the cycle (T0 + ``start_wait`` - its arrival).

    ``reserve``: walks planned against each other (space-time reservations, waits
    included: :func:`mjpatrol.sim.reservation.placement_walks`); False: Initialization's
    independent shortest paths, which may meet.
    """
    w = plan.area.shape[1]
    if reserve:
        from .reservation import placement_walks
        walks, t0, _ = placement_walks(plan, graph)
        return legs_of_walks(plan, walks, t0)
    t0 = plan.bottleneck
    out = []
    for rp in plan.robots:
        cells = np.asarray(rp.path, dtype=np.int64).reshape(-1, 2)
        if len(cells) == 0:
            cells = plan.cycle.cells[[rp.cycle_index]]
        tl = along_path(rp.robot, cells, path_costs(plan.costs, cells), w, 0.0,
                        end_step=rp.cycle_index)
        out.append((tl, t0 + float(rp.start_wait) - float(tl.arrive[-1])))
    return out


def legs_of_walks(plan: AreaPlan, walks: list, t0: float) -> list[tuple[Timeline, float]]:
    """Placement walks (:class:`mjpatrol.sim.reservation.Walk`, robot order) as timelines
    ending on the goal cells, and each robot's wait there until T0 + ``start_wait``."""
    out = []
    for rp, wk in zip(plan.robots, walks):
        step = np.full(len(wk.flat), -1, dtype=np.int64)
        step[-1] = rp.cycle_index
        tl = Timeline(rp.robot, wk.flat, wk.arrive, wk.depart, step)
        out.append((tl, t0 + float(rp.start_wait) - float(tl.arrive[-1])))
    return out


def patrol_timelines(plan: AreaPlan, t_end: float, reserve: bool = True) -> list[Timeline]:
    """Placement walks (``reserve`` as :func:`placement_legs`), the common start at T0,
    then the cycle until ``t_end``.

    Robot j enters its goal (cycle index i_j) at ``arrival_time``, stands until
    T0 + ``start_wait`` and then follows the cycle; its unrolled coordinate at time t >= T0
    is ``phase_time_j + (t - T0)``, so consecutive robots are cycle_cost / k apart.
    """
    flat = flat_of_cycle(plan.cycle, plan.area.shape[1])
    out = []
    for (tl, wait), rp in zip(placement_legs(plan, reserve), plan.robots):
        cyc = along_cycle(plan.cycle, flat, rp.robot, rp.cycle_index, float(tl.arrive[-1]),
                          t_end, waits={rp.cycle_index: wait})
        out.append(tl.then(cyc))
    return out


def cycle_points(cycle: Cycle, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Points of the VisitLog: the cycle's distinct cells in raster (flat) order.

    Returns ``(lookup, positions)``: ``lookup[flat]`` is the point id of a fine cell (-1
    off the cycle), ``positions[p]`` its [row, col]. Raster order lets one sort by flat
    cell serve both the collision check and the log.
    """
    flat = np.unique(flat_of_cycle(cycle, shape[1]))  # a covering walk repeats cells
    lookup = np.full(shape[0] * shape[1], -1, dtype=np.int64)
    lookup[flat] = np.arange(flat.size)
    return lookup, np.stack(np.divmod(flat, shape[1]), axis=1)


def _sorted_occupancy(timelines: list[Timeline], shape: tuple[int, int], t_end: float):
    """Occupancy sorted by (cell, start): (cell, start, end, robot)."""
    cell, se, robot = occupancy_records(timelines, t_end)
    order = group_by_cell(cell, se.real)
    counts = np.bincount(cell, minlength=shape[0] * shape[1])
    se = se[order]
    # cells in sorted order need no gather: each cell id repeated by its count
    return np.repeat(np.arange(counts.size), counts), se.real, se.imag, robot[order]


def _log_from_sorted(cell, start, robot, lookup, positions, t_start, t_end, meta):
    p = lookup[cell]
    keep = (p >= 0) & (start >= t_start) & (start <= t_end)
    p = p[keep]
    n = positions.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(p, minlength=n), out=offsets[1:])
    return VisitLog(n, start[keep], robot[keep].astype(np.int64), offsets, float(t_start),
                    float(t_end), positions, dict(meta or {}))


def visit_log(timelines: list[Timeline], cycle: Cycle, shape: tuple[int, int],
              t_start: float, t_end: float, meta: dict | None = None) -> VisitLog:
    """The VisitLog of the cycle cells on [t_start, t_end]: entries by living robots."""
    cell, start, _, robot = _sorted_occupancy(timelines, shape, t_end)
    lookup, pos = cycle_points(cycle, shape)
    return _log_from_sorted(cell, start, robot, lookup, pos, t_start, t_end, meta)


@dataclass(frozen=True)
class Execution:
    """What the kinematic executor measured: the visits and any physical violation."""

    log: VisitLog
    timelines: list[Timeline]
    collisions: list[Collision] = field(default_factory=list)
    #: head-on passes across an edge (:func:`mjpatrol.sim.schedule.find_swaps`)
    swaps: list[Swap] = field(default_factory=list)


def execute(timelines: list[Timeline], cycle: Cycle, shape: tuple[int, int], t_end: float,
            t_start: float = 0.0, on_collision: str = "raise",
            meta: dict | None = None) -> Execution:
    """Run timelines: check that no two robots share a cell or pass each other across an
    edge, and log the visits (entries; a repeated cell in a timeline is a presence the
    role exchange kept, :mod:`mjpatrol.sim.roles`, and counts as a visit).

    ``on_collision``: "raise" (:class:`SimulationError` naming the first one) or "record"
    (returned in :attr:`Execution.collisions`: the scheduler's walks are planned
    collision-free, but prioritized planning can fail and then keeps the old walk,
    ``RunPlan.reservation["fallback"]``; hand-made timelines can collide too).
    """
    cell, start, end, robot = _sorted_occupancy(timelines, shape, t_end)  # one sort, both
    collisions = collisions_sorted(cell, start, end, robot, shape[1])
    swaps = find_swaps(timelines, shape[1], t_end)
    if collisions and on_collision == "raise":
        c = collisions[0]
        raise SimulationError(f"robots {c.robots[0]} and {c.robots[1]} are both in cell "
                              f"{c.cell} at t={c.time:.6g}")
    if swaps and on_collision == "raise":
        c = swaps[0]
        raise SimulationError(f"robots {c.robots[0]} and {c.robots[1]} pass each other "
                              f"between cells {c.cells[0]} and {c.cells[1]} at t={c.time:.6g}")
    lookup, pos = cycle_points(cycle, shape)
    log = _log_from_sorted(cell, start, robot, lookup, pos, t_start, t_end, meta)
    return Execution(log, timelines, collisions, swaps)


def check_spacing(plan: AreaPlan) -> None:
    """Raise if robots spaced cycle_cost / k apart would share a cell.

    The follower enters cell m while the leader, cycle_cost / k ahead in time, must already
    have entered the next cell: cycle_cost / k >= the largest edge cost. Cycles only: on
    a covering walk two robots in one cell can exchange roles (a robot standing at a
    dead-end tip longer than the spacing is such a case), and the planner's exact test is
    :func:`mjpatrol.area.walk.walk_conflicts`.
    """
    if plan.cycle.direction == "walk":
        return
    if plan.k and plan.period < float(np.max(plan.cycle.edge_cost)) - 1e-12:
        from ..errors import UserError
        raise UserError(
            f"{plan.k} robots are too many for this cycle: they would be "
            f"{plan.period:.3g} s apart but crossing one edge takes up to "
            f"{float(np.max(plan.cycle.edge_cost)):.3g} s",
            "use fewer robots")
