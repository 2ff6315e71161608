"""Where a follower believes its teammates are, from what it has: its last visual estimate
of the anchor, the teammates' broadcasts and its own odometry (issue 22; seed §9.2.1 for
the broadcast, §9.2.2 for the patch). Used to turn the body toward a lost anchor (search)
and to tell an IR return off a teammate from one off an obstacle (the step-around).

Frames. Every robot's odometry starts at its ideal pose in one common frame, so a
broadcast pose is, up to the sender's and the receiver's drift, a pose in the receiver's
own odometry frame (:mod:`mjpatrol.formation.control.comm`). A combined follower's
``correction`` re-anchors its odometry on a visual fix; a broadcast pose q is then at
inverse(correction) ⊕ q in its odometry frame. The visual estimate is in the odometry
frame already (the patch track). When both exist, the prediction is the broadcast
projected to now, shifted by the difference (visual − broadcast) measured at the last
visual estimate (:meth:`Teammates.see`): the broadcast carries the anchor's motion since,
the visual fix removes the drift between the two odometries' positions up to then. Pure:
no ground truth anywhere.
"""

from __future__ import annotations

import math

from mjpatrol.core.bus import Message
from mjpatrol.core.geometry import Pose, compose, from_frame, inverse, project
from mjpatrol.formation.interface import ODOM
from mjpatrol.formation.shape import PATCH_X

#: How far (m) ahead of its centre a robot's body reaches (head and nose): the body axis
#: runs from the rear patch (``PATCH_X``) to here.
HEAD_REACH = 0.20
#: How long (s) a visual estimate of the anchor's patch is trusted alone (without a
#: broadcast to carry it forward).
VISUAL_HOLD = 2.0


class Teammates:
    """The newest broadcast of every sender, and the last visual fix of the anchor.

    ``anchor``: the robot whose patch the follower tracks; ``prior``: its pose (own
    odometry frame) before anything was heard or seen (where the formation starts it).
    :meth:`anchor_centre` gives the anchor's centre and heading in the follower's own
    odometry frame (or None when nothing is known); :meth:`others` every other
    broadcasting teammate's pose."""

    def __init__(self, me: int, anchor: int, prior: Pose | None = None) -> None:
        self.me, self.anchor = me, anchor
        self.prior = prior  # the anchor's pose before anything was heard or seen
        self.msgs: dict[int, tuple[float, float, float, float, float, float]] = {}
        self.fix: tuple[float, float, float, float] | None = None  # t, x, y, θ (odometry)
        #: the shift (own odometry frame) taking the broadcast position to the visual
        #: estimate at the last fix (a translation), or None before one
        self.shift: Pose | None = None

    def receive(self, messages: tuple[Message, ...]) -> None:
        for m in messages:
            if m.kind != ODOM or m.sender == self.me:
                continue
            old = self.msgs.get(m.sender)
            if old is None or m.sent > old[0]:
                x, y, th, v, w = m.payload
                self.msgs[m.sender] = (m.sent, x, y, th, v, w)

    def broadcast_pose(self, robot: int, t: float, correction: Pose) -> Pose | None:
        """``robot``'s broadcast pose projected to ``t``, in own odometry frame."""
        msg = self.msgs.get(robot)
        if msg is None:
            return None
        ts, x, y, th, v, w = msg
        q = project((x, y, th), v, w, max(0.0, t - ts))
        return compose(inverse(correction), q)

    def see(self, t: float, patch: tuple[float, float], heading: float, correction: Pose) -> None:
        """A visual fix at ``t``: the anchor's patch at ``patch`` (own odometry frame), the
        anchor heading as vision holds it ``heading``. The broadcast's shift becomes the
        difference (a translation) between the patch vision saw and the patch on the
        broadcast pose then: what vision measures is the patch, and the heading that
        places the centre ahead of it is the broadcast's, fresh, where vision's may be
        stale (the track gives none while the anchor turns in place, and the patch
        swings 2·|PATCH_X|·sin(Δθ/2) round the centre: 0.15 m after 90°). The rotation
        between the two odometries is not corrected. Without a broadcast the fix keeps
        the centre that ``heading`` puts ahead of the patch."""
        c, s = math.cos(heading), math.sin(heading)
        self.fix = (t, patch[0] - c * PATCH_X, patch[1] - s * PATCH_X, heading)
        b = self.broadcast_pose(self.anchor, t, correction)
        if b is not None:
            bx, by = from_frame(b, PATCH_X, 0.0)
            self.shift = (patch[0] - bx, patch[1] - by, 0.0)

    def anchor_centre(self, t: float, correction: Pose = (0.0, 0.0, 0.0)) -> Pose | None:
        """The anchor's centre and heading now in own odometry frame, or None: the
        broadcast carried by the transform of the last visual fix, else that fix (for
        :data:`VISUAL_HOLD` s), else the prior."""
        b = self.broadcast_pose(self.anchor, t, correction)
        if b is not None:
            return b if self.shift is None else compose(self.shift, b)
        if self.fix is not None:
            return self.fix[1:] if t - self.fix[0] <= VISUAL_HOLD else None
        return self.prior

    def anchor_patch(self, t: float, correction: Pose = (0.0, 0.0, 0.0)):
        """The anchor's patch now in own odometry frame, or None."""
        a = self.anchor_centre(t, correction)
        return None if a is None else from_frame(a, PATCH_X, 0.0)

    def speed(self, robot: int) -> float | None:
        """``robot``'s forward speed (m/s) in its newest broadcast, or None."""
        msg = self.msgs.get(robot)
        return None if msg is None else msg[4]

    def others(self, t: float, correction: Pose = (0.0, 0.0, 0.0)) -> list[Pose]:
        """Every other broadcasting teammate's pose now in own odometry frame."""
        return [p for _, p in self.others_by_robot(t, correction)]

    def others_by_robot(
        self, t: float, correction: Pose = (0.0, 0.0, 0.0)
    ) -> list[tuple[int, Pose]]:
        """(robot, pose now in own odometry frame) of every other broadcasting teammate."""
        out = []
        for r in self.msgs:
            if r != self.anchor:
                p = self.broadcast_pose(r, t, correction)
                if p is not None:
                    out.append((r, p))
        return out


def near_body(px: float, py: float, pose: Pose, margin: float) -> bool:
    """Is (px, py) within ``margin`` of the body axis of a robot at ``pose``: the segment
    from its rear patch (``PATCH_X``) to its head (:data:`HEAD_REACH` ahead)?"""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = px - pose[0], py - pose[1]
    along = c * dx + s * dy
    along = max(PATCH_X, min(HEAD_REACH, along))
    ex, ey = dx - c * along, dy - s * along
    return ex * ex + ey * ey < margin * margin
