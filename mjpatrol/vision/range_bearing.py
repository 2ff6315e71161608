"""Range and bearing of the leader's patch from one blob (Chapter 9.2.1's l and ψ). Pure.

Range comes from the patch's known HEIGHT H, measured along its vertical centre line: the
rays through the top and bottom of the blob's centre line (:class:`~.detector.Blob`) are taken
to the yaw-aligned level frame of the follower (camera pose from the head's forward
kinematics, then the follower's roll/pitch estimate). Both points lie on one vertical
segment at horizontal distance d from the camera, so with elevation tangents
τ = r_z / |r_xy|::

    d (τ_top - τ_bottom) = H   =>   d = H / (τ_top - τ_bottom)

exactly, whatever the leader's heading (a vertical segment does not foreshorten when the
leader turns) and whatever the camera's tilt (the rays are levelled first). A common
pitch error δ changes both τ alike and cancels to first order. The patch centre is the
centroid ray scaled to horizontal distance d; range and bearing are its polar coordinates
from the follower's torso centre (bearing + left). The width is not used for range: it
shrinks with cos(relative heading) (optionally that gives the heading,
:func:`relative_heading_magnitude`).

Uncertainty (one sigma): a binary blob's extent is quantised to whole pixels, an error
uniform over about ±0.5 px per edge pair (std 0.29 px) plus rendering and pose noise,
so σ_h ≈ ``extent_std`` px and σ_range/range ≈ σ_h / h (h the blob height in pixels); the
bearing's σ combines the centroid (``centroid_std``/f) with the head-pose error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjpatrol.vision.camera import Intrinsics, level_rotation
from mjpatrol.vision.detector import Blob
from mjpatrol.vision.estimate import PatchEstimate

#: How far (×) beyond the pinhole bound f H / h (h the blob's height in pixels) a range
#: may lie and still be trusted: the bound's own slack (the blob's moment height, one
#: pixel of quantisation at the far end) is well inside a factor of 2.
RANGE_CONSISTENCY = 2.0


@dataclass(frozen=True)
class PatchGeometry:
    """The physical patch (m): width across the leader, height."""

    width: float = 0.09
    height: float = 0.07


@dataclass(frozen=True)
class MeasurementNoise:
    """One-sigma errors behind the reported uncertainties (docs/perception.md measures them)."""

    extent_std: float = 0.35  # px, blob height
    centroid_std: float = 0.25  # px
    pose_std: float = 0.004  # rad, head encoders and attitude estimate


def _tan_elevation(r: np.ndarray) -> float:
    return float(r[2] / math.hypot(r[0], r[1]))


def _edge_foot(
    c: np.ndarray, top: np.ndarray, bot: np.ndarray, height: float
) -> tuple[np.ndarray, float]:
    """Horizontal position (2,) of a vertical edge of known ``height`` seen along the level
    rays ``top`` and ``bot`` from ``c``, and its horizontal distance from ``c``."""
    span = _tan_elevation(top) - _tan_elevation(bot)
    d = height / span if span > 1e-9 else 1e3
    mid = top / math.hypot(top[0], top[1]) + bot / math.hypot(bot[0], bot[1])
    return c[:2] + d * mid[:2] / np.linalg.norm(mid[:2]), d


def _relative_heading(side: np.ndarray, sight: np.ndarray, width: float) -> float | None:
    """Leader heading minus follower heading (rad) from the patch's side-to-side vector, or
    None when the patch is nearly face-on to the line of sight (|β| < ~17°).

    In line-of-sight coordinates the side vector is (lateral l, depth a): l = W cos β is
    measured as precisely as bearings, a = W sin β only as precisely as ranges. So |a| is
    taken from the foreshortening, sqrt(W² - l²), with the sign of the measured depth
    difference. Nearer face-on the foreshortening is flat in β and a 9 cm depth difference
    is below the range noise of a 208×160 frame, so no heading is claimed there.
    """
    u = sight / np.linalg.norm(sight)
    n = np.array([-u[1], u[0]])
    lat, dep = float(side @ n), float(side @ u)
    fore2 = width**2 - lat**2
    if fore2 <= (0.3 * width) ** 2:
        return None
    dep = math.copysign(math.sqrt(fore2), dep)
    beta = math.atan2(-dep, lat)  # across axis vs the sight normal n (n rotated +90° is -u)
    heading = math.atan2(n[1], n[0]) + beta - 0.5 * math.pi
    return (heading + math.pi) % (2 * math.pi) - math.pi


def estimate_patch(
    blob: Blob,
    t: float,
    intr: Intrinsics,
    cam_rot: np.ndarray,
    cam_pos: np.ndarray,
    roll: float = 0.0,
    pitch: float = 0.0,
    patch: PatchGeometry = PatchGeometry(),
    noise: MeasurementNoise = MeasurementNoise(),
) -> PatchEstimate:
    """Range and bearing of the patch centre in the follower's (levelled) body frame, and the
    leader's heading relative to the follower's (``rel_heading``).

    ``cam_rot``, ``cam_pos``: camera frame -> torso frame (:meth:`HeadKinematics.camera_pose`
    of the measured head angles). ``roll``, ``pitch``: the follower's attitude estimate.
    Each vertical side of the patch (corners TL-BL and TR-BR) gives its own distance and
    foot point; the centre is their midpoint, the side-to-side vector its orientation.
    """
    lev = level_rotation(roll, pitch)
    rot = lev @ np.asarray(cam_rot)
    c = lev @ np.asarray(cam_pos)
    xs, ys = zip(*blob.corners)
    rays = intr.ray(np.array(xs), np.array(ys))  # the four corners' rays in one call
    tl, tr, br, bl = (rot @ r for r in rays)
    p_left, _ = _edge_foot(c, tl, bl, patch.height)
    p_right, _ = _edge_foot(c, tr, br, patch.height)
    p = 0.5 * (p_left + p_right)
    rng = math.hypot(p[0], p[1])
    bearing = math.atan2(p[1], p[0])
    rel_heading = _relative_heading(p_left - p_right, p - c[:2], patch.width)
    range_std = rng * noise.extent_std / max(blob.height, 1.0)
    bearing_std = math.hypot(noise.centroid_std / intr.f, noise.pose_std)
    # A patch of height H at horizontal distance d spans at most about f H / d pixels
    # (less when seen from above), so a blob h pixels high is nearer than f H / h. A
    # range far beyond that (RANGE_CONSISTENCY times) comes from levelled rays that do
    # not span the patch's height (an attitude estimate far off: a robot on its side),
    # and cannot be trusted.
    consistent = rng <= RANGE_CONSISTENCY * intr.f * patch.height / max(blob.height, 1.0)
    valid = not blob.cut and consistent
    if not valid:
        centre = rot @ intr.ray(blob.x, blob.y)
        bearing = math.atan2(c[1] + rng * centre[1], c[0] + rng * centre[0])
        range_std = max(range_std, 0.5 * rng)
    return PatchEstimate(
        t, rng, bearing, range_std, bearing_std, valid, rel_heading if valid else None
    )


def relative_heading_magnitude(
    blob: Blob, intr: Intrinsics, slant_distance: float, patch: PatchGeometry = PatchGeometry()
) -> float:
    """|angle| (rad) between the line of sight and the patch normal, from foreshortening:
    the apparent width is W cos β / distance (small patch), so β = acos(w d / (f W))."""
    c = blob.width * slant_distance / (intr.f * patch.width)
    return math.acos(min(1.0, max(0.0, c)))
