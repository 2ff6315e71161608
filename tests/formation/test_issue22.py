"""Issue 22, the follower / leader / diagnostics half, in pure code and the kinematic engine:
search turns toward the predicted anchor, a cut blob is placed at the predicted range, the
step-around ignores teammates, the leader plans with obstacle extents, and every run's
JSON carries the per-robot diagnostics."""

import math

import numpy as np
import pytest

from mjpatrol.core.bus import Message
from mjpatrol.engines.kinematic.formation import CameraParams, run_formation_kinematic
from mjpatrol.formation.control.followers import VisualFollower, make_follower
from mjpatrol.formation.control.leader import (
    MAX_WALK_ANGLE,
    HitCluster,
    choose_offset,
    committed_side,
    obstacle_extent,
)
from mjpatrol.formation.control.lpsi import VisualController
from mjpatrol.formation.control.predict import Teammates, near_body
from mjpatrol.formation.interface import ODOM, Observation
from mjpatrol.formation.metrics import formation_summary, path_progress, route_path
from mjpatrol.formation.route import parse_route
from mjpatrol.formation.shape import PATCH_X, triangle
from mjpatrol.scenarios.ch9 import obstacle_trial
from mjpatrol.vision.estimate import PatchEstimate

TRI = triangle()
DIAG = ("falls", "fallen_time", "lost_time", "search_time", "progress")


# -- the leader's obstacles have extent ---------------------------------------------------
def test_circle_fit_recovers_a_cylinder_from_the_arc_the_ir_sees():
    cl = HitCluster()
    cx, cy, r = 2.0, 0.36, 0.08
    for a in np.linspace(-2.5, -0.6, 12):  # the face toward a robot passing on its right
        cl.add(cx + r * math.cos(a), cy + r * math.sin(a))
    fit = cl.circle(0.35, 0.03)
    assert fit is not None
    assert fit == pytest.approx((cx, cy, r), abs=1e-9)
    # its lateral extent in the frame of the line y = 0 is the whole disc, not the arc
    _, _, lo, hi = obstacle_extent(cl, (0.0, 0.0, 1.0, 0.0), depth=0.1)
    assert lo == pytest.approx(cy - r) and hi == pytest.approx(cy + r)


def test_a_straight_face_is_a_box_made_deeper_away_from_the_robot():
    line = (0.0, 0.0, 1.0, 0.0)
    cl = HitCluster()
    for y in np.linspace(0.3, 0.5, 8):  # a box face seen head-on, left of the line
        cl.add(1.0, float(y))
    assert cl.circle(0.35, 0.03) is None  # collinear: no circle
    a_lo, a_hi, lo, hi = obstacle_extent(cl, line, depth=0.1, robot=(0.5, 0.4))
    assert (a_lo, a_hi, lo, hi) == pytest.approx((1.0, 1.1, 0.3, 0.5))
    side = HitCluster()
    for x in np.linspace(0.9, 1.1, 8):  # a face along the line, seen from beside it
        side.add(float(x), 0.3)
    a_lo, a_hi, lo, hi = obstacle_extent(side, line, depth=0.1, robot=(1.0, 0.0))
    assert (a_lo, a_hi, lo, hi) == pytest.approx((0.9, 1.1, 0.3, 0.4))


def test_a_circle_fitted_on_the_robots_side_of_the_hits_is_noise():
    cl = HitCluster()
    cx, cy, r = 2.0, 0.2, 0.1  # hits on the FAR half of this circle, seen from the line
    for a in np.linspace(0.6, 2.5, 10):
        cl.add(cx + r * math.cos(a), cy + r * math.sin(a))
    assert cl.circle(0.35, 0.03) is not None
    _, _, lo, hi = obstacle_extent(cl, (0.0, 0.0, 1.0, 0.0), depth=0.1, robot=(1.5, 0.0))
    assert lo > cy  # not the circle reaching toward the robot: the hits' box instead


def test_choose_offset_keeps_the_line_when_it_is_clear():
    assert choose_offset([], 0.27, 0.16) == 0.0
    assert choose_offset([(0.28, 0.44)], 0.27, 0.16) == 0.0  # 0.28 m from the line: clear


def test_choose_offset_passes_a_narrow_gap_through_its_middle():
    # the slalom's two rows, jittered: a 0.52 m gap, narrower than 2 x 0.27; the body fits
    off = choose_offset([(0.24, 0.40), (-0.44, -0.28)], 0.27, 0.16)
    assert off == pytest.approx(-0.02)
    # never into an obstacle: the chosen line keeps min_clearance from both
    assert min(0.24 - off, off + 0.28) >= 0.16
    # a gap wide enough for the full clearance: the point in it nearest the line
    assert choose_offset([(0.26, 0.42), (-0.44, -0.30)], 0.27, 0.16) == pytest.approx(-0.01)


def test_choose_offset_goes_round_the_outside_when_the_gap_is_too_narrow():
    blocked = [(0.05, 0.2), (-0.2, -0.05)]  # 0.10 m gap: the body does not fit
    off = choose_offset(blocked, 0.27, 0.16)
    assert off == pytest.approx(0.47) or off == pytest.approx(-0.47)
    assert all(off - hi >= 0.27 - 1e-9 or lo - off >= 0.27 - 1e-9 for lo, hi in blocked)
    # and keeps its side (no dithering) when the two ways round cost the same
    assert choose_offset(blocked, 0.27, 0.16, previous=-0.3) == pytest.approx(-0.47)


def test_the_leader_keeps_its_side_of_an_obstacle_it_is_passing():
    """The physics case (communication, seed 3 of the slalom, 44.5 s): an obstacle at
    lateral 0.01..0.15 m, 0.3 m ahead, the leader already 0.25 m left of the line on its
    way round the left (offset 0.45). The hits grew the extent by 2 cm and the right
    (-0.26 m, +0.15 switch cost) became 1 cm cheaper than the left (0.42 m): the old
    choice flipped sides and the leader turned into the obstacle."""
    blocked, c, mc = [(0.01, 0.15)], 0.27, 0.16
    assert choose_offset(blocked, c, mc, previous=0.45) == pytest.approx(-0.26)  # the flip
    ext = (6.39, 6.53, 0.01, 0.15)
    side = committed_side(0.25, 6.09, ext, c)
    assert side == 1
    off = choose_offset(blocked, c, mc, previous=0.45, sides=[side])
    assert off == pytest.approx(0.42) and off - 0.15 >= c - 1e-9  # left, with clearance
    # far enough ahead to cross at the steepest walk: free again
    need = (0.15 - 0.01 + 2 * c) / math.tan(MAX_WALK_ANGLE)
    assert committed_side(0.25, 6.39 - need - 0.01, ext, c) == 0
    assert committed_side(0.25, 6.39 - need + 0.01, ext, c) == 1
    # on the right of it: committed right; inside its span: free
    assert committed_side(-0.2, 6.09, ext, c) == -1
    assert committed_side(0.08, 6.09, ext, c) == 0


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("controller", ["communication", "visual"])
def test_the_leader_never_swerves_into_an_obstacle_on_the_slalom(seed, controller):
    """Fig. 9.5's course: edges 0.28 m either side of the leader's line; the old
    point planner jumped 0.5-0.84 m round the outside in 6 of 10 kinematic runs."""
    m = obstacle_trial("sim_course", controller, 20.0, seed)
    assert m["leader_collisions"] == 0
    # the shift it planned stays in the gap (the outside is >= 0.57 m away); its true
    # path wanders further with its odometry's drift (20 % noise), touching nothing
    assert m["swerve_planned"] < 0.2, m["swerve_planned"]
    assert m["swerve_max"] < 0.35, m["swerve_max"]


# -- teammates are not obstacles ----------------------------------------------------------
def test_a_return_on_a_predicted_teammate_is_recognised_and_an_obstacle_is_not():
    mates = Teammates(1, 0)
    mates.receive((Message(0, ODOM, 0, math.nan, 0.0, (1.0, 0.0, 0.0, 0.0, 0.0)),))
    a = mates.anchor_centre(0.1)
    assert a == pytest.approx((1.0, 0.0, 0.0))
    assert near_body(1.0 + PATCH_X - 0.02, 0.05, a, 0.2)  # its rear
    assert not near_body(1.0, 0.5, a, 0.2)  # an obstacle beside it


@pytest.mark.parametrize("controller", ["visual", "communication", "multiplexing", "fusing"])
def test_no_step_around_is_triggered_by_a_teammate_on_the_sim_course(controller):
    for seed in range(2):
        m = obstacle_trial("sim_course", controller, 0.0, seed)
        assert m["avoid_on_robot"] == 0, (controller, seed)


@pytest.mark.parametrize("controller", ["visual", "communication", "multiplexing", "fusing"])
def test_no_teammate_triggered_step_around_at_20_percent_noise(controller):
    """The ground-truth judge (which ray first met a robot) on the kinematic Fig. 9.5
    course at the experiments' 20 % noise: before the motion test, 18-26 teammate-
    triggered step-arounds in 25 seeds for every controller but visual."""
    for seed in (0, 2, 6, 13, 23):  # seeds that had them before
        m = obstacle_trial("sim_course", controller, 20.0, seed)
        assert m["avoid_on_robot"] == 0, (controller, seed)


def _walk(t_end, mate_y, obstacle, dt=0.1, v=0.15):
    """A follower walking +x at ``v`` with its anchor broadcasting 0.52 m ahead and
    ``mate_y`` to the side, its head IR fixed straight ahead; ``obstacle(t, x)`` gives
    the IR range at time t from follower position x (or inf). Returns the wrapper."""
    from mjpatrol.formation.control.avoid import AvoidingController
    from mjpatrol.formation.control.followers import make_follower

    slot = TRI.slot_of(1)
    start = (0.0, 0.0, 0.0)
    w = AvoidingController(make_follower("communication", slot, start), side_hint=1)
    t = 0.0
    while t < t_end:
        x = v * t
        msg = Message(0, ODOM, 0, math.nan, t, (x + 0.52, mate_y, 0.0, v, 0.0))
        rng = obstacle(t, x)
        ir = (rng if rng < 0.5 else math.inf, rng if 0.2 <= rng < 1.5 else math.inf, math.inf)
        w.step(t, Observation(t, (x, 0.0, 0.0), twist=(v, 0.0), ir=ir, messages=(msg,)))
        t = round(t + dt, 9)
    return w


def test_a_return_that_walks_with_a_teammate_never_triggers_a_step_around():
    # the anchor broadcasts 0.3 m to the left of where the follower's ray meets a body
    # that keeps 0.5 m ahead of it (the follower drifted behind its anchor): outside
    # the teammate margin for the first 10 s (where the old filter let it through),
    # inside its stated uncertainty, and it moves with the follower
    w = _walk(30.0, 0.3, lambda t, x: 0.5 - 0.16)
    assert w.triggers == [] and w.moving > 0


def test_an_obstacle_half_a_metre_beside_a_teammate_still_triggers_the_step_around():
    # the same teammate 0.5 m to the left of a pole on the follower's line at x = 3 m:
    # the pole's returns stand still, so it is an obstacle
    def pole(t, x):
        return 3.0 - x - 0.16 if 0.0 < 3.0 - x - 0.16 < 1.5 else math.inf

    w = _walk(30.0, 0.5, pole)
    assert len(w.triggers) == 1
    t0 = w.triggers[0][0]
    assert 0.15 * t0 < 3.0 - 0.6  # in time: the follower still 0.6 m short of the pole


def test_no_step_around_on_a_teammate_at_20_percent_noise_under_visual_control():
    for seed in range(3):
        assert obstacle_trial("sim_course", "visual", 20.0, seed)["avoid_on_robot"] == 0


# -- followers ----------------------------------------------------------------------------
def test_a_cut_blob_is_placed_at_the_predicted_range_not_at_its_size():
    slot = TRI.slot_of(1)
    vc = VisualController(slot)
    vc.range_hint = 0.8
    cut = PatchEstimate(0.0, 0.24, 0.3, 0.01, 0.01, False, None)
    obs = Observation(0.0, (0.0, 0.0, 0.0), patch=cut)
    vc.step(0.0, obs)
    _, x, y = vc.track.last
    assert math.hypot(x, y) == pytest.approx(0.8)
    assert math.atan2(y, x) == pytest.approx(0.3)


def _searching_follower() -> tuple[VisualFollower, tuple[float, float, float]]:
    """Follower 1 of the triangle at its ideal start, in search mode."""
    start = TRI.ideal_poses((0.0, 0.0, 0.0))[1]
    f = make_follower("visual", TRI.slot_of(1), start)
    assert isinstance(f, VisualFollower)
    f.mode, f.switches = "search", [(0.0, "search")]
    return f, start


def test_search_turns_the_body_toward_the_predicted_anchor():
    f, start = _searching_follower()
    # the anchor broadcasts that it stands behind-right of the follower
    msg = Message(0, ODOM, 0, math.nan, 1.0, (start[0] - 1.0, start[1] - 1.0, 0.0, 0.0, 0.0))
    cmd = f.step(1.1, Observation(1.1, start, messages=(msg,)))
    assert cmd.mode == "search" and cmd.omega < -0.5  # turns right, toward it
    assert cmd.pan < -1.0  # and looks there


def _search_for(
    anchor_heading: float, seconds: float, dt: float = 0.1, ir: tuple[float, ...] = ()
) -> list:
    """Follower 1 searching from its ideal start with no patch in any frame, the anchor
    broadcasting that it stands in its ideal place, heading ``anchor_heading``; the head
    reports the pan it was last sent to, the IR ``ir``. The commands, step by step."""
    f, start = _searching_follower()
    anchor = (0.0, 0.0, anchor_heading)
    cmds, pan, t = [], 0.0, 0.0
    while t < seconds:
        msg = Message(0, ODOM, 0, math.nan, t, (*anchor, 0.0, 0.0))
        cmd = f.step(t, Observation(t, start, messages=(msg,), pan=pan, ir=ir))
        cmds.append((t, cmd))
        pan, t = cmd.pan, round(t + dt, 9)
    return cmds


def test_a_prediction_in_view_but_never_seen_makes_the_search_turn_once_round():
    """The anchor is predicted right in front, its patch facing the camera, and nothing is
    seen: after ``search_patience`` (4 s) of that the prediction is taken as wrong, and
    the follower turns in place once round (0.6 rad/s for 2π / 0.6 s), sweeping wide,
    then searches at the prediction again."""
    cmds = _search_for(0.0, 20.0)
    spin = [t for t, c in cmds if c.v == 0.0 and abs(abs(c.omega) - 0.6) < 1e-9]
    assert spin, "no spin"
    # patience: 4 s with the prediction in view; the ±0.6 rad sweep about it takes the
    # prediction out of the view (±0.45 rad of the pan) part of the time
    assert 4.0 <= spin[0] <= 6.0
    assert spin[-1] - spin[0] == pytest.approx(2 * math.pi / 0.6, abs=0.15)
    turned = sum(c.omega * 0.1 for t, c in cmds if spin[0] <= t <= spin[-1])
    assert abs(turned) == pytest.approx(2 * math.pi, abs=0.1)
    assert max(abs(c.pan) for t, c in cmds if spin[0] <= t <= spin[-1]) > 1.2  # wide
    after = [c for t, c in cmds if t > spin[-1] + 0.05]
    assert after and all(abs(abs(c.omega) - 0.6) > 1e-6 for c in after)  # searching again


def test_a_prediction_the_camera_could_not_see_never_makes_it_turn_round():
    """The anchor predicted in front but facing the follower (its rear patch turned away:
    the inside follower after the leader's 90° turn, or worse): not seeing it says
    nothing against the prediction, so no spin."""
    cmds = _search_for(math.pi, 20.0)
    assert not [t for t, c in cmds if c.v == 0.0 and abs(abs(c.omega) - 0.6) < 1e-9]


def test_a_teammate_between_camera_and_prediction_never_makes_it_turn_round():
    """The head's IR meets something 0.2 m out, nearer than the predicted patch (0.5 m):
    a body stands between (in physics, the other follower pressed against this one, which
    then spun into it and both fell), so not seeing the patch is no evidence; with the
    IR clear beyond the patch the spin comes as before."""
    spin = lambda cmds: [t for t, c in cmds if c.v == 0.0 and abs(abs(c.omega) - 0.6) < 1e-9]  # noqa: E731
    assert not spin(_search_for(0.0, 20.0, ir=(0.2, 0.2, math.inf)))
    assert spin(_search_for(0.0, 20.0, ir=(math.inf, 1.2, math.inf)))


def test_the_fix_shifts_the_broadcast_patch_onto_the_patch_vision_saw():
    """The anchor just turned 90° in place: vision saw its patch where it is, but holds
    the heading from before the turn. The shift compares patch with patch (the
    broadcast's heading places the patch), so a true broadcast stays true; the old fix
    put the centre ahead of the patch along the stale heading and moved the anchor by
    2·|PATCH_X|·sin 45° = 0.15 m."""
    anchor = (1.0, 0.0, math.pi / 2)
    mates = Teammates(1, 0)
    mates.receive((Message(0, ODOM, 0, math.nan, 0.0, (*anchor, 0.0, 0.0)),))
    patch = (1.0, PATCH_X)  # from_frame(anchor, PATCH_X, 0): behind it, now along -y
    mates.see(0.1, patch, 0.0, (0.0, 0.0, 0.0))
    assert mates.anchor_centre(0.2) == pytest.approx(anchor, abs=1e-12)
    # without a broadcast the fix is all there is: the centre ahead of the patch
    alone = Teammates(1, 0)
    alone.see(0.1, patch, math.pi / 2, (0.0, 0.0, 0.0))
    assert alone.anchor_centre(0.2) == pytest.approx(anchor, abs=1e-12)


def test_a_reacquired_patch_starts_from_the_predicted_heading_not_the_stale_one():
    f, start = _searching_follower()
    f.visual.seed_heading(0.0)  # what it held when the patch was lost, before the turn
    # the anchor broadcasts that it has turned 90° left in place, and the patch is seen
    msg = Message(0, ODOM, 0, math.nan, 1.0, (0.0, 0.0, math.pi / 2, 0.0, 0.0))
    seen = PatchEstimate(1.1, 0.5, 0.5, 0.01, 0.01, True, None)
    cmd = f.step(1.1, Observation(1.1, start, patch=seen, messages=(msg,)))
    assert f.mode == "visual" and cmd.mode == "visual"
    assert f.visual.theta_l == pytest.approx(math.pi / 2, abs=1e-12)


def test_the_inside_follower_recovers_after_the_90_degree_turn_kinematic():
    log = run_formation_kinematic(TRI, parse_route("turn:90"), "visual", 65.0, seed=0)
    doc = formation_summary(log, engine="kinematic", seed=0)
    for f in doc["followers"]:
        assert f["mean_abs_error"] <= 0.25, f


# -- diagnostics --------------------------------------------------------------------------
def test_path_progress_is_the_fraction_along_the_polyline():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert path_progress(path, np.array([1.0, 0.3])) == pytest.approx(0.25)
    assert path_progress(path, np.array([2.5, 1.0])) == pytest.approx(0.75)
    assert path_progress(path, np.array([5.0, 9.0])) == pytest.approx(1.0)
    route = parse_route("turn:90")
    p = route_path(route, 20.0 + math.radians(90) / route.turn_rate + 10.0)
    assert p[-1] == pytest.approx([3.0, 1.5])


def test_every_run_reports_the_diagnostics_per_robot():
    log = run_formation_kinematic(TRI, parse_route("straight"), "multiplexing", 30.0, seed=1)
    doc = formation_summary(log, engine="kinematic", seed=1)
    assert doc["falls_judged"] is False  # unicycles cannot fall
    for row in (*doc["followers"], doc["leader"]):
        for k in DIAG:
            assert k in row, (k, row)
        assert row["falls"] == 0 and row["fallen_time"] == 0.0
        assert row["progress"] == pytest.approx(1.0, abs=0.03)  # walked the whole course
    assert doc["leader"]["lost_time"] == 0.0 and "swerve_max" in doc["leader"]
    for f in doc["followers"]:
        assert f["lost_time"] < 1.0 and f["fallen_error"] is None


def test_a_blinded_camera_shows_as_lost_and_search_time():
    blind = CameraParams(range_max=0.16)  # the patch is never within range
    log = run_formation_kinematic(
        TRI, parse_route("straight"), "visual", 20.0, seed=0, camera=blind
    )
    doc = formation_summary(log, engine="kinematic", seed=0)
    for f in doc["followers"]:
        assert f["lost_time"] == pytest.approx(20.0)  # wanted a frame at every step
        assert f["patch_time"] == 0.0
        # no visual estimate at all: it never entered search (reacquire throughout)
        assert f["search_time"] == 0.0 and f["progress"] < 0.2


def test_course_json_has_the_per_robot_rows_and_the_course_diagnostics():
    m = obstacle_trial("sim_course", "visual", 0.0, 0, detail=True)
    assert {"avoid_on_robot", "swerve_max", "leader_progress", *DIAG} <= set(m)
    assert len(m["followers"]) == 2 and all(k in m["leader"] for k in DIAG)
    assert m["progress"] == pytest.approx(1.0, abs=0.02)


def test_the_motion_test_waits_until_a_teammate_has_walked_off_its_footprint():
    from mjpatrol.formation.control.avoid import StaticTest

    st = StaticTest()
    v = (0.15, 0.0)  # a teammate walking at the formation's speed
    need = (st.config.length + st.config.tol) / 0.15  # about 2.7 s
    st.add(0.0, 1.0, 0.3)
    # the same point 1 s later could be the teammate's side sliding along itself
    assert not st.static(1.0, 1.0, 0.3, [v])
    assert st.static(need + 0.01, 1.0, 0.3, [v])  # still there after it walked off
    assert not st.static(need + 0.01, 1.2, 0.3, [v])  # elsewhere: not the same surface
    # next to a teammate that stands, motion tells nothing: never static
    assert not st.static(need + 0.01, 1.0, 0.3, [(0.0, 0.0)])
    # near no teammate: any earlier return at the same place is enough
    assert st.static(0.5, 1.0, 0.3, [])
    st = StaticTest()
    st.add(0.0, 1.0, 0.3)
    assert st.static(need + 0.02, 1.08, 0.3, [v])  # 0.08 m from the first: static
    # 0.16 m from the first return, 0.08 m from the one found still: the same surface
    assert st.static(need + 0.03, 1.16, 0.3, [v])


# -- every robot broadcasts; the other follower is predicted from its own broadcast -------
def test_every_robot_broadcasts_the_odometry_it_has_not_the_pose_a_step_around_shows():
    """With ``broadcast="all"`` (the obstacle runs; by default only anchors talk) a
    follower's broadcast is its own odometry pose, though its step-around shifts the pose
    its inner controller sees by the offset (the broadcast wraps outermost)."""
    from mjpatrol.core.bus import Bus
    from mjpatrol.formation.control.avoid import AvoidingController
    from mjpatrol.formation.team import build_team

    bus = Bus(TRI.n)
    route = parse_route("straight", 0.15)
    wrap = lambda r, c: AvoidingController(c, 1)  # noqa: E731
    assert not hasattr(build_team(TRI, route, "communication", Bus(TRI.n))[1], "broadcaster")
    team = build_team(TRI, route, "communication", bus, wrap_follower=wrap, broadcast="all")
    step_around = team[1].inner.avoid
    step_around.state, step_around.side, step_around.y_hi = "avoid", 1, 0.1  # offset 0.4 m
    assert step_around.offset() > 0.3
    pose = (0.3, 0.36, 0.05)
    team[1].step(0.0, Observation(0.0, pose, twist=(0.15, 0.0)))
    sent = [m for _, _, m in bus.due(0.0)]
    assert {m.sender for m in sent} == {1} and sent[0].payload[:3] == pose


def _walk_beside(mates: tuple[Message, ...], dt=0.1, v=0.15, t_end=10.0):
    """A left follower walking +x at ``v``; its anchor broadcasts 1.2 m to the left (no
    prediction covers the follower's line), a body keeps 0.5 m ahead on its line; the
    extra broadcasts ``mates(t, x)``. Returns the wrapper."""
    from mjpatrol.formation.control.avoid import AvoidingController

    w = AvoidingController(make_follower("communication", TRI.slot_of(1), (0.0, 0.0, 0.0)), 1)
    t = 0.0
    while t < t_end:
        x = v * t
        msgs = (Message(0, ODOM, 0, math.nan, t, (x + 0.52, 1.2, 0.0, v, 0.0)), *mates(t, x))
        ir = (math.inf, 0.5 - 0.16, math.inf)
        w.step(t, Observation(t, (x, 0.0, 0.0), twist=(v, 0.0), ir=ir, messages=msgs))
        t = round(t + dt, 9)
    return w


def test_a_return_on_the_other_followers_broadcast_pose_is_that_follower():
    """The other follower off its slot, just ahead on this follower's line (after its own
    step-around, say): without its broadcast the return is an obstacle; with it, the
    return lies on its predicted body and triggers nothing."""
    assert len(_walk_beside(lambda t, x: ()).triggers) == 1
    other = _walk_beside(
        lambda t, x: (Message(2, ODOM, 0, math.nan, t, (x + 0.5, 0.0, 0.0, 0.15, 0.0)),)
    )
    assert other.triggers == [] and other.ignored > 0


def test_a_step_around_started_by_a_fallen_robot_is_counted_apart():
    from types import SimpleNamespace

    from mjpatrol.scenarios.ch9 import avoid_on_robot

    fallen = np.zeros((3, 100), dtype=bool)
    fallen[2, 50:] = True
    log = SimpleNamespace(dt=0.1, fallen=fallen, ir_on_robot=[(2.0, 1, 0, 2), (6.0, 2, 1, 1)])
    wrapped = {
        1: SimpleNamespace(triggers=[(2.0, 0), (3.0, 0)]),
        2: SimpleNamespace(triggers=[(6.0, 1)]),
    }
    # robot 1's first trigger came off robot 2 (upright), its second off an obstacle;
    # robot 2 lay fallen when its trigger came off robot 1
    assert avoid_on_robot(SimpleNamespace(log=log, wrapped=wrapped)) == (1, 1)
