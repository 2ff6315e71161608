"""REFERENCE copy of the locomotion tick's numpy code as of 4b8fea7 (before the
per-leg scalar rewrite), kept only to test that the rewritten functions give
bit-identical numbers (tests/test_quadruped_kinematics.py). Do not edit.

``update_all`` here drives the same :class:`~mjpatrol.locomotion.odometry.Odometry`
objects through their reference attributes ``_ref_feet`` / ``_ref_stance``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from mjpatrol.locomotion.gait import TROT_OFFSETS
from mjpatrol.locomotion.legs import _R_MAX, _R_MIN, HIP_POS, KNEE_SIGN, L1, L2, NOMINAL_FOOT

_ALL_PLANTED = np.ones(4, dtype=bool)


def trot_joint_targets(gaits: list) -> np.ndarray:
    """Leg joint targets (n, 4, 3) of n planned gaits in one vectorized pass.

    The flat-array form of :func:`foot_targets` (with :func:`stance_stride` and
    :func:`attitude_heights`) followed by :func:`~mjpatrol.locomotion.legs.leg_ik`, over
    all robots' legs at once; tests/test_quadruped_kinematics.py checks it against them.
    It also stores each gait's stance and planted masks. All gaits share their duty,
    frequency and planted window (one team, one gait).

    Stance and swing share one formula: with s_st = min(u / duty, 1) and s_sw =
    max((u - duty) / (1 - duty), 0) (u the leg phase), exactly one of them is "active",
    and the foot's horizontal position is nominal + stride·G + landing·L with
    G = s_st + g(s_sw) - 1 and L = 1 - s_st + h01(s_sw), where g, h01 come from the
    Hermite swing (:func:`swing_path`) and both terms reduce to the stance line when
    s_sw = 0. No masks, no ``np.where``: the gait costs ~40 array operations per tick
    whatever the number of robots.
    """
    p = gaits[0].params
    n = len(gaits)
    c = _leg_constants(n, p.duty, p.frequency)
    rows = [(s.phase, s.twist[0], s.twist[1], s.landing[0], s.lift, s.trim[0], s.trim[1])
            for s in (g.state for g in gaits)]
    phase, vx, wz, lx, lift, roll, pitch = np.array(rows).T.repeat(4, axis=1)
    ph = (phase + c.offsets) % 1.0
    u = ph * (1.0 / p.duty)
    s_st = np.minimum(u, 1.0)
    s_sw = np.maximum((ph - p.duty) * (1.0 / (1.0 - p.duty)), 0.0)
    s2 = s_sw * s_sw
    s3 = s2 * s_sw
    h01 = 3.0 * s2 - 2.0 * s3
    # g = (h00 - h01) / 2 + k (h10 + h11): the stride's share along the swing
    g = (2.0 * s3 - 3.0 * s2 + 0.5) + c.k * (2.0 * s3 - 3.0 * s2 + s_sw)
    big_g = s_st + g - 1.0
    sx = wz * c.ry_ts - vx * c.t_stance  # stance_stride: -(vx - wz ry) t, -(wz rx) t
    sy = wz * c.mrx_ts
    x = c.nom_hip_x + sx * big_g + lx * (1.0 - s_st + h01)
    y = c.nom_hip_y + sy * big_g
    dz = np.minimum(np.maximum(roll * c.ry - pitch * c.rx, -p.attitude_limit),
                    p.attitude_limit)
    z = c.nom_hip_z + lift * (0.5 - 0.5 * np.cos(c.two_pi * s_sw)) + dz
    stance = (ph < p.duty).reshape(n, 4)
    lo, hi = p.planted_window
    planted = ((u >= lo) & (u <= hi)).reshape(n, 4)
    for i, g_ in enumerate(gaits):
        s = g_.state
        s.stance = stance[i]
        s.planted = planted[i] if s.activity > 0 else _ALL_PLANTED
    return ik_flat(x, y, z, c.knee_sign).reshape(n, 4, 3)


@dataclass(frozen=True)
class _LegConstants:
    offsets: np.ndarray
    rx: np.ndarray
    ry: np.ndarray
    nom_hip_x: np.ndarray
    nom_hip_y: np.ndarray
    nom_hip_z: np.ndarray
    knee_sign: np.ndarray
    ry_ts: np.ndarray
    mrx_ts: np.ndarray
    t_stance: float
    k: float
    two_pi: float = 2 * math.pi


@functools.lru_cache(maxsize=64)
def _leg_constants(n: int, duty: float, frequency: float) -> _LegConstants:
    """Per-leg constants tiled for n robots (flat arrays of 4 n)."""
    t = duty / frequency
    rx, ry = np.tile(NOMINAL_FOOT[:, 0], n), np.tile(NOMINAL_FOOT[:, 1], n)
    rel = np.tile(NOMINAL_FOOT - HIP_POS, (n, 1))
    return _LegConstants(np.tile(TROT_OFFSETS, n), rx, ry, rel[:, 0].copy(), rel[:, 1].copy(),
                         rel[:, 2].copy(), np.tile(KNEE_SIGN, n), ry * t, -rx * t, t,
                         (1.0 - duty) / duty)


def ik_flat(x: np.ndarray, y: np.ndarray, z: np.ndarray, knee_sign: np.ndarray) -> np.ndarray:
    """:func:`leg_ik` on flat same-shape arrays (m,) of foot coordinates and knee signs,
    returning (m, 3): the form the control loop calls (no reshapes, no broadcasting)."""
    out = np.empty((len(x), 3))
    out[:, 0] = np.arctan2(y, -z)
    h = -np.hypot(y, z)  # sagittal height after undoing abduction
    r = np.minimum(np.maximum(np.hypot(x, h), _R_MIN), _R_MAX)
    c2 = np.minimum(np.maximum((r * r - (L1**2 + L2**2)) * (1.0 / (2 * L1 * L2)), -1.0), 1.0)
    q2 = knee_sign * np.arccos(c2)
    out[:, 2] = q2
    out[:, 1] = np.arctan2(-x, -h) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return out



def ground_feet(leg_angles: np.ndarray, tilts: list[tuple[float, float]]) -> np.ndarray:
    """Feet (2, 4 n) of n robots in their yaw-only frames (x row, y row), from leg angles
    (n, 4, 3) and IMU (roll, pitch) per robot: :func:`level` of
    :func:`~mjpatrol.locomotion.legs.foot_in_body`, on flat arrays."""
    q = np.asarray(leg_angles, dtype=float).reshape(-1, 3)
    n = len(q) // 4
    a, q1, q2 = q[:, 0], q[:, 1], q[:, 2]
    q12 = q1 + q2
    h = -L1 * np.cos(q1) - L2 * np.cos(q12)
    x = _HIP_X[n] - L1 * np.sin(q1) - L2 * np.sin(q12)
    y = _HIP_Y[n] - np.sin(a) * h
    z = _HIP_Z[n] + np.cos(a) * h
    # Ry(pitch) Rx(roll) p, rows x and y: x' = cp x + sp sr y + sp cr z, y' = cr y - sr z
    coef = []
    for roll, pitch in tilts:
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        coef.append((cp, sp * sr, sp * cr, cr, -sr))
    k = np.array(coef).T.repeat(4, axis=1)
    out = np.empty((2, 4 * n))
    out[0] = k[0] * x + k[1] * y + k[2] * z
    out[1] = k[3] * y + k[4] * z
    return out


class _Tiled(dict):
    """Hip coordinates tiled for n robots, built on first use."""

    def __init__(self, column: np.ndarray) -> None:
        super().__init__()
        self.column = column

    def __missing__(self, n: int) -> np.ndarray:
        self[n] = v = np.tile(self.column, n)
        return v


_HIP_X, _HIP_Y, _HIP_Z = (_Tiled(HIP_POS[:, i].copy()) for i in range(3))


def planar_motions(a: np.ndarray, b: np.ndarray, w: np.ndarray
                   ) -> list[tuple[float, float, float] | None]:
    """:func:`planar_motion` for n robots at once, each over its masked feet.

    ``a``, ``b``: (2, 4 n) ground points (x row, y row) before and after; ``w``: (4 n,)
    bool, the feet that count. Returns (dx, dy, dθ) per robot, or None where fewer than
    two feet count. One reduction gives every robot's weighted sums; the centred sums
    follow from Σ w (b - b̄) × (a - ā) = Σ w b × a - N b̄ × ā (and the same for ·).
    """
    n = len(w) // 4
    wf = w.astype(float)
    ax, ay, bx, by = a[0], a[1], b[0], b[1]
    sums = np.stack([wf, wf * ax, wf * ay, wf * bx, wf * by,
                     wf * (bx * ay - by * ax), wf * (bx * ax + by * ay)])
    out: list[tuple[float, float, float] | None] = []
    for cnt, sax, say, sbx, sby, scr, sdot in sums.reshape(7, n, 4).sum(axis=2).T.tolist():
        if cnt < 2:
            out.append(None)
            continue
        amx, amy, bmx, bmy = sax / cnt, say / cnt, sbx / cnt, sby / cnt
        dth = math.atan2(scr - cnt * (bmx * amy - bmy * amx), sdot - cnt * (bmx * amx + bmy * amy))
        c, s = math.cos(dth), math.sin(dth)
        out.append((amx - (c * bmx - s * bmy), amy - (s * bmx + c * bmy), dth))
    return out


def update_all(odometries: list, dt: float, leg_angles: np.ndarray,
               stance: list[np.ndarray], twists: list[tuple[float, float]],
               yaw_rates: list[float | None], tilts: list[tuple[float, float]],
               times: list[float | None] | None = None) -> None:
    """:meth:`Odometry.update` for a team in one pass: leg angles (n, 4, 3), planted masks
    (n of (4,)), and per robot the driven twist, yaw rate, (roll, pitch) and world time;
    the feet kinematics and the 2-D Kabsch fits run vectorized over robots."""
    n = len(odometries)
    motion: list[tuple[float, float, float] | None] = [None] * n
    kin = [i for i, o in enumerate(odometries) if o.source == "kinematic"]
    if kin:
        ang = np.asarray(leg_angles, dtype=float).reshape(n, 4, 3)
        if len(kin) < n:
            ang = ang[kin]
        feet = ground_feet(ang, [tilts[i] for i in kin])
        mask = np.concatenate([stance[i] for i in kin]).astype(bool)
        prev = [odometries[i]._ref_feet for i in kin]
        if all(f is not None for f in prev):
            before = np.concatenate(prev, axis=1)
            both = mask & np.concatenate([odometries[i]._ref_stance for i in kin])
            for i, mo in zip(kin, planar_motions(before, feet, both), strict=True):
                motion[i] = mo
        for j, i in enumerate(kin):
            odometries[i]._ref_feet = feet[:, 4 * j:4 * j + 4]
            odometries[i]._ref_stance = mask[4 * j:4 * j + 4]
    for i, odo in enumerate(odometries):
        tw = twists[i]
        dx, dy, dth = motion[i] or (tw[0] * dt, 0.0, tw[1] * dt)
        _integrate(odo, dt, dx, dy, dth, tw, yaw_rates[i], None if times is None else times[i])


def _integrate(odo, dt, dx, dy, dth, twist, yaw_rate, t=None):
    """Odometry._integrate as of 4b8fea7."""
    from mjpatrol.locomotion.scalar import interp

    t0 = odo.t if t is None else float(t)
    odo.t = t0 + dt
    s_v, s_w = odo.noise.factors(t0)
    k = interp(abs(twist[0]), *odo._slip) / s_v
    dx, dy = dx * k, dy * k
    if yaw_rate is not None:
        dth = yaw_rate * dt
    dth /= s_w
    pose = odo.pose
    th = float(pose[2])
    c, s = math.cos(th), math.sin(th)
    pose[0] += c * dx - s * dy
    pose[1] += s * dx + c * dy
    pose[2] = (th + dth + math.pi) % (2 * math.pi) - math.pi
    hist, acc = odo._hist, odo._hist_sum
    hist.append((dt, dx, dy))
    acc[0] += dt
    acc[1] += dx
    acc[2] += dy
    while acc[0] - hist[0][0] >= odo.window:
        old = hist.popleft()
        acc[0] -= old[0]
        acc[1] -= old[1]
        acc[2] -= old[2]
