"""Visual separation-bearing (l-ψ) control (Desai, Ostrowski & Kumar, ICRA 1998 and IEEE
T-RA 17(6), 2001), in the non-singular offset-point form; derivation, closed-loop error
dynamics and the choices made here: docs/formations.md, "Visual l-ψ control".

Notation. Anchor (leader) pose (x_L, y_L, θ_L), follower (x_F, y_F, θ_F),
γ = θ_L − θ_F. The follower controls its *offset point* P = (x_F, y_F) + d (cos θ_F,
sin θ_F), d > 0 ahead of its centre. In the anchor's frame P is r = l (cos ψ, sin ψ). With
J = [[0, -1], [1, 0]] and R(·) the rotation matrix,

    ṙ = −ω_L J r − (v_L, 0) + R(−γ) (v_F, d ω_F).

Asking l̇ = k₁(l_d − l), ψ̇ = k₂(ψ_d − ψ), i.e. ṙ_des = R(ψ) (l̇, l ψ̇), gives

    (v_F, d ω_F) = R(γ) (ṙ_des + ω_L J r + (v_L, 0)),

always solvable because the input matrix R(−γ) diag(1, d) has determinant d ≠ 0 (the
point-on-axle form, d = 0, is singular). Exactly then l − l_d and ψ − ψ_d decay as
e^{−k₁t} and e^{−k₂t}; :func:`error_decay_rate` gives the rate with the engine's control
period and velocity lag.

The follower measures only the patch: range and bearing (PatchEstimate) from its centre.
It does not measure the leader's velocity or heading: they are estimated from the patch's
track in the follower's own odometry frame (least-squares velocity over a window; the
heading is the velocity's direction while the leader walks, or ``rel_heading`` when vision
supplies it). ``feedforward="none"`` treats them as a disturbance instead.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from math import hypot

import cython

if cython.compiled:  # libm itself, as math's own (the same numbers for finite input)
    from cython.cimports.libc.math import atan2, cos, sin
else:
    from math import atan2, cos, sin

import numpy as np

from ..vision.estimate import PatchEstimate
from .geometry import to_frame, wrap
from .interface import DEFAULT_LIMITS, Command, Limits, Observation
from .shape import PATCH_X, Slot

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def lpsi_law(rx: float, ry: float, gamma: float, v_l: float, w_l: float, l_d: float,
             psi_d: float, k1: float, k2: float, d: float) -> tuple[float, float]:
    """Desai's l-ψ law: body command (v_F, ω_F) for offset point r = (rx, ry) in the
    anchor's frame, relative heading γ = θ_L − θ_F and anchor twist (v_L, ω_L)."""
    l = math.hypot(rx, ry)
    psi = math.atan2(ry, rx)
    ldot = k1 * (l_d - l)
    lpsidot = l * k2 * wrap(psi_d - psi)
    c, s = math.cos(psi), math.sin(psi)
    bx = c * ldot - s * lpsidot - w_l * ry + v_l
    by = s * ldot + c * lpsidot + w_l * rx
    cg, sg = math.cos(gamma), math.sin(gamma)
    return cg * bx - sg * by, (sg * bx + cg * by) / d


def error_decay_rate(k: float, dt: float, tau: float = 0.0) -> float:
    """Predicted decay rate (1/s) of an l or ψ error under the l-ψ law with gain ``k``,
    the command held for the control period ``dt`` and a first-order velocity lag ``tau``.

    Linearized, decoupled error e with ė = u, τ u̇ = c − u, c = −k e(t_n) held over
    [t_n, t_n + dt): the exact zero-order-hold discretization of (e, u) has the
    transition matrix Φ − Γ k [1 0]; the rate is −ln(ρ)/dt for its spectral radius ρ.
    With dt → 0 and τ = 0 this is k (docs/formations.md).
    """
    if tau <= 0.0:
        return -math.log(abs(1.0 - k * dt)) / dt
    a = math.exp(-dt / tau)
    # e_{n+1} = e_n + τ(1−a) u_n + (dt − τ(1−a)) c_n ; u_{n+1} = a u_n + (1−a) c_n
    m = np.array([[1.0 - k * (dt - tau * (1 - a)), tau * (1 - a)],
                  [-k * (1 - a), a]])
    rho = float(np.max(np.abs(np.linalg.eigvals(m))))
    return -math.log(rho) / dt


class _Track:
    """Least-squares velocity of a point over a sliding time window (running sums).

    The sums over the window's samples (u = t − t0) are fields: n, Σu (st), Σu² (stt),
    Σx (sx), Σux (stx), Σy (sy), Σuy (sty); t0 is the first sample's time since the last
    :meth:`clear` (meaningful while n > 0). Compiled (lpsi.pxd, mjpatrol/_speedups.py)
    they are C numbers and :meth:`add` is a C call."""

    __slots__ = ("window", "limit", "q", "t0", "n", "st", "stt", "sx", "stx", "sy", "sty")

    def __init__(self, window: float) -> None:
        self.window = window
        self.limit = window + 1e-9
        self.q: deque = deque()
        self.clear()

    def clear(self) -> None:
        self.q.clear()
        self.n = 0
        self.t0 = self.st = self.stt = self.sx = self.stx = self.sy = self.sty = 0.0

    def add(self, t: float, x: float, y: float) -> None:
        if not self.n:  # the first sample since clear(): every later one keeps n >= 1
            self.t0 = t
        u = t - self.t0
        q = self.q
        q.append((u, x, y))
        n, st, stt, sx, stx, sy, sty = (self.n + 1, self.st + u, self.stt + u * u,
                                        self.sx + x, self.stx + u * x, self.sy + y,
                                        self.sty + u * y)
        limit = self.limit
        while q and u - q[0][0] > limit:
            v, ox, oy = q.popleft()
            n -= 1
            st -= v
            stt -= v * v
            sx -= ox
            stx -= v * ox
            sy -= oy
            sty -= v * oy
        self.n, self.st, self.stt, self.sx, self.stx, self.sy, self.sty = (
            n, st, stt, sx, stx, sy, sty)

    def velocity(self, min_span: float) -> tuple[float, float] | None:
        n, st = self.n, self.st
        if n < 2 or self.q[-1][0] - self.q[0][0] < min_span:
            return None
        den = self.stt - st * st / n
        if den <= 1e-12:
            return None
        return (self.stx - st * self.sx / n) / den, (self.sty - st * self.sy / n) / den

    def fitted(self, t: float, vel: tuple[float, float]) -> tuple[float, float]:
        """The least-squares line (velocity ``vel`` from :meth:`velocity`) at time t."""
        n = self.n
        u = t - self.t0 - self.st / n
        return self.sx / n + vel[0] * u, self.sy / n + vel[1] * u

    @property
    def last(self) -> tuple[float, float, float]:
        u, x, y = self.q[-1]
        return u + self.t0, x, y


@dataclass(frozen=True)
class VisualParams:
    """Gains and estimator settings of the visual controller (docs/formations.md).

    k1, k2 (1/s): l and ψ error rates; d (m): offset point ahead of the centre;
    window (s): least-squares span of the leader-velocity estimate; min_span (s): the
    shortest span that gives an estimate; heading_speed (m/s): below it the velocity's
    direction says nothing about the leader's heading, which is then held; heading_tau (s):
    time constant of the first-order filter on that direction; heading_span (s): the track
    span a heading measurement needs; hint_tau (s): filter time constant of a heading hint
    (communication's, in a combined follower) used while vision has none; hold (s): how
    long a lost patch is predicted from the track before the controller gives up;
    feedforward: "estimate" or "none" (the leader's motion as a disturbance).
    """

    k1: float = 0.8
    k2: float = 0.8
    d: float = 0.10
    window: float = 1.0
    min_span: float = 0.5
    heading_speed: float = 0.04
    heading_tau: float = 1.0
    heading_span: float = 0.9
    hint_tau: float = 0.3
    hold: float = 0.5
    feedforward: str = "estimate"
    patch_x: float = PATCH_X

    def __post_init__(self) -> None:
        if self.feedforward not in ("estimate", "none"):
            raise ValueError(f"feedforward must be 'estimate' or 'none', got "
                             f"{self.feedforward!r}")
        if not (self.d > 0 and self.k1 > 0 and self.k2 > 0):
            raise ValueError("l-ψ control needs d > 0 and gains k1, k2 > 0")


class VisualController:
    """Closed-loop l-ψ control on the colour-patch estimates of one follower.

    :meth:`step` returns the command, or None when the patch has been out of sight for
    longer than ``hold`` (the caller decides what a lost patch means: the pure visual
    follower stops and scans, a combined one falls back on communication).
    After a step with a patch, :attr:`rel_pose` is the follower's pose in the anchor's
    frame as vision estimates it and :attr:`error_estimate` its distance from the slot.
    """

    def __init__(self, slot: Slot, params: VisualParams = VisualParams(),
                 limits: Limits = DEFAULT_LIMITS) -> None:
        self.slot, self.p, self.limits = slot, params, limits
        self.track = _Track(params.window)
        self.heads = _Track(params.window)  # (t, unwrapped leader heading, 0)
        self.theta_l: float | None = None  # leader heading in own odometry frame
        self._unwrapped = 0.0
        self._t_heading: float | None = None
        self.w_l = 0.0
        self.v_l = 0.0
        self.rel_pose: tuple[float, float, float] | None = None
        self.error_estimate = math.inf
        self.frames = 0  # frames with the patch since the last reset
        self.heading_updates = 0  # heading measurements since the last reset
        self.hint: float | None = None  # anchor heading (own odometry frame) from elsewhere
        rx, ry = slot.x + params.d, slot.y
        self.l_d, self.psi_d = math.hypot(rx, ry), math.atan2(ry, rx)
        # what step reads every frame, in one tuple (params, limits and slot are fixed)
        self._consts = (params.min_span, params.hold, params.heading_speed,
                        params.heading_span, params.heading_tau, params.hint_tau,
                        params.patch_x, params.d, params.k1, params.k2,
                        params.feedforward == "estimate", limits.v_min, limits.v_max,
                        limits.w_max, slot.x, slot.y, self.l_d, self.psi_d)

    @property
    def expected_bearing(self) -> float:
        """Bearing of the anchor's patch from the ideal slot (headings equal): where to
        look first, before anything was seen."""
        return math.atan2(-self.slot.y, self.p.patch_x - self.slot.x)

    def reset(self) -> None:
        """Forget the track (after an open-loop period: the old positions are stale)."""
        self.track.clear()
        self.heads.clear()
        self.frames = 0
        self.heading_updates = 0
        self.error_estimate = math.inf

    def seed_heading(self, theta_l: float) -> None:
        """Leader heading (own odometry frame) to assume until vision can tell."""
        self.theta_l = theta_l

    def _heading(self, t: float, th: float, tau: float, count: bool = True) -> None:
        """Fold a heading measurement into the estimate (first-order filter, ``tau`` s)."""
        theta = self.theta_l
        if theta is None:
            theta = th
        t_h = self._t_heading
        dt = t - t_h if t_h is not None else 0.0
        gain = 1.0 if tau <= 0 else dt / (tau + dt)
        step = gain * ((th - theta + _PI) % _TWO_PI - _PI)  # wrap, inlined
        u = self._unwrapped + step
        self._unwrapped = u
        self.theta_l = (theta + step + _PI) % _TWO_PI - _PI
        self._t_heading = t
        self.heads.add(t, u, 0.0)
        self.heading_updates += count

    @cython.locals(tr=_Track, n=cython.Py_ssize_t, min_span=cython.double, hold=cython.double,
                   heading_speed=cython.double, heading_span=cython.double,
                   heading_tau=cython.double, hint_tau=cython.double, patch_x=cython.double,
                   d=cython.double, k1=cython.double, k2=cython.double, v_lo=cython.double,
                   v_hi=cython.double, w_hi=cython.double, slot_x=cython.double,
                   slot_y=cython.double, l_d=cython.double, psi_d=cython.double,
                   t=cython.double, x=cython.double,
                   y=cython.double, th=cython.double,
                   cth=cython.double, sth=cython.double, b=cython.double, r=cython.double,
                   sx=cython.double, sy=cython.double, rng=cython.double, span=cython.double,
                   den=cython.double, vx=cython.double, vy=cython.double, u=cython.double,
                   wx=cython.double, wy=cython.double, dx=cython.double, dy=cython.double,
                   speed=cython.double, w_l=cython.double, h=cython.double, dt=cython.double,
                   gain=cython.double, step=cython.double, v_l=cython.double, gamma=cython.double,
                   cg=cython.double, sg=cython.double, cx=cython.double, cy=cython.double,
                   rx=cython.double, ry=cython.double, l=cython.double, psi=cython.double,
                   ldot=cython.double, lpsidot=cython.double, c=cython.double, s=cython.double,
                   bx=cython.double, by=cython.double, v=cython.double, w=cython.double,
                   st=cython.double, stt=cython.double, tx=cython.double, stx=cython.double,
                   ty=cython.double, sty=cython.double)
    def step(self, t: float, obs: Observation) -> Command | None:
        # the per-frame hot path: the track's velocity and line, the heading filter's
        # wrap, lpsi_law and Limits.clip are inlined (the same operations in the same order)
        p = self.p
        (min_span, hold, heading_speed, heading_span, heading_tau, hint_tau, patch_x, d, k1,
         k2, feedforward, v_lo, v_hi, w_hi, slot_x, slot_y, l_d, psi_d) = self._consts
        x, y, th = obs.pose
        if self.theta_l is None:
            self.theta_l = th  # the formation starts from its ideal poses, aligned
        patch: PatchEstimate | None = obs.patch
        tr = self.track
        cth, sth = cos(th), sin(th)  # geometry.to_frame / from_frame, inlined
        if patch is not None:
            b, r = patch.bearing, patch.range
            sx, sy = r * cos(b), r * sin(b)  # patch.xy
            if not patch.range_valid and tr.n:
                # bearing only: take the range the track predicts along that bearing
                vel0 = tr.velocity(p.min_span)
                px, py = to_frame(obs.pose, *(tr.fitted(t, vel0) if vel0 is not None
                                              else tr.last[1:]))
                rng = hypot(px, py)
                sx, sy = rng * cos(b), rng * sin(b)
            tr.add(t, x + cth * sx - sth * sy, y + sth * sx + cth * sy)  # odometry frame
            self.frames += 1
        elif not tr.n or t - tr.last[0] > hold:
            return None
        q = tr.q
        n, st, stt, tx, stx, ty, sty = tr.n, tr.st, tr.stt, tr.sx, tr.stx, tr.sy, tr.sty
        # filtered patch position (the track's line at t) and the leader's velocity
        span = q[-1][0] - q[0][0]
        has_vel = False
        if n >= 2 and span >= min_span:  # _Track.velocity
            den = stt - st * st / n
            if den > 1e-12:
                vx, vy = (stx - st * tx / n) / den, (sty - st * ty / n) / den
                has_vel = True
        if has_vel:  # _Track.fitted
            u = t - tr.t0 - st / n
            wx, wy = tx / n + vx * u, ty / n + vy * u
        else:
            _, wx, wy = q[-1]
        dx, dy = wx - x, wy - y
        sx, sy = cth * dx + sth * dy, -sth * dx + cth * dy
        speed = hypot(vx, vy) if has_vel else 0.0
        if patch is not None and patch.rel_heading is not None:
            self._heading(t, th + patch.rel_heading, 0.0)
            hv = self.heads.velocity(0.3)
            self.w_l = w_l = hv[0] if hv is not None else 0.0
        else:
            self.w_l = w_l = 0.0  # a turn is not observable from the track: a disturbance
            if has_vel and speed > heading_speed and span >= heading_span:
                # self._heading(t, atan2(vy, vx), heading_tau), inlined
                h = atan2(vy, vx)
                theta = self.theta_l
                t_h = self._t_heading
                dt = t - t_h if t_h is not None else 0.0
                gain = 1.0 if heading_tau <= 0 else dt / (heading_tau + dt)
                step = gain * ((h - theta + _PI) % _TWO_PI - _PI)
                u = self._unwrapped + step
                self._unwrapped = u
                self.theta_l = (theta + step + _PI) % _TWO_PI - _PI
                self._t_heading = t
                self.heads.add(t, u, 0.0)
                self.heading_updates += 1
            elif self.hint is not None:
                # no visual heading now (anchor turning or stopped, track too short):
                # a combined follower takes the heading communication predicts
                self._heading(t, self.hint, hint_tau, count=False)
        self.v_l = v_l = speed
        gamma = (self.theta_l - th + _PI) % _TWO_PI - _PI
        # follower centre c and offset point r in the anchor's frame
        cg, sg = cos(gamma), sin(gamma)
        cx = patch_x - (cg * sx + sg * sy)
        cy = -(-sg * sx + cg * sy)
        rx, ry = cx + cg * d, cy - sg * d
        self.rel_pose = (cx, cy, -gamma)
        self.error_estimate = hypot(cx - slot_x, cy - slot_y)
        if not feedforward:
            v_l = w_l = 0.0
        # lpsi_law (its cos γ, sin γ are cg, sg)
        l = hypot(rx, ry)
        psi = atan2(ry, rx)
        ldot = k1 * (l_d - l)
        lpsidot = l * k2 * ((psi_d - psi + _PI) % _TWO_PI - _PI)
        c, s = cos(psi), sin(psi)
        bx = c * ldot - s * lpsidot - w_l * ry + v_l
        by = s * ldot + c * lpsidot + w_l * rx
        v, w = cg * bx - sg * by, (sg * bx + cg * by) / d
        v = v_lo if v < v_lo else (v_hi if v > v_hi else v)
        w = -w_hi if w < -w_hi else (w_hi if w > w_hi else w)
        return Command(v, w, atan2(sy, sx), "gaze", "visual")
