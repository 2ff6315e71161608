"""One event-driven executor for every graph strategy: a heap of arrival events.

A robot is always either moving along one edge or waiting at a vertex. When robot r
arrives at vertex v at time t, the executor records the visit, lets the policy update
what r knows (its own visit and, for strategies that communicate, the broadcast every
other robot hears at once) and asks it for ``(next vertex, wait)``: r waits ``wait``
seconds at v, then travels the edge to the next vertex in ``length / speed`` seconds.
A next vertex equal to v means "stay ``wait`` seconds, then decide again". A robot that
stands at a vertex keeps it observed: the end of every wait or stay is recorded as a
visit too (so a robot parked on a vertex keeps its idleness at the stay length, and a
placement or respacing wait does not count as neglect). Deaths remove a robot at a time,
mid-edge or not; the policy is told (:meth:`Policy.died`).

**Interference** (patrolling_sim ``PatrolAgent::check_interference``): a robot checks only
robots with a *lower* id, so each meeting is found once, by the higher id, and a robot
counts at most one interference per 10 s. Here two robots meet when they are on the same
edge at overlapping times (either direction) or at the same vertex at the same time (one
waiting there while the other arrives, waits or leaves, or both arriving together).
patrolling_sim tests a 2-D distance between Stage robots instead; on a graph the shared
edge or vertex is what that distance test detects. With ``wait_penalty`` the robot that
counts it waits that long before going on (patrolling_sim's robot backs up and
re-plans), which is how interference costs idleness.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from ..visits import VisitLog
from .io import PatrolGraph

INTERFERENCE_WINDOW = 10.0   # s, patrolling_sim: at most one interference per 10 s per robot


class Policy:
    """The one strategy interface. Subclasses implement :meth:`arrive`."""

    name = "policy"

    def reset(self, graph: PatrolGraph, starts: np.ndarray, speed: float,
              rng: np.random.Generator) -> None:
        """Called once before the run. ``starts[r]`` is robot r's start vertex."""
        self.g = graph
        self.k = len(starts)
        self.speed = speed
        self.rng = rng

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        """Robot r arrived at vertex v at time t (visit already recorded): where next, and
        how long to wait first."""
        raise NotImplementedError

    def died(self, r: int, t: float) -> None:
        """Robot r died at time t (the survivors learn it at once)."""


@dataclass
class GraphRun:
    """What :func:`execute` returns: the visit log and per-run counters."""

    log: VisitLog
    interference: int
    interference_by_robot: np.ndarray
    decisions: int
    events: int
    deaths: list = field(default_factory=list)


def _edge_lookup(g: PatrolGraph) -> dict[tuple[int, int], float]:
    out = {}
    for (a, b), w in zip(g.edges.tolist(), g.length.tolist()):
        out[(a, b)] = w
        out[(b, a)] = w
    return out


def execute(graph: PatrolGraph, policy: Policy, starts, duration: float, speed: float = 1.0,
            kills=(), interference: bool = False, wait_penalty: float = 0.0,
            seed: int = 0) -> GraphRun:
    """Run ``policy`` on ``graph`` for ``duration`` seconds.

    Args:
        starts: ``(k,)`` start vertex of each robot; each start is visited at t = 0.
        kills: ``(robot, time)`` pairs: the robot stops existing at that time.
        interference: count interferences (module docstring); ``wait_penalty`` seconds
            of waiting for the robot that counts one.
        seed: seeds the policy's numpy Generator (ties, random choices).
    """
    starts = np.asarray(starts, dtype=np.int64).ravel()
    k = starts.size
    if k == 0:
        raise UserError("no robots", "give --robots K >= 1")
    if (starts < 0).any() or (starts >= graph.n).any():
        raise UserError("a start vertex is not in the graph", f"vertex ids are 0..{graph.n - 1}")
    if not (speed > 0 and math.isfinite(speed)):
        raise UserError(f"speed {speed}", "give a speed > 0 in m/s")
    if not (duration > 0 and math.isfinite(duration)):
        raise UserError(f"duration {duration}", "give a duration > 0 s")
    if not (wait_penalty >= 0 and math.isfinite(wait_penalty)):
        raise UserError(f"wait penalty {wait_penalty}", "give a penalty >= 0 s")
    rng = np.random.default_rng(seed)
    policy.reset(graph, starts, speed, rng)
    elen = _edge_lookup(graph)
    inv_speed = 1.0 / speed
    vp: list[int] = []
    vt: list[float] = []
    vr: list[int] = []
    # current segment of each robot: from-vertex, to-vertex, start, end
    seg_u = starts.tolist()
    seg_v = starts.tolist()
    seg_t0 = [0.0] * k
    seg_dep = [0.0] * k
    pend_v = [0] * k         # a wait's end, recorded as a visit once the robot has left
    pend_t = [-1.0] * k
    seg_t1 = [0.0] * k
    alive = [True] * k
    version = [0] * k
    last_int = [-math.inf] * k
    n_int = [0] * k
    heap: list[tuple[float, int, int, int]] = []
    seq = 0
    for r in range(k):
        heapq.heappush(heap, (0.0, seq, r, 0))
        seq += 1
    kill_list = sorted((float(t), int(r)) for r, t in kills)
    for _, r in kill_list:
        if not 0 <= r < k:
            raise UserError(f"--kill: unknown robot {r}", f"robot ids are 0..{k - 1}")
    ki = 0
    decisions = 0
    events = 0
    deaths = []
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        t, _, r, ver = heap[0]
        # deaths due before this arrival happen first
        if ki < len(kill_list) and kill_list[ki][0] <= t:
            td, rd = kill_list[ki]
            ki += 1
            if alive[rd]:
                alive[rd] = False
                version[rd] += 1
                seg_t1[rd] = td      # it stops where it is: no longer occupies later time
                if 0.0 <= pend_t[rd] <= td:
                    vp.append(pend_v[rd])
                    vt.append(pend_t[rd])
                    vr.append(rd)
                pend_t[rd] = -1.0
                deaths.append((rd, td))
                policy.died(rd, td)
            continue
        if t > duration:
            break
        pop(heap)
        if ver != version[r] or not alive[r]:
            continue
        events += 1
        v = seg_v[r]
        if pend_t[r] >= 0.0:          # it stood at its last vertex until it left
            vp.append(pend_v[r])
            vt.append(pend_t[r])
            vr.append(r)
            pend_t[r] = -1.0
        vp.append(v)
        vt.append(t)
        vr.append(r)
        nxt, wait = policy.arrive(r, v, t)
        decisions += 1
        if nxt == v:
            if not wait > 0:
                raise RuntimeError(f"{policy.name}: robot {r} stays at {v} without waiting")
            t0, t1 = t, t + wait
        else:
            w = elen.get((v, nxt))
            if w is None:
                raise RuntimeError(f"{policy.name}: {v} -> {nxt} is not an edge")
            t0 = t + wait
            t1 = t0 + w * inv_speed
        if interference and k > 1:
            # the wait (if any) at v, then the move: check both pieces against the others
            hit = _meets(r, v, nxt, t, t0, t1, seg_u, seg_v, seg_t0, seg_dep, seg_t1,
                         alive, k)
            if hit >= 0:
                hi = max(r, hit)
                if t - last_int[hi] >= INTERFERENCE_WINDOW:
                    last_int[hi] = t
                    n_int[hi] += 1
                    if wait_penalty > 0:
                        if hi == r:
                            t0 += wait_penalty
                            t1 += wait_penalty
                        else:
                            seg_t1[hi] += wait_penalty
                            if seg_u[hi] != seg_v[hi] and seg_dep[hi] >= t:
                                seg_dep[hi] += wait_penalty
                                pend_v[hi], pend_t[hi] = seg_u[hi], seg_dep[hi]
                            version[hi] += 1
                            push(heap, (seg_t1[hi], seq, hi, version[hi]))
                            seq += 1
        seg_u[r], seg_v[r], seg_t0[r], seg_dep[r], seg_t1[r] = v, nxt, t, t0, t1
        if nxt != v and t0 > t:
            pend_v[r], pend_t[r] = v, t0
        push(heap, (t1, seq, r, version[r]))
        seq += 1
    for r in range(k):
        if alive[r] and 0.0 <= pend_t[r] <= duration:
            vp.append(pend_v[r])
            vt.append(pend_t[r])
            vr.append(r)
    log = VisitLog.from_visits(graph.n, np.asarray(vp, dtype=np.int64),
                               np.asarray(vt, dtype=float), np.asarray(vr, dtype=np.int64),
                               0.0, float(duration), positions=graph.xy,
                               meta={"engine": "graph", "policy": policy.name})
    return GraphRun(log=log, interference=int(sum(n_int)),
                    interference_by_robot=np.asarray(n_int), decisions=decisions,
                    events=events, deaths=deaths)


EPS = 1e-9


def _meets(r, v, nxt, t, t0, t1, seg_u, seg_v, seg_t0, seg_dep, seg_t1, alive, k) -> int:
    """The first other robot that meets robot r now, or -1.

    r has just arrived at v (time t); it will stay there until t0 and then (if nxt != v)
    move v -> nxt on [t0, t1]. Robot j's current segment: at a on [s0, d], then a -> b
    on [d, s1] (a == b: at a on [s0, s1]). A meeting at v is counted when it happens:
    j is at v at time t (standing there, or arriving at the same instant); a robot that
    comes to v later while r still waits finds r itself. A meeting on the edge v -> nxt
    is counted when the later of the two moves is decided: only current segments can
    overlap it in time (older ones ended by t; j's later ones are checked when j
    decides them)."""
    for j in range(k):
        if j == r or not alive[j]:
            continue
        a, b, s0, d, s1 = seg_u[j], seg_v[j], seg_t0[j], seg_dep[j], seg_t1[j]
        if s1 < t - EPS:
            continue
        if a == v and s0 <= t + EPS and (s1 if a == b else d) >= t - EPS:
            return j                                   # standing at v now
        if b == v and a != b and abs(s1 - t) <= EPS:
            return j                                   # arriving at v with r
        if nxt != v and a != b and ((a == v and b == nxt) or (a == nxt and b == v)) \
                and d < t1 - EPS and s1 > t0 + EPS:
            return j                                   # on the same edge at once
    return -1
