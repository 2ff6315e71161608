"""Formation units of a fence in one world: the engine-independent pieces (issue 25,
docs/formation-patrol.md, "One world").

Both engines' one-world runs (:mod:`mjpatrol.engines.kinematic.unit_world`,
:mod:`mjpatrol.engines.mujoco.unit_world`) number the robots unit by unit (global id =
the unit's offset + its own id) and hand :func:`~mjpatrol.formation.loop.run_loop` one
team, one bus and one recorder made of the units' own: :func:`build_units` (each unit's
controllers from :func:`~mjpatrol.formation.team.build_team`, its leader a
:class:`~mjpatrol.formation.fence_leader.FenceLeader` running the unit's fence machine),
:class:`WorldBus` (each unit's formation bus, and the leaders' fence bus),
:class:`SplitRecorder` and :class:`SplitTruth` (one log per unit; IR returns off another
unit's robot kept apart). :func:`combined_formation` describes every robot's start pose
as one formation, for a physics scene. Logs come back in each unit's own frame
(:func:`to_unit_frame`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mjpatrol.core.bus import Bus, Message
from mjpatrol.core.geometry import Pose
from mjpatrol.fence.fop import FenceRobot
from mjpatrol.formation.control.combine import SwitchParams
from mjpatrol.formation.courses import Obstacle
from mjpatrol.formation.fence_leader import FenceLeader
from mjpatrol.formation.interface import DEFAULT_LIMITS, Command, Limits, Observation
from mjpatrol.formation.log import FormationLog, LogRecorder
from mjpatrol.formation.route import Route
from mjpatrol.formation.shape import Formation, Slot
from mjpatrol.formation.team import build_team
from mjpatrol.formation.unit_routes import UnitPlan, UnitRun, avoid_wrapper


@dataclass
class WorldUnit:
    """One unit of the world: its formation, plan, fence machine, planned route (its
    own frame: the log's course) and obstacles (its own frame, for judging), and the
    seed of its noise streams."""

    formation: Formation
    plan: UnitPlan
    machine: FenceRobot
    route: Route
    obstacles: list[Obstacle]
    seed: int
    turn_side: int = 1
    lane: float = 0.0  # the leader's U-turn radius (0: it turns in place)
    arc_speed: float | None = None  # its speed on the U-turn (None: its speed)


@dataclass
class WorldRun:
    """What :func:`run_fence_world` returns: each unit's run, its leader (its machine's
    waits), the fence bus's message count and every IR return off another unit's robot,
    (t, unit, robot, ranger, other unit, other robot)."""

    runs: list[UnitRun]
    leaders: list[FenceLeader]
    fence_messages: int
    foreign_ir: list[tuple[float, int, int, int, int, int]] = field(default_factory=list)


class WorldBus:
    """The buses of the world as the one bus :func:`~mjpatrol.formation.loop.run_loop`
    delivers from: each unit's formation bus (recipients offset to global robot ids) and
    the fence bus (recipient: unit j's leader)."""

    def __init__(
        self, buses: Sequence[Bus], offsets: Sequence[int], fence: Bus, leaders: dict[int, int]
    ) -> None:
        self.buses, self.offsets, self.fence, self.leaders = buses, offsets, fence, leaders

    def next_time(self) -> float:
        return min([b.next_time() for b in self.buses] + [self.fence.next_time()])

    def due(self, t: float) -> Iterator[tuple[float, int, Message]]:
        for b, off in zip(self.buses, self.offsets, strict=True):
            for tt, rid, msg in b.due(t):
                yield tt, off + rid, msg
        for tt, rid, msg in self.fence.due(t):
            if rid in self.leaders:  # a unit dead from the start hears nothing
                yield tt, self.leaders[rid], msg


class SplitTruth:
    """The world's ground truth, handed on to each unit's recorder: robots by their
    local ids, obstacles by their index in the unit's own list (another unit's obstacle
    is judged there), IR returns off another unit's robot kept apart (``foreign``)."""

    def __init__(self, owner, recorders, obstacle_owner, foreign) -> None:
        self.owner, self.recorders = owner, recorders  # owner[g] = (unit, local id)
        self.obstacle_owner = obstacle_owner  # global obstacle -> (unit, local index)
        self.foreign = foreign

    def saw(self, t: float, robot: int, obstacle: int, ranger: str) -> None:
        u, i = self.owner[robot]
        ou, oi = self.obstacle_owner[obstacle]
        if ou == u:
            self.recorders[u].truth.saw(t, i, oi, ranger)

    def touched(self, robot: int, obstacle: int) -> None:
        u, i = self.owner[robot]
        ou, oi = self.obstacle_owner[obstacle]
        if ou == u:
            self.recorders[u].truth.touched(i, oi)

    def saw_robot(self, t: float, robot: int, ranger: int, other: int) -> None:
        u, i = self.owner[robot]
        v, j = self.owner[other]
        if v == u:
            self.recorders[u].truth.saw_robot(t, i, ranger, j)
        else:
            self.foreign.append((t, u, i, ranger, v, j))

    def lying(self, fallen: Sequence[bool]) -> None:
        """Which robots lie fallen now (physics): each unit's own."""
        for u, rec in enumerate(self.recorders):
            rec.truth.lying([f for g, f in enumerate(fallen) if self.owner[g][0] == u])


class SplitRecorder:
    """The world's log, recorded into one :class:`LogRecorder` per unit."""

    def __init__(self, recorders: list[LogRecorder], offsets: list[int], owner) -> None:
        self.recorders, self.offsets, self.owner = recorders, offsets, owner

    def _parts(self, rows: Sequence[Any]) -> Iterator[tuple[LogRecorder, Sequence[Any]]]:
        for rec, off in zip(self.recorders, self.offsets, strict=True):
            yield rec, rows[off : off + rec.n]

    def poses(self, true: Sequence[Pose], odom: Sequence[Pose]) -> None:
        for (rec, t), (_, o) in zip(self._parts(true), self._parts(odom), strict=True):
            rec.poses(t, o)

    def commands(
        self,
        commands: Sequence[tuple[float, float, Command]],
        observations: Sequence[Observation],
        cameras: Sequence[int] = (),
    ) -> None:
        for u, ((rec, c), (_, o)) in enumerate(
            zip(self._parts(commands), self._parts(observations), strict=True)
        ):
            rec.commands(c, o, [self.owner[g][1] for g in cameras if self.owner[g][0] == u])


@dataclass
class UnitsTeam:
    """Every unit's controllers as one team (global ids), its buses and recorders."""

    team: list[Any]
    bus: WorldBus
    log: SplitRecorder
    truth: SplitTruth
    offsets: list[int]
    buses: list[Bus]
    recorders: list[LogRecorder]
    leaders: list[FenceLeader]
    anchor: dict[int, int]  # global follower -> global anchor
    poses: list[Pose]  # every robot's start pose (fence frame)
    kids: list[list[Any]]  # per unit: its SeedSequence children (noise streams)
    foreign: list[tuple[float, int, int, int, int, int]]
    obstacle_owner: list[tuple[int, int]]


def build_units(
    units: Sequence[WorldUnit],
    controller: str,
    steps: int,
    speed: float,
    timeout: float,
    latency: float,
    fence: Bus,
    broadcast_period: float = 0.5,
    limits: Limits = DEFAULT_LIMITS,
) -> UnitsTeam:
    """The world's team for ``steps`` control steps: unit by unit, its controllers on its
    own formation bus (seeded as a lone unit's run), its leader the unit's fence machine
    in a :class:`FenceLeader`."""
    team: list[Any] = []
    buses: list[Bus] = []
    offsets: list[int] = []
    owner: list[tuple[int, int]] = []
    leaders: dict[int, int] = {}  # fence bus id (the unit's index on the fence) -> robot
    anchor: dict[int, int] = {}
    poses: list[Pose] = []
    kids_all: list[list[Any]] = []
    fence_leaders: list[FenceLeader] = []
    obstacle_owner: list[tuple[int, int]] = []
    for u, unit in enumerate(units):
        f, off = unit.formation, len(poses)
        kids = np.random.SeedSequence(unit.seed).spawn(2 * f.n + 1)
        bus_seed = int(np.random.default_rng(kids[2 * f.n]).integers(2**31))
        bus = Bus(f.n, latency=latency, seed=bus_seed)
        pose = (unit.plan.start, unit.plan.lateral, 0.0)  # the unit frame's origin
        members: list[Any] = build_team(
            f,
            unit.route,
            controller,
            bus,
            broadcast_period,
            leader_pose=pose,
            wrap_follower=avoid_wrapper(f, {}) if unit.obstacles else None,
            broadcast="all" if unit.obstacles else "anchors",  # the step-arounds listen
            limits=limits,
            switch=SwitchParams(timeout=timeout),
        )
        lead = FenceLeader(
            unit.machine,
            speed,
            limits,
            turn_side=unit.turn_side,
            lane=unit.lane,
            arc_speed=unit.arc_speed,
        )
        if f.leader in f.anchors():  # Broadcasting: it sends its odometry to its followers
            members[f.leader].inner = lead
        else:  # a formation of one
            members[f.leader] = lead
        fence_leaders.append(lead)
        poses.extend(f.ideal_poses(pose))
        owner.extend((u, i) for i in range(f.n))
        anchor.update({off + s.robot: off + s.anchor for s in f.slots})
        obstacle_owner.extend((u, k) for k in range(len(unit.obstacles)))
        team.extend(members)
        buses.append(bus)
        offsets.append(off)
        kids_all.append(list(kids))
        leaders[unit.machine.robot_id] = off + f.leader
    recorders = [LogRecorder(unit.formation.n, steps) for unit in units]
    foreign: list[tuple[float, int, int, int, int, int]] = []
    truth = SplitTruth(owner, recorders, obstacle_owner, foreign)
    return UnitsTeam(
        team,
        WorldBus(buses, offsets, fence, leaders),
        SplitRecorder(recorders, offsets, owner),
        truth,
        offsets,
        buses,
        recorders,
        fence_leaders,
        anchor,
        poses,
        kids_all,
        foreign,
        obstacle_owner,
    )


def finish_units(
    units: Sequence[WorldUnit], ut: UnitsTeam, controller: str, dt: float
) -> list[UnitRun]:
    """Each unit's run (its log in its own frame) after the world ran."""
    runs = []
    for u, unit in enumerate(units):
        off, n = ut.offsets[u], unit.formation.n
        flog = ut.recorders[u].finish(
            unit.formation, unit.route, controller, dt, ut.team[off : off + n], ut.buses[u]
        )
        runs.append(UnitRun(unit.plan, to_unit_frame(flog, unit.plan), unit.obstacles, {}))
    return runs


def combined_formation(units: Sequence[WorldUnit]) -> Formation:
    """Every robot of the world as one formation (global ids), for building a physics
    scene at the units' start poses: unit 0's leader leads, every other unit's leader is
    a slot of it at its start offset, every follower a slot of its own anchor."""
    slots: list[Slot] = []
    first = units[0]
    lead0 = first.formation.leader
    off = 0
    for u, unit in enumerate(units):
        f = unit.formation
        if u > 0:
            dx = unit.plan.start - first.plan.start
            dy = unit.plan.lateral - first.plan.lateral
            slots.append(Slot(off + f.leader, lead0, dx, dy))
        slots.extend(Slot(off + s.robot, off + s.anchor, s.x, s.y) for s in f.slots)
        off += f.n
    return Formation(off, lead0, tuple(slots), name="units")


def obstacle_to_fence(ob: Obstacle, plan: UnitPlan) -> Obstacle:
    """An obstacle of the unit's frame in the fence frame."""
    s, lat = plan.to_fence(np.array([ob.x, ob.y]))
    yaw = ob.yaw + (0.0 if plan.heading > 0 else np.pi)
    return Obstacle(ob.id, ob.shape, float(s), float(lat), ob.size, ob.height, yaw)


def to_unit_frame(log: FormationLog, plan: UnitPlan) -> FormationLog:
    """The log's poses moved from the fence frame to the unit's frame (its leader's start
    at the origin; every unit of a world faces +x at the start)."""
    if plan.heading < 0:
        raise ValueError("a world unit starts facing +x")
    for arr in (log.true, log.odom):
        arr[:, :, 0] -= plan.start
        arr[:, :, 1] -= plan.lateral
    return log
