"""The control loop both engines share (mjpatrol.formation.loop) and its log
(mjpatrol.formation.log), on a scripted world: bus delivery, the order of the phases,
camera on demand, saturation and what the log records."""

from __future__ import annotations

import numpy as np

from mjpatrol.core.bus import Bus
from mjpatrol.formation.interface import Command, Limits, Observation
from mjpatrol.formation.log import LogRecorder
from mjpatrol.formation.loop import deliver, run_loop
from mjpatrol.formation.route import parse_route
from mjpatrol.formation.shape import Formation, Slot
from mjpatrol.vision.estimate import PatchEstimate


def test_deliver_hands_each_recipient_what_is_due_in_order():
    bus = Bus(3, latency=0.05, seed=0)
    port = bus.port(0)
    port.send(0.0, "a")
    port.send(0.02, "b")
    assert deliver(bus, 3, 0.04) == [(), (), ()]
    due = deliver(bus, 3, 0.05 - 1e-10)  # 1e-9 s early counts as due
    assert [m.kind for m in due[1]] == ["a"] and [m.kind for m in due[2]] == ["a"]
    assert due[0] == ()  # never back to the sender
    assert [m.kind for m in deliver(bus, 3, 1.0)[2]] == ["b"]
    assert deliver(bus, 3, 2.0) == [(), (), ()]


class ScriptedWorld:
    """Two robots on a line; robot 1 has a camera. Records the order of the calls."""

    cameras = (1,)

    def __init__(self) -> None:
        self.x = [0.0, -1.0]
        self.calls: list[tuple] = []
        self.commands: list = []

    def poses(self):
        return [(x, 0.0, 0.0) for x in self.x], [(x, 0.0, 0.1) for x in self.x]

    def sense(self, k, t, messages, cameras, looks=()):
        self.calls.append(("sense", k, tuple(cameras)))
        patch = PatchEstimate(t, self.x[0] - self.x[1], 0.0, 0.01, 0.01, True)
        return [
            Observation(t, (x, 0.0, 0.0), patch=patch if i in cameras else None)
            for i, x in enumerate(self.x)
        ]

    def actuate(self, commands):
        self.calls.append(("actuate", len(commands)))
        self.commands = commands

    def advance(self, k, t):
        self.calls.append(("advance", k))
        for i, (v, _, _) in enumerate(self.commands):
            self.x[i] += v * 0.1


class Walker:
    """Asks too much (the loop saturates it); reads the camera on odd steps only."""

    def __init__(self, log: list, name: str) -> None:
        self.log, self.name, self.k = log, name, 0

    @property
    def uses_camera(self) -> bool:
        return self.k % 2 == 1

    def step(self, t, obs):
        self.log.append((self.name, self.k, obs.patch is not None))
        self.k += 1
        return Command(5.0, -9.0, 0.0, "fixed", f"m{self.k}")


def test_the_loop_senses_steps_every_controller_then_actuates_and_advances():
    world, seen, timing = ScriptedWorld(), [], type("T", (), {"control": 0.0})()
    team = [Walker(seen, "lead"), Walker(seen, "follow")]
    log = LogRecorder(2, 3)
    after = []
    limits = Limits(v_min=-0.1, v_max=0.3, w_max=1.2)
    run_loop(world, team, Bus(2), limits, 3, 0.1, log, timing, lambda k, t: after.append(k))
    assert world.calls == [
        c
        for k in range(3)
        for c in (("sense", k, (1,) if k % 2 else ()), ("actuate", 2), ("advance", k))
    ]
    assert after == [0, 1, 2] and timing.control > 0
    # camera on demand: the follower got a patch exactly on the steps it asked for one
    assert [p for name, _, p in seen if name == "follow"] == [False, True, False]
    pair = Formation(2, 0, (Slot(1, 0, -1.0, 0.0),))
    f = log.finish(pair, parse_route("straight"), "test", 0.1, team_of(team), Bus(2))
    assert np.array_equal(f.cmd[:, :3], np.tile([0.3, -1.2], (2, 3, 1)))  # saturated
    assert not f.cmd[:, 3].any()
    assert f.modes == [["m1", "m2", "m3", None]] * 2 and f.heads[0][:3] == ["fixed"] * 3
    assert f.seen.tolist() == [[False] * 4, [False, True, False, False]]
    assert np.allclose(f.true[0, :, 0], [0.0, 0.03, 0.06, 0.09])  # moved after each step
    assert np.allclose(f.odom[:, :, 2], 0.1) and np.array_equal(f.t, np.arange(4) * 0.1)


def team_of(team):
    """The log's team: the leader needs its leg_ends."""
    team[0].leg_ends = [(1.0, "straight")]
    return team
