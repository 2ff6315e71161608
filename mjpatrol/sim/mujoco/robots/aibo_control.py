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
from mjpatrol.locomotion.noise import DEFAULT_CORRELATION_TIME, MotionNoise
from mjpatrol.locomotion.odometry import Odometry

from .aibo import AiboHandles

MODES = ("physics", "assisted")


@dataclass(frozen=True)
class LocomotionConfig:
    """How a quadruped is driven. ``mode`` is "physics" (default) or "assisted"."""

    mode: str = "physics"
    control_dt: float = 0.004  # s, gait update (every 2 physics steps of 2 ms)
    odometry_source: str = "kinematic"
    noise_level: float = 0.0  # percent, Chapter 9.3.2 executed-motion noise (MotionNoise)
    noise_correlation_time: float = DEFAULT_CORRELATION_TIME  # s, its time grid
    # Yaw-rate sensor the heading estimate integrates: per-robot constant bias (drawn from
    # the seed with this std) plus white noise per read. The ERS-7 had none; docs say why.
    gyro_bias_std: float = 0.002  # rad/s (0.11°/s: ~2° of heading drift in 20 s)
    gyro_noise: float = 0.005  # rad/s per read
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


HEAD_LEAD_FRACTION = 0.7  # of (kv + damping)/kp: 1.0 overshot 7% on 0.1 rad steps (4 ms ZOH)


def head_feedforward(physics, handles: AiboHandles) -> dict[str, np.ndarray]:
    """Head servo feed-forward gains from the compiled model (the robot's servo spec).

    A position servo gives torque kp (u - q) - kv q̇ - b q̇; with u = r + lead ṙ + ff r̈ and
    lead = (kv + b)/kp, ff = I/kp it tracks r exactly (I: the joint's inertia at home).
    """
    m, d = physics.model.ptr, physics.data.ptr
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_forward(m, d)  # derived quantities only (the mass matrix); state untouched
    mujoco.mj_fullM(m, d, full)
    lead, ff = np.zeros(3), np.zeros(3)
    for i, a in enumerate(handles.head_ctrl):
        kp, kv = m.actuator_gainprm[a, 0], -m.actuator_biasprm[a, 2]
        dof = int(m.jnt_dofadr[m.actuator_trnid[a, 0]])
        lead[i] = HEAD_LEAD_FRACTION * (kv + m.dof_damping[dof]) / kp
        ff[i] = full[dof, dof] / kp
    return {"lead": lead, "accel_ff": ff}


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
        self.head = HeadController(**head_feedforward(physics, handles))
        self.head.reset(handles.head_angles(physics))
        # the start pose is given to the robot (where it was put), then it is on its own
        x, y, yaw = handles.pose2d(physics)
        cfg = self.config
        self.noise = MotionNoise(cfg.noise_level, np.random.default_rng(seed),
                                 cfg.noise_correlation_time)
        self.odometry = Odometry(x, y, yaw, source=cfg.odometry_source, noise=self.noise,
                                 slip=cfg.odometry_slip)
        self._rng = np.random.default_rng(seed + 1_000_003)
        self.gyro_bias = float(self._rng.normal(0.0, cfg.gyro_bias_std))
        m = physics.model.ptr
        self._mass = float(m.body_subtreemass[handles.torso_body])
        self._izz = 0.012  # kg m², torso + legs about z (assisted yaw servo scale)

    # --- commands ------------------------------------------------------------------
    def command(self, vx: float, wz: float = 0.0) -> None:
        """Walk at ``vx`` m/s turning at ``wz`` rad/s; streaming it at any rate is the same."""
        self.gait.command(vx, wz)

    def turn_by(self, angle: float) -> None:
        """Turn in place by ``angle`` (rad) as the robot's own heading estimate measures it."""
        self.gait.turn_by(angle, self.odometry.yaw)

    @property
    def yaw_estimate(self) -> float:
        return self.odometry.yaw

    # --- one control tick ----------------------------------------------------------
    def control(self) -> None:
        ph, h, dt = self.physics, self.h, self.config.control_dt
        t = float(ph.data.time)
        yaw = self.odometry.yaw  # own estimate: gyro (bias, noise) / motion-noise factor
        _, roll, pitch = h.imu_attitude(ph)
        v_odo = self.odometry.forward_speed if self._speed_feedback else float("nan")
        scale = self.noise.factors(t)
        q = self.gait.step(dt, yaw, v_odo, roll, pitch, scale=scale)
        h.set_leg_targets(ph, q)
        gyro_z = float(h.imu_gyro(ph, self._rng, self.config.gyro_noise)[2]) + self.gyro_bias
        self.odometry.update(dt, h.leg_angles(ph), self.gait.state.planted,
                             self.gait.state.twist, yaw_rate=gyro_z, tilt=(roll, pitch), t=t)
        h.set_head_targets(ph, self.head.step(dt, self.odometry.yaw))
        if self.config.mode == "assisted":
            self._assist(self._true_yaw())

    def _true_yaw(self) -> float:
        # the assisted servo is a force from the world (not the robot's control): it may
        # use the world's state
        return self.h.pose2d(self.physics)[2]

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
    """Advance ``physics`` by ``seconds``, ticking every driver at its own control rate.

    Each driver's ``control_dt`` must be a whole number of physics steps; the loop steps
    physics in chunks of the greatest common divisor and ticks a driver whenever its
    period has elapsed (so a 4 ms and a 10 ms driver each run at their own rate).
    ``on_tick(t)`` is called after each chunk (logging, cameras, new commands).
    """
    if not drivers:
        raise UserError("no robots to run", "attach at least one Aibo and make its driver")
    m, d = physics.model.ptr, physics.data.ptr
    nsubs = []
    for drv in drivers:
        n = drv.config.control_dt / m.opt.timestep
        if round(n) < 1 or abs(n - round(n)) > 1e-6:
            raise UserError(f"control_dt {drv.config.control_dt} s is not a whole number of "
                            f"{m.opt.timestep} s physics steps",
                            "choose control_dt as a multiple of the model timestep")
        nsubs.append(int(round(n)))
    chunk = math.gcd(*nsubs)
    chunks = int(round(seconds / (chunk * m.opt.timestep)))
    if seconds > 0:
        chunks = max(chunks, 1)  # never a silent no-op (callers loop on physics time)
    for _ in range(chunks):
        k = int(round(d.time / (chunk * m.opt.timestep)))  # chunk index on the world clock
        for drv, n in zip(drivers, nsubs, strict=True):
            if (k * chunk) % n == 0:
                drv.control()
        mujoco.mj_step(m, d, nstep=chunk)
        if not np.isfinite(d.qacc).all():
            from mjpatrol.errors import SimulationError

            raise SimulationError(f"physics diverged at t={d.time:.3f} s")
        if on_tick is not None:
            on_tick(d.time)
