"""``mjpatrol bench plan``: area-planner speed against bare scipy baselines, same run."""

from __future__ import annotations

import argparse
import time

from .validate import positive_int, seed

HELP = "benchmark the area planner (Generate_Cycle, Initialization, bottleneck assignment)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=positive_int(100), default=3,
                        help="timed repetitions per row; the best (minimum) is reported")
    parser.add_argument("--seed", type=seed(), default=0, help="seed of the random instances")
    parser.add_argument("--cycle-size", type=positive_int(100_000), default=1024,
                        help="fine grid side for Generate_Cycle (default 1024)")
    parser.add_argument("--init-size", type=positive_int(100_000), default=256,
                        help="fine grid side for Initialization (default 256)")
    parser.add_argument("--init-robots", type=positive_int(100_000), default=64)
    parser.add_argument("--assign-k", type=positive_int(1_000_000), default=1000)


def best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def row(name: str, ours: float, base: float | None, base_name: str, target: str,
        ok: bool) -> str:
    ratio = f"{ours / base:6.2f}x {base_name} ({base:.3f} s)" if base else ""
    return f"{name:<44} {ours:8.3f} s  {ratio:<44} target {target:<10} " \
           f"{'PASS' if ok else 'MISS'}"


def bench_cycle(n: int, seed: int, repeats: int) -> str:
    import numpy as np
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    from ..area import stp
    from ..area.grid import decompose
    from ..area.types import AreaMap

    rng = np.random.default_rng(seed)
    costs = rng.uniform(0.5, 2.0, (4, n, n))
    decomp = decompose(AreaMap(np.ones((n, n), bool)))
    u, v, kind = stp.coarse_edges(decomp.blocks)
    graphs = []
    for world in stp.WORLDS:  # the same coarse graph, positive weights, built untimed
        w = stp.edge_weights(costs, world, u, kind, n // 2)
        graphs.append(csr_matrix((w - w.min() + 1.0, (u, v)), shape=(decomp.blocks.size,) * 2))
    base = best_time(lambda: [minimum_spanning_tree(g) for g in graphs], repeats)
    ours = best_time(lambda: stp.generate_cycle(decomp, costs), repeats)
    return row(f"Generate_Cycle {n}x{n} random costs", ours, base, "2 bare MSTs", "<= 3x",
               ours <= 3 * base)


def bench_init(n: int, k: int, seed: int, repeats: int) -> list[str]:
    import numpy as np

    from ..area import placement as pl
    from ..area.stp import generate_cycle

    out = []
    rng = np.random.default_rng(seed)
    free = np.ones((n, n), bool)
    for label, costs in (("uniform", np.ones((4, n, n))),
                         ("random", rng.uniform(0.5, 2.0, (4, n, n)))):
        cycle = generate_cycle(free, costs)
        starts = pl.random_starts(free, k, seed)
        graph = pl.grid_graph(free, costs)
        src = starts[:, 0] * n + starts[:, 1]
        base = best_time(lambda g=graph, s=src: pl.shortest_paths(g, s), repeats)
        # ours builds its own directed grid graph: timed in full
        ours = best_time(lambda c=costs, cy=cycle, s=starts: pl.initialization(free, c, cy, s),
                         repeats)
        out.append(row(f"Initialization K={k} {n}x{n} {label} costs", ours, base,
                       f"bare {k}-source Dijkstra", "<= 2 s", ours <= 2.0))
    return out


def bench_assign(k: int, seed: int, repeats: int) -> str:
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    from ..area.placement import bottleneck_assignment

    W = np.random.default_rng(seed).random((k, k))
    base = best_time(lambda: linear_sum_assignment(W), repeats)
    ours = best_time(lambda: bottleneck_assignment(W), repeats)
    return row(f"bottleneck assignment K={k} (uniform random)", ours, base,
               "bare min-sum LSA", "<= 0.2 s", ours <= 0.2)


def run(args: argparse.Namespace) -> int:
    import os

    print(f"mjpatrol bench plan: best of {args.repeats}, seed {args.seed}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(bench_cycle(args.cycle_size, args.seed, args.repeats), flush=True)
    for line in bench_init(args.init_size, args.init_robots, args.seed, args.repeats):
        print(line, flush=True)
    print(bench_assign(args.assign_k, args.seed, args.repeats), flush=True)
    return 0
