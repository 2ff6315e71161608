"""The area scheduler: placement, deaths and events turned into robot timelines.

Shared by the kinematic and MuJoCo executors: every decision (Initialization, robot death
reorganization, PatrolEvent) is taken here, on :class:`~mjpatrol.sim.schedule.Timeline`
objects; the executors only carry them out and log visits.

One mechanism covers everything: each living robot is a committed *past* (a timeline
ending on a cycle cell, free from its last ``depart``) plus a future along the cycle with
*waits* at unrolled cycle steps. A decision at time τ commits every robot (a robot crossing
an edge or walking an off-cycle path finishes it; pending waits are dropped), then adds
waits or off-cycle paths:

- **death** (Section 3.4.2): the robot stops at τ; strategy (b) gives the survivors the
  optimal wait-only respacing (:func:`mjpatrol.area.reorganize.respace_waits`), strategy
  (a) re-runs Initialization from their cells. A death during a reorganization starts a
  new one from the current state; a death during an event cancels the rest of the
  handling, which is queued again (same arrival and deadline, remaining duration).
- **event** (Chapter 4): dispatched by PatrolEvent (:func:`mjpatrol.area.events.patrol_event`)
  as soon as the system is stable (patrol started, no reorganization or recovery in
  progress; events wait in arrival order), then a recovery respacing.

Robots are physical: every off-cycle walk (placement, strategy (a), an IsolatedEvent
detour) is planned against the other robots' timelines with space-time reservations
(:mod:`mjpatrol.sim.reservation`), keeping the assignment the decision chose; the patrol
starts at the last reserved arrival. ``RunPlan.reservation`` counts the walks, those that
had to wait or leave their shortest path, and the fallbacks (docs/robustness.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..area.events import Event, EventDecision, patrol_event
from ..area.reorganize import (
    isolated_recovery,
    lemma6_bound,
    reinitialize,
    respace_waits,
    spacing_error,
)
from ..area.types import AreaPlan
from ..errors import UserError
from .kinematic import flat_of_cycle, legs_of_walks
from .reservation import Grid, Reservations, WalkRequest, placement_walks, plan_walks
from .roles import exchange_roles
from .schedule import Timeline, along_cycle, along_path, path_costs, unrolled_offset

STRATEGIES = ("a", "b")
#: On a covering walk, the recovery respacing's waits are placed in turn as (at the
#: first cell entered once from the robot's cell?, in how many equal parts over
#: consecutive laps); the first placement that meets nobody is taken.
RESPACE_VARIANTS = ((True, 1), (False, 1), (True, 2), (True, 4), (False, 2), (True, 8))
RECOVERIES = ("optimal", "printed")
HOLD_REASON = "; a relay would finish late, so one robot handles the rest and its " \
    "followers wait behind it"


@dataclass(frozen=True)
class Kill:
    """Robot ``robot`` dies at ``time`` seconds."""

    robot: int
    time: float


@dataclass
class Reorganization:
    """One death and the survivors' way back to equidistance.

    ``duration`` runs from the death until the survivors are equidistant again (their
    last reorganization wait ends, or for (a) the new common start); ``bound`` is Lemma 6's
    len(HC)/6; ``optimal_wait`` is D* of the wait-only respacing (strategy b).
    """

    robot: int
    time: float
    strategy: str
    survivors: int
    duration: float = 0.0
    end: float = 0.0
    bound: float = 0.0
    optimal_wait: float = 0.0
    interrupted: bool = False
    spacing_error_before: float = 0.0
    walk_conflicts: int = 0
    #: strategy (b) on a walk whose every wait placement would meet someone on the way:
    #: Initialization was run again instead (strategy a), which meets nobody
    fallback_a: bool = False

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in (
            "robot", "time", "strategy", "survivors", "duration", "end", "bound",
            "optimal_wait", "interrupted", "spacing_error_before", "walk_conflicts",
            "fallback_a")}


@dataclass
class EventReport:
    """What happened to one event (possibly dispatched again after a death)."""

    event: Event
    outcome: str = "pending"
    reason: str = ""
    handled: float = 0.0
    dispatched_at: float = math.nan
    finished_at: float = math.nan
    recovery_time: float = math.nan
    recovery_wait: float = math.nan
    on_time: bool = False
    handlers: list = field(default_factory=list)
    decisions: list = field(default_factory=list)
    interruptions: int = 0

    def as_dict(self) -> dict:
        e = self.event
        return {
            "cell": list(e.cell), "duration": e.duration, "deadline": e.deadline,
            "arrival": e.arrival, "outcome": self.outcome, "reason": self.reason,
            "handled": self.handled, "dispatched_at": self.dispatched_at,
            "finished_at": self.finished_at, "deadline_at": e.arrival + e.deadline,
            "on_time": self.on_time, "recovery_time": self.recovery_time,
            "recovery_wait": self.recovery_wait,
            "handlers": [{"robot": r, "start": s, "amount": a} for r, s, a in self.handlers],
            "interruptions": self.interruptions, "decisions": self.decisions,
        }


@dataclass
class RunPlan:
    """Timelines of every robot plus what the scheduler decided."""

    timelines: list[Timeline]
    t_start_patrol: float
    t_end: float
    reorganizations: list[Reorganization]
    events: list[EventReport]
    #: space-time reservation record (mjpatrol.sim.reservation): walks planned, walks
    #: that had to leave their shortest path or wait ("replanned"), and walks for which
    #: prioritized planning failed ("fallback": the old walk is kept; the executor flags
    #: its collisions)
    reservation: dict = field(default_factory=dict)
    #: the roles' timelines the decisions were made on; ``timelines`` are the robots'
    #: after the role exchange (:mod:`mjpatrol.sim.roles`), and ``exchanges`` counts them
    roles: list = field(default_factory=list)
    exchanges: int = 0


class _Robot:
    def __init__(self, past: Timeline):
        self.past = past
        self.waits: dict[int, float] = {}
        self.alive = True


def _decision_dict(d: EventDecision) -> dict:
    return {"outcome": d.outcome, "reason": d.reason, "order": list(d.order),
            "rounds": d.rounds, "share": d.share, "n_robots": d.n_robots,
            "predicted_finish": d.predicted_finish,
            "numbers": {k: (bool(v) if isinstance(v, (bool, np.bool_)) else v)
                        for k, v in d.numbers.items()}}


class AreaScheduler:
    """Builds the run's timelines decision by decision (see the module docstring)."""

    def __init__(self, plan: AreaPlan, t_end: float, strategy: str = "b", graph=None,
                 recovery: str = "optimal"):
        if strategy not in STRATEGIES:
            raise UserError(f"unknown strategy {strategy!r}", "use --strategy a or b")
        if recovery not in RECOVERIES:
            raise UserError(f"unknown recovery {recovery!r}", "use optimal or printed")
        self.plan, self.t_end, self.strategy = plan, float(t_end), strategy
        self.recovery = recovery
        self.cycle = plan.cycle
        self.L = len(plan.cycle)
        self.C = plan.cycle.cost
        self.h, self.w = plan.area.shape
        self.flat = flat_of_cycle(plan.cycle, self.w)
        self.index = np.full(self.h * self.w, -1, dtype=np.int64)
        self.index[self.flat] = np.arange(self.L)
        # cycle indices whose cell the walk enters once (None on a cycle: all of them)
        self._single = None
        if plan.cycle.direction == "walk":
            count = np.bincount(self.flat, minlength=self.h * self.w)
            self._single = count[self.flat] == 1
        self._graph = graph
        self._grid: Grid | None = None
        # walks planned against each other (space-time reservations): T0 is the last
        # reserved arrival, >= the plan's bottleneck; `reservation` counts what it took
        walks, self.t0, got = placement_walks(plan, graph)
        self.reservation = {"walks": 0, "replanned": 0, "fallback": 0, "restarts": 0,
                            "fallback_robots": []}
        self._count(len(walks), got)
        self.robots: list[_Robot] = []
        for past, wait in legs_of_walks(plan, walks, self.t0):
            # past = placement path up to the goal cell; the start wait is its first wait
            r = _Robot(past)
            r.waits[int(past.step[-1])] = wait
            self.robots.append(r)
        self.stable_at = self.t0 + max((p.start_wait for p in plan.robots), default=0.0)
        self.reorganizations: list[Reorganization] = []
        self.events: list[EventReport] = []
        self._active: EventReport | None = None
        self._active_until = -math.inf
        self._first_handler = 0
        self._queue: list[EventReport] = []
        self.exchanges = 0                 # role exchanges materialized so far
        self._t_disp = -math.inf           # the dispatch being planned
        self._isolated_now = self._froze = False
        self._renamed = -math.inf          # handlers before this are physical already
        self._keep: set = set()            # stands the commits at _keep_t keep
        self._keep_t = -math.inf
        self._respace_met = None           # respace(): the committed state, if it met

    def _count(self, n_walks: int, got) -> None:
        r = self.reservation
        r["walks"] += n_walks
        r["replanned"] += len(got.replanned)
        r["fallback"] += len(got.fallback)
        r["restarts"] += got.restarts
        r["fallback_robots"] += list(got.fallback)

    @property
    def grid(self) -> Grid:
        if self._grid is None:
            self._grid = Grid(self.plan.area.free, self.plan.costs, self.graph)
        return self._grid

    # ------------------------------------------------------------------ robot states
    @property
    def graph(self):
        if self._graph is None:
            from ..area.placement import grid_graph
            self._graph = grid_graph(self.plan.area.free, self.plan.costs)
        return self._graph

    def alive(self) -> list[int]:
        return [i for i, r in enumerate(self.robots) if r.alive]

    def timeline(self, i: int, t_end: float | None = None) -> Timeline:
        r = self.robots[i]
        if not r.alive:
            return r.past
        t_end = self.t_end if t_end is None else t_end
        fut = along_cycle(self.cycle, self.flat, i, int(r.past.step[-1]),
                          float(r.past.depart[-1]), t_end, r.waits)
        return r.past.then(fut)

    def commit(self, i: int, t: float) -> None:
        """Robot i keeps what it cannot undo at t (see module docstring), drops its waits."""
        r = self.robots[i]
        tl = self.timeline(i, max(t, float(r.past.depart[-1])) + 2 * self.C)
        c = tl.commit(t, keep_wait=False)
        e = len(c) - 1
        if t == self._keep_t and (i, e) in self._keep:
            # both robots of a role exchange stand in their cells: keep the stand, free
            # from the taken-over entry on, as that role (exactly the exchanged plan)
            c = Timeline(i, tl.flat[:e + 2], tl.arrive[:e + 2],
                         np.concatenate([tl.depart[:e + 1], tl.arrive[e + 1:e + 2]]),
                         tl.step[:e + 2])
        if c.step[-1] < 0:  # on an off-cycle path: walk it to its end on the cycle
            nxt = len(c) + int(np.flatnonzero(tl.step[len(c):] >= 0)[0])
            c = Timeline(i, tl.flat[:nxt + 1], tl.arrive[:nxt + 1],
                         np.concatenate([tl.depart[:nxt], tl.arrive[nxt:nxt + 1]]),
                         tl.step[:nxt + 1])
        r.past = c
        r.waits = {}
        m = int(c.step[-1])
        if self.cycle.dwell is not None and m >= 0 and c.depart[-1] > c.arrive[-1]:
            # stopped during a stand at a walk step: the dwell stood so far counts (a
            # negative wait), so the walk's timing is kept (along_cycle adds the whole
            # dwell again from the free time)
            stood = min(float(c.depart[-1] - c.arrive[-1]), float(self.cycle.dwell[m % self.L]))
            if stood > 0:
                r.waits[m] = -stood

    def state(self, i: int) -> tuple[int, float, int]:
        """(unrolled step, free time, flat cell) of committed robot i."""
        p = self.robots[i].past
        return int(p.step[-1]), float(p.depart[-1]), int(p.flat[-1])

    def virtual(self, i: int, t: float) -> float:
        """Where on the unrolled cycle robot i would be at t had it never stopped."""
        m, a, _ = self.state(i)
        a += min(0.0, self.robots[i].waits.get(m, 0.0))   # dwell already stood (commit)
        return float(unrolled_offset(self.cycle, m)) - (a - t)

    def next_visit(self, i: int, l_idx: int, after: float) -> tuple[int, float]:
        """First unrolled step of cycle index l_idx robot i enters at or after ``after``."""
        m, a, _ = self.state(i)
        waits = self.robots[i].waits
        s = m + (l_idx - m) % self.L
        while True:
            t = a + float(unrolled_offset(self.cycle, s) - unrolled_offset(self.cycle, m)) \
                + sum(w for st, w in waits.items() if m <= st < s)
            if t >= after - 1e-9:
                return s, t
            s += self.L

    # ------------------------------------------------------------------ respacing
    def respace(self, t: float, printed_r0: int | None = None) -> tuple[float, float]:
        """Optimal wait-only respacing of the living robots from time t; with
        ``printed_r0`` (the robot at the event) IsolatedRecovery (Alg. 7) as printed.

        Returns (end of the last wait, largest wait). Waits are taken at each robot's
        committed cell; on a covering walk at the first cell from there that the walk
        enters once (:meth:`wait_step`), since a robot standing in a revisited cell blocks
        the robots that come through it the other way — unless that meets someone (a
        robot behind, which goes on longer before its own wait, catching up), then at the
        committed cells.
        """
        ids = self.alive()
        self._respace_met = None
        for i in ids:
            self.commit(i, t)
        if len(ids) <= 1:
            return t, 0.0
        x = np.array([self.virtual(i, t) for i in ids])
        if printed_r0 is not None and printed_r0 in ids:
            waits, d_star = isolated_recovery(x, self.C, ids.index(printed_r0))
        else:
            waits, d_star = respace_waits(x, self.C)
        tol = 1e-9 * max(self.C, 1.0)
        saved = self._save()
        variants = RESPACE_VARIANTS if self._single is not None else ((False, 1),)
        first = None
        for shift, parts in variants:
            self._restore(saved)
            end = t
            for i, wj in zip(ids, waits):
                if wj > tol:
                    m, a, _ = self.state(i)
                    a += min(0.0, self.robots[i].waits.get(m, 0.0))
                    m2 = self.wait_step(m) if shift else m
                    for r in range(parts):   # the wait in equal parts over `parts` laps
                        st = m2 + r * self.L
                        self.robots[i].waits[st] = self.robots[i].waits.get(st, 0.0) \
                            + float(wj) / parts
                    end = max(end, a + float(wj) + float(
                        unrolled_offset(self.cycle, m2 + (parts - 1) * self.L)
                        - unrolled_offset(self.cycle, m)))
            if len(variants) == 1 or not self._meets_anyone(t, end):
                return end, d_star
            if first is None or not shift:
                first = self._save(), end
        # every variant meets someone: keep the waits at the committed cells (reported)
        self._restore(first[0])
        self._respace_met = saved
        return first[1], d_star

    def wait_step(self, m: int, before: int | None = None) -> int:
        """The first unrolled step >= m (and < ``before``) whose cell the walk enters once
        (m on a cycle, or when there is none). Only robots following the same stretch of
        walk come there, and a wait-only respacing never lets them catch up."""
        if self._single is None:
            return m
        ahead = np.flatnonzero(np.roll(self._single, -(m % self.L)))
        if not ahead.size or (before is not None and m + int(ahead[0]) >= before):
            return m
        return m + int(ahead[0])

    def spacing_error(self, t: float) -> float:
        ids = self.alive()
        return spacing_error(np.array([self.virtual(i, t) for i in ids]), self.C) \
            if len(ids) > 1 else 0.0

    # ------------------------------------------------------------------ deaths
    def materialize(self, t: float) -> None:
        """Turn the roles into the robots up to t + two laps (:mod:`mjpatrol.sim.roles`):
        every robot's past becomes its physical timeline, so that the decision at t
        commits what the robots really do (one standing where its role would cross) and
        robot ids are the physical ones. Event handlers are renamed after the robots
        playing their roles; later exchanges are found again from these timelines."""
        until = t + 2 * self.C
        ex = exchange_roles([self.timeline(i, until) for i in range(len(self.robots))])
        self._keep, self._keep_t = set(), t
        if not ex.pairs:
            return
        # a pair both of whose robots already stand in their cells at t is kept by the
        # commits at t; one where either is still on its way is cut (free where it is)
        for (p, i), (q, j) in ex.stands:
            a, b = ex.timelines[p], ex.timelines[q]
            if a.arrive[i] <= t < a.arrive[i + 1] and b.arrive[j] <= t < b.arrive[j + 1]:
                self._keep.update(((p, i), (q, j)))
        self.exchanges += ex.pairs
        self._rename_handlers(ex)
        self._renamed = t
        for r, tl in zip(self.robots, ex.timelines):
            m = int(tl.step[-1])
            if self.cycle.dwell is not None and m >= 0:
                # the future from the past's end adds the step's dwell itself
                depart = tl.depart.copy()
                depart[-1] = max(tl.arrive[-1], depart[-1] - self.cycle.dwell[m % self.L])
                tl = Timeline(tl.robot, tl.flat, tl.arrive, depart, tl.step, tl.death)
            r.past, r.waits = tl, {}

    def _rename_handlers(self, ex) -> None:
        for rep in self.events:
            rep.handlers = [(ex.robot_of(r, s), s, a) if s >= self._renamed - 1e-9 else
                            (r, s, a) for r, s, a in rep.handlers]

    def kill(self, robot: int, t: float) -> Reorganization:
        """Robot ``robot`` (physical: the roles are materialized first) dies at t."""
        if not 0 <= robot < len(self.robots):
            raise UserError(f"unknown robot {robot}",
                            f"robot ids are 0..{len(self.robots) - 1}")
        if not self.robots[robot].alive:
            raise UserError(f"robot {robot} is killed twice", "kill each robot at most once")
        self.materialize(t)
        self._interrupt_event(t)
        for prev in self.reorganizations:
            if not prev.interrupted and prev.end > t:
                prev.interrupted = True
        # the dying robot keeps what it did before t
        tl = self.timeline(robot, t + 2 * self.C).kill(t)
        self.robots[robot].past = tl
        self.robots[robot].alive = False
        ids = self.alive()
        for i in ids:
            self.commit(i, t)
        reorg = Reorganization(robot, t, self.strategy, len(ids), bound=lemma6_bound(self.C))
        reorg.spacing_error_before = self.spacing_error(t)
        if self.cycle.direction == "walk" and len(ids) > 1:
            # a covering walk safe for k robots need not be for k - 1 (a revisit whose
            # entries fall within one step mod the new spacing): counted, not avoided
            from ..area.walk import walk_conflicts
            reorg.walk_conflicts = len(walk_conflicts(self.cycle, len(ids), self.w))
        if self.strategy == "b" or len(ids) <= 1:
            end, d_star = self.respace(t)
            reorg.optimal_wait = d_star
            if self._respace_met is not None:
                # on a walk every placement of the waits meets someone on the way: run
                # Initialization again (strategy a) instead if that meets nobody
                waited = self._save()
                reservation = {k: (list(v) if isinstance(v, list) else v)
                               for k, v in self.reservation.items()}
                self._restore(self._respace_met)
                end_a = self._reinitialize(ids, t)
                if self._meets_anyone(t, end_a + self.C / len(ids)):
                    self._restore(waited)
                    self.reservation = reservation
                else:
                    end, reorg.fallback_a = end_a, True
        else:
            end = self._reinitialize(ids, t)
        reorg.end = end
        reorg.duration = end - t
        # every earlier plan was dropped at the commit: stable when this one is done
        self.stable_at = end
        self.reorganizations.append(reorg)
        return reorg

    def _reinitialize(self, ids: list[int], t: float) -> float:
        """Strategy (a): Initialization from the committed cells; returns the new start.

        The assignment is Initialization's; the walks are planned against each other
        and the robots' committed moves (space-time reservations), longest walk first.
        """
        starts = np.array([divmod(self.state(i)[2], self.w) for i in ids])
        init = reinitialize(self.plan.area.free, self.plan.costs, self.cycle, starts,
                            graph=self.graph)
        base = Reservations()
        reqs = []
        for i, p in zip(ids, init.placements):
            past = self.robots[i].past
            # what the robot is finishing after t (an edge, an off-cycle walk)
            base.add_entries(past.flat[:-1], past.arrive, float(past.arrive[-1]), after=t)
            cells = np.asarray(p.path, dtype=np.int64).reshape(-1, 2)
            flat = cells[:, 0] * self.w + cells[:, 1]
            reqs.append(WalkRequest(i, int(past.flat[-1]), float(past.arrive[-1]),
                                    float(past.depart[-1]), int(flat[-1]), flat))
        order = sorted(range(len(ids)), key=lambda j: (
            -(reqs[j].free_at + init.placements[j].arrival_time), ids[j]))
        got = plan_walks(self.grid, base, reqs, order)
        self._count(len(reqs), got)
        t_go = max(w.arrival for w in got.walks.values())
        for i, p in zip(ids, init.placements):
            r = self.robots[i]
            wk = got.walks[i]
            m = int(r.past.step[-1])
            goal_step = p.cycle_index + self.L * (m // self.L + 1)
            step = np.full(len(wk.flat), -1, dtype=np.int64)
            step[-1] = goal_step
            if len(wk.flat) > 1:
                r.past = r.past.then(Timeline(i, wk.flat, wk.arrive, wk.depart, step))
            else:  # already on its goal: relabel its step
                r.past = Timeline(i, r.past.flat, r.past.arrive, r.past.depart,
                                  np.concatenate([r.past.step[:-1], [goal_step]]))
            arr = float(r.past.arrive[-1])
            r.waits = {goal_step: t_go + p.start_wait - max(arr, float(r.past.depart[-1]))}
        return t_go

    # ------------------------------------------------------------------ events
    def _interrupt_event(self, t: float) -> None:
        rep = self._active
        if rep is None or t >= self._active_until:
            return
        cur = rep.handlers[self._first_handler:]
        planned = sum(a for _, _, a in cur)
        done = [(r, s, min(a, t - s)) for r, s, a in cur if s < t]
        rep.handled -= planned - sum(a for _, _, a in done)
        rep.handlers = rep.handlers[:self._first_handler] + done
        rep.finished_at = math.nan
        rep.recovery_time = math.nan
        rep.interruptions += 1
        rep.outcome = "interrupted"
        self._active = None
        remaining = rep.event.duration - rep.handled
        if remaining > 1e-9:
            self._queue.insert(0, rep)
        self._active_until = -math.inf

    def dispatch(self, rep: EventReport, t: float) -> None:
        ev = rep.event
        ids = self.alive()
        rep.dispatched_at = t
        self._t_disp, self._froze = t, False
        remaining = ev.duration - rep.handled
        if not ids:
            rep.outcome, rep.reason = "cannot_handle", "no robot is alive"
            return
        self.materialize(t)
        uncommitted = self._save()     # restored if nothing is handled: no plan changes
        reservation = {k: (list(v) if isinstance(v, list) else v)
                       for k, v in self.reservation.items()}
        for i in ids:
            self.commit(i, t)
        l_flat = ev.cell[0] * self.w + ev.cell[1]
        l_idx = int(self.index[l_flat]) if 0 <= ev.cell[0] < self.h and \
            0 <= ev.cell[1] < self.w else -1
        if l_idx < 0:
            raise UserError(f"event cell {tuple(int(v) for v in ev.cell)} is not on the patrol "
                            "cycle",
                            "put events on patrolled cells")
        k = len(ids)
        x_cap = None
        if self.cycle.direction == "walk":  # a covering walk may enter l several times
            from ..area.walk import event_occurrence, spacing_slack
            l_idx, gap = event_occurrence(self.cycle, l_flat, k, self.w)
            c_l = float(self.cycle.edge_cost[l_idx])
            x_cap = max(0.0, min(gap - c_l, spacing_slack(self.cycle, k, self.w)))
        c_l = float(self.cycle.edge_cost[l_idx])
        nv = [self.next_visit(i, l_idx, t) for i in ids]
        cycle_eta = np.array([tv - t for _, tv in nv])
        from ..area.placement import path_to, shortest_paths
        src = np.array([self.state(i)[2] for i in ids])
        dist, pred = shortest_paths(self.graph, src)
        free_at = np.array([self.state(i)[1] for i in ids])
        direct_eta = free_at - t + dist[:, l_flat]
        overlap = np.zeros(k)
        for j, i in enumerate(ids):
            if np.isfinite(dist[j, l_flat]) and direct_eta[j] < cycle_eta[j]:
                path = path_to(pred[j], int(src[j]), l_flat, self.w)
                m = self.state(i)[0]
                route = set(self.flat[(m + np.arange(len(path))) % self.L].tolist())
                overlap[j] = sum((r * self.w + c) in route for r, c in path.tolist())
        sub = Event(ev.cell, remaining, ev.deadline - (t - ev.arrival), t)
        # Robots are physical (Lemma 11 is false, docs/events.md): a detour is planned
        # against the other robots' timelines, and d_min is the fastest *collision-free*
        # arrival; l must then stay free c_l, long enough to stand or move on
        detours = self._reserved_detours(ids, src, free_at, pred, direct_eta, cycle_eta,
                                         l_flat, l_idx, t, c_l)
        shortest_eta = direct_eta
        direct_eta = np.array([float(detours[j].arrive[-1]) - t if j in detours else cycle_eta[j]
                               for j in range(k)])
        # rounds after the end of the run are not planned: the division spreads over the
        # rounds that fit in the deadline *and* in the run (a horizon of 1e9 s is legal)
        horizon = min(sub.deadline, self.t_end - t)
        d = patrol_event(sub, k, self.C, c_l, cycle_eta, direct_eta, overlap,
                         horizon=horizon, x_cap=x_cap)
        rep.decisions.append({"at": t, **_decision_dict(d)})
        d_short = float(np.min(np.minimum(shortest_eta, cycle_eta)))
        rep.decisions[-1]["numbers"]["d_min_shortest_path"] = d_short
        if d.outcome == "cannot_handle" and d_short < d.numbers["d_min"] - 1e-9 * self.C:
            rep.reason += f" (a shortest path, {d_short:.6g} s, would cross another robot)"
        rep.outcome, rep.reason = d.outcome, d.reason
        if d.outcome == "cannot_handle":
            self._restore(uncommitted)
            return
        handlers: list[tuple[int, float, float]] = []
        if d.outcome in ("cooperate", "single_round"):
            for j in d.order:
                i = ids[j]
                s, tv = nv[j]
                for rho in range(d.rounds):
                    st = s + rho * self.L
                    self.robots[i].waits[st] = self.robots[i].waits.get(st, 0.0) + d.share
                    handlers.append((i, tv + rho * (self.C + d.share), d.share))
        else:
            x_cap = float(d.numbers["x_cap"])
            deadline_at = t + sub.deadline
            self._isolated_now = d.outcome == "isolated"
            if d.outcome == "isolated":
                handlers = self._isolated(rep, d, ids, detours, overlap, t, remaining,
                                          l_idx, c_l, x_cap, deadline_at, pred, src, l_flat,
                                          nv)
            else:
                cur = ids[d.order[0]]
                cur_step, cur_t = nv[d.order[0]]
                before = self._save()
                handlers, held = self._share(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                             x_cap, deadline_at, k)
                if not held and not self._clean(t, handlers, False) \
                        and cur_t + remaining <= deadline_at + 1e-9 * self.C:
                    # on a walk the relay's (or its recovery's) changed spacings would
                    # meet another robot at a junction: one robot holding may not
                    relay = self._save()
                    self._restore(before)
                    hold = self._hold_clean(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                            False)
                    if self._clean(t, hold, False):
                        handlers, held = hold, True
                        rep.reason += "; a relay would meet another robot on the walk"
                    else:
                        self._restore(relay)
                if held:
                    rep.outcome = d.outcome + "_hold"
                    rep.reason += HOLD_REASON
        if not self._clean(t, handlers, rep.outcome.startswith("isolated")):
            # on a walk every option (relay, hold, detour, freeze) would meet another
            # robot: refused like an event past its deadline, never executed colliding
            self._restore(uncommitted)
            self.reservation = reservation
            rep.outcome = "cannot_handle"
            rep.reason = "every way to handle it (relay, hold, detour, freeze) would make " \
                "two robots meet on the walk"
            self._froze = self._isolated_now = False
            return
        if self._froze and rep.outcome.endswith("_hold"):
            rep.reason += "; the whole team stands still meanwhile (robots queueing behind " \
                "l would meet on the walk)"
        finish = max(s + a for _, s, a in handlers) if handlers else t
        self._first_handler = len(rep.handlers)
        rep.handlers = rep.handlers + handlers
        rep.finished_at = finish
        self._active, self._active_until = rep, finish
        r0 = self._r0(handlers, rep.outcome.startswith("isolated"))
        end, d_star = self.respace(finish, r0)
        # respace() committed at finish: handling waits before it are in the pasts
        rep.recovery_time = end - finish
        rep.recovery_wait = d_star
        rep.handled += sum(a for _, _, a in handlers)
        rep.on_time = finish <= ev.arrival + ev.deadline + 1e-9 * max(self.C, 1.0)
        self.stable_at = end

    def _detour(self, i: int, pred_row: np.ndarray, src: int, l_flat: int, l_idx: int
                ) -> Timeline:
        """Robot i's shortest path from its committed cell to l, as a timeline leg."""
        from ..area.placement import path_to

        path = path_to(pred_row, src, l_flat, self.w)
        m, a, _ = self.state(i)
        step = m + (l_idx - m) % self.L
        return along_path(i, path, path_costs(self.plan.costs, path), self.w, a,
                          end_step=step)

    def _share(self, cur: int, cur_step: int, cur_t: float, remaining: float, l_idx: int,
               c_l: float, x_cap: float, deadline_at: float, k: int
               ) -> tuple[list[tuple[int, float, float]], bool]:
        """Relay from robot ``cur`` entering l at ``cur_t``; a hold if the relay would be
        late. Returns the stands and whether it is a hold."""
        saved = self._save()
        handlers, complete = self._relay(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                         max_handovers=int(remaining / max(x_cap, 1e-9))
                                         + 2 * k + 5) if x_cap > 1e-9 * self.C \
            else ([], False)
        if complete and max(s + a for _, s, a in handlers) <= deadline_at + 1e-9 * self.C:
            return handlers, False
        # sharing would be late: criterion (a) first, one robot stands it all out
        self._restore(saved)
        return self._hold_clean(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                self._isolated_now), True

    def _isolated(self, rep, d, ids, detours, overlap, t, remaining, l_idx, c_l, x_cap,
                  deadline_at, pred, src, l_flat, nv) -> list[tuple[int, float, float]]:
        """IsolatedEvent with physical robots: the detours (planned collision-free, fastest
        first, ties by overlap) are tried in turn with the relay (or hold) that follows;
        the first whose whole handling meets nobody and the deadline is taken. If none, the
        first robot along the cycle handles it (late) if that meets nobody; else the
        fastest detour is kept and its collision flagged (a reservation fallback)."""
        saved = self._save()
        order = sorted(detours, key=lambda j: (float(detours[j].arrive[-1]), -overlap[j], j))
        order = [j for j in order if float(detours[j].arrive[-1]) + remaining
                 <= deadline_at + 1e-9 * self.C] or order[:1]
        k = len(ids)

        def attempt(j: int, hold_first: bool):
            self._restore(saved)
            leg, cur = detours[j], ids[j]
            self.robots[cur].past = self.robots[cur].past.then(leg)
            self.robots[cur].waits = {}
            cur_step, cur_t = int(leg.step[-1]), float(leg.arrive[-1])
            if hold_first:
                return leg, cur, self._hold_clean(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                                  True), True
            return (leg, cur, *self._share(cur, cur_step, cur_t, remaining, l_idx, c_l,
                                           x_cap, deadline_at, k))

        last = True
        for j in order:
            for hold_first in (False, True):
                leg, cur, handlers, held = attempt(j, hold_first)
                finish = max(s + a for _, s, a in handlers)
                if finish <= deadline_at + 1e-9 * self.C and not self._meets_anyone(t, finish) \
                        and self._clean(t, handlers, True):
                    last = False
                    break
                if held:
                    break        # the relay already fell back to a hold
            if not last:
                break
        if last:
            # no detour can be handled without meeting someone: handle l from the cycle
            # (late, reported), if that meets nobody; else keep the fastest detour (flagged)
            self._restore(saved)
            j0 = int(np.argmin([tv for _, tv in nv]))
            cur = ids[j0]
            handlers, held = self._share(cur, nv[j0][0], nv[j0][1], remaining, l_idx, c_l,
                                         x_cap, deadline_at, k)
            if not self._meets_anyone(t, max(s + a for _, s, a in handlers)) \
                    and self._clean(t, handlers, True):
                rep.outcome = "isolated_from_cycle" + ("_hold" if held else "")
                rep.reason += "; every detour would meet another robot, so the first robot " \
                    "along the cycle handles it (late)" + (HOLD_REASON if held else "")
                return handlers
            j = order[0]
            leg, cur, handlers, held = attempt(j, False)
        if last:
            self.reservation["fallback"] += 1
            self.reservation["fallback_robots"].append(cur)
        else:
            rep.reason += f"; robot {cur} detours without crossing anyone " \
                "(space-time reservation)"
        self.reservation["walks"] += 1
        self.reservation["replanned"] += int(not np.array_equal(
            leg.flat, self._detour(cur, pred[j], int(src[j]), l_flat, l_idx).flat)
            or bool(np.any(leg.depart > leg.arrive)))
        rep.outcome = d.outcome + ("_hold" if held else "")
        if held:
            rep.reason += HOLD_REASON
        if ids[d.order[0]] != cur:
            rep.reason += f" (robot {ids[d.order[0]]}, the fastest, would meet another)"
        return handlers

    def _r0(self, handlers: list, isolated: bool) -> int | None:
        """The robot IsolatedRecovery as printed starts from: the one at l at the end."""
        if self.recovery == "printed" and isolated and handlers:
            return max(handlers, key=lambda h: h[1] + h[2])[0]
        return None

    def _clean(self, t: float, handlers: list, isolated: bool) -> bool:
        """On a covering walk: do the handling just planned and the recovery respacing
        after it meet nobody, after role exchanges (the changed spacings can make two
        robots cross at a junction, which no exchange resolves)? True on a cycle (not
        checked: nothing changes there)."""
        if self.cycle.direction != "walk" or not handlers:
            return True
        finish = max(s + a for _, s, a in handlers)
        saved = self._save()
        end, _ = self.respace(finish, self._r0(handlers, isolated))
        ok = not self._meets_anyone(t, end)
        self._restore(saved)
        return ok

    def _meets_anyone(self, t: float, until: float) -> bool:
        """Would the living robots, after their role exchanges, share a cell or pass each
        other between t and ``until`` (+ two largest edges, so that the robots leaving l
        are covered)?"""
        from .schedule import find_collisions, find_swaps

        until = until + 2 * float(np.max(self.cycle.edge_cost))
        tls = []
        for i in self.alive():
            tl = self.timeline(i, until)
            lo = max(int(np.searchsorted(tl.arrive, t, side="right")) - 1, 0)
            tls.append(Timeline(i, tl.flat[lo:], tl.arrive[lo:], tl.depart[lo:],
                                tl.step[lo:], tl.death))
        phys = exchange_roles(tls).timelines
        return bool(find_collisions(phys, self.w, until, limit=1)
                    or find_swaps(phys, self.w, until, limit=1))

    def _reserved_detours(self, ids, src, free_at, pred, direct_eta, cycle_eta, l_flat,
                          l_idx, t, c_l) -> dict[int, Timeline]:
        """Earliest collision-free detour to l of every robot (position j in ``ids``) whose
        shortest path beats its own arrival along the cycle, planned against the other
        robots' timelines; only detours still arriving before that are returned."""
        out: dict[int, Timeline] = {}
        cand = [j for j in range(len(ids)) if np.isfinite(direct_eta[j])
                and direct_eta[j] < cycle_eta[j] - 1e-9 * self.C]
        if not cand:
            return out
        g = float(np.max(self.cycle.edge_cost))
        horizon = t + float(np.max(cycle_eta)) + 2 * g
        everyone = Reservations.from_timelines([self.timeline(i, horizon) for i in ids],
                                               t, horizon)
        for j in cand:
            i = ids[j]
            res = everyone.without(i)
            past = self.robots[i].past
            path = self._detour(i, pred[j], int(src[j]), l_flat, l_idx).flat
            q = WalkRequest(i, int(src[j]), float(past.arrive[-1]), float(free_at[j]),
                            l_flat, path, hold=0.0)
            latest = t + float(cycle_eta[j])
            got = plan_walks(self.grid, res, [q], t_max=latest)
            wk = got.walks[i]
            if got.fallback or wk.arrival >= latest - 1e-9 * self.C:
                continue
            m = self.state(i)[0]
            step = np.full(len(wk.flat), -1, dtype=np.int64)
            step[-1] = m + (l_idx - m) % self.L
            out[j] = Timeline(i, wk.flat, wk.arrive, wk.depart, step)
        return out

    def _detour_collides(self, i: int, leg: Timeline) -> bool:
        """Would robot i walking ``leg`` (until it enters l) share a cell with anyone?"""
        from .schedule import find_collisions

        start = float(leg.arrive[0])
        until = float(leg.arrive[-1]) + float(np.max(self.cycle.edge_cost))
        others = []
        for j in self.alive():
            if j == i:
                continue
            tl = self.timeline(j, until)
            lo = max(int(np.searchsorted(tl.arrive, start, side="right")) - 1, 0)
            others.append(Timeline(j, tl.flat[lo:], tl.arrive[lo:], tl.depart[lo:],
                                   tl.step[lo:], tl.death))   # only the window matters
        probe = Timeline(i, leg.flat, leg.arrive, leg.depart, leg.step, death=until)
        return bool(find_collisions([probe, *others], self.w, until, limit=1))

    def _save(self) -> list:
        return [(r.past, dict(r.waits)) for r in self.robots]

    def _restore(self, saved: list) -> None:
        for r, (past, waits) in zip(self.robots, saved):
            r.past, r.waits = past, dict(waits)  # the saved copy stays reusable

    def _hold(self, cur: int, cur_step: int, cur_t: float, remaining: float, l_idx: int,
              c_l: float) -> list[tuple[int, float, float]]:
        """One robot stands ``remaining`` at l; followers wait (at their current cells) so
        that each enters l only after the one before has left: arrival >= previous + g,
        g the largest edge cost (a safe following distance on any stretch)."""
        w = self.robots[cur].waits
        w[cur_step] = w.get(cur_step, 0.0) + remaining
        prev = cur_t + remaining                  # the handler leaves l then
        g = max(float(np.max(self.cycle.edge_cost)), c_l)
        others = sorted((self.next_visit(j, l_idx, cur_t)[::-1], j) for j in self.alive()
                        if j != cur)
        for (natural, s_l), j in others:
            need = prev + g - natural
            if need > 0:
                m = self.wait_step(self.state(j)[0], before=s_l)   # not in a revisited cell
                self.robots[j].waits[m] = self.robots[j].waits.get(m, 0.0) + need
                natural += need
            prev = natural
        return [(cur, cur_t, remaining)]

    def _freeze(self, cur: int, cur_step: int, cur_t: float, remaining: float
                ) -> list[tuple[int, float, float]]:
        """A hold where the whole team stands still: robot ``cur`` stands ``remaining`` at
        l, every other robot as long in the first cell it enters at or after ``cur_t``.
        The team's configuration (a collision-free steady state) is kept, and the spacing
        too, so nothing meets and no recovery is needed; every cell waits ``remaining``
        longer once. The walk's fallback when followers queueing behind l would meet."""
        w = self.robots[cur].waits
        w[cur_step] = w.get(cur_step, 0.0) + remaining
        g = float(np.max(self.cycle.edge_cost))
        for j in self.alive():
            if j == cur:
                continue
            tl = self.timeline(j, cur_t + 2 * g)
            i = int(np.searchsorted(tl.arrive, cur_t - 1e-9 * self.C, side="left"))
            on = np.flatnonzero(tl.step[i:] >= 0)
            if on.size:
                past = self.robots[j].past
                # an entry the robot is already committed to: it stands at its end
                m = int(tl.step[i + int(on[0])]) if i + int(on[0]) >= len(past) - 1 \
                    else int(past.step[-1])
                self.robots[j].waits[m] = self.robots[j].waits.get(m, 0.0) + remaining
        return [(cur, cur_t, remaining)]

    def _hold_clean(self, cur: int, cur_step: int, cur_t: float, remaining: float,
                    l_idx: int, c_l: float, isolated: bool) -> list[tuple[int, float, float]]:
        """:meth:`_hold`; on a walk, if its queue (or the recovery) would meet another
        robot, :meth:`_freeze` instead when that meets nobody."""
        self._froze = False
        saved = self._save()
        held = self._hold(cur, cur_step, cur_t, remaining, l_idx, c_l)
        if self._clean(self._t_disp, held, isolated):
            return held
        queued = self._save()
        self._restore(saved)
        frozen = self._freeze(cur, cur_step, cur_t, remaining)
        if self._clean(self._t_disp, frozen, isolated):
            self._froze = True
            return frozen
        self._restore(queued)
        return held

    def _relay(self, cur: int, cur_step: int, cur_t: float, remaining: float, l_idx: int,
               c_l: float, max_handovers: int = 10000
               ) -> tuple[list[tuple[int, float, float]], bool]:
        """Each robot at l stands until the next one is due (minus c_l to vacate l).
        Returns the stands and whether they add up to ``remaining``."""
        out = []
        tol = 1e-9 * max(self.C, 1.0)
        g = max(float(np.max(self.cycle.edge_cost)), c_l)
        guard = 0
        left_prev = -math.inf       # when the previous handler left l
        while remaining > tol and guard < max_handovers:
            guard += 1
            nxt = [(self.next_visit(j, l_idx, cur_t + tol), j) for j in self.alive()
                   if j != cur]
            if nxt:
                (s_n, t_n), j_n = min(nxt, key=lambda v: v[0][1])
                amount = min(remaining, max(0.0, t_n - c_l - cur_t))
            else:
                amount = remaining
            w = self.robots[cur].waits
            # a handler that finishes early must still leave l a safe distance (one
            # largest edge) behind the previous one, or it catches up with it
            extra = max(0.0, left_prev + g - (cur_t + amount)) if remaining - amount <= tol \
                else 0.0
            w[cur_step] = w.get(cur_step, 0.0) + amount + extra
            out.append((cur, cur_t, amount))
            remaining -= amount
            left_prev = cur_t + amount
            if remaining <= tol or not nxt:
                break
            cur, cur_step, cur_t = j_n, s_n, t_n
        return out, remaining <= tol

    # ------------------------------------------------------------------ the run
    def run(self, kills: list[Kill], events: list[Event]) -> RunPlan:
        items = sorted([(k.time, 0, n, k) for n, k in enumerate(kills)]
                       + [(e.arrival, 1, n, e) for n, e in enumerate(events)],
                       key=lambda v: (v[0], v[1], v[2]))
        self.events = [EventReport(e) for e in events]
        reports = {id(e): r for e, r in zip(events, self.events)}
        pending = list(items)
        while pending or self._queue:
            next_kill = next((v for v in pending if v[1] == 0), None)
            # an event is dispatched once it has arrived and the system is stable
            if self._queue:
                t_disp = max(self.stable_at, self._queue[0].event.arrival)
                if next_kill is None or t_disp < next_kill[0]:
                    if t_disp > self.t_end:
                        for rep in self._queue:
                            if rep.outcome in ("pending", "interrupted"):
                                rep.reason = "the run ended before the event could be dispatched"
                                rep.outcome = "not_dispatched" if rep.outcome == "pending" \
                                    else rep.outcome
                        self._queue.clear()
                        continue
                    rep = self._queue.pop(0)
                    self.dispatch(rep, t_disp)
                    continue
            if not pending:
                continue
            t, kind, _, obj = pending.pop(0)
            if kind == 0:
                self.kill(obj.robot, t)
            else:
                self._queue.append(reports[id(obj)])
        roles = [self.timeline(i) for i in range(len(self.robots))]
        ex = exchange_roles(roles)
        self._rename_handlers(ex)   # handlers are named by the robot playing the role then
        return RunPlan(ex.timelines, self.t0, self.t_end, self.reorganizations, self.events,
                       self.reservation, roles, self.exchanges + ex.pairs)


def plan_run(plan: AreaPlan, duration: float, kills: list[Kill] = (), events: list[Event] = (),
             strategy: str = "b", graph=None, recovery: str = "optimal") -> RunPlan:
    """All robots' timelines for a run of ``duration`` seconds from t = 0 (placement first).

    ``recovery``: after an IsolatedEvent, "optimal" wait-only respacing (default) or
    "printed" IsolatedRecovery (Algorithm 7, a reference to compare against)."""
    ctl = AreaScheduler(plan, duration, strategy, graph, recovery)
    return ctl.run(list(kills), list(events))
