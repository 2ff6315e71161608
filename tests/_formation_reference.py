"""REFERENCE copy of the kinematic formation engine as of efd004a (before the speed work),
kept only to test that the optimised engine gives bit-identical logs. Do not edit, except
to port a change of behaviour (not of speed) that the engine gets:

- camera on demand (s3b): a follower's frame is taken only while its controller's
  ``uses_camera`` is true (absent: true), after that step's noise was drawn, so the noise
  stays tied to (seed, robot, step). :data:`CAMERA_ON_DEMAND` False restores the original
  every-frame camera.

Kinematic formation engine: unicycles, a synthetic head camera, IR ray casts
(docs/formations.md, "Kinematic engine"). The same controllers as physics
(:mod:`mjpatrol.formation`), the same motion noise (:class:`~mjpatrol.locomotion.noise.
MotionNoise`); ground truth only for the log.

Each control step (``dt``, default 0.1 s = 10 Hz) at time t:

1. the bus delivers every message due by t;
2. each robot senses: a follower's camera frame of its anchor's patch (field of view,
   range limits, the patch facing the camera, occlusion by other robots and obstacles,
   Gaussian noise), IR ranges cast along the head and the chest against the obstacles;
3. each controller steps on its own Observation and returns a Command;
4. each robot moves for dt: the executed speed follows the command through a first-order
   lag τ with an acceleration limit (fitted to the physics gait: 0.10 → 0.25 m/s reaches
   90 % in 0.42 s, so τ = 0.42 / ln 10 = 0.182 s), the true motion is that times the noise
   factors (s_v, s_w), odometry integrates it without them; both as exact arcs of the
   step's mean twist. The head pans toward its target within the ERS-7 pan speed and
   the physics head's acceleration limit (:func:`~mjpatrol.locomotion.head.
   limit_motion_joint` on a 0.01 s reference, as the physics head servo).

Camera noise per frame (fitted to ``mjpatrol bench vision``, docs/formations.md,
"Camera noise"): range σ = range × a × (d/1 m)^p with d the camera-to-patch distance,
bearing σ constant. Every follower draws three normals per control step from its own
stream whether or not it sees the patch, so frame k's noise depends only on (seed, robot,
k), not on what was visible before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjpatrol.fence.bus import Bus
from mjpatrol.formation.course import Circle, Course, Rect
from mjpatrol.formation.geometry import wrap
from mjpatrol.formation.interface import (
    DEFAULT_LIMITS,
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Limits,
    Observation,
)
from mjpatrol.formation.shape import PATCH_X, Formation
from mjpatrol.formation.team import build_team, start_poses
from mjpatrol.locomotion.head import HEAD_MAX_ACCEL, HEAD_MAX_SPEED, PAN_LIMIT, limit_motion_joint
from mjpatrol.locomotion.noise import DEFAULT_CORRELATION_TIME, MotionNoise
from mjpatrol.vision.estimate import PatchEstimate

INF = math.inf
#: take a follower's frame only while its controller reads it (the engine's rule)
CAMERA_ON_DEMAND = True
#: Heights (m) of the level IR rays: head rangers (issue #10: about 0.20 m with the head
#: level) and the chest ranger.
IR_HEAD_Z = 0.20
IR_CHEST_Z = 0.10


@dataclass(frozen=True)
class MotionParams:
    """tau (s): first-order lag of forward speed and yaw rate; accel (m/s²) and
    yaw_accel (rad/s²): limits (placeholders that the measured 0.10 → 0.25 m/s step never
    reaches: its initial acceleration is 0.15/τ = 0.82 m/s²); radius (m): the body disk
    for occlusion and contact; pan_speed (rad/s) and pan_accel (rad/s²): the head pan
    limits of the physics head (:data:`~mjpatrol.locomotion.head.HEAD_MAX_SPEED`: Tekkotsu
    ERS7Info.h; :data:`~mjpatrol.locomotion.head.HEAD_MAX_ACCEL`); pan_dt (s): the head
    reference's step (the physics head servo's 0.01 s)."""

    tau: float = 0.42 / math.log(10.0)
    accel: float = 1.0
    yaw_accel: float = 6.0
    radius: float = 0.13
    pan_speed: float = float(HEAD_MAX_SPEED[1])
    pan_accel: float = float(HEAD_MAX_ACCEL[1])
    pan_dt: float = 0.01


@dataclass(frozen=True)
class CameraParams:
    """The synthetic head camera. fov (rad): horizontal field of view (ERS-7 56.9°);
    x (m): camera ahead of the torso centre; range (m): where the patch blob is usable;
    facing (rad): the flat rear patch is seen only within this angle of its normal;
    noise fitted to ``mjpatrol bench vision``'s walking sweep (docs/formations.md, "Camera
    noise"): range σ = range × range_rel_std × (d / 1 m)^range_exponent, d the distance
    from the camera to the patch; bearing_std (rad) constant; rel_heading_std: None =
    vision gives no relative heading."""

    fov: float = math.radians(56.9)
    x: float = 0.16
    range_min: float = 0.15
    range_max: float = 2.0
    facing: float = math.radians(75.0)
    half_width: float = 0.045
    range_rel_std: float = 0.020
    range_exponent: float = 1.6
    bearing_std: float = math.radians(0.087)
    rel_heading_std: float | None = None


def ray_circle(ox: float, oy: float, dx: float, dy: float, c: Circle) -> float:
    """Distance along the unit ray (o, d) to circle c, inf if it misses."""
    fx, fy = ox - c.x, oy - c.y
    b = fx * dx + fy * dy
    q = fx * fx + fy * fy - c.r * c.r
    disc = b * b - q
    if disc < 0:
        return INF
    s = math.sqrt(disc)
    t0 = -b - s
    if t0 >= 0:
        return t0
    return 0.0 if -b + s >= 0 else INF


def ray_rect(ox: float, oy: float, dx: float, dy: float, r: Rect) -> float:
    """Distance along the unit ray (o, d) to rectangle r (slab method), inf if it misses."""
    c, s = math.cos(r.yaw), math.sin(r.yaw)
    px, py = c * (ox - r.cx) + s * (oy - r.cy), -s * (ox - r.cx) + c * (oy - r.cy)
    ux, uy = c * dx + s * dy, -s * dx + c * dy
    tmin, tmax = -INF, INF
    for p, u, h in ((px, ux, r.hx), (py, uy, r.hy)):
        if abs(u) < 1e-12:
            if abs(p) > h:
                return INF
            continue
        a, b = (-h - p) / u, (h - p) / u
        if a > b:
            a, b = b, a
        tmin, tmax = max(tmin, a), min(tmax, b)
        if tmin > tmax:
            return INF
    if tmax < 0:
        return INF
    return max(tmin, 0.0)


def ray_cast(ox: float, oy: float, ang: float, obstacles) -> tuple[float, int]:
    """(distance, obstacle index) of the first obstacle along a ray; (inf, -1) if none."""
    dx, dy = math.cos(ang), math.sin(ang)
    best, who = INF, -1
    for i, ob in enumerate(obstacles):
        d = ray_circle(ox, oy, dx, dy, ob) if isinstance(ob, Circle) else ray_rect(
            ox, oy, dx, dy, ob)
        if d < best:
            best, who = d, i
    return best, who


def _segment_hits_disk(ax, ay, bx, by, cx, cy, r) -> bool:
    ux, uy = bx - ax, by - ay
    L2 = ux * ux + uy * uy
    s = ((cx - ax) * ux + (cy - ay) * uy) / L2 if L2 > 0 else 0.0
    s = 0.0 if s < 0 else (1.0 if s > 1 else s)
    ex, ey = ax + s * ux - cx, ay + s * uy - cy
    return ex * ex + ey * ey < r * r


def overlaps(x: float, y: float, radius: float, ob) -> bool:
    """Does the disk (x, y, radius) touch obstacle ob?"""
    if isinstance(ob, Circle):
        return math.hypot(x - ob.x, y - ob.y) < radius + ob.r
    c, s = math.cos(ob.yaw), math.sin(ob.yaw)
    px, py = c * (x - ob.cx) + s * (y - ob.cy), -s * (x - ob.cx) + c * (y - ob.cy)
    qx = max(-ob.hx, min(ob.hx, px))
    qy = max(-ob.hy, min(ob.hy, py))
    return math.hypot(px - qx, py - qy) < radius


class _Normals:
    """Standard normals from one Generator, drawn in blocks, consumed in order."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng, self.buf, self.i = rng, [], 0

    def __call__(self) -> float:
        if self.i >= len(self.buf):
            self.buf, self.i = self.rng.standard_normal(4096).tolist(), 0
        self.i += 1
        return self.buf[self.i - 1]


@dataclass
class FormationLog:
    """Everything a run produced: ground truth, what each controller did, and the
    controllers themselves (their loss / switch / drift records)."""

    formation: Formation
    course: Course
    controller: str
    dt: float
    t: np.ndarray  # (N,)
    true: np.ndarray  # (n, N, 3)
    odom: np.ndarray  # (n, N, 3)
    cmd: np.ndarray  # (n, N, 2)
    modes: list  # per robot: list of mode labels per step
    heads: list  # per robot: list of head labels per step
    seen: np.ndarray  # (n, N) bool: a patch estimate this frame
    team: list
    leg_ends: list
    obstacle_seen: list = field(default_factory=list)  # per robot: set of obstacle ids
    contacts: list = field(default_factory=list)  # per robot: set of obstacle ids touched
    messages: tuple[int, int] = (0, 0)  # (sent, dropped)
    # ground truth of every valid IR reading, for judging only:
    # (t, robot, obstacle index, "head" | "chest")
    ir_hits: list = field(default_factory=list)


def run_formation_kinematic(formation: Formation, course: Course, controller: str,
                            duration: float, noise: float = 0.0, seed: int = 0,
                            dt: float = 0.1, latency: float = 0.05, drop: float = 0.0,
                            broadcast_period: float = 0.5,
                            motion: MotionParams = MotionParams(),
                            camera: CameraParams = CameraParams(),
                            limits: Limits = DEFAULT_LIMITS,
                            correlation_time: float = DEFAULT_CORRELATION_TIME,
                            start_offsets: dict | None = None,
                            initial_speed: float = 0.0, wrap_follower=None,
                            **params) -> FormationLog:
    """Run one formation for ``duration`` s; ``noise`` in percent (Chapter 9.3.2).

    ``start_offsets``: {robot: (dx, dy, dθ)} added to a robot's TRUE start pose (its
    odometry still starts at the ideal pose: what the robot believes). ``initial_speed``:
    every robot starts already walking at this speed. ``wrap_follower(robot, controller)``
    may put a layer in front of each follower's controller (the obstacle step-around of
    :mod:`mjpatrol.formation.avoid`). Obstacles with a ``height`` below a ranger's height
    (:data:`IR_HEAD_Z`, :data:`IR_CHEST_Z`) are invisible to its level ray but still
    touched. ``params`` go to the controllers (visual=, comm=, switch=, adaptive=)."""
    n = formation.n
    ss = np.random.SeedSequence(seed)
    kids = ss.spawn(2 * n + 1)
    noises = [MotionNoise(noise, np.random.default_rng(kids[i]), correlation_time)
              for i in range(n)]
    normals = [_Normals(np.random.default_rng(kids[n + i])) for i in range(n)]
    bus_seed = int(np.random.default_rng(kids[2 * n]).integers(2**31))
    bus = Bus(n, latency=latency, seed=bus_seed, drop=drop)
    team = build_team(formation, course, controller, bus, broadcast_period,
                      limits=limits, **params)
    if wrap_follower is not None:
        for s in formation.slots:
            team[s.robot] = wrap_follower(s.robot, team[s.robot])
    starts = start_poses(formation)
    true = [list(p) for p in starts]
    for r, off in (start_offsets or {}).items():
        true[r] = [true[r][0] + off[0], true[r][1] + off[1], wrap(true[r][2] + off[2])]
    odo = [list(p) for p in starts]
    vel = [[initial_speed, 0.0] for _ in range(n)]
    pan = [0.0] * n
    pan_vel = [0.0] * n
    inbox: list[list] = [[] for _ in range(n)]
    anchor = {s.robot: s.anchor for s in formation.slots}
    obstacles = tuple(course.obstacles)
    # per ranger: the obstacles tall enough for its level ray, and their course indices
    head_idx = [j for j, o in enumerate(obstacles) if getattr(o, "height", INF) >= IR_HEAD_Z]
    chest_idx = [j for j, o in enumerate(obstacles) if getattr(o, "height", INF) >= IR_CHEST_Z]
    head_obs = tuple(obstacles[j] for j in head_idx)
    chest_obs = tuple(obstacles[j] for j in chest_idx)
    ir_hits: list = []
    steps = int(round(duration / dt))
    N = steps + 1
    rows_true: list = []  # one flat tuple per step: (x0, y0, th0, x1, ...)
    rows_odo: list = []
    rows_cmd: list = []
    seen_rows: list = []
    modes = [[None] * N for _ in range(n)]
    heads = [[None] * N for _ in range(n)]
    seen_ob = [set() for _ in range(n)]
    touched = [set() for _ in range(n)]
    cmds: list = [None] * n
    # motion constants
    a_v = math.exp(-dt / motion.tau) if motion.tau > 0 else 0.0
    mean_k = (motion.tau * (1 - a_v) / dt) if motion.tau > 0 else 0.0
    dv_max, dw_max = motion.accel * dt, motion.yaw_accel * dt
    pan_v, pan_a = motion.pan_speed, motion.pan_accel
    pan_sub = max(1, int(round(dt / motion.pan_dt)))
    pan_h = dt / pan_sub
    half_fov = 0.5 * camera.fov
    cos_facing = math.cos(camera.facing)
    radius = motion.radius
    cam_x, r_min, r_max = camera.x, camera.range_min, camera.range_max
    r_rel, b_std, h_std = camera.range_rel_std, camera.bearing_std, camera.rel_heading_std
    r_exp = camera.range_exponent
    cos, sin, atan2, hypot, atan = math.cos, math.sin, math.atan2, math.hypot, math.atan
    pi, two_pi = math.pi, 2.0 * math.pi
    # noise factors are piecewise constant: keep each robot's pair until its next edge
    fac = [(1.0, 1.0)] * n
    edge = [-INF] * n
    followers = [(i, anchor[i]) for i in range(n) if i in anchor]
    no_ir = (INF, INF, INF)
    for k in range(N):
        t = k * dt
        while bus.next_time() <= t + 1e-9:
            _, rid, msg = bus.pop()
            inbox[rid].append(msg)
        rows_true.append([tuple(p) for p in true])
        rows_odo.append([tuple(p) for p in odo])
        if k == steps:
            break
        patches = [None] * n
        seen = [False] * n
        for i, a in followers:
            # -- camera: the anchor's patch (all robots as they are at t) -------------
            z = normals[i]
            z_r, z_b, z_h = z(), z(), z()  # this frame's noise, drawn whether seen or not
            if CAMERA_ON_DEMAND and not getattr(team[i], "uses_camera", True):
                continue
            x, y, th = true[i]
            ax, ay, ath = true[a]
            ca, sa = cos(ath), sin(ath)
            px, py = ax + ca * PATCH_X, ay + sa * PATCH_X
            c, s = cos(th), sin(th)
            cx, cy = x + c * cam_x, y + s * cam_x
            dx, dy = px - cx, py - cy
            dist = hypot(dx, dy)
            if not r_min <= dist <= r_max:
                continue
            ang = (atan2(dy, dx) - th - pan[i] + pi) % two_pi - pi
            if abs(ang) > half_fov - atan(camera.half_width / dist):
                continue
            if dx * ca + dy * sa < cos_facing * dist:
                continue
            blocked = False
            for j in range(n):
                if j != i and j != a and _segment_hits_disk(cx, cy, px, py, true[j][0],
                                                            true[j][1], radius):
                    blocked = True
                    break
            if blocked or (obstacles and ray_cast(cx, cy, atan2(dy, dx), obstacles)[0] < dist):
                continue
            bx, by = px - x, py - y
            rng = hypot(bx, by)
            r_std = r_rel * rng * dist ** r_exp
            rng_m = max(0.0, rng + r_std * z_r)
            brg_m = (atan2(by, bx) - th + b_std * z_b + pi) % two_pi - pi
            rel = None if h_std is None else (ath - th + h_std * z_h + pi) % two_pi - pi
            patches[i] = PatchEstimate(t, rng_m, brg_m, r_std, b_std, True, rel)
            seen[i] = True
        seen_rows.append(seen)
        for i in range(n):
            # -- IR --------------------------------------------------------------------
            if obstacles:
                x, y, th = true[i]
                c, s = cos(th), sin(th)
                hx, hy = x + c * IR_HEAD_X, y + s * IR_HEAD_X
                d_head, who = ray_cast(hx, hy, th + pan[i], head_obs)
                d_chest, who_c = ray_cast(x + c * IR_CHEST_X, y + s * IR_CHEST_X, th,
                                          chest_obs)
                ir = tuple(d if lo <= d < hi else INF for d, (lo, hi) in
                           zip((d_head, d_head, d_chest), IR_RANGES))
                if ir[0] < INF or ir[1] < INF:
                    seen_ob[i].add(head_idx[who])
                    ir_hits.append((t, i, head_idx[who], "head"))
                if ir[2] < INF:
                    seen_ob[i].add(chest_idx[who_c])
                    ir_hits.append((t, i, chest_idx[who_c], "chest"))
                for j, ob in enumerate(obstacles):
                    if overlaps(x, y, radius, ob):
                        touched[i].add(j)
            else:
                ir = no_ir
            box = inbox[i]
            obs = Observation(t, tuple(odo[i]), tuple(vel[i]), patches[i],
                              tuple(box) if box else (), ir, pan[i])
            box.clear()
            cmd = team[i].step(t, obs)
            modes[i][k] = cmd.mode
            heads[i][k] = cmd.head
            cmds[i] = limits.clip(cmd.v, cmd.omega) + (cmd.pan,)
        rows_cmd.append([c3[:2] for c3 in cmds])
        # every robot sensed the same instant; now all move
        for i in range(n):
            vc, wc, tpan = cmds[i]
            # -- head ------------------------------------------------------------------
            tp = -PAN_LIMIT if tpan < -PAN_LIMIT else (PAN_LIMIT if tpan > PAN_LIMIT else tpan)
            p, pv = pan[i], pan_vel[i]
            for _ in range(pan_sub):
                if p == tp and pv == 0.0:
                    break
                p, pv, _a = limit_motion_joint(p, pv, tp, pan_v, pan_a, pan_h)
            pan[i], pan_vel[i] = p, pv
            # -- motion ----------------------------------------------------------------
            v0, w0 = vel[i]
            v1 = vc + (v0 - vc) * a_v
            w1 = wc + (w0 - wc) * a_v
            if abs(v1 - v0) > dv_max or abs(w1 - w0) > dw_max:
                v1 = v0 + max(-dv_max, min(dv_max, v1 - v0))
                w1 = w0 + max(-dw_max, min(dw_max, w1 - w0))
                vm, wm = 0.5 * (v0 + v1), 0.5 * (w0 + w1)
            else:
                vm = vc + (v0 - vc) * mean_k
                wm = wc + (w0 - wc) * mean_k
            vel[i] = (v1, w1)
            nz = noises[i]
            if nz.sigma:
                if t + dt > edge[i] or t < edge[i] - nz.tau:
                    kk = nz.interval(t)
                    if kk == nz.interval(t + dt):
                        fac[i] = nz.factors(t)
                        edge[i] = (kk + 1) * nz.tau - nz.phase
                    else:  # the step straddles an edge: its exact mean
                        fac[i] = nz.mean_factors(t, t + dt)
                        edge[i] = -INF
                sv, sw = fac[i]
            else:
                sv = sw = 1.0
            for pose, vv, ww in ((true[i], vm * sv, wm * sw), (odo[i], vm, wm)):
                # exact arc at constant twist (geometry.exp_twist, inlined)
                eth = ww * dt
                if -1e-9 < eth < 1e-9:
                    ex, ey = vv * dt * (1.0 - eth * eth / 6.0), vv * dt * eth * 0.5
                else:
                    r = vv / ww
                    ex, ey = r * sin(eth), r * (1.0 - cos(eth))
                c, s = cos(pose[2]), sin(pose[2])
                pose[0] += c * ex - s * ey
                pose[1] += s * ex + c * ey
                pose[2] = (pose[2] + eth + pi) % two_pi - pi
    T = np.arange(N) * dt
    TRUE = np.asarray(rows_true).transpose(1, 0, 2).copy()
    ODO = np.asarray(rows_odo).transpose(1, 0, 2).copy()
    CMD = np.zeros((n, N, 2))
    if steps:
        CMD[:, :steps] = np.asarray(rows_cmd).transpose(1, 0, 2)
    SEEN = np.zeros((n, N), dtype=bool)
    SEEN[:, :steps] = np.asarray(seen_rows, dtype=bool).T
    leader = team[formation.leader]
    return FormationLog(formation, course, controller, dt, T, TRUE, ODO, CMD, modes, heads,
                        SEEN, team, list(leader.leg_ends), seen_ob, touched,
                        (bus.sent, bus.dropped), ir_hits)
