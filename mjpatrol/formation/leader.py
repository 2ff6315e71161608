"""The formation's leader: walks a :class:`~mjpatrol.formation.course.Course` on its own
odometry, scans for obstacles with its head IR, and steers around what it saw considering
only its own body (seed §9.3.1: "it finds a path around them that considers its own
physical body, rather than the entire team").

Straight legs and waypoint legs are line following (pure pursuit on a point ``lookahead``
ahead on the line, shifted sideways by the avoidance offset); turns are in place at
``course.turn_rate``. Avoidance: every IR hit becomes a point in the odometry frame; the
offset is the smallest sideways shift of the line that keeps every point near the robot's
stretch of the line at least ``clearance`` (body radius + margin) from it.
"""

from __future__ import annotations

import math
from math import hypot

import cython

if cython.compiled:  # libm itself, as math's own (the same numbers for finite input)
    from cython.cimports.libc.math import atan2, cos, sin
else:
    from math import atan2, cos, sin

from .course import Course
from .geometry import TWO_PI, from_frame, wrap
from .interface import (
    DEFAULT_LIMITS,
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Command,
    Limits,
    Observation,
)


def avoid_offset(points: list[tuple[float, float]], clearance: float) -> float:
    """Smallest |y| such that every (along, lateral) point is >= clearance from the
    line shifted by y (candidates: 0 and each point's lateral ± clearance)."""
    if not points:
        return 0.0
    cands = [0.0] + [lat + s * clearance for _, lat in points for s in (1.0, -1.0)]
    for y in sorted(cands, key=abs):
        if all(abs(lat - y) >= clearance - 1e-9 for _, lat in points):
            return y
    return 0.0


_INF = math.inf
_PI = math.pi
TURN_TOLERANCE = math.radians(1.0)  # rad: a turn in place ends inside this band


class LeaderController:
    """Leader of the formation (mode label ``leader``); :attr:`leg_ends` logs when each
    leg finished, by the leader's clock."""

    uses_camera = False  # the leader keeps to no patch: its head scans for obstacles

    def __init__(self, course: Course, limits: Limits = DEFAULT_LIMITS,
                 lookahead: float = 0.4, clearance: float = 0.27, window: float = 1.2,
                 scan_amplitude: float = 1.2, scan_period: float = 4.0) -> None:
        self.course, self.limits = course, limits
        self.lookahead, self.clearance, self.window = lookahead, clearance, window
        self.amp, self.period = scan_amplitude, scan_period
        self.leg = -1
        self.leg_ends: list[tuple[float, str]] = []
        self.points: list[tuple[float, float]] = []  # obstacle hits, odometry frame
        self.mode = "leader"
        self.losses: list = []
        self.switches: list = []
        self._heading = 0.0
        self._wp = 0
        self.offset = 0.0
        self._clip = (limits.v_min, limits.v_max, -limits.w_max, limits.w_max)

    # -- legs -------------------------------------------------------------------------
    def _start_leg(self, t: float, obs: Observation) -> None:
        self.leg += 1
        self._t_leg = t
        if self.leg >= len(self.course.legs):
            return
        kind, arg = self.course.legs[self.leg]
        if self.leg == 0:
            self._heading = obs.pose[2]
        if kind == "straight":
            self._set_line(obs.pose[0], obs.pose[1], self._heading)
        elif kind == "turn":
            self._goal = wrap(self._heading + arg)
        else:
            self._wp = 0
            self._line_to(obs.pose[0], obs.pose[1], arg[0])

    def _line_to(self, x: float, y: float, wp: tuple[float, float]) -> None:
        self._set_line(x, y, math.atan2(wp[1] - y, wp[0] - x))
        self._wp_xy = wp

    def _set_line(self, x: float, y: float, heading: float) -> None:
        """The line to follow, and its direction's cosine and sine (fixed along it)."""
        self._line = (x, y, heading)
        self._line_cs = (math.cos(heading), math.sin(heading))

    def _end_leg(self, t: float) -> None:
        self.leg_ends.append((t, self.course.legs[self.leg][0]))

    def _sense(self, obs: Observation) -> None:
        if not obs.ir or min(obs.ir) == math.inf:
            return
        for i, r in enumerate(obs.ir[:3]):
            lo, hi = IR_RANGES[i]
            if not (lo <= r < hi):
                continue
            if i < 2:
                c, s = math.cos(obs.pan), math.sin(obs.pan)
                bx, by = IR_HEAD_X + r * c, r * s
            else:
                bx, by = IR_CHEST_X + r, 0.0
            self.points.append(from_frame(obs.pose, bx, by))
        if len(self.points) > 400:
            del self.points[:100]

    @cython.locals(x=cython.double, y=cython.double, th=cython.double, ox=cython.double,
                   oy=cython.double, c=cython.double, s=cython.double, along=cython.double,
                   a=cython.double, px=cython.double, py=cython.double, tx=cython.double,
                   ty=cython.double, dx=cython.double, dy=cython.double, alpha=cython.double,
                   v=cython.double, dist=cython.double)
    def _follow_line(self, obs: Observation) -> tuple[float, float]:
        x, y, th = obs.pose
        ox, oy, _ = self._line
        c, s = self._line_cs
        along = c * (x - ox) + s * (y - oy)
        if self.points:
            near = []
            for px, py in self.points:
                a = c * (px - ox) + s * (py - oy)
                if along - 0.3 <= a <= along + self.window:
                    near.append((a, -s * (px - ox) + c * (py - oy)))
            self.offset = avoid_offset(near, self.clearance)
        else:
            self.offset = 0.0  # avoid_offset([])
        tx = ox + c * (along + self.lookahead) - s * self.offset
        ty = oy + s * (along + self.lookahead) + c * self.offset
        dx, dy = tx - x, ty - y
        alpha = (atan2(dy, dx) - th + _PI) % TWO_PI - _PI  # wrap
        v = self.course.speed
        if alpha > 0.8 or alpha < -0.8:  # far off the line: turn toward it first
            return 0.0, math.copysign(self.course.turn_rate, alpha)
        dist = hypot(dx, dy)
        return v * cos(alpha), 2.0 * v * sin(alpha) / (dist if dist >= 1e-3 else 1e-3)

    @cython.locals(t=cython.double, v=cython.double, w=cython.double, err=cython.double,
                   w_odo=cython.double, v_lo=cython.double, v_hi=cython.double,
                   w_lo=cython.double, w_hi=cython.double, u=cython.double)
    def step(self, t: float, obs: Observation) -> Command:
        if not self.switches:
            self.switches.append((t, "leader"))
        if self.leg < 0:
            self._start_leg(t, obs)
        ir = obs.ir
        if ir and min(ir) != _INF:
            self._sense(obs)
        v = w = 0.0
        legs = self.course.legs
        while self.leg < len(legs):
            kind, arg = legs[self.leg]
            if kind == "straight":
                if t - self._t_leg >= arg - 1e-9:
                    self._end_leg(t)
                    self._start_leg(t, obs)
                    continue
                v, w = self._follow_line(obs)
            elif kind == "turn":
                err = wrap(self._goal - obs.pose[2])
                w_odo = obs.twist[1] if math.isfinite(obs.twist[1]) else 0.0
                # done inside the gait's own turn band (GaitParams.turn_tolerance, 1°): the
                # physics trot's heading estimate ripples ±0.7° in place, so a tighter
                # band (0.3° and 0.05 rad/s) never closed there
                if abs(err) < TURN_TOLERANCE and abs(w_odo) < 0.15:
                    self._heading = self._goal
                    self._end_leg(t)
                    self._start_leg(t, obs)
                    continue
                w = max(-self.course.turn_rate, min(self.course.turn_rate, 2.5 * err))
            else:
                wx, wy = self._wp_xy
                ox, oy, lh = self._line
                along = math.cos(lh) * (obs.pose[0] - wx) + math.sin(lh) * (obs.pose[1] - wy)
                if math.hypot(obs.pose[0] - wx, obs.pose[1] - wy) < 0.1 or along > 0:
                    self._wp += 1
                    if self._wp >= len(arg):
                        self._end_leg(t)
                        self._start_leg(t, obs)
                        continue
                    self._line_to(wx, wy, arg[self._wp])
                    self._heading = self._line[2]
                v, w = self._follow_line(obs)
            break
        v_lo, v_hi, w_lo, w_hi = self._clip  # Limits.clip, inlined
        v = v_lo if v < v_lo else (v_hi if v > v_hi else v)
        w = w_lo if w < w_lo else (w_hi if w > w_hi else w)
        u = (t / self.period + 0.25) % 1.0  # scan_pattern(t, amp, period), inlined
        return Command(v, w, float(self.amp * (4 * u - 1 if u < 0.5 else 3 - 4 * u)), "scan",
                       "leader")
