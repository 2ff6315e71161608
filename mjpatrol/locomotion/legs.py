"""Leg kinematics of the AIBO-like quadruped (assets/aibo/aibo.xml), pure numpy.

Each leg: abduction about the body x axis, then hip pitch and knee about the (abducted)
y axis, thigh length ``L1`` and shank length ``L2`` (hip to foot-sphere centre), both
hanging along -z at zero angles. Forward kinematics (hip frame, x forward, z up)::

    s = -L1 sin(q1) - L2 sin(q1 + q2)        # sagittal x
    h = -L1 cos(q1) - L2 cos(q1 + q2)        # sagittal z (negative: below the hip)
    foot = (s, -sin(a) h, cos(a) h)

Inverse kinematics inverts it in closed form: ``a = atan2(y, -z)``; the sagittal reach
``r`` gives the knee by the law of cosines, ``cos q2 = (r² - L1² - L2²) / (2 L1 L2)``,
with the knee sign fixed per leg (front knees bend backward, q2 < 0; rear forward, q2 > 0);
then ``q1 = phi - atan2(L2 sin q2, L1 + L2 cos q2)`` with ``phi = atan2(-s, -h)``.
The derivation is in docs/quadruped.md; tests/test_quadruped_kinematics.py checks
FK∘IK = id and FK against MuJoCo's foot sites.
"""

from __future__ import annotations

import numpy as np

LEGS = ("FL", "FR", "RL", "RR")
L1 = 0.07  # thigh, m
L2 = 0.075  # shank to foot-sphere centre, m
FOOT_RADIUS = 0.012
# Hip joint positions in the torso frame (m), rows in LEGS order.
HIP_POS = np.array(
    [[0.075, 0.055, -0.02], [0.075, -0.055, -0.02], [-0.075, 0.055, -0.02], [-0.075, -0.055, -0.02]]
)
KNEE_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])  # front elbows back, rear knees forward
# Nominal standing: foot centres straight below the hips, torso centre 0.135 m up.
STAND_HEIGHT = 0.135
NOMINAL_FOOT = HIP_POS + np.array([0.0, 0.0, -(STAND_HEIGHT + HIP_POS[0, 2] - FOOT_RADIUS)])


def leg_fk(q: np.ndarray) -> np.ndarray:
    """Foot-centre positions in each hip frame, shape (4, 3), from joint angles (4, 3)."""
    q = np.asarray(q, dtype=float).reshape(4, 3)
    a, q1, q2 = q[:, 0], q[:, 1], q[:, 2]
    s = -L1 * np.sin(q1) - L2 * np.sin(q1 + q2)
    h = -L1 * np.cos(q1) - L2 * np.cos(q1 + q2)
    return np.stack([s, -np.sin(a) * h, np.cos(a) * h], axis=1)


def leg_ik(foot: np.ndarray) -> np.ndarray:
    """Joint angles (4, 3) placing each foot centre at ``foot`` (4, 3) in its hip frame.

    Defined for the working space, feet below the hip (z < 0); above it the abduction
    would flip by π.

    Out-of-reach targets are pulled onto the reachable shell (legs never hyperextend).
    """
    foot = np.asarray(foot, dtype=float).reshape(4, 3)
    x, y, z = foot[:, 0], foot[:, 1], foot[:, 2]
    a = np.arctan2(y, -z)
    h = -np.hypot(y, z)  # sagittal height after undoing abduction
    r = np.clip(np.hypot(x, h), abs(L1 - L2) + 1e-4, (L1 + L2) * 0.995)
    c2 = np.clip((r**2 - L1**2 - L2**2) / (2 * L1 * L2), -1.0, 1.0)
    q2 = KNEE_SIGN * np.arccos(c2)
    phi = np.arctan2(-x, -h)
    q1 = phi - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return np.stack([a, q1, q2], axis=1)


def foot_in_body(q: np.ndarray) -> np.ndarray:
    """Foot-centre positions in the torso frame, (4, 3)."""
    return HIP_POS + leg_fk(q)


def home_angles() -> np.ndarray:
    """Leg joint angles (4, 3) of the nominal stance (the `home` keyframe)."""
    return leg_ik(NOMINAL_FOOT - HIP_POS)
