"""One formation run stepped from outside: what ``formation_v0`` and
``mjpatrol/FormationFollower-v0`` share (docs/envs.md).

The run is the one ``mjpatrol simulate formation`` makes: the engine's own run
(``formation_kinematic_steps`` / ``formation_steps``, the generators behind
``run_formation_kinematic`` / ``run_formation``) builds the world, the team
(:func:`mjpatrol.formation.team.build_team`) and the bus and runs the control loop at
10 Hz (:func:`mjpatrol.formation.loop.loop_steps`). The agents' followers are replaced
(``wrap_follower``) by :class:`_Agent` controllers, which carry out the agents' actions;
an anchor's broadcasts go on. The run stops at every control step's
:class:`~mjpatrol.formation.loop.Tick`, once the world has sensed: the agents'
observations go to the caller, and the run goes on (the team steps) with the actions of
the caller's next ``step``. No thread: the run lives in the caller's (a physics scene's
GL context too). The world's true poses go to the reward only.

Observation of one follower, from its own sensors (float32):

- ``patch`` (6,): this frame's estimate of its anchor's patch: (seen, range m, bearing
  rad, range σ, bearing σ, range valid); zeros when not seen;
- ``ir`` (3,): IR ranges (near, far, chest) in m; nothing in a ranger's window reads as
  the window's far end (0.5, 1.5, 0.9 m);
- ``odometry`` (5,): own odometry pose (x, y, θ) and twist (v, ω) (a physics odometry's
  speed is 0 until its averaging window fills);
- ``pan`` (1,): measured head pan (rad);
- ``broadcast`` (7,): the newest broadcast heard from the leader (every formation's
  leader broadcasts: it anchors a follower): (heard, age s, x, y, θ, v, ω), zeros before
  the first.

Action (float32): (v m/s, ω rad/s, pan rad) within the gait's limits and the pan range;
the body command is saturated by :class:`~mjpatrol.formation.interface.Limits` as every
controller's is. Reward after a step: minus the follower's formation error then, |p_F −
p*| with p* its ideal slot on the leader's TRUE pose (:func:`mjpatrol.formation.metrics.
slot_errors`): ground truth, for the reward only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from mjpatrol.core.errors import UserError
from mjpatrol.engines.kinematic.formation import formation_kinematic_steps
from mjpatrol.formation.control.combine import AdaptiveParams, SwitchParams
from mjpatrol.formation.control.names import CONTROLLERS
from mjpatrol.formation.courses import course_names, footprint, load_course
from mjpatrol.formation.interface import DEFAULT_LIMITS, IR_RANGES, ODOM, Command, Observation
from mjpatrol.formation.loop import Stepped, Tick
from mjpatrol.formation.metrics import slot_errors
from mjpatrol.formation.route import Route, parse_route
from mjpatrol.formation.shape import Formation, triangle
from mjpatrol.locomotion.head import PAN_LIMIT

DT = 0.1  # s: the control step, 10 Hz
#: the leader's walking speed on an obstacle course (the Chapter 9 trials' 0.15 m/s)
COURSE_SPEED = 0.15
ENGINES = ("kinematic", "mujoco")
IR_FAR = np.array([hi for _, hi in IR_RANGES], dtype=np.float32)


def observation_space() -> spaces.Dict:
    """One follower's observation (module docstring)."""
    inf = np.inf
    return spaces.Dict(
        {
            "patch": spaces.Box(
                np.array([0, 0, -math.pi, 0, 0, 0], np.float32),
                np.array([1, inf, math.pi, inf, inf, 1], np.float32),
                dtype=np.float32,
            ),
            "ir": spaces.Box(np.zeros(3, np.float32), IR_FAR, dtype=np.float32),
            "odometry": spaces.Box(-inf, inf, (5,), np.float32),
            # measured: the head may pass the commanded range a little on its way
            "pan": spaces.Box(-math.pi, math.pi, (1,), np.float32),
            "broadcast": spaces.Box(
                np.array([0, 0, -inf, -inf, -inf, -inf, -inf], np.float32),
                np.array([1, inf, inf, inf, inf, inf, inf], np.float32),
                dtype=np.float32,
            ),
        }
    )


def action_space() -> spaces.Box:
    """(v, ω, pan) within the default gait limits and the pan range."""
    lim = DEFAULT_LIMITS
    return spaces.Box(
        np.array([lim.v_min, -lim.w_max, -PAN_LIMIT], np.float32),
        np.array([lim.v_max, lim.w_max, PAN_LIMIT], np.float32),
        dtype=np.float32,
    )


@dataclass(frozen=True)
class Course:
    """The leader's route and the episode's default length (s)."""

    route: Route
    duration: float


def as_course(course: Any) -> Course:
    """A :class:`Route`, ``straight``, ``turn:DEG``, a course JSON (``simulate
    formation --course``), or an obstacle course (a bundled name such as ``right``, a
    ``.toml``, or an ObstacleCourse), walked as the Chapter 9 trials walk it (unjittered)."""
    if isinstance(course, Route):
        return Course(
            course, 40.0 if course.legs[0][1] == math.inf else course.nominal_duration() + 20.0
        )
    if hasattr(course, "obstacles") and hasattr(course, "length"):
        return _obstacle_course(course)
    text = str(course)
    if text in course_names() or Path(text).suffix.lower() == ".toml":
        return _obstacle_course(load_course(text))
    route = parse_route(text)
    return Course(route, 40.0 if text == "straight" else route.nominal_duration() + 20.0)


def _obstacle_course(oc: Any) -> Course:
    legs = (("waypoints", ((oc.length, 0.0),)),)
    route = Route(
        legs, COURSE_SPEED, obstacles=tuple(footprint(o) for o in oc.obstacles), name=oc.name
    )
    # as the trials: the course, the followers' lag behind the leader (0.6 m), 2 s more
    return Course(route, oc.length / COURSE_SPEED + 0.6 / COURSE_SPEED + 2.0)


class _Agent:
    """An agent's follower inside the engine: it carries out the agent's last action."""

    uses_camera = True

    def __init__(self, robot: int, run: FormationRun) -> None:
        self.robot, self.run = robot, run

    def step(self, t: float, obs: Observation) -> Command:
        v, w, pan = self.run.actions[self.robot]
        return Command(v, w, pan, head="fixed", mode="agent")


class FormationRun:
    """The engine run behind the environments: start it, step it, read it."""

    def __init__(
        self,
        engine: str = "kinematic",
        course: Any = "turn:90",
        agents: Sequence[int] | None = None,
        *,
        formation: Formation | None = None,
        controller: str = "multiplexing",
        duration: float | None = None,
        noise: float = 0.0,
        latency: float = 0.05,
        drop: float = 0.0,
    ) -> None:
        if engine not in ENGINES:
            raise UserError(f"engine {engine!r}", "use engine='kinematic' or 'mujoco'")
        if controller not in CONTROLLERS:
            raise UserError(f"controller {controller!r}", f"choose one of {', '.join(CONTROLLERS)}")
        self.engine, self.controller = engine, controller
        self.formation = formation or triangle()
        self.course = as_course(course)
        self.duration = float(duration) if duration is not None else self.course.duration
        if not (self.duration >= DT and math.isfinite(self.duration)):
            raise UserError(f"duration {self.duration}", f"give a finite duration >= {DT} s")
        followers = [s.robot for s in self.formation.slots]
        self.agents = list(followers if agents is None else agents)
        if not self.agents or any(a not in followers for a in self.agents):
            raise UserError(f"agents {self.agents}", f"choose among the followers {followers}")
        self.noise, self.latency, self.drop = float(noise), float(latency), float(drop)
        self.steps = int(round(self.duration / DT))  # the agents act at steps 0 .. steps-1
        self.slots = {
            s.robot: self.formation.slot_in_leader_frame(s.robot) for s in self.formation.slots
        }
        self._steps: Stepped[Any] | None = None
        self.actions: dict[int, tuple[float, float, float]] = {}
        self.result: Any = None
        self.scene: Any = None  # physics: the scene, kept between episodes

    # ------------------------------------------------------------------ the run
    def start(self, seed: int) -> tuple[dict[int, dict[str, np.ndarray]], dict[int, float]]:
        """Start an episode of ``seed``: every agent's first observation, its error."""
        self._abandon()
        self.seed = int(seed)
        self.result = None
        self.k, self.t = 0, 0.0
        self.heard = {a: np.zeros(7, np.float32) for a in self.agents}
        self.heard_sent = {a: -math.inf for a in self.agents}
        self._steps = self._run()
        return self._take(next(self._steps))  # steps >= 1: the run has a first tick

    def step(self, actions: dict[int, Any]) -> tuple[dict, dict[int, float], bool]:
        """Carry out one action per agent for one control step: the next observations,
        the errors after the step, and whether the episode ended (then the engine runs
        one more step, with the agents standing, to finish its log)."""
        if self._steps is None:
            raise RuntimeError("the episode has not started or has ended: start() it")
        lo, hi = ACTION_LOW, ACTION_HIGH
        act = {}
        for a in self.agents:
            x = np.clip(np.asarray(actions[a], dtype=np.float64).reshape(3), lo, hi)
            act[a] = (float(x[0]), float(x[1]), float(x[2]))
        self.actions = act
        try:
            tick = next(self._steps)
        except BaseException:  # the engine raised: its run is over
            self._steps = None
            raise
        obs, err = self._take(tick)
        done = self.k >= self.steps
        if done:  # the agents stand for the engine's last step
            self.actions = {a: (0.0, 0.0, 0.0) for a in self.agents}
            try:
                next(self._steps)
            except StopIteration as end:
                self.result = end.value
            else:
                raise AssertionError("the engine ran past the episode")
            self._steps = None
        return obs, err, done

    def fallen(self, robot: int) -> bool | None:
        """After the episode: did ``robot`` lie fallen at any step (physics; the engine's
        fall detection, :mod:`mjpatrol.locomotion.falls`)? None where robots cannot fall."""
        log = getattr(self.result, "log", self.result)
        fell = getattr(log, "fallen", None)
        return None if fell is None else bool(np.asarray(fell)[robot].any())

    def close(self) -> None:
        """End the run; release the physics scene's GL contexts."""
        self._abandon()
        if self.scene is not None:
            self.scene.close()
            self.scene = None

    def _abandon(self) -> None:
        """Drop an episode still running (its engine run is closed where it stopped)."""
        if self._steps is not None:
            self._steps.close()
            self._steps = None

    def _run(self) -> Stepped[Any]:
        common = dict(
            noise=self.noise,
            seed=self.seed,
            latency=self.latency,
            drop=self.drop,
            wrap_follower=self._wrap,
            **_switching(),
        )
        f, route = self.formation, self.course.route
        run_for = (self.steps + 1) * DT  # the last observation is sensed at step `steps`
        if self.engine == "kinematic":
            return formation_kinematic_steps(f, route, self.controller, run_for, **common)
        from mjpatrol.engines.mujoco.formation import formation_steps
        from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene

        if self.scene is None:  # built once, reset by every run (its camera reused)
            self.scene = build_formation_scene(f, obstacles=route.obstacles)
        return formation_steps(f, route, self.controller, run_for, scene=self.scene, **common)

    def _wrap(self, robot: int, controller: Any) -> Any:
        if robot not in self.agents:
            return controller
        return _Agent(robot, self)  # build_team wraps it to broadcast, as every robot

    def _take(self, tick: Tick) -> tuple[dict[int, dict[str, np.ndarray]], dict[int, float]]:
        self.k, self.t = tick.k, tick.t
        obs = {a: self._observe(a, tick.observations[a]) for a in self.agents}
        return obs, self._errors(tick.true)

    def _errors(self, true: Sequence[Sequence[float]]) -> dict[int, float]:
        lead = np.asarray([true[self.formation.leader]], dtype=float)
        out = {}
        for a in self.agents:
            e, _ = slot_errors(lead, np.asarray([true[a]], dtype=float), self.slots[a])
            out[a] = float(e[0])
        return out

    def _observe(self, a: int, obs: Observation) -> dict[str, np.ndarray]:
        p = obs.patch
        patch = np.zeros(6, np.float32)
        if p is not None:
            patch[:] = (1.0, p.range, p.bearing, p.range_std, p.bearing_std, float(p.range_valid))
        ir = np.minimum(np.asarray(obs.ir if obs.ir else (math.inf,) * 3, np.float64), IR_FAR)
        v, w = (x if math.isfinite(x) else 0.0 for x in obs.twist)
        for m in obs.messages:
            if m.kind == ODOM and m.sender == self.formation.leader and m.sent > self.heard_sent[a]:
                self.heard_sent[a] = m.sent
                self.heard[a][2:] = m.payload
                self.heard[a][0] = 1.0
        heard = self.heard[a].copy()
        if heard[0]:
            heard[1] = obs.t - self.heard_sent[a]
        return {
            "patch": patch,
            "ir": ir.astype(np.float32),
            "odometry": np.array([*obs.pose, v, w], np.float32),
            "pan": np.array([obs.pan], np.float32),
            "broadcast": heard,
        }


def _switching() -> dict[str, Any]:
    """The scripted followers' parameters, as ``simulate formation``'s defaults."""
    return {"switch": SwitchParams(tolerance=0.05, timeout=8.0), "adaptive": AdaptiveParams()}


ACTION_LOW = action_space().low.astype(np.float64)
ACTION_HIGH = action_space().high.astype(np.float64)
