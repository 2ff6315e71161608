"""Head control of the AIBO-like quadruped: pan/tilt commands, scanning, gaze lock.

On the ERS-7 the camera and the IR rangers sit on one pan-tilt head (Chapter 9.1): the
head either tracks the peer ahead (gaze lock on its bearing) or sweeps for obstacles
(scan). Angles in radians; pan + is left, tilt + is down (the joints' y axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scalar import clip

PAN_LIMIT = 1.55  # rad, the head_pan joint range in aibo.xml
TILT_RANGE = (-0.3, 0.8)  # rad, head_tilt joint range
NECK_RANGE = (-0.1, 1.4)


def scan_pattern(t: float, amplitude: float, period: float) -> float:
    """Pan angle of a triangle-wave sweep between -amplitude and +amplitude.

    Constant angular speed 4·amplitude/period (an even dwell on every bearing, which a
    sinusoid would not give); starts at 0 heading left.
    """
    u = (t / period + 0.25) % 1.0
    return float(amplitude * (4 * u - 1 if u < 0.5 else 3 - 4 * u))


def gaze_pan(bearing_world: float, body_yaw: float, limit: float = PAN_LIMIT) -> float:
    """Pan angle that points the head at a world bearing, clipped to the joint range."""
    rel = (bearing_world - body_yaw + math.pi) % (2 * math.pi) - math.pi
    return clip(rel, -limit, limit)


@dataclass
class HeadController:
    """Head targets (neck tilt, head pan, head tilt) for one of three modes.

    ``fixed``: hold ``pan``/``tilt``; ``scan``: sweep the pan with :func:`scan_pattern`;
    ``gaze``: keep the head on the world bearing ``bearing`` whatever the body does.
    """

    mode: str = "fixed"
    pan: float = 0.0
    tilt: float = 0.0
    neck: float = 0.0
    bearing: float = 0.0
    scan_amplitude: float = 1.2
    scan_period: float = 4.0
    _t: float = 0.0

    def look(self, pan: float, tilt: float = 0.0) -> None:
        self.mode, self.pan, self.tilt = "fixed", float(pan), float(tilt)

    def scan(self, amplitude: float = 1.2, period: float = 4.0, tilt: float = 0.0) -> None:
        self.mode, self.scan_amplitude, self.scan_period = "scan", amplitude, period
        self.tilt, self._t = float(tilt), 0.0

    def gaze(self, bearing_world: float, tilt: float = 0.0) -> None:
        self.mode, self.bearing, self.tilt = "gaze", float(bearing_world), float(tilt)

    def step(self, dt: float, body_yaw: float) -> np.ndarray:
        self._t += dt
        if self.mode == "scan":
            pan = scan_pattern(self._t, self.scan_amplitude, self.scan_period)
        elif self.mode == "gaze":
            pan = gaze_pan(self.bearing, body_yaw)
        else:
            pan = self.pan
        return np.array([clip(self.neck, *NECK_RANGE), clip(pan, -PAN_LIMIT, PAN_LIMIT),
                         clip(self.tilt, *TILT_RANGE)])
