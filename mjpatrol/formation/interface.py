"""What every formation controller sees and returns: the one interface both engines call.

An engine (kinematic: :mod:`mjpatrol.engines.kinematic.formation`; MuJoCo:
:mod:`mjpatrol.engines.mujoco.formation`) builds an :class:`Observation` per robot per
control step from that robot's own sensors only, calls ``controller.step(t, obs)`` and
carries out the :class:`Command`: the body velocity goes to the gait (saturated here
already), the pan target to the head (the engine moves the head toward it at the joint's
speed limit).

A follower controller also answers ``uses_camera`` (True when its next step reads
``obs.patch``); the engine renders its head frame and runs vision only then, and hands
``patch=None`` otherwise (a controller without the attribute counts as True). It may
also answer ``looks_at_spot`` (True: it reads ``obs.spot``, so at every step where one of
its head IR rangers has a return the engine takes a frame, without the patch vision when
the camera is off for the patch).

Controllers never see ground truth; they may broadcast through the
:class:`~mjpatrol.core.bus.Port` they were built with, and receive what the engine hands
them in ``obs.messages``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from mjpatrol.core.bus import Message
from mjpatrol.core.geometry import Pose
from mjpatrol.vision.estimate import PatchEstimate

ODOM = "odom"  # message kind: payload (x, y, θ, v, ω) of the sender's odometry at ``sent``


@dataclass(slots=True)
class Observation:
    """One robot's knowledge at one control step.

    ``pose``: own odometry pose (x, y, θ) in its odometry frame, which starts at the
    robot's known ideal pose in the formation. ``twist``: own forward speed and yaw rate
    (m/s, rad/s) as odometry measures them. ``patch``: this frame's estimate of the
    anchor's patch, or None when it was not seen. ``messages``: bus messages delivered
    since the previous step. ``ir``: IR ranges (m; ``inf`` when nothing is in range) in
    the order (near, far, chest). ``pan``: measured head pan (rad, + left). ``spot``:
    for a step with a head-camera frame, per head ranger (near, far), whether the frame
    shows a teammate where that ranger's return came off (:mod:`mjpatrol.vision.spot`),
    None for a ranger without a valid return; empty without a frame.
    """

    t: float
    pose: Pose
    twist: tuple[float, float] = (0.0, 0.0)
    patch: PatchEstimate | None = None
    messages: tuple[Message, ...] = ()
    ir: tuple[float, ...] = ()
    pan: float = 0.0
    spot: tuple[bool | None, ...] = ()


@dataclass(slots=True)
class Command:
    """Body command (v m/s forward, ω rad/s CCW), head pan target (rad), and labels.

    ``head``: what the head does ("gaze": tracks the patch, "scan": sweeps for obstacles,
    "fixed"); ``mode``: the controller's mode for the metrics ("visual", "communication",
    "reacquire", "search", "lost", "leader"). ``parts`` holds, for a fusing step, the two
    commands that were averaged ((v_vis, ω_vis), (v_com, ω_com)), else None.
    """

    v: float
    omega: float
    pan: float = 0.0
    head: str = "fixed"
    mode: str = "visual"
    parts: tuple | None = field(default=None)


class Controller(Protocol):
    """What an engine steps, one per robot: ``step(t, obs)`` returns the robot's
    :class:`Command` (a follower's may also answer ``uses_camera``, see above)."""

    def step(self, t: float, obs: Observation) -> Command: ...


@dataclass(frozen=True)
class Limits:
    """What the gait can do: the saturation every controller applies (docs/quadruped.md:
    GaitParams.max_speed 0.3 m/s, max_yaw_rate 1.2 rad/s; it walks backwards slowly)."""

    v_min: float = -0.1
    v_max: float = 0.3
    w_max: float = 1.2

    def clip(self, v: float, w: float) -> tuple[float, float]:
        v = self.v_min if v < self.v_min else (self.v_max if v > self.v_max else v)
        w = -self.w_max if w < -self.w_max else (self.w_max if w > self.w_max else w)
        return v, w


DEFAULT_LIMITS = Limits()

# Sensor geometry both engines share (body frame, m): the head IR rangers look along the
# head pan from the head, the chest IR along the body axis (assets/aibo/aibo.xml: head
# ir sites 0.098 m ahead of the pan joint; the neck puts the pan joint ~0.06 m ahead).
IR_HEAD_X = 0.16
IR_CHEST_X = 0.10
IR_RANGES = ((0.05, 0.5), (0.2, 1.5), (0.1, 0.9))  # near, far, chest (docs/quadruped.md, ERS-7)


def head_return(ir: tuple[float, ...]) -> bool:
    """Does a head ranger (near or far) of ``ir`` (near, far, chest) have a return? Where
    it does, a follower that looks at its IR spot gets a frame."""
    return ir[0] < math.inf or ir[1] < math.inf
