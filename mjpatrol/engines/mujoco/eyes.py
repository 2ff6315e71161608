"""Followers' eyes in the physics formation: head-camera frames -> PatchEstimate.

One reused :class:`~mjpatrol.engines.mujoco.robots.aibo.camera.HeadCamera` (sensor quality)
renders each follower's head camera; its
:class:`~mjpatrol.engines.mujoco.robots.aibo.vision.VisionSensor` detects the anchor's patch
(:func:`mjpatrol.vision.detector.detect_patch`) and estimates range and bearing from the
head encoders and the IMU attitude (:func:`mjpatrol.vision.range_bearing.estimate_patch`);
a :class:`mjpatrol.vision.tracker.PatchTracker` per follower filters it.

Colour models: each anchor's patch colour is calibrated once per scene on rendered
frames, as the CMVision threshold files were made from camera images: a scratch copy of
the start state points the follower's head at the patch and a segmentation render gives
the patch pixels (:func:`mjpatrol.vision.detector.calibrate_patch_colour`; the live
scene's heads are not where they would need to be for
:func:`~.robots.aibo_vision.calibrate`). That uses
the model's ground truth offline, before the run; the run itself never does.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Protocol

import mujoco
import numpy as np

from mjpatrol.core.errors import UserError
from mjpatrol.engines.mujoco.robots.aibo.camera import (
    HeadCamera,
    camera_intrinsics,
    ir_spot_mounts,
)
from mjpatrol.engines.mujoco.robots.aibo.vision import VisionSensor, patch_geom
from mjpatrol.engines.mujoco.scenes.formation import FormationScene
from mjpatrol.formation.interface import head_return
from mjpatrol.vision.detector import PatchColour, calibrate_patch_colour
from mjpatrol.vision.estimate import PatchEstimate
from mjpatrol.vision.spot import shows_teammate, spot_pixel
from mjpatrol.vision.tracker import PatchTracker


class VisionTiming(Protocol):
    """Where :class:`FollowerEyes` adds its wall time (a
    :class:`~mjpatrol.engines.mujoco.formation.Timing`)."""

    render: float
    vision: float


class FollowerEyes:
    """Every follower's camera and tracker of its anchor's patch.

    One :class:`~.robots.aibo_vision.VisionSensor` per follower (the robot-side vision
    glue), all sharing one renderer; this class adds the colour calibration per anchor,
    the :class:`~mjpatrol.vision.tracker.PatchTracker` filter, and the render / vision
    split of the timing. ``anchor``: {follower id: anchor id}. ``timing``: a
    :class:`~mjpatrol.engines.mujoco.formation.Timing`.
    """

    def __init__(
        self,
        scene: FormationScene,
        anchor: dict[int, int],
        size: tuple[int, int],
        timing: VisionTiming,
    ) -> None:
        self.scene = scene
        self.anchor = dict(anchor)
        self.timing = timing
        # made once per scene (scene.cache): a run on a reused scene starts from the same
        # reset state, so the camera and the colour models of the last run are this one's
        cache = scene.cache
        key = ("head_camera", tuple(size))
        if key not in cache:
            cache[key] = HeadCamera(scene.physics, *size, quality="sensor")
        self.camera = cache[key]
        colours = {}
        for i, a in self.anchor.items():
            ck = ("patch_colour", tuple(size), i, a)
            if ck not in cache:
                cache[ck] = patch_colour(scene, self.camera, i, a)
            colours[i] = cache[ck]
        self.sensors = {
            i: VisionSensor(scene.physics, self.camera, scene.handles[i], colours[i])
            for i in self.anchor
        }
        self.trackers = {i: PatchTracker() for i in self.anchor}
        # the look at the IR spot: each follower's intrinsics and head rangers' mounts
        self.intrinsics = {
            i: camera_intrinsics(scene.physics, scene.handles[i], *size) for i in self.anchor
        }
        self.mounts = {i: ir_spot_mounts(scene.physics, scene.handles[i]) for i in self.anchor}
        self.fresh: set[int] = set()  # followers with a frame of this step
        self.on: dict[int, bool] = {}  # camera on at the last look, per follower
        self.frames = 0
        self.last_frame: dict[int, np.ndarray] = {}
        self.last_blob: dict[int, object] = {}
        self.blob_log: list[tuple[float, int, object]] = []

    def tilt(self, robot: int) -> float:
        """Head tilt (rad, + down) of a follower: level. The patch centre sits ~0.1 m
        below the camera, 11° down at 0.5 m, inside the 22.6° half field of view."""
        return 0.0

    def look(
        self,
        t: float,
        robots: Sequence[int] | None = None,
        attitudes: Sequence[tuple[float, float]] | None = None,
    ) -> dict[int, PatchEstimate]:
        """Render the frames of the followers in ``robots`` (default: all) and return
        {follower: filtered PatchEstimate} for those that see their anchor's patch now.
        ``attitudes``: each robot's own (roll, pitch) estimate (its accelerometer, by
        robot id) for the range; default the IMU orientation (exact).

        A follower left out has its camera off this step (its controller does not read
        the patch: ``uses_camera``): no frame, no vision. When its camera comes back on,
        its tracker starts afresh, since rates filtered before the gap would extrapolate
        over it."""
        scene, out = self.scene, {}
        d = scene.data
        self.fresh.clear()
        for i, sensor in self.sensors.items():
            if robots is not None and i not in robots:
                self.on[i] = False
                continue
            if not self.on.get(i, True):
                self.trackers[i] = PatchTracker()
            self.on[i] = True
            h = scene.handles[i]
            t0 = time.perf_counter()
            frame = self.camera.render(h, copy=True)  # kept for the video: the buffer is reused
            t1 = time.perf_counter()
            if attitudes is not None:
                roll, pitch = attitudes[i]
            else:
                a = h.sensor_adr["imu_quat"]
                w, x, y, z = d.sensordata[a : a + 4].tolist()
                roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
                pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
            est = sensor.observe((roll, pitch), frame=frame)
            if est is not None:
                out[i] = self.trackers[i].update(est)
            self.last_frame[i] = frame
            self.fresh.add(i)
            self.last_blob[i] = sensor.last_blob
            self.blob_log.append((t, i, sensor.last_blob))
            self.frames += 1
            self.timing.render += t1 - t0
            self.timing.vision += time.perf_counter() - t1
        return out

    def view(self, robot: int) -> np.ndarray:
        """A frame of ``robot``'s head camera without patch vision (its camera is off for
        the patch): for the video, or to look at its IR spot. Stored as its last frame."""
        t0 = time.perf_counter()
        frame = self.camera.render(self.scene.handles[robot], copy=True)
        self.timing.render += time.perf_counter() - t0
        self.last_frame[robot] = frame
        self.last_blob[robot] = None
        return frame

    def glance(self, robots: Sequence[int]) -> None:
        """This step's frames of the followers in ``robots`` that look at their IR spot
        only (after :meth:`look`, which renders the others)."""
        for i in robots:
            if i not in self.fresh:
                self.view(i)
                self.fresh.add(i)
                self.frames += 1

    def spot(self, robot: int, ranges: Sequence[float]) -> tuple[bool | None, ...]:
        """Does ``robot``'s frame of this step show a teammate at each head ranger's spot
        (near, far) of ``ranges``? None for a ranger without a return; () without a frame
        (:mod:`mjpatrol.vision.spot`)."""
        if robot not in self.fresh or not head_return(ranges):
            return ()
        frame, cam = self.last_frame[robot], self.intrinsics[robot]
        return tuple(
            shows_teammate(frame, *spot_pixel(r, right, down, cam)) if math.isfinite(r) else None
            for r, (right, down) in zip(ranges[:2], self.mounts[robot], strict=True)
        )

    def close(self) -> None:
        """Nothing to release: the camera belongs to the scene (``scene.close()``)."""


def patch_colour(
    scene: FormationScene, camera: HeadCamera, follower: int, anchor: int
) -> PatchColour:
    """The HSV colour model of ``anchor``'s patch as ``follower``'s camera renders it
    (calibrated on a scratch copy of the start state, head pointed at the patch)."""
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[:] = scene.data.qpos
    d.qvel[:] = 0.0
    h, ha = scene.handles[follower], scene.handles[anchor]
    patch = patch_geom(scene.physics, ha)
    mujoco.mj_forward(m, d)
    frames, masks = [], []
    for offset in (0.0, 0.08, -0.08):  # patch at the centre and off it: vignetting-free
        px, py = d.geom_xpos[patch][:2]
        x, y, yaw = h.pose2d(scene.physics)
        bearing = math.atan2(py - y, px - x) - yaw + offset
        d.qpos[h.head_qpos[1]] = (bearing + math.pi) % (2 * math.pi) - math.pi
        mujoco.mj_forward(m, d)
        r = camera.renderer
        camera.update_scene(d, h)
        frames.append(r.render().copy())
        r.enable_segmentation_rendering()
        try:
            camera.update_scene(d, h)
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        masks.append((seg[..., 0] == patch) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)))
    if not any(mk.any() for mk in masks):
        raise UserError(
            f"robot {follower} cannot see robot {anchor}'s patch from its slot",
            "put followers behind their anchors (|bearing| < 88° + 29°)",
        )
    return calibrate_patch_colour(frames, masks)
