"""Issue 22 in physics, the follower / leader / diagnostics half: the chest IR, IR returns
off robots in the ground truth, falls in the log and the JSON, the leader on the slalom
(Fig. 9.5), the inside follower after the 90° turn. Short runs but for the two course /
turn runs (about a minute of simulated time each)."""

import numpy as np
import pytest

from mjpatrol.engines.mujoco.formation import run_formation
from mjpatrol.engines.mujoco.robots.aibo.camera import NATIVE_SIZE, SENSOR_SIZE
from mjpatrol.formation.metrics import formation_summary
from mjpatrol.formation.route import Rect, Route, parse_route
from mjpatrol.formation.shape import triangle
from mjpatrol.scenarios.ch9 import obstacle_trial, precision_trial

pytestmark = pytest.mark.physics


def test_the_sensor_camera_renders_at_the_ers7_size():
    assert SENSOR_SIZE == NATIVE_SIZE == (208, 160)


def test_chest_ir_sees_an_obstacle_ahead_and_head_ir_sees_the_anchor():
    wall = Rect(0.75, 0.0, 0.05, 0.4, height=0.35)  # 0.6 m ahead of the leader's chest
    route = Route((("straight", 30.0),), speed=0.0, obstacles=(wall,), name="wall")
    log = run_formation(triangle(), route, "visual", 2.0, seed=0).log
    chest = [(t, r) for t, r, ob, sensor in log.ir_hits if sensor == "chest" and r == 0]
    assert chest, "the leader's chest ranger saw the wall"
    # the followers' heads gaze at the leader: their IR rays come off it (ground truth)
    assert {r for _, r, _, other in log.ir_on_robot if other == 0} >= {1, 2}


def test_a_tipped_robot_is_logged_fallen_and_reported_apart():
    f = triangle()
    route = parse_route("straight")
    state: dict = {}

    def tip(k: int, t: float) -> None:
        if k == 5:  # lay the leader on its side (a quarter turn about its x axis)
            sc = state["scene"]
            q = sc.handles[0].root_qpos
            sc.data.qpos[q + 2] = 0.08
            sc.data.qpos[q + 3 : q + 7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]

    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene

    scene = build_formation_scene(f)
    state["scene"] = scene
    log = run_formation(f, route, "visual", 3.0, seed=0, scene=scene, on_step=tip).log
    scene.close()
    assert log.fallen is not None and not log.fallen[0, :6].any() and log.fallen[0, 8:].all()
    doc = formation_summary(log, engine="mujoco", seed=0)
    assert doc["falls_judged"] is True
    assert doc["leader"]["falls"] == 1 and doc["leader"]["fallen_time"] > 2.0
    assert all(r["falls"] == 0 for r in doc["followers"])


def test_the_leader_never_swerves_into_an_obstacle_on_the_slalom_in_physics():
    """The leader's planning does not depend on the followers' controller. (The
    communication followers of this run do step around the leader twice, by ground
    truth: open loop, one believes it 0.4 m from where it walks into it; the kinematic
    tests check avoid_on_robot, docs/formations-physics.md gives the physics counts.)"""
    m = obstacle_trial("sim_course", "communication", 20.0, 0, engine="mujoco")
    assert m["leader_collisions"] == 0
    assert m["swerve_planned"] < 0.3  # the gap, not the outside (>= 0.57 m)


@pytest.mark.parametrize("controller", ["visual", "communication", "multiplexing", "fusing"])
def test_no_step_around_is_triggered_by_a_teammate_on_the_sim_course_in_physics(controller):
    """Issue 22: on the Fig. 9.5 course no step-around is started by an upright teammate
    (``avoid_on_robot``, judged from ground truth), here in physics at 20 % noise, seeds
    0 and 1 of each controller. With the look at the IR spot none of the 100 runs of
    ``ch9_sim_course_physics`` has one (d442224, before it: 2; docs/formations-physics.md,
    "With the look at the IR spot")."""
    for seed in (0, 1):
        m = obstacle_trial("sim_course", controller, 20.0, seed, engine="mujoco")
        assert m["avoid_on_robot"] == 0, (controller, seed)


@pytest.mark.parametrize(
    "controller,seed", [("multiplexing", 7396118349241412305), ("fusing", 8730266785916671995)]
)
def test_the_physics_specs_teammate_triggered_step_arounds_are_gone(controller, seed):
    """The two runs of ``ch9_sim_course_physics`` in which a teammate started a
    step-around before the look at the IR spot (d442224 to 1f72eb6): the follower's own
    estimates were too far off for any prediction of its teammate to be right."""
    m = obstacle_trial("sim_course", controller, 20.0, seed, engine="mujoco")
    assert m["avoid_on_robot"] == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_inside_follower_recovers_after_the_90_degree_turn_in_physics(seed):
    """The seed's course at 0 % noise: the leader turns 90° left in place, its rear patch
    turns away from the inside (left) follower; it must find it again (issue 22: it stood
    20 s and ended 2.4 m off). Seed 2 failed (0.31 m) until the search's fix compared
    patch with patch, a re-acquired track took the predicted heading, the detector
    stopped taking a leg-cut corner of the patch for the patch (a range of 2.7 m at 0.6)
    and the tracker stopped blending a new frame with a bearing lost seconds before."""
    m = precision_trial("visual", 90.0, 0.0, seed, engine="mujoco")
    assert m["err_left"] <= 0.25, m
    assert m["falls"] == 0 and m["progress"] > 0.95
