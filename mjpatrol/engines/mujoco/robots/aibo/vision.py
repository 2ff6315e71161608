"""The follower's vision in the MuJoCo scene: render, detect, estimate; plus ground truth.

Glue between :class:`~.aibo_camera.HeadCamera` and the pure :mod:`mjpatrol.vision`: the
robot side (:class:`VisionSensor`) uses only its rendered frame, its head encoders and
its attitude estimate; the judging side (:func:`true_patch_polar`, :func:`patch_mask`)
reads MuJoCo's state and a segmentation render.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from mjpatrol.engines.mujoco.robots.aibo.camera import (
    HeadCamera,
    camera_intrinsics,
    head_kinematics,
)
from mjpatrol.engines.mujoco.robots.aibo.entity import AiboHandles
from mjpatrol.vision.detector import DetectorParams, PatchColour, calibrate_patch_colour
from mjpatrol.vision.detector import detect_patch as _detect
from mjpatrol.vision.estimate import PatchEstimate
from mjpatrol.vision.range_bearing import estimate_patch


def patch_geom(physics, leader: AiboHandles) -> int:
    return int(physics.model.ptr.geom(f"{leader.name}/rear_patch").id)


def patch_mask(cam: HeadCamera, follower: AiboHandles, geom: int) -> np.ndarray:
    """Boolean mask of the pixels showing ``geom`` in ``follower``'s view (segmentation)."""
    r = cam.renderer
    r.enable_segmentation_rendering()
    try:
        cam.update_scene(cam.physics.data.ptr, follower)
        seg = r.render()
    finally:
        r.disable_segmentation_rendering()
    return (seg[..., 0] == geom) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))


def true_patch_polar(physics, follower: AiboHandles, leader: AiboHandles) -> tuple[float, float]:
    """Ground truth (range, bearing) of the leader's patch face centre from the follower's
    torso, in its yaw frame (judging only)."""
    d = physics.data.ptr
    g = patch_geom(physics, leader)
    rot = d.geom_xmat[g].reshape(3, 3)
    face = d.geom_xpos[g] - rot[:, 0] * physics.model.ptr.geom_size[g][0]  # rear face
    x, y, yaw = follower.pose2d(physics)
    dx, dy = face[0] - x, face[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    fx, fy = c * dx + s * dy, -s * dx + c * dy
    return math.hypot(fx, fy), math.atan2(fy, fx)


def patch_in_view(physics, cam: HeadCamera, follower: AiboHandles, leader: AiboHandles) -> bool:
    """Ground truth: the leader's patch centre projects inside ``follower``'s image and
    its face is turned toward the camera (a patch seen from the front is hidden)."""
    d = physics.data.ptr
    g = patch_geom(physics, leader)
    p = d.geom_xpos[g] - d.cam_xpos[follower.camera]
    normal = -d.geom_xmat[g].reshape(3, 3)[:, 0]  # the rear face looks along -x
    if float(normal @ p) >= 0:
        return False
    pc = d.cam_xmat[follower.camera].reshape(3, 3).T @ p
    if pc[2] >= 0:
        return False
    w, h = cam.size
    intr = camera_intrinsics(physics, follower, w, h)
    x, y = intr.project(pc)
    return bool(0 <= x < w and 0 <= y < h)


def calibrate(
    physics, cam: HeadCamera, follower: AiboHandles, leader: AiboHandles, frames: int = 1
) -> PatchColour:
    """:func:`calibrate_patch_colour` on ``frames`` renders of the current scene."""
    g = patch_geom(physics, leader)
    imgs, masks = [], []
    for _ in range(frames):
        imgs.append(cam.render(follower))
        masks.append(patch_mask(cam, follower, g))
    return calibrate_patch_colour(imgs, masks)


class VisionSensor:
    """One follower's head camera turned into :class:`PatchEstimate` of one leader colour."""

    def __init__(
        self,
        physics,
        cam: HeadCamera,
        follower: AiboHandles,
        colour: PatchColour,
        params: DetectorParams | None = None,
    ) -> None:
        self.physics, self.cam, self.h = physics, cam, follower
        width, height = cam.size
        self.intr = camera_intrinsics(physics, follower, width, height)
        self.kin = head_kinematics(physics, follower)
        self.colour = colour
        self.params = params or DetectorParams()
        self.last_blob = None
        self.last_frame: np.ndarray | None = None

    def observe(
        self, attitude: Sequence[float] | None = None, frame: np.ndarray | None = None
    ) -> PatchEstimate | None:
        """Render (or take ``frame``), detect and estimate; None when no patch is seen.

        ``attitude``: the follower's (roll, pitch) estimate (default: its IMU's).
        """
        img = self.cam.render(self.h, copy=False) if frame is None else frame
        self.last_frame = img
        blob = _detect(img, self.colour, self.params)
        self.last_blob = blob
        if blob is None:
            return None
        roll, pitch = attitude if attitude is not None else self.h.imu_attitude(self.physics)[1:]
        rot, pos = self.kin.camera_pose(self.h.head_angles(self.physics))
        return estimate_patch(blob, float(self.physics.data.time), self.intr, rot, pos, roll, pitch)
