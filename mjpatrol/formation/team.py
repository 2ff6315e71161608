"""A formation's controllers, wired to one message bus: what an engine instantiates.

:func:`build_team` returns one controller per robot id (index = id): the leader's
:class:`~mjpatrol.formation.control.leader.LeaderController`, each follower's controller from
:func:`~mjpatrol.formation.control.followers.make_follower`, and every robot that talks
wrapped in :class:`~mjpatrol.formation.control.comm.Broadcasting`, outermost: it sends its
own odometry. Who talks is who is listened to (``broadcast``): an anchor's broadcast drives
its followers (§9.2.1, always); a follower's lets its teammates' step-arounds predict where
it walks, its own sidestep included, so that their IR can tell it from an obstacle (issue
22): ``broadcast="all"``, which the obstacle runs use. Nobody else reads a follower's
messages, and sending them costs the kinematic engine 7 % of a control step (callgrind:
275k -> 294k instructions). Both engines call ``team[i].step(t, obs_i)`` identically.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mjpatrol.core.bus import Bus
from mjpatrol.core.geometry import Pose
from mjpatrol.formation.control.comm import Broadcaster, Broadcasting
from mjpatrol.formation.control.followers import make_follower
from mjpatrol.formation.control.leader import LeaderController
from mjpatrol.formation.interface import DEFAULT_LIMITS, Controller
from mjpatrol.formation.route import Route
from mjpatrol.formation.shape import Formation

#: who broadcasts its odometry (:func:`build_team`'s ``broadcast``)
BROADCAST = ("anchors", "all")


def start_poses(formation: Formation, leader_pose: Pose = (0.0, 0.0, 0.0)) -> list[Pose]:
    """Ideal start poses: where every robot's odometry frame begins."""
    return formation.ideal_poses(leader_pose)


def build_team(
    formation: Formation,
    route: Route,
    controller: str,
    bus: Bus,
    broadcast_period: float = 0.5,
    leader_pose: Pose = (0.0, 0.0, 0.0),
    wrap_follower: Callable[[int, Controller], Controller] | None = None,
    broadcast: str = "anchors",
    **params: Any,
) -> list[Controller]:
    """Controllers by robot id; ``params`` go to :func:`make_follower` (visual=, comm=,
    switch=, adaptive=, limits=). ``wrap_follower(robot, controller)``, when given, wraps
    each follower's finished controller (e.g. obstacle avoidance), in both engines.
    ``broadcast``: who sends its odometry, ``"anchors"`` or ``"all"`` (every robot)."""
    if broadcast not in BROADCAST:
        raise ValueError(f"broadcast {broadcast!r} is not one of {BROADCAST}")
    poses = start_poses(formation, leader_pose)
    team: list[Any] = [None] * formation.n
    team[formation.leader] = LeaderController(route, params.get("limits", DEFAULT_LIMITS))
    for s in formation.slots:
        team[s.robot] = make_follower(controller, s, poses[s.robot], **params)
    if wrap_follower is not None:
        for s in formation.slots:
            team[s.robot] = wrap_follower(s.robot, team[s.robot])
    # outermost, so that a follower sends the odometry it has, not the pose a step-around
    # shows its inner controller (shifted by the offset)
    talks = range(formation.n) if broadcast == "all" else formation.anchors()
    for r in talks:
        team[r] = Broadcasting(team[r], Broadcaster(bus.port(r), broadcast_period))
    return team
