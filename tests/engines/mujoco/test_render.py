"""Offscreen rendering: presets, cameras, the coloured markers, a short video."""

import os

import numpy as np
import pytest

from mjpatrol.engines.mujoco.render import SceneRenderer, VideoRecorder
from mjpatrol.engines.mujoco.robots.rv400.entity import MARKER_COLORS
from mjpatrol.engines.mujoco.scenes.fence import FenceSpec, build_fence_scene

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def scene():
    assert os.environ.get("MUJOCO_GL") in ("egl", "osmesa", "glfw")
    return build_fence_scene(FenceSpec(), [(0.5, 1), (2.7, 1), (4.9, -1)]).compiled


@pytest.mark.parametrize("quality", ["nice", "fast"])
def test_top_view_shows_every_robot_marker(scene, quality):
    with SceneRenderer(scene.model, 320, 180, quality) as r:
        cam = r.top_camera((2.7, -0.3), (6.2, 1.6))
        img = r.render(scene.data, cam)
    assert img.shape == (180, 320, 3) and img.dtype == np.uint8
    import cv2

    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV).astype(int)  # the renderer returns RGB
    for rgba in MARKER_COLORS[:3]:
        target = np.uint8([[np.array(rgba[:3]) * 255]])
        h = int(cv2.cvtColor(target, cv2.COLOR_RGB2HSV)[0, 0, 0])
        dh = np.minimum(np.abs(hsv[..., 0] - h), 180 - np.abs(hsv[..., 0] - h))
        hit = (dh < 8) & (hsv[..., 1] > 120) & (hsv[..., 2] > 80)
        assert hit.sum() >= 4, f"marker {rgba} not visible ({quality})"


def test_follow_camera_and_video(scene, tmp_path):
    import mujoco

    with SceneRenderer(scene.model, 160, 120, "fast") as r:
        cam = r.follow_camera(scene.robots[1].body)
        rec = VideoRecorder(r, cam, fps=10, speedup=1.0)
        d = scene.data
        d.ctrl[scene.fleet.ctrl[1]] = 5.0
        for _ in range(10):
            mujoco.mj_step(scene.model, d, 25)
            rec.maybe_capture(d)
        path = rec.write(tmp_path / "clip.mp4")
    assert len(rec.frames) == 10
    assert path.stat().st_size > 1000
    # the tracking camera keeps the moving robot in view: frames are not all identical
    assert np.abs(rec.frames[0].astype(int) - rec.frames[-1].astype(int)).mean() > 0.5


_THREADS_PROBE = """
import os
import mjpatrol.engines.mujoco.robots.aibo.camera  # noqa: F401  (the package sets the defaults)
import mujoco
before = len(os.listdir("/proc/self/task"))
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1' type='sphere'/>"
                                   "</worldbody></mujoco>")
r = mujoco.Renderer(m, 120, 160)
r.update_scene(mujoco.MjData(m))
r.render()
from OpenGL import GL
print(os.environ.get("LP_NUM_THREADS"), GL.glGetString(GL.GL_RENDERER).decode(),
      len(os.listdir("/proc/self/task")) - before)
"""


def _probe(lp_threads):
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    if lp_threads is not None:
        env["LP_NUM_THREADS"] = lp_threads
    out = subprocess.run(
        [sys.executable, "-c", _THREADS_PROBE], env=env, check=True, capture_output=True, text=True
    ).stdout.split()
    return out[0], " ".join(out[1:-1]), int(out[-1])


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads in /proc")
def test_llvmpipe_rasterizes_in_the_calling_thread_by_default():
    value, renderer, new_threads = _probe(None)
    assert value == "0"  # set before the first GL context
    kept, _, two = _probe("2")
    assert kept == "2"  # a user's choice wins
    if "llvmpipe" in renderer:  # it took effect: no rasterizer thread pool was started
        assert new_threads < two, (new_threads, two)


class _NoPlanes:
    """A FinitePlanes that leaves every plane as the model has it (the reference)."""

    def __init__(self, model) -> None:
        from contextlib import nullcontext

        self.baking = self.drawing = nullcontext


def _head_frames(cam, scene):
    """Frames of both followers' head cameras at five pans and a slight downward tilt."""
    import mujoco

    m, d = scene.model, scene.data
    saved = d.qpos.copy()
    frames = []
    for pan in (-0.6, -0.3, 0.0, 0.3, 0.6):
        for h in scene.handles[1:]:
            d.qpos[h.head_qpos[1]], d.qpos[h.head_qpos[2]] = pan, 0.2
            mujoco.mj_forward(m, d)
            frames.append(cam.render(h, copy=True))
    d.qpos[:] = saved
    mujoco.mj_forward(m, d)
    return frames


def test_the_floor_drawn_finite_is_the_infinite_floors_picture(monkeypatch):
    """Head-camera frames with the infinite floor drawn as a finite square
    (render.FinitePlanes) equal the frames MuJoCo draws of the infinite plane: at most one
    grey level apart, on at most 1 % of the pixels (0.40 % measured with Mesa's
    llvmpipe), and the model keeps its infinite plane for physics and IR."""
    from mjpatrol.engines.mujoco.robots.aibo import camera as camera_module
    from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene
    from mjpatrol.formation.shape import triangle

    scene = build_formation_scene(triangle())
    size_before = scene.model.geom_size.copy()
    fast = camera_module.HeadCamera(scene.physics)
    new = _head_frames(fast, scene)
    monkeypatch.setattr(camera_module, "FinitePlanes", _NoPlanes)
    ref_cam = camera_module.HeadCamera(scene.physics)
    ref = _head_frames(ref_cam, scene)
    fast.close()
    ref_cam.close()
    diff = np.stack([np.abs(a.astype(int) - b.astype(int)).max(axis=2) for a, b in zip(new, ref)])
    assert diff.max() <= 1
    assert (diff > 0).mean() <= 0.01
    # the frames are not blank: the floor's checker and the anchors are in them
    assert np.stack(ref).std() > 20
    assert np.array_equal(scene.model.geom_size, size_before)
    floor = scene.model.geom("floor").id
    assert scene.model.geom_size[floor][:2].max() == 0.0  # still infinite
