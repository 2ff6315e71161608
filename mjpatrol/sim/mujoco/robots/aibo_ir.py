"""IR obstacle sensing in the MuJoCo scene: tagged obstacles and detection events.

Obstacles are geoms named ``obstacle_<id>`` in geom group :data:`OBSTACLE_GROUP`
(:func:`add_obstacle`). Each read, a robot gets only its (noisy, floor-rejected) ranges
(:meth:`AiboHandles.ir`); for judging, :class:`IrMonitor` casts the same ray with
``mujoco.mj_ray`` restricted to the obstacle group and names the obstacle when it is the
first thing the sensor's own ray hit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from mjpatrol.vision.ir import IrEvent

from .aibo import IR_SENSORS, AiboHandles

OBSTACLE_GROUP = 1
OBSTACLE_PREFIX = "obstacle_"


def add_obstacle(arena: mjcf.RootElement, name: str, pos: Sequence[float],
                 size: Sequence[float], rgba: Sequence[float] = (0.2, 0.6, 0.2, 1.0),
                 kind: str = "box") -> mjcf.Element:
    """A static obstacle (box half-sizes or cylinder (radius, half-height)) standing on the
    floor at ``pos`` (x, y), tagged for ground-truth judging."""
    half_h = size[2] if kind == "box" else size[1]
    return arena.worldbody.add("geom", name=OBSTACLE_PREFIX + name, type=kind,
                               size=list(size), pos=[pos[0], pos[1], half_h],
                               rgba=list(rgba), group=OBSTACLE_GROUP)


def obstacle_names(physics: mjcf.Physics) -> dict[int, str]:
    """Geom id -> obstacle id for every tagged obstacle in the compiled model."""
    m = physics.model.ptr
    out = {}
    for g in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        base = name.rsplit("/", 1)[-1]
        if base.startswith(OBSTACLE_PREFIX) and m.geom_group[g] == OBSTACLE_GROUP:
            out[g] = base[len(OBSTACLE_PREFIX):]
    return out


class IrMonitor:
    """Reads every robot's IR rangers and records :class:`IrEvent` for valid returns."""

    def __init__(self, physics: mjcf.Physics, robots: Sequence[AiboHandles],
                 rng: np.random.Generator | None = None) -> None:
        self.physics = physics
        self.robots = list(robots)
        self.rng = rng
        self.names = obstacle_names(physics)
        self._group = np.zeros(6, dtype=np.uint8)
        self._group[OBSTACLE_GROUP] = 1
        self._geomid = np.zeros(1, dtype=np.int32)
        self.events: list[IrEvent] = []

    def truth(self, h: AiboHandles, sensor: str) -> str | None:
        """The tagged obstacle the sensor's ray hits first, else None (judging only)."""
        m, d = self.physics.model.ptr, self.physics.data.ptr
        raw = float(d.sensordata[h.sensor_adr[sensor]])
        site = h.ir_site[sensor]
        vec = d.site_xmat[site].reshape(3, 3)[:, 2].copy()
        dist = mujoco.mj_ray(m, d, d.site_xpos[site].copy(), vec, self._group, 1,
                             h.head_body, self._geomid)
        if dist >= 0 and raw >= 0 and abs(dist - raw) < 1e-6:
            return self.names.get(int(self._geomid[0]))
        return None

    def read(self, t: float | None = None) -> list[IrEvent]:
        """One read of every sensor of every robot; returns (and keeps) the new events."""
        t = float(self.physics.data.time) if t is None else t
        new = []
        for h in self.robots:
            for sensor in IR_SENSORS:
                r = h.ir(self.physics, sensor, self.rng)
                if math.isfinite(r):
                    new.append(IrEvent(t, h.name, sensor, r, self.truth(h, sensor)))
        self.events.extend(new)
        return new
