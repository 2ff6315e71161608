"""One graph-patrol run, measured: what ``mjpatrol simulate graph`` and the baselines
scenario share (JSON keys: docs/baselines.md).

Bounds reported with every run (derivations in docs/baselines.md):

- ``lower_bound``: valid for *any* strategy. In every window of one worst interval I,
  every vertex is visited; the k robots' trajectories in it are k walks of length at most
  v I whose union touches every vertex, so their total length is at least the minimum
  spanning k-forest of the metric closure (the MST less its k - 1 longest edges):
  ``I >= MSF_k / (k v)``.
- ``cycle_bound``: ``walk bound / (k v)``, with the bridge + Held–Karp bound on the
  shortest closed walk through every vertex (:func:`.tsp.walk_lower_bound`). It bounds
  strategies in which every robot patrols the whole graph on one closed walk (CGG, STP);
  it is *not* a bound for all strategies (a partition can beat it: docs/baselines.md).
"""

from __future__ import annotations

import math

import numpy as np

from .. import metrics
from ..errors import UserError
from ..fileio import json_safe
from ..visits import VisitLog
from .executor import execute
from .io import PatrolGraph
from .strategies import make_policy
from .tsp import Tour, metric_closure, solve_tsp, walk_lower_bound

GRAPH_STRATEGIES = ("rr", "cr", "hcr", "hpcc", "cgg", "msp", "gbs", "sebs", "cbls", "dtag",
                    "dtap", "stp")
ALL_STRATEGIES = GRAPH_STRATEGIES + ("stp-grid",)


def spanning_forest_bound(d: np.ndarray, k: int) -> float:
    """Weight of the minimum spanning k-forest of the closure ``d`` (MST minus its k-1
    heaviest edges): a lower bound on the total length of k walks covering all vertices."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    n = d.shape[0]
    if n <= 1:
        return 0.0
    t = minimum_spanning_tree(d + 1e-300 * (1 - np.eye(n))).data
    t = np.sort(t)
    return float(t[: max(t.size - (k - 1), 0)].sum())


def random_starts(n: int, k: int, seed: int) -> np.ndarray:
    """k distinct start vertices (all vertices, then repeats, when k > n), seeded."""
    rng = np.random.default_rng(seed)
    if k <= n:
        return np.sort(rng.choice(n, size=k, replace=False))
    return np.sort(rng.choice(n, size=k, replace=True))


class Prepared:
    """Per-graph work shared by runs: metric closure, tour, bounds (cache it)."""

    def __init__(self, graph: PatrolGraph, seed: int = 0):
        self.graph = graph
        self.closure = metric_closure(graph)
        self.tour: Tour = solve_tsp(graph, self.closure, seed=seed)
        self.walk_bound = walk_lower_bound(graph)

    def bounds(self, k: int, speed: float) -> dict:
        return {"lower_bound": spanning_forest_bound(self.closure[0], k) / (k * speed),
                "cycle_bound": self.walk_bound["value"] / (k * speed)}


def simulate(graph: PatrolGraph, strategy: str, k: int, duration: float, *,
             starts=None, speed: float = 1.0, kills=(), interference: bool = False,
             wait_penalty: float = 0.0, seed: int = 0, warmup: float | None = None,
             death_strategy: str = "a", prepared: Prepared | None = None,
             tool_size: float = 0.5, map_yaml=None) -> tuple[dict, VisitLog]:
    """Run one strategy and measure it. Returns ``(results, log)``.

    ``warmup`` (default: one tour time C / v, at most half the run) is left out of the
    metrics for every strategy alike; after a death the metrics are also given from one
    tour time after the last death (``metrics_after_death``)."""
    if strategy not in ALL_STRATEGIES:
        raise UserError(f"unknown strategy {strategy!r}",
                        f"choose one of {', '.join(ALL_STRATEGIES)}")
    if not (isinstance(k, int | np.integer) and k >= 1):
        raise UserError(f"{k} robots", "give --robots K >= 1")
    for name, val in (("duration", duration), ("speed", speed)):
        if not (val > 0 and math.isfinite(val)):
            raise UserError(f"--{name} {val:g}", f"give a finite --{name} > 0")
    prep = prepared or Prepared(graph, seed=0)
    if starts is None:
        starts = random_starts(graph.n, k, seed)
    starts = np.asarray(starts, dtype=np.int64)
    if starts.size != k:
        raise UserError(f"{starts.size} start vertices for {k} robots",
                        "give one --starts vertex per robot")
    if (starts < 0).any() or (starts >= graph.n).any():
        raise UserError(f"start vertex {int(starts[(starts < 0) | (starts >= graph.n)][0])} "
                        "is not in the graph", f"vertex ids are 0..{graph.n - 1}")
    kills = [(int(r), float(t)) for r, t in kills]
    for r, t in kills:
        if not 0 <= r < k:
            raise UserError(f"--kill {r}@{t:g}: unknown robot {r}", f"robot ids are 0..{k - 1}")
        if not 0 <= t <= duration:
            raise UserError(f"--kill {r}@{t:g}: outside the run [0, {duration:g}]",
                            "kill within --duration")
    C = prep.tour.length / speed
    warm = min(C, duration / 2) if warmup is None else float(warmup)
    if not 0 <= warm < duration:
        raise UserError(f"--warmup {warm:g} leaves nothing of the run", "give 0 <= warmup < T")
    extra: dict = {}
    if strategy == "stp-grid":
        log, extra = stp_grid_log(graph, map_yaml, k, duration, speed, tool_size, seed,
                                  kills)
        run_int, decisions = 0, 0
    else:
        pol = make_policy(strategy, prep.tour, death_strategy)
        run = execute(graph, pol, starts, duration, speed=speed, kills=kills,
                      interference=interference, wait_penalty=wait_penalty, seed=seed)
        log, run_int, decisions = run.log, run.interference, run.decisions
        if strategy == "stp":
            extra = {"patrol_start": pol.first_patrol_start,
                     "placement_bottleneck": pol.bottleneck}
    if warmup is None and "patrol_start" in extra:   # STP: not before the patrol starts
        warm = min(max(warm, extra["patrol_start"] + C), duration / 2)
    m = metrics.summary(log, warmup=warm)
    m["interference"] = run_int if strategy != "stp-grid" else None
    res = {
        "schema": "mjpatrol.simulate-graph", "version": 1, "graph": graph.name,
        "strategy": strategy, "robots": k, "vertices": graph.n, "edges": graph.n_edges,
        "starts": starts.tolist(), "speed": speed, "duration": duration, "warmup": warm,
        "seed": seed, "interference_counted": bool(interference),
        "wait_penalty": wait_penalty,
        "tour_length": prep.tour.length if strategy in ("cgg", "stp") else None,
        "walk_lower_bound": prep.walk_bound["value"],
        "walk_bound_method": prep.walk_bound["method"],
        **prep.bounds(k, speed), "decisions": decisions, "kills": [list(x) for x in kills],
        "metrics": m, **extra,
    }
    if strategy == "msp":
        res["tour_length"] = None
    if kills and strategy != "stp-grid":
        td = max(t for _, t in kills)
        res["death_strategy"] = death_strategy if strategy == "stp" else None
        res["survivors"] = k - len({r for r, _ in kills})
        # a dead robot's vertices may never be revisited: they have no interval at all,
        # so compare deaths on the instantaneous idleness (idleness_time_max) too
        after = td + C
        if after < duration and res["survivors"] > 0:
            res["metrics_after_death"] = metrics.summary(log, warmup=after)
            res["metrics_after_death"]["cycle_bound"] = prep.walk_bound["value"] / (
                res["survivors"] * speed)
    res["metrics"]["idleness_max_over_lower_bound"] = m["idleness_max"] / res["lower_bound"] \
        if res["lower_bound"] > 0 and m["idleness_max"] == m["idleness_max"] else None
    res["metrics"]["idleness_max_over_cycle_bound"] = m["idleness_max"] / res["cycle_bound"] \
        if res["cycle_bound"] > 0 and m["idleness_max"] == m["idleness_max"] else None
    return json_safe(res), log


def stp_grid_log(graph: PatrolGraph, map_yaml, k: int, duration: float, speed: float,
                 tool_size: float, seed: int, kills=()) -> tuple[VisitLog, dict]:
    """STP on the grid (the area planner, Chapter 3) on the graph's map, its visits read at
    the fine cell under each graph vertex (the nearest cycle cell where that cell is not
    patrolled). A fine move costs tool_size / speed seconds."""
    from ..area.grid import load_map
    from ..area.plan import plan_area
    from ..area.terrain import uniform_costs
    from ..sim import area_scheduler, kinematic

    if map_yaml is None:
        raise UserError("stp-grid needs the graph's map", "use a bundled map or a .graph "
                        "with its .yaml beside it")
    amap = load_map(map_yaml, tool_size)
    costs = uniform_costs(amap.shape, tool_size / speed)
    plan = plan_area(amap, k=k, costs=costs, seed=seed)
    from ..sim.area_scheduler import Kill

    rp = area_scheduler.plan_run(plan, duration, [Kill(r, t) for r, t in kills], [], "b")
    ex = kinematic.execute(rp.timelines, plan.cycle, plan.area.shape, duration,
                           on_collision="record")
    pos = np.asarray(ex.log.positions)
    h = amap.shape[0]
    col = np.floor((graph.xy[:, 0] - amap.origin[0]) / tool_size).astype(int)
    row = h - 1 - np.floor((graph.xy[:, 1] - amap.origin[1]) / tool_size).astype(int)
    rc = np.stack([row, col], 1)
    d2 = ((pos[None, :, :] - rc[:, None, :]) ** 2).sum(-1)
    point = d2.argmin(axis=1)
    cell_dist = np.sqrt(d2.min(axis=1)) * tool_size
    vp, vt, vr = [], [], []
    for v, p in enumerate(point.tolist()):
        t = ex.log.times(p)
        vp.append(np.full(t.size, v))
        vt.append(t)
        vr.append(ex.log.robots(p))
    log = VisitLog.from_visits(graph.n, np.concatenate(vp), np.concatenate(vt),
                               np.concatenate(vr), 0.0, duration, graph.xy,
                               {"engine": "kinematic", "policy": "stp-grid"})
    return log, {"grid_cycle_cost": plan.cycle.cost, "grid_period": plan.cycle.cost / k,
                 "grid_cells": int(len(plan.cycle)), "tool_size": tool_size,
                 "vertex_cell_offset_max": float(cell_dist.max()),
                 "patrol_start": float(rp.t_start_patrol)}
