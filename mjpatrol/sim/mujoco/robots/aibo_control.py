"""Drive AIBO entities in a physics: gait (or the assisted fallback), odometry, head.

``mode="physics"`` (the default) only sets joint targets: the legs carry and push the
body through contacts. ``mode="assisted"`` is the LESS realistic fallback: the legs
animate the same gait but a planar servo (forces on the torso through
``xfrc_applied``) makes the body follow the commanded twist and stay upright, so speed
and heading are exact whatever the feet do. Use it only where walking physics is not
the subject; it is never chosen silently (docs/quadruped.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjpatrol.errors import UserError
from mjpatrol.locomotion.gait import GaitParams, TrotController
from mjpatrol.locomotion.head import HeadController
from mjpatrol.locomotion.odometry import Odometry

from .aibo import AiboHandles

MODES = ("physics", "assisted")


@dataclass(frozen=True)
class LocomotionConfig:
    """How a quadruped is driven. ``mode`` is "physics" (default) or "assisted"."""

    mode: str = "physics"
    control_dt: float = 0.004  # s, gait update (every 2 physics steps of 2 ms)
    odometry_source: str = "kinematic"
    noise_level: float = 0.0  # percent, Chapter 9.3.2 motion noise on odometry
    speed_feedback: bool = True  # correct forward speed from odometry
    # (speed, true / kinematic distance), measured by `mjpatrol bench quadruped --calibrate`
    odometry_slip: tuple[tuple[float, float], ...] = (
        (0.0, 1.084), (0.05, 1.084), (0.1, 1.122), (0.15, 1.138), (0.2, 1.134), (0.25, 1.126),
        (0.3, 1.123))
    gait: GaitParams = field(default_factory=GaitParams)
    assist_gain: float = 40.0  # 1/s, assisted servo velocity gain
    assist_upright: float = 2.0  # N·m/rad, assisted roll/pitch stiffness

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise UserError(f"unknown locomotion mode {self.mode!r}",
                            f"use one of {', '.join(MODES)} (physics is the realistic default)")


class AiboDriver:
    """One robot's controllers, bound to its handles in a compiled physics."""

    def __init__(self, physics, handles: AiboHandles, config: LocomotionConfig | None = None,
                 seed: int = 0) -> None:
        self.physics = physics
        self.h = handles
        self.config = config or LocomotionConfig()
        # assisted: the servo moves the body; the (calibrated) legs only animate, so no
        # speed loop that would fight the servo
        self._speed_feedback = self.config.speed_feedback and self.config.mode == "physics"
        self.gait = TrotController(self.config.gait)
        self.head = HeadController()
        x, y, yaw = handles.pose2d(physics)
        self.odometry = Odometry(x, y, yaw, source=self.config.odometry_source,
                                 noise_level=self.config.noise_level,
                                 rng=np.random.default_rng(seed),
                                 slip=self.config.odometry_slip)
        self._rng = np.random.default_rng(seed + 1_000_003)
        m = physics.model.ptr
        self._mass = float(m.body_subtreemass[handles.torso_body])
        self._izz = 0.012  # kg m², torso + legs about z (assisted yaw servo scale)

    # --- commands ------------------------------------------------------------------
    def command(self, vx: float, wz: float = 0.0) -> None:
        self.gait.command(vx, wz)
        self.odometry.new_segment()

    def turn_by(self, angle: float) -> None:
        self.gait.turn_by(angle, self.h.imu_yaw(self.physics))
        self.odometry.new_segment()

    # --- one control tick ----------------------------------------------------------
    def control(self) -> None:
        ph, h, dt = self.physics, self.h, self.config.control_dt
        yaw, roll, pitch = h.imu_attitude(ph)
        v_odo = self.odometry.forward_speed if self._speed_feedback else float("nan")
        q = self.gait.step(dt, yaw, v_odo, roll, pitch)
        h.set_leg_targets(ph, q)
        gyro_z = float(h.imu_gyro(ph, self._rng)[2])
        self.odometry.update(dt, h.leg_angles(ph), self.gait.state.planted,
                             self.gait.state.twist, yaw_rate=gyro_z, tilt=(roll, pitch))
        h.set_head_targets(ph, self.head.step(dt, yaw))
        if self.config.mode == "assisted":
            self._assist(yaw)

    def _assist(self, yaw: float) -> None:
        d = self.physics.data.ptr
        vx, wz = self.gait.state.desired
        v = self.h.velocity_world(self.physics)
        w = d.qvel[self.h.root_dof + 3:self.h.root_dof + 6]
        want = np.array([vx * math.cos(yaw), vx * math.sin(yaw)])
        k = self.config.assist_gain
        f = np.zeros(6)
        f[:2] = self._mass * k * (want - v[:2])
        # upright: torque against roll/pitch from the torso's z axis, plus yaw-rate servo
        zaxis = d.xmat[self.h.torso_body].reshape(3, 3)[:, 2]
        f[3:5] = self.config.assist_upright * np.array([zaxis[1], -zaxis[0]]) - 0.05 * w[:2]
        f[5] = self._izz * k * (wz - w[2])
        d.xfrc_applied[self.h.torso_body] = f


def run(physics, drivers: Sequence[AiboDriver], seconds: float,
        on_tick: Callable[[float], None] | None = None) -> None:
    """Advance ``physics`` by ``seconds``, ticking every driver at its control rate.

    ``on_tick(t)`` is called after each control tick (logging, cameras, new commands).
    """
    if not drivers:
        raise UserError("no robots to run", "attach at least one Aibo and make its driver")
    m, d = physics.model.ptr, physics.data.ptr
    cdt = drivers[0].config.control_dt
    nsub = max(1, round(cdt / m.opt.timestep))
    ticks = int(round(seconds / cdt))
    if seconds > 0:
        ticks = max(ticks, 1)  # never a silent no-op (callers loop on physics time)
    for _ in range(ticks):
        for drv in drivers:
            drv.control()
        mujoco.mj_step(m, d, nstep=nsub)
        if not np.isfinite(d.qacc).all():
            from mjpatrol.errors import SimulationError

            raise SimulationError(f"physics diverged at t={d.time:.3f} s")
        if on_tick is not None:
            on_tick(d.time)
