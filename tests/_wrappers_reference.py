"""REFERENCE copies of the follower and broadcast wrappers as of the first speed pass (s3b,
1e26471: ``VisualFollower`` of mjpatrol/formation/followers.py, ``Broadcaster`` and
``Broadcasting`` of mjpatrol/formation/comm.py), kept only to test that the optimised
wrappers give bit-identical runs (tests/test_formation_kinematic_wrappers.py). Do not edit.
"""

from __future__ import annotations

import math

from mjpatrol.fence.bus import Port
from mjpatrol.formation.interface import ODOM, Command, Observation
from mjpatrol.formation.lpsi import VisualController
from mjpatrol.locomotion.head import scan_pattern


class VisualFollower:
    """Visual control alone. A patch lost for longer than ``hold`` stops the follower
    (it cannot know where to go) and its head sweeps wide (mode ``search``) until the patch
    is seen again; each loss is recorded in :attr:`losses`."""

    uses_camera = True  # every mode reads the patch (see SwitchingController.uses_camera)

    def __init__(self, visual: VisualController, scan_amplitude: float = 1.5,
                 scan_period: float = 4.0) -> None:
        self.visual = visual
        self.amp, self.period = scan_amplitude, scan_period
        self.mode = "visual"
        self.losses: list = []
        self.switches: list = []
        self._t_mode = 0.0

    def step(self, t: float, obs: Observation) -> Command:
        if not self.switches:
            self.mode = "reacquire"  # look where the patch should be, from the ideal slot
            self.switches.append((t, "reacquire"))
        if self.mode == "reacquire" and obs.patch is None:
            return Command(0.0, 0.0, self.visual.expected_bearing, "fixed", "reacquire")
        if self.mode in ("search", "reacquire") and obs.patch is not None:
            self.visual.reset()
            self.mode, self._t_mode = "visual", t
            self.switches.append((t, "visual"))
        if self.mode == "visual":
            cmd = self.visual.step(t, obs)
            if cmd is not None:
                return cmd
            self.losses.append((t, "visual"))
            self.mode, self._t_mode = "search", t
            self.switches.append((t, "search"))
        pan = scan_pattern(t - self._t_mode, self.amp, self.period)
        return Command(0.0, 0.0, pan, "scan", "search")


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

    def __init__(self, inner, broadcaster: Broadcaster) -> None:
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
