"""Communication-based open-loop formation control (seed §9.2.1); derivation and choices:
docs/formations.md, "Communication control".

The anchor broadcasts its odometry pose and twist (x, y, θ, v, ω) at a fixed rate
(:class:`Broadcaster`, default 2 Hz) on the message bus. A follower keeps the newest
message, projects the pose to "now" with the constant-twist SE(2) motion
(:func:`~mjpatrol.core.geometry.project`, the seed's affine projection), places its
slot in that frame and drives its own offset point there on its own odometry, with the
slot's velocity as feed-forward. Heading is corrected toward the anchor's, at most
``heading_rate`` rad/s, so a large error is spread over many steps (§9.2.1: "limit itself
to corrections that are only of a limited range").

Frames: every robot's odometry starts at its known ideal pose in one common frame, so the
anchor's broadcast pose and the follower's odometry agree at t = 0 and drift apart only
through the motion noise. :attr:`CommController.correction` (an SE(2) pose, identity at
first) re-anchors the follower's odometry when a combined controller has just measured its
place visually.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjpatrol.core.bus import Message, Port
from mjpatrol.core.geometry import Pose, compose, from_frame, inverse, project, wrap
from mjpatrol.formation.interface import (
    DEFAULT_LIMITS,
    ODOM,
    Command,
    Controller,
    Limits,
    Observation,
)
from mjpatrol.formation.shape import Slot


class Broadcaster:
    """Sends the robot's odometry (x, y, θ, v, ω) every ``period`` s (phase: first at 0)."""

    def __init__(self, port: Port, period: float = 0.5) -> None:
        if not period > 0:
            raise ValueError("broadcast period must be > 0")
        self.port, self.period = port, float(period)
        self._next = 0.0

    def maybe_send(self, t: float, obs: Observation) -> None:
        if t + 1e-9 >= self._next:
            x, y, th = obs.pose
            v, w = obs.twist
            # physics odometry reports NaN speed until its averaging window fills
            v = v if math.isfinite(v) else 0.0
            w = w if math.isfinite(w) else 0.0
            self.port.send(t, ODOM, payload=(x, y, th, v, w))
            while self._next <= t + 1e-9:
                self._next += self.period


class Broadcasting:
    """Wraps any controller: step it, then broadcast (anchors of a formation do this)."""

    def __init__(self, inner: Controller, broadcaster: Broadcaster) -> None:
        self.inner, self.broadcaster = inner, broadcaster

    @property
    def uses_camera(self) -> bool:
        return getattr(self.inner, "uses_camera", True)

    def step(self, t: float, obs: Observation) -> Command:
        cmd = self.inner.step(t, obs)
        self.broadcaster.maybe_send(t, obs)
        return cmd

    def __getattr__(self, name):
        if name == "inner":  # not set yet (copy, unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)


@dataclass(frozen=True)
class CommParams:
    """k (1/s): offset-point position gain; d (m): offset point (a longer d spins the
    body less while the slot swings sideways in the anchor's turn, which helps under
    noise, but leaves larger heading-times-d errors after it: docs/formations.md);
    heading_gain (1/s) and heading_rate (rad/s, the per-step limit of the heading
    correction)."""

    k: float = 1.0
    d: float = 0.10
    heading_gain: float = 0.5
    heading_rate: float = 0.15


class CommController:
    """Open-loop follower: newest anchor message → projected slot → own-odometry drive."""

    def __init__(
        self,
        slot: Slot,
        start_pose: Pose,
        params: CommParams = CommParams(),
        limits: Limits = DEFAULT_LIMITS,
    ) -> None:
        self.slot, self.p, self.limits = slot, params, limits
        # before any message the anchor is where the formation started it, at rest
        anchor0 = compose(start_pose, inverse((slot.x, slot.y, 0.0)))
        # the newest message: (sent, x, y, θ, v, ω)
        self.msg: tuple[float, ...] = (0.0, *anchor0, 0.0, 0.0)
        self.correction: Pose = (0.0, 0.0, 0.0)
        self.received = 0

    def receive(self, messages: tuple[Message, ...]) -> None:
        for m in messages:
            if (
                m.kind == ODOM
                and m.sender == self.slot.anchor
                and (m.sent > self.msg[0] or not self.received)
            ):
                self.msg = (m.sent, *m.payload)
                self.received += 1

    def anchor_pose(self, t: float) -> Pose:
        """The anchor's pose now, projected from its newest message (constant twist)."""
        ts, x, y, th, v, w = self.msg
        return project((x, y, th), v, w, t - ts)

    def anchor_in_odometry(self, t: float) -> Pose:
        """The anchor's projected pose in own (uncorrected) odometry frame."""
        return compose(inverse(self.correction), self.anchor_pose(t))

    def own_pose(self, obs: Observation) -> Pose:
        """Own pose in the anchor's broadcast frame: corrected odometry."""
        return compose(self.correction, obs.pose)

    def rel_pose(self, t: float, obs: Observation) -> Pose:
        """Own pose in the anchor's frame as communication + odometry believe it."""
        return compose(inverse(self.anchor_pose(t)), self.own_pose(obs))

    def reanchor(self, t: float, obs: Observation, rel: Pose) -> None:
        """Make odometry agree with a measured pose ``rel`` in the anchor's frame."""
        true_own = compose(self.anchor_pose(t), rel)
        self.correction = compose(true_own, inverse(obs.pose))

    def step(self, t: float, obs: Observation) -> Command:
        self.receive(obs.messages)
        p = self.p
        ts, ax, ay, ath, v_l, w_l = self.msg
        lx, ly, lth = project((ax, ay, ath), v_l, w_l, t - ts)
        qx, qy = self.slot.x + p.d, self.slot.y  # target offset point, anchor frame
        tx, ty = from_frame((lx, ly, lth), qx, qy)
        c, s = math.cos(lth), math.sin(lth)
        fx, fy = v_l - w_l * qy, w_l * qx  # its velocity in the anchor's frame
        ffx, ffy = c * fx - s * fy, s * fx + c * fy
        x, y, th = compose(self.correction, obs.pose)
        cf, sf = math.cos(th), math.sin(th)
        ox, oy = x + p.d * cf, y + p.d * sf
        ux, uy = ffx + p.k * (tx - ox), ffy + p.k * (ty - oy)
        v = cf * ux + sf * uy
        w = (-sf * ux + cf * uy) / p.d
        corr = p.heading_gain * wrap(lth - th)
        w += max(-p.heading_rate, min(p.heading_rate, corr))
        v, w = self.limits.clip(v, w)
        return Command(v, w, pan=0.0, head="scan", mode="communication")
