"""Issue 22: a follower looks at its IR spot before it steps around (the step-around's
last gate, mjpatrol.formation.control.avoid; the kinematic camera's stated model of the
look, mjpatrol.engines.kinematic.formation.SpotModel)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjpatrol.engines.kinematic.formation import CameraParams, SpotModel, spot_noise
from mjpatrol.formation.control.avoid import AvoidingController, LookConfig
from mjpatrol.formation.control.followers import make_follower
from mjpatrol.formation.interface import IR_HEAD_X, Observation
from mjpatrol.formation.shape import triangle
from mjpatrol.scenarios.ch9 import obstacle_trial

INF = math.inf


def _walk(spots, every=1, dt=0.1, v=0.05, side=None):
    """A communication follower walking +x at ``v`` from x = 2.1 m, alone (no teammate
    known: every in-path return passes the earlier gates), its far ranger meeting a pole
    at x = 3 m on its line every ``every`` steps (``side(j)``: the pole's y instead, for
    the j-th return); ``spots[j]`` is what its j-th frame shows there (True: a teammate;
    False: no teammate; None: no frame). Returns the wrapper and the times of the
    returns."""
    w = AvoidingController(make_follower("communication", triangle().slot_of(1), (0, 0, 0)), 1)
    times = []
    for j, seen in enumerate(spots):
        for step in range(every):
            t = round((j * every + step) * dt, 9)
            x = 2.1 + v * t
            hit = step == 0
            y = 0.0 if side is None else side(j)
            rng = math.hypot(3.0 - x - IR_HEAD_X, y)
            pan = math.atan2(y, 3.0 - x - IR_HEAD_X)
            ir = (INF, rng if hit else INF, INF)
            spot = () if seen is None or not hit else (None, seen)
            obs = Observation(t, (x, 0.0, 0.0), twist=(v, 0.0), ir=ir, pan=pan, spot=spot)
            w.step(t, obs)
            if hit:
                times.append(t)
    return w, times


def test_a_return_the_camera_shows_as_a_teammate_never_starts_a_step_around():
    w, _ = _walk([True] * 30)
    assert w.triggers == [] and w.seen == 30


LOOK = LookConfig()


def test_a_step_around_starts_on_the_second_look_that_shows_no_teammate():
    assert LOOK.looks == 2
    w, times = _walk([False] * 5)
    assert [t for t, _ in w.triggers] == [times[1]]


def test_a_look_that_shows_a_teammate_outweighs_several_that_did_not():
    # odds of an obstacle: x 5.84 per frame showing none, x 1/119 per frame showing a
    # teammate; two clean frames (x 34) start a step-around, so after one frame showing a
    # teammate it takes five: 5.84**5 / 119 = 57 >= 34 > 5.84**4 / 119 = 9.8
    clear = (1 - LOOK.false) / (1 - LOOK.found)
    mate = LOOK.false / LOOK.found
    assert clear**5 * mate >= clear**2 > clear**4 * mate
    w, _ = _walk([True] + [False] * 4)
    assert w.triggers == []
    w, times = _walk([True] + [False] * 5)
    assert [t for t, _ in w.triggers] == [times[5]]


def test_looks_too_far_apart_do_not_add_up():
    # a scanning head passes the line ahead every 2 s: those looks add up; 3 s apart not
    assert 2.0 < LOOK.memory < 3.0
    w, times = _walk([False] * 3, every=20)
    assert [t for t, _ in w.triggers] == [times[1]]
    w, _ = _walk([False] * 3, every=30)
    assert w.triggers == []


def test_looks_at_two_surfaces_do_not_add_up():
    # two returns 0.3 m apart across the path: two surfaces, one look each
    assert LOOK.tol < 0.3
    w, _ = _walk([False] * 2, every=3, side=lambda j: 0.15 * (-1) ** j)
    assert w.triggers == []
    # a third look at the first surface confirms it
    w, times = _walk([False] * 3, every=3, side=lambda j: 0.15 * (-1) ** j)
    assert [t for t, _ in w.triggers] == [times[2]]


def test_without_frames_the_step_around_starts_as_before():
    w, times = _walk([None] * 3)
    assert [t for t, _ in w.triggers] == [times[0]]


def test_the_kinematic_look_has_its_stated_rates_and_depends_only_on_the_step():
    params = CameraParams(spot_found=0.9, spot_false=0.05)
    seq = np.random.SeedSequence(7).spawn(3)[1]
    model = SpotModel(params, {1: spot_noise(seq)})
    n = 20000
    robot = [model.judge(k, 1, (INF, 0.8, INF), True)[1] for k in range(n)]
    assert abs(np.mean(robot) - 0.9) < 4 * math.sqrt(0.9 * 0.1 / n)
    model = SpotModel(params, {1: spot_noise(seq)})
    pole = [model.judge(k, 1, (INF, 0.8, INF), False)[1] for k in range(n)]
    assert abs(np.mean(pole) - 0.05) < 4 * math.sqrt(0.05 * 0.95 / n)
    # step k's judgement is the same whether or not the steps before were judged
    late = SpotModel(params, {1: spot_noise(seq)})
    assert [late.judge(k, 1, (INF, 0.8, INF), False)[1] for k in range(5000, 5100)] == pole[
        5000:5100
    ]
    # no return, no judgement
    assert late.judge(6000, 1, (INF, INF, 0.3), True) == (None, None)


@pytest.mark.parametrize(
    "controller,seed",
    [
        ("visual", 1707079660701266605),
        ("communication", 5486448377463810400),
        ("communication", 9012243812551991204),
        ("fusing", 4404402786884244586),
    ],
)
def test_the_specs_teammate_triggered_step_arounds_are_gone(controller, seed):
    """The four runs of ``ch9_sim_course`` (Fig. 9.5, kinematic, 20 % noise) in which a
    teammate started a step-around before the look (1f72eb6): three where the motion test
    was fooled across the follower's own drift, one outside every teammate's allowance."""
    m = obstacle_trial("sim_course", controller, 20.0, seed)
    assert m["avoid_on_robot"] == 0
