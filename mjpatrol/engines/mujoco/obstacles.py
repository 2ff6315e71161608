"""Obstacles placed in a MuJoCo scene, tagged for judging: :func:`add_obstacle` is the one
way every scene places one (the courses of ``mjpatrol.formation.courses`` through
:func:`add_obstacles`, the formation scenes, the IR and vision trials and their pictures).

Each obstacle becomes one static world geom named ``obstacle_<id>`` (box or cylinder,
standing on the floor, ``height`` tall) in geom group :data:`OBSTACLE_GROUP`:

- group 1 is the obstacle group: the AIBO model uses 2 (visual) and 3 (collision), sites 4,
  floors and walls 0. Groups 0-2 are drawn by the default renderer options, so obstacles
  appear in videos and head-camera frames.
- An IR ray cast with ``mujoco.mj_ray(..., geomgroup=IR_GEOMGROUP, ...)`` sees floors,
  obstacles and other robots' collision bodies, not visual shells; the hit geom id is
  turned into an obstacle id by :func:`obstacle_ids` (ground truth, for judging only).
- Contact bits 1/1: they collide with the AIBO's collision geoms (default bits 1/1) and
  with the RV-400's chassis bit 2 as well (``contype=3``), so a follower that walks into an
  obstacle is stopped by it and the contact is counted (:func:`contact_pairs`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import mujoco
import numpy as np

from mjpatrol.formation.courses import OBSTACLE_RGBA, Obstacle, ObstacleCourse

OBSTACLE_GROUP = 1
OBSTACLE_PREFIX = "obstacle_"
#: mj_ray geomgroup mask for IR rangers: floor/walls (0), obstacles (1), collision (3).
IR_GEOMGROUP = np.array([1, 1, 0, 1, 0, 0], dtype=np.uint8)
#: Sliding friction of an obstacle's surface: a hard, smooth one (painted wood, plastic),
#: the same 0.35 as the AIBO's plastic shell (assets/aibo/aibo.xml, where the source is
#: given). A contact takes the larger of its two geoms' friction, so a shell or leg
#: sliding along an obstacle meets 0.35; MuJoCo's default of 1 (rubber on concrete) let a
#: head that touched a pole grip it and tip the walking robot over (issue 22).
OBSTACLE_FRICTION = (0.35, 0.02, 0.002)


def add_obstacle(
    root,
    oid: str,
    shape: str,
    x: float,
    y: float,
    size: Sequence[float],
    height: float,
    yaw: float = 0.0,
    rgba: Sequence[float] = OBSTACLE_RGBA,
):
    """One static obstacle standing on the floor of an mjcf ``root``, tagged for judging
    (named ``obstacle_<oid>``, geom group :data:`OBSTACLE_GROUP`); returns the geom.

    ``shape`` "box" (``size`` = half extents along its own x, y) or "cylinder"
    (``size`` = (radius,)); ``height`` m tall; ``yaw`` rad. Every obstacle of every scene
    (courses, formation scenes, IR and vision trials) is placed by this one function."""
    if shape not in ("box", "cylinder"):
        raise ValueError(f"obstacle shape {shape!r}: box or cylinder")
    half_h = height / 2.0
    size = (size[0], half_h) if shape == "cylinder" else (size[0], size[1], half_h)
    quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    return root.worldbody.add(
        "geom",
        name=f"{OBSTACLE_PREFIX}{oid}",
        type=shape,
        size=size,
        pos=(x, y, half_h),
        quat=quat,
        rgba=tuple(rgba),
        group=OBSTACLE_GROUP,
        contype=3,
        conaffinity=3,
        friction=OBSTACLE_FRICTION,
    )


def add_obstacles(
    root, obstacles: ObstacleCourse | Sequence[Obstacle], rgba: Sequence[float] = OBSTACLE_RGBA
) -> list:
    """Add one tagged static geom per obstacle to an mjcf ``root``; return the geoms."""
    obs = obstacles.obstacles if isinstance(obstacles, ObstacleCourse) else obstacles
    return [
        add_obstacle(root, ob.id, ob.shape, ob.x, ob.y, ob.size, ob.height, ob.yaw, rgba)
        for ob in obs
    ]


def obstacle_ids(model) -> dict[int, str]:
    """Geom id -> obstacle id for every tagged obstacle geom of a compiled model."""
    out = {}
    for g in range(model.ngeom):
        # the last scope of the name: an attached arena adds "<prefix>/" in front
        name = (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").split("/")[-1]
        if name.startswith(OBSTACLE_PREFIX) and model.geom_group[g] == OBSTACLE_GROUP:
            out[g] = name[len(OBSTACLE_PREFIX) :]
    return out


def robot_geoms(model, robots: Iterable[str]) -> dict[int, str]:
    """Geom id -> robot name for every geom under a robot's attachment (its root body's
    name starts with ``<robot>/``, dm_control's attach prefix)."""
    robots = list(robots)
    out = {}
    for g in range(model.ngeom):
        root = int(model.body_rootid[model.geom_bodyid[g]])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, root) or ""
        for r in robots:
            if name.startswith(f"{r}/"):
                out[g] = r
                break
    return out


def contact_pairs(
    data, obstacle_of: Mapping[int, str], robot_of: Mapping[int, str]
) -> set[tuple[str, str]]:
    """(robot, obstacle) pairs in contact in ``data`` now (active contacts only)."""
    n = int(data.ncon)
    if n == 0:
        return set()
    pairs = np.asarray(data.contact.geom[:n], dtype=int)
    out = set()
    for a, b in pairs:
        if a in obstacle_of and b in robot_of:
            out.add((robot_of[b], obstacle_of[a]))
        elif b in obstacle_of and a in robot_of:
            out.add((robot_of[a], obstacle_of[b]))
    return out


def ray_obstacle(
    model,
    data,
    origin: Sequence[float],
    direction: Sequence[float],
    exclude_body: int = -1,
    max_range: float = math.inf,
    obstacle_of: Mapping[int, str] | None = None,
) -> tuple[float, str | None]:
    """Ground truth of one IR ray: distance to the first geom in :data:`IR_GEOMGROUP` and
    the obstacle id when that geom is an obstacle (``(inf, None)`` for no hit in range).
    ``exclude_body`` is the ray's own body (mj_ray's bodyexclude); pass ``obstacle_of``
    (:func:`obstacle_ids`) when casting many rays."""
    geomid = np.array([-1], dtype=np.int32)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    dist = mujoco.mj_ray(
        model, data, np.asarray(origin, dtype=float), d, IR_GEOMGROUP, 1, int(exclude_body), geomid
    )
    if dist < 0 or dist > max_range:
        return math.inf, None
    obstacle_of = obstacle_ids(model) if obstacle_of is None else obstacle_of
    return float(dist), obstacle_of.get(int(geomid[0]))
