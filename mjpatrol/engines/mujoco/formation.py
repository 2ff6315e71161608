"""The formation in MuJoCo physics: AIBO-like quadrupeds walking a course in formation
(Chapter 9; docs/formations.md, "Physics engine").

:func:`run_formation` is the physics twin of
:func:`mjpatrol.engines.kinematic.formation.run_formation_kinematic`: the same controllers
(:func:`mjpatrol.formation.team.build_team`), the same message bus, the same control loop
(:func:`mjpatrol.formation.loop.run_loop`) and :class:`~mjpatrol.formation.log.FormationLog`
out, so the same metric functions judge both. What changes is the world
(:class:`PhysicsWorld`):

- the robots walk on the physics trot (:mod:`mjpatrol.engines.mujoco.robots.aibo.driver`),
  their odometry is their own (dead reckoning of the commanded walk by default, or
  ``odometry=`` legs / the ground-truth diagnostic ideal), the motion noise is the
  world's (:class:`~mjpatrol.locomotion.noise.MotionNoise` on the legs' twist, clipped
  to the gait's envelope);
- each follower's head camera is rendered at the control rate (10 Hz by default) by one
  reused renderer in sensor quality, on the steps where its controller reads the patch
  (``uses_camera``: not in communication mode), and the OpenCV patch tracker of
  :mod:`mjpatrol.vision` turns the frame into a :class:`~mjpatrol.vision.estimate.
  PatchEstimate` (range and bearing of its anchor's patch);
- IR ranges are MuJoCo rangefinders (floor returns rejected from the head pose) and the
  chest ranger, a ray cast level along the torso; they see obstacles and robots alike;
- a robot that falls (``DriverGroup.fallen``: :func:`~mjpatrol.locomotion.falls.is_fallen`
  on its true torso) is logged fallen at every step it lies, for the metrics (never for
  control).

Each control step at t = k·dt: deliver the bus messages due, sense (frames, IR, head
encoders, odometry), step every controller on its Observation, hand the commands to the
gaits and heads, then advance physics by dt (the gait ticks every 10 ms inside). Ground
truth (torso poses) is logged for the metrics only.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from tqdm import tqdm

from mjpatrol.core.bus import Bus, Message
from mjpatrol.core.errors import SimulationError, UserError
from mjpatrol.core.geometry import Pose, wrap
from mjpatrol.core.variation import Draws
from mjpatrol.engines.mujoco.eyes import FollowerEyes
from mjpatrol.engines.mujoco.obstacles import IR_GEOMGROUP, ray_obstacle
from mjpatrol.engines.mujoco.progress import Progress, video_cost_note
from mjpatrol.engines.mujoco.robots.aibo.camera import SENSOR_SIZE
from mjpatrol.engines.mujoco.robots.aibo.driver import AiboDriver, DriverGroup, LocomotionConfig
from mjpatrol.engines.mujoco.robots.aibo.entity import AiboHandles
from mjpatrol.engines.mujoco.robots.aibo.ir import ChestRanger
from mjpatrol.engines.mujoco.robots.aibo.variation import vary_formation_scene
from mjpatrol.engines.mujoco.scenes.formation import FormationScene, build_formation_scene
from mjpatrol.engines.mujoco.video import FormationVideo
from mjpatrol.formation.interface import DEFAULT_LIMITS, Limits, Observation, head_return
from mjpatrol.formation.late_start import late_start
from mjpatrol.formation.log import FormationLog, GroundTruth, LogRecorder
from mjpatrol.formation.loop import Actuation, Stepped, drained, loop_steps
from mjpatrol.formation.route import Route
from mjpatrol.formation.shape import Formation
from mjpatrol.formation.team import build_team
from mjpatrol.locomotion.noise import DEFAULT_CORRELATION_TIME

INF = math.inf
TIMING_PARTS = ("physics", "gait", "render", "vision", "control")


@dataclass
class Timing:
    """Wall-clock seconds spent per part of the loop (``mjpatrol bench formation``)."""

    physics: float = 0.0  # mj_step
    gait: float = 0.0  # gait, odometry, head servo ticks (aibo_control.DriverGroup.tick)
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
    """What :func:`run_formation` returns: the log, and the scene, drivers and timing of
    the run, the video's path (when one was asked for) and every head frame's detected
    blob, (t, follower, blob or None)."""

    log: FormationLog
    scene: FormationScene
    drivers: list[AiboDriver]
    timing: Timing
    video: str | None = None
    blobs: list[tuple[float, int, Any]] = field(default_factory=list)


class PhysicsWorld:
    """The physics engine's side of :func:`~mjpatrol.formation.loop.run_loop`: the scene's
    robots, their drivers (gait, odometry, head servos), the followers' eyes and the IR
    rangefinders; ground truth of IR returns and contacts goes to ``truth``."""

    def __init__(
        self,
        scene: FormationScene,
        drivers: list[AiboDriver],
        eyes: FollowerEyes,
        ir_rng: np.random.Generator,
        dt: float,
        gait_ticks: tuple[int, int],
        truth: GroundTruth,
        timing: Timing,
    ) -> None:
        self.scene, self.drivers, self.eyes = scene, drivers, eyes
        self.group = DriverGroup(scene.physics, drivers)
        self.ir_rng, self.dt, self.truth, self.timing = ir_rng, dt, truth, timing
        self.ticks, self.substeps = gait_ticks  # gait ticks per step, mj_steps per tick
        self.cameras = sorted(eyes.sensors)
        self.ob_geoms = {int(g): i for i, g in enumerate(scene.obstacle_geoms)}
        self.prev_yaw = [drv.odometry.pose[2] for drv in drivers]  # for the yaw rate
        m = scene.model
        # which robot each geom belongs to (ground truth: what an IR ray came off)
        self.geom_robot: dict[int, int] = {}
        for g in range(m.ngeom):
            r = self._robot_of_body(int(m.geom_bodyid[g]))
            if r is not None:
                self.geom_robot[g] = r
        self.chest = [
            ChestRanger(scene.physics, h, {g for g, r in self.geom_robot.items() if r == i})
            for i, h in enumerate(scene.handles)
        ]
        self._geomid = np.zeros(1, dtype=np.int32)

    def poses(self) -> tuple[list[Pose], list[Pose]]:
        physics = self.scene.physics
        true = [h.pose2d(physics) for h in self.scene.handles]
        self.truth.lying(self.group.fallen())
        odom = []
        for drv in self.drivers:
            x, y, th = drv.odometry.pose.tolist()
            odom.append((x, y, th))
        return true, odom

    def sense(
        self,
        k: int,
        t: float,
        messages: Sequence[tuple[Message, ...]],
        cameras: Sequence[int],
        looks: Sequence[int] = (),
    ) -> list[Observation]:
        # timed by the eyes (render, vision); range from the accelerometers' tilt
        eyes = self.eyes
        patches = eyes.look(t, cameras, [drv.attitude for drv in self.drivers])
        start = time.perf_counter()
        ir = [self._ir(t, i, h) for i, h in enumerate(self.scene.handles)]
        self.timing.control += time.perf_counter() - start
        # a look at the IR spot where a head ranger has a return (rendering leaves the
        # physics as it is, so the IR read first is this step's)
        eyes.glance([i for i in looks if head_return(ir[i])])
        start = time.perf_counter()
        d = self.scene.data
        observations = []
        for i, (h, drv) in enumerate(zip(self.scene.handles, self.drivers, strict=True)):
            pose = drv.odometry.pose
            v = drv.odometry.forward_speed
            turned = wrap(pose[2] - self.prev_yaw[i])
            twist = (v if math.isfinite(v) else 0.0, turned / self.dt if k else 0.0)
            self.prev_yaw[i] = pose[2]
            ranges = ir[i]
            observations.append(
                Observation(
                    t,
                    (float(pose[0]), float(pose[1]), float(pose[2])),
                    twist,
                    patches.get(i),
                    messages[i],
                    ranges,
                    float(d.qpos[h.head_qpos[1]]),
                    eyes.spot(i, ranges),
                )
            )
        self.timing.control += time.perf_counter() - start
        return observations

    def actuate(self, commands: Sequence[Actuation]) -> None:
        for i, (drv, (v, w, cmd)) in enumerate(zip(self.drivers, commands, strict=True)):
            drv.command(v, w)
            tilt = self.eyes.tilt(i)
            if cmd.head == "gaze":  # hold the bearing while the body turns between frames
                drv.head.gaze(float(drv.odometry.pose[2]) + cmd.pan, tilt)
            else:
                drv.head.look(cmd.pan, tilt)

    def advance(self, k: int, t: float) -> None:
        timing, clock = self.timing, time.perf_counter
        for _ in range(self.ticks):
            t0 = clock()
            self.group.tick()
            t1 = clock()
            self.group.step_physics(self.substeps)
            timing.gait += t1 - t0
            timing.physics += clock() - t1
        d = self.scene.data
        if not np.isfinite(d.qacc).all():
            raise SimulationError(f"physics diverged at t={d.time:.3f} s")
        self._contacts()

    def _ir(self, t: float, robot: int, h: AiboHandles) -> tuple[float, float, float]:
        """(near, far, chest) ranges: the head rangers of the model and the chest ranger
        (:class:`~mjpatrol.engines.mujoco.robots.aibo.ir.ChestRanger`), NaN -> inf. What
        a valid return came off (an obstacle, a robot) is ground truth for the log
        (``obstacle_seen``, ``ir_hits``, ``ir_on_robot``), never for control."""
        physics = self.scene.physics
        tilt = self.drivers[robot].attitude  # its accelerometer's roll/pitch (floor test)
        near = h.ir(physics, "ir_near", self.ir_rng, attitude=tilt)
        far = h.ir(physics, "ir_far", self.ir_rng, attitude=tilt)
        chest, chest_geom = self.chest[robot].read(physics, self.ir_rng, attitude=tilt)
        head_ob = False
        for ranger, (name, rng) in enumerate((("ir_near", near), ("ir_far", far))):
            if math.isfinite(rng):
                g = self._ray_geom(h, name)
                if g in self.ob_geoms:
                    head_ob = True
                elif g in self.geom_robot:
                    self.truth.saw_robot(t, robot, ranger, self.geom_robot[g])
        if head_ob:
            who = self._ir_truth(h)
            if who is not None:
                self.truth.saw(t, robot, who, "head")
        if math.isfinite(chest):
            if chest_geom in self.ob_geoms:
                self.truth.saw(t, robot, self.ob_geoms[chest_geom], "chest")
            elif chest_geom in self.geom_robot:
                self.truth.saw_robot(t, robot, 2, self.geom_robot[chest_geom])
        return (
            near if math.isfinite(near) else INF,
            far if math.isfinite(far) else INF,
            chest if math.isfinite(chest) else INF,
        )

    def _ray_geom(self, h: AiboHandles, sensor: str) -> int:
        """The geom a head ranger's ray meets first (floor, obstacles, robots), or -1."""
        d = self.scene.data
        site = h.ir_site[sensor]
        vec = d.site_xmat[site].reshape(3, 3)[:, 2].copy()
        dist = mujoco.mj_ray(
            self.scene.model,
            d,
            d.site_xpos[site].copy(),
            vec,
            IR_GEOMGROUP,
            1,
            h.head_body,
            self._geomid,
        )
        return int(self._geomid[0]) if dist >= 0 else -1

    def _ir_truth(self, h: AiboHandles) -> int | None:
        """Index of the obstacle the far ranger's ray meets first, cast against everything
        an IR ray can hit (floor, obstacles, other robots' collision geoms), or None:
        ground truth for judging detections (an obstacle behind a robot or the floor is
        not seen)."""
        d = self.scene.data
        site = h.ir_site["ir_far"]
        vec = d.site_xmat[site].reshape(3, 3)[:, 2].copy()
        _, who = ray_obstacle(
            self.scene.model,
            d,
            d.site_xpos[site].copy(),
            vec,
            exclude_body=h.head_body,
            obstacle_of={g: str(j) for g, j in self.ob_geoms.items()},
        )
        return None if who is None else int(who)

    def _contacts(self) -> None:
        """Record which robot touches which obstacle (ground truth for the log)."""
        if not self.ob_geoms:
            return
        m, d = self.scene.model, self.scene.data
        roots = {h.torso_body: i for i, h in enumerate(self.scene.handles)}
        for c in d.contact[: d.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in self.ob_geoms:
                    robot = roots.get(int(m.body_rootid[m.geom_bodyid[b]]))
                    if robot is None:  # attached robots: the torso is below the world root
                        robot = self._robot_of_body(int(m.geom_bodyid[b]))
                    if robot is not None:
                        self.truth.touched(robot, self.ob_geoms[a])

    def _robot_of_body(self, body: int) -> int | None:
        m = self.scene.model
        torsos = {h.torso_body: i for i, h in enumerate(self.scene.handles)}
        while body > 0:
            if body in torsos:
                return torsos[body]
            body = int(m.body_parentid[body])
        return None


def _progress(steps: int, label: str, video, fps: int, dt: float, quality: str) -> Progress:
    """The run's progress on stderr (a bar on a terminal, else a line per 10 %), and with a
    video the one-line note of its cost first (a frame every ``every`` control steps)."""
    if video:
        every = max(1, round(1 / (fps * dt)))
        note = video_cost_note(math.ceil(steps / every), 1 / (every * dt), quality)
        print(note, file=sys.stderr, flush=True)
    return Progress(steps, label, "steps", video=bool(video))


class _StepHooks:
    """What runs after each control step besides the loop: the video's frame (its time
    apart, in ``timing.video``), the caller's ``on_step(k, t)``, the progress bar."""

    def __init__(
        self,
        monitor: FormationVideo | None,
        bar: tqdm | None,
        on_step: Callable[[int, float], None] | None,
        eyes: FollowerEyes,
        timing: Timing,
    ) -> None:
        self.monitor, self.bar, self.on_step = monitor, bar, on_step
        self.eyes, self.timing = eyes, timing

    def __call__(self, k: int, t: float) -> None:
        if self.monitor is not None:
            t0 = time.perf_counter()
            self.monitor.capture(self.eyes)
            self.timing.video += time.perf_counter() - t0
        if self.on_step is not None:
            self.on_step(k, t)
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> str | None:
        """Close the bar and write the video; its path, or None without one."""
        if self.bar is not None:
            self.bar.close()
        if self.monitor is None:
            return None
        t0 = time.perf_counter()
        path = self.monitor.close()
        self.timing.video += time.perf_counter() - t0
        return path


def gait_ticks(dt: float, cfg: LocomotionConfig, timestep: float) -> tuple[int, int]:
    """(gait ticks per control step, physics steps per gait tick) of a control step
    ``dt``; a UserError unless both are whole numbers."""
    if not (math.isfinite(dt) and dt > 0):
        raise UserError(f"control step {dt!r} s", "give a positive dt")
    ticks = dt / cfg.control_dt
    substeps = cfg.control_dt / timestep
    if abs(ticks - round(ticks)) > 1e-6 or abs(substeps - round(substeps)) > 1e-6:
        raise UserError(
            f"control step {dt} s is not a whole number of {cfg.control_dt} s gait ticks",
            "use a multiple of the gait tick, e.g. 0.1",
        )
    return int(round(ticks)), int(round(substeps))


def formation_steps(
    formation: Formation,
    route: Route,
    controller: str,
    duration: float,
    noise: float = 0.0,
    seed: int = 0,
    dt: float = 0.1,
    latency: float = 0.05,
    drop: float = 0.0,
    broadcast_period: float = 0.5,
    limits: Limits = DEFAULT_LIMITS,
    correlation_time: float = DEFAULT_CORRELATION_TIME,
    camera_size: tuple[int, int] = SENSOR_SIZE,
    scene: FormationScene | None = None,
    locomotion: LocomotionConfig | None = None,
    odometry: str | None = None,
    video: str | None = None,
    video_quality: str = "fast",
    video_fps: int = 10,
    progress: bool = False,
    on_step: Callable[[int, float], None] | None = None,
    wrap_follower: Callable[[int, Any], Any] | None = None,
    variation: Draws | None = None,
    **params: Any,
) -> Stepped[PhysicsRun]:
    """Run ``formation`` on ``route`` in physics for ``duration`` s with ``controller``.
    A generator of the control steps' ticks (:func:`~mjpatrol.formation.loop.loop_steps`);
    :func:`run_formation` runs it through and returns the run.

    Arguments as :func:`~mjpatrol.engines.kinematic.formation.run_formation_kinematic`
    (``noise`` in percent, ``params`` to the controllers), plus ``camera_size`` (head
    frames, width × height), ``scene`` (a prebuilt
    :class:`~mjpatrol.engines.mujoco.scenes.formation.FormationScene`, reset here),
    ``locomotion`` (a :class:`~mjpatrol.engines.mujoco.robots.aibo.driver.LocomotionConfig`;
    its noise level is replaced by ``noise``), ``odometry`` (when given, replaces its
    ``odometry_source``: "commanded", "legs" or the ground-truth diagnostic "ideal"),
    ``video`` (.mp4: follow camera with the
    followers' head views and their detected blobs; ``video_quality`` "fast" or "nice"
    with shadows, ~8× the cost), ``on_step(k, t)`` after each control step,
    ``wrap_follower(robot, controller)`` as in the kinematic engine. Returns a
    :class:`PhysicsRun`; its log's ``ir_hits`` are every valid head IR reading whose ray,
    cast against floor, obstacles and robots, first meets an obstacle. ``variation``:
    the robots' drawn physical variation (``kind="legged"`` :class:`~mjpatrol.core.
    variation.Draws`; docs/variation.md): a scene of its own (``scene`` is not used),
    each robot switched on after its start delay, the drawn latency and jitter added to
    ``latency``; None or "none": the nominal robots.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"duration {duration!r} s", "give a positive duration")
    vary = variation if variation is not None and variation.model != "none" else None
    own_scene = scene is None or vary is not None
    if own_scene:
        scene = build_formation_scene(formation, obstacles=route.obstacles)
    if vary is not None:
        scene = vary_formation_scene(scene, vary)
    scene.reset()
    cfg = dataclasses.replace(
        locomotion or LocomotionConfig(),
        noise_level=float(noise),
        noise_correlation_time=correlation_time,
    )
    if odometry is not None:
        cfg = dataclasses.replace(cfg, odometry_source=odometry)
    ticks = gait_ticks(dt, cfg, scene.model.opt.timestep)
    # one seed for the robots (legs, gyros, noise), one for the bus, one for the IR
    kids = np.random.SeedSequence(seed).spawn(3)
    drivers = scene.drivers(cfg, int(np.random.default_rng(kids[0]).integers(2**31)))
    bus_seed = int(np.random.default_rng(kids[1]).integers(2**31))
    bus_latency = latency if vary is None else vary.added_latency(latency)
    bus = Bus(formation.n, latency=bus_latency, seed=bus_seed, drop=drop)
    team = build_team(
        formation,
        route,
        controller,
        bus,
        broadcast_period,
        wrap_follower=wrap_follower,
        limits=limits,
        **params,
    )
    if vary is not None:
        team = late_start(team, vary.values("start_delay").tolist())
    timing = Timing()
    anchor = {s.robot: s.anchor for s in formation.slots}
    eyes = FollowerEyes(scene, anchor, camera_size, timing)
    steps = int(round(duration / dt))
    log = LogRecorder(formation.n, steps)
    world = PhysicsWorld(
        scene, drivers, eyes, np.random.default_rng(kids[2]), dt, ticks, log.truth, timing
    )
    hooks = _StepHooks(
        FormationVideo(scene, video, quality=video_quality, fps=video_fps, control_hz=1 / dt)
        if video
        else None,
        _progress(steps, f"formation {controller} (physics)", video, video_fps, dt, video_quality)
        if progress
        else None,
        on_step,
        eyes,
        timing,
    )
    wall0, cpu0 = time.perf_counter(), time.process_time()
    yield from loop_steps(world, team, bus, limits, steps, dt, log, timing, hooks)
    timing.wall = time.perf_counter() - wall0 - timing.video
    timing.cpu = time.process_time() - cpu0 - timing.video  # (video: wall, ~CPU here)
    timing.sim = steps * dt
    timing.frames = eyes.frames
    out_video = hooks.close()
    eyes.close()
    if own_scene:  # a caller's scene keeps its camera and colour models for its next run
        scene.close()
    return PhysicsRun(
        log.finish(formation, route, controller, dt, team, bus),
        scene,
        drivers,
        timing,
        out_video,
        eyes.blob_log,
    )


run_formation = drained(formation_steps, "run_formation")
