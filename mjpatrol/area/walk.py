"""Full coverage (issue 13): a closed covering walk through every free fine cell of a
component, grown from the Spanning-Tree Patrolling cycle by cheapest insertions.

Spanning-Tree Patrolling (:mod:`mjpatrol.area.stp`) covers only the complete 2D×2D blocks of
one coarse component. :func:`covering_walk` starts from that cycle (or from one cell where
a component has no complete block) and attaches every remaining cell of the component,
always taking the cheapest of two insertions per newly covered cell:

- **pair**: a walk move a→b whose side square holds two uncovered cells u~a, v~b becomes
  a→u→v→b. It adds 2 cells for c(a→u) + c(u→v) + c(v→b) − c(a→b), 2 moves when costs are
  uniform: the walk stays Hamiltonian (no cell repeats). Chained, pairs sweep 2-wide
  corridors and open space at no overhead.
- **excursion**: a walk cell a with an uncovered neighbour u gets a→u→a after it; 1 cell for
  c(a→u) + c(u→a), so a is visited once more. Dead ends and 1-wide corridors need them.

Candidates sit in one heap keyed by added cost per added cell (ties first-in first-out);
an entry is checked when popped (its move still exists, its cells still uncovered), so
the loop is O(n log n) for n cells. Every uncovered cell next to the walk always has an
excursion candidate, so the walk ends covering the whole 4-connected component, and it
keeps every cell (and move) of the seed cycle: never fewer cells than ``stc``.

What is exact and what is heuristic: the coverage is exact (every cell of the component;
tests compare with an independent flood fill); the cost is heuristic. Its quality is
measured against the lower bound sum over cells of the cheapest move out of the cell
(:func:`lower_bound`) in ``mjpatrol bench plan`` and against the exact optimal closed
covering walk by brute force on small grids (:func:`optimal_walk_cost`, tests).

A walk is a :class:`~mjpatrol.area.types.Cycle` whose cells may repeat (``direction``
"walk"); all executors take it as a cycle of positions.
"""

from __future__ import annotations

import heapq
import itertools

import numpy as np

from .terrain import move_mask
from .types import STEPS, Cycle

_PAIR, _EXCURSION = 0, 1


def _neighbour_offsets(width: int) -> list[int]:
    return [int(dr * width + dc) for dr, dc in STEPS]


def _direction(a: int, b: int, width: int) -> int:
    d = b - a
    return {-width: 0, 1: 1, width: 2, -1: 3}[d]


def covering_walk(free: np.ndarray, costs: np.ndarray, target: np.ndarray,
                  seed: Cycle | None = None) -> Cycle:
    """A closed walk covering every cell of ``target`` (one 4-connected set of free cells).

    Args:
        free: ``(H, W)`` free fine cells.
        costs: ``(4, H, W)`` directional move times.
        target: ``(H, W)`` bool, the cells to cover; must be 4-connected and free.
        seed: a closed walk inside ``target`` to grow from (the STC cycle); None: start at
            the first target cell in raster order.

    Returns:
        The walk as a :class:`Cycle` (direction ``"walk"``, ``tree`` from the seed); it
        starts at the seed's first cell. Moves are legal: between 4-neighbours, both free.
    """
    free = np.asarray(free, dtype=bool)
    target = np.asarray(target, dtype=bool) & free
    h, w = free.shape
    off = _neighbour_offsets(w)
    ok = move_mask(free)
    # a move from x in direction d is usable iff it joins two target cells
    ok_t = [(ok[d] & np.roll(target, -int(STEPS[d][0] * w + STEPS[d][1]))
             .reshape(h, w) & target).ravel().tolist() for d in range(4)]
    cf = [costs[d].ravel().tolist() for d in range(4)]
    covered = bytearray(h * w)
    if seed is not None and len(seed):
        cell = (seed.cells[:, 0].astype(np.int64) * w + seed.cells[:, 1]).tolist()
    else:
        cell = [int(np.flatnonzero(target.ravel())[0])]
    for x in cell:
        covered[x] = 1
    n0 = len(cell)
    nxt = list(range(1, n0)) + [0]
    heap: list = []
    tick = itertools.count()

    def push_pairs(i: int) -> None:
        a, b = cell[i], cell[nxt[i]]
        if a == b:
            return
        d = _direction(a, b, w)
        for p in ((d + 1) % 4, (d + 3) % 4):
            if not (ok_t[p][a] and ok_t[p][b]):
                continue
            u, v = a + off[p], b + off[p]
            if covered[u] or covered[v]:
                continue
            add = cf[p][a] + cf[d][u] + cf[(p + 2) % 4][v] - cf[d][a]
            heapq.heappush(heap, (add / 2.0, next(tick), _PAIR, i, p, b))

    def push_excursions(i: int) -> None:
        a = cell[i]
        for q in range(4):
            if ok_t[q][a] and not covered[a + off[q]]:
                u = a + off[q]
                heapq.heappush(heap, (cf[q][a] + cf[(q + 2) % 4][u], next(tick), _EXCURSION,
                                      i, q, -1))

    for i in range(n0):
        if n0 > 1:
            push_pairs(i)
        push_excursions(i)
    while heap:
        _, _, kind, i, p, b = heapq.heappop(heap)
        a = cell[i]
        u = a + off[p]
        if kind == _PAIR:
            j = nxt[i]
            if cell[j] != b:
                continue  # the move a→b was replaced since
            v = b + off[p]
            if covered[u] or covered[v]:
                continue
            nu, nv = len(cell), len(cell) + 1
            cell += [u, v]
            nxt[i] = nu
            nxt += [nv, j]
            covered[u] = covered[v] = 1
            for e in (i, nu, nv):
                push_pairs(e)
            push_excursions(nu)
            push_excursions(nv)
        else:
            if covered[u]:
                continue
            covered[u] = 1
            if len(cell) == 1:  # a one-cell walk: a→u→a is the whole walk
                cell.append(u)
                nxt[0] = 1
                nxt.append(0)
                push_pairs(0)
                push_pairs(1)
                push_excursions(1)
                continue
            j = nxt[i]
            nu, na = len(cell), len(cell) + 1
            cell += [u, a]
            nxt[i] = nu
            nxt += [na, j]
            for e in (i, nu, na):
                push_pairs(e)
            push_excursions(nu)
    order = np.empty(len(cell), dtype=np.int64)
    x = 0
    for m in range(len(cell)):
        order[m] = cell[x]
        x = nxt[x]
    return walk_from_cells(np.stack(np.divmod(order, w), axis=1), costs,
                           tree=None if seed is None else seed.tree)


def walk_from_cells(cells: np.ndarray, costs: np.ndarray, tree=None) -> Cycle:
    """A closed walk ``cells`` (n, 2) as a :class:`Cycle` with its directional move costs
    (a one-cell walk costs 0)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 1:
        return Cycle(cells=cells, edge_cost=np.zeros(1), direction="walk", tree=tree)
    nxt = np.roll(cells, -1, axis=0)
    step = nxt - cells
    match = np.all(step[:, None, :] == STEPS[None, :, :], axis=2)
    if not (match.sum(axis=1) == 1).all():
        raise ValueError("walk is not 4-connected")
    d = np.argmax(match, axis=1)
    return Cycle(cells=cells, edge_cost=costs[d, cells[:, 0], cells[:, 1]].astype(float),
                 direction="walk", tree=tree)


def is_valid_walk(cells: np.ndarray, free: np.ndarray) -> bool:
    """Closed, every move between 4-neighbouring free cells (cells may repeat)."""
    cells = np.asarray(cells)
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.shape[0] == 0:
        return False
    h, w = free.shape
    if not ((cells >= 0) & (cells < [h, w])).all():
        return False
    if not free[cells[:, 0], cells[:, 1]].all():
        return False
    if cells.shape[0] == 1:
        return True
    steps = np.roll(cells, -1, axis=0) - cells
    return bool((np.abs(steps).sum(axis=1) == 1).all())


def lower_bound(costs: np.ndarray, free: np.ndarray, cells: np.ndarray) -> float:
    """A lower bound on any closed walk covering ``cells`` (a mask or (n, 2)): each covered
    cell must be left at least once, so the walk costs at least the sum over cells of the
    cheapest legal move out of it."""
    mask = np.zeros(free.shape, dtype=bool)
    if np.asarray(cells).dtype == bool:
        mask = np.asarray(cells, dtype=bool)
    else:
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        mask[rc[:, 0], rc[:, 1]] = True
    if mask.sum() <= 1:
        return 0.0
    ok = move_mask(free & mask)
    cheapest = np.where(ok, costs, np.inf).min(axis=0)
    return float(cheapest[mask].sum())


def optimal_walk_cost(free: np.ndarray, costs: np.ndarray, target: np.ndarray) -> float:
    """The exact cheapest closed walk covering every cell of ``target`` (brute force).

    A closed covering walk is a cyclic order of the cells joined by shortest paths, so its
    optimum is the asymmetric TSP on the shortest-path metric (any walk visits the cells in
    some first-visit order, and replacing each piece by a shortest path is no dearer).
    Held–Karp dynamic programming over subsets: O(2^n n^2), for n up to about 14 cells.
    Moves may use free cells outside ``target``.
    """
    from .placement import grid_graph, shortest_paths

    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    ids = np.flatnonzero(np.asarray(target, dtype=bool).ravel())
    n = ids.size
    if n <= 1:
        return 0.0
    dist = shortest_paths(grid_graph(free, costs), ids)[0][:, ids]
    full = (1 << n) - 1
    best = np.full((1 << n, n), np.inf)
    best[1, 0] = 0.0  # start at cell 0 (a closed walk can be rotated to start anywhere)
    masks = np.arange(1 << n)
    pop = np.zeros(1 << n, dtype=np.int64)
    for j in range(n):
        pop += (masks >> j) & 1
    for size in range(1, n):
        for m in masks[(pop == size) & (masks & 1 > 0)]:
            row = best[m]
            if not np.isfinite(row).any():
                continue
            # extend to every cell j not yet in m
            cand = (row[:, None] + dist).min(axis=0)
            for j in range(1, n):
                if not m >> j & 1:
                    m2 = m | (1 << j)
                    if cand[j] < best[m2, j]:
                        best[m2, j] = cand[j]
    # note: cand uses min over all last cells i in m, so best[m2, j] is exact
    return float((best[full] + dist[:, 0]).min())
