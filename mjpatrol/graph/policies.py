"""The field's graph-patrol strategies, as policies behind one interface
(:class:`~.executor.Policy`).

Each rule, its source and where patrolling_sim's code departs from the paper are written
in docs/baselines.md. Knowledge: "own" strategies (RR, CR, HCR, HPCC) keep each robot's
own idleness table (patrolling_sim's agents send nothing: their ``send_results`` is
empty); "shared" strategies (GBS, SEBS, CBLS, DTA-Greedy) broadcast every arrival (and
intention) and all robots hear it at once and without loss, so one shared table is
exactly what each robot knows. Cyclic strategies (CGG, MSP, STP) need no idleness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mjpatrol.area.placement import bottleneck_assignment, min_path_match
from mjpatrol.area.reorganize import respace_waits
from mjpatrol.core.errors import UserError
from mjpatrol.graph.exchange import EPS, Partner, walk_exchanges
from mjpatrol.graph.executor import Policy
from mjpatrol.graph.io import PatrolGraph, read_msp_routes
from mjpatrol.graph.tsp import Tour, expand_walk, improve, metric_closure, solve_tsp


class _Base(Policy):
    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        nbh = graph.neighbours()
        self.nb: list[list[int]] = [a.tolist() for a in nbh.ids]
        self.nl: list[list[float]] = [a.tolist() for a in nbh.lengths]
        self.starts = np.asarray(starts)

    def _tie(self, cands: list[int]) -> int:
        return cands[0] if len(cands) == 1 else cands[int(self.rng.integers(len(cands)))]


def _pixel_costs(g: PatrolGraph) -> dict[tuple[int, int], float]:
    """Edge costs in the .graph's own units (pixels), as patrolling_sim's rules use them."""
    c = g.pixel_cost if g.pixel_cost is not None else g.length / g.resolution
    out = {}
    for (a, b), w in zip(g.edges.tolist(), np.asarray(c, float).tolist()):
        out[(a, b)] = w
        out[(b, a)] = w
    return out


def _pixels_per_metre(g: PatrolGraph) -> float:
    """Scale from path lengths (m) to the .graph's pixel units: total pixel cost over total
    length when the .graph gives pixel costs, else 1 / resolution."""
    return g.pixel_cost.sum() / g.length.sum() if g.pixel_cost is not None else 1.0 / g.resolution


# --------------------------------------------------------------------------- reactive


class RandomReactive(_Base):
    """RR (Machado et al. 2002): a uniformly random neighbour."""

    name = "rr"

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        nb = self.nb[v]
        return nb[int(self.rng.integers(len(nb)))] if len(nb) > 1 else nb[0], 0.0


#: patrolling_sim (PatrolAgent::init) marks the start vertex as visited 0.1 s after the
#: others so that a robot does not turn back to it first; a tiny offset does the same.
START_MARK = 1e-9


class _OwnMemory(_Base):
    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.last = [[0.0] * graph.n for _ in range(self.k)]

    def _mark(self, r: int, v: int, t: float) -> None:
        self.last[r][v] = t if t > 0.0 else START_MARK


class ConscientiousReactive(_OwnMemory):
    """CR (Machado et al. 2002): the neighbour this robot visited least recently (largest
    own idleness); ties at random."""

    name = "cr"

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        self._mark(r, v, t)
        last = self.last[r]
        nb = self.nb[v]
        if len(nb) == 1:
            return nb[0], 0.0
        m = min(last[u] for u in nb)
        return self._tie([u for u in nb if last[u] == m]), 0.0


class HeuristicCR(_OwnMemory):
    """HCR (Almeida et al. 2004; patrolling_sim ``heuristic_conscientious_reactive``):
    maximise idleness/max-idleness + (max-dist - dist)/max-dist over neighbours."""

    name = "hcr"

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        self._mark(r, v, t)
        last = self.last[r]
        nb, nl = self.nb[v], self.nl[v]
        if len(nb) == 1:
            return nb[0], 0.0
        idl = [t - last[u] for u in nb]
        mi, md = max(idl), max(nl)
        dec = [(md - d) / md + (i / mi if mi > 0 else 0.0) for i, d in zip(idl, nl)]
        m = max(dec)
        return self._tie([u for u, x in zip(nb, dec) if x == m]), 0.0


class _PathFollower(_Base):
    """Strategies that choose a far goal and walk a path to it, one edge per event."""

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.path: list[list[int]] = [[] for _ in range(self.k)]

    def _follow(self, r: int) -> int | None:
        p = self.path[r]
        return p.pop(0) if p else None


class HeuristicPathfinderCC(_PathFollower):
    """HPCC (Almeida et al. 2004; patrolling_sim
    ``heuristic_pathfinder_conscientious_cognitive``): goal = argmax over all other
    vertices of normalised own idleness + normalised closeness (shortest-path distance);
    path = Dijkstra on edge costs (max idl - idl(head)) / max idl + (c - c_min)/(c_max -
    c_min); own idleness updated at every vertex of the path; a new goal at its end."""

    name = "hpcc"

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.d = metric_closure(graph).dist
        self.last = np.zeros((self.k, graph.n))
        self.eu = np.r_[graph.edges[:, 0], graph.edges[:, 1]]
        self.ev = np.r_[graph.edges[:, 1], graph.edges[:, 0]]
        c = np.r_[graph.length, graph.length]
        span = c.max() - c.min()
        self.cnorm = (c - c.min()) / span if span > 0 else np.zeros_like(c)
        # the CSR pattern of the directed edges is fixed; only the weights change per goal
        pattern = csr_matrix(
            (np.arange(1.0, self.eu.size + 1), (self.eu, self.ev)), shape=(graph.n, graph.n)
        )
        self.csr_order = (
            (pattern.data - 1).astype(np.int64) if pattern.nnz == self.eu.size else None
        )  # None: parallel edges get summed
        self.csr_index = (pattern.indices, pattern.indptr)

    def _weights(self, w: np.ndarray) -> csr_matrix:
        if self.csr_order is None:
            return csr_matrix((w, (self.eu, self.ev)), shape=(self.g.n, self.g.n))
        return csr_matrix((w[self.csr_order], *self.csr_index), shape=(self.g.n, self.g.n))

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        self.last[r, v] = t if t > 0.0 else START_MARK
        nxt = self._follow(r)
        if nxt is not None:
            return nxt, 0.0
        idl = t - self.last[r]
        mi = idl.max()
        dist = self.d[v]
        md = dist.max()
        dec = (md - dist) / md + (idl / mi if mi > 0 else 0.0)
        dec[v] = -np.inf
        best = np.flatnonzero(dec == dec.max()).tolist()
        goal = self._tie(best)
        ni = (mi - idl[self.ev]) / mi if mi > 0 else np.zeros(self.ev.size)
        w = ni + self.cnorm + 1e-9  # scipy drops zero weights
        _, pred = dijkstra(self._weights(w), directed=True, indices=v, return_predecessors=True)
        path = [goal]
        while path[-1] != v:
            path.append(int(pred[path[-1]]))
        self.path[r] = path[::-1][1:]
        return self.path[r].pop(0), 0.0  # the path to a new goal: never empty


# --------------------------------------------------------------------------- Bayesian


#: patrolling_sim ``GBS_Agent::init`` (master 560839a): G2 and edge_min tuned per map and
#: team size; G2 = 100, edge_min = 1 elsewhere (edge costs in pixels, idleness in s).
GBS_G2 = {
    "grid": ({1: 20.54, 2: 17.70, 4: 11.15, 6: 10.71, 8: 10.29, 12: 9.13}, 1.0),
    "example": ({1: 220.0, 2: 180.5, 4: 159.3, 6: 137.15, 8: 126.1, 12: 126.1}, 20.0),
    "cumberland": ({1: 152.0, 2: 100.4, 4: 80.74, 6: 77.0, 8: 63.5, 12: 63.5}, 50.0),
}


@dataclass(frozen=True)
class GbsParameters:
    """GBS's constants: the posterior's G1 and G2, and the least edge cost edge_min."""

    g1: float
    g2: float
    edge_min: float


def gbs_parameters(graph_name: str, k: int) -> GbsParameters:
    """G1, G2 and edge_min as patrolling_sim's ``GBS_Agent::init`` sets them."""
    table, emin = GBS_G2.get(graph_name, ({}, 1.0))
    return GbsParameters(0.1, table.get(k, 100.0), emin)


def sebs_parameters(graph_name: str, k: int) -> GbsParameters:
    """G1, G2 and edge_min as patrolling_sim's ``SEBS_Agent::init`` sets them in master:
    its copy of GBS's per-map table is disabled (``#if 0``, since 2016-01-21), so G2 = 100
    and edge_min = 1 on every map and team size."""
    return GbsParameters(0.1, 100.0, 1.0)


class _Shared(_Base):
    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.last = [0.0] * graph.n
        self.intent = [-1] * self.k
        self.cost = _pixel_costs(graph)

    def died(self, r: int, t: float) -> None:
        self.intent[r] = -1


class GreedyBayesian(_Shared):
    """GBS (Portugal & Rocha 2013): posterior P(move | gain) = G1 exp(ln(1/G1) gain/G2)
    for gain = shared idleness / max(edge cost, edge_min) < G2, else 1; the largest wins,
    ties at random."""

    name = "gbs"

    def _parameters(self, graph_name: str, k: int) -> GbsParameters:
        return gbs_parameters(graph_name, k)

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        gp = self._parameters(graph.name, self.k)
        self.G1, self.G2, self.emin = gp.g1, gp.g2, gp.edge_min

    def _pp(self, v: int, t: float) -> tuple[list[int], list[float]]:
        nb = self.nb[v]
        lg = math.log(1.0 / self.G1)
        out = []
        for u in nb:
            gain = (t - self.last[u]) / max(self.cost[(v, u)], self.emin)
            out.append(self.G1 * math.exp(lg / self.G2 * gain) if gain < self.G2 else 1.0)
        return nb, out

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        """patrolling_sim ``greedy_bayesian_strategy`` (``state_exchange_...`` for SEBS);
        the intention is announced whatever the degree of v (``onGoalComplete`` sends
        ``next_vertex`` after every decision, a leaf's only neighbour included)."""
        self.last[v] = t
        nb, pp = self._pp(v, t)
        if len(nb) == 1:
            nxt = nb[0]
        else:
            pp = self._state(r, nb, pp)
            m = max(pp)
            nxt = self._tie([u for u, p in zip(nb, pp) if p == m])
        self.intent[r] = nxt
        return nxt, 0.0

    def _state(self, r: int, nb: list[int], pp: list[float]) -> list[float]:
        return pp


class StateExchangeBayesian(GreedyBayesian):
    """SEBS (Portugal & Rocha 2013): GBS times P(gain | state) = 2^(k - c) / (2^k - 1)
    for a neighbour that c > 0 other robots intend to visit next."""

    name = "sebs"

    def _parameters(self, graph_name: str, k: int) -> GbsParameters:
        return sebs_parameters(graph_name, k)

    def _state(self, r: int, nb: list[int], pp: list[float]) -> list[float]:
        k = self.k
        out = []
        for u, p in zip(nb, pp):
            c = sum(1 for j, x in enumerate(self.intent) if x == u and j != r)
            out.append(p * (2.0 ** (k - c)) / (2.0**k - 1.0) if c > 0 else p)
        return out


class ConcurrentBayesianLearning(_Shared):
    """CBLS (Portugal & Rocha 2016; patrolling_sim master ``learning_algorithm`` and
    ``update_likelihood_new`` in ``src/algorithms.cpp``, ``CBLS_Agent::onGoalComplete``):
    neighbours that other robots intend to visit are removed; when that leaves none,
    every neighbour is a candidate again and the lookahead ignores the second layer
    (master since e0016bc, 2015: the robot never waits); prior = lookahead average
    idleness (0.75 of the neighbour's own, 0.25 of the best of its free neighbours');
    likelihood = a per-robot histogram over arcs, rewarded or punished by (1 -
    normalised entropy) of the previous decision; posterior ties go to the shorter
    edge, and among equally short ones to the last in the file's neighbour order."""

    name = "cbls"

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        n = graph.n
        self.count = [0] * n
        self.avg = [0.0] * n
        for s in np.asarray(starts).tolist():
            self.count[s] = 1
        arcs = [(a, b) for a in range(n) for b in self.nb[a]]
        self.arc = {a: i for i, a in enumerate(arcs)}
        self.hist = [[1.0] * len(arcs) for _ in range(self.k)]
        self.prev: list[tuple | None] = [None] * self.k  # (vertex, neighbours, entropy)
        self.deg = [len(x) for x in self.nb]

    def _visit(self, v: int, t: float) -> None:
        idl_before = t - self.last[v]
        self.count[v] += 1
        c = self.count[v]
        self.avg[v] = (self.avg[v] * (c - 1) + idl_before) / c
        self.last[v] = t

    def _cur_avg(self, u: int, t: float) -> float:
        c = self.count[u]
        return (self.avg[u] * c + (t - self.last[u])) / (c + 1)

    def _reward(self, r: int, t: float) -> None:
        """update_likelihood_new as patrolling_sim runs it. Its tie tests on the degree-
        normalised visit counts are written ``min <= x + 0.001 || min >= x - 0.001``,
        true for every neighbour, so every neighbour is "tied" for both the least and
        the most visited: the neighbours of largest idleness get +1 and those of least
        idleness -1 (docs/baselines.md). We run that code, not the evident intent."""
        prev = self.prev[r]
        if prev is None:
            return
        v0, nbs, ent = prev
        if len(nbs) <= 1:
            return
        idl = [t - self.last[u] for u in nbs]
        sign = [0] * len(nbs)
        hi, lo = max(idl), min(idl)
        for i, x in enumerate(idl):
            if x == hi:
                sign[i] = 1
        for i, x in enumerate(idl):
            if x == lo:
                sign[i] = -1
        h = self.hist[r]
        for i, u in enumerate(nbs):
            a = self.arc[(v0, u)]
            h[a] = min(2.0, max(0.5, h[a] + sign[i] * (1.0 - ent)))

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        if self.prev[r] is not None or t > 0:
            self._visit(v, t)
        else:
            self.last[v] = t
        self._reward(r, t)
        taken = {x for j, x in enumerate(self.intent) if j != r and x >= 0}
        nbs = [u for u in self.nb[v] if u not in taken]
        occupied = not nbs
        if occupied:  # master: choose among all neighbours, ignore the second layer
            nbs = list(self.nb[v])
        if len(nbs) == 1:
            self.prev[r] = (v, nbs, 0.0)
            self.intent[r] = nbs[0]
            return nbs[0], 0.0
        post, ent = self._posterior(r, v, t, nbs, taken, occupied)
        m = max(post)
        best = [u for u, p in zip(nbs, post) if p == m]
        nxt = best[0]
        for u in best[1:]:  # master: ``cost <= min_edge``, so the last shortest one
            if self.cost[(v, u)] <= self.cost[(v, nxt)]:
                nxt = u
        self.prev[r] = (v, nbs, ent)
        self.intent[r] = nxt
        return nxt, 0.0

    def _posterior(
        self, r: int, v: int, t: float, nbs: list[int], taken: set[int], occupied: bool
    ) -> tuple[list[float], float]:
        """Prior x likelihood over the candidates ``nbs``, and the normalised entropy."""
        prior = []
        for u in nbs:
            if self.deg[u] == 1:
                prior.append(self._cur_avg(u, t))
                continue
            second = [] if occupied else [self._cur_avg(w, t) for w in self.nb[u] if w not in taken]
            m2 = max(second) if second else 0.0
            a0 = self._cur_avg(u, t)
            prior.append(a0 if m2 <= 1e-3 else 0.75 * a0 + 0.25 * m2)
        den = sum(prior)
        h = self.hist[r]
        hsum = sum(h)
        post = []
        for u, p in zip(nbs, prior):
            pr = 1.0 / len(nbs) if den <= 1e-3 else p / den
            post.append(pr * h[self.arc[(v, u)]] / hsum)
        s = sum(post)
        ent = 0.0
        if s > 0:
            for p in post:
                q = p / s
                if q > 0:
                    ent -= q * math.log2(q)
            ent = min(1.0, ent / math.log2(len(nbs)))
        return post, ent


# --------------------------------------------------------------------------- DTA greedy


#: patrolling_sim master ``params/DTA/DTAGreedy.params``: its ``[SECTION Main]`` selects
#: ``PROFILE default``; the ``DISlabs`` profile (1, -0.25, -10) is from before 2016.
DTAG_THETA = (1.0, -0.75, -5.0)  # idleness (s), navigation cost (px), distance from origin (m)
#: ``DTAGreedy_Agent::send_results`` sends idleness as Int16 tenths of a second; a value
#: above 32768 tenths is sent as 32000 (3200 s).
DTAG_INT16_OVER = 32768
DTAG_INT16_CAP = 32000


def dtag_message_value(idleness: float, is_next: bool) -> float:
    """The idleness (s) that a DTA-Greedy broadcast carries for one vertex
    (``DTAGreedy_Agent::send_results``): tenths of a second truncated to an int, 32000
    above 32768, 0 for the sender's next vertex."""
    if is_next:
        return 0.0
    ms = int(idleness * 10.0)
    return (DTAG_INT16_CAP if ms > DTAG_INT16_OVER else ms) / 10.0


def dtag_message_values(idleness: np.ndarray, next_vertex: int) -> np.ndarray:
    """:func:`dtag_message_value` for every vertex at once (``next_vertex`` sent as 0)."""
    ms = np.trunc(np.asarray(idleness, float) * 10.0)
    sent = np.where(ms > DTAG_INT16_OVER, float(DTAG_INT16_CAP), ms) / 10.0
    sent[next_vertex] = 0.0
    return sent


class DTAGreedy(_PathFollower):
    """DTA-Greedy (Farinelli, Iocchi & Nardi 2017; patrolling_sim master
    ``DTAGreedy_Agent``): every robot keeps its own global idleness table (100 s at the
    start). At its goal it sets the goal's idleness to 0 and picks the next goal = the
    first argmax over the other vertices of theta_idl * idleness + theta_nav * path cost
    (px) + theta_odist * distance from its start (m), then broadcasts its table
    (:func:`dtag_message_value`: Int16 tenths, the new goal as 0) and the goal; a robot
    that hears it keeps the lower idleness of the two, and if the goal equals its own it
    re-plans at once as if it stood at that goal (no broadcast), walking to the new goal
    from the vertex it is heading to."""

    name = "dtag"

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        cl = metric_closure(graph)
        self.d, self.pred = cl.dist, cl.pred
        self.dpx = self.d * _pixels_per_metre(graph)
        self.origin = graph.xy[np.asarray(starts)]
        self.odist = [np.linalg.norm(graph.xy - o, axis=1) for o in self.origin]
        # own table of each robot, as "last update" times: idleness = t - last[r]
        self.last = np.full((self.k, graph.n), -100.0)
        self.goal = [-1] * self.k
        self.heading = [int(x) for x in np.asarray(starts)]
        self.alive = [True] * self.k
        self.th = DTAG_THETA

    def _pick(self, r: int, at: int, t: float) -> int:
        """compute_next_vertex of robot r standing (or pretending to stand) at ``at``."""
        ti, tc, to = self.th
        self.last[r, at] = t
        u = ti * (t - self.last[r]) + tc * self.dpx[at] + to * self.odist[r]
        u[at] = -np.inf
        return int(np.argmax(u))

    def _go(self, r: int, src: int, goal: int) -> None:
        self.goal[r] = goal
        path = [goal]
        while path[-1] != src:
            path.append(int(self.pred[src, path[-1]]))
        self.path[r] = path[::-1][1:]

    def _broadcast(self, r: int, goal: int, t: float) -> None:
        sent = t - dtag_message_values(t - self.last[r], goal)  # as "last update" times
        own = self.last[r].copy()
        np.maximum(self.last, sent[None, :], out=self.last)  # listeners keep the lower
        self.last[r] = own  # idleness (a dead robot's table is never read again)
        for j in range(self.k):
            if j != r and self.alive[j] and self.goal[j] == goal:  # two robots, one goal:
                self._go(j, self.heading[j], self._pick(j, goal, t))  # j re-plans at once

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        if self.goal[r] == v or self.goal[r] < 0 or not self.path[r]:
            goal = self._pick(r, v, t)
            self._go(r, v, goal)
            self._broadcast(r, goal, t)
        nxt = self.path[r].pop(0)
        self.heading[r] = nxt
        return nxt, 0.0

    def died(self, r: int, t: float) -> None:
        self.alive[r] = False
        self.goal[r] = -1


class DTAPartition(_PathFollower):
    """DTAP (Farinelli, Iocchi & Nardi 2017), as patrolling_sim master 560839a's
    ``SSIPatrolAgent`` + ``DTASSIPart_Agent`` with ``params/DTA/DTASSI.params``
    (theta_idleness 1, theta_hop -2, hist 0, timeout 3 s). Every robot keeps its own
    idleness table (2 n s at the start, ``SSIPatrolAgent::init``) and its own bid table
    (kept between auctions). On reaching its goal it takes the goal it chose while
    travelling (``next_next_vertex``), zeroes it in its own table, broadcasts the table
    (Int16 tenths; listeners keep the lower idleness) and, while it walks there, auctions
    the goal after it (:meth:`_next_vertex`, ``compute_next_vertex``): candidates in
    decreasing ``idl - 2 hops n`` (``utility``; hops on the shortest path, ties to the
    lower id); its bid is forced into its own table and sent; every robot that hears it
    enters it and its own bid (path cost from the vertex to the centre of its tasks, in
    pixels, x (tasks + 1); 0 for its next two goals) where lower or equal, and the holder
    of the lowest bid sends it to all. The requester goes if it holds the lowest bid
    (its tasks = the vertices it holds), or if ``greedy_best_bid`` holds (an adjacent
    vertex of idleness above mean + 2 std whose bid is not 0), else it tries the next
    candidate. Each round takes ``min(3, 1 + 0.1 tasks)`` s (``wait``); a robot that
    reaches its goal before its auction is over waits for it there, and the first auction
    is held standing at the start. Departures that remain: docs/baselines.md."""

    name = "dtap"
    THETA_IDL, THETA_HOP, HIST, TIMEOUT = 1.0, -2.0, 0.0, 3.0
    BIG = 1e6  # patrolling_sim's BIG_NUMBER: no bid yet

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        cl = metric_closure(graph)
        self.d, self.pred = cl.dist, cl.pred
        self.dpx = self.d * _pixels_per_metre(graph)
        self.dpx_rows = self.dpx.tolist()
        self.hops = dtap_hops(self.d, self.pred)
        n, k = graph.n, self.k
        self.last = np.full((k, n), -2.0 * n)  # own tables: idleness = t - last
        # own bid tables (value, holder) and tasks; Python lists: scalar access is hot
        self.bid = [[self.BIG] * n for _ in range(k)]
        self.holder = [[-1] * n for _ in range(k)]
        self.tasks = [[False] * n for _ in range(k)]
        self.ntasks = [0] * k
        self.cur = [int(s) for s in np.asarray(starts)]
        self.center = list(self.cur)
        self.next = [-1] * k
        self.next_next = [-1] * k
        self.ready = [0.0] * k  # when the auction for next_next ends
        self.alive = [True] * k

    # -- bids (SSIPatrolAgent / DTASSIPart_Agent)
    def _bid_of(self, j: int, v: int) -> float:
        """``DTASSIPart_Agent::compute_bid``."""
        if v in (self.next[j], self.next_next[j]):
            return 0.0
        return self.dpx_rows[v][self.center[j]] * (self.ntasks[j] + 1)

    def _update_bids(self, j: int, v: int, value: float, sender: int) -> None:
        """``update_bids`` in robot j's tables (lower or equal replaces: hist 0)."""
        if self.bid[j][v] >= (1.0 + self.HIST) * value:
            self.bid[j][v], self.holder[j][v] = value, sender
        self._update_tasks(j, v)

    def _update_tasks(self, j: int, v: int) -> None:
        """``DTASSIPart_Agent::update_tasks``: j's tasks = the vertices it holds; a new
        centre when they change. Only v can differ (a bid for v, or j's own forced bid for
        v), so only v is compared."""
        mine = self.holder[j][v] == j
        if mine != self.tasks[j][v]:
            self.tasks[j][v] = mine
            self.ntasks[j] += 1 if mine else -1
            self._recenter(j)

    def _recenter(self, j: int) -> None:
        """``compute_center_location``: the current vertex, or a task other than the
        current centre of strictly less summed path cost to all tasks."""
        mine = [i for i, x in enumerate(self.tasks[j]) if x]
        cost = self.dpx[:, mine].sum(axis=1)
        best, c = self.cur[j], float(cost[self.cur[j]])
        for i in mine:
            if i != self.center[j] and cost[i] < c:
                best, c = i, float(cost[i])
        self.center[j] = best

    def _auction(self, r: int, v: int) -> None:
        """r forces its bid for v and sends it (``send_target``, Int16); each other robot
        enters it and its own (``task_request_msg_handler``), and the one that then holds
        v sends its bid to all (``bid_msg_handler``)."""
        value = self._bid_of(r, v)
        self.bid[r][v], self.holder[r][v] = value, r
        sent = _int16(value)
        for j in range(self.k):
            if j == r or not self.alive[j]:
                continue
            self._update_bids(j, v, sent, r)
            self._update_bids(j, v, self._bid_of(j, v), j)
            if self.holder[j][v] == j:
                b = _int16(self.bid[j][v])
                for x in range(self.k):
                    if x != j and self.alive[x]:
                        self._update_bids(x, v, b, j)

    def _greedy(self, r: int, cv: int, v: int, t: float) -> bool:
        """``greedy_best_bid``: adjacent, idleness above mean + 2 std, bid not 0."""
        idl = t - self.last[r]
        return bool(
            self.hops[cv, v] <= 1
            and idl[v] > 2.0 * idl.std() + idl.mean()
            and self.bid[r][v] != 0.0
        )

    def _next_vertex(self, r: int, cv: int, t: float) -> tuple[int, float]:
        """``compute_next_vertex(cv)`` at time t: the goal after ``cv`` and how long the
        auction rounds take."""
        self.last[r, self.cur[r]] = t  # update_global_idleness
        util = self.THETA_IDL * (t - self.last[r]) + self.THETA_HOP * self.g.n * self.hops[cv]
        selected = np.zeros(self.g.n, bool)
        selected[[self.cur[r], cv]] = True
        took = 0.0
        for _ in range(2 * self.g.n):
            if selected.all():
                selected[:] = False
                selected[self.cur[r]] = True
            v = int(np.argmax(np.where(selected, -np.inf, util)))
            selected[v] = True
            took += min(self.TIMEOUT, 1.0 + 0.1 * self.ntasks[r])  # wait()
            self._auction(r, v)
            if self.holder[r][v] == r:
                self._update_tasks(r, v)
                return v, took
            if self._greedy(r, cv, v, t):
                return v, took
        return v, took  # master would go on asking; we stop after 2 n rounds

    def _broadcast(self, r: int, t: float) -> None:
        """``send_results``: r's table in Int16 tenths; listeners keep the lower."""
        sent = t - dtap_message_values(t - self.last[r])
        own = self.last[r].copy()
        np.maximum(self.last, sent[None, :], out=self.last)
        self.last[r] = own

    def _go(self, r: int, src: int, goal: int) -> None:
        path = [goal]
        while path[-1] != src:
            path.append(int(self.pred[src, path[-1]]))
        self.path[r] = path[::-1][1:]

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        nxt = self._follow(r)
        if nxt is not None:
            return nxt, 0.0
        if self.next[r] < 0 or self.next_next[r] == v:
            # first vertex (or a goal chosen twice): the auction is held standing
            self.cur[r] = v
            self.next[r], wait = self._next_vertex(r, v, t)
        else:  # onGoalComplete: the goal chosen on the way, zeroed in r's own table
            wait = max(self.ready[r] - t, 0.0)
            self.last[r, self.cur[r]] = t + wait
            self.cur[r] = v
            self.next[r] = self.next_next[r]
            self.last[r, self.next[r]] = t + wait
        self._broadcast(r, t + wait)
        self._go(r, v, self.next[r])
        self.next_next[r], took = self._next_vertex(r, self.next[r], t + wait)
        self.ready[r] = t + wait + took
        return self.path[r].pop(0), wait

    def died(self, r: int, t: float) -> None:
        self.alive[r] = False


def dtap_message_values(idleness: np.ndarray) -> np.ndarray:
    """The idleness (s) that ``SSIPatrolAgent::send_results`` carries: tenths truncated
    to an int, 32000 above 32767 (its next goal is already 0 in its table)."""
    ms = np.trunc(np.asarray(idleness, float) * 10.0)
    return np.where(ms > 32767, 32000.0, ms) / 10.0


def _int16(value: float) -> float:
    """A bid as patrolling_sim sends it: truncated to an int, 32000 above 32767."""
    i = int(value)
    return 32000.0 if i > 32767 else float(i)


def dtap_hops(d: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Edges on the shortest path from a to b (``compute_hops``), from the closure's
    predecessors: hops[a, b] = hops[a, pred[a, b]] + 1, in order of distance."""
    n = d.shape[0]
    hops = np.zeros((n, n), dtype=np.int64)
    for a in range(n):
        for b in np.argsort(d[a], kind="stable").tolist():
            if b != a:
                hops[a, b] = hops[a, int(pred[a, b])] + 1
    return hops


# --------------------------------------------------------------------------- cyclic


class _WalkFollower(_Base):
    """Robots that follow a closed walk from a position on it."""

    STAY = 1.0  # s between "still here" visits of a robot parked on its one vertex

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.pos = [0] * self.k  # index into self.walk[r] of the current vertex
        self.walks: list[list[int]] = [[] for _ in range(self.k)]
        self.lead: list[list[int]] = [[] for _ in range(self.k)]  # path onto the walk
        self.hold = [0.0] * self.k  # wait before joining the walk

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        """On the lead path: its next vertex. On the walk (``pos`` indexes v): the next
        walk vertex, after the pending hold."""
        if self.lead[r]:
            return self.lead[r].pop(0), 0.0
        w = self.walks[r]
        if len(w) <= 1:
            return v, self.STAY  # a one-vertex region: stand on it
        wait, self.hold[r] = self.hold[r], 0.0
        self.pos[r] = (self.pos[r] + 1) % len(w)
        return w[self.pos[r]], wait


def _tour_for(graph: PatrolGraph, tour: Tour | None, seed: int = 0) -> Tour:
    return tour if tour is not None else solve_tsp(graph, seed=seed)


class Cyclic(_WalkFollower):
    """CGG (Chevaleyre 2004): every robot follows one shortest closed walk, from where it
    stands (its first occurrence on the walk), in the same direction."""

    name = "cgg"

    def __init__(self, tour: Tour | None = None) -> None:
        self.tour = tour

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.tour = _tour_for(graph, self.tour)
        w = self.tour.walk.tolist()
        first: dict[int, int] = {}
        for i, x in enumerate(w):
            first.setdefault(x, i)
        for r, s in enumerate(np.asarray(starts).tolist()):
            self.walks[r] = w
            self.pos[r] = first[s]


class STPGraph(_WalkFollower):
    """STP on the graph (the dissertation's Part I idea): CGG's walk, with the robots
    placed exactly len/k apart in time by the bottleneck matching of
    :func:`mjpatrol.area.placement.min_path_match`; after a death, strategy ``a`` re-runs
    it from where the survivors are, strategy ``b`` respaces them by waiting only
    (:func:`mjpatrol.area.reorganize.respace_waits`). Once every robot patrols, two robots
    that would cross one edge in opposite directions exchange roles instead
    (:mod:`mjpatrol.graph.exchange`; ``exchange=False``: they pass). A robot that arrives
    later than its role says (an interference penalty held it up) tells the others, who
    wait as long at their next vertex, so the roles stay len/k apart and paired."""

    name = "stp"

    def __init__(
        self, tour: Tour | None = None, death_strategy: str = "a", exchange: bool = True
    ) -> None:
        if death_strategy not in ("a", "b", "none"):
            raise UserError(f"death strategy {death_strategy!r}", "use a, b or none")
        self.tour = tour
        self.strategy = death_strategy
        self.exchange = exchange

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        self.tour = _tour_for(graph, self.tour)
        cl = metric_closure(graph)
        self.d, self.pred = cl.dist, cl.pred
        self.w = self.tour.walk.tolist()
        self.off = self.tour.offsets / speed  # seconds along the walk
        self.C = self.tour.length / speed
        self.alive = [True] * self.k
        self.next_arrival = [(int(s), 0.0, -1) for s in np.asarray(starts).tolist()]
        self.bottleneck = 0.0
        self.patrol_start = 0.0
        self.role = list(range(self.k))  # the role each robot plays (exchange)
        self.exchanges = 0
        self._pairs: dict[tuple[int, int], Partner] = {}
        self._phase: dict[int, float] = {}
        self._start: dict[int, float] = {}  # role -> when it patrols (exchanges from then)
        self.owed = [0.0] * self.k  # wait owed to a late robot's delay (exchange)
        self.depart: list[float | None] = [None] * self.k  # planned patrol start (exchange)
        self.moving = [
            (int(s), int(s), 0.0) for s in np.asarray(starts).tolist()
        ]  # (u, v, leave u)
        self._place(list(range(self.k)), [int(s) for s in np.asarray(starts)], 0.0, [0.0] * self.k)
        self.first_patrol_start = self.patrol_start  # later placements (deaths) move it

    def _path(self, a: int, b: int) -> list[int]:
        p = [b]
        while p[-1] != a:
            p.append(int(self.pred[a, p[-1]]))
        return p[::-1][1:]

    def _place(self, robots: list[int], at: list[int], t: float, ready: list[float]) -> None:
        """Min_Path_Match from vertices ``at`` (reached at times ``ready``) at time t."""
        m = len(robots)
        if m == 0:
            return
        L = len(self.w)
        dist = self.d[np.asarray(at)][:, self.w] / self.speed + (np.asarray(ready) - t)[:, None]
        if m > L:
            raise UserError(f"{m} robots for a walk of {L} positions", "use fewer robots")
        # with the exchange, no two robots wait for the start at one vertex (two entries
        # of a vertex the walk passes twice) while some phase keeps them apart
        cells = np.asarray(self.w) if self.exchange else None
        match = min_path_match(dist, self.off, self.C, m, "exact", cells=cells)
        p, a, goals, wait = match.phase_index, match.assignment, match.goals, match.wait
        T0 = t + a.bottleneck
        self.bottleneck, self.patrol_start = a.bottleneck, T0
        leave = {}
        for i, r in enumerate(robots):
            slot = int(a.cols[i])
            gi = int(goals[p, slot])
            self.lead[r] = self._path(at[i], self.w[gi])
            arrive_goal = t + dist[i, gi]
            self.walks[r] = self.w
            self.pos[r] = gi
            # at T0 + wait the robot leaves its goal: all are then len/m apart
            self.hold[r] = (T0 - arrive_goal) + float(wait[p, slot])
            leave[r] = (T0 + float(wait[p, slot]), gi)
        self._roles_from(leave)

    def _roles_from(self, leave: dict[int, tuple[float, int]]) -> None:
        """Every robot plays its own role again, leaving walk index gi at time D
        (``leave[r] = (D, gi)``); the exchange pairs of those roles, each pair from when
        both its roles patrol."""
        for r, (D, _) in leave.items():
            self.role[r] = r
            self.owed[r] = 0.0
            self.depart[r] = D if self.exchange else None
        self._phase = {r: D - float(self.off[gi]) for r, (D, gi) in leave.items()}
        self._start = {r: D for r, (D, _) in leave.items()}
        self._pairs = walk_exchanges(self.w, self.off, self.C, self._phase) if self.exchange else {}

    def _keep_time(self, r: int, t: float) -> None:
        """Robot r, on the walk at time t: a robot behind its role's time (an interference
        penalty held it up) makes every other robot wait as long (at its next vertex, or
        later at its start), so the roles stay len/k apart and their pairs hold."""
        D = self.depart[r]
        if D is not None:  # at its start vertex: stand until the planned start
            self.depart[r] = None
            late = t - D
            self.hold[r] = max(D - t, 0.0) + self.owed[r]
        else:
            late = t - self.next_arrival[r][1]
            self.hold[r] += self.owed[r]
        self.owed[r] = 0.0
        if late > EPS:
            self._start = {m: s + late for m, s in self._start.items()}
            for j in range(self.k):
                if j == r or not self.alive[j]:
                    continue
                dj = self.depart[j]
                if dj is not None:
                    self.depart[j] = dj + late
                else:
                    self.owed[j] += late

    def _exchange(self, r: int, v: int, t: float) -> float:
        """Take over partner roles while robot r's next traversal is paired (exchange):
        the wait at v before the role it then plays goes on (0: none)."""
        start = self._start
        if not self._pairs or t < start.get(self.role[r], math.inf) - EPS or self.lead[r]:
            return 0.0
        L = len(self.w)
        wait = 0.0
        for _ in range(L):
            p = self._pairs.get((self.role[r], self.pos[r]))
            if p is None or t + wait + p.delta < start.get(p.partner_role, math.inf) - EPS:
                break
            if p.through and not self._first_holds(p, t + wait):
                break  # through a stand-in: where its first pair holds, on both sides
            # after a stand-in, only an exchange through it (a negative wait) goes on now
            if (wait > EPS and p.wait > -EPS) or wait + p.wait < -EPS:
                break
            self.role[r], self.pos[r] = p.partner_role, (p.partner_index + 1) % L
            self.exchanges += 1
            wait += p.wait
        return max(wait, 0.0)

    def _first_holds(self, p: Partner, t: float) -> bool:
        """Does the stand-in's first exchange of ``p`` (an exchange through a stand-in,
        whose traversal starts at t) hold: both its roles patrol by their traversals?"""
        a = t - p.since
        return a >= self._start[p.via[0]] - EPS and a + p.lag >= self._start[p.via[1]] - EPS

    def arrive(self, r: int, v: int, t: float) -> tuple[int, float]:
        if self.exchange and not self.lead[r]:
            self._keep_time(r, t)
        if self._pairs and self.hold[r] > EPS and not self.lead[r]:
            # stand out the hold, so that the move after it is checked when it starts
            stand, self.hold[r] = self.hold[r], 0.0
            self.next_arrival[r] = (v, t + stand, -1)
            self.moving[r] = (v, v, t)
            return v, stand
        stand = self._exchange(r, v, t)
        if stand > 0.0:
            self.next_arrival[r] = (v, t + stand, -1)
            self.moving[r] = (v, v, t)
            return v, stand
        on_lead = bool(self.lead[r])
        nxt, wait = super().arrive(r, v, t)
        if on_lead and self.exchange:
            wait = self._follow_wait(r, v, nxt, t)
        ni = self.pos[r] if not self.lead[r] and nxt != v else -1
        if self.lead[r] or ni < 0 or self.w[ni] != nxt:
            ni = -1
        self.next_arrival[r] = (nxt, t + wait + self.d[v, nxt] / self.speed, ni)
        self.moving[r] = (v, nxt, t + wait)
        return nxt, wait

    def _follow_wait(self, r: int, v: int, nxt: int, t: float) -> float:
        """On its way onto the walk, robot r does not enter the edge v -> nxt behind
        another robot still on it (their announced moves): it waits at v until that one
        arrives (the patrol start then waits for r: :meth:`_keep_time`)."""
        t0 = t
        for j in range(self.k):
            if j == r or not self.alive[j]:
                continue
            a, b, dep = self.moving[j]
            arr = self.next_arrival[j][1]
            if a == v and b == nxt and dep <= t0 + EPS and arr > t0 + EPS:
                t0 = arr + EPS
        return t0 - t

    def died(self, r: int, t: float) -> None:
        self.alive[r] = False
        surv = [j for j in range(self.k) if self.alive[j]]
        if self.strategy == "none" or not surv:
            # the pairs of the survivors' roles stay as matched; the dead role's go (also
            # as the stand-in's first role of a chain through it)
            live = {self.role[j] for j in surv}
            self._pairs = {
                key: p
                for key, p in self._pairs.items()
                if key[0] in live and p.partner_role in live and all(m in live for m in p.via)
            }
            return
        if self.strategy == "a" or any(
            self.lead[j] or self.hold[j] or self.next_arrival[j][2] < 0 for j in surv
        ):
            # Initialization again, from the vertex each survivor reaches next
            at = [self.next_arrival[j][0] for j in surv]
            ready = [max(self.next_arrival[j][1], t) for j in surv]
            for j in surv:
                self.lead[j] = []
                self.hold[j] = 0.0
            self._place(surv, at, t, ready)
            return
        # b: virtual walk coordinates (seconds along the walk) at time t; waits only
        x = [self.off[ni] - (ta - t) for _, ta, ni in (self.next_arrival[j] for j in surv)]
        waits, _ = respace_waits(np.asarray(x), self.C)
        leave = {}
        for j, wj in zip(surv, waits.tolist()):
            self.hold[j] = wj
            _, ta, ni = self.next_arrival[j]
            leave[j] = (ta + wj, ni)
        self._roles_from(leave)


class Partition(_WalkFollower):
    """``msp-mjpatrol``: this project's own partition in the spirit of MSP (Portugal &
    Rocha 2010): the graph cut into k connected regions of balanced size (region growing,
    :func:`partition_regions`, not MSP's multilevel partitioning), one closed walk per
    region, one robot per region (bottleneck assignment of robots to regions by travel
    distance). patrolling_sim's MSP reads precomputed route files instead (:class:`MSPRoutes`)."""

    name = "msp-mjpatrol"

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)
        cl = metric_closure(graph)
        d, pred = cl.dist, cl.pred
        regions = partition_regions(graph, self.k, d)
        self.regions = regions
        tours = [_region_tour(graph, reg, d, pred) for reg in regions]
        starts = np.asarray(starts)
        W = np.array([[d[s, reg].min() for reg in regions] for s in starts])
        a = bottleneck_assignment(W)
        for r in range(self.k):
            reg = regions[int(a.cols[r])]
            walk = tours[int(a.cols[r])]
            s = int(starts[r])
            entry = int(reg[np.argmin(d[s, reg])])
            p = [entry]
            while p[-1] != s:
                p.append(int(pred[s, p[-1]]))
            self.lead[r] = p[::-1][1:]
            self.walks[r] = walk
            self.pos[r] = walk.index(entry)


class MSPRoutes(_WalkFollower):
    """``msp``: patrolling_sim's MSP (``MSP_Agent``, master 560839a): robot r reads route
    file ``MSP/MAP/MAP_k_r`` (:func:`mjpatrol.graph.io.read_msp_routes`: a closed vertex
    sequence r_0 .. r_m = r_0) and goes to r_1, r_2, ..., r_m, r_1, ... (``i_vertex``
    wraps to 1). From a start off r_1 it walks the shortest graph path there (patrolling_sim
    sends r_1 to move_base directly). Only maps whose route files fit the graph can run."""

    name = "msp"

    def reset(
        self, graph: PatrolGraph, starts: np.ndarray, speed: float, rng: np.random.Generator
    ) -> None:
        super().reset(graph, starts, speed, rng)

        routes = read_msp_routes(graph, self.k)
        pred = metric_closure(graph).pred
        for r, s in enumerate(np.asarray(starts).tolist()):
            walk = routes[r][1:]
            p = [walk[0]]
            while p[-1] != s:
                p.append(int(pred[s, p[-1]]))
            self.lead[r] = p[::-1][1:]
            self.walks[r] = walk
            self.pos[r] = 0


def partition_regions(graph: PatrolGraph, k: int, d: np.ndarray) -> list[np.ndarray]:
    """k connected regions grown at once from k far-apart seeds (farthest-point
    seeding), each step growing the region of least total edge length by its nearest
    unclaimed neighbour; a simple stand-in for MSP's multilevel (METIS) partitioning."""
    n = graph.n
    k = min(k, n)
    seeds = [int(np.argmax(d[0]))]
    while len(seeds) < k:
        seeds.append(int(np.argmax(d[seeds].min(axis=0))))
    owner = -np.ones(n, np.int64)
    size = np.zeros(k)
    for i, s in enumerate(seeds):
        owner[s] = i
    nbh = graph.neighbours()
    nb, nl = nbh.ids, nbh.lengths
    remaining = n - k
    while remaining:
        best = None
        for i in np.argsort(size, kind="stable").tolist():
            cand = [
                (nl_, int(u))
                for x in np.flatnonzero(owner == i)
                for u, nl_ in zip(nb[x], nl[x])
                if owner[u] < 0
            ]
            if cand:
                best = (i, min(cand))
                break
        if best is None:
            break
        i, (w, u) = best
        owner[u] = i
        size[i] += w
        remaining -= 1
    return [np.flatnonzero(owner == i) for i in range(k)]


def _region_tour(graph: PatrolGraph, reg: np.ndarray, d: np.ndarray, pred: np.ndarray) -> list[int]:
    if reg.size == 1:
        return [int(reg[0])]
    sub = d[np.ix_(reg, reg)]
    order = improve(sub, list(range(reg.size)))
    return expand_walk(graph, reg[np.asarray(order)], pred, d).walk.tolist()


POLICIES = {
    "rr": RandomReactive,
    "cr": ConscientiousReactive,
    "hcr": HeuristicCR,
    "hpcc": HeuristicPathfinderCC,
    "cgg": Cyclic,
    "msp": MSPRoutes,
    "msp-mjpatrol": Partition,
    "gbs": GreedyBayesian,
    "sebs": StateExchangeBayesian,
    "cbls": ConcurrentBayesianLearning,
    "dtag": DTAGreedy,
    "dtap": DTAPartition,
    "stp": STPGraph,
}


def make_policy(
    name: str, tour: Tour | None = None, death_strategy: str = "a", exchange: bool = True
) -> Policy:
    if name not in POLICIES:
        raise UserError(f"unknown strategy {name!r}", f"choose one of {', '.join(POLICIES)}")
    cls = POLICIES[name]
    if cls is STPGraph:
        return STPGraph(tour, death_strategy, exchange)
    if cls is Cyclic:
        return Cyclic(tour)
    return cls()
