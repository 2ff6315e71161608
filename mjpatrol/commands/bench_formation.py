"""``mjpatrol bench formation``: how fast formations run, one function per section.

Kinematic section (:func:`kinematic_section`, measured in this run):

- the engine with 3 robots (the triangle), the synthetic camera on both followers every
  frame, 10 Hz control, 20 % motion noise, for each controller; simulated seconds per
  wall second (and per CPU second of this process: on a loaded shared machine the CPU
  figure is what an idle machine's wall time would give). Target: >= 5,000x real time
  for the visual controller (the camera every frame).
- baseline: the bare motion of the same 3 unicycles (first-order lag + exact arcs, true
  pose and odometry, no sensing, no control), the least any step can cost in Python.

A physics section (3 AIBOs, head cameras, OpenCV, gait) is a second function in
:data:`SECTIONS`, added by the MuJoCo half of issue 11.
"""

from __future__ import annotations

import argparse
import math
import os
import time

HELP = "benchmark formation engines (kinematic: 3 robots with the synthetic camera)"
KINEMATIC_TARGET = 5000.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--section", choices=("all", *SECTIONS), default="all")
    parser.add_argument("--duration", type=float, default=300.0,
                        help="simulated seconds per kinematic run (300)")
    parser.add_argument("--repeat", type=int, default=3, help="best of N timings (3)")


def _best2(fn, repeat: int) -> tuple[float, float]:
    wall = cpu = math.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def _row(name: str, value: str, ratio: str, target: str, ok: bool | None) -> str:
    verdict = "" if ok is None else ("PASS" if ok else "MISS")
    return f"{name:<48} {value:>12} {ratio:>14} {target:>10} {verdict:>5}"


def bare_motion(n: int, steps: int, dt: float = 0.1, tau: float = 0.182) -> None:
    """The engine's motion update alone (kinematic baseline)."""
    a = math.exp(-dt / tau)
    k = tau * (1 - a) / dt
    poses = [[0.0, 0.0, 0.0] for _ in range(2 * n)]
    vel = [(0.0, 0.0)] * n
    cos, sin, pi, two_pi = math.cos, math.sin, math.pi, 2 * math.pi
    for step in range(steps):
        for i in range(n):
            vc, wc = 0.15, 0.1 * ((step // 50) % 3 - 1)
            v0, w0 = vel[i]
            vel[i] = (vc + (v0 - vc) * a, wc + (w0 - wc) * a)
            vm, wm = vc + (v0 - vc) * k, wc + (w0 - wc) * k
            for pose in (poses[2 * i], poses[2 * i + 1]):
                eth = wm * dt
                if -1e-9 < eth < 1e-9:
                    ex, ey = vm * dt, vm * dt * eth * 0.5
                else:
                    r = vm / wm
                    ex, ey = r * sin(eth), r * (1.0 - cos(eth))
                c, s = cos(pose[2]), sin(pose[2])
                pose[0] += c * ex - s * ey
                pose[1] += s * ex + c * ey
                pose[2] = (pose[2] + eth + pi) % two_pi - pi


def kinematic_section(args: argparse.Namespace) -> bool:
    """Print the kinematic rows; True when every target passed."""
    from ..formation.course import parse_course
    from ..formation.shape import triangle
    from ..sim.formation_kinematic import run_formation_kinematic

    f = triangle()
    course = parse_course("turn:30")
    T = args.duration
    steps = int(round(T / 0.1))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"kinematic formation engine: triangle (3 robots), course turn:30, {T:g} s "
          f"simulated, 10 Hz control, noise 20 %, best of {args.repeat} "
          f"(load average {load:.1f} on {os.cpu_count()} cores)")
    print(_row("row", "sim/wall", "ratio to bare", "target", None))
    w_bare, c_bare = _best2(lambda: bare_motion(3, steps), args.repeat)
    print(_row("bare motion of 3 unicycles (baseline)", f"{T / w_bare:.0f}x", "1.00x", "-",
               None))
    ok = True
    for ctl in ("visual", "communication", "multiplexing", "fusing", "adaptive"):
        w, c = _best2(lambda ctl=ctl: run_formation_kinematic(f, course, ctl, T, noise=20.0,
                                                              seed=0), args.repeat)
        target = ctl == "visual"
        passed = T / c >= KINEMATIC_TARGET if target else None
        print(_row(f"{ctl}: 3 robots + camera, wall", f"{T / w:.0f}x",
                   f"{w / w_bare:.1f}x slower", f">= {KINEMATIC_TARGET:.0f}x" if target
                   else "-", (T / w >= KINEMATIC_TARGET) if target else None))
        print(_row(f"{ctl}: 3 robots + camera, CPU", f"{T / c:.0f}x",
                   f"{c / c_bare:.1f}x slower", f">= {KINEMATIC_TARGET:.0f}x" if target
                   else "-", passed))
        if target:
            ok = ok and bool(passed)
    return ok


SECTIONS = {"kinematic": kinematic_section}


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and 1.0 <= args.duration <= 36000):
        from ..errors import UserError

        raise UserError(f"--duration {args.duration!r} is out of range",
                        "give 1..36000 simulated seconds")
    ok = True
    for name, fn in SECTIONS.items():
        if args.section in ("all", name):
            ok = fn(args) and ok
    return 0
