"""The AIBO head camera as a sensor: RGB frames from each robot's `head_camera`.

The ERS-7 camera sees about 56.9° × 45.2° at 208×160. MuJoCo's ``fovy`` is the VERTICAL
field of view, so aibo.xml sets ``fovy=45.2`` and the image aspect gives the horizontal:
2·atan(tan(22.6°)·208/160) = 56.8°. The sensor renders at that native size (issue 22;
it rendered 160×120 before, aspect 4:3, horizontal field 58.0°: :func:`horizontal_fov`).

One :class:`HeadCamera` holds one ``mujoco.Renderer`` (a GL context and buffers) and
renders any robot's head camera with it: create it once per model and reuse it.
``quality="sensor"`` turns shadows, reflections, the skybox and anti-aliasing off (with
Mesa's CPU rasterizer that is ~10× faster, docs/quadruped.md); ``"video"`` keeps them.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")
# llvmpipe in the calling thread (faster for small frames): mjpatrol/engines/mujoco/__init__.py
os.environ.setdefault("LP_NUM_THREADS", "0")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjpatrol.core.errors import UserError  # noqa: E402
from mjpatrol.engines.mujoco.render import FinitePlanes  # noqa: E402
from mjpatrol.engines.mujoco.robots.aibo.entity import IR_SENSORS, AiboHandles  # noqa: E402
from mjpatrol.vision.camera import HeadKinematics, Intrinsics, Link, quat_to_mat  # noqa: E402

NATIVE_SIZE = (208, 160)  # ERS-7 camera, width × height
SENSOR_SIZE = NATIVE_SIZE  # issue 22: the sensor renders at the ERS-7's own size
FOVY_DEG = 45.2
SENSOR_SLICES, SENSOR_STACKS = 12, 8  # MuJoCo default 28, 16: 4.9 -> 3.8 ms a frame
#: the head camera's clip planes (m): nearer than the IR near ranger's 5 cm, farther than
#: any course (the camera sees the patch up to 2 m)
NEAR_CLIP, FAR_CLIP = 0.01, 50.0


def horizontal_fov(fovy: float, width: int, height: int) -> float:
    """Horizontal field of view (rad) of a pinhole camera with vertical field ``fovy``."""
    return 2.0 * math.atan(math.tan(fovy / 2.0) * width / height)


def head_kinematics(physics, robot: AiboHandles) -> HeadKinematics:
    """The head chain of ``robot`` read from the compiled model (body offsets, hinge
    anchors and axes, camera mount): the data :mod:`mjpatrol.vision.camera` needs."""
    m = physics.model.ptr
    links = []
    for a in robot.head_ctrl:
        j = int(m.actuator_trnid[a, 0])
        b = int(m.jnt_bodyid[j])
        links.append(
            Link(
                tuple(m.body_pos[b]),
                tuple(m.body_quat[b]),
                tuple(m.jnt_pos[j]),
                tuple(m.jnt_axis[j]),
            )
        )
    cam = robot.camera
    if int(m.cam_bodyid[cam]) != int(m.jnt_bodyid[m.actuator_trnid[robot.head_ctrl[-1], 0]]):
        raise ValueError("the head camera must sit on the head-tilt body")
    return HeadKinematics(tuple(links), tuple(m.cam_pos[cam]), tuple(m.cam_quat[cam]))


def camera_intrinsics(physics, robot: AiboHandles, width: int, height: int) -> Intrinsics:
    """Intrinsics of ``robot``'s head camera rendered at ``width`` × ``height``."""
    return Intrinsics(width, height, math.radians(float(physics.model.ptr.cam_fovy[robot.camera])))


def ir_spot_mounts(physics, robot: AiboHandles) -> tuple[tuple[float, float], ...]:
    """Where the head rangers (near, far) sit beside ``robot``'s head camera: (right, down)
    offsets (m) from its optical centre in the camera's frame, read from the model (the
    robot's own geometry, for :func:`mjpatrol.vision.spot.spot_pixel`). Each must sit on
    the camera's body and look along its axis."""
    m = physics.model.ptr
    cam = robot.camera
    rot = quat_to_mat(m.cam_quat[cam])  # camera frame in the body: x right, y up, looks -z
    out = []
    for name in IR_SENSORS:
        site = robot.ir_site[name]
        axis = rot.T @ quat_to_mat(m.site_quat[site])[:, 2]
        if int(m.site_bodyid[site]) != int(m.cam_bodyid[cam]) or axis[2] > -0.999:
            raise ValueError(f"{name} must sit on the camera's body and look along its axis")
        x, y, _ = rot.T @ (m.site_pos[site] - m.cam_pos[cam])
        out.append((float(x), float(-y)))
    return tuple(out)


class HeadCamera:
    """Renders head-camera RGB images (H, W, 3) uint8 for robots in one physics."""

    def __init__(
        self,
        physics,
        width: int = SENSOR_SIZE[0],
        height: int = SENSOR_SIZE[1],
        quality: str = "sensor",
    ) -> None:
        if quality not in ("sensor", "video"):
            raise UserError(f"unknown camera quality {quality!r}", "use 'sensor' or 'video'")
        self.physics = physics
        model = physics.model.ptr
        q = model.vis.quality
        saved = (q.offsamples, q.numslices, q.numstacks)
        if quality == "sensor":
            q.offsamples = 0  # no multisampling: read at context creation
            # coarser capsules/spheres (baked into the context's display lists): the
            # robots' shells are drawn with fewer triangles; the patches are boxes
            q.numslices, q.numstacks = SENSOR_SLICES, SENSOR_STACKS
        self.planes = FinitePlanes(model)  # the floor drawn finite: 3.8 -> 0.9 ms a frame
        try:
            with self.planes.baking():
                self.renderer = mujoco.Renderer(model, height, width)
        except ValueError as err:  # too large for the offscreen buffer
            fix = "render smaller or raise <visual><global offwidth/offheight>"
            raise UserError(str(err).splitlines()[0], fix) from err
        finally:
            q.offsamples, q.numslices, q.numstacks = saved
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0  # no IR rays in the image
        self.quality = quality
        self._out = np.empty((height, width, 3), dtype=np.uint8)
        if quality == "sensor":
            flags = self.renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the frames."""
        return self._out.shape[1], self._out.shape[0]

    def update_scene(self, data, robot: AiboHandles) -> None:
        """Build the renderer's scene of ``data`` seen by ``robot``'s head camera (any
        render mode: colour or segmentation)."""
        m = self.physics.model.ptr
        clip = m.vis.map
        saved = (clip.znear, clip.zfar)
        # the near clip plane at NEAR_CLIP, not MuJoCo's 1 % of the model's extent (7.7 cm
        # on the Fig. 9.5 course: a teammate's shell that close was cut away, showing what
        # lay behind it); the far plane at FAR_CLIP keeps the depth buffer's precision
        clip.znear, clip.zfar = NEAR_CLIP / m.stat.extent, FAR_CLIP / m.stat.extent
        try:
            with self.planes.drawing():
                self.renderer.update_scene(data, camera=robot.camera, scene_option=self.option)
        finally:
            clip.znear, clip.zfar = saved

    def render(self, robot: AiboHandles, copy: bool = True) -> np.ndarray:
        """The robot's head-camera image, RGB (convert with cv2.COLOR_RGB2HSV)."""
        self.update_scene(self.physics.data.ptr, robot)
        img = self.renderer.render(out=self._out)
        return img.copy() if copy else img

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> HeadCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
