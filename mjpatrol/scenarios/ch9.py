"""Chapter 9.3 experiments as registered scenarios: obstacle courses (Figs. 9.4, 9.6),
formation precision (Figs. 9.7-9.9) and the timeout trade-off (beyond the seed).

- ``formation.ch9_obstacles``: one trial of an obstacle course
  (:mod:`mjpatrol.formation.courses`) with a follower controller. Metrics: the
  undetected fraction of the assigned obstacles (judged from ground truth,
  :mod:`mjpatrol.formation.judging`), detections, collisions (follower-obstacle pairs that
  touched), step-arounds, and the followers' mean formation error over the run.
- ``formation.ch9_precision``: the seed's turn experiment: the leader walks straight for
  20 s, turns in place by ``turn`` degrees and proceeds; the followers' mean absolute
  deviation from their ideal slots over the measurement window after the turn.
- ``formation.ch9_timeout``: both, for one open-loop ``timeout``: the undetected fraction
  on the simulation course (Fig. 9.5) and the precision error after a ``turn``.

Each run draws everything from its seed: the course jitter from one child seed, the
engine's motion noise, camera noise and bus from another. ``engine = "kinematic"`` uses
:func:`mjpatrol.engines.kinematic.formation.run_formation_kinematic`; ``"mujoco"``
:func:`mjpatrol.engines.mujoco.formation.run_formation` (three AIBO-like quadrupeds, head
cameras and the OpenCV tracker) on a scene with the course's obstacles. Both take the
followers' step-around (:class:`mjpatrol.formation.control.avoid.AvoidingController`) through
their ``wrap_follower`` hook and log the ground truth of every IR reading (``ir_hits``).
Collisions: body-disc overlap in kinematics, MuJoCo contacts in physics.

``formation.ch9_obstacles_varied``, ``formation.ch9_precision_varied`` and
``formation.ch9_timeout_varied`` are the same three with one more parameter,
``variation`` (default "real"; "none", "real" or a TOML/JSON file: the quadrupeds'
per-run physical variation, docs/variation.md), drawn from the engine's run seed. They
are separate names because the runner puts every default parameter into a run's id and
seed: a new parameter of the three above would change every stored run of their grids.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjpatrol.core.plugins import is_plugin, load_class
from mjpatrol.core.variation import Draws, parse_variation
from mjpatrol.engines.kinematic.formation import run_formation_kinematic
from mjpatrol.formation.control.avoid import AvoidingController
from mjpatrol.formation.control.combine import SwitchParams
from mjpatrol.formation.control.names import CONTROLLERS
from mjpatrol.formation.courses import (
    assign_to_trajectories,
    footprint,
    ideal_trajectories,
    jittered,
    load_course,
)
from mjpatrol.formation.judging import Detection, judge_detections, kinematic_collisions
from mjpatrol.formation.judging import undetected_fraction as frac
from mjpatrol.formation.metrics import formation_summary
from mjpatrol.formation.route import Route, parse_route
from mjpatrol.formation.shape import triangle
from mjpatrol.runner.registry import get, scenario

SPEED = 0.15  # m/s: the leader's walking speed (formation.course default)

#: Issue 22's diagnostics, in every trial's metrics (:func:`_diagnostics`)
DIAGNOSTICS = ("falls", "fallen_time", "fallen_error", "lost_time", "search_time", "progress")
OBSTACLE_METRICS = (
    "undetected",
    "assigned",
    "detected",
    "collisions",
    "leader_collisions",
    "avoided",
    "mean_abs_error",
    "patch_visible",
    "time_open_loop",
    *DIAGNOSTICS,
    "leader_progress",
    "swerve_max",
    "swerve_planned",
    "avoid_on_robot",
    "avoid_on_robot_fallen",
)
PRECISION_METRICS = (
    "mean_abs_error",
    "err_left",
    "err_right",
    "rms_error",
    "patch_visible",
    "time_open_loop",
    *DIAGNOSTICS,
)


def _check(params: dict[str, Any]) -> None:
    if is_plugin(params["controller"]):  # FILE.py:Class or module:Class (docs/api.md)
        load_class(params["controller"], "controller", methods=("step",))
    elif params["controller"] not in CONTROLLERS:
        raise ValueError(f"controller {params['controller']!r} is not one of {CONTROLLERS}")
    if not 0 <= params["noise"] <= 100:
        raise ValueError(f"noise {params['noise']} is not a percentage")
    if params["engine"] not in ("kinematic", "mujoco"):
        raise ValueError(f"engine {params['engine']!r} is not kinematic or mujoco")
    odometry = params.get("odometry", "commanded")
    if odometry not in ("commanded", "legs", "ideal"):
        raise ValueError(f"odometry {odometry!r} is not commanded, legs or ideal")
    if odometry == "legs" and params["engine"] != "mujoco":
        raise ValueError("odometry 'legs' needs engine 'mujoco' (the kinematic engine has no legs)")
    parse_variation(params.get("variation", "none"))  # a bad file: one UserError line


@dataclass(frozen=True)
class Trial:
    """What the judges need from one engine run (ground truth)."""

    t: np.ndarray  # (N,)
    true: np.ndarray  # (n, N, 3) true poses by robot id
    followers: dict[int, str]  # follower id -> "left" / "right"
    leader: int
    ir_hits: list  # (t, robot id, obstacle index) from the rays' ground truth
    open_loop: np.ndarray  # (n, N) bool: the follower's head was free (communication)
    seen: np.ndarray  # (n, N) bool: patch estimate this frame
    avoided: int
    log: Any
    wrapped: dict[int, Any]  # follower id -> its step-around (AvoidingController)
    draws: Draws | None = None  # the robots' drawn variation (None: nominal)


def _engine_shapes(course):
    """The course's obstacles as the kinematic engine's shapes, carrying their heights
    (the engine's level IR rays pass over a shape lower than the rays)."""
    return tuple(footprint(ob) for ob in course.obstacles)


def _side_names(formation) -> dict[int, str]:
    return {s.robot: ("left" if s.y > 0 else "right") for s in formation.slots}


def _switch_params(timeout: float) -> SwitchParams:
    return SwitchParams(timeout=float(timeout))


@functools.lru_cache(maxsize=2)
def physics_scene(obstacles: tuple):
    """The triangle's MuJoCo scene with ``obstacles`` (every obstacle at its own height),
    built once per process and reused by every run on it: ``run_formation`` resets it,
    and the scene keeps its head camera and patch colour models (``scene.cache``). A run
    on a reused scene is bit-identical to one on a fresh build (tests/test_ch9_specs.py);
    it saves the build and the calibration, ~0.5 s of each physics run."""
    # MuJoCo only when a physics run asks for it: the registry loads without it
    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene

    return build_formation_scene(triangle(), obstacles=obstacles)


def _run(
    course,
    controller: str,
    duration: float,
    noise: float,
    seed: int,
    timeout: float,
    avoid: bool,
    engine: str,
    chest_ir: bool = False,
    video: str | None = None,
    progress: bool = False,
    odometry: str = "commanded",
    variation: str = "none",
) -> Trial:
    """One run of the formation on ``course`` (formation.courses.ObstacleCourse);
    ``odometry``: the robots' own motion estimate (commanded, legs, or the ground-truth
    diagnostic ideal); ``variation``: none, real or a file (drawn from ``seed``)."""
    formation = triangle()
    draws = varied(variation, seed, formation.n)
    sides = _side_names(formation)
    wrapped: dict[int, AvoidingController] = {}

    def wrap(robot: int, ctl):
        if not avoid:
            return ctl
        me = formation.slot_of(robot)
        others = tuple(
            (sl.x, sl.y) for sl in formation.slots if sl.robot != robot and sl.anchor == me.anchor
        )
        w = AvoidingController(
            ctl,
            side_hint=1 if sides[robot] == "left" else -1,
            use_chest=chest_ir,
            teammate_slots=others,
        )
        wrapped[robot] = w
        return w

    talk = "all" if avoid else "anchors"  # who broadcasts: the step-arounds listen
    if engine == "mujoco":
        from mjpatrol.engines.mujoco.formation import run_formation  # MuJoCo on demand

        # a varied run compiles its own scene (its robots carry the draws)
        scene = physics_scene(tuple(course.obstacles)) if draws is None else None
        log = run_formation(
            formation,
            course,
            controller,
            duration,
            noise=noise,
            seed=seed,
            scene=scene,
            switch=_switch_params(timeout),
            wrap_follower=wrap,
            broadcast=talk,
            video=video,
            progress=progress,
            odometry=odometry,
            variation=draws,
        ).log
    else:
        log = run_formation_kinematic(
            formation,
            course,
            controller,
            duration,
            noise=noise,
            seed=seed,
            switch=_switch_params(timeout),
            wrap_follower=wrap,
            broadcast=talk,
            odometry=odometry,
            variation=draws,
        )
    n = formation.n
    # open loop: the head is free for the scan (communication mode, or scanning)
    heads = np.array(
        [
            [m == "communication" or h == "scan" for m, h in zip(log.modes[i], log.heads[i])]
            for i in range(n)
        ]
    )
    return Trial(
        t=log.t,
        true=log.true,
        followers=sides,
        leader=formation.leader,
        ir_hits=list(log.ir_hits),
        open_loop=heads,
        seen=log.seen,
        avoided=sum(w.avoid.avoided for w in wrapped.values()),
        log=log,
        wrapped=wrapped,
        draws=draws,
    )


def varied(variation: str, seed: int, n: int) -> Draws | None:
    """The ``n`` quadrupeds' draws of ``variation`` (none, real or a file) from ``seed``;
    None when nothing a quadruped has varies (the nominal run, bit for bit)."""
    model = parse_variation(variation)
    return None if model.is_none_for("legged") else model.draw(seed, n, kind="legged")


def _slots(formation_log) -> dict[int, tuple[float, float]]:
    f = formation_log.formation
    return {s.robot: tuple(f.slot_in_leader_frame(s.robot)[:2]) for s in f.slots}


def _summary(trial: Trial, engine: str, seed: int) -> dict:
    """The formation metrics exactly as ``mjpatrol simulate formation`` reports them
    (mjpatrol/formation/metrics.py: window from the end of the leader's last turn, or
    from 5 s on a course without a turn, to the end of the run)."""
    return formation_summary(trial.log, engine=engine, seed=seed)


def _common(trial: Trial, doc: dict) -> dict[str, float | None]:
    fol = list(trial.followers)
    n_steps = trial.t.size - 1
    vis = [f["patch_visible"] for f in doc["followers"] if f["patch_visible"] is not None]
    return {
        "patch_visible": float(np.mean(vis)) if vis else None,  # no visual-mode step
        "time_open_loop": float(np.mean([trial.open_loop[r, :n_steps].mean() for r in fol])),
    }


def _mean_error(doc: dict, key: str = "mean_abs_error") -> float | None:
    """Mean of the followers' errors; None (the runner's "no value") if the window is empty.
    A follower that lay fallen through the whole window has no error (it is not in
    formation; its ``fallen_error`` is reported apart): the mean is over the others."""
    errs = [f[key] for f in doc["followers"] if f[key] is not None]
    if key == "mean_abs_error" and any(
        f[key] is None and not f["fallen_time"] for f in doc["followers"]
    ):
        return None
    return float(np.mean(errs)) if errs else None


def _diagnostics(doc: dict) -> dict[str, float | None]:
    """Issue 22's diagnostics of a run: falls and fallen seconds of every robot (leader
    included), the followers' mean error while fallen, mean lost and search seconds and
    mean progress along the leader's course, the leader's progress."""
    fol, lead = doc["followers"], doc["leader"]
    progress = [f["progress"] for f in fol if f["progress"] is not None]
    return {
        "falls": sum(r["falls"] for r in (*fol, lead)),
        "fallen_time": float(sum(r["fallen_time"] for r in (*fol, lead))),
        "fallen_error": _mean_error(doc, "fallen_error"),
        "lost_time": float(np.mean([f["lost_time"] for f in fol])),
        "search_time": float(np.mean([f["search_time"] for f in fol])),
        "progress": float(np.mean(progress)) if progress else None,
    }


def avoid_on_robot(trial: Trial) -> tuple[int, int]:
    """Step-arounds triggered by an IR return off a robot rather than an obstacle (ground
    truth of the triggering reading: issue 22, must be 0), as (by an upright robot, by a
    robot lying fallen). A fallen robot is not scored as in formation, so what it "steps
    around" is counted apart (its rangers look along the floor or at the sky)."""
    dt = trial.log.dt
    fallen = trial.log.fallen
    off_robot = {(round(t / dt), r, ranger) for t, r, ranger, _ in trial.log.ir_on_robot}
    upright = lying = 0
    for robot, w in trial.wrapped.items():
        for t, ranger in w.triggers:
            k = round(t / dt)
            if (k, robot, ranger) in off_robot:
                if fallen is not None and fallen[robot, min(k, fallen.shape[1] - 1)]:
                    lying += 1
                else:
                    upright += 1
    return upright, lying


def _finite_or_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def obstacle_trial(
    course_name: str,
    controller: str,
    noise: float,
    seed: int,
    timeout: float = 8.0,
    avoid: bool = True,
    height: float = 0.0,
    engine: str = "kinematic",
    chest_ir: bool = False,
    video: str | None = None,
    progress: bool = False,
    detail: bool = False,
    odometry: str = "commanded",
    variation: str = "none",
) -> dict[str, Any]:
    """One obstacle-course trial, judged. ``height`` > 0 replaces every obstacle's height.
    ``chest_ir``: the chest ranger looks ahead and counts (for detection and the
    step-around); by default only the head rangers do, as on the seed's robots.
    ``detail``: add the per-robot ``followers`` and ``leader`` rows of the formation
    summary, and with variation its draws under ``variation``, for the course JSON; the
    runner keeps numbers only). ``variation``: none, real or a file (docs/variation.md)."""
    ss = np.random.SeedSequence(seed)
    k_course, k_run = ss.spawn(2)
    course = jittered(
        load_course(course_name),
        np.random.default_rng(k_course),
        height=height if height > 0 else None,
    )
    follow_lag = 0.6 / SPEED  # the followers walk about 0.52 m behind
    legs = (("waypoints", ((course.length, 0.0),)),)
    ecourse = Route(legs, SPEED, obstacles=_engine_shapes(course), name=course.name)
    duration = course.length / SPEED + follow_lag + 2.0
    run_seed = int(np.random.default_rng(k_run).integers(2**31))
    trial = _run(
        ecourse,
        controller,
        duration,
        noise,
        run_seed,
        timeout,
        avoid,
        engine,
        chest_ir,
        video,
        progress,
        odometry,
        variation,
    )

    names = trial.followers
    ideal = ideal_trajectories(trial.true[trial.leader], _slots(trial.log))
    assignment = assign_to_trajectories(course, {names[r]: p for r, p in ideal.items()})
    trajs = {names[r]: (trial.t, trial.true[r, :, :2]) for r in names}
    # Detection is by the sensors the follower uses: the head rangers, which the seed's
    # followers scan with (§9.2.1: the head carries both the camera and the IR), plus
    # the chest ranger with chest_ir (the ERS-7's looks down at the floor just ahead).
    sensors = ("head", "chest") if chest_ir else ("head",)
    events = [
        Detection(float(t), names[r], course.obstacles[i].id, sensor=sensor)
        for t, r, i, sensor in trial.ir_hits
        if r in names and i >= 0 and sensor in sensors
    ]
    outcomes = judge_detections(course.obstacles, assignment, trajs, events)
    if engine == "mujoco":  # physics: MuJoCo contacts between a follower and an obstacle
        hits = {(names[r], course.obstacles[j].id) for r in names for j in trial.log.contacts[r]}
        lead_hits = len(trial.log.contacts[trial.leader])
    else:  # kinematics: robots pass through; the body disc overlapping the footprint
        hits = kinematic_collisions(course.obstacles, trajs)
        lead_hits = len(
            kinematic_collisions(
                course.obstacles, {"leader": (trial.t, trial.true[trial.leader, :, :2])}
            )
        )
    doc = _summary(trial, engine, run_seed)
    on_robot, on_robot_fallen = avoid_on_robot(trial)
    detail_keys = {"followers": doc["followers"], "leader": doc["leader"]} if detail else {}
    if detail and trial.draws is not None:
        detail_keys["variation"] = trial.draws.to_json()
    return {
        **detail_keys,
        "undetected": _finite_or_none(frac(outcomes)),  # None: nothing was assigned
        "assigned": len(outcomes),
        "detected": sum(o.detected for o in outcomes),
        "collisions": len(hits),
        "leader_collisions": lead_hits,
        "avoided": trial.avoided,
        "mean_abs_error": _mean_error(doc),
        **_common(trial, doc),
        **_diagnostics(doc),
        "leader_progress": doc["leader"]["progress"],
        # the leader's largest true distance from its line (every course runs along +x)
        "swerve_max": float(np.abs(trial.true[trial.leader, :, 1]).max()),
        # the largest sideways shift of its line that the leader planned (its own belief)
        "swerve_planned": doc["leader"]["swerve_max"],
        "avoid_on_robot": on_robot,
        "avoid_on_robot_fallen": on_robot_fallen,
    }


#: How long the run goes on after the leader's turn (s): the measurement window of the
#: formation metrics is [end of the turn, end of the run]. The followers need a few
#: seconds to swing round (the outer one walks an arc of about 0.6 m x the turn angle),
#: which is the error the seed measures "once the turn is complete".
PRECISION_WINDOW = 20.0


def precision_trial(
    controller: str,
    turn: float,
    noise: float,
    seed: int,
    timeout: float = 8.0,
    engine: str = "kinematic",
    odometry: str = "commanded",
    variation: str = "none",
) -> dict[str, Any]:
    """The seed's turn experiment: errors on [end of the turn, end of the run];
    ``variation``: none, real or a file (docs/variation.md)."""
    course = parse_route(f"turn:{turn:g}", speed=SPEED)
    turn_time = math.radians(abs(turn)) / course.turn_rate + 1.0
    duration = 20.0 + turn_time + PRECISION_WINDOW
    trial = _run(
        course,
        controller,
        duration,
        noise,
        seed,
        timeout,
        False,
        engine,
        odometry=odometry,
        variation=variation,
    )
    doc = _summary(trial, engine, seed)
    names = trial.followers
    by_side = {names[f["id"]]: f["mean_abs_error"] for f in doc["followers"]}
    return {
        "mean_abs_error": _mean_error(doc),
        "err_left": by_side.get("left"),
        "err_right": by_side.get("right"),
        "rms_error": _mean_error(doc, "rms_error"),
        **_common(trial, doc),
        **_diagnostics(doc),
    }


@scenario(
    "formation.ch9_obstacles",
    params={
        "course": "right",
        "controller": "visual",
        "noise": 20.0,
        "timeout": 8.0,
        "avoid": True,
        "height": 0.0,
        "chest_ir": False,
        "engine": "kinematic",
        "odometry": "commanded",
    },
    metrics=OBSTACLE_METRICS,
    validate=_check,
)
def ch9_obstacles(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """Figs. 9.4 and 9.6: one obstacle-course trial with one follower controller."""
    _check(params)
    return obstacle_trial(
        params["course"],
        params["controller"],
        params["noise"],
        seed,
        params["timeout"],
        params["avoid"],
        params["height"],
        params["engine"],
        params["chest_ir"],
        odometry=params["odometry"],
        variation=params.get("variation", "none"),
    )


@scenario(
    "formation.ch9_precision",
    params={
        "controller": "visual",
        "turn": 0.0,
        "noise": 0.0,
        "timeout": 8.0,
        "engine": "kinematic",
        "odometry": "commanded",
    },
    metrics=PRECISION_METRICS,
    validate=_check,
)
def ch9_precision(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """Figs. 9.7-9.9: formation error after the leader's turn in place."""
    _check(params)
    return precision_trial(
        params["controller"],
        params["turn"],
        params["noise"],
        seed,
        params["timeout"],
        params["engine"],
        params["odometry"],
        params.get("variation", "none"),
    )


@scenario(
    "formation.ch9_timeout",
    params={
        "controller": "multiplexing",
        "timeout": 8.0,
        "noise": 20.0,
        "turn": 30.0,
        "course": "sim_course",
        "engine": "kinematic",
        "odometry": "commanded",
    },
    metrics=(
        "undetected",
        "collisions",
        "mean_abs_error",
        "time_open_loop",
        "falls",
        "fallen_time",
        "progress",
    ),
    validate=_check,
)
def ch9_timeout(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The open-loop timeout against undetected fraction (simulation course) and precision
    error (after a turn), from two child seeds of the run's seed."""
    _check(params)
    s_obs, s_prec = (int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(2))
    obs = obstacle_trial(
        params["course"],
        params["controller"],
        params["noise"],
        s_obs,
        params["timeout"],
        True,
        0.0,
        params["engine"],
        odometry=params["odometry"],
        variation=params.get("variation", "none"),
    )
    prec = precision_trial(
        params["controller"],
        params["turn"],
        params["noise"],
        s_prec,
        params["timeout"],
        params["engine"],
        params["odometry"],
        params.get("variation", "none"),
    )
    return {
        "undetected": obs["undetected"],
        "collisions": obs["collisions"],
        "mean_abs_error": prec["mean_abs_error"],
        "time_open_loop": 0.5 * (obs["time_open_loop"] + prec["time_open_loop"]),
        # a fall in either trial is reported, never silently scored
        "falls": obs["falls"] + prec["falls"],
        "fallen_time": obs["fallen_time"] + prec["fallen_time"],
        "progress": _mean_of(obs["progress"], prec["progress"]),
    }


def _mean_of(*xs: float | None) -> float | None:
    vals = [x for x in xs if x is not None]
    return sum(vals) / len(vals) if vals else None


def _register_varied() -> None:
    """``formation.ch9_*_varied``: each Chapter 9 scenario with the ``variation``
    parameter (default "real"), the same function (see the module docstring)."""
    for name in ("formation.ch9_obstacles", "formation.ch9_precision", "formation.ch9_timeout"):
        base = get(name)
        scenario(
            f"{name}_varied",
            params={**base.params, "variation": "real"},
            metrics=base.metrics,
            validate=_check,
        )(base.fn)


_register_varied()
