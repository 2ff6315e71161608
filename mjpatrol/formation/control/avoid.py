"""A follower's step-around-and-rejoin behaviour (issue #12; the seed's followers must
"recognise" obstacles in their path, §9.3.1, and the chapter's aim is to hit fewer).

The follower acts only on what it senses: an IR range along a known head direction gives
a hit point in its body frame, and its own odometry pose places that point in its odometry
frame. Behaviour, as a small state machine that shifts the follower's formation slot
sideways (the formation controller keeps driving to the shifted slot, so no second motion
controller is needed):

``follow``
    No obstacle in the path: lateral offset 0.
``avoid``
    Entered when a hit lies *in the path*: ahead (0 < x < ``lookahead``) and within the
    body's corridor (|y| < ``body_radius + clearance + half_width``, with ``half_width`` the
    obstacle's assumed half extent beyond the single point a ray sees). Every hit in the
    path widens the known blocked interval [y_lo, y_hi] across the heading of the first
    detection. The follower steps to the side that needs the smaller shift, except that
    the outward side (away from the leader: the slot's own side, ``side_hint``) wins
    unless the inward shift is ``outward_bias`` shorter; it steps far enough that its body
    clears the interval widened by ``half_width`` by ``clearance``. The side is
    reconsidered with every hit until the follower has moved ``commit_shift`` sideways,
    then kept (no dithering). The offset is clipped to ``max_offset``.
``rejoin``
    Once the follower's forward progress along that heading has passed the farthest hit by
    ``half_width * 2 + body_radius``, the offset returns to 0 and the controller drives
    back into the slot; the state is ``follow`` again.

The offset is returned in the follower's heading frame at the first detection (+ left),
which in formation is the leader's frame up to the heading error: a controller adds it to
the slot's lateral coordinate.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from mjpatrol.core.geometry import Pose, compose, from_frame
from mjpatrol.formation.control.predict import HEAD_REACH, Teammates, near_body
from mjpatrol.formation.courses import BODY_RADIUS
from mjpatrol.formation.interface import (
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Command,
    Controller,
    Observation,
)
from mjpatrol.formation.shape import PATCH_X


@dataclass(frozen=True)
class StepAroundConfig:
    body_radius: float = BODY_RADIUS
    clearance: float = 0.06  # m between body and (assumed) obstacle edge
    half_width: float = 0.10  # m the obstacle is assumed to extend beyond a hit point
    lookahead: float = 1.0  # m: hits farther ahead are not yet in the path
    outward_bias: float = 0.05  # m: the outward side wins unless the other is this shorter
    max_offset: float = 0.45  # m
    commit_shift: float = 0.04  # m moved sideways after which the chosen side is kept


@dataclass
class StepAround:
    """State of one follower's avoidance. ``side_hint`` is +1 for a left follower (steps
    left on ties), -1 for a right one."""

    config: StepAroundConfig = StepAroundConfig()
    side_hint: int = 1
    state: str = "follow"
    side: int = 0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # pose at the first detection
    y_lo: float = math.inf
    y_hi: float = -math.inf
    x_far: float = -math.inf
    avoided: int = 0  # completed step-arounds

    def _to_frame(self, px: float, py: float) -> tuple[float, float]:
        ox, oy, oth = self.origin
        c, s = math.cos(oth), math.sin(oth)
        dx, dy = px - ox, py - oy
        return dx * c + dy * s, -dx * s + dy * c

    def observe(self, pose: tuple[float, float, float], hit_x: float, hit_y: float) -> bool:
        """A ray hit at (hit_x, hit_y) in the body frame, pose = odometry (x, y, theta).
        Returns True when the hit is in the path (and the follower avoids)."""
        cfg = self.config
        corridor = cfg.body_radius + cfg.clearance + cfg.half_width
        if self.state == "follow":
            if not (0.0 < hit_x < cfg.lookahead and abs(hit_y) < corridor):
                return False
            self.state, self.origin = "avoid", pose
            self.y_lo, self.y_hi, self.x_far = math.inf, -math.inf, -math.inf
            self.side = 0
        # the hit in the frame of the first detection
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        fx, fy = self._to_frame(x + c * hit_x - s * hit_y, y + s * hit_x + c * hit_y)
        here_x, here_y = self._to_frame(x, y)
        if not (fx - here_x < cfg.lookahead and abs(fy) < corridor):
            return False  # not in the corridor of the original path
        self.y_lo, self.y_hi = min(self.y_lo, fy), max(self.y_hi, fy)
        self.x_far = max(self.x_far, fx)
        if abs(here_y) < cfg.commit_shift:  # still on its line: the side may change
            reach = cfg.half_width + cfg.body_radius + cfg.clearance
            shift_left = self.y_hi + reach  # centre here clears the interval on its left
            shift_right = reach - self.y_lo
            out = 1 if self.side_hint >= 0 else -1
            shift_out, shift_in = (
                (shift_left, shift_right) if out > 0 else (shift_right, shift_left)
            )
            self.side = out if shift_in > shift_out - cfg.outward_bias else -out
        return True

    def in_path(self, hit_x: float, hit_y: float) -> bool:
        """Would a hit at (hit_x, hit_y) (body frame) start a step-around now?"""
        cfg = self.config
        corridor = cfg.body_radius + cfg.clearance + cfg.half_width
        return self.state == "follow" and 0.0 < hit_x < cfg.lookahead and abs(hit_y) < corridor

    def offset(self) -> float:
        """The lateral slot offset now (m, + left in the frame of the first detection)."""
        if self.state != "avoid":
            return 0.0
        cfg = self.config
        if self.side > 0:
            off = self.y_hi + cfg.half_width + cfg.body_radius + cfg.clearance
        else:
            off = self.y_lo - cfg.half_width - cfg.body_radius - cfg.clearance
        off = max(0.0, off) if self.side > 0 else min(0.0, off)
        return float(min(max(off, -cfg.max_offset), cfg.max_offset))

    def update(self, pose: tuple[float, float, float]) -> float:
        """Advance with the odometry pose; return the offset to apply now."""
        if self.state == "avoid":
            here_x, _ = self._to_frame(pose[0], pose[1])
            cfg = self.config
            if here_x > self.x_far + 2 * cfg.half_width + cfg.body_radius:
                self.state = "follow"
                self.avoided += 1
                return 0.0
        return self.offset()


#: Distance (m) from a teammate's predicted body axis within which an IR return is taken
#: for that teammate outright: half the body's width (about 0.09 m) plus what a fresh
#: prediction may be off by (latency, the two odometries' drift since the last visual fix).
TEAMMATE_MARGIN = 0.20
#: How fast (m/s) that margin grows while the prediction runs open loop (no visual fix),
#: capped at TEAMMATE_MARGIN_MAX so that an obstacle beside a teammate stays an obstacle.
TEAMMATE_DRIFT = 0.01
TEAMMATE_MARGIN_MAX = 0.40
#: The prediction's stated uncertainty (m): how far from its predicted axis a return off
#: the teammate may lie. A return there may be the teammate or an obstacle beside it, and
#: only the motion test (:class:`StaticTest`) tells them apart. It is UNCERTAIN_BASE (half
#: the body's width, 0.1, plus what a fresh prediction is off by), grown by
#: UNCERTAIN_DRIFT per second of open-loop age, plus FORMATION_ALLOWANCE for a follower
#: placed by its formation slot (its own formation error, which nobody measures), at most
#: UNCERTAIN_MAX. A stated model, measured once against ground truth (as the camera noise
#: was): on the kinematic Fig. 9.5 course at 20 % noise the anchor's prediction is off by
#: at most about 0.25 + 0.06 m/s x age (99th percentile, ages up to 12 s). A follower
#: placed by its slot is off by 0.12-0.36 m (median) to 0.4-0.6 m (90th percentile) more;
#: the allowance takes the lower figure, since with 0.5 m nearly every pole in a
#: follower's path is "perhaps the other follower" and waits for the motion test.
UNCERTAIN_BASE = 0.35
UNCERTAIN_DRIFT = 0.06
FORMATION_ALLOWANCE = 0.30
UNCERTAIN_MAX = 1.5


@dataclass(frozen=True)
class StaticTestConfig:
    tol: float = 0.10  # m: two returns this close are the same surface
    length: float = HEAD_REACH - PATCH_X  # m: a teammate's body, rear patch to head
    min_speed: float = 0.03  # m/s: a teammate slower than this cannot be told by motion
    memory: float = 5.0  # s of returns kept


@dataclass
class StaticTest:
    """The motion test: the course's obstacles stand still, teammates walk. A still
    surface's IR hit points stay put in the follower's odometry frame (up to its own
    drift); a teammate's move on with it. A return is *static* when an earlier one lies
    within ``tol`` of it and is old enough that every teammate it might be has walked
    off its earlier footprint since: (``length`` + ``tol``) / speed. Anything younger
    could be two points of one moving body (its side slides along itself). A return
    within ``tol`` of one found static is on the same still surface. Near a teammate
    slower than ``min_speed`` nothing is static: motion cannot tell them apart."""

    config: StaticTestConfig = StaticTestConfig()
    points: deque[tuple[float, float, float]] = dataclasses.field(default_factory=deque)

    #: returns found static (t, x, y): a later return within ``tol`` of one is on the same
    #: still surface and needs no second wait
    still: deque[tuple[float, float, float]] = dataclasses.field(default_factory=deque)

    def add(self, t: float, x: float, y: float) -> None:
        """Remember a return at (x, y) (odometry frame) seen at ``t``."""
        self.points.append((t, x, y))
        for q in (self.points, self.still):
            while q and t - q[0][0] > self.config.memory:
                q.popleft()

    def static(self, t: float, x: float, y: float, velocities: list[tuple[float, float]]) -> bool:
        """Is a return at (x, y) now the same still surface as an earlier one, given the
        velocities of the teammates it might be?"""
        cfg = self.config
        need = 0.0
        for vx, vy in velocities:
            speed = math.hypot(vx, vy)
            if speed < cfg.min_speed:
                return False
            need = max(need, (cfg.length + cfg.tol) / speed)
        tol2 = cfg.tol * cfg.tol
        if any((x - qx) ** 2 + (y - qy) ** 2 < tol2 for _, qx, qy in self.still):
            return True  # on a surface already found still
        for tq, qx, qy in self.points:
            if t - tq < need:
                return False  # the rest are newer
            if (x - qx) ** 2 + (y - qy) ** 2 < tol2:
                self.still.append((t, x, y))
                return True
        return False


@dataclass(frozen=True)
class Mate:
    """A teammate as the follower predicts it: ``pose`` (own odometry frame), the
    ``margin`` within which a return is taken for it, the ``radius`` within which a
    return may be it (its stated uncertainty) and its ``velocity`` (m/s, odometry frame)."""

    pose: Pose
    margin: float
    radius: float
    velocity: tuple[float, float]


def _slot_of(ctl: Any) -> Any:
    """The formation slot of a follower controller (its visual or communication part)."""
    for part in ("visual", "comm"):
        inner = getattr(ctl, part, None)
        if inner is not None and hasattr(inner, "slot"):
            return inner.slot
    return None


#: IR order in ``Observation.ir`` (near, far, chest) and whether each turns with the head.
IR_PANNED = (True, True, False)


@dataclass(frozen=True)
class LookConfig:
    """The follower's model of its look at the IR spot (:mod:`mjpatrol.vision.spot`), a
    calibration of its own camera, not the world's noise: ``found``, the chance that a
    frame shows a teammate where the ray met one, and ``false``, where it met an obstacle
    (measured on physics frames: docs/formations.md, "Looking at the IR spot"). A
    step-around starts once the looks at a surface weigh as much as ``looks`` frames
    showing no teammate: each such frame multiplies the odds of an obstacle by
    (1 - false) / (1 - found), each frame showing a teammate by false / found. Looks count
    when they lie within ``tol`` m of the return (the same surface, in the follower's
    odometry frame: a pole's assumed half width each side, 0.10 m, plus drift) and at most
    ``memory`` s old: longer than the scanning head's half period (2 s), so the scan's
    next pass over a pole adds its look."""

    found: float = 0.83
    false: float = 0.007
    looks: int = 2
    memory: float = 2.5
    tol: float = 0.25


@dataclass
class LookEvidence:
    """The looks at the returns of one follower and what they weigh: a sequential
    probability-ratio test of "obstacle" against "teammate" per surface
    (:class:`LookConfig`). One wrong look cannot start a step-around, and a teammate seen
    at a surface outweighs several frames that missed it."""

    config: LookConfig = LookConfig()
    #: (t, x, y, shows a teammate) of the looks at returns (odometry frame)
    looks: deque[tuple[float, float, float, bool]] = dataclasses.field(default_factory=deque)

    def __post_init__(self) -> None:
        cfg = self.config
        # log-odds of an obstacle a look adds: showing no teammate, showing one
        self.clear = math.log((1.0 - cfg.false) / (1.0 - cfg.found))
        self.mate = math.log(cfg.false / cfg.found)

    def add(self, t: float, x: float, y: float, mate: bool) -> None:
        """A look at a return at (x, y) at ``t``."""
        self.looks.append((t, x, y, mate))
        while self.looks and t - self.looks[0][0] > self.config.memory:
            self.looks.popleft()

    def obstacle(self, x: float, y: float) -> bool:
        """Do the looks at the surface at (x, y) make it an obstacle? Per step, one look
        (a teammate shown by any of its rangers wins)."""
        cfg = self.config
        tol2 = cfg.tol * cfg.tol
        steps: dict[float, bool] = {}
        for t, qx, qy, m in self.looks:
            if (x - qx) ** 2 + (y - qy) ** 2 < tol2:
                steps[t] = steps.get(t, False) or m
        weight = sum(self.mate if m else self.clear for m in steps.values())
        return weight >= cfg.looks * self.clear - 1e-9


class AvoidingController:
    """A formation controller with :class:`StepAround` in front of it.

    Each step it turns the follower's own IR ranges (``obs.ir``, along the head pan for
    the head rangers, straight ahead for the chest one) into body-frame hit points, feeds
    them to the step-around state machine, and — while it avoids — shifts the slot the
    inner controller drives to by the lateral offset. The shift is done on what the inner
    controller observes, so any controller works unchanged: its own odometry pose moves by
    -offset across its heading (the communication controller then steers +offset), and the
    patch estimate moves by +offset across the body (the visual controller, which sees the
    leader offset to the side when it stands offset, is told it stands in its slot).

    Teammates (issue 22). IR sees robots as well as obstacles. A return that lies on a
    teammate's body as the follower predicts it (:func:`~mjpatrol.formation.control.
    predict.near_body`, within ``teammate_margin``, which grows while the prediction runs
    open loop: :meth:`_teammates`) is not an obstacle: the anchor where the inner
    controller predicts it (``anchor_estimates(t)``: the patch track and the anchor's
    broadcast), the other followers of the same anchor where the formation puts them
    about it (``teammate_slots``), every other teammate where its own broadcast puts it.
    Such returns are counted in :attr:`ignored`. A return farther off but within a
    teammate's stated uncertainty (the ``uncertain_*`` and ``formation_allowance``
    parameters) counts only once the motion test (:class:`StaticTest`) finds it still;
    until then it is counted in :attr:`moving`. Last, the follower looks: the head camera
    looks where the head rangers do, and a frame that shows a teammate at a return's
    spot (``obs.spot``; the engine takes a frame whenever a head ranger has a return:
    ``looks_at_spot``) makes it a teammate (counted in :attr:`seen`). A step-around
    starts only once the looks at returns on the same surface weigh as much as two frames
    showing no teammate (:class:`LookEvidence`, ``look``). A step without a
    frame (an engine without looks) starts it as before. Each step-around
    that starts is recorded in :attr:`triggers` as
    (t, ranger index) for the judge, who alone knows what the ray hit.
    docs/formations.md, "Teammates and the step-around", gives the rule and why.

    By default only the head rangers count (``use_chest=False``): the seed's followers
    sense obstacles with the head, which visual tracking keeps busy (§9.2.1), and the
    ERS-7's chest ranger looks down at the floor just ahead, too late to step around.
    ``use_chest=True`` models a forward-looking chest ranger instead.
    """

    def __init__(
        self,
        inner: Controller,
        side_hint: int,
        config: StepAroundConfig | None = None,
        head_x: float = IR_HEAD_X,
        use_chest: bool = False,
        teammate_margin: float = TEAMMATE_MARGIN,
        teammate_drift: float = TEAMMATE_DRIFT,
        teammate_margin_max: float = TEAMMATE_MARGIN_MAX,
        teammate_slots: tuple[tuple[float, float], ...] = (),
        uncertain_base: float = UNCERTAIN_BASE,
        uncertain_drift: float = UNCERTAIN_DRIFT,
        formation_allowance: float = FORMATION_ALLOWANCE,
        uncertain_max: float = UNCERTAIN_MAX,
        static_test: StaticTestConfig | None = None,
        look: LookConfig | None = None,
    ) -> None:
        self.inner = inner
        self.avoid = StepAround(config or StepAroundConfig(), side_hint=side_hint)
        self.head_x = head_x
        self.use = (True, True, use_chest)
        self.margin, self.drift = teammate_margin, teammate_drift
        self.margin_max = teammate_margin_max
        self.slots = teammate_slots  # the other followers' slots in the anchor's frame
        self.uncertain = (uncertain_base, uncertain_drift, formation_allowance, uncertain_max)
        self.still = StaticTest(static_test or StaticTestConfig())
        self.detections = 0  # hits that were in the path
        self.ignored = 0  # returns that lay on a teammate as predicted
        self.moving = 0  # returns near a teammate that the motion test did not find static
        self.seen = 0  # returns where the camera showed a teammate
        self.looks = LookEvidence(look or LookConfig())
        self.triggers: list[tuple[float, int]] = []  # (t, ranger) of each step-around's start
        slot = _slot_of(inner)
        self.mates = Teammates(slot.robot, slot.anchor) if slot is not None else None

    @property
    def uses_camera(self) -> bool:  # the step-around shifts the patch, never needs one
        return getattr(self.inner, "uses_camera", True)

    #: a frame whenever a head ranger has a return, to look at its spot (``obs.spot``)
    looks_at_spot = True

    def __getattr__(self, name):  # the inner controller's other attributes (mode, ...)
        if "inner" not in self.__dict__:  # not set yet (copy, unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.__dict__["inner"], name)

    def _teammates(self, t: float, speed: float) -> list[Mate]:
        """Every teammate as predicted now (own odometry frame): the pose, the margin a
        return must lie within to be taken for it (``teammate_margin``, grown by
        ``teammate_drift`` per second since the prediction was last fixed by a visual
        estimate, at most ``teammate_margin_max``), the radius within which a return may
        be it (the prediction's stated uncertainty: ``uncertain_drift`` per second of age,
        plus ``formation_allowance`` for a follower placed by its slot, at most
        ``uncertain_max``) and its velocity: the broadcast speed along the predicted
        heading (the anchor's for the followers of the same anchor, who walk with it), else
        ``speed`` (own: a teammate in formation walks with the follower)."""
        est = getattr(self.inner, "anchor_estimates", None)
        aged = [(p, age, 0.0) for p, age in (est(t) if est is not None else [])]
        # the other followers where the formation puts them about the predicted anchor
        # (their own formation error is what the allowance is for)
        base, drift, allowance, top_u = self.uncertain
        aged += [
            (compose(p, (x, y, 0.0)), age, allowance) for p, age, _ in aged for x, y in self.slots
        ]
        v = speed
        mates = self.mates
        if mates is not None:
            anchor_v = mates.speed(mates.anchor)
            v = anchor_v if anchor_v is not None else speed
        out = []
        m0, rate, top = self.margin, self.drift, self.margin_max
        # one anchor, several estimates: it lies within the freshest one's uncertainty,
        # so the staler ones (and the slots about them) add nothing to where it may be
        freshest = min((age for _, age, _ in aged), default=0.0)
        for p, age, extra in aged:
            margin = min(top, m0 + rate * max(0.0, age))
            radius = margin
            if age <= freshest:
                radius = min(top_u, max(margin, base + drift * max(0.0, age) + extra))
            out.append(Mate(p, margin, radius, (v * math.cos(p[2]), v * math.sin(p[2]))))
        if mates is not None:
            corr = getattr(getattr(self.inner, "comm", None), "correction", (0.0, 0.0, 0.0))
            # every other teammate where its own broadcast puts it (every robot sends its
            # odometry, a step-around's sidestep included): never seen, so the margin is
            # open loop since 0; the stated uncertainty is that of a follower placed by
            # its slot (base + allowance), not the two odometries' drift since 0, which
            # grows past the spacing of the formation (1.5 m at 20 s) and would make every
            # obstacle in a follower's path wait for the motion test
            for r, p in mates.others_by_robot(t, corr):
                vr = mates.speed(r) or 0.0
                margin = min(top, m0 + rate * t)
                vel = (vr * math.cos(p[2]), vr * math.sin(p[2]))
                out.append(Mate(p, margin, max(margin, base + allowance), vel))
        return out

    def _static(self, t: float, wx: float, wy: float, mates: list[Mate]) -> bool | None:
        """Is a return at (wx, wy) (odometry frame) an obstacle? None: it lies on a
        teammate as predicted; True: it lies near no teammate's stated uncertainty, or the
        motion test finds it static; False: it may be a teammate and has not (yet) been
        seen to stand still."""
        if any(near_body(wx, wy, m.pose, m.margin) for m in mates):
            return None
        near = [m.velocity for m in mates if near_body(wx, wy, m.pose, m.radius)]
        return not near or self.still.static(t, wx, wy, near)

    def step(self, t: float, obs: Observation) -> Command:
        pose = obs.pose
        if self.mates is not None:
            self.mates.receive(obs.messages)
        mates: list[Mate] | None = None
        spot = getattr(obs, "spot", ())  # an observation without looks: ()
        for i, (rng, panned, (lo, hi), use) in enumerate(
            zip(obs.ir, IR_PANNED, IR_RANGES, self.use)
        ):
            if not use or not lo <= rng < hi:  # unused, or outside its validity window
                continue
            ang = obs.pan if panned else 0.0
            x0 = self.head_x if panned else IR_CHEST_X
            hx, hy = x0 + rng * math.cos(ang), rng * math.sin(ang)
            if mates is None:
                twist = getattr(obs, "twist", None)  # own odometry's (v, ω)
                v = twist[0] if twist and math.isfinite(twist[0]) else 0.0
                mates = self._teammates(t, v)
            wx, wy = from_frame(pose, hx, hy)
            static = self._static(t, wx, wy, mates)
            if static is None:  # taken for a teammate: no evidence of a still surface
                self.ignored += 1
                continue
            seen = spot[i] if panned and i < len(spot) else None
            looked = bool(spot) and panned
            if looked:  # every look weighs, in the path or not yet
                self.looks.add(t, wx, wy, bool(seen))
            if seen:  # the camera shows a teammate there: not a still surface either
                self.seen += 1
                continue
            self.still.add(t, wx, wy)
            if not static:
                self.moving += 1
                continue
            if looked and self.avoid.in_path(hx, hy) and not self.looks.obstacle(wx, wy):
                continue
            before = self.avoid.state
            if self.avoid.observe(pose, hx, hy):
                self.detections += 1
                if before == "follow":
                    self.triggers.append((t, i))
        off = self.avoid.update(pose)
        if off != 0.0:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            shifted = (pose[0] + s * off, pose[1] - c * off, pose[2])  # pose - R(θ)(0, off)
            patch = obs.patch
            if patch is not None:
                px, py = patch.xy
                py += off
                patch = dataclasses.replace(
                    patch, range=math.hypot(px, py), bearing=math.atan2(py, px)
                )
            obs = dataclasses.replace(obs, pose=shifted, patch=patch)
        return self.inner.step(t, obs)
