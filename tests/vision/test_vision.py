"""Pure perception on synthetic frames (rectangles drawn with OpenCV, exact geometry)."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import Phase, assume, given, settings
from hypothesis import strategies as st

from mjpatrol.vision.camera import HeadKinematics, Intrinsics, Link, axis_angle, quat_to_mat
from mjpatrol.vision.detector import (
    DetectorParams,
    PatchColour,
    calibrate_patch_colour,
    detect_patch,
    find_blobs,
)
from mjpatrol.vision.estimate import PatchEstimate
from mjpatrol.vision.range_bearing import PatchGeometry, estimate_patch
from mjpatrol.vision.tracker import PatchTracker

ORANGE = (255, 169, 0)  # the rendered patch colour (hue 20)
GREY = (90, 95, 100)
COLOUR = PatchColour(15, 25, 150, 150)
NATIVE = Intrinsics(208, 160, math.radians(45.2))


def _frame(w=208, h=160, bg=GREY):
    img = np.empty((h, w, 3), np.uint8)
    img[:] = bg
    return img


def test_intrinsics_follow_mujoco_fovy_and_invert():
    assert math.isclose(math.degrees(NATIVE.fovx), 56.8, abs_tol=0.1)
    assert math.isclose(NATIVE.f, 80 / math.tan(math.radians(22.6)))
    xy = np.array([[0.5, 0.5], [104.0, 80.0], [207.5, 12.25]])
    rays = NATIVE.ray(xy[:, 0], xy[:, 1])
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    assert np.allclose(NATIVE.project(rays * 3.0), xy)
    assert np.allclose(NATIVE.ray(104, 80), [0, 0, -1])  # the centre looks along -z
    # the top edge of the image is fovy/2 above the axis
    top = NATIVE.ray(104, 0)
    assert math.isclose(math.atan2(top[1], -top[2]), math.radians(22.6))


def test_head_kinematics_composes_hinges():
    kin = HeadKinematics(
        (Link((1, 0, 0), (1, 0, 0, 0), (0, 0, 0), (0, 0, 1)),), (0.5, 0, 0), (1, 0, 0, 0)
    )
    rot, pos = kin.camera_pose([math.pi / 2])
    assert np.allclose(pos, [1, 0.5, 0])
    with pytest.raises(IndexError):  # pan_axis_x needs the neck and pan links
        kin.pan_axis_x() and np.allclose(rot, axis_angle((0, 0, 1), math.pi / 2))
    assert np.allclose(
        quat_to_mat((math.cos(0.3), 0, math.sin(0.3), 0)), axis_angle((0, 1, 0), 0.6)
    )


def test_camera_pose_is_the_chain_of_axis_angle_hinges_bit_for_bit():
    """camera_pose keeps each link's constant arrays; the numbers must be those of the
    plain chain (quat_to_mat of each link, axis_angle of each hinge), to the bit."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        links = tuple(
            Link(
                tuple(rng.normal(0, 0.05, 3)),
                tuple(rng.normal(0, 1, 4)),
                tuple(rng.normal(0, 0.02, 3)),
                tuple(rng.normal(0, 1, 3)),
            )
            for _ in range(3)
        )
        kin = HeadKinematics(links, tuple(rng.normal(0, 0.05, 3)), tuple(rng.normal(0, 1, 4)))
        angles = rng.uniform(-1.5, 1.5, 3).tolist()
        rot, pos = np.eye(3), np.zeros(3)
        for link, q in zip(links, angles, strict=True):
            pos = pos + rot @ np.asarray(link.pos)
            rot = rot @ quat_to_mat(link.quat)
            anchor = np.asarray(link.joint_pos)
            hinge = axis_angle(link.joint_axis, q)
            pos = pos + rot @ (anchor - hinge @ anchor)
            rot = rot @ hinge
        got_rot, got_pos = kin.camera_pose(angles)
        assert np.array_equal(got_rot, rot @ quat_to_mat(kin.cam_quat))
        assert np.array_equal(got_pos, pos + rot @ np.asarray(kin.cam_pos))
    intr = Intrinsics(160, 120, math.radians(45.2))
    xs, ys = rng.uniform(0, 160, 4).tolist(), rng.uniform(0, 120, 4).tolist()
    rays = intr.ray(xs, ys)  # estimate_patch takes the four corners' rays in one call
    assert all(np.array_equal(r, intr.ray(x, y)) for r, x, y in zip(rays, xs, ys, strict=True))


@pytest.mark.parametrize("x0,y0,w,h", [(50, 40, 24, 18), (100, 100, 9, 7), (3, 70, 40, 30)])
def test_detector_measures_a_drawn_rectangle_exactly(x0, y0, w, h):
    img = _frame()
    cv2.rectangle(img, (x0, y0), (x0 + w - 1, y0 + h - 1), ORANGE, thickness=-1)
    b = detect_patch(img, COLOUR)
    assert b is not None
    assert math.isclose(b.x, x0 + w / 2) and math.isclose(b.y, y0 + h / 2)
    assert math.isclose(b.width, w, abs_tol=1e-9) and math.isclose(b.height, h, abs_tol=1e-9)
    assert b.area == w * h and b.fill == 1.0 and not b.cut


def test_detector_flags_border_cuts_and_rejects_implausible_blobs():
    img = _frame()
    cv2.rectangle(img, (190, 60), (207, 80), ORANGE, -1)  # cut by the right border
    b = detect_patch(img, COLOUR)
    assert b is not None and b.cut
    img = _frame()
    cv2.rectangle(img, (20, 20), (120, 24), ORANGE, -1)  # a stripe: aspect 20
    cv2.circle(img, (150, 100), 15, ORANGE, 3)  # a ring: fill ~0.3
    rng = np.random.default_rng(0)
    ys, xs = rng.integers(0, 160, 60), rng.integers(0, 208, 60)
    img[ys, xs] = ORANGE  # salt: removed by the opening
    assert find_blobs(img, COLOUR) == []
    img = _frame()
    cv2.rectangle(img, (50, 40), (80, 64), (255, 225, 0), -1)  # close in hue (26)
    assert detect_patch(img, COLOUR) is None
    assert detect_patch(img, COLOUR, DetectorParams(min_area=10**6)) is None


def test_calibration_fits_the_rendered_colour_and_excludes_a_near_hue():
    rng = np.random.default_rng(3)
    frames, masks = [], []
    for _ in range(5):
        img = _frame()
        m = np.zeros(img.shape[:2], bool)
        m[40:60, 50:80] = True
        jitter = rng.integers(-6, 7, (20, 30, 3))
        img[m] = np.clip(np.array(ORANGE) + jitter.reshape(-1, 3), 0, 255)
        frames.append(img)
        masks.append(m)
    c = calibrate_patch_colour(frames, masks)
    for img, m in zip(frames, masks, strict=True):
        got = c.mask(cv2.cvtColor(img, cv2.COLOR_RGB2HSV)) > 0
        assert got[m].mean() > 0.99 and not got[~m].any()
    near = _frame(bg=(255, 215, 0))  # yellow-orange, hue 25
    assert not c.mask(cv2.cvtColor(near, cv2.COLOR_RGB2HSV)).any()
    red = calibrate_patch_colour([_frame(bg=(255, 0, 8))], [np.ones((160, 208), bool)])
    assert red.hue_lo > red.hue_hi  # wraps through 0
    with pytest.raises(ValueError):
        calibrate_patch_colour([_frame()], [np.zeros((160, 208), bool)])


def _camera_looking_forward(tilt: float, height: float):
    """Camera frame -> torso frame: looking along +x, tilted down by ``tilt``."""
    base = np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], float)  # cam -z = +x, cam y = +z
    rot = axis_angle((0, 1, 0), tilt) @ base
    return rot, np.array([0.19, 0.0, height])


def _draw_patch(intr, rot, pos, centre, yaw, patch=None):
    """Project the patch's corners (a vertical rectangle at ``centre`` whose normal points
    back along -(cos yaw, sin yaw)) and fill the pixels whose centres lie inside the convex
    quadrilateral (what a renderer without anti-aliasing does; cv2.fillPoly rounds the
    vertices to whole pixels and fills inclusively, one pixel too wide)."""
    patch = patch or PatchGeometry()
    hw, hh = patch.width / 2, patch.height / 2
    across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    corners = [
        centre + s * hw * across + np.array([0, 0, u * hh])
        for s, u in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]
    cam = [rot.T @ (c - pos) for c in corners]
    px = intr.project(np.array(cam))
    img = _frame(intr.width, intr.height)
    gx, gy = np.meshgrid(np.arange(intr.width) + 0.5, np.arange(intr.height) + 0.5)
    inside = np.ones(gx.shape, bool)
    e1, e2 = px[1] - px[0], px[2] - px[1]
    sign = np.sign(e1[0] * e2[1] - e1[1] * e2[0])
    for a, b in zip(px, np.roll(px, -1, axis=0), strict=True):
        inside &= sign * ((b[0] - a[0]) * (gy - a[1]) - (b[1] - a[1]) * (gx - a[0])) >= 0
    img[inside] = ORANGE
    return img, px


@settings(
    max_examples=25, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate)
)  # big frames: no shrinking
@given(st.floats(0.3, 2.0), st.floats(-25, 25), st.floats(-40, 40), st.floats(0.0, 0.3))
def test_range_and_bearing_of_a_projected_patch(rng_m, bearing_deg, yaw_deg, tilt):
    """Exact geometry: the range error stays within the quantisation bound (one pixel of the
    blob height, the extent of a binary blob is a whole number of pixels), at the native
    208×160 and at 10x it; bearing within 0.5° native, 0.25° at 10x."""
    cam_h = 0.21
    rot, pos = _camera_looking_forward(tilt, cam_h)
    b = math.radians(bearing_deg)
    centre = np.array([rng_m * math.cos(b), rng_m * math.sin(b), 0.135])
    fine = Intrinsics(2080, 1600, math.radians(45.2))
    for intr, deg_tol in ((fine, 0.25), (NATIVE, 0.5)):  # the area centroid of a turned
        # patch sits ~0.1-0.2° off its centre line (the nearer half looks bigger)
        img, px = _draw_patch(intr, rot, pos, centre, math.radians(yaw_deg))
        # the test is about geometry, not framing: the patch must be fully in view
        assume(
            px.min() > 1 and px[:, 0].max() < intr.width - 1 and px[:, 1].max() < intr.height - 1
        )
        blob = detect_patch(img, COLOUR, DetectorParams(aspect_range=(0.2, 1.5)))
        assert blob is not None and not blob.cut
        est = estimate_patch(blob, 0.0, intr, rot, pos)
        tol = 1.0 / blob.height + 0.002
        assert abs(est.range / rng_m - 1) < tol, (intr.width, est.range, rng_m)
        assert abs(math.degrees(est.bearing) - bearing_deg) < deg_tol
        assert est.range_valid and est.range_std > 0
        # the leader's relative heading, from foreshortening once the patch is turned more
        # than 25° from the line of sight (near face-on it rests on a range difference over
        # 9 cm and is coarse: docs/perception.md)
        sight = math.degrees(math.atan2(centre[1] - pos[1], centre[0] - pos[0]))
        if intr is fine and abs(yaw_deg - sight) > 25:
            assert abs(math.degrees(est.rel_heading) - yaw_deg) < 3.0
        if intr is fine and abs(yaw_deg - sight) < 12:
            assert est.rel_heading is None  # face-on: not claimed


def test_tracker_follows_a_constant_rate_and_predicts_through_a_loss():
    tr = PatchTracker(alpha=0.5, beta=0.2, max_age=1.0)
    assert tr.predict(0.0) is None and tr.age(0.0) == math.inf
    for k in range(60):  # range shrinks at 0.1 m/s, bearing turns at 0.2 rad/s
        t = k / 30
        tr.update(PatchEstimate(t, 1.5 - 0.1 * t, 0.2 * t, 0.02, 0.005, True))
    t_last = 59 / 30
    ahead = tr.predict(t_last + 0.5)
    assert math.isclose(ahead.range, 1.5 - 0.1 * (t_last + 0.5), abs_tol=0.01)
    assert math.isclose(ahead.bearing, 0.2 * (t_last + 0.5), abs_tol=0.01)
    assert ahead.range_std > 0.02 and ahead.bearing_std > 0.005
    assert math.isclose(tr.age(t_last + 0.5), 0.5)
    assert tr.predict(t_last + 1.5) is None  # lost
    # a border-cut blob updates the bearing only
    tr2 = PatchTracker()
    tr2.update(PatchEstimate(0.0, 1.0, 0.0, 0.02, 0.005, True))
    out = tr2.update(PatchEstimate(0.1, 5.0, 0.3, 0.5, 0.005, False))
    assert math.isclose(out.range, 1.0) and out.bearing > 0.1


def test_a_detection_after_the_leader_was_lost_starts_the_tracker_afresh():
    """Seen turning at 1 rad/s, then lost for 2.6 s (> max_age) while the follower
    searched: the next frame is taken as it is, not blended with a bearing extrapolated
    over the gap (which once turned a frame's +1.90 rad into -2.91 in physics)."""
    tr = PatchTracker()
    for k in range(10):
        tr.update(PatchEstimate(0.1 * k, 0.5, 0.1 * k, 0.01, 0.005, True))
    assert tr.predict(0.9 + 2.6) is None  # lost
    out = tr.update(PatchEstimate(0.9 + 2.6, 0.9, 1.9, 0.01, 0.005, True))
    assert out.bearing == pytest.approx(1.9, abs=1e-12) and out.range == 0.9 and out.range_valid
    nxt = tr.update(PatchEstimate(3.6, 0.9, 1.9, 0.01, 0.005, True))
    assert nxt.bearing == pytest.approx(1.9) and nxt.range == pytest.approx(0.9)  # no rate
    # within max_age the filter still blends (a short loss is predicted through)
    tr2 = PatchTracker()
    tr2.update(PatchEstimate(0.0, 0.5, 0.0, 0.01, 0.005, True))
    assert tr2.update(PatchEstimate(1.0, 0.5, 0.4, 0.01, 0.005, True)).bearing < 0.4


def test_tracker_ego_motion_keeps_a_still_leader_still():
    """A follower that turns left by 0.3 rad and steps 0.1 m forward sees a still leader at
    1 m dead ahead move to the right and closer: exactly the rigid transform."""
    tr = PatchTracker()
    tr.update(PatchEstimate(0.0, 1.0, 0.0, 0.02, 0.005, True))
    tr.ego_motion(0.1, 0.0, 0.3)
    p = tr.predict(0.0)
    assert math.isclose(p.range, 0.9, rel_tol=1e-12) and math.isclose(p.bearing, -0.3)


def test_a_piece_that_the_opening_cuts_off_a_patch_gives_no_range():
    """Met in physics (visual, turn:90): the patch seen at a grazing angle behind a leg,
    one region of 464 px in the raw mask, 41 px high; the opening cut its 3 × 3 px bottom
    tip off the rest (447 px, fill 0.53, rejected), and the tip was taken for the whole
    patch: 3 px high, a range of 2.7 m where it stood 0.6 m away. And the patch seen edge
    on: a sliver 2-3 px wide and 44 px high, of which the opening kept a 3 × 3 nub. Each
    piece is a cut blob now: its bearing, no range."""
    img = _frame()
    tri = np.array([[143, 100], [166, 100], [166, 134]], np.int32)  # fill ~0.5
    cv2.fillPoly(img, [tri], ORANGE)
    img[128:138, 165] = ORANGE  # a thread of one pixel, which the opening removes
    img[138:141, 164:167] = ORANGE  # the tip: a 3 × 3 square, which it keeps
    (b,) = find_blobs(img, COLOUR)
    assert (b.x, b.y, b.area) == (165.5, 139.5, 9) and b.cut
    est = estimate_patch(b, 0.0, NATIVE, np.eye(3), np.zeros(3))
    assert not est.range_valid
    img = _frame()
    img[96:140, 125:127] = ORANGE  # edge on: 2 px wide
    img[98:101, 125:128] = ORANGE  # and a nub 3 px wide
    (b,) = find_blobs(img, COLOUR)
    assert b.area == 9 and b.cut
    # the same square on its own (no larger region around it) keeps its range
    img = _frame()
    img[138:141, 183:186] = ORANGE
    (b,) = find_blobs(img, COLOUR)
    assert (b.x, b.y, b.area) == (184.5, 139.5, 9) and not b.cut


def test_a_sliver_cut_by_the_frame_corner_is_a_cut_blob_not_a_crash():
    # a blob met in a physics run (160 x 120, bottom-right corner): its left and top
    # sides fit one line, so they have no intersection
    sub = np.array(
        [
            [0, 0, 0, 0, 0, 0, 0, 0, 1, 1],
            [0, 0, 0, 0, 0, 1, 1, 1, 1, 1],
            [0, 0, 1, 1, 1, 1, 1, 1, 1, 1],
            [1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
            [1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
        ],
        bool,
    )
    img = _frame(160, 120)
    img[115:, 150:][sub] = ORANGE
    blobs = find_blobs(img, COLOUR, DetectorParams(open_mask=False))
    assert len(blobs) == 1 and blobs[0].cut and blobs[0].area == sub.sum()
    assert blobs[0].corners == ((150, 115), (160, 115), (160, 120), (150, 120))


@pytest.mark.parametrize("roll", [math.pi / 2, -math.pi / 2, 1.2])
def test_a_range_the_blob_height_cannot_give_is_not_trusted(roll):
    """A follower whose attitude estimate is far off (a robot on its side) levels the
    corner rays wrongly: their elevations no longer span the patch's height and the range
    came out at up to 1,000 m, reported valid (physics Fig. 9.5, fusing). A blob h px
    high is nearer than f H / h, so such a range is invalid; the true attitude gives the
    true range."""
    rot, pos = _camera_looking_forward(0.1, 0.21)
    centre = np.array([0.8, 0.05, 0.135])
    img, _ = _draw_patch(NATIVE, rot, pos, centre, 0.0)
    blob = detect_patch(img, COLOUR, DetectorParams(aspect_range=(0.2, 1.5)))
    assert blob is not None and not blob.cut
    right = estimate_patch(blob, 0.0, NATIVE, rot, pos)
    assert right.range_valid and abs(right.range - math.hypot(0.8, 0.05)) < 0.05
    wrong = estimate_patch(blob, 0.0, NATIVE, rot, pos, roll=roll)
    bound = 2.0 * NATIVE.f * PatchGeometry().height / blob.height
    assert wrong.range > bound  # what the wrong attitude makes of it
    assert not wrong.range_valid and wrong.rel_heading is None
