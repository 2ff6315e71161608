"""plan_area: map + terrain costs -> Generate_Cycle -> Initialization -> :class:`AreaPlan`.

Also :func:`to_json`, the JSON form documented in docs/plan-schema.md.
"""

from __future__ import annotations

import numpy as np

from ..errors import UserError
from .grid import Decomposition, decompose
from .placement import grid_graph, initialization, random_starts
from .stp import generate_cycles
from .terrain import uniform_costs, validate_costs
from .types import AreaMap, AreaPlan

SCHEMA_VERSION = 1


def reachable_free(decomp: Decomposition) -> np.ndarray:
    """Free fine cells 4-connected to the patrolled blocks (where robots can start)."""
    from scipy import ndimage

    labels, _ = ndimage.label(decomp.area.free)
    keep = np.unique(labels[decomp.covered])
    return np.isin(labels, keep[keep > 0])


def default_starts(decomp: Decomposition, k: int, seed: int = 0) -> np.ndarray:
    """``k`` distinct start cells drawn uniformly (seeded) from the free cells connected to
    the patrolled area."""
    return random_starts(reachable_free(decomp), k, seed)


def plan_area(area: AreaMap | Decomposition, k: int | None = None,
              starts: np.ndarray | None = None, costs: np.ndarray | None = None,
              seed: int = 0, bw: float | None = None, progress=None) -> AreaPlan:
    """Spanning-Tree Patrolling plan (Chapter 3): the cheapest spanning-tree cycle of the
    patrolled component and the optimal equidistant placement of k robots on it.

    Args:
        area: the fine map (the largest component of free blocks is patrolled) or a
            :class:`Decomposition` choosing another one.
        k: number of robots (default: ``len(starts)``).
        starts: ``(k, 2)`` fine [row, col] start cells; default: ``k`` seeded random free
            cells connected to the patrolled area (:func:`default_starts`).
        costs: ``(4, H, W)`` directional move times (default uniform 1 s).
        seed: for the default starts.
        bw: Initialization's BW (None: exact over all phases).
        progress: optional ``progress(stage, fraction or None)`` callback, told when each
            stage starts (the planner does no I/O itself; the CLI shows it on a tty).
    """
    def tell(stage: str, fraction: float | None = None) -> None:
        if progress is not None:
            progress(stage, fraction)

    decomp = area if isinstance(area, Decomposition) else decompose(area)
    amap = decomp.area
    costs = uniform_costs(amap.shape) if costs is None else validate_costs(costs, amap.free)
    if starts is None:
        if k is None:
            raise UserError("neither a robot count nor start cells given", "pass --robots K")
        if k <= 0:
            raise UserError(f"{k} robots", "give --robots K with K >= 1")
    else:
        starts = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
        if k is not None and k != starts.shape[0]:
            raise UserError(f"{k} robots but {starts.shape[0]} start cells",
                            "give one --starts cell per robot")
        k = starts.shape[0]
        cells, counts = np.unique(starts, axis=0, return_counts=True)
        if (counts > 1).any():
            r, c = (int(v) for v in cells[np.argmax(counts > 1)])
            raise UserError(f"start cell ({r}, {c}) is given to {int(counts.max())} robots",
                            "give each robot its own start cell")
    tell("cycle: spanning tree and Hamiltonian cycle")
    cycle, world_costs = generate_cycles(decomp, costs)
    if k > len(cycle):
        raise UserError(f"{k} robots for a cycle of only {len(cycle)} positions",
                        f"use at most {len(cycle)} robots or a smaller --tool-size")
    # Robots cycle.cost / k apart must not share a cell: the follower enters a cell only
    # after the leader has entered the next one (kinematic.check_spacing, at plan time).
    c_max = float(np.max(cycle.edge_cost))
    if cycle.cost / k < c_max - 1e-12:
        k_max = max(1, int(cycle.cost // c_max))
        raise UserError(f"{k} robots are too many for this cycle: they would be "
                        f"{cycle.cost / k:.4g} s apart but one cycle edge takes {c_max:.4g} s",
                        f"use at most {k_max} robots, or gentler costs")
    if starts is None:
        starts = default_starts(decomp, k, seed)
    tell("placement: shortest paths from every robot")
    init = initialization(amap.free, costs, cycle, starts, bw=bw,
                          graph=grid_graph(amap.free, costs), progress=progress)
    tell("done", 1.0)
    info = {
        "world_costs": world_costs,
        "phase": init.phase,
        "bw": init.bw,
        "total_arrival": init.total,
        "phases_tried": init.n_phases,
        "phases_solved": init.n_evaluated,
        "components": decomp.n_components,
        "patrolled_blocks": int(decomp.blocks.sum()),
        "uncovered_in_partial_blocks": decomp.uncovered_in_partial_blocks,
        "uncovered_in_other_components": decomp.uncovered_in_other_components,
        "seed": seed,
    }
    return AreaPlan(area=amap, costs=costs, cycle=cycle, robots=init.placements,
                    covered=decomp.covered, uncovered=decomp.uncovered, info=info)


def _cells(a: np.ndarray) -> list[list[int]]:
    return np.asarray(a, dtype=np.int64).reshape(-1, 2).tolist()


def to_json(plan: AreaPlan, include_masks: bool = False) -> dict:
    """The plan as JSON-able data (schema: docs/plan-schema.md)."""
    cyc = plan.cycle
    out = {
        "schema": "mjpatrol.area-plan",
        "version": SCHEMA_VERSION,
        "map": {"name": plan.area.name, "shape": list(plan.area.shape),
                "tool_size": plan.area.tool_size, "origin": list(plan.area.origin)},
        "direction": cyc.direction,
        "cycle": _cells(cyc.cells),
        "cycle_edge_cost": cyc.edge_cost.tolist(),
        "cycle_cost": cyc.cost,
        "k": plan.k,
        "period": plan.period,
        "robots": [{
            "robot": r.robot,
            "start": list(r.start),
            "cycle_index": r.cycle_index,
            "goal": _cells(cyc.cells[r.cycle_index])[0],
            "cycle_time": r.cycle_time,
            "phase_time": r.phase_time,
            "start_wait": r.start_wait,
            "arrival_time": r.arrival_time,
            "path": _cells(r.path),
        } for r in plan.robots],
        "bottleneck": plan.bottleneck,
        "covered_cells": int(plan.covered.sum()),
        "uncovered_cells": int(plan.uncovered.sum()),
        "tree": [] if cyc.tree is None else np.asarray(cyc.tree).tolist(),
        "info": plan.info,
    }
    if include_masks:
        out["uncovered_mask"] = _cells(np.argwhere(plan.uncovered))
    return out
