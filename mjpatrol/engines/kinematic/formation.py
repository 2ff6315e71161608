"""Kinematic formation engine: unicycles, a synthetic head camera, IR ray casts
(docs/formations.md, "Kinematic engine"). The same controllers as physics
(:mod:`mjpatrol.formation`), the same motion noise (:class:`~mjpatrol.locomotion.noise.
MotionNoise`); ground truth only for the log.

Each control step (``dt``, default 0.1 s = 10 Hz) at time t, as
:func:`mjpatrol.formation.loop.run_loop` runs it on a :class:`KinematicWorld`:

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

Looking at the IR spot (docs/formations.md, "Looking at the IR spot"): a frame, taken
for the patch or for the look (``looks_at_spot``, while a head ranger has a return),
reports per head ranger with a valid
return whether it shows a teammate there (``Observation.spot``). The kinematic camera has
no pixels, so this is a stated model of the physics camera's judgement
(:mod:`mjpatrol.vision.spot` on rendered frames): it shows a teammate with probability
``CameraParams.spot_found`` where the head ray met a robot first and ``spot_false`` where
it met an obstacle, measured on physics frames. Step k's draw is number k of the
follower's own stream, taken or not.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import atan, atan2, cos, hypot, sin, sqrt
from statistics import NormalDist
from typing import Any

import numpy as np

from mjpatrol.core.bus import Bus, Message
from mjpatrol.core.errors import UserError
from mjpatrol.core.geometry import Pose, wrap
from mjpatrol.core.variation import Draws
from mjpatrol.engines.kinematic.variation import GainedMotion, ScaledCameraNoise, stride_gains
from mjpatrol.formation.interface import (
    DEFAULT_LIMITS,
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Limits,
    Observation,
    head_return,
)
from mjpatrol.formation.late_start import late_start
from mjpatrol.formation.log import FormationLog, GroundTruth, LogRecorder
from mjpatrol.formation.loop import Actuation, Stepped, drained, loop_steps
from mjpatrol.formation.route import Circle, Rect, Route, ray_cast, ray_circle
from mjpatrol.formation.shape import PATCH_X, Formation
from mjpatrol.formation.team import build_team, start_poses
from mjpatrol.locomotion.head import HEAD_MAX_ACCEL, HEAD_MAX_SPEED, PAN_LIMIT
from mjpatrol.locomotion.noise import DEFAULT_CORRELATION_TIME, MotionNoise
from mjpatrol.vision.estimate import PatchEstimate

INF = math.inf
#: Heights (m) of the level IR rays: head rangers (issue #10: about 0.20 m with the head
#: level) and the chest ranger.
IR_HEAD_Z = 0.20
IR_CHEST_Z = 0.10
#: control steps of camera noise drawn at a time: a follower's three standard normals of
#: step k (range, bearing, relative heading) are numbers 3k, 3k + 1, 3k + 2 of its own stream
NOISE_BLOCK = 1024
NO_IR = (INF, INF, INF)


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
    #: the look at the IR spot: P(shows a teammate) where the head ray met a robot, and
    #: where it met an obstacle (the physics camera's rates: docs/formations.md)
    spot_found: float = 0.83
    spot_false: float = 0.007

    def __post_init__(self) -> None:
        # bad noise settings fail here, once, rather than in the first frame's estimate
        stds = (self.range_rel_std, self.bearing_std, self.rel_heading_std)
        if not all(s is None or (math.isfinite(s) and s >= 0.0) for s in stds):
            raise ValueError("camera noise deviations must be finite and >= 0")
        if not math.isfinite(self.range_exponent):
            raise ValueError("camera range_exponent must be finite")
        if not (0.0 <= self.spot_found <= 1.0 and 0.0 <= self.spot_false <= 1.0):
            raise ValueError("camera spot_found and spot_false must be probabilities")


def head_substeps(
    p: float, pv: float, tp: float, speed: float, accel: float, h: float, n: int
) -> tuple[float, float, int]:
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
        acc = (sign * min(speed, want) - pv) / h
        acc = max(-accel, min(accel, acc))
        pv = pv + acc * h
        nxt = p + pv * h
        if not sign * (tp - nxt) > 0.0:
            return tp, 0.0, k + 1
        p = nxt
    return p, pv, n + 1


@functools.lru_cache(maxsize=16)
def rest_landing_bound(
    speed: float, accel: float, h: float, n: int, spare: int = 2, grid: int = 4000
) -> float:
    """A distance E below which a head at rest lands on its target within the ``n``
    sub-steps of a control step, so that the step's result is (target, 0) without the
    loop: the largest of ``grid`` distances up to ``speed`` × n h such that it and every
    smaller one land in at most n - ``spare`` sub-steps (a margin: a move's landing
    sub-step grows with its length, and rounding shifts it by a sub-step at most near
    the grid's thresholds; tests/engines/kinematic/test_formation_head.py checks random
    moves of any start pan). 0.0 when none does."""
    bound = 0.0
    top = speed * n * h  # no move longer than this can land within the step
    for j in range(1, grid + 1):
        e = top * j / grid
        if head_substeps(0.0, 0.0, e, speed, accel, h, n)[2] > n - spare:
            break
        bound = e
    return bound


def overlaps(x: float, y: float, radius: float, ob: Circle | Rect) -> bool:
    """Does the disk (x, y, radius) touch obstacle ob?"""
    if isinstance(ob, Circle):
        return hypot(x - ob.x, y - ob.y) < radius + ob.r
    c, s = cos(ob.yaw), sin(ob.yaw)
    px, py = c * (x - ob.cx) + s * (y - ob.cy), -s * (x - ob.cx) + c * (y - ob.cy)
    qx = max(-ob.hx, min(ob.hx, px))
    qy = max(-ob.hy, min(ob.hy, py))
    return hypot(px - qx, py - qy) < radius


def arc(pose: Pose, v: float, w: float, dt: float) -> Pose:
    """``pose`` after ``dt`` s at the constant body twist (v, w): the exact SE(2) arc,
    ``pose`` ⊕ :func:`~mjpatrol.core.geometry.exp_twist` (its formula, written out: the
    engine's most frequent call)."""
    x, y, th = pose
    eth = w * dt
    if -1e-9 < eth < 1e-9:  # second-order series of sin(a)/a and (1 - cos a)/a
        ex, ey = v * dt * (1.0 - eth * eth / 6.0), v * dt * eth * 0.5
    else:
        r = v / w
        ex, ey = r * sin(eth), r * (1.0 - cos(eth))
    c, s = cos(th), sin(th)
    return x + (c * ex - s * ey), y + (s * ex + c * ey), wrap(th + eth)


@dataclass(frozen=True)
class MotionStep:
    """The motion model over one control step ``dt`` (from :class:`MotionParams`).

    lag: the first-order lag's decay over the step, exp(-dt/τ); mean_lag: the share of
    the speed change still ahead on average over the step, τ (1 - lag) / dt, so that the
    step's mean twist is command + (start - command) × mean_lag; dv_max, dw_max: the
    largest twist change in one step; the head moves in ``pan_substeps`` sub-steps of
    ``pan_h`` s, and from rest lands within the step on any target nearer than
    ``rest_land`` (:func:`rest_landing_bound`)."""

    dt: float
    lag: float
    mean_lag: float
    dv_max: float
    dw_max: float
    pan_speed: float
    pan_accel: float
    pan_substeps: int
    pan_h: float
    rest_land: float

    @classmethod
    def of(cls, motion: MotionParams, dt: float) -> MotionStep:
        lag = math.exp(-dt / motion.tau) if motion.tau > 0 else 0.0
        mean_lag = motion.tau * (1 - lag) / dt if motion.tau > 0 else 0.0
        n = max(1, int(round(dt / motion.pan_dt)))
        h = dt / n
        return cls(
            dt,
            lag,
            mean_lag,
            motion.accel * dt,
            motion.yaw_accel * dt,
            motion.pan_speed,
            motion.pan_accel,
            n,
            h,
            rest_landing_bound(motion.pan_speed, motion.pan_accel, h, n),
        )


class Unicycle:
    """One robot: its true pose, its odometry pose, the executed twist (which odometry
    measures), its head pan and pan rate, and its motion noise.

    Each step the twist follows the command through the first-order lag of
    :class:`MotionStep`; the true motion is the step's mean twist times the motion-noise
    factors (s_v, s_w) of the step, odometry integrates it without them; both as exact
    arcs (:func:`arc`)."""

    __slots__ = ("true", "odom", "v", "w", "pan", "pan_rate", "noise", "ideal")

    def __init__(
        self, true: Pose, odom: Pose, speed: float, noise: MotionNoise, ideal: bool = False
    ) -> None:
        self.true, self.odom = true, odom
        self.v, self.w = speed, 0.0
        self.pan = self.pan_rate = 0.0
        self.noise = noise
        self.ideal = ideal  # odometry "ideal": the true pose (a ground-truth diagnostic)

    def move(self, m: MotionStep, t: float, vc: float, wc: float, pan: float) -> None:
        """Carry out the command (vc, wc) with the head's target ``pan`` from t to t + dt."""
        # the head: time-optimal toward its target within the pan limits (a short move
        # from rest lands at once)
        pan = -PAN_LIMIT if pan < -PAN_LIMIT else (PAN_LIMIT if pan > PAN_LIMIT else pan)
        if self.pan != pan or self.pan_rate != 0.0:
            if self.pan_rate == 0.0 and abs(pan - self.pan) < m.rest_land:
                self.pan = pan
            else:
                self.pan, self.pan_rate, _ = head_substeps(
                    self.pan, self.pan_rate, pan, m.pan_speed, m.pan_accel, m.pan_h, m.pan_substeps
                )
        # the twist: the first-order lag toward the command, its change clipped to the
        # acceleration limits where the lag would be faster (the mean is then the midpoint)
        v0, w0 = self.v, self.w
        v1 = vc + (v0 - vc) * m.lag
        w1 = wc + (w0 - wc) * m.lag
        if abs(v1 - v0) > m.dv_max or abs(w1 - w0) > m.dw_max:
            v1 = v0 + max(-m.dv_max, min(m.dv_max, v1 - v0))
            w1 = w0 + max(-m.dw_max, min(m.dw_max, w1 - w0))
            vm, wm = 0.5 * (v0 + v1), 0.5 * (w0 + w1)
        else:
            vm, wm = vc + (v0 - vc) * m.mean_lag, wc + (w0 - wc) * m.mean_lag
        self.v, self.w = v1, w1
        # the motion at the step's mean twist: true (times the noise factors) and believed
        sv, sw = self.noise.step_factors(t, t + m.dt)
        self.true = arc(self.true, vm * sv, wm * sw, m.dt)
        self.odom = self.true if self.ideal else arc(self.odom, vm, wm, m.dt)


class CameraNoise:
    """One follower's camera noise: the ``per_step`` standard normals of control step k
    (by default three: range, bearing, relative heading) are numbers per_step·k onwards
    of its own stream (drawn :data:`NOISE_BLOCK` steps at a time), whether or not a frame
    is taken."""

    def __init__(self, rng: np.random.Generator, per_step: int = 3) -> None:
        self.rng = rng
        self.per_step = per_step
        self.first = 0  # the step of the block's first three numbers
        self.end = 0  # the step after the block's last
        # the block, flat: one list of floats, not one list a step (a third faster to
        # draw, and nothing for the garbage collector to walk)
        self.block: list[float] = []

    def normals(self, k: int) -> list[float]:
        """Step k's normals (range, bearing, relative heading by default)."""
        n = self.per_step
        while k >= self.end:  # steps only go forward
            self.first = self.end
            self.end += NOISE_BLOCK
            self.block = self.rng.standard_normal(n * NOISE_BLOCK).tolist()
        j = n * (k - self.first)
        return self.block[j : j + n]


def spot_noise(camera_seed: np.random.SeedSequence) -> CameraNoise:
    """A follower's stream for its looks at the IR spot: child 0 of its camera noise's
    seed (made without spawning, so calling twice gives the same stream), so the
    camera's own numbers stay what they were."""
    child = np.random.SeedSequence(camera_seed.entropy, spawn_key=(*camera_seed.spawn_key, 0))
    return CameraNoise(np.random.default_rng(child), per_step=1)


class SpotModel:
    """The followers' looks at their IR spot (:class:`CameraParams` ``spot_found``,
    ``spot_false``): step k's judgement for a follower is its own stream's normal k
    below the quantile of the probability that applies."""

    def __init__(self, params: CameraParams, noise: dict[int, CameraNoise]) -> None:
        # by whether the ray met a robot: a standard normal below it has that probability
        self.quantile = tuple(
            INF if p >= 1.0 else (-INF if p <= 0.0 else NormalDist().inv_cdf(p))
            for p in (params.spot_false, params.spot_found)
        )
        self.noise = noise

    def judge(self, k: int, robot: int, ranges: Sequence[float], met_robot: bool) -> tuple:
        """(near, far) judgements of ``robot``'s frame at step k: None for a ranger
        without a valid return; one ray, so one judgement for both."""
        seen = self.noise[robot].normals(k)[0] < self.quantile[met_robot]
        return tuple(None if r == INF else seen for r in ranges[:2])


class SyntheticCamera:
    """The followers' head cameras (:class:`CameraParams`): each sees its anchor's patch
    within the field of view and range limits, facing the camera, not hidden by another
    robot or an obstacle; range and bearing with Gaussian noise."""

    def __init__(
        self,
        params: CameraParams,
        n: int,
        anchor: dict[int, int],
        noise: dict[int, CameraNoise],
        radius: float,
        obstacles: tuple[Circle | Rect, ...],
    ) -> None:
        self.p = params
        self.r2, self.obstacles = radius * radius, obstacles
        self.half_fov = 0.5 * params.fov
        self.cos_facing = cos(params.facing)
        # per follower (of ``n`` robots): its anchor, the robots that may stand between
        # them, its noise
        self.followers = {
            i: (a, [j for j in range(n) if j not in (i, a)], noise[i]) for i, a in anchor.items()
        }

    def frame(
        self, k: int, t: float, robot: int, poses: Sequence[Pose], pan: float
    ) -> PatchEstimate | None:
        """``robot``'s frame at step k (time t; ``poses``: every robot's true pose, ``pan``:
        its head pan): the estimate of its anchor's patch, or None when not seen."""
        p = self.p
        a, others, noise = self.followers[robot]
        x, y, th = poses[robot]
        ax, ay, ath = poses[a]
        ca, sa = cos(ath), sin(ath)
        px, py = ax + ca * PATCH_X, ay + sa * PATCH_X  # the patch
        cx, cy = x + cos(th) * p.x, y + sin(th) * p.x  # the camera
        dx, dy = px - cx, py - cy
        dist = hypot(dx, dy)
        if not p.range_min <= dist <= p.range_max:
            return None
        direction = atan2(dy, dx)  # of the patch from the camera
        if abs(wrap(direction - th - pan)) > self.half_fov - atan(p.half_width / dist):
            return None  # out of the field of view
        if dx * ca + dy * sa < self.cos_facing * dist:
            return None  # the flat patch turned away
        # hidden: the segment camera → patch passes within the body radius of another
        # robot, or meets an obstacle
        L2 = dx * dx + dy * dy
        for j in others:
            qx, qy, _ = poses[j]
            u = ((qx - cx) * dx + (qy - cy) * dy) / L2 if L2 > 0 else 0.0
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)  # the nearest point on it
            ex, ey = cx + u * dx - qx, cy + u * dy - qy
            if ex * ex + ey * ey < self.r2:
                return None
        if self.obstacles and ray_cast(cx, cy, direction, self.obstacles)[0] < dist:
            return None
        z_range, z_bearing, z_heading = noise.normals(k)
        rng = hypot(px - x, py - y)
        range_std = p.range_rel_std * rng * dist**p.range_exponent
        bearing = wrap(atan2(py - y, px - x) - th + p.bearing_std * z_bearing)
        rel = None
        if p.rel_heading_std is not None:
            rel = wrap(ath - th + p.rel_heading_std * z_heading)
        # finite by construction (a non-finite pose fails the range test above, the
        # noise settings were checked by CameraParams) and range, deviations >= 0
        return PatchEstimate.of_checked(
            t,
            max(0.0, rng + range_std * z_range),
            bearing,
            range_std,
            p.bearing_std,
            True,
            rel,
        )


class IrRangers:
    """Every robot's IR: head rangers (near, far) along the head pan, the chest ranger
    along the body, cast against the obstacles tall enough for each level ray (one lower
    than a ranger's height is invisible to it) and against the other robots' body discs
    (IR sees robots too, as on real ones: issue 22); every valid return (what it came off)
    and every contact with an obstacle go to the ground truth."""

    def __init__(self, obstacles: tuple[Circle | Rect, ...], radius: float, truth: GroundTruth):
        self.obstacles, self.radius, self.truth = obstacles, radius, truth
        # per ranger: the obstacles its level ray can meet, and their course indices
        self.head_idx = [j for j, o in enumerate(obstacles) if o.height >= IR_HEAD_Z]
        self.chest_idx = [j for j, o in enumerate(obstacles) if o.height >= IR_CHEST_Z]
        self.head_obs = tuple(obstacles[j] for j in self.head_idx)
        self.chest_obs = tuple(obstacles[j] for j in self.chest_idx)
        #: per robot, whether its head ray met a robot first at the last sense (ground
        #: truth, for the camera model's look at the IR spot)
        self.head_met_robot: dict[int, bool] = {}

    def _cast(
        self, robot: int, x: float, y: float, heading: float, shapes, poses: Sequence[Pose]
    ) -> tuple[float, int, int]:
        """(distance, obstacle index in ``shapes`` or -1, robot hit or -1) of one ray."""
        d, who = ray_cast(x, y, heading, shapes)
        dx, dy = cos(heading), sin(heading)
        other = -1
        for j, (qx, qy, _) in enumerate(poses):
            if j != robot:
                dr = ray_circle(x, y, dx, dy, Circle(qx, qy, self.radius))
                if dr < d:
                    d, other = dr, j
        return d, (who if other < 0 else -1), other

    def sense(
        self, t: float, robot: int, poses: Sequence[Pose], pan: float
    ) -> tuple[float, float, float]:
        """(near, far, chest) ranges of ``robot`` (``poses``: every robot's true pose)
        with head pan ``pan`` (inf: nothing within a ranger's valid window)."""
        x, y, th = poses[robot]
        c, s = cos(th), sin(th)
        d_head, who, r_head = self._cast(
            robot, x + c * IR_HEAD_X, y + s * IR_HEAD_X, th + pan, self.head_obs, poses
        )
        d_chest, who_c, r_chest = self._cast(
            robot, x + c * IR_CHEST_X, y + s * IR_CHEST_X, th, self.chest_obs, poses
        )
        near, far, chest = (
            d if lo <= d < hi else INF
            for d, (lo, hi) in zip((d_head, d_head, d_chest), IR_RANGES, strict=True)
        )
        self.head_met_robot[robot] = r_head >= 0
        for ranger, rng in ((0, near), (1, far)):
            if rng < INF and r_head >= 0:
                self.truth.saw_robot(t, robot, ranger, r_head)
        if (near < INF or far < INF) and who >= 0:
            self.truth.saw(t, robot, self.head_idx[who], "head")
        if chest < INF:
            if who_c >= 0:
                self.truth.saw(t, robot, self.chest_idx[who_c], "chest")
            else:
                self.truth.saw_robot(t, robot, 2, r_chest)
        for j, ob in enumerate(self.obstacles):
            if overlaps(x, y, self.radius, ob):
                self.truth.touched(robot, j)
        return near, far, chest


class KinematicWorld:
    """The kinematic engine's side of :func:`~mjpatrol.formation.loop.run_loop`: the
    robots, their cameras and IR. ``true`` and ``odom``: every robot's true and odometry
    pose (renewed by each step's motion)."""

    #: cast IR at every step even without obstacles (several units see each other)
    ir_always = False

    def __init__(
        self,
        robots: list[Unicycle],
        camera: SyntheticCamera,
        rangers: IrRangers,
        step: MotionStep,
        spots: SpotModel,
    ) -> None:
        self.robots, self.camera, self.rangers, self.step = robots, camera, rangers, step
        self.spots = spots
        self.cameras = sorted(camera.followers)
        self.true = [r.true for r in robots]
        self.odom = [r.odom for r in robots]
        self.commands: Sequence[Actuation] = ()

    def poses(self) -> tuple[list[Pose], list[Pose]]:
        return self.true, self.odom

    def sense(
        self,
        k: int,
        t: float,
        messages: Sequence[tuple[Message, ...]],
        cameras: Sequence[int],
        looks: Sequence[int] = (),
    ) -> list[Observation]:
        patches: list[PatchEstimate | None] = [None] * len(self.robots)
        for i in cameras:
            patches[i] = self.camera.frame(k, t, i, self.true, self.robots[i].pan)
        rangers = self.rangers
        if not (rangers.obstacles or self.ir_always):  # no IR: nothing to look at either
            return [
                Observation(t, r.odom, (r.v, r.w), patches[i], messages[i], NO_IR, r.pan)
                for i, r in enumerate(self.robots)
            ]
        framed = {*cameras, *looks}
        observations = []
        for i, r in enumerate(self.robots):
            ranges = rangers.sense(t, i, self.true, r.pan)
            spot: tuple = ()
            if i in framed and head_return(ranges):
                spot = self.spots.judge(k, i, ranges, rangers.head_met_robot[i])
            observations.append(
                Observation(t, r.odom, (r.v, r.w), patches[i], messages[i], ranges, r.pan, spot)
            )
        return observations

    def actuate(self, commands: Sequence[Actuation]) -> None:
        self.commands = commands  # carried out by advance

    def advance(self, k: int, t: float) -> None:
        for i, (v, w, cmd) in enumerate(self.commands):
            r = self.robots[i]
            r.move(self.step, t, v, w, cmd.pan)
            self.true[i], self.odom[i] = r.true, r.odom


def formation_kinematic_steps(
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
    motion: MotionParams = MotionParams(),
    camera: CameraParams = CameraParams(),
    limits: Limits = DEFAULT_LIMITS,
    correlation_time: float = DEFAULT_CORRELATION_TIME,
    start_offsets: dict[int, tuple[float, float, float]] | None = None,
    initial_speed: float = 0.0,
    odometry: str = "commanded",
    wrap_follower: Callable[[int, Any], Any] | None = None,
    variation: Draws | None = None,
    **params: Any,
) -> Stepped[FormationLog]:
    """Run one formation for ``duration`` s; ``noise`` in percent (Chapter 9.3.2).
    A generator of the control steps' ticks (:func:`~mjpatrol.formation.loop.loop_steps`);
    :func:`run_formation_kinematic` runs it through and returns the log.

    ``start_offsets``: {robot: (dx, dy, dθ)} added to a robot's TRUE start pose (its
    odometry still starts at the ideal pose: what the robot believes). ``odometry``:
    "commanded" (dead reckoning of the executed twist without the world's noise, the
    default) or "ideal" (the true pose: a ground-truth diagnostic); "legs" needs the
    physics engine. ``initial_speed``:
    every robot starts already walking at this speed. ``wrap_follower(robot, controller)``
    may put a layer in front of each follower's controller (the obstacle step-around of
    :mod:`mjpatrol.formation.control.avoid`). Obstacles with a ``height`` below a ranger's
    height (:data:`IR_HEAD_Z`, :data:`IR_CHEST_Z`) are invisible to its level ray but still
    touched. ``params`` go to the controllers (visual=, comm=, switch=, adaptive=).
    ``variation``: the robots' drawn variation (``kind="legged"``; what applies here:
    :mod:`mjpatrol.engines.kinematic.variation`); None or "none": nominal robots."""
    n = formation.n
    vary = variation if variation is not None and variation.model != "none" else None
    ideal = kinematic_odometry(odometry) == "ideal"
    # one stream per robot's motion noise, per follower's camera noise, and the bus
    kids = np.random.SeedSequence(seed).spawn(2 * n + 1)
    bus_seed = int(np.random.default_rng(kids[2 * n]).integers(2**31))
    bus = Bus(
        n,
        latency=latency if vary is None else vary.added_latency(latency),
        seed=bus_seed,
        drop=drop,
    )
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
        gains = stride_gains(vary)
    starts = start_poses(formation)
    offsets = start_offsets or {}
    robots = []
    for i, (x, y, th) in enumerate(starts):
        dx, dy, dth = offsets.get(i, (0.0, 0.0, 0.0))
        true = (x + dx, y + dy, wrap(th + dth)) if i in offsets else (x, y, th)
        nz = MotionNoise(noise, np.random.default_rng(kids[i]), correlation_time)
        if vary is not None:
            nz = GainedMotion(nz, gains[i], gains[i])
        robots.append(Unicycle(true, (x, y, th), initial_speed, nz, ideal))
    anchor = {sl.robot: sl.anchor for sl in formation.slots}
    cam_noise = {i: CameraNoise(np.random.default_rng(kids[n + i])) for i in anchor}
    spots = SpotModel(camera, {i: spot_noise(kids[n + i]) for i in anchor})
    if vary is not None:
        scales = vary.values("camera_noise")
        cam_noise = {i: ScaledCameraNoise(c, scales[i]) for i, c in cam_noise.items()}
    obstacles = tuple(route.obstacles)
    steps = int(round(duration / dt))
    log = LogRecorder(n, steps)
    world = KinematicWorld(
        robots,
        SyntheticCamera(camera, n, anchor, cam_noise, motion.radius, obstacles),
        IrRangers(obstacles, motion.radius, log.truth),
        MotionStep.of(motion, dt),
        spots,
    )
    yield from loop_steps(world, team, bus, limits, steps, dt, log)
    return log.finish(formation, route, controller, dt, team, bus)


run_formation_kinematic = drained(formation_kinematic_steps, "run_formation_kinematic")


def kinematic_odometry(odometry: str) -> str:
    """The kinematic engine's odometry ``odometry`` ("commanded" or "ideal"; the old name
    "command" is "commanded"); UserError for "legs" (no legs here) or an unknown name."""
    name = {"command": "commanded", "kinematic": "legs"}.get(odometry, odometry)
    if name == "legs":
        raise UserError(
            "--odometry legs needs legs: the kinematic engine has none",
            "use --engine mujoco, or --odometry commanded|ideal",
        )
    if name not in ("commanded", "ideal"):
        raise UserError(f"unknown odometry {odometry!r}", "use commanded, legs or ideal")
    return name
