"""MuJoCo engines: the same plans as the kinematic engines in, a VisitLog out.

- :func:`run_fence` drives the per-robot fence machines of :mod:`mjpatrol.fence.fop`
  (FOP, Algorithm 9; non-synchronized patrol) with RV-400-like robots along the mock
  fence of Chapter 8, following the engine contract in the fop module docstring.
- :func:`mjpatrol.engines.mujoco.area.run_area_plan` follows an
  :class:`~mjpatrol.area.types.AreaPlan`'s timelines on an area scene.

A *visit* is detected on the ground truth, never on what the robots believe: a sample
point is visited when a robot's footprint (a disc of radius ``BODY_RADIUS``) starts to
cover it. Robot death: the robot stops for good (an obstacle that others' chassis and
sonars meet) and visits nothing more. Events reach FOP machines as bus messages; a
machine handles one by holding (stopped at the event) for the handling time.
MuJoCo warnings or a non-finite state raise :class:`~mjpatrol.core.errors.SimulationError`.
"""

from __future__ import annotations

import time as _time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mjpatrol.core.bus import EXTERNAL, Bus, Message
from mjpatrol.core.errors import UserError
from mjpatrol.core.variation import Draws
from mjpatrol.core.visits import VisitLog
from mjpatrol.engines.mujoco.fence_drive import HOLD, OBSTACLE_GAP, TURN, FenceDriver
from mjpatrol.engines.mujoco.render import RunMonitor
from mjpatrol.engines.mujoco.robots.rv400.entity import BODY_RADIUS
from mjpatrol.engines.mujoco.scenes.fence import (
    FenceScene,
    FenceSpec,
    build_fence_scene,
    start_key,
    variation_key,
)
from mjpatrol.engines.mujoco.world import PhysicsParams, World, footprint_entries
from mjpatrol.fence.fop import Action, FenceRobot, Hold, Move, Turn, Wait
from mjpatrol.fence.polyline import FenceLayout
from mjpatrol.fence.trajectory import Piece

#: Fastest cruise the wheel motors sustain with margin for steering (m/s); 12 rad/s x R.
MAX_SPEED = 0.4

#: A move that gains less than this (m) in STALL_TIME seconds is blocked.
STALL_DISTANCE = 0.01
STALL_TIME = 3.0
#: A blocked move this close to its target (m) counts as arrived: one body length plus
#: the obstacle gap and a margin (another robot stands on the turning point).
SHARE_DISTANCE = 2 * BODY_RADIUS + OBSTACLE_GAP + 0.05
#: ... once it has made no progress for this long (s).
SHARE_WAIT = 0.5


@dataclass
class PhysicsFenceRun:
    """Everything a physics fence run measured (the kinematic engine's result is
    :class:`mjpatrol.engines.kinematic.fence.FenceRun`).

    Attributes:
        log: the visits of the sample points (ground truth footprint entries).
        times, poses: ground-truth trajectory, (T,) and (T, N, 3), one row per tick.
        follow_y: y of the following line; lateral error = poses[..., 1] - follow_y.
        turns: (robot, start, end) of every turn in place.
        moves: (robot, t_start, s_start_est, t_arrive, s_target) of every finished move.
        halts: (robot, t, s_est) of every move stopped short (preempted or blocked).
        holds: (robot, t, s_true, until) of every Hold (event handling); hold_at: the
            fence coordinate each was commanded at.
        shared: (robot, t, s_est, target) of every move that ended blocked near its target
            by another robot standing there (reported to the machine as arrived).
        wall_time: seconds of wall clock the run took; physics_steps: mj_step calls.
        controls: (ticks, N, 2) wheel commands of every tick (to replay the run bare).
        starts: the robots' initial (s, heading) on the fence.
        variation: the drawn physical variation (``Draws.to_json()``), None if nominal.
    """

    log: VisitLog
    times: np.ndarray
    poses: np.ndarray
    follow_y: float
    turns: np.ndarray
    moves: np.ndarray
    halts: list = field(default_factory=list)
    holds: list = field(default_factory=list)
    shared: list = field(default_factory=list)
    hold_at: list = field(default_factory=list)
    wall_time: float = 0.0
    physics_steps: int = 0
    controls: np.ndarray | None = None
    starts: list | None = None
    variation: dict | None = None

    @property
    def lateral_error(self) -> np.ndarray:
        return self.poses[..., 1] - self.follow_y

    @property
    def pieces(self) -> list:
        """Per robot, time-ordered :class:`~mjpatrol.fence.trajectory.Piece` objects
        (moves, turns, holds, with the waits between them) at ground-truth positions: the
        same shape as the kinematic FenceRun's, for its plots and event accounting."""

        def s_at(i: int, t: float) -> float:
            return float(np.interp(t, self.times, self.poses[:, i, 0]))

        n = self.poses.shape[1]
        spans: list[list[tuple[float, float, str]]] = [[] for _ in range(n)]
        for i, t0, _s0, t1, _tg in self.moves:
            spans[int(i)].append((t0, t1, "move", -1))
        for i, t0, t1 in self.turns:
            spans[int(i)].append((t0, t1, "turn", -1))
        for k, (i, t0, _s, t1) in enumerate(self.holds):
            spans[int(i)].append((t0, min(t1, float(self.times[-1])), "hold", k))
        out = []
        for i in range(n):
            ps, t_prev = [], float(self.times[0])
            for t0, t1, kind, k in sorted(spans[i]):
                if t0 > t_prev + 1e-9:
                    ps.append(Piece(t_prev, t0, s_at(i, t_prev), s_at(i, t0), "wait"))
                # a hold is placed where the machine commanded it (the Move target it
                # reached, within arrive_tol), so plans and accounting can match it
                x0 = self.hold_at[k] if k >= 0 and self.hold_at else s_at(i, t0)
                ps.append(Piece(t0, t1, x0, s_at(i, t1) if kind == "move" else x0, kind))
                t_prev = t1
            if t_prev < self.times[-1]:
                ps.append(
                    Piece(
                        t_prev,
                        float(self.times[-1]),
                        s_at(i, t_prev),
                        s_at(i, float(self.times[-1])),
                        "wait",
                    )
                )
            out.append(ps)
        return out

    @property
    def turn_durations(self) -> np.ndarray:
        return self.turns[:, 2] - self.turns[:, 1] if len(self.turns) else np.zeros(0)


def fence_spec_for(layout: FenceLayout, **overrides: object) -> FenceSpec:
    """The mock fence of a straight :class:`~mjpatrol.fence.polyline.FenceLayout`."""
    v = np.asarray(layout.polyline.vertices)
    d = np.diff(v, axis=0)
    straight = np.allclose(d[:, 0] * d[0, 1] - d[:, 1] * d[0, 0], 0.0) and np.all(d @ d[0] > 0)
    if not straight:
        raise UserError(
            "the MuJoCo mock fence is a straight row of boxes, but this fence bends",
            "use a straight fence (--length) with --engine mujoco",
        )
    return FenceSpec(length=float(layout.length), **overrides)


def run_fence(
    robots: Sequence[FenceRobot],
    layout: FenceLayout,
    points: np.ndarray | None,
    horizon: float,
    bus: Bus | None = None,
    injections: Sequence[tuple[float, Message]] = (),
    *,
    deaths: dict[int, float] | None = None,
    seed: int = 0,
    params: PhysicsParams | None = None,
    spec: FenceSpec | None = None,
    video: str | None = None,
    camera: str = "top",
    progress: bool = False,
    t_start: float = 0.0,
    fps: int = 15,
    speedup: float = 4.0,
    video_size: tuple[int, int] = (640, 360),
    scene: FenceScene | None = None,
    variation: Draws | None = None,
) -> PhysicsFenceRun:
    """Drive FOP (or non-synchronized) machines with physical robots along the fence.

    The arguments mirror :func:`mjpatrol.engines.kinematic.fence.run_fence` (minus the motion
    model: physics *is* the motion model here), plus the physics options.

    Args:
        robots: one :class:`~mjpatrol.fence.fop.FenceRobot` machine per robot, ids 0..r-1.
        layout: their :class:`~mjpatrol.fence.polyline.FenceLayout` (straight fence);
            the robots cruise at ``layout.speed``.
        points: fence coordinates of the sample points (None: every 5 cm).
        horizon: simulated seconds.
        bus: the :class:`~mjpatrol.core.bus.Bus` the machines' ports post to.
        injections: (time, message) pairs broadcast to every robot at that time
            (events from outside, Chapter 7).
        deaths: ``{robot: time}``: the robot stops for good at that time.
        seed: seeds the sonar noise and the odometry errors.
        params: controller and sensor parameters.
        spec: the mock fence (default: boxes along the layout's fence).
        video: write a video of the run to this path (.mp4).
        camera: "top" (the whole fence) or "follow" (robot 0).
        progress: show a progress bar on stderr.
        t_start: start of the observed window of the log (e.g. to drop a warm-up).
        fps, speedup, video_size: video frame rate, time-lapse factor, (width, height).
        scene: a compiled fence scene to reuse: :func:`build_fence_scene` of this fence
            and the machines' starts (a MuJoCo model's constants depend on the compiled
            pose, see ``Compiled.reset``). It is reset first (model fields a run changes
            restored, ``mj_resetData``), so the run is bit for bit the run on a freshly
            built scene. Default: build one.
        variation: drawn physical variation (:meth:`mjpatrol.core.variation.VariationModel.draw`
            with this run's seed; its latency and jitter belong to the ``bus``, which the
            caller builds with ``Draws.bus_latency()``): the robots are built with their
            drawn motors, wheels and masses (a scene is reused only if it was built with
            the same draws), each robot's sonar noise and slip are scaled, and robot i's
            machine starts ``start_delay`` s after the run (its messages wait for it).
            None or a "none" draw: the nominal robots, bit for bit today's run.
    """
    params = params or PhysicsParams()
    spec = spec or fence_spec_for(layout)
    machines = list(robots)
    vary = variation if variation is not None and variation.model != "none" else None
    duration = _checked_duration(horizon, layout, vary, len(machines))
    bus = bus if bus is not None else Bus(len(machines))
    inj = sorted(injections, key=lambda e: e[0])
    deaths = _check_team(machines, deaths)
    points = (
        np.linspace(0.0, spec.length, int(round(spec.length / 0.05)) + 1)
        if points is None
        else np.asarray(points, dtype=float).ravel()
    )
    rng = np.random.default_rng(seed)
    starts = [(m.initial_position, m.initial_heading) for m in machines]
    scene = _fence_scene(scene, spec, starts, vary)
    scene.compiled.reset()
    world = World(scene.compiled, params.control_dt, capacity=int(duration / params.control_dt) + 8)
    driver = FenceDriver(
        world,
        spec,
        params,
        rng,
        sonar_scale=None if vary is None else vary.values("sonar_noise"),
        slip_scale=None if vary is None else vary.values("encoder_slip"),
    )
    driver.speed = float(layout.speed)
    delays = None if vary is None else vary.values("start_delay")
    team = _FenceTeam(machines, driver, bus, inj, deaths, delays)
    team.start(world.time)
    monitor = RunMonitor(
        world.model,
        video,
        lambda r: (
            r.top_camera((spec.length / 2, spec.follow_y / 2 + 0.1), (spec.length + 0.8, 1.6))
            if camera == "top"
            else r.follow_camera(scene.compiled.robots[0].body)
        ),
        duration,
        progress,
        "physics (fence)",
        fps=fps,
        speedup=speedup,
        video_size=video_size,
    )
    wall0 = _time.perf_counter()
    while world.time < duration - 1e-9:
        team.tick(world.time)
        monitor.tick(world.data)
    wall = _time.perf_counter() - wall0
    monitor.close()

    run = _fence_result(world, driver, team, spec, points, starts, seed, t_start, wall)
    if vary is not None:
        run.variation = vary.to_json()
    return run


def _checked_duration(horizon: float, layout: FenceLayout, vary: Draws | None, n: int) -> float:
    """The run's duration in s, once the horizon, the cruise speed and the variation's
    team size have been checked (a bad one: a :class:`UserError`)."""
    duration = float(horizon)
    if duration <= 0:
        raise UserError(f"duration must be positive, got {duration}", "give --duration > 0")
    if not 0.0 < layout.speed <= MAX_SPEED:
        raise UserError(
            f"cruise speed {layout.speed:g} m/s is beyond the RV-400-like "
            f"robot's motors ({MAX_SPEED:g} m/s at most)",
            f"give --speed <= {MAX_SPEED:g} with --engine mujoco",
        )
    if vary is not None and vary.n != n:
        raise UserError(
            f"variation drawn for {vary.n} robots, the run has {n}",
            "draw the variation for this team",
        )
    return duration


def _fence_scene(
    scene: FenceScene | None,
    spec: FenceSpec,
    starts: list[tuple[float, int]],
    vary: Draws | None = None,
) -> FenceScene:
    """The scene to run on: a new one, or the prebuilt one if it is this fence's with
    these starts (a MuJoCo model's constants depend on the compiled pose). With drawn
    variation, the prebuilt one only if it was built with the same draws, else a new one
    (the varied robots are compiled in)."""
    rows = None if vary is None else list(vary.robots)
    if vary is not None and (scene is None or scene.variation != variation_key(rows)):
        return build_fence_scene(spec, starts, variation=rows)
    if scene is None:
        return build_fence_scene(spec, starts)
    if scene.spec != spec or scene.starts != start_key(starts):
        raise UserError(
            f"the prebuilt scene is a {scene.spec.length:g} m fence with robots "
            f"at {list(scene.starts)}; this run needs {spec.length:g} m and "
            f"{list(start_key(starts))}",
            "build the scene with this run's FenceSpec and starts, or pass none",
        )
    return scene


def _fence_result(
    world: World,
    driver: FenceDriver,
    team: _FenceTeam,
    spec: FenceSpec,
    points: np.ndarray,
    starts: list[tuple[float, int]],
    seed: int,
    t_start: float,
    wall: float,
) -> PhysicsFenceRun:
    """The run's visits (footprint entries of the sample points) and what it measured."""
    times, poses = world.trajectory
    log = fence_visits(
        times,
        poses,
        points,
        spec.follow_y,
        team.deaths,
        t_start,
        world.time,
        meta=world.run_meta(seed, len(starts), wall),
    )
    return PhysicsFenceRun(
        log,
        times.copy(),
        poses.copy(),
        spec.follow_y,
        np.array(driver.log.turns, dtype=float).reshape(-1, 3),
        np.array(driver.log.moves, dtype=float).reshape(-1, 5),
        team.halts,
        team.holds,
        team.shared,
        team.hold_at,
        wall,
        world.ticks * world.n_sub,
        world.controls.copy(),
        starts,
    )


def _check_team(machines: list[FenceRobot], deaths: dict[int, float] | None) -> dict[int, float]:
    """Sort the machines by robot id (which must be 0..r-1) and check the deaths' ids."""
    ids = sorted(m.robot_id for m in machines)
    if ids != list(range(len(machines))):
        raise UserError(f"robot ids must be 0..{len(machines) - 1}, got {ids}")
    machines.sort(key=lambda m: m.robot_id)
    n = len(machines)
    deaths = dict(deaths or {})
    for k in deaths:
        if not 0 <= k < n:
            raise UserError(
                f"cannot kill robot {k}: there are {n} robots", f"give robot ids in 0..{n - 1}"
            )
    return deaths


class _FenceTeam:
    """The machines' side of a physics fence run (the fop module's engine contract):
    their actions handed to the :class:`FenceDriver`, and every control tick's
    happenings (messages, deaths, arrivals, checkpoints, blocked moves) turned into the
    machines' callbacks."""

    def __init__(
        self,
        machines: list[FenceRobot],
        driver: FenceDriver,
        bus: Bus,
        inj: list[tuple[float, Message]],
        deaths: dict[int, float],
        delays: np.ndarray | None = None,
    ) -> None:
        n = len(machines)
        #: when each machine starts (s; drawn start delays), whether it has, and the
        #: messages that reached it before (delivered once it starts)
        self.start_at = np.zeros(n) if delays is None else np.asarray(delays, dtype=float)
        self.started = np.zeros(n, dtype=bool)
        self.waiting: list[list[Message]] = [[] for _ in range(n)]
        self.machines, self.driver, self.bus = machines, driver, bus
        self.inj, self.deaths = inj, deaths
        self.checkpoints: list[list[float]] = [[] for _ in range(n)]
        self.action: list[Action | None] = [None] * n
        self.hold_until = np.full(n, np.inf)
        self.alive = np.ones(n, dtype=bool)
        self.stall = [(0.0, 0.0)] * n
        self.halts: list[tuple[int, float, float]] = []
        self.holds: list[tuple[int, float, float, float]] = []
        #: the fence coordinate each hold was commanded at (its Move target)
        self.hold_at: list[float] = []
        self.shared: list[tuple[int, float, float, float]] = []
        self.done: list[int] = []  # actions complete without physics (already there)

    def start(self, t0: float) -> None:
        for i, m in enumerate(self.machines):
            if self.start_at[i] <= t0 + 1e-9:
                self.started[i] = True
                self.apply(i, m.start(t0), t0)

    def _start_late(self, t: float) -> None:
        """Machines whose drawn start delay is over start now and get the messages that
        arrived meanwhile."""
        for i in np.flatnonzero(~self.started & (self.start_at <= t + 1e-9)):
            i = int(i)
            self.started[i] = True
            if not self.alive[i]:
                continue
            self.apply(i, self.machines[i].start(t), t)
            for msg in self.waiting[i]:
                a = self.machines[i].on_message(t, msg)
                if a is not None:
                    if self.driver.mode[i] != TURN:
                        self.driver.halt(i)
                    self.apply(i, a, t)
            self.waiting[i] = []

    def apply(self, i: int, a: Action, t: float) -> None:
        """Start action ``a`` for robot i at time t."""
        driver = self.driver
        self.action[i] = a
        self.checkpoints[i] = []
        self.hold_until[i] = np.inf
        if isinstance(a, Move):
            self.checkpoints[i] = sorted(a.checkpoints, key=lambda c: driver.direction[i] * c)
            self.stall[i] = (t, float(driver.s_est[i]))
            if not driver.move_to(i, a.target):
                self.done.append(i)  # already there
        elif isinstance(a, Turn):
            driver.turn(i)
        elif isinstance(a, Hold):
            driver.hold(i)
            self.hold_until[i] = a.until
            self.holds.append((i, t, float(driver.true_s[i]), float(a.until)))
            self.hold_at.append(float(driver.target[i]))
        elif isinstance(a, Wait):
            driver.halt(i)
        else:  # pragma: no cover - a machine bug
            raise TypeError(f"unknown action {a!r}")

    def tick(self, t: float) -> None:
        """One control tick at time t: what happened since the last one reaches the
        machines, the driver steps the physics, then what the robots did reaches them."""
        if not self.started.all():
            self._start_late(t)
        self._deliver(t)
        self._resume(t)
        arrived = self.driver.act()
        self._progress(self.driver.w.time, arrived)

    def _deliver(self, t: float) -> None:
        """Events from outside, deaths and bus messages due by t."""
        driver, bus, machines, alive = self.driver, self.bus, self.machines, self.alive
        # events from outside, broadcast when due
        while self.inj and self.inj[0][0] <= t + 1e-9:
            ti, msg = self.inj.pop(0)
            bus.post(Message(EXTERNAL, msg.kind, msg.phase, msg.x, ti, msg.payload))
        # deaths: stop for good, out of the team's conversation
        for k, td in self.deaths.items():
            if alive[k] and t >= td:
                alive[k] = False
                driver.hold(k)
                driver.w.lock_wheels(k)
        # bus deliveries due by now
        for _, rid, msg in bus.due(t):
            if not alive[rid]:
                continue
            if not self.started[rid]:
                self.waiting[rid].append(msg)
                continue
            a = machines[rid].on_message(t, msg)
            if a is not None:
                if driver.mode[rid] not in (TURN,):
                    driver.halt(rid)
                self.apply(rid, a, t)

    def _resume(self, t: float) -> None:
        """Machines whose action ended before this tick's physics get their next one:
        expired holds, moves already at their target, complete turns."""
        driver, machines, alive = self.driver, self.machines, self.alive
        for i in np.flatnonzero(alive & (self.hold_until <= t)):
            self.hold_until[i] = np.inf
            driver.mode[i] = 0
            self.apply(int(i), machines[i].on_done(t, float(driver.s_est[i])), t)
        while self.done:
            i = self.done.pop(0)
            if alive[i]:
                self.apply(i, machines[i].on_done(t, float(driver.s_est[i])), t)
        # turns that are complete get their next action before this tick's physics
        for i in driver.sense():
            if alive[i]:
                self.apply(i, machines[i].on_done(t, float(driver.s_est[i])), t)

    def _progress(self, t: float, arrived: list[int]) -> None:
        """After the physics step: checkpoints passed, arrivals, blocked moves."""
        driver, machines, alive = self.driver, self.machines, self.alive
        checkpoints = self.checkpoints
        s_est = driver.s_est
        for i in range(len(machines)):
            if not alive[i] or not checkpoints[i]:
                continue
            while checkpoints[i] and driver.direction[i] * (s_est[i] - checkpoints[i][0]) >= 0:
                machines[i].on_checkpoint(t, checkpoints[i].pop(0))
        for i in arrived:
            if alive[i]:
                self.apply(i, machines[i].on_done(t, float(s_est[i])), t)
        self._blocked(t, s_est)
        for k in np.flatnonzero(~alive):
            driver.mode[k] = HOLD

    def _blocked(self, t: float, s_est: np.ndarray) -> None:
        """A move that makes no progress is blocked: within a body length of its target
        by something the front sonars see (another robot on the turning point: physical
        robots cannot share one) it counts as arrived; otherwise it is reported halted."""
        driver, machines = self.driver, self.machines
        for i in np.flatnonzero(self.alive & (driver.mode == 2)):
            ts, ss = self.stall[i]
            if abs(s_est[i] - ss) >= STALL_DISTANCE:
                self.stall[i] = (t, float(s_est[i]))
                continue
            near = (
                abs(driver.target[i] - s_est[i]) <= SHARE_DISTANCE
                and driver.front[i] < OBSTACLE_GAP + 0.05
            )
            if near and t - ts > SHARE_WAIT:
                driver.halt(int(i))
                self.shared.append((int(i), t, float(s_est[i]), float(driver.target[i])))
                self.apply(int(i), machines[i].on_done(t, float(s_est[i])), t)
            elif t - ts > STALL_TIME:
                driver.halt(int(i))
                self.halts.append((int(i), t, float(s_est[i])))
                self.apply(int(i), machines[i].on_halted(t, float(s_est[i])), t)


def fence_visits(
    times: np.ndarray,
    poses: np.ndarray,
    points: np.ndarray,
    follow_y: float,
    deaths: dict[int, float],
    t_start: float,
    t_end: float,
    meta: dict | None = None,
) -> VisitLog:
    """Footprint entries of sample points on the following line, from a trajectory."""
    dx = poses[:, :, None, 0] - points[None, None, :]
    dy = (poses[:, :, 1] - follow_y)[:, :, None]
    dist = np.sqrt(dx * dx + dy * dy)
    p, r, t = footprint_entries(times, dist, BODY_RADIUS)
    death = np.array([deaths.get(i, np.inf) for i in range(poses.shape[1])])
    keep = (t < death[r]) & (t >= t_start) & (t <= t_end)
    pos = np.asarray(points, dtype=float)[:, None]
    return VisitLog.from_visits(
        len(points), p[keep], t[keep], r[keep], t_start, t_end, positions=pos, meta=meta
    )
