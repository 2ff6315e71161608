"""Offscreen rendering (EGL; here Mesa's CPU rasterizer) and videos through mediapy.

Two quality presets, because on a CPU rasterizer shadows and multisampling dominate the
cost of a frame (``mjpatrol bench mujoco`` measures both):

- ``"nice"``: shadows, 4x multisampling, for videos and pictures;
- ``"fast"``: no shadows, no multisampling, no reflections, for sensor cameras.

Create one :class:`SceneRenderer` per model and preset and reuse it (the GL context and
the scene buffers are allocated once). Cameras: :meth:`SceneRenderer.top_camera` looks
straight down on a region, :meth:`SceneRenderer.follow_camera` tracks one robot.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mjpatrol.core.errors import UserError
from mjpatrol.engines.mujoco.progress import Progress, video_cost_note

# Importing this module imports the package first, whose __init__ sets MUJOCO_GL=egl and
# LP_NUM_THREADS=0 (llvmpipe rasterizes in the calling thread: faster for small frames).


@dataclass(frozen=True)
class Quality:
    """A rendering preset: multisamples of the offscreen buffer and scene flags."""

    offsamples: int
    shadows: bool
    reflections: bool


QUALITY = {
    "nice": Quality(offsamples=4, shadows=True, reflections=False),
    "fast": Quality(offsamples=0, shadows=False, reflections=False),
}


#: Half side (m) of the square an infinite plane is drawn as (:class:`FinitePlanes`): an odd
#: number of metres keeps the floor's checker where MuJoCo draws it on the infinite plane
#: (tests/engines/mujoco/test_render.py compares the frames), and beyond zfar (50 model
#: extents, 62 m in the formation scenes) from any point within 140 m of the plane's origin.
PLANE_HALF = 201.0
#: Spacing (m) of the grid the square is drawn with: lighting is interpolated between its
#: vertices, and with directional lights only the specular term varies, by at most a level.
PLANE_SPACING = 10.0


class FinitePlanes:
    """Draws a model's infinite planes as finite squares, for speed.

    MuJoCo bakes an infinite plane into the GL context as a grid of 200 x 200 quads
    (render_context.c, ``makePlane``: ``mjMAXPLANEGRID`` in each infinite dimension,
    whatever the plane's grid spacing), 80,000 triangles drawn at every frame. On Mesa's
    CPU rasterizer that was most of a 208x160 head-camera frame (3.3 of 3.8 ms). A finite
    plane of :data:`PLANE_HALF` m drawn with :data:`PLANE_SPACING` m quads is 1,600 quads
    and the same picture.

    Only drawing sees the finite size: it is set while the GL context bakes the plane
    (:meth:`baking`) and while a frame's scene is built (:meth:`drawing`, around
    ``update_scene``), and put back after, so physics and IR rays (``mj_ray`` clips a
    finite plane) keep the infinite floor; ``stat.extent`` (and with it the camera's
    near and far clip) is computed once at compile time and does not change.
    """

    def __init__(self, model, half: float = PLANE_HALF, spacing: float = PLANE_SPACING) -> None:
        self.model = model
        infinite = (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & (
            model.geom_size[:, :2].min(axis=1) <= 0
        )
        self.ids = np.flatnonzero(infinite)
        self.infinite = model.geom_size[self.ids].copy()  # what physics and IR keep
        self.finite = np.tile([half, half, spacing], (len(self.ids), 1))

    @contextmanager
    def drawing(self) -> Iterator[None]:
        """The infinite planes are finite inside the block."""
        size = self.model.geom_size
        size[self.ids] = self.finite
        try:
            yield
        finally:
            size[self.ids] = self.infinite

    baking = drawing  # the same swap, around mujoco.Renderer(...)


class SceneRenderer:
    """A reusable offscreen renderer for one compiled model.

    Args:
        model: ``mujoco.MjModel``.
        width, height: frame size in pixels (at most the model's offscreen buffer,
            1280 x 720 in our scenes).
        quality: "nice" or "fast".
    """

    def __init__(self, model, width: int = 640, height: int = 360, quality: str = "nice") -> None:
        if quality not in QUALITY:
            raise UserError(
                f"unknown render quality {quality!r}", f"choose one of {', '.join(QUALITY)}"
            )
        q = QUALITY[quality]
        self._mj = mujoco
        saved = model.vis.quality.offsamples
        model.vis.quality.offsamples = q.offsamples  # read when the GL buffers are made
        self.planes = FinitePlanes(model)
        try:
            with self.planes.baking():
                self.renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as err:  # noqa: BLE001 - turn GL setup failures into one line
            raise UserError(
                f"offscreen rendering failed ({err})",
                "set MUJOCO_GL=egl (or osmesa) before mujoco is first imported, "
                "and check the GL libraries",
            ) from err
        finally:
            model.vis.quality.offsamples = saved
        scn = self.renderer.scene
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = q.shadows
        scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = q.reflections
        scn.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self.option = mujoco.MjvOption()
        # Show world (0), visual (2) geoms; hide collision (3) geoms and sites (4).
        self.option.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        self.option.sitegroup[:] = [1, 1, 1, 0, 0, 0]
        # Sonar rays are drawn only on request (show_sonar).
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False
        self.model = model
        self.width, self.height = width, height

    def show_sonar(self, on: bool = True) -> None:
        """Draw the sonar rays (rangefinders) in the frames."""
        self.option.flags[self._mj.mjtVisFlag.mjVIS_RANGEFINDER] = on

    def top_camera(self, center: tuple[float, float], extent: tuple[float, float]):
        """A free camera looking straight down at ``center``, fitting a ``extent`` (w, h)
        region in the frame (fovy is the vertical field of view)."""
        cam = self._mj.MjvCamera()
        cam.type = self._mj.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (center[0], center[1], 0.0)
        cam.elevation = -90.0
        cam.azimuth = 90.0
        fovy = np.deg2rad(self.model.vis.global_.fovy)
        aspect = self.width / self.height
        half_h = max(extent[1] / 2.0, extent[0] / 2.0 / aspect)
        cam.distance = 1.08 * half_h / np.tan(fovy / 2.0)
        return cam

    def follow_camera(
        self, body_id: int, distance: float = 1.6, elevation: float = -35.0, azimuth: float = 90.0
    ):
        """A camera that tracks body ``body_id`` from behind and above."""
        cam = self._mj.MjvCamera()
        cam.type = self._mj.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(body_id)
        cam.distance = distance
        cam.elevation = elevation
        cam.azimuth = azimuth
        return cam

    def render(self, data, camera) -> np.ndarray:
        """(height, width, 3) uint8 RGB frame of ``data`` seen by ``camera``."""
        with self.planes.drawing():
            self.renderer.update_scene(data, camera=camera, scene_option=self.option)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class VideoRecorder:
    """Collects frames every ``1 / fps * speedup`` seconds of simulated time.

    Args:
        renderer: the :class:`SceneRenderer` to draw with.
        camera: a camera from it.
        fps: frames per second of the video.
        speedup: simulated seconds per video second (a time-lapse when > 1).
    """

    def __init__(
        self, renderer: SceneRenderer, camera, fps: int = 15, speedup: float = 1.0
    ) -> None:
        self.r = renderer
        self.camera = camera
        self.fps = fps
        self.period = speedup / fps
        self.next_t = 0.0
        self.frames: list[np.ndarray] = []

    def maybe_capture(self, data) -> None:
        if data.time + 1e-9 >= self.next_t:
            self.frames.append(self.r.render(data, self.camera))
            self.next_t += self.period

    def write(self, path: str | Path) -> Path:
        return write_video(path, self.frames, self.fps)


def write_video(path: str | Path, frames: list[np.ndarray], fps: int) -> Path:
    """Write frames to an .mp4 (or .gif) with mediapy, using imageio-ffmpeg's ffmpeg."""
    import imageio_ffmpeg
    import mediapy

    path = Path(path)
    if not frames:
        raise UserError(f"no frames to write to {path}", "run the simulation longer")
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    mediapy.write_video(str(path), np.asarray(frames), fps=fps)
    return path


class RunMonitor:
    """What an engine's loop shows while it runs: an optional video and a progress bar.

    Args:
        model: the compiled model (a video needs a renderer on it).
        video: .mp4 path, or None for no video.
        camera: ``camera(renderer) -> camera`` picks the view once the renderer exists.
        duration: simulated seconds, the progress bar's total.
        progress: show a tqdm bar on stderr labelled ``label``.
    """

    def __init__(
        self,
        model,
        video: str | None,
        camera,
        duration: float,
        progress: bool,
        label: str,
        fps: int = 15,
        speedup: float = 1.0,
        video_size: tuple[int, int] = (640, 360),
    ) -> None:
        self.video = video
        self.renderer = self.recorder = self.bar = None
        if video:
            self.renderer = SceneRenderer(model, *video_size, "nice")
            self.recorder = VideoRecorder(
                self.renderer, camera(self.renderer), fps=fps, speedup=speedup
            )
        if progress:  # a bar on a terminal, else a line per 10 % (engines/mujoco/video.py)
            if video:
                frames = round(duration / speedup * fps)
                print(video_cost_note(frames, fps), file=sys.stderr, flush=True)
            self.bar = Progress(duration, label, video=bool(video))

    def tick(self, data) -> None:
        """After a control tick: capture a frame when due, advance the bar."""
        if self.recorder is not None:
            self.recorder.maybe_capture(data)
        if self.bar is not None and int(data.time) > self.bar.n:
            self.bar.update(int(data.time) - self.bar.n)

    def close(self) -> None:
        """Close the bar, write the video and free the renderer."""
        if self.bar is not None:
            self.bar.close()
        if self.recorder is not None:
            self.recorder.write(self.video)
            self.renderer.close()
