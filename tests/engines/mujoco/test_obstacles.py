"""Obstacles in MuJoCo: the arena builder places what the course says, IR ground truth
names the obstacle a ray hits (not one behind a wall), and follower-obstacle contacts are
counted."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from mjpatrol.engines.mujoco import obstacles as O
from mjpatrol.engines.mujoco.robots.aibo.entity import Aibo, attach, make_arena
from mjpatrol.formation import courses as C
from mjpatrol.formation.judging import CollisionCounter


def _compile(root):
    m = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


@pytest.mark.parametrize("name", ["diagonal", "sim_course"])
def test_arena_builder_places_what_the_course_says(name):
    course = C.jittered(C.load_course(name), np.random.default_rng(1))
    root = mjcf.RootElement(model="t")
    O.add_obstacles(root, course)
    m, d = _compile(root)
    ids = O.obstacle_ids(m)
    assert sorted(ids.values()) == sorted(o.id for o in course.obstacles)
    for g, oid in ids.items():
        ob = course.obstacle(oid)
        assert m.geom_group[g] == O.OBSTACLE_GROUP
        assert np.allclose(d.geom_xpos[g], (ob.x, ob.y, ob.height / 2))
        if ob.shape == "box":
            assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
            assert np.allclose(m.geom_size[g], (*ob.size, ob.height / 2))
        else:
            assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
            assert np.allclose(m.geom_size[g][:2], (ob.size[0], ob.height / 2))
        assert np.allclose(m.geom_rgba[g], C.OBSTACLE_RGBA)


def test_ray_names_the_obstacle_ahead_and_not_one_behind_a_wall():
    ahead = C.Obstacle("ahead", "box", 1.0, 0.0, (0.1, 0.1))
    wall = C.Obstacle("wall", "box", 0.0, 0.5, (1.0, 0.02))
    hidden = C.Obstacle("hidden", "cylinder", 0.0, 0.9, (0.1,))
    root = make_arena()
    O.add_obstacles(root, [ahead, wall, hidden])
    m, d = _compile(root)
    dist, oid = O.ray_obstacle(m, d, (0, 0, 0.2), (1, 0, 0))
    assert oid == "ahead" and dist == pytest.approx(0.9, abs=1e-9)
    dist, oid = O.ray_obstacle(m, d, (0, 0, 0.2), (0, 1, 0))
    assert oid == "wall" and dist == pytest.approx(0.48, abs=1e-9)
    # a level ray over a low obstacle sees nothing in range; the floor is not an obstacle
    assert O.ray_obstacle(m, d, (0, 0, 0.2), (-1, 0, 0), max_range=1.5) == (math.inf, None)
    dist, oid = O.ray_obstacle(m, d, (0, 0, 0.2), (0, -1, -1))
    assert oid is None and dist == pytest.approx(0.2 * math.sqrt(2), abs=1e-9)


def test_contacts_between_a_follower_and_an_obstacle_are_counted():
    ob = C.Obstacle("x", "box", 0.0, 0.0, (0.1, 0.1))
    counts = []
    for x in (0.15, 1.0):  # torso overlapping the obstacle / well clear of it
        root = make_arena()
        O.add_obstacles(root, [ob])
        attach(root, Aibo(name="right"), x=x, y=0.0)
        m, d = _compile(root)
        pairs = O.contact_pairs(d, O.obstacle_ids(m), O.robot_geoms(m, ["right"]))
        cc = CollisionCounter()
        cc.update(pairs)
        counts.append(cc.count)
        assert pairs <= {("right", "x")}
    assert counts == [1, 0]


def test_physics_run_wraps_followers_and_names_the_obstacle_a_head_ray_hits():
    """4 s of the physics formation with a box 0.8 m ahead of the right follower: the
    step-around wrapper is in the loop, and the IR ground truth names that box."""
    from mjpatrol.formation.route import Route
    from mjpatrol.scenarios.ch9 import SPEED, _engine_shapes, _run

    box = C.Obstacle("box", "box", 0.3, -0.3, (0.1, 0.1), height=0.35)
    course = Route(
        (("waypoints", ((3.0, 0.0),)),),
        SPEED,
        obstacles=_engine_shapes(C.ObstacleCourse("t", 3.0, (box,))),
    )
    trial = _run(course, "communication", 4.0, 0.0, 1, 8.0, True, "mujoco")
    assert type(trial.log.team[2].inner).__name__ == "AvoidingController"  # inside its broadcast
    hits = {(r, j) for _, r, j, sensor in trial.ir_hits}
    assert (2, 0) in hits


def test_every_obstacle_colour_is_far_from_every_patch_colour():
    import colorsys

    from mjpatrol.engines.mujoco.scenes import formation as F

    patches = [colorsys.rgb_to_hsv(*c[:3]) for c in F.PATCH_COLOURS]
    for rgba in (C.OBSTACLE_RGBA, F.OBSTACLE_RGBA):
        _, s, _ = colorsys.rgb_to_hsv(*rgba[:3])
        assert s < 0.25 and all(p[1] > 0.6 for p in patches)


def test_a_shell_sliding_on_an_obstacle_meets_hard_plastic_friction_and_a_foot_rubber():
    """The stated contact materials (issue 22): the AIBO's hard plastic shell and legs
    0.35 (the source is in assets/aibo/aibo.xml), obstacles 0.35, the feet's rubber pads
    1.2; a contact takes the larger (MuJoCo's default, or the higher priority's). With
    MuJoCo's default of 1 a head that touched a pole gripped it and tipped the robot."""
    root = make_arena()
    O.add_obstacles(root, [C.Obstacle("x", "cylinder", 1.0, 0.0, (0.08,))])
    attach(root, Aibo(name="right"), x=0.0, y=0.0)
    m, _ = _compile(root)
    (ob,) = O.obstacle_ids(m)
    pair = {}
    for g, _robot in O.robot_geoms(m, ["right"]).items():
        if m.geom_contype[g] & m.geom_conaffinity[ob] or m.geom_contype[ob] & m.geom_conaffinity[g]:
            if m.geom_priority[g] != m.geom_priority[ob]:
                mu = m.geom_friction[max((g, ob), key=lambda i: m.geom_priority[i]), 0]
            else:
                mu = max(m.geom_friction[g, 0], m.geom_friction[ob, 0])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
            pair[name.split("/")[-1]] = float(mu)
    feet = {k for k in pair if k.endswith("_foot")}
    assert len(feet) == 4 and {"head_collision", "torso_collision"} <= set(pair)
    assert all(pair[k] == pytest.approx(1.2) for k in feet)
    assert all(v == pytest.approx(0.35) for k, v in pair.items() if k not in feet)
