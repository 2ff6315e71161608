"""Measure the motion models the planners and kinematic executors need, in physics.

- Fence (Chapters 6, 8): the turning time t and the travel-time error d(x) of the
  RV-400-like robot, measured from a physics run's ground truth exactly as section 8.1
  estimated them from videos: t from the turns in place, d(x) = (time to pass x since the
  last halt) - x / v. :func:`fence_motion_from_run`, :func:`calibrate_fence`.
- Area (Chapter 3): the directional cost table, the time to cross each fine cell edge in
  each direction N, E, S, W, measured by driving straight runs across the area scene
  (ramps make it directional). :func:`calibrate_area_costs`.

The planner then plans on the measured numbers (``plan_area(..., costs=...)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FenceMotionFit:
    """What :func:`fence_motion_from_run` measured.

    Attributes:
        turn_time: mean duration of a turn in place (s); turn_std its spread.
        xs, ds: the d(x) table (metres, seconds), d non-decreasing, (0, 0) first.
        move_lengths: distinct lengths of the moves seen (m), with arrival lags
            ``arrival_lags`` (s): time from halt to rest at the target minus length / v.
        n_turns, n_moves: sample sizes.
    """

    turn_time: float
    turn_std: float
    xs: tuple[float, ...]
    ds: tuple[float, ...]
    move_lengths: tuple[float, ...]
    arrival_lags: tuple[float, ...]
    n_turns: int
    n_moves: int

    def motion_model(self, speed: float, robot_size: float):
        """The kinematic executor's :class:`~mjpatrol.fence.motion.MotionModel`."""
        from ...fence.motion import MotionModel, TableError

        return MotionModel(speed=speed, turn_time=self.turn_time,
                           error=TableError(self.xs, self.ds), robot_size=robot_size)


def fence_motion_from_run(run, speed: float, n_x: int = 16) -> FenceMotionFit:
    """Measure t and d(x) from a physics :class:`~mjpatrol.sim.mujoco.executor.FenceRun`.

    d(x) combines two measurements on the ground-truth centre track: while a move is
    under way, the lag of passing distance x from its halt (the start-up lag: it rises
    during acceleration, then stays); at a move's end, the lag of coming to rest at the
    target (start-up plus braking). Below the shortest move (minus its braking distance)
    the first is used; at each move length the second. Section 6.2 assumes d
    non-decreasing; measured noise can break that by milliseconds, so the table is made
    monotone by a running maximum.
    """
    turns = run.turn_durations
    if turns.size == 0 or len(run.moves) == 0:
        raise ValueError("the run has no complete turn or move to measure")
    t, poses = run.times, run.poses
    lengths, lags, profiles = [], [], []
    for i, t0, _s0, t1, _target in run.moves:
        i = int(i)
        k0, k1 = np.searchsorted(t, [t0, t1])
        s = poses[k0:k1 + 1, i, 0]
        travelled = np.abs(s - s[0])
        x_end = float(travelled[-1])
        if x_end < 0.05:
            continue
        lengths.append(x_end)
        lags.append(float(t1 - t0 - x_end / speed))
        profiles.append((t[k0:k1 + 1] - t0, np.maximum.accumulate(travelled)))
    if not lengths:
        raise ValueError("no move long enough to measure d(x)")
    lengths = np.array(lengths)
    lags = np.array(lags)
    # distinct move lengths (FOP repeats a few), rounded to 2 cm
    keys = np.round(lengths / 0.02).astype(int)
    uniq = np.unique(keys)
    mlen = np.array([lengths[keys == k].mean() for k in uniq])
    mlag = np.array([lags[keys == k].mean() for k in uniq])
    # braking distance at speed v with the controller's deceleration, plus a margin
    x_cut = max(0.0, float(mlen.min()) - 0.3)
    xs = np.linspace(0.0, x_cut, n_x)[1:] if x_cut > 0 else np.zeros(0)
    ds = []
    for x in xs:
        vals = [np.interp(x, prof_x, prof_t) - x / speed
                for prof_t, prof_x in profiles if prof_x[-1] > x]
        ds.append(float(np.mean(vals)))
    all_x = np.concatenate([[0.0], xs, mlen])
    all_d = np.maximum.accumulate(np.maximum(np.concatenate([[0.0], ds, mlag]), 0.0))
    return FenceMotionFit(float(turns.mean()), float(turns.std()), tuple(all_x.tolist()),
                          tuple(all_d.tolist()), tuple(mlen.tolist()), tuple(mlag.tolist()),
                          int(turns.size), int(len(lengths)))


def calibrate_fence(layout, overlap: int = 1, horizon: float = 60.0, seed: int = 0,
                    params=None) -> FenceMotionFit:
    """Run FOP(o) in physics for ``horizon`` seconds and measure t and d(x)."""
    from ...fence.bus import Bus
    from ...fence.fop import make_robots
    from .executor import run_fence

    bus = Bus(layout.r, seed=seed)
    robots = make_robots(layout, bus, "fop", overlap, seed=seed)
    run = run_fence(robots, layout, None, horizon, bus, seed=seed, params=params)
    return fence_motion_from_run(run, layout.speed)
