"""Formations as patrol units (issue 25, docs/formation-patrol.md): a fence run
(:func:`fence_patrol`) or an area run (:func:`area_patrol`) of K formation units or K
single robots, judged on frequency and detection together; the units' turning time and
corner cost measured (:func:`calibrate_turn_time`, :func:`calibrate_corner_time`); the
spec scenario ``formation.patrol`` (experiments/formation_patrol*.toml).

A single robot is the one-member formation (:func:`single`): its leader is the same
controller, walking the same trajectory, so singles and formations differ only in the
organisation.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjpatrol.area.grid import crop_map, load_map
from mjpatrol.area.plan import plan_area
from mjpatrol.area.types import AreaMap
from mjpatrol.core import metrics
from mjpatrol.core.bus import Bus
from mjpatrol.core.errors import UserError
from mjpatrol.core.visits import VisitLog
from mjpatrol.engines.kinematic import unit_patrol as up
from mjpatrol.engines.kinematic import unit_world as uw
from mjpatrol.fence import model
from mjpatrol.fence.fop import FopRobot, NonSyncRobot
from mjpatrol.fence.motion import MotionModel
from mjpatrol.fence.polyline import FenceLayout, Polyline
from mjpatrol.formation import unit_routes as ur
from mjpatrol.formation.control.names import CONTROLLERS
from mjpatrol.formation.courses import (
    BODY_RADIUS,
    DEFAULT_HEIGHT,
    Obstacle,
    ObstacleCourse,
    assign_to_trajectories,
    ideal_trajectories,
    resample_path,
)
from mjpatrol.formation.interface import DEFAULT_LIMITS
from mjpatrol.formation.judging import Detection, judge_detections, kinematic_collisions
from mjpatrol.formation.metrics import formation_summary, slot_errors
from mjpatrol.formation.shape import Formation, triangle
from mjpatrol.formation.unit import (
    UnitFootprint,
    UTurn,
    check_tool_size,
    cover_visits_xy,
    degraded,
    turn_setback,
    turn_time,
    u_turn_plan,
    unit_footprint,
)
from mjpatrol.formation.unit_world import WorldUnit
from mjpatrol.runner.registry import scenario

#: s after a leader's reversal over which "error after a turn" is averaged
AFTER_TURN = 10.0
#: the calibration trajectory for the unit's turning time: this much longer than the unit
CALIBRATION_EXTRA = 2.0
#: m: the shortest stretch a unit's leader walks between its turn points
MIN_SPAN = 0.3


def single() -> Formation:
    """A single robot as a unit: a formation of one (the leader alone)."""
    return Formation(1, 0, (), name="single")


@functools.lru_cache(maxsize=32)
def calibrate_turn_time(
    formation: Formation,
    controller: str,
    speed: float,
    timeout: float,
    odometry: str,
    turn_round: str = "u_turn",
) -> float:
    """The unit's turning time t (s), measured as Chapter 8 measures it: one unit alone on
    a trajectory ``CALIBRATION_EXTRA`` m longer than the unit, 0 % noise, seed 0, five round
    trips; t = worst interval - 2 (l - w) / v (eq 6.1 at the trajectory's end), with the
    unit's ``turn_round`` (:func:`fence_patrol`)."""
    fp = unit_footprint(formation)
    turn = unit_turn(formation, fp, speed, turn_round, "kinematic")
    back = turn_setback(fp, turn)
    length = 2 * back + CALIBRATION_EXTRA
    period = 2.0 * CALIBRATION_EXTRA / speed
    duration = 6 * (period + 2 * math.pi * turn.lane / turn.speed + 30.0)
    plan = ur.fence_plans(length, 1, "fop", back, -turn.lane)[0]
    layout = FenceLayout(Polyline.straight(length), speed, 1, 2 * back)
    rest = (speed, 0.0, timeout, odometry, back)
    how = ("fop", True, 0.0, turn)
    world = _world([plan], {0: formation}, {0: []}, layout, how, controller, duration, 0, rest)
    run = world.runs[0]
    pts = np.linspace(0.0, length, 41)
    log = ur.visit_log([run], pts, fp.reach, duration, fp.merge(speed))
    worst = metrics.summary(log, warmup=duration / 6)["interval_max"]
    return turn_time(float(worst), CALIBRATION_EXTRA, speed)


def place_obstacles(n: int, length: float, k: int, setback: float, seed: int) -> list[Obstacle]:
    """``n`` seeded obstacles (cylinders and boxes like the Chapter 9 courses, 0.35 m tall)
    on and beside the route: a random segment (of ``k``), along it between 0.3 m past the
    unit's start (its left turn point, ``setback`` in) and its right turn point, across it
    within the followers' paths (|y| <= 0.45 m)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 25]))
    out = []
    for i in range(n):
        j = int(rng.integers(k))
        lo, hi = length * j / k + setback, length * (j + 1) / k - setback
        s = float(rng.uniform(min(lo + 0.3, hi), hi))
        y = float(rng.uniform(-0.45, 0.45))
        if rng.random() < 0.5:
            out.append(Obstacle(f"o{i}", "cylinder", s, y, (float(rng.uniform(0.04, 0.08)),)))
        else:
            size = (float(rng.uniform(0.04, 0.08)), float(rng.uniform(0.04, 0.08)))
            yaw = float(rng.uniform(0, math.pi))
            out.append(Obstacle(f"o{i}", "box", s, y, size, DEFAULT_HEIGHT, yaw))
    return out


def _reversals(direction: np.ndarray, t: np.ndarray) -> list[float]:
    """Times at which the leader starts moving the other way."""
    moving = np.flatnonzero(direction != 0)
    out = []
    for a, b in zip(moving, moving[1:], strict=False):
        if direction[a] != direction[b]:
            out.append(float(t[b]))
    return out


def _turns(run: ur.UnitRun) -> dict[str, Any]:
    log = run.log
    f = log.formation
    along, _ = run.plan.to_fence(log.true[:, :, :2])
    rev = _reversals(ur.leader_direction(along[f.leader], log.dt), log.t)
    return {
        "count": len(rev),
        "mean_error_after": _error_after(log, rev),
        "times": rev,
    }


def planned_path(route: Any, step: float = 0.01) -> np.ndarray:
    """The polyline a route's waypoint legs tell the leader to walk, from its start at the
    origin, as points every ``step`` m (its detours round obstacles are not in it)."""
    wps = [w for kind, arg in route.legs if kind == "waypoints" for w in arg]
    return resample_path(np.vstack([[0.0, 0.0], np.asarray(wps, dtype=float)]), step)[0]


def _judge(run: ur.UnitRun, first_pass: float) -> dict[str, Any]:
    """Chapter 9's judging (mjpatrol.formation.judging) of the unit's obstacles on its first
    pass (t <= first_pass), for every member, the leader included (a single robot is a
    unit too): an obstacle is assigned to the member in whose ideal path it lies (a
    follower's: its slot carried along the leader's true path, as in Chapter 9; the
    leader's: the route it was given, :func:`planned_path`), detected by a head IR hit of
    that member at or before its closest approach; collisions: (member, obstacle) pairs
    that touched at any time of the run (physics: MuJoCo contacts; kinematics: the body
    disc overlapping the footprint)."""
    log = run.log
    f = log.formation
    obs = run.obstacles
    if not obs:
        return {"assigned": 0, "detected": 0, "undetected": 0, "collisions": 0}
    sel = log.t <= first_pass
    course = ObstacleCourse("unit", 0.0, tuple(obs))
    slots = {r: f.slot_in_leader_frame(r)[:2] for r in range(f.n)}
    ideal = ideal_trajectories(log.true[f.leader][sel], slots)
    ideal[f.leader] = planned_path(log.course)  # the leader's own path: the one it was given
    assignment = assign_to_trajectories(course, {str(r): p for r, p in ideal.items()})
    trajs = {str(r): (log.t[sel], log.true[r, sel, :2]) for r in range(f.n)}
    events = [
        Detection(float(t), str(r), obs[i].id, sensor=sensor)
        for t, r, i, sensor in log.ir_hits
        if i >= 0 and sensor == "head"
    ]
    outcomes = judge_detections(obs, assignment, trajs, events)
    if log.fallen is not None and log.contacts:  # physics: MuJoCo contacts
        hits = {(str(r), obs[j].id) for r in range(f.n) for j in log.contacts[r]}
    else:  # kinematics: robots pass through; the body disc overlapping the footprint
        every = {str(r): (log.t, log.true[r, :, :2]) for r in range(f.n)}
        hits = kinematic_collisions(obs, every)
    return {
        "assigned": len(outcomes),
        "detected": sum(o.detected for o in outcomes),
        "undetected": sum(not o.detected for o in outcomes),
        "collisions": len(hits),
    }


def _fence_unit(
    engine: str,
    f: Formation,
    plan: ur.UnitPlan,
    fp: UnitFootprint,
    controller: str,
    duration: float,
    obstacles: list[Obstacle],
    rest: tuple[float, float, int, float, str, float],
    film: dict[str, Any] | None = None,
) -> ur.UnitRun:
    """One fence unit's run in ``engine`` (physics: a world of its own); ``rest``: speed,
    noise, seed, timeout, odometry, setback; ``film``: ``video``/``progress`` (physics)."""
    speed, noise, seed, timeout, odometry, setback = rest
    from mjpatrol.engines.mujoco import unit_patrol as phys  # MuJoCo only when asked

    return phys.run_unit(
        f,
        plan,
        fp,
        controller,
        duration,
        obstacles,
        speed,
        noise,
        seed,
        timeout,
        odometry,
        setback,
        **(film or {}),
    )


def _walker(engine: str):
    """The engine's ``run_walk_unit``."""
    if engine == "mujoco":
        from mjpatrol.engines.mujoco import unit_patrol as phys  # MuJoCo only when asked

        return phys.run_walk_unit
    return up.run_walk_unit


def teammates(log: Any, body_radius: float = BODY_RADIUS) -> dict[str, Any]:
    """How close the unit's members came to each other (true centres): the smallest
    distance (m; None for a single robot) and the time (s) some pair's body discs overlapped
    (the kinematic engine lets bodies pass through each other: physics turns this into
    pushes and falls)."""
    n = log.formation.n
    if n < 2:
        return {"min_distance": None, "contact_time": 0.0}
    true = log.true[:, :, :2]
    d = np.stack([np.hypot(*(true[i] - true[j]).T) for i in range(n) for j in range(i + 1, n)])
    touching = (d < 2 * body_radius).any(axis=0)
    return {"min_distance": float(d.min()), "contact_time": float(touching.sum()) * log.dt}


def _unit_seed(seed: int, unit: int) -> int:
    """Unit ``unit``'s own seed of the run seed ``seed``."""
    return int(np.random.default_rng(np.random.SeedSequence([int(seed), unit])).integers(2**31))


def _unit_row(run: ur.UnitRun, engine: str, seed: int, period: float) -> dict[str, Any]:
    """One unit's ``units`` entry of a fence document."""
    doc = formation_summary(run.log, engine=engine, seed=seed)
    return {
        "index": run.plan.index,
        "members": run.log.formation.n,
        "swept_width": unit_footprint(run.log.formation).swept_width,
        "segment": [run.plan.lo, run.plan.hi],
        "followers": doc["followers"],
        "leader": doc["leader"],
        "obstacles": _judge(run, period),
        "turns": {k: v for k, v in _turns(run).items() if k != "times"},
        "teammates": teammates(run.log),
    }


def fence_patrol(
    *,
    length: float,
    units: int,
    formation: Formation | None = None,
    controller: str = "multiplexing",
    strategy: str = "fop",
    noise: float = 0.0,
    seed: int = 0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    speed: float = ur.SPEED,
    obstacles: int = 0,
    duration: float | None = None,
    warmup: float | None = None,
    points: Sequence[float] | None = None,
    engine: str = "kinematic",
    periods: float = 6.0,
    dead: dict[int, Sequence[int]] | None = None,
    sync: bool = True,
    video: str | None = None,
    progress: bool = False,
    turn_round: str = "u_turn",
) -> dict[str, Any]:
    """One fence run of ``units`` formation units (``formation`` default: the Fig 9.1
    triangle): the JSON document of ``simulate fence --unit formation``
    (docs/formation-patrol.md). ``dead``: {unit: members dead from the start}; a dead
    leader is a dead unit, a dead follower leaves a degraded unit
    (:func:`~mjpatrol.formation.unit.degraded`). ``speed``: the leaders' walking speed
    (m/s, within the gait's 0.3). ``video`` (physics): a follow-camera video of unit 0
    (each unit has a world of its own there); ``progress``: a bar on stderr. Kinematic:
    every unit in one world, the leaders running FOP's machines over a fence bus
    (``sync`` False: without the barrier, each leader sweeping its own segment alone;
    docs/formation-patrol.md, "One world"). ``turn_round``: ``u_turn`` (the unit turns
    rigidly about a centre outside it, :func:`~mjpatrol.formation.unit.u_turn_plan`) or
    ``in_place`` (the leader reverses in place: the earlier manoeuvre, for comparison;
    its followers cut through the leader, docs/formation-patrol.md, "Turn-round")."""
    _fence_checks(engine, obstacles, strategy, units, controller)
    check_speed(speed)
    _check_video(video, engine)
    f = formation if formation is not None else triangle()
    fp = unit_footprint(f)
    turn = unit_turn(f, fp, speed, turn_round, engine)
    seg = length / units if strategy == "fop" else length
    # the unit turns where no member passes the end, but leaves itself MIN_SPAN m
    setback = min(turn_setback(fp, turn), 0.5 * (seg - MIN_SPAN))
    if setback < 0.0:
        raise UserError(
            f"{units} units on {length:g} m leave {seg:.2f} m each, less than {MIN_SPAN} m",
            "use fewer units or a longer fence",
        )
    plans = ur.fence_plans(length, units, strategy, setback, -turn.lane)
    t_unit = calibrate_turn_time(f, controller, speed, timeout, odometry, turn_round)
    motion = MotionModel(speed, t_unit, robot_size=2 * setback)
    layout = FenceLayout(Polyline.straight(length), speed, units, 2 * setback)
    pts = np.asarray(points, dtype=float) if points is not None else np.linspace(0, length, 55)
    ser = model.series(layout, motion, 1, pts, synchronized=strategy == "fop")
    period = float(np.nanmax(ser.period))
    duration = duration if duration is not None else periods * period
    warmup = warmup if warmup is not None else period
    obs = place_obstacles(obstacles, length, units if strategy == "fop" else 1, setback, seed)
    alive = [p for p in plans if not (dead and f.leader in dead.get(p.index, ()))]
    members = {
        p.index: degraded(f, dead[p.index]) if dead and dead.get(p.index) else f for p in alive
    }
    mine = {
        p.index: [o for o in obs if p.lo <= o.x < p.hi] if strategy == "fop" else obs for p in alive
    }
    rest = (speed, noise, timeout, odometry, setback)
    how = (strategy, sync, t_unit, turn)
    film: dict[str, Any] = {"video": video, "progress": progress, "lane": turn.lane}
    world, runs = _run_units(
        engine, (alive, members, mine), layout, how, fp, controller, duration, seed, rest, film
    )
    log = ur.visit_log(runs, pts, fp.reach, duration, fp.merge(speed))
    win = log.window(warmup, log.t_end)
    summ = metrics.summary(log, warmup=warmup)
    pred = model.point_stats(layout, motion, 1, pts, synchronized=strategy == "fop")
    unit_rows = [_unit_row(run, engine, seed, period) for run in runs]
    _world_rows(unit_rows, world, duration)
    return {
        "command": "simulate fence",
        "unit": "formation",
        "engine": engine,
        "strategy": strategy,
        "robots": units,
        "members": f.n,
        "formation": f.name,
        "controller": controller,
        "noise": noise,
        "timeout": timeout,
        "odometry": odometry,
        "seed": seed,
        "duration": duration,
        "warmup": warmup,
        "footprint": {
            "reach": fp.reach,
            "swept_width": fp.swept_width,
            "setback": setback,
            "size": 2 * setback,
            "swing": fp.swing,
        },
        "turn_round": _turn_doc(turn, seg, setback, speed),
        "model": {
            "turn_time": t_unit,
            "period": period,
            "interval_max": float(np.nanmax(pred["max"])),
        },
        **_fence_keys(layout, motion, ser, win, pred, pts),
        "summary": {k: (_f(v) if isinstance(v, float) else v) for k, v in summ.items()},
        "units": unit_rows,
        "min_separation": ur.min_separation(runs),
        "overrun": ur.overrun(runs, length),
        "world": "shared" if world is not None else "per_unit",
        "sync": _sync_doc(world, strategy, sync, duration),
    }


def _run_units(
    engine: str,
    who: tuple[list[ur.UnitPlan], dict[int, Formation], dict[int, list[Obstacle]]],
    layout: FenceLayout,
    how: tuple[str, bool, float, UTurn],
    fp: UnitFootprint,
    controller: str,
    duration: float,
    seed: int,
    rest: tuple[float, float, float, str, float],
    film: dict[str, Any],
) -> tuple[Any, list[ur.UnitRun]]:
    """The fence units' runs (``who``: plans, formations, obstacles by unit) and their
    world (None: physics with one unit, which runs in a world of its own and keeps the
    route's U-turn as waypoints, ``film``'s lane)."""
    alive, members, mine = who
    if engine == "kinematic":  # every unit in one world, the leaders running FOP
        world = _world(alive, members, mine, layout, how, controller, duration, seed, rest)
        return world, world.runs
    if len(alive) > 1:  # physics: K units in one scene
        shot = {"video": film.get("video"), "progress": film.get("progress", False)}
        world = _world(
            alive, members, mine, layout, how, controller, duration, seed, rest, engine, shot
        )
        return world, world.runs
    # physics, one unit: a world of its own (docs/formation-patrol.md, "Physics")
    return None, _physics_units(alive, members, mine, fp, controller, duration, seed, rest, film)


def _world_rows(rows: list[dict[str, Any]], world: Any, duration: float) -> None:
    """Add to each unit's row what one world measures: its leader's Waits (``fop``:
    FOP's barrier) and the IR returns off another unit's robots."""
    if world is None:
        return
    for k, (row, lead) in enumerate(zip(rows, world.leaders, strict=True)):
        row["fop"] = lead.wait_stats(duration)
        row["ir_on_other_units"] = sum(1 for h in world.foreign_ir if h[1] == k)


def unit_turn(f: Formation, fp: UnitFootprint, speed: float, how: str, engine: str) -> UTurn:
    """The unit's turn-round: ``u_turn`` (:func:`~mjpatrol.formation.unit.u_turn_plan`) or
    ``in_place`` (the leader reverses in place; the earlier manoeuvre); UserError for an
    unknown one, or for a U-turn on which a physics leader would have to slow down (its
    route has one speed)."""
    turn = u_turn_plan(f, speed, DEFAULT_LIMITS.v_max, fp.reach)
    if how == "in_place":
        turn = UTurn(0.0, speed, fp.swing)
    elif how != "u_turn":
        raise UserError(f"unknown turn-round {how!r}", "use u_turn or in_place")
    if engine == "mujoco" and turn.speed < speed:
        raise UserError(
            f"at --speed {speed:g} m/s the unit's U-turn needs the leader to slow to "
            f"{turn.speed:.3f} m/s, which a physics route cannot",
            f"give --speed <= {turn.speed:.3f} with --engine mujoco",
        )
    return turn


def _turn_doc(turn: UTurn, seg: float, setback: float, speed: float) -> dict[str, Any]:
    """The ``turn_round`` key: the manoeuvre, its lane and speed, how far the unit
    reaches from its centre, and the leader's nominal round trip (s: its straights and
    two U-turns)."""
    arcs = 2 * math.pi * turn.lane / turn.speed if turn.lane > 0 else 0.0
    return {
        "kind": "u_turn" if turn.lane > 0 else "in_place",
        "lane": turn.lane,
        "speed": turn.speed,
        "extent": turn.extent,
        "round_trip": 2 * (seg - 2 * setback) / speed + arcs,
    }


def _physics_units(
    plans: Sequence[ur.UnitPlan],
    members: dict[int, Formation],
    mine: dict[int, list[Obstacle]],
    fp: UnitFootprint,
    controller: str,
    duration: float,
    seed: int,
    rest: tuple[float, float, float, str, float],
    film: dict[str, Any],
) -> list[ur.UnitRun]:
    """Each unit of ``plans`` in a physics world of its own (``film``: video of unit 0,
    progress, the U-turn's lane)."""
    speed, noise, timeout, odometry, setback = rest
    return [
        _fence_unit(
            "mujoco",
            members[p.index],
            p,
            fp,
            controller,
            duration,
            mine[p.index],
            (speed, noise, _unit_seed(seed, p.index), timeout, odometry, setback),
            {**film, "video": film.get("video") if k == 0 else None},
        )
        for k, p in enumerate(plans)
    ]


def _sync_doc(world: Any, strategy: str, sync: bool, duration: float) -> dict[str, Any]:
    """How FOP synchronised the units (``barrier``: the leaders wait for every unit's
    ``arrived`` at each end; ``waits``: the leaders' Waits, all units together;
    ``turn_lag``: the largest and the last spread (s) of the units' k-th turn-rounds,
    by the world's clock)."""
    if world is None:
        return {"barrier": False, "messages": 0, "turn_lag": None, "waits": None}
    spans = [lead.wait_stats(duration) for lead in world.leaders]
    turns = [[t for t, a in lead.actions if a == "turn"] for lead in world.leaders]
    k = min(len(ts) for ts in turns)
    # the spread of the units' k-th turn-rounds (s): in step, all turn together
    lags = [max(ts[i] for ts in turns) - min(ts[i] for ts in turns) for i in range(k)]
    return {
        "barrier": strategy == "fop" and sync,
        "messages": int(world.fence_messages),
        "turn_lag": {
            "max": float(max(lags)) if lags else None,
            "last": float(lags[-1]) if lags else None,
        },
        "waits": {
            "count": sum(w["count"] for w in spans),
            "total": float(sum(w["total"] for w in spans)),
            "max": float(max((w["max"] for w in spans), default=0.0)),
        },
    }


def _world(
    plans: Sequence[ur.UnitPlan],
    members: dict[int, Formation],
    mine: dict[int, list[Obstacle]],
    layout: FenceLayout,
    how: tuple[str, bool, float, UTurn],
    controller: str,
    duration: float,
    seed: int,
    rest: tuple[float, float, float, str, float],
    engine: str = "kinematic",
    film: dict[str, Any] | None = None,
) -> Any:
    """Every unit of ``plans`` in one world, kinematic (:mod:`mjpatrol.engines.kinematic.
    unit_world`) or, ``engine`` "mujoco", one physics scene (:mod:`mjpatrol.engines.
    mujoco.unit_world`; ``film``: its ``video``/``progress``), each leader running its
    fence machine: FOP o = 1 (``sync``: with its
    barrier; without it each leader sweeps its own segment from the same start, never
    hearing the others: :class:`~mjpatrol.fence.fop.NonSyncRobot` at phase 0)."""
    speed, noise, timeout, odometry, setback = rest
    strategy, sync, t_unit, turn = how
    fence = Bus(layout.r, latency=0.05, seed=int(seed))
    units = []
    for p in plans:
        if strategy == "fop" and sync:
            machine: Any = FopRobot(p.index, 1, layout, fence.port(p.index), t_unit)
            # a unit dead from the start is not in the team: the barrier counts the living
            # (for o = 1, r enters FOP only through the barrier)
            machine.r = len(plans)
        else:
            machine = NonSyncRobot(p.index, layout, 0.0)
        route, local = ur.fence_route(p, setback, duration, mine[p.index], speed, turn.lane)
        units.append(
            WorldUnit(
                members[p.index],
                p,
                machine,
                route,
                local,
                _unit_seed(seed, p.index),
                lane=turn.lane,
                arc_speed=turn.speed,
            )
        )
    if engine == "mujoco":  # MuJoCo only when asked
        from mjpatrol.engines.mujoco import unit_world as phys

        return phys.run_fence_world(
            units,
            controller,
            duration,
            noise,
            timeout,
            odometry,
            speed,
            fence_bus=fence,
            seed=seed,
            **(film or {}),
        )
    return uw.run_fence_world(
        units, controller, duration, noise, timeout, odometry, speed, fence_bus=fence
    )


def _fence_keys(
    layout: Any, motion: Any, ser: Any, win: VisitLog, pred: dict, pts: np.ndarray
) -> dict:
    """Today's ``simulate fence`` keys (docs/fence-schema.md): ``overlap``, ``fence``,
    ``segments``, ``points`` (with ``model_max`` added) and ``events`` (none)."""
    st = metrics.interval_stats(win)
    b = layout.boundaries
    points = []
    for q, x in enumerate(pts):
        gaps = np.diff(win.times(q))
        points.append(
            {
                "x": float(x),
                "segment": int(ser.segment[q]) + 1,
                "interval_mean": _f(st["mean"][q]),
                "interval_max": _f(st["max"][q]),
                "interval_std": _f(st["std"][q]),
                "interval_min": _f(gaps.min()) if gaps.size else None,
                "visits": int(win.counts()[q]),
                "model_max": _f(pred["max"][q]),
            }
        )
    return {
        "overlap": 1,
        "fence": {
            "length": layout.length,
            "vertices": layout.polyline.vertices.tolist(),
            "speed_limits": [
                None if not np.isfinite(v) else float(v) for v in layout.polyline.speed_limits
            ],
            "motion": {
                "speed": motion.speed,
                "turn_time": motion.turn_time,
                "error": motion.error.spec(),
                "robot_size": motion.robot_size,
            },
        },
        "segments": [
            {
                "index": i + 1,
                "start": float(b[i]),
                "end": float(b[i + 1]),
                "time": layout.segment_time,
                "robots": 1,
            }
            for i in range(layout.r)
        ],
        "points": points,
        "events": [],
    }


def _f(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


PATROL_METRICS = (
    "interval_max",
    "interval_mean",
    "n_unrevisited",
    "model_interval_max",
    "undetected",
    "assigned",
    "collisions",
    "formation_error",
    "error_after_turn",
    "falls",
    "teammate_contact_time",
    "teammate_min_distance",
)


def _check(params: dict[str, Any]) -> None:
    if params["organisation"] not in ("singles", "formations"):
        raise ValueError(f"organisation {params['organisation']!r} is not singles or formations")
    if params["controller"] not in CONTROLLERS:
        raise ValueError(f"controller {params['controller']!r} is not one of {CONTROLLERS}")
    if params["organisation"] == "formations" and params["robots"] % 3:
        raise ValueError("formations of the triangle need robots in multiples of 3")
    if params["engine"] not in ("kinematic", "mujoco"):
        raise ValueError(f"engine {params['engine']!r} is not kinematic or mujoco")
    if params["where"] not in ("fence", "area"):
        raise ValueError(f"where {params['where']!r} is not fence or area")
    parse_map(params["map"])
    if not params["periods"] >= 3:
        raise ValueError("periods must be >= 3: one of warm-up, two measured")


@scenario(
    "formation.patrol",
    params={
        "organisation": "formations",
        "robots": 3,
        "controller": "multiplexing",
        "noise": 0.0,
        "obstacles": 6,
        "length": 5.4,
        "timeout": 8.0,
        "engine": "kinematic",
        "where": "fence",
        "map": "example",
        "periods": 4.0,
    },
    metrics=PATROL_METRICS,
    validate=_check,
)
def formation_patrol(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """Issue 25: the same robots as singles or as triangle formations on a fence (FOP
    o = 1) or an area (``where`` = "area": the STP walk of ``map``, a bundled plan or
    ``NAME@x0,y0,x1,y1`` for a crop of it, :func:`crop_map`), in either ``engine``,
    judged on the worst visit interval and on Chapter 9's obstacle detection."""
    _check(params)
    singles = params["organisation"] == "singles"
    units = params["robots"] if singles else params["robots"] // 3
    if params["where"] == "area":
        f = single() if singles else triangle()
        name, box = parse_map(params["map"])
        doc = area_patrol(
            map_name=name,
            area=None if box is None else crop_map(_load_map(name, f), box),
            engine=params["engine"],
            units=units,
            formation=f,
            controller=params["controller"],
            noise=float(params["noise"]),
            seed=seed,
            timeout=float(params["timeout"]),
            laps=float(params["periods"]) - 1.0,
            obstacles=int(params["obstacles"]),
        )
        return area_metrics(doc)
    doc = fence_patrol(
        length=float(params["length"]),
        units=units,
        formation=single() if singles else triangle(),
        controller=params["controller"],
        noise=float(params["noise"]),
        seed=seed,
        timeout=float(params["timeout"]),
        obstacles=int(params["obstacles"]),
        periods=float(params["periods"]),
        engine=params["engine"],
    )
    return patrol_metrics(doc)


def parse_map(text: str) -> tuple[str, tuple[float, float, float, float] | None]:
    """A spec's ``map``: a bundled map's name or a map file, optionally cropped to a box in
    the map's metres, ``NAME@x0,y0,x1,y1`` (:func:`crop_map`); ValueError for a bad box."""
    name, sep, box = text.rpartition("@")
    if not sep:
        return text, None
    try:
        vals = [float(v) for v in box.split(",")]
    except ValueError:
        vals = []
    if (
        len(vals) != 4
        or not all(map(math.isfinite, vals))
        or not (vals[0] < vals[2] and vals[1] < vals[3])
    ):
        raise ValueError(
            f"map {text!r}: the crop after '@' is not x0,y0,x1,y1 (metres, x0 < x1, y0 < y1)"
        )
    x0, y0, x1, y1 = vals
    return name, (x0, y0, x1, y1)


def _load_map(name: str, f: Formation) -> AreaMap:
    """The map ``name`` at the unit's swept width (its tool size)."""
    return load_map(name, unit_footprint(f).swept_width)


def _teammate_metrics(doc: dict[str, Any]) -> dict[str, Any]:
    rows = [u["teammates"] for u in doc["units"]]
    dists = [r["min_distance"] for r in rows if r["min_distance"] is not None]
    return {
        "teammate_contact_time": sum(r["contact_time"] for r in rows),
        "teammate_min_distance": min(dists) if dists else None,
    }


def area_metrics(doc: dict[str, Any]) -> dict[str, Any]:
    """The spec's numbers from an :func:`area_patrol` document (the model: the walk's
    interval)."""
    return patrol_metrics({**doc, "model": {"interval_max": doc["walk"]["interval"]}})


def patrol_metrics(doc: dict[str, Any]) -> dict[str, Any]:
    """The spec's numbers from a :func:`fence_patrol` document."""
    assigned = sum(u["obstacles"]["assigned"] for u in doc["units"])
    undetected = sum(u["obstacles"]["undetected"] or 0 for u in doc["units"])
    errs = [f["mean_abs_error"] for u in doc["units"] for f in u["followers"]]
    after = [u["turns"]["mean_error_after"] for u in doc["units"]]
    after = [a for a in after if a is not None]
    return {
        "interval_max": doc["summary"]["interval_max"],
        "interval_mean": doc["summary"]["interval_mean"],
        "n_unrevisited": doc["summary"]["n_unrevisited"],
        "model_interval_max": doc["model"]["interval_max"],
        "undetected": undetected / assigned if assigned else None,
        "assigned": assigned,
        "collisions": sum(u["obstacles"]["collisions"] for u in doc["units"]),
        "formation_error": float(np.mean([e for e in errs if e is not None])) if errs else None,
        "error_after_turn": float(np.mean(after)) if after else None,
        "falls": sum(
            f.get("falls", 0) for u in doc["units"] for f in [*u["followers"], u["leader"]]
        ),
        **_teammate_metrics(doc),
    }


# ---------------------------------------------------------------------------- area


@functools.lru_cache(maxsize=32)
def calibrate_corner_time(
    formation: Formation, controller: str, speed: float, timeout: float, odometry: str
) -> float:
    """What one 90-degree corner costs the unit (s): its leader walks a 3 m square (four
    corners, in place) for three laps at 0 % noise; (lap time - 12 m / v) / 4, the lap
    time measured as the interval between the leader's passes of a side's midpoint."""
    side = 3.0
    sq = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    walk = np.vstack([np.linspace(a, b, 7)[:-1] for a, b in zip(sq, np.roll(sq, -1, 0))])
    log, frame, length, _ = up.run_walk_unit(
        formation, walk, 0, 3.5, controller, speed, timeout=timeout, odometry=odometry
    )
    lead = frame.to_map(log.true[log.formation.leader : log.formation.leader + 1, :, :2])
    _, times = cover_visits_xy(
        np.array([[side / 2, 0.0]]), log.t, lead, np.zeros(log.t.size, bool), 0.1, 5.0
    )
    lap = float(np.diff(times).mean())
    return (lap - length / speed) / 4.0


def check_speed(speed: float) -> None:
    """A unit's leader walks at ``speed`` (m/s): positive and within the gait's forward
    limit (:class:`~mjpatrol.formation.interface.Limits`, 0.3 m/s), else UserError."""
    top = DEFAULT_LIMITS.v_max
    if not 0.0 < speed <= top:
        raise UserError(
            f"--speed {speed:g} m/s is beyond what the gait can walk (0 < v <= {top:g} m/s)",
            f"give --speed in (0, {top:g}] for --unit formation (default {ur.SPEED:g})",
        )


def _check_video(video: str | None, engine: str) -> None:
    if video and engine != "mujoco":
        raise UserError("--video needs the physics engine", "add --engine mujoco")


def _fence_checks(engine: str, obstacles: int, strategy: str, units: int, controller: str) -> None:
    if strategy != "fop" and units > 1:
        raise UserError(
            f"--strategy {strategy} sends {units} formation units along the whole fence "
            "through each other",
            "use --strategy fop (each unit keeps its segment)",
        )
    if controller not in CONTROLLERS:
        raise UserError(
            f"unknown controller {controller!r}", f"use one of {', '.join(CONTROLLERS)}"
        )


def walk_obstacles(n: int, walk: np.ndarray, starts: Sequence[int], seed: int) -> list[Obstacle]:
    """``n`` seeded obstacles (as :func:`place_obstacles`) on and beside the walk (map
    metres): at a random walk cell at least 2 cells past every unit's start, shifted up to
    0.3 m along the walk and up to 0.45 m across it."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 25, 1]))
    m = len(walk)
    near = {(s + d) % m for s in starts for d in (-1, 0, 1)}
    allowed = [i for i in range(m) if i not in near] or list(range(m))
    out = []
    for i in range(n):
        k = allowed[int(rng.integers(len(allowed)))]
        step = walk[(k + 1) % m] - walk[k]
        u = step / max(float(np.hypot(*step)), 1e-9)
        along, across = float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.45, 0.45))
        x = float(walk[k, 0] + u[0] * along - u[1] * across)
        y = float(walk[k, 1] + u[1] * along + u[0] * across)
        if rng.random() < 0.5:
            out.append(Obstacle(f"o{i}", "cylinder", x, y, (float(rng.uniform(0.04, 0.08)),)))
        else:
            size = (float(rng.uniform(0.04, 0.08)), float(rng.uniform(0.04, 0.08)))
            yaw = float(rng.uniform(0, math.pi))
            out.append(Obstacle(f"o{i}", "box", x, y, size, DEFAULT_HEIGHT, yaw))
    return out


def _area_unit(
    engine: str,
    f: Formation,
    fp: UnitFootprint,
    walk: np.ndarray,
    start: int,
    laps: float,
    controller: str,
    obstacles: list[Obstacle],
    period: float,
    rest: tuple[float, float, int, float, str],
    film: dict[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One unit on the walk: its visits of the walk's cell centres (computed by the
    caller's ``centres``), and its ``units`` row; ``rest``: speed, noise, seed, timeout,
    odometry; ``film``: ``video``/``progress`` (physics only)."""
    speed, noise, seed, timeout, odometry = rest
    log, frame, _, local = _walker(engine)(
        f,
        walk,
        start,
        laps,
        controller,
        speed,
        noise,
        seed,
        timeout,
        odometry,
        obstacles,
        **(film if film and engine == "mujoco" else {}),
    )
    cells = np.unique(walk, axis=0)
    xy = frame.to_map(log.true[:, :, :2])
    p, t = cover_visits_xy(cells, log.t, xy, np.zeros(log.t.size, bool), fp.reach, fp.merge(speed))
    doc = formation_summary(log, engine=engine, seed=seed)
    run = ur.UnitRun(ur.UnitPlan(0, 0.0, 0.0, 0.0, 1), log, local)
    row = {
        "followers": doc["followers"],
        "leader": doc["leader"],
        "obstacles": _judge(run, period),
        "turns": _corner_turns(log, frame),
        "teammates": teammates(log),
    }
    return p, t, row


def area_patrol(
    *,
    map_name: str,
    units: int,
    formation: Formation | None = None,
    controller: str = "multiplexing",
    noise: float = 0.0,
    seed: int = 0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    speed: float = ur.SPEED,
    tool_size: float | None = None,
    coverage: str = "stc",
    laps: float = 3.0,
    area: Any = None,
    engine: str = "kinematic",
    duration: float | None = None,
    warmup: float | None = None,
    obstacles: int = 0,
    video: str | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """One area run of ``units`` formation units sharing the planned walk equidistantly
    (docs/formation-patrol.md, "Area") among ``obstacles`` seeded obstacles on and beside
    the walk (physics: built into the scene); ``area``: an AreaMap instead of ``map_name``;
    ``duration`` (default: warm-up + ``laps`` walk periods over the units) and ``warmup``
    (default: one walk period over the units) in seconds. ``video`` (physics): a
    follow-camera video of unit 0; ``progress``: a bar on stderr."""
    check_speed(speed)
    _check_video(video, engine)
    f = formation if formation is not None else triangle()
    fp = unit_footprint(f)
    tool = fp.swept_width if tool_size is None else tool_size
    check_tool_size(tool, fp)
    amap = area if area is not None else load_map(map_name, tool)
    plan = plan_area(amap, k=units, seed=seed, coverage=coverage)
    walk = amap.cell_center(plan.cycle.cells)
    n = len(walk)
    t90 = calibrate_corner_time(f, controller, speed, timeout, odometry)
    n_cells = len(np.unique(walk, axis=0))
    ps, ts, us, rows = [], [], [], []
    length = float(np.linalg.norm(np.roll(walk, -1, axis=0) - walk, axis=1).sum())
    n_corners = len(ur.corners(walk))
    period = length / speed + n_corners * t90
    if warmup is None:
        warmup = period / units  # the units start equidistant on the walk
    if duration is None:
        duration = warmup + laps * period / units
    if not duration > warmup:
        raise UserError(
            f"--duration {duration:g} s leaves nothing after the warm-up {warmup:g} s",
            "give a longer --duration or a shorter --warmup",
        )
    starts = [(j * n) // units for j in range(units)]
    obs = walk_obstacles(obstacles, walk, starts, seed)
    for j, start in enumerate(starts):
        p, t, row = _area_unit(
            engine,
            f,
            fp,
            walk,
            start,
            duration * speed / length,
            controller,
            obs,
            period,
            (speed, noise, _unit_seed(seed, j), timeout, odometry),
            {"video": video if j == 0 else None, "progress": progress},
        )
        ps.append(p)
        ts.append(t)
        us.append(np.full(p.size, j))
        rows.append({"index": j, **row})
    vlog = VisitLog.from_visits(
        n_cells, np.concatenate(ps), np.concatenate(ts), np.concatenate(us), 0.0, duration
    )
    summ = metrics.summary(vlog, warmup=warmup)
    return {
        "command": "simulate area",
        "unit": "formation",
        "engine": engine,
        "robots": units,
        "members": f.n,
        "formation": f.name,
        "controller": controller,
        "noise": noise,
        "seed": seed,
        "tool_size": tool,
        "duration": duration,
        "warmup": warmup,
        "footprint": {"reach": fp.reach, "swept_width": fp.swept_width},
        "walk": {
            "cells": n,
            "length": length,
            "corners": n_corners,
            "corner_time": t90,
            "period": period,
            "interval": period / units,
        },
        "summary": {k: (_f(v) if isinstance(v, float) else v) for k, v in summ.items()},
        "units": rows,
    }


def _corner_turns(log: Any, frame: Any) -> dict[str, Any]:
    """The leader's corners (heading changes of more than 45 degrees while it stands,
    turning in place) and the followers' mean slot error over the AFTER_TURN s after each."""
    f = log.formation
    th = np.unwrap(log.true[f.leader, :, 2])
    moving = np.hypot(*np.gradient(log.true[f.leader, :, :2], log.dt, axis=0).T) > 0.05
    starts = np.flatnonzero(moving[1:] & ~moving[:-1]) + 1  # sets off after standing
    ends = []
    last = 0
    for k in starts.tolist():
        if abs(th[k] - th[last]) > math.radians(45):
            ends.append(float(log.t[k]))
        last = int(k)
    return {"count": len(ends), "mean_error_after": _error_after(log, ends)}


def _error_after(log: Any, times: Sequence[float]) -> float | None:
    """The followers' mean slot error over the AFTER_TURN s after each of ``times`` (the
    mean over turns and followers), or None without a turn."""
    f = log.formation
    errs = []
    for t0 in times:
        sel = (log.t >= t0) & (log.t <= t0 + AFTER_TURN)
        for s in f.slots:
            e, _ = slot_errors(
                log.true[f.leader], log.true[s.robot], f.slot_in_leader_frame(s.robot)
            )
            errs.append(float(e[sel].mean()))
    return float(np.mean(errs)) if errs else None
