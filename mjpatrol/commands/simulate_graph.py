"""``mjpatrol simulate graph``: the field's graph-patrol strategies (and STP) on a
patrolling_sim patrol graph, measured with the same metrics (docs/baselines.md)."""

from __future__ import annotations

import argparse
import math

from .output import add_json_argument, emit_json

HELP = "run a graph-patrol strategy (RR, CR, ..., CGG, STP) on a patrolling_sim graph"


def configure(parser: argparse.ArgumentParser) -> None:
    from ..graph.run import ALL_STRATEGIES

    parser.add_argument("map", metavar="MAP",
                        help="bundled map name (e.g. DIAG_labs), a .graph file (its .yaml "
                        "beside it gives the origin and the free-space check), or with "
                        "--grid-spacing a map YAML")
    parser.add_argument("--grid-spacing", type=float, default=None, metavar="M",
                        help="patrol a graph built from the map's free cells instead: one "
                        "vertex per free M x M block, 4-connected")
    parser.add_argument("--strategy", choices=ALL_STRATEGIES, required=True,
                        help="rr cr hcr hpcc cgg msp gbs sebs cbls dtag dtap stp, or stp-grid "
                        "(the area planner on the map, read at the graph's vertices)")
    parser.add_argument("--robots", type=int, required=True, metavar="K")
    parser.add_argument("--starts", metavar="v1,v2,...",
                        help="start vertex of each robot (default: K distinct seeded ones)")
    parser.add_argument("--duration", type=float, required=True, metavar="T",
                        help="simulated seconds")
    parser.add_argument("--speed", type=float, default=1.0, metavar="V",
                        help="robot speed in m/s (default 1)")
    parser.add_argument("--kill", action="append", default=[], metavar="ID@T",
                        help="robot ID dies at time T (repeatable)")
    parser.add_argument("--death-strategy", choices=("a", "b", "none"), default="a",
                        help="stp after a death: a = re-run the placement, b = wait-only "
                        "respacing, none = carry on (default a)")
    parser.add_argument("--interference", action="store_true",
                        help="count interferences as patrolling_sim does")
    parser.add_argument("--wait-penalty", type=float, default=0.0, metavar="S",
                        help="with --interference: seconds the robot that counts one waits")
    parser.add_argument("--warmup", type=float, default=None, metavar="S",
                        help="seconds left out of the metrics (default: one tour time, at "
                        "most T/2; for stp not before its patrol starts)")
    parser.add_argument("--tool-size", type=float, default=0.5,
                        help="stp-grid: fine cell side in metres (default 0.5)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the default starts and of random choices")
    add_json_argument(parser, "the results", "docs/baselines.md")
    parser.add_argument("--plot", metavar="PNG", help="save the map, graph and per-vertex "
                        "worst idleness (PNG)")


def parse_kill(text: str) -> tuple[int, float]:
    from ..errors import UserError

    try:
        rid, t = text.split("@")
        robot, time = int(rid), float(t)
    except ValueError as err:
        raise UserError(f"--kill {text!r} is not ID@T", "write e.g. --kill 2@1500") from err
    if not math.isfinite(time):
        raise UserError(f"--kill {text}: time is not finite", "give a time in seconds")
    return robot, time


def parse_starts(text: str) -> list[int]:
    from ..errors import UserError

    try:
        return [int(x) for x in text.split(",") if x.strip() != ""]
    except ValueError as err:
        raise UserError(f"--starts {text!r} is not a list of vertex ids",
                        "write e.g. --starts 0,5,9") from err


def _grid_graph(source: str, spacing: float):
    """A graph from a map YAML (or a bundled map's) free cells at ``spacing`` metres."""
    from pathlib import Path

    from ..errors import UserError
    from ..graph.io import graph_from_grid, read_map_image
    from ..paths import MAPS_DIR

    if not (spacing > 0 and math.isfinite(spacing)):
        raise UserError(f"--grid-spacing {spacing:g}", "give a spacing > 0 in metres")
    p = Path(source)
    yaml = p if p.suffix in (".yaml", ".yml") else MAPS_DIR / source / f"{source}.yaml"
    if not yaml.exists():
        raise UserError(f"no map YAML {str(yaml)!r}", "give a map_server YAML or a bundled "
                        "map name with --grid-spacing")
    image = read_map_image(yaml)
    return graph_from_grid(image.free, image.resolution, image.origin, spacing,
                           name=f"{image.name}@{spacing:g}m"), image


def _text(res: dict) -> str:
    m = res["metrics"]
    tl = res["tour_length"]
    lines = [
        f"{res['strategy']} on {res['graph']} ({res['vertices']} vertices): {res['robots']} "
        f"robots at {res['speed']:g} m/s for {res['duration']:g} s (metrics after "
        f"{res['warmup']:.6g} s)" + (f", tour {tl:.6g} m" if tl else ""),
        f"  idleness (patrolling_sim): avg {m['idleness_avg']} max {m['idleness_max']} s; "
        f"over time (SimPatrol) avg {m['idleness_time_avg']} max {m['idleness_time_max']}",
        f"  bounds on the worst idleness: any strategy {res['lower_bound']:.6g} s, one "
        f"common cycle {res['cycle_bound']:.6g} s; interference {m['interference']}",
    ]
    if "metrics_after_death" in res:
        a = res["metrics_after_death"]
        lines.append(f"  after the death ({res['survivors']} left): idleness max "
                     f"{a['idleness_max']} s, over time max {a['idleness_time_max']} s, "
                     f"unrevisited {a['n_unrevisited']} (one cycle: {a['cycle_bound']:.6g} s)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import UserError
    from ..graph.io import load_map_graph
    from ..graph.run import simulate

    for name in ("duration", "speed"):
        v = getattr(args, name)
        if not (v > 0 and math.isfinite(v)):
            raise UserError(f"--{name} {v:g}", f"give a finite --{name} > 0")
    if not (args.wait_penalty >= 0 and math.isfinite(args.wait_penalty)):
        raise UserError(f"--wait-penalty {args.wait_penalty:g}", "give a penalty >= 0 s")
    if args.robots < 1:
        raise UserError(f"--robots {args.robots}", "give --robots K >= 1")
    for path in (args.plot, args.json if args.json not in (None, "-") else None):
        if path and not Path(path).resolve().parent.is_dir():
            raise UserError(f"cannot write {path!r}: its folder does not exist",
                            "create the folder or choose another path")
    if args.plot and not args.plot.lower().endswith(".png"):
        raise UserError(f"--plot {args.plot!r} is not a .png path", "give a PNG file name")
    kills = [parse_kill(s) for s in args.kill]
    starts = parse_starts(args.starts) if args.starts else None
    if args.grid_spacing is not None:
        graph, image = _grid_graph(args.map, args.grid_spacing)
    else:
        graph, image = load_map_graph(args.map)
    yaml = None
    if args.strategy == "stp-grid":
        p = Path(args.map)
        from ..paths import MAPS_DIR

        yaml = p.with_suffix(".yaml") if p.suffix in (".graph", ".yaml") else \
            MAPS_DIR / args.map / f"{args.map}.yaml"
    res, log = simulate(graph, args.strategy, args.robots, args.duration, starts=starts,
                        speed=args.speed, kills=kills, interference=args.interference,
                        wait_penalty=args.wait_penalty, seed=args.seed, warmup=args.warmup,
                        death_strategy=args.death_strategy, tool_size=args.tool_size,
                        map_yaml=yaml)
    if args.json:
        emit_json(res, args.json)
    if args.json != "-":
        print(_text(res))
    if args.plot:
        from ..plots.graph import plot_graph_run

        plot_graph_run(graph, image, log, res, args.plot)
        if args.json != "-":
            print(f"plot: {args.plot}")
    return 0
