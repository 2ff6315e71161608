"""Odometry of the quadruped: own motion from leg kinematics or the commanded gait.

The AIBO knew its motion only from its walking engine: the commanded walk and the joint
encoders; the ERS-7 has accelerometers but no gyro. Here translation comes from the legs
(or the command) and rotation from a yaw-rate sensor the caller passes in: in the MuJoCo
driver a gyro with a per-robot bias and white noise (docs/quadruped.md says why: two
diagonal contacts pivot, so leg-kinematic rotation drifted 12°/s), levelled with the
estimated roll/pitch. No ground truth and no absolute orientation: the heading
:attr:`Odometry.pose` [2] is the robot's own estimate and drifts.

- ``source="kinematic"``: each control step the stance feet (gait phase) are taken as
  fixed on the ground. Their positions in the body frame at the previous step (a_i) and now
  (b_i) obey a_i = d + R(dθ) b_i for the body's planar motion (d, dθ); the least-squares
  (2-D Kabsch) solution is dθ = atan2(Σ (b_i-b̄)×(a_i-ā), Σ (b_i-b̄)·(a_i-ā)),
  d = ā - R(dθ) b̄.
- ``source="command"``: integrate the twist the gait drove the legs with.

Both scale the translation by the slip table (true / leg-kinematic distance against the
driven speed, measured offline), the walking-engine calibration the AIBO also relied on.

Motion noise (Chapter 9.3.2): :class:`mjpatrol.locomotion.noise.MotionNoise` gives factors
(s_v, s_w) on the world's time line. The robot's belief of each increment is the measured
increment divided by the factor, so a robot that closes its speed and heading loops on
this belief *executes* s × what it believes: the executed value of a motion X has std
level·X, the seed's definition, independent of how often commands are sent. Level 0
adds nothing.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .legs import foot_in_body
from .noise import DEFAULT_CORRELATION_TIME, MotionNoise


def planar_motion(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Body motion (d (2,), dθ) from ground-fixed feet seen at a (n, 2) then at b (n, 2).

    Least squares of a_i = d + R(dθ) b_i (2-D Kabsch); needs n >= 2 for the rotation.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    am, bm = a.mean(axis=0), b.mean(axis=0)
    if len(a) >= 2:
        ac, bc = a - am, b - bm
        cross = np.sum(bc[:, 0] * ac[:, 1] - bc[:, 1] * ac[:, 0])
        dot = np.sum(bc * ac)
        dth = math.atan2(cross, dot)
    else:
        dth = 0.0
    c, s = math.cos(dth), math.sin(dth)
    d = am - np.array([c * bm[0] - s * bm[1], s * bm[0] + c * bm[1]])
    return d, dth


def level(points: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """Body-frame points (n, 3) in the yaw-only frame: Ry(pitch) Rx(roll) p (Z-Y-X Euler)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return points @ (ry @ rx).T


class Odometry:
    """Dead-reckoned planar pose (x, y, yaw) of one robot.

    ``noise_level`` in percent (0, 20, 40) with ``correlation_time`` (s): the
    :class:`MotionNoise` drawn from ``rng``; or pass ``noise`` directly. ``window`` is the
    span (s) of the speed average handed to the gait (one trot cycle removes the stride
    ripple).
    """

    def __init__(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                 source: str = "kinematic", noise_level: float = 0.0,
                 rng: np.random.Generator | None = None, window: float = 1 / 3,
                 slip: tuple[tuple[float, float], ...] = ((0.0, 1.0), (0.3, 1.0)),
                 correlation_time: float = DEFAULT_CORRELATION_TIME,
                 noise: MotionNoise | None = None) -> None:
        if source not in ("kinematic", "command"):
            raise ValueError(f"unknown odometry source {source!r}")
        self.pose = np.array([x, y, yaw], dtype=float)
        self.source = source
        self.noise_level = float(noise_level)
        rng = rng if rng is not None else np.random.default_rng(0)
        self.noise = noise or MotionNoise(noise_level, rng, correlation_time)
        self.t = 0.0  # own clock (s), advanced by update(); the world's time when given
        self.window = window
        # (speed, true / kinematic distance): the feet slip back a little in every stance
        # that leg kinematics cannot see; measured by `mjpatrol bench quadruped --calibrate`.
        self.slip_table = (np.array([v for v, _ in slip]), np.array([r for _, r in slip]))
        self._feet: np.ndarray | None = None
        self._stance: np.ndarray | None = None
        self._hist: deque[tuple[float, float, float]] = deque()
        self._hist_sum = [0.0, 0.0, 0.0]

    @property
    def yaw(self) -> float:
        """The robot's own heading estimate (rad)."""
        return float(self.pose[2])

    def update(self, dt: float, leg_angles: np.ndarray, stance: np.ndarray,
               twist: tuple[float, float], yaw_rate: float | None = None,
               tilt: tuple[float, float] = (0.0, 0.0), t: float | None = None) -> None:
        """One control step: measured leg angles (4, 3), trusted-stance mask, driven twist.

        ``stance`` marks the legs taken as planted (the gait's settled stance window);
        with none planted the step falls back on the driven twist. ``yaw_rate`` (the
        gyro, rad/s) replaces the kinematic rotation when given: two diagonal contacts
        pivot and slip in yaw, so their rotation is far worse than a gyro's. ``tilt``
        (IMU roll, pitch) levels the feet before projecting them on the ground plane: a
        rolling torso otherwise looks like a sideways step (0.12 m × roll). ``t``: the
        world time at the start of the step (s) for the motion noise; default: own clock.
        """
        t0 = self.t if t is None else float(t)
        self.t = t0 + dt
        d, dth = np.array([twist[0] * dt, 0.0]), twist[1] * dt
        if self.source == "kinematic":
            feet = level(foot_in_body(leg_angles), *tilt)[:, :2]
            if self._feet is not None:
                both = stance & self._stance
                if both.sum() >= 2:
                    d, dth = planar_motion(self._feet[both], feet[both])
            self._feet, self._stance = feet, np.asarray(stance, bool).copy()
        d = d * float(np.interp(abs(twist[0]), *self.slip_table))
        if yaw_rate is not None:
            dth = yaw_rate * dt
        s_v, s_w = self.noise.factors(t0)
        d = d / s_v  # belief = measured / executed factor (class docstring)
        dth /= s_w
        x, y, th = self.pose
        c, s = math.cos(th), math.sin(th)
        self.pose = np.array([x + c * d[0] - s * d[1], y + s * d[0] + c * d[1],
                              (th + dth + math.pi) % (2 * math.pi) - math.pi])
        step = (dt, float(d[0]), float(d[1]))
        self._hist.append(step)
        for i in range(3):
            self._hist_sum[i] += step[i]
        while self._hist_sum[0] - self._hist[0][0] >= self.window:
            old = self._hist.popleft()
            for i in range(3):
                self._hist_sum[i] -= old[i]

    @property
    def forward_speed(self) -> float:
        """Forward speed (m/s) averaged over the last ``window`` s; NaN until it fills."""
        t, dx, _ = self._hist_sum
        return dx / t if t >= 0.99 * self.window else float("nan")

    @property
    def lateral_speed(self) -> float:
        """Sideways speed (m/s, + left) averaged like :attr:`forward_speed`."""
        t, _, dy = self._hist_sum
        return dy / t if t >= 0.99 * self.window else float("nan")
