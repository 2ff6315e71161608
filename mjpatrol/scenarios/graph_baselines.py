"""The field's graph-patrol strategies against STP on patrolling_sim's maps (issue 14).

One run: ``k`` robots start on seeded random distinct vertices of the map's patrol graph
(the seed is the start-position draw) and patrol it for ``tours`` times the shortest
tour's duration with strategy ``strategy`` (:mod:`mjpatrol.graph.policies`, read in any
case; ``stp-b`` is STP with the wait-only death strategy b, ``stp-pass`` STP whose robots
pass instead of exchanging roles, ``stp-grid`` the area planner read at the vertices).
With ``death`` one robot (a seeded random one) dies at ``death_at`` of the run.
Interference (``interference``, ``wait_penalty``): by default patrolling_sim's rule,
counted, and the robot that counts one waits 3 s before it goes on (cancel, wait, re-send
the same goal); ``wait_penalty = 0`` is the free rule (counted, passing costs nothing).
Metrics (docs/baselines.md): patrolling_sim's idleness (gap at each visit, average and
worst), SimPatrol's instantaneous idleness (time average and maximum), the interference
count, and the two bounds on the worst idleness; ``*_after`` are measured from one tour
time after the death.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mjpatrol.core.paths import MAPS_DIR
from mjpatrol.core.plugins import is_plugin, load_class
from mjpatrol.engines.kinematic.graph import Prepared, random_starts, simulate
from mjpatrol.graph.executor import Policy
from mjpatrol.graph.io import load_map_graph
from mjpatrol.graph.strategies import ALL_STRATEGIES, resolve_strategy
from mjpatrol.runner.registry import scenario

PARAMS = {
    "map": "DIAG_labs",
    "strategy": "cr",
    "k": 2,
    "tours": 10.0,
    "speed": 1.0,
    "interference": True,
    "wait_penalty": 3.0,
    "role_exchange": True,
    "death": False,
    "death_at": 0.4,
    "tool_size": 0.5,
}
#: The names a spec's ``strategy`` takes: the graph strategies, ``stp-grid``, ``stp-b`` and
#: ``stp-pass`` (STP whose robots pass each other instead of exchanging roles).
SPEC_STRATEGIES = (*ALL_STRATEGIES, "stp-b", "stp-pass")
METRICS = (
    "idleness_avg",
    "idleness_max",
    "idleness_time_avg",
    "idleness_time_max",
    "interval_mean",
    "interval_max",
    "interference",
    "lower_bound",
    "cycle_bound",
    "max_over_cycle_bound",
    "max_over_lower_bound",
    "tour_length",
    "n_unrevisited",
    "idleness_max_after",
    "idleness_time_max_after",
    "cycle_bound_after",
    "time_max_over_cycle_bound_after",
    "n_unrevisited_after",
    "vertex_cell_offset_max",
)


def validate(params: dict[str, Any]) -> None:
    """A spec's strategy, checked when the spec is loaded (before any run): a built-in
    name in any case, ``stp-b``, or a plug-in (``FILE.py:Class``, a Policy subclass)."""
    name = params["strategy"]
    if is_plugin(name):
        load_class(name, "strategy", base=Policy, base_name="mjpatrol.Policy")
    else:
        resolve_strategy(name, SPEC_STRATEGIES)


def build(model: dict[str, Any]) -> Prepared:
    return Prepared(load_map_graph(model["map"]).graph)


@scenario(
    "graph.baselines",
    params=PARAMS,
    metrics=METRICS,
    model_params=("map",),
    build=build,
    validate=validate,
)
def baselines(params: dict[str, Any], seed: int, prep: Prepared) -> dict[str, Any]:
    g = prep.graph
    k = int(params["k"])
    name = params["strategy"]  # a plug-in (FILE.py:Class, docs/api.md) runs as it is named
    strategy = name if is_plugin(name) else resolve_strategy(name, SPEC_STRATEGIES)
    death_strategy = "a"
    exchange = bool(params["role_exchange"])
    if strategy == "stp-b":
        strategy, death_strategy = "stp", "b"
    elif strategy == "stp-pass":
        strategy, exchange = "stp", False
    C = prep.tour.length / params["speed"]
    duration = params["tours"] * C
    starts = random_starts(g.n, k, seed)
    kills = []
    if params["death"] and k > 1:
        victim = int(np.random.default_rng(seed + 1).integers(k))
        kills = [(victim, params["death_at"] * duration)]
    res = simulate(
        g,
        strategy,
        k,
        duration,
        starts=starts,
        speed=params["speed"],
        kills=kills,
        interference=params["interference"],
        wait_penalty=float(params["wait_penalty"]) if params["interference"] else 0.0,
        seed=seed,
        death_strategy=death_strategy,
        prepared=prep,
        tool_size=params["tool_size"],
        map_yaml=MAPS_DIR / params["map"] / f"{params['map']}.yaml",
        exchange=exchange,
    ).result
    m = res["metrics"]
    out = {
        key: m.get(key)
        for key in (
            "idleness_avg",
            "idleness_max",
            "idleness_time_avg",
            "idleness_time_max",
            "interval_mean",
            "interval_max",
            "interference",
            "n_unrevisited",
        )
    }
    out.update(
        lower_bound=res["lower_bound"],
        cycle_bound=res["cycle_bound"],
        max_over_cycle_bound=m["idleness_max_over_cycle_bound"],
        max_over_lower_bound=m["idleness_max_over_lower_bound"],
        tour_length=res["tour_length"],
        vertex_cell_offset_max=res.get("vertex_cell_offset_max"),
    )
    a = res.get("metrics_after_death")
    if a:
        out.update(
            idleness_max_after=a["idleness_max"],
            idleness_time_max_after=a["idleness_time_max"],
            cycle_bound_after=a["cycle_bound"],
            time_max_over_cycle_bound_after=a["idleness_time_max"] / a["cycle_bound"],
            n_unrevisited_after=a["n_unrevisited"],
        )
    return out
