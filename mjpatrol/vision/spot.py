"""Looking at the IR spot: does the head camera show a teammate where a head IR ranger's
ray met something? Pure (issue 22; docs/formations.md, "Looking at the IR spot").

IR sees robots as well as obstacles, and neither the predicted teammates nor the motion
test tell every return apart (docs/formations.md). The ERS-7's head rangers sit beside its
camera on the same head and look along the camera's axis, so the spot a return came off
is in the frame at a place the robot knows from its own head geometry: a ranger mounted
(right, down) of the camera's centre, looking along the camera axis, meets a surface at
range r at the image point (cx + f·right/r, cy + f·down/r) (:func:`spot_pixel`; f, cx, cy
from :class:`~mjpatrol.vision.camera.Intrinsics`).

What a teammate looks like is the robot designer's knowledge, not the world's: the AIBO
shell is neutral white-grey plastic (rgb 0.85/0.85/0.88: OpenCV saturation about 9 of
255; its legs a neutral dark grey). The window around the spot shows a teammate when at
least ``share`` of its pixels are neutral, saturation under ``neutral_s``
(:func:`shows_teammate`). The default ``neutral_s`` = 28 lies halfway between the shell's 9
and the course poles' grey-brown (0.55/0.50/0.45: 46), and was chosen from the two
materials, not fitted; ``share`` = 0.3 and the 17 × 17 window (``half`` = 8) were
chosen on 1,058 centre windows of physics Fig. 9.5 frames (robots and poles, told apart by
the ground truth of the ray). How well the rule separates them at the projected spot is
measured, not assumed: docs/formations.md gives the rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mjpatrol.vision.camera import Intrinsics


@dataclass(frozen=True)
class SpotConfig:
    """The look: window half side ``half`` (px), the saturation below which a pixel is
    neutral (``neutral_s``, OpenCV's 0-255 scale) and the neutral share that makes the
    window a teammate (``share``)."""

    half: int = 8
    neutral_s: int = 28
    share: float = 0.3


DEFAULT_SPOT = SpotConfig()


def spot_pixel(rng: float, right: float, down: float, cam: Intrinsics) -> tuple[float, float]:
    """Image point (x, y) of the spot of a ranger mounted ``right`` and ``down`` (m) of the
    camera's optical centre and looking along its axis, for a return at range ``rng`` (m,
    > 0: depth along the axis equals the range)."""
    return cam.cx + cam.f * right / rng, cam.cy + cam.f * down / rng


def neutral_share(frame: np.ndarray, x: float, y: float, cfg: SpotConfig = DEFAULT_SPOT) -> float:
    """Share of neutral pixels (saturation < ``cfg.neutral_s``) in the window of half side
    ``cfg.half`` around image point (x, y) of an RGB ``frame``, clipped to the frame; NaN
    when the point lies outside it."""
    h, w = frame.shape[:2]
    col, row = int(x), int(y)
    if not (0 <= col < w and 0 <= row < h):
        return float("nan")
    r = cfg.half
    win = frame[max(0, row - r) : row + r + 1, max(0, col - r) : col + r + 1]
    sat = cv2.cvtColor(np.ascontiguousarray(win), cv2.COLOR_RGB2HSV)[..., 1]
    return float(np.count_nonzero(sat < cfg.neutral_s)) / sat.size


def shows_teammate(
    frame: np.ndarray, x: float, y: float, cfg: SpotConfig = DEFAULT_SPOT
) -> bool | None:
    """Does the window around (x, y) show a teammate's body? None: the point is outside
    the frame (nothing to judge by)."""
    share = neutral_share(frame, x, y, cfg)
    return None if share != share else share >= cfg.share
