"""What a formation run produced, in the same form for both engines.

:class:`FormationLog` is what :mod:`mjpatrol.formation.metrics`, the plots and the
scenarios read; :class:`LogRecorder` fills it step by step from
:func:`mjpatrol.formation.loop.run_loop`, and :class:`GroundTruth` holds what an engine
knows of the world for judging only (which obstacles each robot saw and touched), never
for control.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mjpatrol.core.bus import Bus
from mjpatrol.core.geometry import Pose
from mjpatrol.formation.interface import Command, Observation
from mjpatrol.formation.route import Route
from mjpatrol.formation.shape import Formation

#: one valid IR reading as the world knows it: (t, robot, obstacle index, "head" | "chest")
IrHit = tuple[float, int, int, str]


@dataclass
class FormationLog:
    """Everything a run produced: ground truth, what each controller did, and the
    controllers themselves (their loss / switch / drift records)."""

    formation: Formation
    course: Route
    controller: str
    dt: float
    t: np.ndarray  # (N,)
    true: np.ndarray  # (n, N, 3)
    odom: np.ndarray  # (n, N, 3)
    cmd: np.ndarray  # (n, N, 2); the last step commands nothing (zeros)
    modes: list[list[str | None]]  # per robot: mode label per step (None at the last)
    heads: list[list[str | None]]  # per robot: head label per step (None at the last)
    seen: np.ndarray  # (n, N) bool: a patch estimate this frame
    team: list[Any]  # the controllers, by robot id
    leg_ends: list[tuple[float, str]]  # the leader's (time, leg kind) at each leg's end
    obstacle_seen: list[set[int]] = field(default_factory=list)  # per robot: obstacle ids
    contacts: list[set[int]] = field(default_factory=list)  # per robot: obstacle ids touched
    messages: tuple[int, int] = (0, 0)  # (sent, dropped)
    # ground truth of every valid IR reading, for judging only
    ir_hits: list[IrHit] = field(default_factory=list)
    # (n, N) bool: the controller wanted a camera frame at this step (camera on demand)
    wanted: np.ndarray | None = None
    # (n, N) bool: the robot lay fallen (locomotion.falls.is_fallen); None: the engine's
    # robots cannot fall (kinematic unicycles)
    fallen: np.ndarray | None = None
    # every valid IR reading whose ray met a robot first: (t, robot, ranger, robot hit)
    ir_on_robot: list[tuple[float, int, int, int]] = field(default_factory=list)

    def wanted_of(self, robot: int) -> np.ndarray | None:
        """Steps at which ``robot``'s controller wanted a camera frame (None: unknown)."""
        return None if self.wanted is None else self.wanted[robot]


@dataclass
class GroundTruth:
    """Which obstacles each robot's IR saw (``obstacle_seen``, ``ir_hits``) and which it
    touched (``contacts``): the world's knowledge, for the log and the judging only."""

    obstacle_seen: list[set[int]]
    contacts: list[set[int]]
    ir_hits: list[IrHit] = field(default_factory=list)
    ir_on_robot: list[tuple[float, int, int, int]] = field(default_factory=list)
    fallen: list[tuple[bool, ...]] | None = None  # per step, per robot (physics only)

    @classmethod
    def of_team(cls, n: int) -> GroundTruth:
        return cls([set() for _ in range(n)], [set() for _ in range(n)])

    def saw(self, t: float, robot: int, obstacle: int, ranger: str) -> None:
        """A valid IR reading of ``robot``'s ``ranger`` ("head" or "chest") came from
        ``obstacle`` (its index in the course)."""
        self.obstacle_seen[robot].add(obstacle)
        self.ir_hits.append((t, robot, obstacle, ranger))

    def touched(self, robot: int, obstacle: int) -> None:
        self.contacts[robot].add(obstacle)

    def saw_robot(self, t: float, robot: int, ranger: int, other: int) -> None:
        """A valid IR reading of ``robot``'s ranger ``ranger`` (0 near, 1 far, 2 chest)
        came off robot ``other``."""
        self.ir_on_robot.append((t, robot, ranger, other))

    def lying(self, fallen: Sequence[bool]) -> None:
        """Which robots lie fallen now (called at every step, the last one included)."""
        if self.fallen is None:
            self.fallen = []
        self.fallen.append(tuple(fallen))


#: rows a :class:`_Block` holds as Python tuples before it turns them into an array
BLOCK_ROWS = 512


class _Block:
    """Rows of ``width`` floats appended step by step, turned into an array every
    :data:`BLOCK_ROWS` rows while they are fresh: converting a whole run's tuples at its
    end costs several times more, since by then they lie scattered over the heap."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.rows: list[Sequence[float]] = []
        self.blocks: list[np.ndarray] = []

    def extend(self, rows: Sequence[Sequence[float]]) -> None:
        self.rows.extend(rows)
        if len(self.rows) >= BLOCK_ROWS:
            self._flush()

    def _flush(self) -> None:
        if self.rows:
            # fromiter over the flat numbers: twice as fast as np.array on the tuples
            count = len(self.rows) * self.width
            flat = np.fromiter(itertools.chain.from_iterable(self.rows), dtype=float, count=count)
            self.blocks.append(flat.reshape(-1, self.width))
            self.rows = []

    def array(self) -> np.ndarray:
        """Every row so far, as one (rows, width) array."""
        self._flush()
        return np.concatenate(self.blocks) if self.blocks else np.zeros((0, self.width))


class LogRecorder:
    """Fills a :class:`FormationLog` for ``n`` robots over ``steps`` control steps, step
    by step: :meth:`poses` at every step (steps + 1 of them, the last one's included),
    :meth:`commands` at every step but the last, then :meth:`finish`."""

    def __init__(self, n: int, steps: int) -> None:
        self.n, self.steps = n, steps
        # step by step, robot by robot: poses; (v, ω, seen, wanted); the labels
        self._true, self._odom = _Block(3), _Block(3)
        self._rows = _Block(4)
        self._modes: list[str] = []
        self._heads: list[str] = []
        self.truth = GroundTruth.of_team(n)

    def poses(self, true: Sequence[Pose], odom: Sequence[Pose]) -> None:
        """Every robot's true and odometry pose now (copied: plain tuples of floats)."""
        self._true.extend(true)
        self._odom.extend(odom)

    def commands(
        self,
        commands: Sequence[tuple[float, float, Command]],
        observations: Sequence[Observation],
        cameras: Sequence[int] = (),
    ) -> None:
        """This step's commands, (v, w, cmd) by robot with the saturated body velocity
        the engine carried out and the controller's labels, whether each robot's
        observation had a patch, and whether its controller wanted a frame (``cameras``)."""
        if len(commands) != len(observations):
            raise ValueError(f"{len(commands)} commands for {len(observations)} observations")
        rows = []
        for i, ((v, w, cmd), obs) in enumerate(zip(commands, observations)):
            rows.append((v, w, obs.patch is not None, i in cameras))
            self._modes.append(cmd.mode)
            self._heads.append(cmd.head)
        self._rows.extend(rows)

    def finish(
        self,
        formation: Formation,
        route: Route,
        controller: str,
        dt: float,
        team: list[Any],
        bus: Bus,
    ) -> FormationLog:
        n, steps = self.n, self.steps
        N = steps + 1
        # (robot, step, (v, ω, seen, wanted)), the last step's row all zeros
        rows = np.zeros((n, N, 4))
        rows[:, :steps] = _robot_major(self._rows.array(), n)
        fallen = None
        if self.truth.fallen is not None:
            fallen = np.array(self.truth.fallen, dtype=bool).reshape(-1, n).T[:, :N]
        modes: list[list[str | None]] = [[*self._modes[i::n], None] for i in range(n)]
        heads: list[list[str | None]] = [[*self._heads[i::n], None] for i in range(n)]
        return FormationLog(
            formation=formation,
            course=route,  # the log's field keeps the public word (JSON "course")
            controller=controller,
            dt=dt,
            t=np.arange(N) * dt,
            true=_robot_major(self._true.array(), n),
            odom=_robot_major(self._odom.array(), n),
            cmd=np.ascontiguousarray(rows[:, :, :2]),
            modes=modes,
            heads=heads,
            seen=rows[:, :, 2] != 0.0,
            team=team,
            leg_ends=list(team[formation.leader].leg_ends),
            obstacle_seen=self.truth.obstacle_seen,
            contacts=self.truth.contacts,
            messages=(bus.sent, bus.dropped),
            ir_hits=self.truth.ir_hits,
            wanted=rows[:, :, 3] != 0.0,
            fallen=fallen,
            ir_on_robot=self.truth.ir_on_robot,
        )


def _robot_major(rows: np.ndarray, n: int) -> np.ndarray:
    """Step-major rows (step by step, robot by robot) as an (n, steps, width) array."""
    return np.ascontiguousarray(rows.reshape(-1, n, rows.shape[1]).transpose(1, 0, 2))
