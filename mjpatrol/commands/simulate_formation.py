"""``mjpatrol simulate formation``: walk a formation (default the triangle of Fig 9.1) on a
course with one of the Chapter 9 controllers and report the followers' errors against
their ideal slots (ground truth). JSON schema: docs/formation-schema.md."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ..errors import UserError
from .output import add_json_argument, emit_json

HELP = "walk a formation (visual, communication, multiplexing, fusing, adaptive control)"
CONTROLLERS = ("visual", "communication", "multiplexing", "fusing", "adaptive")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", choices=CONTROLLERS, default="multiplexing")
    parser.add_argument("--course", default="turn:90", metavar="straight|turn:DEG|FILE",
                        help="straight, turn:DEG (20 s straight, turn in place, on) or a "
                             "course JSON file (docs/formations.md)")
    parser.add_argument("--formation", metavar="FILE",
                        help="formation JSON (default: the triangle of Fig 9.1, 0.6 m)")
    parser.add_argument("--noise", type=float, default=0.0, metavar="P",
                        help="motion noise level in percent (Chapter 9.3.2: 0, 20, 40)")
    parser.add_argument("--timeout", type=float, default=8.0, metavar="S",
                        help="open-loop period of multiplexing/fusing (s; the seed's 8)")
    parser.add_argument("--tolerance", type=float, default=0.05, metavar="M",
                        help="switch to communication within this distance of the slot (m)")
    parser.add_argument("--formation-tolerance", type=float, default=0.10, metavar="M",
                        help="'in formation' when the true error is at most this (m)")
    parser.add_argument("--latency", type=float, default=0.05, help="message latency (s)")
    parser.add_argument("--drop", type=float, default=0.0,
                        help="probability that a message is lost")
    parser.add_argument("--engine", choices=("kinematic", "mujoco"), default="kinematic")
    parser.add_argument("--duration", type=float, metavar="T",
                        help="simulated seconds (default: the course + 20 s; straight 40 s)")
    parser.add_argument("--seed", type=int, default=0)
    add_json_argument(parser, "the run", "docs/formation-schema.md")
    parser.add_argument("--plot", metavar="PNG",
                        help="trajectories, slots and error against time with modes shaded")
    parser.add_argument("--video", metavar="MP4", help="--engine mujoco: a follow-camera video")


def _number(value: float, name: str, lo: float, hi: float, lo_open: bool = False) -> float:
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise UserError(f"{name} {value!r} is out of range", f"give a number in {rng}")
    return value


def _output(path: str | None, name: str, suffixes: tuple[str, ...]) -> None:
    if path is None or path == "-":
        return
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UserError(f"{name} {path!r} should end in {' or '.join(suffixes)}",
                        f"e.g. {name} renders/formation{suffixes[0]}")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not os.access(parent, os.W_OK):
        raise UserError(f"cannot write {name} {path!r}", "choose a writable folder")
    if p.is_dir():
        raise UserError(f"{name} {path!r} is a folder", "give a file name")


def run(args: argparse.Namespace) -> int:
    from ..formation.combine import AdaptiveParams, SwitchParams
    from ..formation.course import parse_course
    from ..formation.metrics import formation_summary
    from ..formation.shape import load_formation, triangle

    _number(args.noise, "--noise", 0.0, 100.0)
    _number(args.timeout, "--timeout", 0.0, 600.0, lo_open=True)
    _number(args.tolerance, "--tolerance", 0.0, 1.0, lo_open=True)
    _number(args.formation_tolerance, "--formation-tolerance", 0.0, 5.0, lo_open=True)
    _number(args.latency, "--latency", 0.0, 5.0)
    _number(args.drop, "--drop", 0.0, 0.99)
    if args.duration is not None:
        _number(args.duration, "--duration", 0.0, 3600.0, lo_open=True)
    if args.json not in (None, "-"):
        _output(args.json, "--json", (".json",))
    _output(args.plot, "--plot", (".png", ".pdf", ".svg"))
    _output(args.video, "--video", (".mp4",))
    if args.video and args.engine != "mujoco":
        raise UserError("--video needs the physics engine", "add --engine mujoco")
    formation = load_formation(args.formation) if args.formation else triangle()
    course = parse_course(args.course)
    duration = args.duration
    if duration is None:
        duration = 40.0 if args.course == "straight" else course.nominal_duration() + 20.0
    switch = SwitchParams(tolerance=args.tolerance, timeout=args.timeout)
    adaptive = AdaptiveParams()
    common = dict(noise=args.noise, seed=args.seed, latency=args.latency, drop=args.drop,
                  switch=switch, adaptive=adaptive)
    if args.engine == "kinematic":
        from ..sim.formation_kinematic import run_formation_kinematic

        log = run_formation_kinematic(formation, course, args.controller, duration, **common)
    else:
        try:
            from ..sim.mujoco.formation import run_formation
        except ImportError as err:
            raise UserError("the physics formation engine is not available in this build",
                            "use --engine kinematic") from err
        log = run_formation(formation, course, args.controller, duration, video=args.video,
                            progress=sys.stderr.isatty(), **common)
    doc = formation_summary(log, engine=args.engine, seed=args.seed,
                            tolerance=args.formation_tolerance, noise=args.noise,
                            timeout=args.timeout, switch_tolerance=args.tolerance,
                            formation=formation.name)
    if doc["window"][0] > doc["window"][1]:
        raise UserError(f"the leader did not finish the course's turns within "
                        f"--duration {duration:g} s", "give a longer --duration")
    if args.plot:
        from ..plots.formation import formation_plot

        doc["plot"] = str(formation_plot(log, doc, args.plot))
    if args.video:
        doc["video"] = args.video
    if args.json is not None:
        emit_json(doc, args.json, indent=None if args.json == "-" else 1)
        if args.json == "-":
            return 0
    w0, w1 = doc["window"]
    print(f"{doc['controller']} on {doc['course']} ({args.engine}), noise {args.noise:g} %, "
          f"seed {args.seed}, window [{w0:.1f}, {w1:.1f}] s")
    for r in doc["followers"]:
        pv = "n/a" if r["patch_visible"] is None else f"{100 * r['patch_visible']:.0f} %"
        print(f"  follower {r['id']}: mean abs error {r['mean_abs_error']:.3f} m, "
              f"RMS {r['rms_error']:.3f} m, max {r['max_error']:.3f} m, in formation "
              f"{100 * r['time_in_formation']:.0f} %, patch visible {pv}, scanning "
              f"{r['scan_time']:.1f} s, {len(r['modes'])} mode runs, "
              f"{len(r['patch_losses'])} patch losses")
    if "plot" in doc:
        print(f"plot: {doc['plot']}")
    return 0
