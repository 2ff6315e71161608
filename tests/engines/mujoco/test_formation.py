"""The formation in MuJoCo physics (mjpatrol.engines.mujoco.formation): three AIBO-like
quadrupeds, followers on the OpenCV patch tracker of their head cameras, the same
controllers and metrics as the kinematic engine. Short runs (tens of seconds each).

Bound on the mean error (straight walk, visual control, window 5-20 s): 5 cm. The error
budget at the 0.6 m triangle slot: the patch (0.07 m tall) seen 0.51 m away is ~20 px
tall, so one pixel-quantisation sigma (0.35 px) is 1.8 % of range, 9 mm; three sigma
27 mm. The trot moves the torso ±1 cm per stride (3 cm strides at 0.15 m/s, body sway of
the diagonal pairs) and the gait's speed loop settles within ~1 % of its command. 27 + 10
+ a few mm of lag: about 4-5 cm. Measured: ~2 cm (docs/formations.md).
"""

import math

import numpy as np
import pytest

from mjpatrol.engines.mujoco.formation import run_formation
from mjpatrol.formation.metrics import formation_summary
from mjpatrol.formation.route import parse_route
from mjpatrol.formation.shape import triangle

pytestmark = pytest.mark.physics
MEAN_ERROR_BOUND = 0.05  # m, derived in the module docstring


def test_three_aibos_hold_the_triangle_on_a_straight_walk_under_visual_control():
    log = run_formation(triangle(), parse_route("straight"), "visual", 20.0, seed=0).log
    doc = formation_summary(log, engine="mujoco", seed=0)
    assert doc["window"] == [5.0, 20.0]
    # the leader walked the course: ~0.15 m/s straight ahead (ground truth)
    lead = log.true[0]
    assert 2.5 < lead[-1, 0] - lead[0, 0] < 3.5 and abs(lead[-1, 1]) < 0.2
    for f in doc["followers"]:
        assert f["mean_abs_error"] < MEAN_ERROR_BOUND, f
        assert f["max_error"] < 2 * MEAN_ERROR_BOUND, f
        # the patch was tracked in >= 95 % of the visual-mode frames
        assert f["patch_visible"] >= 0.95, f
        assert any(m["mode"] == "visual" for m in f["modes"])
    # the followers walked too (not a standing triangle): same distance as the leader
    for i in (1, 2):
        assert abs((log.true[i, -1, 0] - log.true[i, 0, 0]) - (lead[-1, 0] - lead[0, 0])) < 0.1


def test_same_seed_same_numbers():
    course = parse_route("turn:30")
    runs = [
        run_formation(triangle(), course, "multiplexing", 3.0, seed=s, noise=20.0).log
        for s in (4, 4, 5)
    ]
    a, b, c = runs
    for name in ("true", "odom", "cmd", "seen"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.modes == b.modes and a.heads == b.heads
    assert not np.array_equal(a.true, c.true)  # the seed does reach the physics


def test_simulate_formation_cli_runs_the_physics_engine(tmp_path, capsys):
    import json

    from mjpatrol.cli.main import main

    j = tmp_path / "run.json"
    rc = main(
        [
            "simulate",
            "formation",
            "--engine",
            "mujoco",
            "--controller",
            "visual",
            "--course",
            "straight",
            "--duration",
            "6",
            "--seed",
            "2",
            "--json",
            str(j),
        ]
    )
    assert rc == 0
    doc = json.loads(j.read_text())
    assert doc["engine"] == "mujoco" and doc["controller"] == "visual" and doc["seed"] == 2
    assert [f["id"] for f in doc["followers"]] == [1, 2]
    for f in doc["followers"]:
        assert f["patch_visible"] >= 0.95 and f["mean_abs_error"] < MEAN_ERROR_BOUND


def test_demo_formation_segment_writes_video_and_plot(tmp_path):
    from mjpatrol.showcase.formation import formation_demo, print_formation

    s = formation_demo(tmp_path, seed=0, video=True, progress=False, duration=6.0)
    assert (tmp_path / "demo_formation.mp4").stat().st_size > 10_000
    assert (tmp_path / "demo_formation.png").stat().st_size > 10_000
    assert [f["id"] for f in s["followers"]] == [1, 2] and s["controller"] == "multiplexing"
    print_formation(s)  # a window that has not started yet prints n/a, no crash


def test_obstacles_are_seen_by_the_ir_and_followers_can_be_wrapped():
    from mjpatrol.formation.route import Circle, Route

    course = Route(
        (("straight", math.inf),), 0.15, obstacles=(Circle(1.2, 0.0, 0.1),), name="obstacle ahead"
    )
    wrapped = []

    def wrap(robot, ctl):
        wrapped.append(robot)
        return ctl

    log = run_formation(triangle(), course, "visual", 6.0, seed=0, wrap_follower=wrap).log
    assert sorted(wrapped) == [1, 2]
    # the leader's scanning head IR found the obstacle (ground truth names it)
    assert any(r == 0 and ob == 0 for _, r, ob, _ in log.ir_hits), log.ir_hits[:5]
    assert 0 in log.obstacle_seen[0]
    assert all(0 <= t <= 6.0 for t, *_ in log.ir_hits)


def test_head_frames_are_rendered_only_where_the_controller_reads_them():
    from mjpatrol.formation.control.combine import SwitchParams

    course = parse_route("turn:30")
    comm = run_formation(triangle(), course, "communication", 2.0, seed=0)
    assert comm.timing.frames == 0 and not comm.log.seen.any()
    run = run_formation(
        triangle(),
        course,
        "multiplexing",
        8.0,
        seed=0,
        switch=SwitchParams(timeout=2.0),
    )
    log, rendered = run.log, 0
    for i in (1, 2):
        m = log.modes[i][:-1]
        # a step is blind iff it stays in communication mode (entering it and the step
        # where its timeout runs out still read a frame)
        blind = [k for k in range(1, len(m)) if m[k] == m[k - 1] == "communication"]
        assert blind, "the run must reach the open loop"
        rendered += len(m) - len(blind)
        assert not log.seen[i, blind].any()
    assert run.timing.frames == rendered


def test_a_follower_whose_camera_was_off_restarts_its_tracker():
    """FollowerEyes: the first frame after a gap gives the raw estimate (a fresh alpha-beta
    filter), not one extrapolated with rates filtered before the gap; without a gap the
    filter's memory shows (the head turned between the frames)."""
    import mujoco

    from mjpatrol.engines.mujoco.eyes import FollowerEyes
    from mjpatrol.engines.mujoco.formation import Timing
    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene
    from mjpatrol.vision.tracker import PatchTracker

    scene = build_formation_scene(triangle())
    scene.reset()
    eyes = FollowerEyes(scene, {1: 0}, (160, 120), Timing())
    m, d, h = scene.model, scene.data, scene.handles[1]
    pan = h.head_qpos[1]

    def turn_head(by):
        d.qpos[pan] += by
        d.time += 0.1
        mujoco.mj_forward(m, d)

    def raw():  # the frame's own estimate, no filter
        return eyes.sensors[1].observe(None, frame=eyes.last_frame[1])

    turn_head(-0.6)  # look at the patch
    first = eyes.look(d.time)
    turn_head(0.05)
    kept = eyes.look(d.time)  # camera on throughout: filtered
    assert 1 in first and 1 in kept
    assert kept[1].bearing != PatchTracker().update(raw()).bearing
    turn_head(0.05)
    assert eyes.look(d.time, robots=[]) == {} and eyes.frames == 2  # camera off: no frame
    turn_head(0.05)
    back = eyes.look(d.time, robots=[1])
    assert eyes.frames == 3 and back[1] == PatchTracker().update(raw())
    scene.close()


def test_a_look_at_the_ir_spot_tells_a_teammate_from_a_pole():
    """The physics eyes' look (mjpatrol.vision.spot on a rendered frame): the far
    ranger's return off the leader's shell shows a teammate, off a pole straight ahead
    does not; the spot lies where the ranger's mount below the camera puts it."""
    import math

    import mujoco

    from mjpatrol.engines.mujoco.eyes import FollowerEyes
    from mjpatrol.engines.mujoco.formation import Timing
    from mjpatrol.engines.mujoco.robots.aibo.camera import SENSOR_SIZE
    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene
    from mjpatrol.formation.route import Circle

    tri = triangle()
    s1 = tri.slot_of(1)
    pole = Circle(s1.x + 0.75, s1.y, 0.05)  # 0.5 m ahead of follower 1's head IR
    scene = build_formation_scene(tri, obstacles=[pole])
    scene.reset()
    eyes = FollowerEyes(scene, {1: 0, 2: 0}, SENSOR_SIZE, Timing())
    near_mount, far_mount = eyes.mounts[1]
    assert near_mount == pytest.approx((0.0, 0.014), abs=1e-6)
    assert far_mount == pytest.approx((0.0, 0.008), abs=1e-6)
    m, d, h = scene.model, scene.data, scene.handles[1]

    def look(pan):
        d.qpos[h.head_qpos[1]] = pan
        mujoco.mj_forward(m, d)
        far = h.ir(scene.physics, "ir_far")
        eyes.look(d.time, robots=[])  # a new step: no frame yet
        eyes.glance([1])
        return far, eyes.spot(1, (math.inf, far, math.inf))

    far, spot = look(0.0)
    assert 0.45 < far < 0.6 and spot == (None, False)  # the pole, 0.7 m from the torso
    x, y, yaw = h.pose2d(scene.physics)
    far, spot = look(math.atan2(-y, -x) - yaw)  # at the leader's body centre
    assert 0.3 < far < 0.7 and spot == (None, True)
    assert eyes.spot(0, (math.inf, far, math.inf)) == ()  # the leader has no eyes here
    scene.close()


def test_the_head_camera_sees_a_surface_5_cm_in_front_of_it():
    """MuJoCo's near clip plane, 1 % of the model's extent (7.7 cm on the Fig. 9.5
    course), cut such a surface away; the head camera clips at 1 cm (NEAR_CLIP)."""
    import cv2
    import mujoco

    from mjpatrol.engines.mujoco.robots.aibo.camera import NEAR_CLIP, HeadCamera
    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene
    from mjpatrol.formation.route import Circle

    scene = build_formation_scene(triangle())
    scene.reset()
    h = scene.handles[1]
    cam = scene.data.cam_xpos[h.camera].copy()
    ahead = -scene.data.cam_xmat[h.camera].reshape(3, 3)[:, 2]  # a camera looks along -z
    r = 0.05
    centre = cam + (0.05 + r) * ahead  # the pole's surface 5 cm ahead of the camera
    far = Circle(30.0, 30.0, 0.05)  # a pole far off, so the model's extent stays large
    scene.close()
    scene = build_formation_scene(triangle(), obstacles=[Circle(centre[0], centre[1], r), far])
    scene.reset()
    assert scene.model.vis.map.znear * scene.model.stat.extent > 0.06 > NEAR_CLIP
    mujoco.mj_forward(scene.model, scene.data)
    with HeadCamera(scene.physics) as camera:
        frame = camera.render(scene.handles[1])
    hsv = cv2.cvtColor(frame, cv2.COLOR_RGB2HSV)
    h0, w0 = frame.shape[:2]
    # the pole's grey-brown fills the frame's centre (saturation ~46, not the shell's ~9
    # or the floor's)
    centre_s = hsv[h0 // 2 - 5 : h0 // 2 + 5, w0 // 2 - 5 : w0 // 2 + 5, 1]
    assert np.median(centre_s) > 30
    scene.close()
