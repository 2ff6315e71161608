"""The optimised follower and broadcast wrappers (``VisualFollower``, ``Broadcasting``) give
bit-identical runs to the wrappers as they were after the first speed pass (kept as
tests/_wrappers_reference.py): the reference engine, controllers and leader of
test_formation_kinematic_speed.py with the reference wrappers against the current engine
with the current ones."""

from __future__ import annotations

import _formation_reference
import _leader_reference
import _lpsi_reference
import _wrappers_reference
import numpy as np
import pytest
from test_formation_kinematic_speed import CASES, OBSTACLES, _fields

from mjpatrol.formation import followers, team
from mjpatrol.formation.course import parse_course
from mjpatrol.formation.metrics import formation_summary
from mjpatrol.formation.shape import triangle
from mjpatrol.sim.formation_kinematic import run_formation_kinematic

WRAPPER_CASES = CASES + [
    # lost patches: the follower stops, scans (mode "search") and reacquires
    ("visual", parse_course("turn:90"), 40.0, 11, {"start_offsets": {2: (0.4, 0.5, 1.2)}}),
    ("visual", OBSTACLES, 40.0, 12, {"drop": 0.5, "start_offsets": {1: (-0.3, 0.6, -1.4)}}),
]


@pytest.mark.parametrize("controller,course,noise,seed,extra", WRAPPER_CASES)
def test_optimised_wrappers_are_bit_identical_to_the_reference(controller, course, noise,
                                                               seed, extra, monkeypatch):
    args = (triangle(), course, controller, 30.0)
    new = run_formation_kinematic(*args, noise=noise, seed=seed, **extra)
    with monkeypatch.context() as m:
        m.setattr(followers, "VisualController", _lpsi_reference.VisualController)
        m.setattr(followers, "VisualFollower", _wrappers_reference.VisualFollower)
        m.setattr(team, "LeaderController", _leader_reference.LeaderController)
        m.setattr(team, "Broadcaster", _wrappers_reference.Broadcaster)
        m.setattr(team, "Broadcasting", _wrappers_reference.Broadcasting)
        old = _formation_reference.run_formation_kinematic(*args, noise=noise, seed=seed,
                                                           **extra)
    assert type(old.team[0]) is _wrappers_reference.Broadcasting
    if controller == "visual":
        assert type(old.team[1]) is _wrappers_reference.VisualFollower
    a, b = _fields(new), _fields(old)
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert np.array_equal(a[k], b[k]), k
        else:
            assert a[k] == b[k], k
    for c_new, c_old in zip(new.team, old.team):
        assert c_new.losses == c_old.losses and c_new.switches == c_old.switches
    assert (formation_summary(new, engine="kinematic", seed=seed)
            == formation_summary(old, engine="kinematic", seed=seed))


def test_the_cases_reach_search_mode():
    """The wrapper cases exercise the visual follower's loss and reacquisition."""
    modes = set()
    for controller, course, noise, seed, extra in WRAPPER_CASES:
        if controller == "visual":
            log = run_formation_kinematic(triangle(), course, controller, 30.0, noise=noise,
                                          seed=seed, **extra)
            modes |= set(log.modes[1]) | set(log.modes[2])
    assert {"visual", "search", "reacquire"} <= modes
