"""Kinematic formation engine: unicycles, a synthetic head camera, IR ray casts
(docs/formations.md, "Kinematic engine"). The same controllers as physics
(:mod:`mjpatrol.formation`), the same motion noise (:class:`~mjpatrol.locomotion.noise.
MotionNoise`); ground truth only for the log.

Each control step (``dt``, default 0.1 s = 10 Hz) at time t:

1. the bus delivers every message due by t;
2. each robot senses: a follower's camera frame of its anchor's patch, taken only while
   its controller reads it (``uses_camera``, as in the physics engine; field of view,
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
bearing σ constant. Frame k's three normals are numbers 3k, 3k + 1, 3k + 2 of the
follower's own stream (drawn in blocks of :data:`NOISE_BLOCK` steps) whether or not a
frame is taken or sees the patch, so frame k's noise depends only on (seed, robot, k),
not on which frames came before.
"""

from __future__ import annotations

import functools
import math
from array import array
from dataclasses import dataclass, field

import cython
import numpy as np

if cython.compiled:  # libm itself, as math's own (the same numbers for finite input)
    from cython.cimports.libc.math import atan, atan2, cos, sin, sqrt
else:
    from math import atan, atan2, cos, sin, sqrt

from ..fence.bus import Bus
from ..formation.course import Circle, Course, ray_cast
from ..formation.geometry import wrap
from ..formation.interface import (
    DEFAULT_LIMITS,
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Limits,
    Observation,
)
from ..formation.shape import PATCH_X, Formation
from ..formation.team import build_team, start_poses
from ..locomotion.head import HEAD_MAX_ACCEL, HEAD_MAX_SPEED, PAN_LIMIT
from ..locomotion.noise import DEFAULT_CORRELATION_TIME, MotionNoise
from ..vision.estimate import PatchEstimate

INF = math.inf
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


@cython.locals(p=cython.double, pv=cython.double, tp=cython.double, speed=cython.double,
               accel=cython.double, h=cython.double, n=cython.Py_ssize_t, k=cython.Py_ssize_t,
               e=cython.double, sign=cython.double, want=cython.double, acc=cython.double,
               nxt=cython.double)
def head_substeps(p: float, pv: float, tp: float, speed: float, accel: float, h: float,
                  n: int) -> tuple[float, float, int]:
    """The head's pan p and rate pv after ``n`` sub-steps of ``h`` toward the target tp
    (:func:`~mjpatrol.locomotion.head.limit_motion_joint`: time-optimal within the speed
    and acceleration limits, landing on the target at rest where it would pass it), and
    the sub-steps used (n + 1 when it has not landed). The engine calls it for every head
    move that :func:`rest_landing_bound` does not settle at once."""
    for k in range(n):
        e = tp - p
        if e == 0.0:
            return tp, 0.0, k + 1
        sign = 1.0 if e > 0.0 else -1.0
        want = sqrt(2.0 * accel * (sign * e))
        acc = (sign * (speed if speed < want else want) - pv) / h
        acc = accel if acc > accel else (-accel if acc < -accel else acc)
        pv = pv + acc * h
        nxt = p + pv * h
        if not sign * (tp - nxt) > 0.0:
            return tp, 0.0, k + 1
        p = nxt
    return p, pv, n + 1


@functools.lru_cache(maxsize=16)
def rest_landing_bound(speed: float, accel: float, h: float, n: int, spare: int = 2,
                       grid: int = 4000) -> float:
    """A distance E below which a head at rest lands on its target within the ``n``
    sub-steps of a control step, so that the step's result is (target, 0) without the
    loop: the largest of ``grid`` distances up to ``speed`` × n h such that it and every
    smaller one land in at most n - ``spare`` sub-steps (a margin: a move's landing
    sub-step grows with its length, and rounding shifts it by a sub-step at most near
    the grid's thresholds; tests/test_formation_kinematic_head.py checks random moves of
    any start pan). 0.0 when none does."""
    bound = 0.0
    top = speed * n * h  # no move longer than this can land within the step
    for j in range(1, grid + 1):
        e = top * j / grid
        if head_substeps(0.0, 0.0, e, speed, accel, h, n)[2] > n - spare:
            break
        bound = e
    return bound


def overlaps(x: float, y: float, radius: float, ob) -> bool:
    """Does the disk (x, y, radius) touch obstacle ob?"""
    if isinstance(ob, Circle):
        return math.hypot(x - ob.x, y - ob.y) < radius + ob.r
    c, s = math.cos(ob.yaw), math.sin(ob.yaw)
    px, py = c * (x - ob.cx) + s * (y - ob.cy), -s * (x - ob.cx) + c * (y - ob.cy)
    qx = max(-ob.hx, min(ob.hx, px))
    qy = max(-ob.hy, min(ob.hy, py))
    return math.hypot(px - qx, py - qy) < radius


#: control steps of camera noise drawn at a time: a follower's three standard normals of
#: step k (range, bearing, relative heading) are numbers 3k, 3k + 1, 3k + 2 of its own stream
NOISE_BLOCK = 1024


def _mean_factors(nz: MotionNoise, t0: float, t1: float) -> tuple[float, float]:
    """:meth:`MotionNoise.mean_factors` (sigma > 0, t1 > t0) in plain floats, the same
    operations in the same order (numpy's per-call overhead on two 2-element rows)."""
    k0, k1 = nz.interval(t0), nz.interval(t1)
    tau, phase = nz.tau, nz.phase
    lo = min(max(k0 * tau - phase, t0), t1)
    mv = mw = 0.0
    for k in range(k0, k1 + 1):
        hi = min(max((k + 1) * tau - phase, t0), t1)
        fv, fw = nz.interval_factors(k)
        w = hi - lo
        mv, mw = mv + w * fv, mw + w * fw
        lo = hi
    span = t1 - t0
    return mv / span, mw / span


def _floats(values: list) -> np.ndarray:
    """A list of floats as a float64 array: through array('d'), a tight C loop, where
    np.array inspects every element (the same numbers)."""
    return np.frombuffer(array("d", values), dtype=float)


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


@cython.locals(i=cython.Py_ssize_t, a=cython.Py_ssize_t, j=cython.Py_ssize_t,
               k=cython.Py_ssize_t, jz=cython.Py_ssize_t, z0=cython.Py_ssize_t,
               z1=cython.Py_ssize_t, N=cython.Py_ssize_t, steps=cython.Py_ssize_t,
               dt=cython.double, a_v=cython.double, mean_k=cython.double, dv_max=cython.double,
               dw_max=cython.double, pan_v=cython.double, pan_a=cython.double,
               pan_h=cython.double, rest_land=cython.double, half_fov=cython.double,
               half_w=cython.double, cos_facing=cython.double, radius=cython.double,
               r2=cython.double, cam_x=cython.double, r_min=cython.double, r_max=cython.double,
               r_rel=cython.double, b_std=cython.double, r_exp=cython.double, v_lo=cython.double,
               v_hi=cython.double, w_hi=cython.double, pi=cython.double, two_pi=cython.double,
               pl_lo=cython.double, pl_hi=cython.double, sigma=cython.double, ntau=cython.double,
               pan_sub=cython.Py_ssize_t,
               t=cython.double, t1=cython.double, x=cython.double, y=cython.double,
               th=cython.double, ax=cython.double, ay=cython.double, ath=cython.double,
               ca=cython.double, sa=cython.double, px=cython.double, py=cython.double,
               c=cython.double, s=cython.double, cx=cython.double, cy=cython.double,
               dx=cython.double, dy=cython.double, dist=cython.double, ang=cython.double,
               L2=cython.double, qx=cython.double, qy=cython.double, u=cython.double,
               ex=cython.double, ey=cython.double, bx=cython.double, by=cython.double,
               rng=cython.double, r_std=cython.double, rng_m=cython.double, brg_m=cython.double,
               v0=cython.double, w0=cython.double, p=cython.double, pv=cython.double,
               vc=cython.double, wc=cython.double, tp=cython.double, e=cython.double,
               v1=cython.double, w1=cython.double, dv=cython.double, dw=cython.double,
               vm=cython.double, wm=cython.double, vv=cython.double, ww=cython.double,
               eth=cython.double, r=cython.double, sv=cython.double, sw=cython.double,
               hi=cython.double, lo=cython.double)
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
    bus_seed = int(np.random.default_rng(kids[2 * n]).integers(2**31))
    bus = Bus(n, latency=latency, seed=bus_seed, drop=drop)
    team = build_team(formation, course, controller, bus, broadcast_period,
                      wrap_follower=wrap_follower, limits=limits, **params)
    starts = start_poses(formation)
    # per robot: true pose and odometry pose, (x, y, θ) tuples renewed by each motion step
    true = [tuple(pz) for pz in starts]
    for ri, off in (start_offsets or {}).items():
        true[ri] = (true[ri][0] + off[0], true[ri][1] + off[1], wrap(true[ri][2] + off[2]))
    odo = [tuple(pz) for pz in starts]
    vel = [(initial_speed, 0.0)] * n
    pan = [0.0] * n
    head = [(0.0, 0.0)] * n  # per robot: (pan, pan rate)
    inbox: list[list] = [[] for _ in range(n)]
    anchor = {sl.robot: sl.anchor for sl in formation.slots}
    obstacles = tuple(course.obstacles)
    # per ranger: the obstacles tall enough for its level ray, and their course indices
    head_idx = [j for j, o in enumerate(obstacles) if o.height >= IR_HEAD_Z]
    chest_idx = [j for j, o in enumerate(obstacles) if o.height >= IR_CHEST_Z]
    head_obs = tuple(obstacles[j] for j in head_idx)
    chest_obs = tuple(obstacles[j] for j in chest_idx)
    ir_hits: list = []
    steps = int(round(duration / dt))
    N = steps + 1
    # the log, flat: per step n × (x, y, θ) true and odometry, n × (v, ω) commands
    flat_true: list = []
    flat_odo: list = []
    flat_cmd: list = []
    flat_seen: list = []
    modes = [[None] * N for _ in range(n)]
    heads = [[None] * N for _ in range(n)]
    seen_ob = [set() for _ in range(n)]
    touched = [set() for _ in range(n)]
    # motion constants
    a_v = math.exp(-dt / motion.tau) if motion.tau > 0 else 0.0
    mean_k = (motion.tau * (1 - a_v) / dt) if motion.tau > 0 else 0.0
    dv_max, dw_max = motion.accel * dt, motion.yaw_accel * dt
    pan_v, pan_a = motion.pan_speed, motion.pan_accel
    pan_sub = max(1, int(round(dt / motion.pan_dt)))
    pan_h = dt / pan_sub
    # a head at rest closer to its target than this lands within the step (no loop)
    rest_land = rest_landing_bound(pan_v, pan_a, pan_h, pan_sub)
    half_fov = 0.5 * camera.fov
    half_w = camera.half_width
    cos_facing = math.cos(camera.facing)
    radius = motion.radius
    r2 = radius * radius
    cam_x, r_min, r_max = camera.x, camera.range_min, camera.range_max
    r_rel, b_std, h_std = camera.range_rel_std, camera.bearing_std, camera.rel_heading_std
    r_exp = camera.range_exponent
    v_lo, v_hi, w_hi = limits.v_min, limits.v_max, limits.w_max
    hypot = math.hypot  # CPython's own algorithm, not libm's hypot: kept
    pi, two_pi = math.pi, 2.0 * math.pi
    new_patch = object.__new__
    # noise factors are piecewise constant: keep each robot's pair (s_v, s_w) while t stays
    # in [lo, hi - dt] (hi: the interval's end; -inf: ask again next step)
    fac = [(-INF, -INF, 1.0, 1.0)] * n
    # camera noise by control step (NOISE_BLOCK): frame k's noise depends on (seed, robot, k)
    # only, whether or not earlier frames were taken or the patch was seen
    cam_rng = {i: np.random.default_rng(kids[n + i]) for i in range(n) if i in anchor}
    zbuf: dict = {}
    z0 = z1 = 0
    followers = [(i, anchor[i], [j for j in range(n) if j != i and j != anchor[i]],
                  team[i], hasattr(team[i], "uses_camera")) for i in range(n) if i in anchor]
    no_ir = (INF, INF, INF)
    bus_next = bus.next_time
    # per robot: its controller, log rows, inbox, poses and motion noise (sigma, interval)
    rows = [(i, team[i].step, modes[i], heads[i], inbox[i], noises[i], noises[i].sigma,
             noises[i].tau) for i in range(n)]
    pl_lo, pl_hi = -PAN_LIMIT, PAN_LIMIT
    # the true heading's trig, shared by the camera, IR and motion of a step (each robot's
    # motion renews its own for the next step)
    ct = [cos(pz[2]) for pz in true]
    st = [sin(pz[2]) for pz in true]
    for pz in true:  # the log's step 0; each robot's motion logs its poses of step k + 1
        flat_true += pz
    for pz in odo:
        flat_odo += pz
    for k in range(N):
        t = k * dt
        while bus_next() <= t + 1e-9:
            _, rid, msg = bus.pop()
            inbox[rid].append(msg)
        if k == steps:
            break
        patches = [None] * n
        seen = [False] * n
        if k >= z1:
            z0, z1 = k, min(k + NOISE_BLOCK, steps)
            for i, rg in cam_rng.items():
                zbuf[i] = rg.standard_normal(3 * (z1 - z0)).tolist()
        jz = 3 * (k - z0)
        for i, a, others, ctl, ask in followers:
            # -- camera: the anchor's patch (all robots as they are at t), taken only
            # while the controller reads it (``uses_camera``, as the physics engine)
            if ask and not ctl.uses_camera:
                continue
            x, y, th = true[i]
            ax, ay, ath = true[a]
            ca, sa = ct[a], st[a]
            px, py = ax + ca * PATCH_X, ay + sa * PATCH_X
            c, s = ct[i], st[i]
            cx, cy = x + c * cam_x, y + s * cam_x
            dx, dy = px - cx, py - cy
            dist = hypot(dx, dy)
            if not r_min <= dist <= r_max:
                continue
            ang = (atan2(dy, dx) - th - pan[i] + pi) % two_pi - pi
            if abs(ang) > half_fov - atan(half_w / dist):
                continue
            if dx * ca + dy * sa < cos_facing * dist:
                continue
            # occlusion: does the segment camera → patch pass within radius of a robot?
            blocked = False
            L2 = dx * dx + dy * dy
            for j in others:
                qx, qy, _ = true[j]
                u = ((qx - cx) * dx + (qy - cy) * dy) / L2 if L2 > 0 else 0.0
                u = 0.0 if u < 0 else (1.0 if u > 1 else u)
                ex, ey = cx + u * dx - qx, cy + u * dy - qy
                if ex * ex + ey * ey < r2:
                    blocked = True
                    break
            if blocked or (obstacles and ray_cast(cx, cy, atan2(dy, dx), obstacles)[0] < dist):
                continue
            zb = zbuf[i]
            bx, by = px - x, py - y
            rng = hypot(bx, by)
            r_std = r_rel * rng * dist ** r_exp
            rng_m = rng + r_std * zb[jz]
            rng_m = rng_m if rng_m > 0.0 else 0.0  # max(0.0, ·)
            brg_m = (atan2(by, bx) - th + b_std * zb[jz + 1] + pi) % two_pi - pi
            rel = (None if h_std is None
                   else (ath - th + h_std * zb[jz + 2] + pi) % two_pi - pi)
            # finite and >= 0 by construction: skip PatchEstimate's checks and its frozen
            # __setattr__ (a quarter of the camera's cost)
            pe = new_patch(PatchEstimate)
            d = pe.__dict__
            d["t"], d["range"], d["bearing"], d["range_std"] = t, rng_m, brg_m, r_std
            d["bearing_std"], d["range_valid"], d["rel_heading"] = b_std, True, rel
            patches[i] = pe
            seen[i] = True
        flat_seen += seen
        # every robot senses at the same instant t, then moves for dt: robot i's motion
        # changes only its own pose, which no later robot of this step senses
        t1 = t + dt
        for i, ctl_step, mode_log, head_log, box, nz, sigma, ntau in rows:
            x, y, th = true[i]
            c, s = ct[i], st[i]
            # -- IR --------------------------------------------------------------------
            if obstacles:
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
            v0, w0 = twist = vel[i]
            p, pv = head[i]
            obs = Observation(t, odo[i], twist, patches[i],
                              tuple(box) if box else (), ir, p)
            if box:
                box.clear()
            cmd = ctl_step(t, obs)
            mode_log[k] = cmd.mode
            head_log[k] = cmd.head
            vc, wc, tp = cmd.v, cmd.omega, cmd.pan  # Limits.clip, inlined
            vc = v_lo if vc < v_lo else (v_hi if vc > v_hi else vc)
            wc = -w_hi if wc < -w_hi else (w_hi if wc > w_hi else wc)
            flat_cmd += (vc, wc)
            # -- head (head.limit_motion_joint on pan_sub steps: head_substeps) ---------
            tp = pl_lo if tp < pl_lo else (pl_hi if tp > pl_hi else tp)
            if p != tp or pv != 0.0:
                e = tp - p
                if pv == 0.0 and -rest_land < e < rest_land:
                    p, pv = tp, 0.0  # what the loop gives: it lands (rest_landing_bound)
                else:
                    p, pv, _ = head_substeps(p, pv, tp, pan_v, pan_a, pan_h, pan_sub)
                pan[i] = p
                head[i] = (p, pv)
            # -- motion ----------------------------------------------------------------
            v1 = vc + (v0 - vc) * a_v
            w1 = wc + (w0 - wc) * a_v
            dv, dw = v1 - v0, w1 - w0  # abs(dv) > dv_max, as two comparisons
            if dv > dv_max or dv < -dv_max or dw > dw_max or dw < -dw_max:
                v1 = v0 + max(-dv_max, min(dv_max, v1 - v0))
                w1 = w0 + max(-dw_max, min(dw_max, w1 - w0))
                vm, wm = 0.5 * (v0 + v1), 0.5 * (w0 + w1)
            else:
                vm = vc + (v0 - vc) * mean_k
                wm = wc + (w0 - wc) * mean_k
            vel[i] = (v1, w1)
            if sigma:
                hi, lo, sv, sw = fac[i]
                if t1 > hi or t < lo:
                    kk = nz.interval(t)
                    if kk == nz.interval(t1):
                        sv, sw = nz.factors(t)
                        hi = (kk + 1) * ntau - nz.phase
                        fac[i] = (hi, hi - ntau, sv, sw)
                    else:  # the step straddles an edge: its exact mean
                        sv, sw = _mean_factors(nz, t, t1)
                        fac[i] = (-INF, -INF, sv, sw)
                vv, ww = vm * sv, wm * sw
            else:
                vv, ww = vm, wm
            # exact arcs at constant twist (geometry.exp_twist, inlined): true, then odometry
            eth = ww * dt
            if -1e-9 < eth < 1e-9:
                ex, ey = vv * dt * (1.0 - eth * eth / 6.0), vv * dt * eth * 0.5
            else:
                r = vv / ww
                ex, ey = r * sin(eth), r * (1.0 - cos(eth))
            th = (th + eth + pi) % two_pi - pi
            true[i] = pose = (x + (c * ex - s * ey), y + (s * ex + c * ey), th)
            ct[i], st[i] = cos(th), sin(th)
            x, y, th = odo[i]
            eth = wm * dt
            if -1e-9 < eth < 1e-9:
                ex, ey = vm * dt * (1.0 - eth * eth / 6.0), vm * dt * eth * 0.5
            else:
                r = vm / wm
                ex, ey = r * sin(eth), r * (1.0 - cos(eth))
            c, s = cos(th), sin(th)
            odo[i] = odom = (x + (c * ex - s * ey), y + (s * ex + c * ey),
                             (th + eth + pi) % two_pi - pi)
            flat_true += pose
            flat_odo += odom
    T = np.arange(N) * dt
    TRUE = _floats(flat_true).reshape(N, n, 3).transpose(1, 0, 2).copy()
    ODO = _floats(flat_odo).reshape(N, n, 3).transpose(1, 0, 2).copy()
    CMD = np.zeros((n, N, 2))
    if steps:
        CMD[:, :steps] = _floats(flat_cmd).reshape(steps, n, 2).transpose(1, 0, 2)
    SEEN = np.zeros((n, N), dtype=bool)
    SEEN[:, :steps] = np.array(flat_seen, dtype=bool).reshape(steps, n).T
    leader = team[formation.leader]
    return FormationLog(formation, course, controller, dt, T, TRUE, ODO, CMD, modes, heads,
                        SEEN, team, list(leader.leg_ends), seen_ob, touched,
                        (bus.sent, bus.dropped), ir_hits)
