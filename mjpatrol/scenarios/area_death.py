"""Theorem 5 and Lemma 6 on the bundled real floor plans, with robot death (Section 3.4).

One run: plan an STP patrol (``plan_area``: Generate_Cycle + Initialization) for ``k``
robots from seeded random starts, execute it kinematically, kill ``deaths`` robots at one
random moment of the patrol, and let the survivors

- ``reorganize = true``: stop where they are and re-run Initialization for k' = k - deaths
  robots on the same cycle (the dissertation's robustness argument, Section 3.4.2), or
- ``reorganize = false``: carry on as if nothing happened.

Measured after everyone is back on the cycle (or right after the death without
reorganization): visit intervals of every cycle cell (:func:`mjpatrol.metrics.summary`).

Predictions checked against the measurements:

- Theorem 5: every interval is len(HC) / k' (std 0, max = mean, min frequency k'/len(HC)).
- without reorganization: intervals are multiples of len(HC) / k; the largest is
  (1 + longest run of consecutive dead robots along the cycle) * len(HC) / k.
  ``max_over_optimal`` = largest interval / (len(HC) / k'), 1 at best (Theorem 5).
- Lemma 6 (one death): the reorganization time is at most the time to travel len(HC) / 6.
  Our reorganization also waits for robots crossing an edge to reach a cell and for the
  phase of the new placement to fall on cells, so the comparison allows two edge costs
  (reported as ``lemma6_ratio`` = reorganization time / (len(HC)/6 + 2 max edge)).

The planner and executor are the ones of :mod:`mjpatrol.area.plan` and
:mod:`mjpatrol.sim.kinematic`; this module only re-plans the survivors from their cells.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..runner.registry import scenario

PARAMS = {"map": "DIAG_labs", "tool_size": 0.5, "terrain": "uniform", "terrain_seed": 0,
          "k": 3, "deaths": 0, "reorganize": True, "laps": 3}
METRICS = ("cycle_cost", "cycle_cells", "survivors", "predicted_interval",
           "interval_mean", "interval_max", "interval_std", "frequency_min",
           "predicted_frequency_min", "rel_err_max", "max_over_optimal", "reorg_time",
           "lemma6_bound", "lemma6_ratio", "collisions_after_start")


def build_area(model: dict[str, Any]) -> tuple[Any, np.ndarray]:
    """The map's decomposition and directional costs (cached per worker)."""
    from ..area.grid import decompose, load_map
    from ..area.terrain import uniform_costs
    from ..errors import UserError
    from ..paths import bundled_map

    amap = load_map(bundled_map(model["map"]), model["tool_size"])
    if model["terrain"] == "uniform":
        costs = uniform_costs(amap.shape)
    elif model["terrain"] == "random":  # directional costs in [1, 3] s: Theorem 5 still holds
        costs = np.random.default_rng(model["terrain_seed"]).uniform(1, 3, (4, *amap.shape))
    else:
        raise UserError(f"unknown terrain {model['terrain']!r}", "use uniform or random")
    return decompose(amap), costs


def _shift(tl: Any, dt: float, robot: int) -> Any:
    return replace(tl, robot=robot, arrive=tl.arrive + dt, depart=tl.depart + dt)


def _longest_dead_run(order: list[int], dead: set[int]) -> int:
    """Longest run of consecutive dead robots around the cyclic order ``order``."""
    flags = [r in dead for r in order] * 2
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return min(best, len(order))


@scenario("area.theorem5_death", params=PARAMS, metrics=METRICS,
          model_params=("map", "tool_size", "terrain", "terrain_seed"), build=build_area)
def theorem5_death(params: dict[str, Any], seed: int, model: tuple[Any, np.ndarray]
                   ) -> dict[str, float]:
    """STP on a real map: Theorem 5 before/after robot death, Lemma 6's reorganization."""
    from .. import metrics
    from ..area.plan import plan_area
    from ..errors import UserError
    from ..sim import kinematic

    decomp, costs = model
    k, deaths = params["k"], params["deaths"]
    if not 0 <= deaths < k:
        raise UserError(f"deaths={deaths} with k={k}", "need 0 <= deaths < k")
    rng = np.random.default_rng(seed)
    plan = plan_area(decomp, k, costs=costs, seed=int(rng.integers(2**31)))
    C, cyc = plan.cycle.cost, plan.cycle
    t_patrol = plan.bottleneck + max(r.start_wait for r in plan.robots)
    horizon = t_patrol + (params["laps"] + 2) * C + 2 * C
    timelines = kinematic.patrol_timelines(plan, horizon)

    reorg_time = 0.0
    k_after, period = k, C / k  # period: the predicted largest interval
    if deaths == 0:
        window = t_patrol
    else:
        t_death = t_patrol + float(rng.uniform(0, C))
        dead = {int(r) for r in rng.choice(k, size=deaths, replace=False)}
        survivors = [r for r in range(k) if r not in dead]
        k_after = len(survivors)
        committed = {r: timelines[r].commit(t_death) for r in survivors}
        for r in dead:
            timelines[r] = timelines[r].kill(t_death)
        if params["reorganize"]:
            # Everyone stops at the cell it is in (or is entering); then Initialization.
            t_re = max(committed[r].end for r in survivors)
            starts = np.array([np.divmod(int(committed[r].flat[-1]), decomp.area.shape[1])
                               for r in survivors])
            new = plan_area(decomp, starts=starts, costs=costs)
            if not np.array_equal(new.cycle.cells, cyc.cells):
                raise RuntimeError("re-planning produced another cycle")
            rest = C * (params["laps"] + 2) + new.bottleneck
            for j, tl in enumerate(kinematic.patrol_timelines(new, rest)):
                r = survivors[j]
                timelines[r] = committed[r].then(_shift(tl, t_re, r))
            back = t_re + new.bottleneck + max(p.start_wait for p in new.robots)
            reorg_time = back - t_death
            window, period = back, C / k_after
        else:
            order = sorted(range(k), key=lambda r: plan.robots[r].phase_time)
            period = (1 + _longest_dead_run(order, dead)) * C / k  # the largest gap
            window = t_death + C  # every survivor has passed every cell since the death
    t_end = window + params["laps"] * C
    ex = kinematic.execute(timelines, cyc, decomp.area.shape, t_end, on_collision="record")
    s = metrics.summary(ex.log, warmup=window - ex.log.t_start)
    lemma6 = C / 6 + 2 * float(cyc.edge_cost.max())
    start = window if deaths else plan.bottleneck
    return {
        "cycle_cost": C, "cycle_cells": len(cyc), "survivors": k_after,
        "predicted_interval": period, "interval_mean": s["interval_mean"],
        "interval_max": s["interval_max"], "interval_std": s["interval_std"],
        "frequency_min": s["frequency_min"], "predicted_frequency_min": 1 / period,
        "rel_err_max": (s["interval_max"] - period) / period,
        "max_over_optimal": s["interval_max"] / (C / k_after),
        "reorg_time": reorg_time, "lemma6_bound": lemma6,
        "lemma6_ratio": reorg_time / lemma6,
        "collisions_after_start": sum(c.time >= start for c in ex.collisions),
    }
