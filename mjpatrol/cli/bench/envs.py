"""``mjpatrol bench envs``: steps per second of the environments (docs/envs.md), each
against a bare baseline timed in the same run: the same run without the environment.

- ``graph_patrol_v0``: agent steps (decisions) per second with the CR strategy as the
  agents' policy (:class:`mjpatrol.envs.strategies.StrategyPolicy`), against
  ``run_graph`` with the CR policy itself: the same decisions (the environment
  reproduces them), without the AEC stepping (both run the executor's
  :class:`~mjpatrol.graph.executor.GraphStepper`: the environment answers each decision,
  ``run_graph`` asks the policy).
- ``formation_v0`` (parallel, both followers agents) and ``FormationFollower-v0`` (one
  follower; the other multiplexing): control steps per second with a constant action,
  against the engine's own run of the same length in which the same followers are plain
  controllers commanding that action (camera on, as an agent's): the same work without
  stopping at every control step, the observation arrays and the API; kinematic and
  physics. A
  physics env reuses its scene between episodes; the baseline runs on a prebuilt scene
  too; scene building is not timed.
- ``SyncVectorEnv`` of 4 kinematic ``FormationFollower-v0``: steps of all 4 per second.

Times are best of ``--repeat`` (wall and CPU seconds of this process; on a loaded
shared machine the CPU figure is the fairer one). The environments run in the caller's
thread (no worker thread since the runs can be stepped from outside).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from mjpatrol.cli.bench.common import best_times, load_average, row
from mjpatrol.cli.validate import finite_float, integer
from mjpatrol.formation.interface import Command, Observation

HELP = "benchmark the Gymnasium / PettingZoo environments against their bare engines"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--map", default="DIAG_labs", help="graph_patrol_v0's map (DIAG_labs)")
    parser.add_argument("--robots", type=integer(1, 100), default=4, help="graph robots (4)")
    parser.add_argument(
        "--graph-duration",
        type=finite_float(10.0, 1e6, unit="s"),
        default=5000.0,
        help="simulated seconds of a graph episode (5000)",
    )
    parser.add_argument(
        "--duration",
        type=finite_float(1.0, 3600.0, unit="s"),
        default=60.0,
        help="simulated seconds of a kinematic formation episode (60)",
    )
    parser.add_argument(
        "--physics-duration",
        type=finite_float(0.5, 600.0, unit="s"),
        default=3.0,
        help="simulated seconds of a physics formation episode (3)",
    )
    parser.add_argument("--no-physics", action="store_true", help="skip the MuJoCo rows")
    parser.add_argument("--repeat", type=integer(1, 100), default=3, help="best of N (3)")


HEADER = row("environment", "steps/s", "x bare", "", None)


def _print_pair(
    name: str, steps: int, env: Callable[[], object], bare: Callable[[], object], repeat: int
) -> None:
    (we, ce), (wb, cb) = best_times(env, repeat), best_times(bare, repeat)
    print(row(f"{name} (wall)", f"{steps / we:,.0f}", f"{we / wb:.2f}", "", None))
    print(row(f"{name} (CPU)", f"{steps / ce:,.0f}", f"{ce / cb:.2f}", "", None))
    print(row("  bare (wall / CPU)", f"{steps / wb:,.0f}", f"{steps / cb:,.0f}", "", None))


def graph_section(args: argparse.Namespace) -> None:
    from mjpatrol.engines.kinematic.graph import Prepared
    from mjpatrol.envs.graph_patrol import GraphPatrolEnv
    from mjpatrol.envs.strategies import StrategyPolicy
    from mjpatrol.graph.executor import run_graph
    from mjpatrol.graph.policies import make_policy

    env = GraphPatrolEnv(args.map, args.robots, args.graph_duration)
    tour = Prepared(env.graph, seed=0).tour
    env.reset(seed=0)
    policy = StrategyPolicy(env, "cr")
    starts = env.starts.copy()

    def episode() -> int:
        env.reset(seed=0)
        n = 0
        for agent in env.agent_iter():
            obs, _, term, trunc, _ = env.last()
            env.step(None if term or trunc else policy(agent, obs))
            n += 1
        return n

    steps = episode()
    bare = lambda: run_graph(env.graph, make_policy("cr", tour), starts, args.graph_duration)  # noqa: E731
    print(
        f"graph_patrol_v0: {args.map}, {args.robots} robots, CR, {args.graph_duration:g} s "
        f"({steps:,} agent steps an episode)"
    )
    _print_pair("graph_patrol_v0 AEC", steps, episode, bare, args.repeat)
    env.close()


def formation_section(engine: str, duration: float, repeat: int) -> None:
    import numpy as np

    from mjpatrol.envs.formation import FormationFollowerEnv, FormationParallelEnv
    from mjpatrol.formation.route import parse_route
    from mjpatrol.formation.shape import triangle

    route = parse_route("turn:90")
    par = FormationParallelEnv(engine, route, duration=duration, noise=20.0)
    one = FormationFollowerEnv(engine, route, duration=duration, noise=20.0)
    act = np.array([0.15, 0.0, 0.0], np.float32)
    par.reset(seed=0)  # a physics env builds its scene once, here (not timed)
    one.reset(seed=0)

    def run_par() -> None:
        par.reset(seed=0)
        while par.agents:
            par.step({a: act for a in par.agents})

    def run_one() -> None:
        one.reset(seed=0)
        done = False
        while not done:
            _, _, _, done, _ = one.step(act)

    steps = par.core.steps
    run_for = (steps + 1) * 0.1  # as the env's run: its last observation at step `steps`
    agents = {"parallel": par.core.agents, "follower": one.core.agents}
    if engine == "kinematic":
        from mjpatrol.engines.kinematic.formation import run_formation_kinematic

        def bare_run(robots: list[int]) -> object:
            return run_formation_kinematic(
                triangle(),
                route,
                "multiplexing",
                run_for,
                noise=20.0,
                seed=0,
                wrap_follower=_fixed_for(robots),
            )
    else:
        from mjpatrol.engines.mujoco.formation import run_formation
        from mjpatrol.engines.mujoco.scenes.formation import build_formation_scene

        scene = build_formation_scene(triangle(), obstacles=route.obstacles)

        def bare_run(robots: list[int]) -> object:
            return run_formation(
                triangle(),
                route,
                "multiplexing",
                run_for,
                noise=20.0,
                seed=0,
                scene=scene,
                wrap_follower=_fixed_for(robots),
            )

    print(f"\nformation ({engine}): triangle, turn:90, 20 % noise, {duration:g} s ({steps} steps)")
    _print_pair(
        f"formation_v0 parallel, {engine}",
        steps,
        run_par,
        lambda: bare_run(agents["parallel"]),
        repeat,
    )
    _print_pair(
        f"FormationFollower-v0, {engine}",
        steps,
        run_one,
        lambda: bare_run(agents["follower"]),
        repeat,
    )
    par.close()
    one.close()
    if engine != "kinematic":
        scene.close()


class _Fixed:
    """The bare baseline's follower: the benchmark's constant action, camera on."""

    uses_camera = True

    def step(self, t: float, obs: Observation) -> Command:
        return Command(0.15, 0.0, 0.0, head="fixed", mode="agent")


def _fixed_for(robots: list[int]) -> Callable[[int, object], object]:
    """``wrap_follower`` putting :class:`_Fixed` in the place of ``robots`` (it
    broadcasts, as every robot: build_team wraps it)."""

    def wrap(robot: int, controller: object) -> object:
        return _Fixed() if robot in robots else controller

    return wrap


def vector_section(duration: float, repeat: int, n: int = 4) -> None:
    import gymnasium
    import numpy as np

    import mjpatrol.envs  # noqa: F401  (registers the id)

    vec = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make("mjpatrol/FormationFollower-v0", duration=duration)] * n,
        autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP,
    )
    act = np.tile(np.array([0.15, 0.0, 0.0], np.float32), (n, 1))
    steps = int(round(duration / 0.1))

    def run() -> None:
        vec.reset(seed=list(range(n)))
        for _ in range(steps):
            vec.step(act)

    wall, cpu = best_times(run, repeat)
    print(f"\nSyncVectorEnv of {n} FormationFollower-v0 (kinematic), {steps} steps each")
    print(
        row(
            "SyncVectorEnv x4 (wall / CPU)",
            f"{n * steps / wall:,.0f}",
            f"{n * steps / cpu:,.0f}",
            "",
            None,
        )
    )
    vec.close()


def run(args: argparse.Namespace) -> int:
    from mjpatrol.envs.graph_patrol import as_graph

    as_graph(args.map)  # a bad --map is one line before any output
    print(load_average())
    print(HEADER)
    graph_section(args)
    formation_section("kinematic", args.duration, args.repeat)
    vector_section(args.duration, args.repeat)
    if not args.no_physics:
        formation_section("mujoco", args.physics_duration, max(1, min(args.repeat, 2)))
    print("\nx bare: the environment's time over the bare run's (1.00 = no overhead)")
    return 0
