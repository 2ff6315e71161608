"""The optimised kinematic formation engine, visual controller and leader give
bit-identical logs to the engine and controllers as they were before the speed work (kept
as tests/_formation_reference.py, tests/_lpsi_reference.py and
tests/_leader_reference.py)."""

from __future__ import annotations

from dataclasses import dataclass

import _formation_reference
import _leader_reference
import _lpsi_reference
import numpy as np
import pytest
from _formation_reference import run_formation_kinematic as reference

from mjpatrol.formation import followers, team
from mjpatrol.formation.course import Circle, Course, Rect, parse_course
from mjpatrol.formation.metrics import formation_summary
from mjpatrol.formation.shape import triangle
from mjpatrol.sim.formation_kinematic import run_formation_kinematic


@dataclass(frozen=True)
class LowCircle(Circle):
    height: float = 0.15  # under the head rays, over the chest ray


OBSTACLES = Course((("straight", 12.0), ("turn", 0.6), ("straight", 12.0)),
                   obstacles=(Circle(1.2, 0.35, 0.12), Rect(2.6, -0.5, 0.2, 0.1, 0.4),
                              LowCircle(3.2, 1.5, 0.1)), name="obstacles")
WAYPOINTS = Course((("straight", 3.0), ("waypoints", ((1.2, 0.3), (1.6, 1.0), (1.2, 1.8))),
                    ("straight", 10.0)), name="waypoints")
CASES = [  # (controller, course, noise, seed, extra)
    ("visual", parse_course("turn:90"), 20.0, 1, {}),
    ("communication", parse_course("turn:30"), 40.0, 2, {"drop": 0.3}),
    ("multiplexing", OBSTACLES, 20.0, 3, {}),
    ("fusing", parse_course("turn:30"), 0.0, 4, {}),
    ("adaptive", OBSTACLES, 40.0, 5, {"start_offsets": {1: (0.1, -0.05, 0.2)}}),
    ("visual", WAYPOINTS, 20.0, 6, {}),
]


def _fields(log) -> dict:
    return {"t": log.t, "true": log.true, "odom": log.odom, "cmd": log.cmd, "seen": log.seen,
            "modes": log.modes, "heads": log.heads, "leg_ends": log.leg_ends,
            "obstacle_seen": log.obstacle_seen, "contacts": log.contacts,
            "messages": log.messages, "ir_hits": log.ir_hits}


@pytest.mark.parametrize("controller,course,noise,seed,extra", CASES)
def test_optimised_engine_is_bit_identical_to_the_reference(controller, course, noise, seed,
                                                           extra, monkeypatch):
    args = (triangle(), course, controller, 30.0)
    new = run_formation_kinematic(*args, noise=noise, seed=seed, **extra)
    with monkeypatch.context() as m:  # the reference engine with the reference controller
        m.setattr(followers, "VisualController", _lpsi_reference.VisualController)
        m.setattr(team, "LeaderController", _leader_reference.LeaderController)
        old = reference(*args, noise=noise, seed=seed, **extra)
    if controller != "communication":
        assert type(old.team[1].visual) is _lpsi_reference.VisualController
    assert type(old.team[0].inner) is _leader_reference.LeaderController
    a, b = _fields(new), _fields(old)
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert np.array_equal(a[k], b[k]), k  # exact, not approximate
        else:
            assert a[k] == b[k], k
    assert (formation_summary(new, engine="kinematic", seed=seed)
            == formation_summary(old, engine="kinematic", seed=seed))


@pytest.mark.parametrize("controller,course,noise,seed,extra",
                         [c for c in CASES if c[0] in ("communication", "multiplexing")])
def test_camera_on_demand_changes_only_which_frames_are_taken(controller, course, noise, seed,
                                                              extra, monkeypatch):
    """Against the original every-frame camera: the same motion, commands and messages
    (a controller that does not read the patch is not steered by it, and each frame's
    noise belongs to its step, not to how many frames came before); only frames of steps
    whose controller was in communication mode are missing."""
    args = (triangle(), course, controller, 30.0)
    new = run_formation_kinematic(*args, noise=noise, seed=seed, **extra)
    with monkeypatch.context() as m:
        m.setattr(_formation_reference, "CAMERA_ON_DEMAND", False)
        old = reference(*args, noise=noise, seed=seed, **extra)
    a, b = _fields(new), _fields(old)
    for k in a:
        if k != "seen":
            assert np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k]
    assert not (new.seen & ~old.seen).any()  # a frame taken sees what it saw before
    missing = old.seen & ~new.seen
    assert missing.any()  # the rule did skip frames that would have seen the patch
    for i, k in zip(*np.nonzero(missing)):
        # uses_camera is asked before the step: the mode the previous step left
        assert controller == "communication" or new.modes[i][k - 1] == "communication"


def test_scalar_mean_factors_equal_motion_noise_exactly():
    from mjpatrol.locomotion.noise import MotionNoise
    from mjpatrol.sim.formation_kinematic import _mean_factors

    rng = np.random.default_rng(1)
    checked = 0
    for s in range(5):
        nz = MotionNoise(40.0, np.random.default_rng(s), 2.0)
        for _ in range(200):
            t0 = float(rng.uniform(0, 300))
            t1 = t0 + float(rng.choice([0.1, 0.3, 2.5, 7.0]))  # 2.5, 7: several edges
            if nz.interval(t0) != nz.interval(t1):
                assert _mean_factors(nz, t0, t1) == nz.mean_factors(t0, t1)
                checked += 1
    assert checked > 200
