"""The control loop both formation engines run (docs/formations.md).

An engine supplies a :class:`World` (its robots, sensors and physics) and
:func:`run_loop` does the rest, the same way for the kinematic unicycles and for the
MuJoCo quadrupeds. Each control step k at t = k·dt:

1. the bus delivers every message due by t (:func:`deliver`), and the log records every
   robot's true and odometry pose;
2. the world senses: one :class:`~mjpatrol.formation.interface.Observation` per robot,
   with a head-camera frame only for the followers whose controller reads it
   (``uses_camera``, True where a controller lacks it: camera on demand), and, for
   those that look at their IR spot (``looks_at_spot``), at every step where a head
   IR ranger has a return;
3. each controller steps on its own observation; its command, saturated by the gait's
   :class:`~mjpatrol.formation.interface.Limits`, goes to the log and to the world;
4. the world advances by dt.

The robots sense at the same instant t, then all move: no robot's motion during step k
changes what another senses at step k.

**Stepping from outside.** :func:`loop_steps` is the loop as a generator: it yields a
:class:`Tick` (k, t, every robot's true pose and observation) between 2. and 3. and goes
on when resumed, so a caller (``mjpatrol.envs``) can look at the observations and set
what its own controllers will command before the team steps. :func:`run_loop` runs it
through; an engine's run written as a generator (``yield from loop_steps(...)``) is made
a plain function by :func:`drained`, so the stepped run and the plain one are one code.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import ParamSpec, Protocol, TypeVar

from mjpatrol.core.bus import Bus, Message
from mjpatrol.core.geometry import Pose
from mjpatrol.formation.interface import Command, Controller, Limits, Observation
from mjpatrol.formation.log import LogRecorder

#: what the loop hands the world and the log per robot: (v, w, cmd), the body velocity
#: saturated by the Limits and the controller's command
Actuation = tuple[float, float, Command]


class World(Protocol):
    """An engine's side of :func:`run_loop`."""

    #: the robots with a head camera (the followers), in id order
    cameras: Sequence[int]

    def poses(self) -> tuple[Sequence[Pose], Sequence[Pose]]:
        """Every robot's true pose (for the log only) and odometry pose, now."""
        ...

    def sense(
        self,
        k: int,
        t: float,
        messages: Sequence[tuple[Message, ...]],
        cameras: Sequence[int],
        looks: Sequence[int] = (),
    ) -> list[Observation]:
        """Every robot's observation at step ``k`` (time t), with the ``messages``
        delivered to it; frames only for the robots in ``cameras`` (patch vision and
        ``spot``) and for those in ``looks`` whose head IR has a return (``spot``)."""
        ...

    def actuate(self, commands: Sequence[Actuation]) -> None:
        """Hand every robot its command: (v, w, cmd) by robot id, the saturated body
        velocity (v, w) and the controller's ``cmd`` (head target and labels)."""
        ...

    def advance(self, k: int, t: float) -> None:
        """Move the world from t to t + dt."""
        ...


class Timing(Protocol):
    """Where :func:`run_loop` adds the wall time of its own work (bus, log, controllers)."""

    control: float


def deliver(bus: Bus, n: int, t: float) -> list[tuple[Message, ...]]:
    """The messages the bus delivers by ``t`` (1e-9 s early included), per recipient in
    delivery order."""
    if bus.next_time() > t + 1e-9:  # most steps: nothing due
        return [()] * n
    inbox: list[list[Message]] = [[] for _ in range(n)]
    for _, robot, msg in bus.due(t):
        inbox[robot].append(msg)
    return [tuple(box) for box in inbox]


def cameras_on(world: World, team: Sequence[Controller]) -> list[int]:
    """The robots with a camera whose controller reads the next frame (camera on demand)."""
    return [i for i in world.cameras if getattr(team[i], "uses_camera", True)]


def lookers(world: World, team: Sequence[Controller]) -> list[int]:
    """The robots with a camera whose controller looks at its IR spot (``looks_at_spot``,
    fixed for a run: read once)."""
    return [i for i in world.cameras if getattr(team[i], "looks_at_spot", False)]


def step_team(
    team: Sequence[Controller], t: float, observations: Sequence[Observation], limits: Limits
) -> list[Actuation]:
    """Every controller's step on its own observation: (v, w, cmd) by robot, the body
    velocity saturated by ``limits``."""
    # the lengths checked here: zip(strict=True) parses its keyword at every call
    if len(observations) != len(team):
        raise ValueError(f"{len(observations)} observations for {len(team)} controllers")
    commands = []
    for controller, obs in zip(team, observations):
        cmd = controller.step(t, obs)
        v, w = limits.clip(cmd.v, cmd.omega)
        commands.append((v, w, cmd))
    return commands


@dataclass(slots=True)
class Tick:
    """Control step ``k`` (time t) once the world has sensed, before the team steps:
    every robot's true pose (ground truth: for judging only; a copy of the step's) and
    observation. Built at every step and never read by the loop again (a plain slotted
    dataclass: a frozen one costs three times as much to build)."""

    k: int
    t: float
    true: Sequence[Pose]
    observations: Sequence[Observation]


R = TypeVar("R")
P = ParamSpec("P")
#: a run written as a generator: it yields every control step's :class:`Tick` and
#: returns the run's result
Stepped = Generator[Tick, None, R]


def run_loop(
    world: World,
    team: Sequence[Controller],
    bus: Bus,
    limits: Limits,
    steps: int,
    dt: float,
    log: LogRecorder,
    timing: Timing | None = None,
    after_step: Callable[[int, float], None] | None = None,
) -> None:
    """Run ``steps`` control steps of ``dt`` s (see the module docstring), recording into
    ``log``. ``team``: the controllers by robot id. ``timing.control`` (when given) gets
    the loop's own wall time; ``after_step(k, t)`` is called after each step's advance."""
    for _ in loop_steps(world, team, bus, limits, steps, dt, log, timing, after_step):
        pass


def loop_steps(
    world: World,
    team: Sequence[Controller],
    bus: Bus,
    limits: Limits,
    steps: int,
    dt: float,
    log: LogRecorder,
    timing: Timing | None = None,
    after_step: Callable[[int, float], None] | None = None,
) -> Stepped[None]:
    """:func:`run_loop` as a generator: it yields each step's :class:`Tick` once the
    world has sensed and goes on (the team steps) when resumed. Wall time spent by the
    caller between a yield and the resumption is not in ``timing.control``."""
    n = len(team)
    looking = lookers(world, team)
    clock = time.perf_counter
    start = 0.0
    for k in range(steps + 1):
        if timing is not None:
            start = clock()
        t = k * dt
        messages = deliver(bus, n, t)
        true, odom = world.poses()
        log.poses(true, odom)
        if timing is not None:
            timing.control += clock() - start
        if k == steps:
            break
        cameras = cameras_on(world, team)
        looks = [i for i in looking if i not in cameras] if looking else looking
        observations = world.sense(k, t, messages, cameras, looks)
        yield Tick(k, t, tuple(true), observations)  # the world's poses: a copy
        if timing is not None:
            start = clock()
        commands = step_team(team, t, observations, limits)
        log.commands(commands, observations, cameras)
        world.actuate(commands)
        if timing is not None:
            timing.control += clock() - start
        world.advance(k, t)
        if after_step is not None:
            after_step(k, t)


def drained(steps: Callable[P, Stepped[R]], name: str) -> Callable[P, R]:
    """The plain function ``name`` of a run written as a generator (:data:`Stepped`):
    it runs ``steps`` to the end and returns its result (same arguments, same doc)."""

    @functools.wraps(steps)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        gen = steps(*args, **kwargs)
        try:
            while True:
                next(gen)
        except StopIteration as stop:
            result: R = stop.value
        return result

    run.__name__ = name
    run.__qualname__ = name
    return run
