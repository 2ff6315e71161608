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
from mjpatrol.locomotion.gait import GaitParams, TrotController, trot_joint_targets
from mjpatrol.locomotion.head import HeadController
from mjpatrol.locomotion.odometry import Odometry, update_all

from .aibo import AiboHandles

MODES = ("physics", "assisted")


@dataclass(frozen=True)
class LocomotionConfig:
    """How a quadruped is driven. ``mode`` is "physics" (default) or "assisted"."""

    mode: str = "physics"
    # s, gait update: every 5 physics steps of 2 ms, ten ticks per 10 Hz camera frame
    # (the ERS-7 sent joint frames every 8 ms); docs/quadruped.md measures 4 to 20 ms
    control_dt: float = 0.010
    odometry_source: str = "kinematic"
    noise_level: float = 0.0  # percent, Chapter 9.3.2 motion noise on odometry
    speed_feedback: bool = True  # correct forward speed from odometry
    # (speed, true / kinematic distance), measured by `mjpatrol bench quadruped --calibrate`
    # (re-measured at the 10 ms control tick; at 4 ms it read 1.084 ... 1.123)
    odometry_slip: tuple[tuple[float, float], ...] = (
        (0.0, 1.073), (0.05, 1.073), (0.1, 1.126), (0.15, 1.157), (0.2, 1.152), (0.25, 1.145),
        (0.3, 1.14))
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
        # Gyro white noise as an angle random walk (rad/√s): the rate averaged over a tick
        # of dt s has std arw/√dt, so the heading's random walk does not depend on the
        # control rate (0.005 rad/s per 4 ms sample before, the imu_gyro sensor's noise).
        self.gyro_arw = 0.005 * math.sqrt(0.004)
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
        """One control tick of this robot alone (:class:`Team` ticks several at once)."""
        Team(self.physics, [self]).tick()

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


class Team:
    """Drivers of one physics ticked together: sensors read and targets written with one
    fancy index each, the trot's leg layer and the leg odometry vectorized over robots.

    Per tick and robot only the scalar feedback loops (heading, speed, attitude, head)
    run in Python (``mjpatrol bench quadruped`` prints the real-time factor).
    """

    def __init__(self, physics, drivers: Sequence[AiboDriver]) -> None:
        self.physics = physics
        self.drivers = list(drivers)
        hs = [drv.h for drv in self.drivers]
        quat = np.array([h.sensor_adr["imu_quat"] for h in hs])
        gyro = np.array([h.sensor_adr["imu_gyro"] for h in hs])
        self._quat = quat[:, None] + np.arange(4)
        self._gyro_z = gyro + 2
        self._leg_q = np.concatenate([h.leg_qpos for h in hs])
        self._leg_ctrl = np.concatenate([h.leg_ctrl for h in hs])
        self._head_ctrl = np.concatenate([h.head_ctrl for h in hs])
        # robots with the same gait parameters share one vectorized leg pass
        groups: dict[GaitParams, list[int]] = {}
        for i, drv in enumerate(self.drivers):
            groups.setdefault(drv.gait.params, []).append(i)
        self._groups = [(idx, [self.drivers[i].gait for i in idx]) for idx in groups.values()]
        self._odos = [drv.odometry for drv in self.drivers]
        self._assisted = [drv for drv in self.drivers if drv.config.mode == "assisted"]
        self._gyro_sum = np.zeros(len(self.drivers))
        self._gyro_steps = 0

    def step_physics(self, nsub: int) -> None:
        """``nsub`` physics steps, summing the gyros' z rates for the next tick."""
        m, d = self.physics.model.ptr, self.physics.data.ptr
        idx, acc = self._gyro_z, self._gyro_sum
        for _ in range(nsub):
            mujoco.mj_step(m, d)
            acc += d.sensordata[idx]
        self._gyro_steps += nsub

    def tick(self) -> None:
        """Read the IMUs and encoders, step gaits, odometry and heads, write the targets."""
        d = self.physics.data.ptr
        n = len(self.drivers)
        quats = d.sensordata[self._quat].tolist()
        # the gyro's z rate averaged over the physics steps since the last tick (a
        # rate-integrating gyro): sampling it once per 8 ms tick aliased the footfall
        # spikes into a heading bias of ~3° per 20 s, phase-locked to the gait
        if self._gyro_steps:
            gyro_z = (self._gyro_sum / self._gyro_steps).tolist()
        else:
            gyro_z = d.sensordata[self._gyro_z].tolist()
        self._gyro_sum[:] = 0.0
        self._gyro_steps = 0
        yaws, tilts, rates = [], [], []
        for drv, (w, x, y, z), gz in zip(self.drivers, quats, gyro_z, strict=True):
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
            pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
            dt = drv.config.control_dt
            v_odo = drv.odometry.forward_speed if drv._speed_feedback else float("nan")
            drv.gait.plan(dt, yaw, v_odo, roll, pitch)
            yaws.append(yaw)
            tilts.append((roll, pitch))
            rates.append(gz + drv._rng.normal(0.0, drv.gyro_arw / math.sqrt(dt)))
        q = np.empty((n, 4, 3))
        for idx, gaits in self._groups:
            q[idx] = trot_joint_targets(gaits)
        d.ctrl[self._leg_ctrl] = q.reshape(-1)
        legs = d.qpos[self._leg_q].reshape(n, 4, 3)
        dt = self.drivers[0].config.control_dt
        update_all(self._odos, dt, legs, [drv.gait.state.planted for drv in self.drivers],
                   [drv.gait.state.twist for drv in self.drivers], rates, tilts)
        d.ctrl[self._head_ctrl] = [v for drv, yaw in zip(self.drivers, yaws, strict=True)
                                   for v in drv.head.step(dt, yaw)]
        for drv in self._assisted:
            drv._assist(yaws[self.drivers.index(drv)])


def run(physics, drivers: Sequence[AiboDriver] | Team, seconds: float,
        on_tick: Callable[[float], None] | None = None) -> None:
    """Advance ``physics`` by ``seconds``, ticking every driver at its control rate.

    ``drivers``: the robots (or a prebuilt :class:`Team` of them, reused across calls).
    ``on_tick(t)`` is called after each control tick (logging, cameras, new commands).
    """
    team = drivers if isinstance(drivers, Team) else None
    if team is None:
        if not drivers:
            raise UserError("no robots to run", "attach at least one Aibo and make its driver")
        team = Team(physics, drivers)
    m, d = physics.model.ptr, physics.data.ptr
    cdt = team.drivers[0].config.control_dt
    if any(drv.config.control_dt != cdt for drv in team.drivers):
        raise UserError("robots with different control rates in one run",
                        "give every robot the same LocomotionConfig.control_dt")
    nsub = max(1, round(cdt / m.opt.timestep))
    ticks = int(round(seconds / cdt))
    if seconds > 0:
        ticks = max(ticks, 1)  # never a silent no-op (callers loop on physics time)
    for _ in range(ticks):
        team.tick()
        team.step_physics(nsub)
        if not np.isfinite(d.qacc).all():
            from mjpatrol.errors import SimulationError

            raise SimulationError(f"physics diverged at t={d.time:.3f} s")
        if on_tick is not None:
            on_tick(d.time)
