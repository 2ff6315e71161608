"""Follower controllers by name: what ``--controller`` picks (docs/formations.md).

``visual`` (:class:`VisualFollower`), ``communication``
(:class:`~mjpatrol.formation.control.comm.CommController`), ``multiplexing``, ``fusing`` and
``adaptive`` (:class:`~mjpatrol.formation.control.combine.SwitchingController`). Every one has
``step(t, Observation) -> Command`` and ``uses_camera`` (whether its next step reads
``obs.patch``: engines render a head frame and run the tracker only for those that do;
a wrapper forwards its inner controller's); :func:`make_follower` builds one.
"""

from __future__ import annotations

import math

from mjpatrol.core.geometry import Pose, compose, from_frame, inverse, to_frame, wrap
from mjpatrol.core.plugins import plugin_class
from mjpatrol.formation.control.combine import AdaptiveParams, SwitchingController, SwitchParams
from mjpatrol.formation.control.comm import CommController, CommParams
from mjpatrol.formation.control.lpsi import VisualController, VisualParams
from mjpatrol.formation.control.names import CONTROLLERS
from mjpatrol.formation.control.predict import Teammates
from mjpatrol.formation.interface import (
    DEFAULT_LIMITS,
    IR_HEAD_X,
    Command,
    Limits,
    Observation,
)
from mjpatrol.formation.shape import PATCH_X, Slot
from mjpatrol.locomotion.head import scan_pattern

#: How much nearer (m) than the predicted patch an IR return along the head must be to
#: stand between the camera and the patch (the patch's own range noise is smaller).
BLOCK_MARGIN = 0.10


class VisualFollower:
    """Visual control alone. A patch lost for longer than ``hold`` is recorded in
    :attr:`losses` and starts mode ``search`` (issue 22: it never stands still while it
    knows where to look): the anchor is predicted from the last visual estimate, the
    anchor's broadcast and own odometry (:class:`~mjpatrol.formation.control.predict.
    Teammates`); the follower walks to the slot that prediction gives (turning toward it
    first), and once there turns the body toward the anchor's predicted bearing; the head
    sweeps ±``search_amplitude`` around that bearing all along, until the patch is seen
    again. With nothing to predict from, it stands and sweeps ±``scan_amplitude``.

    A prediction can be wrong (own odometry far off after a collision or a stalled turn).
    Once the predicted patch has been where the camera would see it (within
    ``view_range``, ``view_half_angle`` of the head's pan, its face toward the camera
    within ``view_facing``, nothing nearer on the head's IR) for ``search_patience`` s in
    all, with nothing seen, the follower takes the prediction as wrong: it turns in place
    once round at ``spin_rate`` × the top turn rate, the head sweeping ±``scan_amplitude``,
    then searches at the prediction again (issue 22: at 40 % noise, visual followers
    searched 18 s and more toward a leader 1-4 m behind them; docs/formations.md,
    "Search")."""

    uses_camera = True  # every mode reads the patch (see SwitchingController.uses_camera)

    def __init__(
        self,
        visual: VisualController,
        scan_amplitude: float = 1.5,
        scan_period: float = 4.0,
        search_amplitude: float = 0.6,
        turn_gain: float = 1.5,
        start_pose: Pose | None = None,
        arrive: float = 0.15,
        search_patience: float = 4.0,
        spin_rate: float = 0.5,
        view_range: float = 2.0,
        view_half_angle: float = 0.45,
        view_facing: float = math.radians(75.0),
    ) -> None:
        self.visual = visual
        self.amp, self.period = scan_amplitude, scan_period
        self.search_amp, self.turn_gain, self.arrive = search_amplitude, turn_gain, arrive
        self.patience, self.spin_rate = search_patience, spin_rate
        self.view = (view_range, view_half_angle, math.cos(view_facing))
        self._unseen = 0.0  # s in this search the prediction said "in view", unseen
        self._spin: tuple[float, float] | None = None  # (start, direction) of a spin
        self._t_search: float | None = None  # the previous step's time, while searching
        slot = visual.slot
        # before any message or frame the anchor is where the formation started it
        prior = None if start_pose is None else compose(start_pose, inverse((slot.x, slot.y, 0.0)))
        self.mates = Teammates(slot.robot, slot.anchor, prior)
        self.mode = "visual"
        self.losses: list = []
        self.switches: list = []
        self._t_mode = 0.0
        self._t_visual = 0.0  # the last step with a visual command

    def predicted(self, t: float, obs: Observation) -> tuple[float, float] | None:
        """(bearing, range) of the anchor's patch from the body as predicted now, or None."""
        p = self.mates.anchor_patch(t)
        if p is None:
            return None
        qx, qy = to_frame(obs.pose, p[0], p[1])
        return math.atan2(qy, qx), math.hypot(qx, qy)

    def anchor_estimates(self, t: float) -> list[tuple[Pose, float]]:
        """The anchor's predicted pose (own odometry frame) and the seconds since it was
        last seen, for the step-around: the patch track while vision sees it (0 s), else
        :attr:`mates` (since the last visual fix)."""
        if self.mode == "visual" and self.visual.track.n:
            fix = self._track_fix(t)
            if fix is not None:
                return [(fix, 0.0)]
        a = self.mates.anchor_centre(t)
        age = t - self.mates.fix[0] if self.mates.fix is not None else t
        return [] if a is None else [(a, age)]

    def _track_patch(self, t: float) -> Pose | None:
        """The anchor's patch at ``t`` on the patch track, with the heading vision holds."""
        v = self.visual
        if v.theta_l is None or not v.track.n:
            return None
        wx, wy, _ = v.track.line(t, v.p.min_span)
        return wx, wy, v.theta_l

    def _track_fix(self, t: float) -> Pose | None:
        """The anchor's centre and heading at ``t`` as the patch track places it."""
        p = self._track_patch(t)
        if p is None:
            return None
        wx, wy, th = p
        return (
            wx - math.cos(th) * self.visual.p.patch_x,
            wy - math.sin(th) * self.visual.p.patch_x,
            th,
        )

    def step(self, t: float, obs: Observation) -> Command:
        if obs.messages:
            self.mates.receive(obs.messages)
        patch, pred = obs.patch, None
        if self.mode != "visual" or (
            patch is not None and not patch.range_valid and not self.visual.track.n
        ):
            pred = self.predicted(t, obs)
            if pred is not None:  # a cut blob's range is taken from here, not its size
                self.visual.range_hint = pred[1]
        if not self.switches:
            self.mode = "reacquire"  # look where the patch should be, from the ideal slot
            self.switches.append((t, "reacquire"))
        if self.mode == "reacquire" and patch is None:
            pan = pred[0] if pred is not None else self.visual.expected_bearing
            return Command(0.0, 0.0, pan, "fixed", "reacquire")
        if self.mode in ("search", "reacquire") and patch is not None:
            self.visual.reset()
            anchor = self.mates.anchor_centre(t)
            if anchor is not None:  # the predicted heading, not the one held since the loss
                self.visual.seed_heading(anchor[2])
            self.mode, self._t_mode = "visual", t
            self.switches.append((t, "visual"))
        if self.mode == "visual":
            cmd = self.visual.step(t, obs)
            if cmd is not None:
                self._t_visual = t
                return cmd
            self._lost(t)
            pred = self.predicted(t, obs)
        return self._search(t, obs, pred)

    def _lost(self, t: float) -> None:
        """The patch is lost: keep the anchor where the track last placed it (the fix
        that shifts the broadcast, :meth:`Teammates.see`), and search."""
        p = self._track_patch(self._t_visual)
        if p is not None:  # where the patch was last seen
            self.mates.see(self._t_visual, (p[0], p[1]), p[2], (0.0, 0.0, 0.0))
        self.losses.append((t, "visual"))
        self.mode, self._t_mode = "search", t
        self._unseen, self._spin = 0.0, None
        self._t_search = self._t_visual  # the step before this one
        self.switches.append((t, "search"))

    def _in_view(self, obs: Observation, anchor: Pose, rng: float, bearing: float) -> bool:
        """Would the camera see the anchor's patch where it is predicted: in range, near
        the head's pan, facing the camera?"""
        view_range, half_angle, cos_facing = self.view
        if rng > view_range or abs(wrap(bearing - obs.pan)) > half_angle:
            return False
        # the head's IR looks where the camera does: a return nearer than the predicted
        # patch is something standing in between (a teammate), and not seeing the patch
        # past it says nothing against the prediction
        ir = obs.ir  # (near, far, chest), or () without IR
        if len(ir) >= 2 and min(ir[0], ir[1]) + IR_HEAD_X < rng - BLOCK_MARGIN:
            return False
        px, py = from_frame(anchor, PATCH_X, 0.0)
        dx, dy = obs.pose[0] - px, obs.pose[1] - py  # patch -> follower
        # the patch faces back along the anchor's heading
        back = -(dx * math.cos(anchor[2]) + dy * math.sin(anchor[2]))
        return back >= cos_facing * math.hypot(dx, dy)

    def _search(self, t: float, obs: Observation, pred: tuple[float, float] | None) -> Command:
        dt = t - self._t_search if self._t_search is not None else 0.0
        self._t_search = t
        u = t - self._t_mode
        anchor = self.mates.anchor_centre(t)
        if pred is None or anchor is None:  # nothing to turn toward: stand and sweep wide
            return Command(0.0, 0.0, scan_pattern(u, self.amp, self.period), "scan", "search")
        bearing, rng = pred
        lim = self.visual.limits
        if self._spin is None and self._in_view(obs, anchor, rng, bearing):
            self._unseen += dt
            if self._unseen >= self.patience:  # the prediction is wrong: look all round
                self._spin = (t, 1.0 if bearing >= 0.0 else -1.0)
        if self._spin is not None:
            start, direction = self._spin
            w = self.spin_rate * lim.w_max
            if t - start < 2.0 * math.pi / w:
                pan = scan_pattern(t - start, self.amp, self.period)
                return Command(0.0, direction * w, pan, "scan", "search")
            self._spin, self._unseen = None, 0.0  # once round: the prediction again
        slot = self.visual.slot
        # the slot where the predicted anchor puts it: walk there, then face the anchor
        sx, sy = to_frame(obs.pose, *from_frame(anchor, slot.x, slot.y))
        dist, toward = math.hypot(sx, sy), math.atan2(sy, sx)
        v = 0.0
        if dist > self.arrive:
            w = self.turn_gain * toward
            if abs(toward) < 0.8:
                v = min(0.5 * lim.v_max, self.visual.p.k1 * dist) * math.cos(toward)
        else:
            w = self.turn_gain * bearing
        w = max(-lim.w_max, min(lim.w_max, w))
        pan = bearing + scan_pattern(u, self.search_amp, self.period)
        return Command(v, w, pan, "scan", "search")


class CommFollower:
    """Communication control alone (head free for the obstacle scan all along)."""

    uses_camera = False  # never reads obs.patch: engines render no head frame for it

    def __init__(
        self, comm: CommController, scan_amplitude: float = 1.2, scan_period: float = 4.0
    ) -> None:
        self.comm = comm
        self.amp, self.period = scan_amplitude, scan_period
        self.mode = "communication"
        self.losses: list = []
        self.switches: list = []

    def anchor_estimates(self, t: float) -> list[tuple[Pose, float]]:
        """The anchor's pose as communication predicts it (own odometry frame), open loop
        since the start (``t`` s)."""
        return [(self.comm.anchor_in_odometry(t), t)]

    def step(self, t: float, obs: Observation) -> Command:
        if not self.switches:
            self.switches.append((t, "communication"))
        cmd = self.comm.step(t, obs)
        cmd.pan = scan_pattern(t, self.amp, self.period)
        return cmd


def make_follower(
    kind: str,
    slot: Slot,
    start_pose: Pose,
    *,
    visual: VisualParams | None = None,
    comm: CommParams | None = None,
    switch: SwitchParams | None = None,
    adaptive: AdaptiveParams | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> VisualFollower | CommFollower | SwitchingController:
    """The follower controller ``kind`` (one of :data:`CONTROLLERS`) for ``slot``.

    ``start_pose``: the follower's ideal start pose, where its odometry frame begins.
    ``kind`` may also be a plug-in (``FILE.py:Class``, ``module:Class``, or a class from
    Python: docs/api.md), built as ``Class(slot=, start_pose=, limits=)``."""
    plugin = plugin_class(kind, "--controller")
    if plugin is not None:
        return plugin[1](slot=slot, start_pose=start_pose, limits=limits)
    visual = visual or VisualParams()
    comm = comm or CommParams()
    switch = switch or SwitchParams()
    adaptive = adaptive or AdaptiveParams()
    if kind == "visual":
        return VisualFollower(VisualController(slot, visual, limits), start_pose=start_pose)
    if kind == "communication":
        return CommFollower(CommController(slot, start_pose, comm, limits))
    if kind in ("multiplexing", "fusing", "adaptive"):
        return SwitchingController(
            kind,
            VisualController(slot, visual, limits),
            CommController(slot, start_pose, comm, limits),
            switch,
            adaptive,
        )
    raise ValueError(f"unknown controller {kind!r}; choose one of {', '.join(CONTROLLERS)}")
