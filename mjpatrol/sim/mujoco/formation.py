"""The formation in MuJoCo physics: AIBO-like quadrupeds walking a course in formation
(Chapter 9; docs/formations.md, "Physics engine").

:func:`run_formation` is the physics twin of
:func:`mjpatrol.sim.formation_kinematic.run_formation_kinematic`: the same controllers
(:func:`mjpatrol.formation.team.build_team`), the same message bus, the same
:class:`~mjpatrol.sim.formation_kinematic.FormationLog` out, so the same metric functions
judge both. What changes is the world:

- the robots walk on the physics trot (:mod:`mjpatrol.sim.mujoco.robots.aibo_control`),
  their odometry is their own (legs + gyro), the motion noise is the world's
  (:class:`~mjpatrol.locomotion.noise.MotionNoise` on the legs);
- each follower's head camera is rendered at the control rate (10 Hz by default) by one
  reused renderer in sensor quality, on the steps where its controller reads the patch
  (``uses_camera``: not in communication mode), and the OpenCV patch tracker of
  :mod:`mjpatrol.vision` turns the frame into a :class:`~mjpatrol.vision.estimate.
  PatchEstimate` (range and bearing of its anchor's patch);
- IR ranges are MuJoCo rangefinders (floor returns rejected from the head pose).

Each control step at t = k·dt: deliver the bus messages due, sense (frames, IR, head
encoders, odometry), step every controller on its Observation, hand the commands to the
gaits and heads, then advance physics by dt (the gait ticks every 10 ms inside). Ground
truth (torso poses) is logged for the metrics only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...formation.course import Course
from ...formation.interface import DEFAULT_LIMITS, Limits, Observation
from ...formation.shape import Formation
from ...formation.team import build_team
from ...locomotion.noise import DEFAULT_CORRELATION_TIME
from .robots.aibo_camera import SENSOR_SIZE

INF = math.inf
TIMING_PARTS = ("physics", "gait", "render", "vision", "control")


@dataclass
class Timing:
    """Wall-clock seconds spent per part of the loop (``mjpatrol bench formation``)."""

    physics: float = 0.0  # mj_step
    gait: float = 0.0  # gait, odometry, head servo ticks (aibo_control.Team.tick)
    render: float = 0.0  # head-camera frames
    vision: float = 0.0  # detector + range/bearing + filter
    control: float = 0.0  # observations, formation controllers, bus, commands, logging
    video: float = 0.0  # the --video follow camera and picture-in-picture (not a part)
    frames: int = 0  # head-camera frames rendered
    wall: float = 0.0  # the whole loop (scene building and colour calibration excluded)
    cpu: float = 0.0  # CPU seconds of this process over the loop (renderer threads too)
    sim: float = 0.0  # simulated seconds

    def shares(self) -> dict[str, float]:
        """Fraction of the loop's wall time (video excluded) per part."""
        total = sum(getattr(self, k) for k in TIMING_PARTS)
        return {k: getattr(self, k) / total if total > 0 else 0.0 for k in TIMING_PARTS}


@dataclass
class PhysicsRun:
    """What :func:`run_formation` returns besides the log: the scene, drivers and timing."""

    log: object  # FormationLog
    scene: object  # FormationScene
    drivers: list
    timing: Timing
    video: str | None = None
    extras: dict = field(default_factory=dict)


def run_formation(formation: Formation, course: Course, controller: str, duration: float,
                  noise: float = 0.0, seed: int = 0, dt: float = 0.1, latency: float = 0.05,
                  drop: float = 0.0, broadcast_period: float = 0.5,
                  limits: Limits = DEFAULT_LIMITS,
                  correlation_time: float = DEFAULT_CORRELATION_TIME,
                  camera_size: tuple[int, int] = SENSOR_SIZE, scene=None, locomotion=None,
                  video: str | None = None, video_quality: str = "fast",
                  progress: bool = False,
                  on_step: Callable | None = None, details: bool = False,
                  wrap_follower: Callable | None = None, **params):
    """Run ``formation`` on ``course`` in physics for ``duration`` s with ``controller``.

    Arguments as :func:`~mjpatrol.sim.formation_kinematic.run_formation_kinematic`
    (``noise`` in percent, ``params`` to the controllers), plus ``camera_size`` (head
    frames, width × height), ``scene`` (a prebuilt
    :class:`~mjpatrol.sim.mujoco.scenes.formation.FormationScene`, reset here),
    ``locomotion`` (a :class:`~mjpatrol.sim.mujoco.robots.aibo_control.LocomotionConfig`;
    its noise level is replaced by ``noise``), ``video`` (.mp4: follow camera with the
    followers' head views and their detected blobs; ``video_quality`` "fast" or "nice"
    with shadows, ~8× the cost), ``on_step(k, t)`` after each control
    step, ``wrap_follower(robot, controller)`` as in the kinematic engine. Returns the
    FormationLog (its ``ir_hits``: every valid head IR reading whose ray, cast against
    floor, obstacles and robots, first meets an obstacle), or a :class:`PhysicsRun` when
    ``details``.
    """
    import dataclasses

    from ...errors import UserError
    from ...fence.bus import Bus
    from ..formation_kinematic import FormationLog
    from .robots.aibo_control import LocomotionConfig, Team
    from .scenes.formation import build_formation_scene
    from .vision import FollowerEyes

    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"duration {duration!r} s", "give a positive duration")
    if not (math.isfinite(dt) and dt > 0):
        raise UserError(f"control step {dt!r} s", "give a positive dt")
    n = formation.n
    own_scene = scene is None
    if own_scene:
        scene = build_formation_scene(formation, obstacles=course.obstacles)
    scene.reset()
    cfg = dataclasses.replace(locomotion or LocomotionConfig(), noise_level=float(noise),
                              noise_correlation_time=correlation_time)
    m, d = scene.model, scene.data
    ticks = dt / cfg.control_dt
    nsub = cfg.control_dt / m.opt.timestep
    if abs(ticks - round(ticks)) > 1e-6 or abs(nsub - round(nsub)) > 1e-6:
        raise UserError(f"control step {dt} s is not a whole number of {cfg.control_dt} s "
                        "gait ticks", "use a multiple of the gait tick, e.g. 0.1")
    ticks, nsub = int(round(ticks)), int(round(nsub))

    ss = np.random.SeedSequence(seed)
    kids = ss.spawn(3)
    robot_seed = int(np.random.default_rng(kids[0]).integers(2**31))
    drivers = scene.drivers(cfg, robot_seed)
    team_drv = Team(scene.physics, drivers)
    bus_seed = int(np.random.default_rng(kids[1]).integers(2**31))
    bus = Bus(n, latency=latency, seed=bus_seed, drop=drop)
    team = build_team(formation, course, controller, bus, broadcast_period,
                      wrap_follower=wrap_follower, limits=limits, **params)
    ir_rng = np.random.default_rng(kids[2])
    anchor = {s.robot: s.anchor for s in formation.slots}
    timing = Timing()
    eyes = FollowerEyes(scene, anchor, camera_size, timing)
    monitor = _video_monitor(scene, video, video_quality) if video else None

    steps = int(round(duration / dt))
    N = steps + 1
    T = np.empty(N)
    TRUE = np.empty((n, N, 3))
    ODO = np.empty((n, N, 3))
    CMD = np.zeros((n, N, 2))
    SEEN = np.zeros((n, N), dtype=bool)
    modes = [[None] * N for _ in range(n)]
    heads = [[None] * N for _ in range(n)]
    seen_ob = [set() for _ in range(n)]
    touched = [set() for _ in range(n)]
    ir_hits: list = []  # (t, robot, obstacle index, "head"): ground truth for judging
    inbox: list[list] = [[] for _ in range(n)]
    prev_odo = [drv.odometry.pose.copy() for drv in drivers]
    ob_geoms = {int(g): i for i, g in enumerate(scene.obstacle_geoms)}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"formation {controller} (physics)", unit="step",
                   leave=False)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(N):
        t0 = time.perf_counter()
        t = k * dt
        T[k] = t
        while bus.next_time() <= t + 1e-9:
            _, rid, msg = bus.pop()
            inbox[rid].append(msg)
        for i, (h, drv) in enumerate(zip(scene.handles, drivers, strict=True)):
            TRUE[i, k] = h.pose2d(scene.physics)
            ODO[i, k] = drv.odometry.pose
        timing.control += time.perf_counter() - t0
        if k == steps:
            break
        # a frame only for followers whose controller reads it this step (uses_camera)
        patches = eyes.look(t, [i for i in eyes.sensors
                                if getattr(team[i], "uses_camera", True)])
        t0 = time.perf_counter()
        for i, (h, drv) in enumerate(zip(scene.handles, drivers, strict=True)):
            pose = drv.odometry.pose
            dth = (pose[2] - prev_odo[i][2] + math.pi) % (2 * math.pi) - math.pi
            v = drv.odometry.forward_speed
            twist = (v if math.isfinite(v) else 0.0, dth / dt if k else 0.0)
            prev_odo[i] = pose.copy()
            ir = _ir(scene, h, ir_rng, ob_geoms, seen_ob[i], ir_hits, t, i)
            pan = float(d.qpos[h.head_qpos[1]])
            patch = patches.get(i)
            if patch is not None:
                SEEN[i, k] = True
            obs = Observation(t, (float(pose[0]), float(pose[1]), float(pose[2])), twist,
                              patch, tuple(inbox[i]), ir, pan)
            inbox[i].clear()
            cmd = team[i].step(t, obs)
            modes[i][k] = cmd.mode
            heads[i][k] = cmd.head
            vc, wc = limits.clip(cmd.v, cmd.omega)
            CMD[i, k] = (vc, wc)
            drv.command(vc, wc)
            if cmd.head == "gaze":  # hold the bearing while the body turns between frames
                drv.head.gaze(float(pose[2]) + cmd.pan, eyes.tilt(i))
            else:
                drv.head.look(cmd.pan, eyes.tilt(i))
        timing.control += time.perf_counter() - t0
        for _ in range(ticks):
            t0 = time.perf_counter()
            team_drv.tick()
            t1 = time.perf_counter()
            team_drv.step_physics(nsub)
            timing.gait += t1 - t0
            timing.physics += time.perf_counter() - t1
        if not np.isfinite(d.qacc).all():
            from ...errors import SimulationError

            raise SimulationError(f"physics diverged at t={d.time:.3f} s")
        _contacts(scene, ob_geoms, touched)
        if monitor is not None:
            t0 = time.perf_counter()
            monitor.capture(eyes)
            timing.video += time.perf_counter() - t0
        if on_step is not None:
            on_step(k, t)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    timing.wall = time.perf_counter() - wall0 - timing.video
    timing.cpu = time.process_time() - cpu0 - timing.video  # (video: wall, ~CPU here)
    timing.sim = steps * dt
    timing.frames = eyes.frames
    out_video = None
    if monitor is not None:
        t0 = time.perf_counter()
        out_video = monitor.close()
        timing.video += time.perf_counter() - t0
    eyes.close()
    if own_scene:  # a caller's scene keeps its camera and colour models for its next run
        scene.close()
    leader = team[formation.leader]
    log = FormationLog(formation, course, controller, dt, T, TRUE, ODO, CMD, modes, heads,
                       SEEN, team, list(leader.leg_ends), seen_ob, touched,
                       (bus.sent, bus.dropped), ir_hits)
    if details:
        return PhysicsRun(log, scene, drivers, timing, out_video,
                          {"blobs": eyes.blob_log})
    return log


def _ir(scene, h, rng, ob_geoms: dict[int, int], seen: set, hits: list, t: float,
        robot: int) -> tuple[float, float, float]:
    """(near, far, chest) ranges: the head rangers of the model (NaN -> inf), no chest IR
    (the model has none: inf). Which obstacle a valid return came from is ground truth
    for the log (``obstacle_seen``, ``ir_hits``), never for control."""
    near = h.ir(scene.physics, "ir_near", rng)
    far = h.ir(scene.physics, "ir_far", rng)
    if ob_geoms and (math.isfinite(near) or math.isfinite(far)):
        who = _ir_truth(scene, h, ob_geoms)
        if who is not None:
            seen.add(who)
            hits.append((t, robot, who, "head"))
    return (near if math.isfinite(near) else INF, far if math.isfinite(far) else INF, INF)


def _ir_truth(scene, h, ob_geoms: dict[int, int]) -> int | None:
    """Index of the obstacle the far ranger's ray meets first, cast against everything an
    IR ray can hit (floor, obstacles, other robots' collision geoms), or None: ground
    truth for judging detections (an obstacle behind a robot or the floor is not seen)."""
    from .scenes.obstacles import ray_obstacle

    d = scene.data
    site = h.ir_site["ir_far"]
    vec = d.site_xmat[site].reshape(3, 3)[:, 2].copy()
    _, who = ray_obstacle(scene.model, d, d.site_xpos[site].copy(), vec,
                          exclude_body=h.head_body,
                          obstacle_of={g: str(j) for g, j in ob_geoms.items()})
    return None if who is None else int(who)


def _contacts(scene, ob_geoms: dict[int, int], touched: list[set]) -> None:
    """Record which robot touches which obstacle (ground truth for the log)."""
    if not ob_geoms:
        return
    m, d = scene.model, scene.data
    roots = {h.torso_body: i for i, h in enumerate(scene.handles)}
    for c in d.contact[:d.ncon]:
        for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
            if a in ob_geoms:
                robot = roots.get(int(m.body_rootid[m.geom_bodyid[b]]))
                if robot is None:  # attached robots: the torso is below the world root
                    robot = _robot_of_body(scene, int(m.geom_bodyid[b]))
                if robot is not None:
                    touched[robot].add(ob_geoms[a])


def _robot_of_body(scene, body: int) -> int | None:
    m = scene.model
    torsos = {h.torso_body: i for i, h in enumerate(scene.handles)}
    while body > 0:
        if body in torsos:
            return torsos[body]
        body = int(m.body_parentid[body])
    return None


def _video_monitor(scene, path: str, quality: str):
    from .formation_video import FormationVideo

    return FormationVideo(scene, path, quality=quality)
