"""Formation units patrolling a fence in one kinematic world (issue 25,
docs/formation-patrol.md, "One world").

Every unit's leader and followers are robots of one
:class:`~mjpatrol.engines.kinematic.formation.KinematicWorld`, stepped together by
:func:`mjpatrol.formation.loop.run_loop` with the world's team, bus and recorder of
:mod:`mjpatrol.formation.unit_world`: each robot's camera and IR see every other robot (a
follower's camera finds only its own anchor's patch, by identity, as the physics tracker
finds it by its colour, and any other robot of any unit hides it; IR rays stop at every
robot's body disc), and the leaders run the fence machines of :mod:`mjpatrol.fence.fop`
(:class:`~mjpatrol.formation.fence_leader.FenceLeader`), the code single robots run,
exchanging FOP's messages on a fence bus of their own. Each unit keeps its own formation
bus and its own noise streams, seeded as a lone unit's run
(:func:`~mjpatrol.engines.kinematic.formation.run_formation_kinematic`).

The world frame is the fence frame (x along the fence, y to its left); each unit's log is
returned in its own frame, as a lone unit's run gives it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjpatrol.core.bus import Bus
from mjpatrol.engines.kinematic.formation import (
    CameraNoise,
    CameraParams,
    IrRangers,
    KinematicWorld,
    MotionParams,
    MotionStep,
    SpotModel,
    SyntheticCamera,
    Unicycle,
    kinematic_odometry,
    spot_noise,
)
from mjpatrol.formation.courses import footprint
from mjpatrol.formation.fence_leader import FenceLeader
from mjpatrol.formation.interface import DEFAULT_LIMITS
from mjpatrol.formation.log import LogRecorder
from mjpatrol.formation.loop import run_loop
from mjpatrol.formation.unit_world import (
    UnitsTeam,
    WorldRun,
    WorldUnit,
    build_units,
    finish_units,
    obstacle_to_fence,
)
from mjpatrol.locomotion.noise import DEFAULT_CORRELATION_TIME, MotionNoise

MOTION, CAMERA = MotionParams(), CameraParams()  # the lone-unit engine's defaults


@dataclass
class FenceWorld:
    """A built world, ready for :func:`~mjpatrol.formation.loop.run_loop`: the world and
    the units' team (:class:`~mjpatrol.formation.unit_world.UnitsTeam`)."""

    world: Any
    units: UnitsTeam
    fence: Bus
    steps: int

    # the names the tests and callers read
    @property
    def recorders(self) -> list[LogRecorder]:
        return self.units.recorders

    @property
    def offsets(self) -> list[int]:
        return self.units.offsets

    @property
    def leaders(self) -> list[FenceLeader]:
        return self.units.leaders

    @property
    def foreign(self) -> list[tuple[float, int, int, int, int, int]]:
        return self.units.foreign


def run_fence_world(
    units: Sequence[WorldUnit],
    controller: str,
    duration: float,
    noise: float = 0.0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    speed: float = 0.15,
    dt: float = 0.1,
    latency: float = 0.05,
    fence_bus: Bus | None = None,
) -> WorldRun:
    """Run every unit of ``units`` in one world for ``duration`` s (module docstring);
    ``noise`` in percent (Chapter 9.3.2). ``fence_bus``: the leaders' bus (default: one of
    ``len(units)`` robots with ``latency``)."""
    w = build_fence_world(
        units, controller, duration, noise, timeout, odometry, speed, dt, latency, fence_bus
    )
    ut = w.units
    run_loop(w.world, ut.team, ut.bus, DEFAULT_LIMITS, w.steps, dt, ut.log)  # type: ignore[arg-type]
    runs = finish_units(units, ut, controller, dt)
    return WorldRun(runs, ut.leaders, w.fence.sent, ut.foreign)


def build_fence_world(
    units: Sequence[WorldUnit],
    controller: str,
    duration: float,
    noise: float = 0.0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    speed: float = 0.15,
    dt: float = 0.1,
    latency: float = 0.05,
    fence_bus: Bus | None = None,
    motion: MotionParams = MOTION,
    camera: CameraParams = CAMERA,
) -> FenceWorld:
    """The world of :func:`run_fence_world`, built (its arguments; ``motion``, ``camera``:
    the lone-unit engine's)."""
    ideal = kinematic_odometry(odometry) == "ideal"
    n_fence = max(u.machine.robot_id for u in units) + 1
    fence = fence_bus if fence_bus is not None else Bus(n_fence, latency=latency, seed=0)
    steps = int(round(duration / dt))
    ut = build_units(units, controller, steps, speed, timeout, latency, fence)
    robots: list[Unicycle] = []
    cam_noise: dict[int, CameraNoise] = {}
    spot_streams: dict[int, CameraNoise] = {}
    shapes: list[Any] = []
    for u, unit in enumerate(units):
        f, off, kids = unit.formation, ut.offsets[u], ut.kids[u]
        for i in range(f.n):
            x, y, th = ut.poses[off + i]
            nz = MotionNoise(noise, np.random.default_rng(kids[i]), DEFAULT_CORRELATION_TIME)
            robots.append(Unicycle((x, y, th), (x, y, th), 0.0, nz, ideal))
        for s in f.slots:
            cam_noise[off + s.robot] = CameraNoise(np.random.default_rng(kids[f.n + s.robot]))
            spot_streams[off + s.robot] = spot_noise(kids[f.n + s.robot])
        shapes.extend(footprint(obstacle_to_fence(ob, unit.plan)) for ob in unit.obstacles)
    obstacles = tuple(shapes)
    world = _SharedWorld(
        robots,
        SyntheticCamera(camera, len(robots), ut.anchor, cam_noise, motion.radius, obstacles),
        IrRangers(obstacles, motion.radius, ut.truth),  # type: ignore[arg-type]
        MotionStep.of(motion, dt),
        SpotModel(camera, spot_streams),
    )
    return FenceWorld(world, ut, fence, steps)


class _SharedWorld(KinematicWorld):
    """The kinematic world of several units: every robot's IR is cast at every step,
    obstacles or none (the lone-unit engine skips IR on a course without obstacles),
    so that it sees the other robots of every unit."""

    ir_always = True
