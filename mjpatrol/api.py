"""The public Python surface of mjpatrol: one function per CLI command (docs/api.md).

Each function takes the command's arguments as keywords named like its flags
(``--tool-size`` -> ``tool_size``), with the command's defaults; it runs the command's
own code (its ``run(args)``: one implementation, not a copy), and returns a typed result
whose :meth:`Result.to_json` is exactly the document ``--json`` prints. Bad input raises
:class:`~mjpatrol.core.errors.UserError` with the CLI's one-line message. Nothing is
printed: the text summary the CLI prints is :attr:`Result.summary`.

Plug-ins: ``simulate_graph(strategy=...)`` takes a built-in name, ``"FILE.py:Class"``,
``"module:Class"``, a :class:`Policy` subclass or an instance of one;
``simulate_formation(controller=...)`` / ``simulate_course(controller=...)`` take a
built-in name, ``"FILE.py:Class"``, ``"module:Class"`` or a follower-controller class.

Everything not named in ``__all__`` (here and in :mod:`mjpatrol`) is internal.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import difflib
import importlib
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from mjpatrol.cli.output import CAPTURE, capture_json, check_json_path, emit_json
from mjpatrol.core.errors import UserError
from mjpatrol.core.plugins import register

if TYPE_CHECKING:
    from mjpatrol.core.geometry import Pose
    from mjpatrol.formation.interface import Command, Limits, Observation
    from mjpatrol.formation.shape import Slot

__all__ = [
    "AreaPlan",
    "AreaSimulation",
    "CourseTrial",
    "ExperimentRun",
    "FencePlan",
    "FenceSimulation",
    "FollowerController",
    "FormationRun",
    "GraphSimulation",
    "Result",
    "plan_area",
    "plan_fence",
    "run_experiment",
    "simulate_area",
    "simulate_course",
    "simulate_fence",
    "simulate_formation",
    "simulate_graph",
]


# --------------------------------------------------------------------------- plug-in contracts


@runtime_checkable
class FollowerController(Protocol):
    """What a follower controller is (docs/api.md, "A follower controller").

    The engine builds one per follower as ``Class(slot=..., start_pose=..., limits=...)``:
    ``slot`` (:class:`~mjpatrol.formation.shape.Slot`) is where it keeps its place relative
    to its anchor, ``start_pose`` its ideal start pose (x, y, θ), where its odometry frame
    begins, and ``limits`` (:class:`~mjpatrol.formation.interface.Limits`) what the gait
    can do. Every 0.1 s (10 Hz) the engine calls ``step(t, obs)`` with the robot's own
    :class:`~mjpatrol.formation.interface.Observation` (odometry, the anchor's patch
    estimate or None, IR ranges, head pan, messages received) and carries out the
    :class:`~mjpatrol.formation.interface.Command` it returns. ``uses_camera``: True when
    the next step reads ``obs.patch`` (the engine renders the head camera only then)."""

    uses_camera: bool

    def __init__(self, *, slot: Slot, start_pose: Pose, limits: Limits) -> None: ...

    def step(self, t: float, obs: Observation) -> Command: ...


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Result:
    """What every API function returns: the command's JSON document and text summary.

    ``result["key"]`` reads the document; :meth:`to_json` returns a copy of it, equal to
    what the CLI's ``--json`` prints for the same arguments."""

    document: Mapping[str, Any]
    summary: str
    exit_code: int = 0

    def to_json(self) -> dict[str, Any]:
        """The CLI's ``--json`` document (a fresh copy: change it freely)."""
        return copy.deepcopy(dict(self.document))

    def __getitem__(self, key: str) -> Any:
        return self.document[key]

    def __str__(self) -> str:
        return self.summary


def _float(v: Any) -> float:
    """A JSON number, with null (NaN or no data in the CLI's JSON) as NaN."""
    return math.nan if v is None else float(v)


@dataclass(frozen=True)
class AreaPlan(Result):
    """:func:`plan_area`: docs/plan-schema.md."""

    @property
    def k(self) -> int:
        """Number of robots."""
        return int(self.document["k"])

    @property
    def period(self) -> float:
        """Worst visit interval of the plan (s)."""
        return _float(self.document["period"])

    @property
    def cycle_cost(self) -> float:
        """Cost of one lap of the patrolled walk or cycle (s)."""
        return _float(self.document["cycle_cost"])

    @property
    def covered_cells(self) -> int:
        """Fine cells the walk patrols."""
        return int(self.document["covered_cells"])


@dataclass(frozen=True)
class AreaSimulation(Result):
    """:func:`simulate_area`: docs/simulate-schema.md."""

    @property
    def metrics(self) -> dict[str, Any]:
        """Interval, frequency and idleness metrics after the warm-up."""
        return dict(self.document["metrics"])

    @property
    def period(self) -> float:
        return _float(self.document["period"])

    @property
    def reorganizations(self) -> list[dict[str, Any]]:
        """One entry per death: its reorganization and the Lemma 6 check."""
        return list(self.document["reorganizations"])

    @property
    def events(self) -> list[dict[str, Any]]:
        return list(self.document["events"])


@dataclass(frozen=True)
class FencePlan(Result):
    """:func:`plan_fence`: docs/fence-schema.md."""

    @property
    def period(self) -> float:
        return _float(self.document["period"])

    @property
    def segments(self) -> list[dict[str, Any]]:
        return list(self.document["segments"])


@dataclass(frozen=True)
class FenceSimulation(Result):
    """:func:`simulate_fence`: docs/fence-schema.md."""

    @property
    def points(self) -> list[dict[str, Any]]:
        """Per point of the fence: measured visit intervals."""
        return list(self.document["points"])


@dataclass(frozen=True)
class GraphSimulation(Result):
    """:func:`simulate_graph`: docs/baselines.md."""

    @property
    def strategy(self) -> str:
        """The strategy that ran (a plug-in: as given, its class in ``strategy_class``)."""
        return str(self.document["strategy"])

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.document["metrics"])

    @property
    def idleness_max(self) -> float:
        """patrolling_sim's worst idleness (s)."""
        return _float(self.document["metrics"]["idleness_max"])


@dataclass(frozen=True)
class FormationRun(Result):
    """:func:`simulate_formation`: docs/formation-schema.md."""

    @property
    def controller(self) -> str:
        return str(self.document["controller"])

    @property
    def followers(self) -> list[dict[str, Any]]:
        """Per follower: errors against its ideal slot (ground truth), modes, losses."""
        return list(self.document["followers"])


@dataclass(frozen=True)
class CourseTrial(Result):
    """:func:`simulate_course`: docs/experiments.md, "Chapter 9.3"."""

    @property
    def detected(self) -> int:
        return int(self.document["detected"])

    @property
    def undetected(self) -> int:
        return int(self.document["undetected"])

    @property
    def collisions(self) -> int:
        return int(self.document["collisions"])


@dataclass(frozen=True)
class ExperimentRun(Result):
    """:func:`run_experiment`: the sweep's counts and where its results are."""

    @property
    def out(self) -> Path:
        """The results folder (``results.jsonl``, ``results.csv``, the report)."""
        return Path(self.document["out"])

    @property
    def failed(self) -> int:
        return int(self.document["failed"])


# --------------------------------------------------------------------------- calling a command


class _Parser(argparse.ArgumentParser):
    """A command's own parser, whose usage errors raise UserError instead of exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(message)


def _command_parser(module_name: str, prog: str) -> tuple[Any, argparse.ArgumentParser]:
    module = importlib.import_module(module_name)
    parser = _Parser(prog=prog, add_help=False)
    module.configure(parser)
    return module, parser


def _token(value: Any) -> str:
    """One CLI token for a plain Python value: 0.1 -> '0.1', (3, 4) -> '3,4'."""
    if isinstance(value, bool):
        raise TypeError("a flag's value is True or False, not a token")
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (tuple, list)):
        return ",".join(_token(v) for v in value)
    return str(value)


def _plain(value: Any) -> bool:
    if isinstance(value, (str, int, float, Path)):
        return True
    return isinstance(value, (tuple, list)) and all(_plain(v) for v in value)


def _flag(action: argparse.Action) -> str:
    longs = [o for o in action.option_strings if o.startswith("--")]
    return (longs or action.option_strings)[0]


def _argv(func: str, parser: argparse.ArgumentParser, kwargs: Mapping[str, Any]) -> list[str]:
    """The command line for ``kwargs``. An object (a Policy instance, a controller class)
    is registered (:func:`mjpatrol.core.plugins.register`) and passed by its label."""
    actions = {a.dest: a for a in parser._actions if a.dest != argparse.SUPPRESS}
    positionals = [a for a in parser._actions if not a.option_strings]
    argv: list[str] = []
    pos_tokens: dict[str, list[str]] = {}
    for key, value in kwargs.items():
        action = actions.get(key)
        if action is None or key == "verbose":
            close = difflib.get_close_matches(key, [d for d in actions if d != "verbose"], n=1)
            raise TypeError(
                f"{func}() got an unexpected keyword argument {key!r}"
                + (f"; did you mean {close[0]!r}?" if close else "")
            )
        if value is None:
            continue
        if not action.option_strings:
            if not _plain(value):
                raise TypeError(f"{func}(): {key} is a name or a path, not {type(value).__name__}")
            pos_tokens[key] = [_token(value)]
            continue
        flag = _flag(action)
        if isinstance(action, argparse.BooleanOptionalAction):
            argv.append(flag if value else "--no-" + flag[2:])
        elif action.nargs == 0:  # store_true
            if value:
                argv.append(flag)
        elif not _plain(value):  # an object (a Policy, a controller class): by its label
            argv.append(f"{flag}={register(value)}")
        elif isinstance(action, argparse._AppendAction):
            items = [value] if isinstance(value, str) else list(value)
            for item in items:
                argv.append(f"{flag}={_token(item)}")
        elif action.nargs in ("+", "*"):
            items = [value] if isinstance(value, str) else list(value)
            argv += [flag, *(_token(v) for v in items)]
        elif action.nargs == "?" and value is True:
            argv.append(flag)
        else:
            argv.append(f"{flag}={_token(value)}")
    head = [t for a in positionals for t in pos_tokens.get(a.dest, [])]
    return head + argv


def _call(
    func: str, module_name: str, prog: str, kwargs: dict[str, Any], result: type[Result]
) -> Any:
    """Run command ``module_name`` with ``kwargs`` as its flags; its JSON and summary."""
    json_path = kwargs.pop("json", None)
    module, parser = _command_parser(module_name, prog)
    args = parser.parse_args(_argv(func, parser, kwargs))
    if json_path is not None:
        json_path = check_json_path(str(json_path))  # before the work, as the CLI checks
    args.json = CAPTURE
    args.verbose = False
    text = io.StringIO()
    with capture_json() as docs, contextlib.redirect_stdout(text):
        code = int(module.run(args) or 0)
    if not docs:  # pragma: no cover - every command writes its document
        raise RuntimeError(f"{prog} wrote no JSON document")
    doc = docs[-1]
    if json_path:
        emit_json(doc, json_path, indent=1)
    return result(doc, text.getvalue().rstrip("\n"), code)


# --------------------------------------------------------------------------- the commands


def plan_area(
    map: str | Path,
    *,
    tool_size: float,
    robots: int | None = None,
    starts: list[tuple[int, int]] | None = None,
    seed: int = 0,
    costs: str | Path | None = None,
    heightmap: str | Path | None = None,
    speed: float | None = None,
    slope_alpha: float | None = None,
    cell_size: float | None = None,
    coverage: str = "full",
    bw: float | str | None = None,
    components: str = "robots",
    json: str | Path | None = None,
    plot: str | Path | None = None,
) -> AreaPlan:
    """``mjpatrol plan area``: the patrol walk (``coverage="full"``, the CLI's default)
    or the spanning-tree cycle (``"stc"``, Chapter 3) and the robots' placement."""
    return _call(
        "plan_area",
        "mjpatrol.cli.commands.plan.area",
        "mjpatrol plan area",
        dict(locals()),
        AreaPlan,
    )


def simulate_area(
    map: str | Path,
    *,
    tool_size: float,
    duration: float,
    robots: int | None = None,
    starts: list[tuple[int, int]] | None = None,
    seed: int = 0,
    costs: str | Path | None = None,
    heightmap: str | Path | None = None,
    speed: float | None = None,
    slope_alpha: float | None = None,
    cell_size: float | None = None,
    coverage: str = "full",
    engine: str = "kinematic",
    kill: list[str] | None = None,
    event: list[str] | None = None,
    strategy: str = "b",
    warmup: float | None = None,
    calibrate: bool | None = None,
    variation: str = "none",
    json: str | Path | None = None,
    video: str | Path | None = None,
    video_fps: int | None = None,
    plot: str | Path | bool | None = None,
    unit: str = "robot",
    formation: str | Path | None = None,
    controller: str = "multiplexing",
    noise: float = 0.0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    obstacles: int = 0,
    **more: Any,
) -> AreaSimulation:
    """``mjpatrol simulate area``: execute the plan with deaths (``kill=["2@800"]``) and
    events (``event=["30,20,40,600@1500"]``) and measure it (Chapters 4-5)."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "simulate_area",
        "mjpatrol.cli.commands.simulate.area",
        "mjpatrol simulate area",
        kwargs,
        AreaSimulation,
    )


def plan_fence(
    *,
    robots: int,
    length: float | None = None,
    vertices: str | Path | None = None,
    overlap: int = 1,
    speed: float = 0.2,
    turn_time: float = 0.0,
    error: str = "none",
    robot_size: float = 0.0,
    points: str | None = None,
    criterion: str = "std_within",
    json: str | Path | None = None,
    plot: str | Path | None = None,
    **more: Any,
) -> FencePlan:
    """``mjpatrol plan fence``: FOP segments, trajectories and predicted visit criteria on
    a straight fence (``length=``) or a polyline file (``vertices=``), Part II."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "plan_fence",
        "mjpatrol.cli.commands.plan.fence",
        "mjpatrol plan fence",
        kwargs,
        FencePlan,
    )


def simulate_fence(
    *,
    robots: int,
    length: float | None = None,
    vertices: str | Path | None = None,
    overlap: int = 1,
    speed: float = 0.2,
    turn_time: float = 0.0,
    error: str = "none",
    robot_size: float = 0.0,
    points: str | None = None,
    engine: str = "kinematic",
    strategy: str = "fop",
    duration: float | None = None,
    warmup: float | None = None,
    event: list[str] | None = None,
    shares: str = "capped",
    latency: float = 0.0,
    seed: int = 0,
    variation: str = "none",
    response: bool = False,
    json: str | Path | None = None,
    plot: str | Path | None = None,
    video: str | Path | None = None,
    video_fps: int | None = None,
    unit: str = "robot",
    formation: str | Path | None = None,
    controller: str = "multiplexing",
    noise: float = 0.0,
    timeout: float = 8.0,
    odometry: str = "commanded",
    obstacles: int = 0,
    **more: Any,
) -> FenceSimulation:
    """``mjpatrol simulate fence``: execute a fence patrol (FOP or the non-synchronized
    baseline) and measure each point's visit intervals."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "simulate_fence",
        "mjpatrol.cli.commands.simulate.fence",
        "mjpatrol simulate fence",
        kwargs,
        FenceSimulation,
    )


def simulate_graph(
    map: str | Path,
    *,
    strategy: Any,
    robots: int,
    duration: float,
    starts: list[int] | None = None,
    speed: float = 1.0,
    kill: list[str] | None = None,
    death_strategy: str = "a",
    interference: str = "psim",
    wait_penalty: float | None = None,
    warmup: float | None = None,
    tool_size: float = 0.5,
    seed: int = 0,
    grid_spacing: float | None = None,
    no_role_exchange: bool = False,
    json: str | Path | None = None,
    plot: str | Path | None = None,
    **more: Any,
) -> GraphSimulation:
    """``mjpatrol simulate graph``: a graph-patrol strategy on a patrolling_sim graph.

    ``strategy``: a built-in name (``"cr"``), ``"FILE.py:Class"``, ``"module:Class"``, a
    :class:`~mjpatrol.graph.executor.Policy` subclass or an instance of one."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "simulate_graph",
        "mjpatrol.cli.commands.simulate.graph",
        "mjpatrol simulate graph",
        kwargs,
        GraphSimulation,
    )


def simulate_formation(
    *,
    controller: Any = "multiplexing",
    course: str = "turn:90",
    noise: float = 0.0,
    timeout: float = 8.0,
    engine: str = "kinematic",
    seed: int = 0,
    formation: str | Path | None = None,
    tolerance: float = 0.05,
    formation_tolerance: float = 0.10,
    latency: float = 0.05,
    drop: float = 0.0,
    duration: float | None = None,
    odometry: str = "commanded",
    variation: str = "none",
    json: str | Path | None = None,
    plot: str | Path | None = None,
    video: str | Path | None = None,
    video_fps: int | None = None,
    **more: Any,
) -> FormationRun:
    """``mjpatrol simulate formation``: a formation on a course with a Chapter 9 follower
    controller (a name, ``"FILE.py:Class"``, ``"module:Class"`` or a class)."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "simulate_formation",
        "mjpatrol.cli.commands.simulate.formation",
        "mjpatrol simulate formation",
        kwargs,
        FormationRun,
    )


def simulate_course(
    course: str | Path,
    *,
    controller: Any = "multiplexing",
    noise: float = 20.0,
    timeout: float = 8.0,
    engine: str = "kinematic",
    seed: int = 0,
    height: float = 0.0,
    no_avoid: bool = False,
    chest_ir: bool = False,
    odometry: str = "commanded",
    variation: str = "none",
    json: str | Path | None = None,
    video: str | Path | None = None,
    **more: Any,
) -> CourseTrial:
    """``mjpatrol simulate course``: one Chapter 9.3 obstacle-course trial."""
    kwargs = dict(locals())
    kwargs.update(kwargs.pop("more"))
    return _call(
        "simulate_course",
        "mjpatrol.cli.commands.simulate.course",
        "mjpatrol simulate course",
        kwargs,
        CourseTrial,
    )


def run_experiment(
    spec: str | Path,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    retry_failed: bool = False,
    no_progress: bool = False,
    report: bool = False,
    extend: bool = False,
    overwrite: bool = False,
    quarantine: bool = False,
    json: str | Path | None = None,
) -> ExperimentRun:
    """``mjpatrol experiment run``: a spec's sweep, by file or bundled name
    (``run_experiment("ch9_precision", out="results/p")``); resumes where it stopped."""
    return _call(
        "run_experiment",
        "mjpatrol.cli.commands.experiment.run",
        "mjpatrol experiment run",
        dict(locals()),
        ExperimentRun,
    )
