"""The formation's leader: walks a :class:`~mjpatrol.formation.route.Route` on its own
odometry, scans for obstacles with its head IR, and steers around what it saw considering
only its own body (seed §9.3.1: "it finds a path around them that considers its own
physical body, rather than the entire team").

Straight legs and waypoint legs are line following (pure pursuit on a point ``lookahead``
ahead on the line, shifted sideways by the avoidance offset); turns are in place at
``route.turn_rate``. Avoidance (issue 22: obstacles have extent): every IR hit becomes a
point in the odometry frame and joins the cluster of hits within ``link`` of it, one
obstacle (:class:`HitCluster`); each obstacle's extent is the circle fitted to its hits,
or their box made ``depth`` deeper on its far side (:func:`obstacle_extent`). The offset
of the line (:func:`choose_offset`) passes the obstacles along the robot's stretch of the
line with ``clearance`` (body radius + margin), or through the middle of a gap at least
2·``min_clearance`` wide, whichever is nearer the line; going round the outside is then
chosen, not fallen into.
"""

from __future__ import annotations

import math
from math import atan2, cos, hypot, sin

import numpy as np

from mjpatrol.core.geometry import from_frame, wrap
from mjpatrol.formation.interface import (
    DEFAULT_LIMITS,
    IR_CHEST_X,
    IR_HEAD_X,
    IR_RANGES,
    Command,
    Limits,
    Observation,
)
from mjpatrol.formation.route import Route
from mjpatrol.locomotion.head import scan_pattern


def avoid_offset(points: list[tuple[float, float]], clearance: float) -> float:
    """Smallest |y| such that every (along, lateral) point is >= clearance from the
    line shifted by y (candidates: 0 and each point's lateral ± clearance). Points as
    obstacles, without extent: kept for reference; the leader plans with
    :func:`choose_offset` on fitted obstacles (issue 22)."""
    if not points:
        return 0.0
    cands = [0.0] + [lat + s * clearance for _, lat in points for s in (1.0, -1.0)]
    for y in sorted(cands, key=abs):
        if all(abs(lat - y) >= clearance - 1e-9 for _, lat in points):
            return y
    return 0.0


class HitCluster:
    """IR hits (odometry frame) that lie within ``link`` of each other: one obstacle.
    Keeps its points, their bounding box and the sums of the algebraic (Kåsa) circle fit."""

    __slots__ = ("pts", "box", "sums")

    def __init__(self) -> None:
        self.pts: list[tuple[float, float]] = []
        self.box = [math.inf, math.inf, -math.inf, -math.inf]  # x_lo, y_lo, x_hi, y_hi
        self.sums = [0.0] * 9  # n, Σx, Σy, Σxx, Σyy, Σxy, Σxz, Σyz, Σz (z = x² + y²)

    def add(self, x: float, y: float) -> None:
        self.pts.append((x, y))
        b = self.box
        b[0], b[1], b[2], b[3] = min(b[0], x), min(b[1], y), max(b[2], x), max(b[3], y)
        z = x * x + y * y
        for i, v in enumerate((1.0, x, y, x * x, y * y, x * y, x * z, y * z, z)):
            self.sums[i] += v

    def merge(self, other: HitCluster) -> None:
        self.pts.extend(other.pts)
        b, o = self.box, other.box
        b[0], b[1], b[2], b[3] = min(b[0], o[0]), min(b[1], o[1]), max(b[2], o[2]), max(b[3], o[3])
        self.sums = [a + c for a, c in zip(self.sums, other.sums, strict=True)]

    def near(self, x: float, y: float, link: float) -> bool:
        b = self.box
        if x < b[0] - link or x > b[2] + link or y < b[1] - link or y > b[3] + link:
            return False
        l2 = link * link
        return any((x - px) ** 2 + (y - py) ** 2 <= l2 for px, py in self.pts)

    def circle(self, r_max: float, tol: float) -> tuple[float, float, float] | None:
        """The least-squares circle (cx, cy, r) through the points (Kåsa: x² + y² + Dx +
        Ey + F = 0), or None: fewer than 4 points, ill-conditioned (a straight face: a
        box), radius above ``r_max``, or an RMS residual above ``tol``."""
        n, sx, sy, sxx, syy, sxy, sxz, syz, sz = self.sums
        if n < 4:
            return None
        a = np.array([[sxx, sxy, sx], [sxy, syy, sy], [sx, sy, n]])
        rhs = -np.array([sxz, syz, sz])
        try:
            if np.linalg.cond(a) > 1e10:
                return None
            d, e, f = np.linalg.solve(a, rhs)
        except np.linalg.LinAlgError:
            return None
        cx, cy = -d / 2.0, -e / 2.0
        r2 = cx * cx + cy * cy - f
        if not r2 > 0 or r2 > r_max * r_max:
            return None
        r = math.sqrt(r2)
        res = [math.hypot(px - cx, py - cy) - r for px, py in self.pts]
        if math.sqrt(sum(q * q for q in res) / len(res)) > tol:
            return None
        return float(cx), float(cy), r


def obstacle_extent(
    cl: HitCluster,
    line: tuple[float, float, float, float],
    depth: float,
    r_max: float = 0.35,
    tol: float = 0.03,
    robot: tuple[float, float] | None = None,
) -> tuple[float, float, float, float]:
    """One obstacle's extent in the line's frame, (along lo, along hi, lateral lo,
    lateral hi): the fitted circle where the points fit one with its centre beyond them
    as seen from ``robot`` (its position; default the line's origin), joined with the
    points' own span; else the box of the points made ``depth`` deeper away from the robot
    (the IR saw only the face toward it). ``line``: (x0, y0, cos, sin)."""
    ox, oy, c, s = line
    alongs = [c * (px - ox) + s * (py - oy) for px, py in cl.pts]
    lats = [-s * (px - ox) + c * (py - oy) for px, py in cl.pts]
    a_lo, a_hi, l_lo, l_hi = min(alongs), max(alongs), min(lats), max(lats)
    circ = cl.circle(r_max, tol)
    rx, ry = robot if robot is not None else (ox, oy)
    if circ is not None:
        cx, cy, r = circ
        # the IR sees the face toward the robot: a centre nearer the robot than that
        # face is a fit to noise (a short noisy arc bent the wrong way), not the obstacle
        seen = sum(math.hypot(px - rx, py - ry) for px, py in cl.pts) / len(cl.pts)
        if math.hypot(cx - rx, cy - ry) >= seen:
            ca, cl_ = c * (cx - ox) + s * (cy - oy), -s * (cx - ox) + c * (cy - oy)
            return min(a_lo, ca - r), max(a_hi, ca + r), min(l_lo, cl_ - r), max(l_hi, cl_ + r)
    # the box, deeper away from the robot (the direction from it to the hits)
    da = sum(alongs) / len(alongs) - (c * (rx - ox) + s * (ry - oy))
    dl = sum(lats) / len(lats) - (-s * (rx - ox) + c * (ry - oy))
    norm = math.hypot(da, dl) or 1.0
    ea, el = depth * da / norm, depth * dl / norm
    return a_lo + min(ea, 0.0), a_hi + max(ea, 0.0), l_lo + min(el, 0.0), l_hi + max(el, 0.0)


def choose_offset(
    blocked: list[tuple[float, float]],
    clearance: float,
    min_clearance: float,
    previous: float = 0.0,
    switch_cost: float = 0.15,
    sides: list[int] | None = None,
) -> float:
    """The lateral offset of the line that passes the obstacles' lateral extents
    ``blocked`` [(lo, hi)] (issue 22): every free point keeps ``clearance`` from every
    extent; a gap between two extents narrower than 2·clearance but at least
    2·``min_clearance`` wide (the body fits with a margin) is passed through its middle.
    Of these, the one nearest the line (|offset| smallest, an offset on the other side of
    the line than ``previous`` costing ``switch_cost`` m more: no dithering between two
    equal ways round); going round the outside of a group of obstacles is then a
    deliberate choice, never a swerve into one.

    ``sides`` (one per extent, optional): +1 where the robot is already committed to
    passing that obstacle on its left (offset ≥ hi), −1 on its right (offset ≤ lo), 0
    free (:func:`committed_side`). Offsets that break a commitment are dropped while
    any other remains."""
    if not blocked:
        return 0.0
    ivs = sorted(blocked)
    # merge extents the body cannot pass between
    merged: list[list[float]] = []
    for lo, hi in ivs:
        if merged and lo - merged[-1][1] < 2.0 * min_clearance:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    # the outsides: the nearest point to the line in (-inf, lo - c] and [hi + c, inf)
    cands: list[float] = [min(0.0, merged[0][0] - clearance), max(0.0, merged[-1][1] + clearance)]
    for (_, a), (b, _) in zip(merged, merged[1:], strict=False):
        if b - a >= 2.0 * clearance:  # wide: anywhere keeping the full clearance
            cands.append(min(max(0.0, a + clearance), b - clearance))
        else:  # narrow but passable: its middle
            cands.append(0.5 * (a + b))
    if sides:
        kept = [
            y
            for y in cands
            if all(
                (y >= hi) if sd > 0 else (y <= lo)
                for (lo, hi), sd in zip(blocked, sides, strict=True)
                if sd
            )
        ]
        cands = kept or cands
    return min(cands, key=lambda y: abs(y) + (switch_cost if y * previous < 0.0 else 0.0))


#: Largest heading error (rad) to the pursuit point at which the leader still walks; beyond
#: it turns in place first. So its steepest walk across its line is this angle.
MAX_WALK_ANGLE = 0.8
_WALK_SLOPE = math.tan(MAX_WALK_ANGLE)  # lateral metres per metre along at that angle


def committed_side(
    lat: float, along: float, extent: tuple[float, float, float, float], clearance: float
) -> int:
    """Which side of an obstacle the robot, at lateral ``lat`` and ``along`` on its line,
    is committed to: +1 left, −1 right, 0 free. ``extent``: the obstacle's (along lo,
    along hi, lateral lo, lateral hi).

    Crossing to the obstacle's other side means crossing its lateral span plus the
    clearance on both sides, at most at :data:`MAX_WALK_ANGLE` to the line: that needs
    (hi − lo + 2·clearance) / tan(MAX_WALK_ANGLE) of the line ahead of the obstacle's near
    edge. Nearer than that, a plan on the other side would walk into the obstacle (issue
    22: "never swerves into an obstacle"), so the side the robot is on stays chosen. A
    robot inside the obstacle's lateral span is free: neither side keeps it clear."""
    a_lo, _, l_lo, l_hi = extent
    need = (l_hi - l_lo + 2.0 * clearance) / _WALK_SLOPE
    if a_lo - along >= need:
        return 0
    if lat >= l_hi:
        return 1
    if lat <= l_lo:
        return -1
    return 0


TURN_TOLERANCE = math.radians(1.0)  # rad: a turn in place ends inside this band


class LeaderController:
    """Leader of the formation (mode label ``leader``); :attr:`leg_ends` logs when each
    leg finished, by the leader's clock."""

    uses_camera = False  # the leader keeps to no patch: its head scans for obstacles

    def __init__(
        self,
        route: Route,
        limits: Limits = DEFAULT_LIMITS,
        lookahead: float = 0.4,
        clearance: float = 0.27,
        min_clearance: float = 0.16,
        depth: float = 0.10,
        link: float = 0.10,
        window: float = 1.2,
        scan_amplitude: float = 1.2,
        scan_period: float = 4.0,
    ) -> None:
        self.route, self.limits = route, limits
        self.lookahead, self.clearance, self.window = lookahead, clearance, window
        self.min_clearance, self.depth, self.link = min_clearance, depth, link
        self.clusters: list[HitCluster] = []  # obstacles fitted to the hits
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
        self.swerve_max = 0.0  # largest |offset| planned (m)

    # -- legs -------------------------------------------------------------------------
    def _start_leg(self, t: float, obs: Observation) -> None:
        self.leg += 1
        self._t_leg = t
        if self.leg >= len(self.route.legs):
            return
        kind, arg = self.route.legs[self.leg]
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
        self._set_line(x, y, atan2(wp[1] - y, wp[0] - x))
        self._wp_xy = wp

    def _set_line(self, x: float, y: float, heading: float) -> None:
        """The line to follow, and its direction's cosine and sine (fixed along it)."""
        self._line = (x, y, heading)
        self._line_cs = (cos(heading), sin(heading))

    def _end_leg(self, t: float) -> None:
        self.leg_ends.append((t, self.route.legs[self.leg][0]))

    def _sense(self, obs: Observation) -> None:
        """Every valid IR range becomes an obstacle point in the odometry frame."""
        for i, r in enumerate(obs.ir[:3]):
            lo, hi = IR_RANGES[i]
            if not (lo <= r < hi):
                continue
            if i < 2:
                c, s = cos(obs.pan), sin(obs.pan)
                bx, by = IR_HEAD_X + r * c, r * s
            else:
                bx, by = IR_CHEST_X + r, 0.0
            px, py = from_frame(obs.pose, bx, by)
            self.points.append((px, py))
            self._cluster(px, py)
        if len(self.points) > 400:
            del self.points[:100]

    def _cluster(self, x: float, y: float) -> None:
        """Add a hit to the obstacle it belongs to (merging the ones it joins)."""
        hits = [cl for cl in self.clusters if cl.near(x, y, self.link)]
        if not hits:
            cl = HitCluster()
            self.clusters.append(cl)
        else:
            cl = hits[0]
            for other in hits[1:]:
                cl.merge(other)
                self.clusters.remove(other)
        cl.add(x, y)

    def _follow_line(self, obs: Observation) -> tuple[float, float]:
        x, y, th = obs.pose
        ox, oy, _ = self._line
        c, s = self._line_cs
        along = c * (x - ox) + s * (y - oy)
        lat = -s * (x - ox) + c * (y - oy)
        # the obstacles (fitted to two hits or more) along the robot's stretch of the line,
        # and the side of each that the robot is already committed to
        blocked, sides = [], []
        for cl in self.clusters:
            if len(cl.pts) < 2:
                continue
            ext = obstacle_extent(cl, (ox, oy, c, s), self.depth, robot=(x, y))
            a_lo, a_hi, l_lo, l_hi = ext
            if a_hi >= along - 0.3 and a_lo <= along + self.window:
                blocked.append((l_lo, l_hi))
                sides.append(committed_side(lat, along, ext, self.clearance))
        if blocked:
            self.offset = choose_offset(
                blocked, self.clearance, self.min_clearance, self.offset, sides=sides
            )
            self.swerve_max = max(self.swerve_max, abs(self.offset))
        else:
            self.offset = 0.0
        tx = ox + c * (along + self.lookahead) - s * self.offset
        ty = oy + s * (along + self.lookahead) + c * self.offset
        dx, dy = tx - x, ty - y
        alpha = wrap(atan2(dy, dx) - th)
        v = self.route.speed
        if abs(alpha) > MAX_WALK_ANGLE:  # far off the line: turn toward it first
            return 0.0, math.copysign(self.route.turn_rate, alpha)
        dist = max(hypot(dx, dy), 1e-3)
        return v * cos(alpha), 2.0 * v * sin(alpha) / dist

    def step(self, t: float, obs: Observation) -> Command:
        if not self.switches:
            self.switches.append((t, "leader"))
        if self.leg < 0:
            self._start_leg(t, obs)
        if obs.ir and min(obs.ir) < math.inf:  # an obstacle in range
            self._sense(obs)
        v = w = 0.0
        legs = self.route.legs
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
                w = max(-self.route.turn_rate, min(self.route.turn_rate, 2.5 * err))
            else:
                wx, wy = self._wp_xy
                ox, oy, lh = self._line
                along = cos(lh) * (obs.pose[0] - wx) + sin(lh) * (obs.pose[1] - wy)
                if hypot(obs.pose[0] - wx, obs.pose[1] - wy) < 0.1 or along > 0:
                    self._wp += 1
                    if self._wp >= len(arg):
                        self._end_leg(t)
                        self._start_leg(t, obs)
                        continue
                    self._line_to(wx, wy, arg[self._wp])
                    self._heading = self._line[2]
                v, w = self._follow_line(obs)
            break
        v, w = self.limits.clip(v, w)
        return Command(v, w, scan_pattern(t, self.amp, self.period), "scan", "leader")
