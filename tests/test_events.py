"""Chapter 4 events: PatrolEvent regimes, Lemmas 7-12, physical consistency (hand-made cycles)."""

import itertools
import math

import numpy as np
import pytest
from _patrol_helpers import make_plan, small_grid_events

from mjpatrol import metrics
from mjpatrol.area.events import Event, cooperate_rounds, patrol_event, single_round_robots
from mjpatrol.sim import area_scheduler, kinematic

REGIMES = ("cannot_handle", "isolated", "no_break", "cooperate")


def _setup(seed, k=None):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 6)) if k is None else k
    plan = make_plan(8, 10, k, rng)
    C = plan.cycle.cost
    tau = plan.bottleneck + max(r.start_wait for r in plan.robots) + C * rng.uniform(1, 2)
    cell = tuple(int(v) for v in plan.cycle.cells[rng.integers(len(plan.cycle))])
    return rng, plan, tau, cell


def _numbers(plan, tau, cell, t):
    """d_min and d_Nmin at tau, read from a dispatch with a huge deadline."""
    rp = area_scheduler.plan_run(plan, tau + 1.0, events=[Event(cell, t, 1e9, tau)])
    assert rp.events[0].decisions[0]["rounds"] <= 1  # the run's horizon caps the rounds
    return rp.events[0].decisions[0]["numbers"]


def _event_in_regime(seed, regime):
    rng, plan, tau, cell = _setup(seed)
    C, k = plan.cycle.cost, plan.k
    s = C / k
    t = float(rng.choice([rng.uniform(0.05, 0.9), rng.uniform(1, 4)])) * s
    n = _numbers(plan, tau, cell, t)
    u = float(rng.uniform(0.05, 0.95))
    if regime == "cannot_handle":
        T = t + u * n["d_min"]
    elif regime == "isolated":
        if n["d_nmin"] - n["d_min"] < 1e-6:
            return None
        T = t + n["d_min"] + u * (n["d_nmin"] - n["d_min"])
    elif regime == "no_break":
        T = t + n["d_nmin"] + u * (k - 1) * s * 0.99
    else:  # enough rounds that t / (r k) fits in x_cap
        r = math.ceil(t / (k * n["x_cap"])) + int(rng.integers(0, 2))
        T = n["d_nmin"] + (k - 1) * s + t / k + (r - 1 + u) * C
    return plan, Event(cell, t, float(T), tau)


def _run(plan, ev, extra=3.0):
    T_end = ev.arrival + ev.deadline + extra * plan.cycle.cost
    rp = area_scheduler.plan_run(plan, T_end, events=[ev])
    ex = kinematic.execute(rp.timelines, plan.cycle, plan.area.shape, T_end,
                           on_collision="record")
    return rp, ex, T_end


def _stood_at(rp, plan, ev, t0, t1):
    """Seconds robots stood in the event cell between t0 and t1 (from the timelines)."""
    l = ev.cell[0] * plan.area.shape[1] + ev.cell[1]
    total = 0.0
    for tl in rp.timelines:
        m = (tl.flat == l) & (tl.arrive >= t0 - 1e-9) & (tl.arrive <= t1 + 1e-9)
        total += float(np.sum(np.minimum(tl.depart[m], t1) - tl.arrive[m]))
    return total


@pytest.mark.parametrize("regime", REGIMES)
def test_events_in_every_regime(regime):
    """Lemma 7 / criterion (a), Lemmas 8, 10, 12 and 11 on random events of one regime."""
    seen = 0
    outcomes = set()
    for seed in range(40):
        got = _event_in_regime(seed, regime)
        if got is None:
            continue
        plan, ev = got
        C, k = plan.cycle.cost, plan.k
        s, cmax = C / k, float(plan.cycle.edge_cost.max())
        rp, ex, _ = _run(plan, ev)
        rep = rp.events[0]
        outcomes.add(rep.outcome)
        seen += 1
        num = rep.decisions[0]["numbers"]
        if regime == "cannot_handle":
            assert rep.outcome == "cannot_handle" and "infeasible" in rep.reason
            assert not num["feasible"] and rep.handled == 0.0
            continue
        assert num["feasible"]
        # (a): handled in full, t seconds, by the deadline (measured on the timelines)
        assert rep.on_time and rep.finished_at <= ev.arrival + ev.deadline + 1e-9 * C
        assert _stood_at(rp, plan, ev, ev.arrival, rep.finished_at) == pytest.approx(
            ev.duration, abs=1e-9 * C)
        assert ex.collisions == []                                   # Lemma 11 and co.
        if rep.outcome == "cooperate":
            assert rep.recovery_time == pytest.approx(0.0, abs=1e-9 * C)   # Lemma 8
        elif not rep.outcome.endswith("_hold"):
            assert rep.recovery_wait <= s + 1e-9 * C                 # Lemmas 10, 12 (waits)
            assert rep.recovery_time <= s + cmax + 1e-9 * C          # + finishing an edge
        # after recovery: Theorem 5 again
        end = rep.finished_at + rep.recovery_time
        st = metrics.summary(ex.log, warmup=end + 1e-9)
        assert st["interval_std"] == pytest.approx(0.0, abs=1e-9 * C)
        assert st["interval_mean"] == pytest.approx(s, rel=1e-9)
    assert seen >= 10
    expect = {"cannot_handle": {"cannot_handle"}, "isolated": {"isolated", "isolated_hold"},
              "no_break": {"single_round", "relay", "relay_hold", "cooperate"},
              "cooperate": {"cooperate"}}[regime]
    assert outcomes <= expect and outcomes


def test_printed_cooperate_divides_by_zero_where_derived_one_works():
    """The known slip: NoDivision false but ⌊(T - t)/HC⌋ = 0."""
    C, k, d, t = 100.0, 4, 0.0, 10.0
    T = 85.0                                     # C(1 - 1/k) + d + t = 85 <= T
    assert not (C * (1 - 1 / k) + d + t > T)     # NoDivision (4.3) is false
    assert math.floor((T - t) / C) == 0          # printed r_i = 0: x_i = t / (0 k)
    assert cooperate_rounds(t, T, d, k, C) == 1  # derived: one round, each stands t/k
    dec = patrol_event(Event((0, 0), t, T, 0.0), k, C, 1.0, np.array([0, 25, 50, 75.0]),
                       np.array([0, 25, 50, 75.0]))
    assert dec.outcome == "cooperate" and dec.rounds == 1
    assert dec.predicted_finish == pytest.approx(75 + 2.5) and dec.predicted_finish <= T


def test_single_round_count_is_a_whole_number_at_most_k():
    for t in np.linspace(0.1, 200, 50):
        n = single_round_robots(float(t), 300.0, 5.0, 4, 25.0, 24.0)
        assert isinstance(n, int) and 0 <= n <= 4
        if n:
            assert t / n <= 24.0 + 1e-9 and 5 + (n - 1) * 25 + t / n <= 300 + 1e-9


def _max_interval_other_cells(ex, plan, cell, t0, t1):
    lookup, pos = kinematic.cycle_points(plan.cycle, plan.area.shape)
    p_event = lookup[cell[0] * plan.area.shape[1] + cell[1]]
    worst = 0.0
    for p in range(ex.log.n_points):
        if p == p_event:
            continue
        ts = ex.log.times(p)
        g = np.diff(ts)[(ts[1:] >= t0) & (ts[1:] <= t1)]
        if g.size:
            worst = max(worst, float(g.max()))
    return worst


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lemma9_cooperate_is_least_disturbing_zero_recovery_division(seed):
    """Brute force over divisions: every robot stands t/k in total (zero recovery),
    split over its next R visits in quanta, all finished by the deadline; none has a
    smaller worst interval at the other cells than CooperateEvent."""
    rng, plan, tau, cell = _setup(seed, k=2)
    C, k = plan.cycle.cost, 2
    s = C / k
    t = 0.6 * s
    n = _numbers(plan, tau, cell, t)
    T = n["d_nmin"] + (k - 1) * s + t / k + 1.2 * C        # r_max = 2
    ev = Event(cell, t, float(T), tau)
    rp, ex, T_end = _run(plan, ev)
    rep = rp.events[0]
    assert rep.outcome == "cooperate" and rep.decisions[0]["rounds"] == 2
    window = (tau, T_end)
    coop = _max_interval_other_cells(ex, plan, cell, *window)
    q, R = 4, 3
    quantum = t / k / q
    comps = [c for c in itertools.product(range(q + 1), repeat=R) if sum(c) == q]
    l_idx = int(np.flatnonzero((plan.cycle.cells == cell).all(axis=1))[0])
    best_alt = math.inf
    tried = 0
    for division in itertools.product(comps, repeat=k):
        ctl = area_scheduler.AreaScheduler(plan, T_end)
        for i in ctl.alive():
            ctl.commit(i, tau)
        ends = []
        for i, parts in zip(ctl.alive(), division):
            s0, t0 = ctl.next_visit(i, l_idx, tau)
            for rho, a in enumerate(parts):
                if a:
                    ctl.robots[i].waits[s0 + rho * len(plan.cycle)] = a * quantum
            # handling end of its last visit with a > 0
            last = max(r for r, a in enumerate(parts) if a)
            ends.append(t0 + last * C + sum(parts[:last + 1]) * quantum)
        if max(ends) > tau + T + 1e-9:
            continue
        tls = [ctl.timeline(i) for i in range(len(ctl.robots))]
        alt = kinematic.execute(tls, plan.cycle, plan.area.shape, T_end, on_collision="record")
        if alt.collisions:
            continue
        tried += 1
        best_alt = min(best_alt, _max_interval_other_cells(alt, plan, cell, *window))
    assert tried > 3
    assert coop <= best_alt + 1e-9 * C


def test_frequency_disturbance_is_reported():
    plan, ev = _event_in_regime(3, "cooperate")
    rp, ex, T_end = _run(plan, ev)
    rep = rp.events[0]
    during = metrics.intervals_ending_in(ex.log, ev.arrival, rep.finished_at)
    s = plan.cycle.cost / plan.k
    assert during["interval_max"] >= s - 1e-9
    assert during["interval_max"] <= s + max(h[2] for h in rep.handlers) + 1e-9


def test_death_during_an_event_requeues_the_rest_and_it_still_completes():
    plan, ev = _event_in_regime(5, "cooperate")
    rp0, _, _ = _run(plan, ev)
    first = rp0.events[0].handlers[0]
    t_kill = first[1] + 0.5 * first[2]           # while the first robot is standing at l
    T_end = ev.arrival + ev.deadline + 3 * plan.cycle.cost
    rp = area_scheduler.plan_run(plan, T_end, kills=[area_scheduler.Kill(first[0], t_kill)],
                             events=[ev])
    ex = kinematic.execute(rp.timelines, plan.cycle, plan.area.shape, T_end,
                           on_collision="record")
    rep = rp.events[0]
    assert rep.interruptions == 1 and len(rep.decisions) == 2
    assert rep.decisions[1]["at"] >= rp.reorganizations[0].end - 1e-9   # queued until stable
    if rep.outcome != "cannot_handle":
        assert rep.handled == pytest.approx(ev.duration, abs=1e-9 * plan.cycle.cost)
        assert _stood_at(rp, plan, ev, ev.arrival, rep.finished_at) == pytest.approx(
            ev.duration, abs=1e-9 * plan.cycle.cost)
    assert [c for c in ex.collisions if c.time > plan.bottleneck] == []


def test_events_arriving_together_are_queued_and_each_handled():
    plan, ev = _event_in_regime(6, "cooperate")
    other = Event(tuple(int(v) for v in plan.cycle.cells[3]), ev.duration / 2,
                  ev.deadline + 4 * plan.cycle.cost, ev.arrival)
    T_end = ev.arrival + other.deadline + 3 * plan.cycle.cost
    rp = area_scheduler.plan_run(plan, T_end, events=[ev, other])
    a, b = rp.events
    assert b.dispatched_at >= a.finished_at + a.recovery_time - 1e-9
    for rep in (a, b):
        if rep.outcome != "cannot_handle":
            assert rep.handled == pytest.approx(rep.event.duration, abs=1e-9 * plan.cycle.cost)
    ex = kinematic.execute(rp.timelines, plan.cycle, plan.area.shape, T_end,
                           on_collision="record")
    assert [c for c in ex.collisions if c.time > plan.bottleneck] == []


def test_lemma11_fails_and_a_crossing_free_detour_is_chosen():
    """The fastest robot's detour often meets a robot on the cycle (small grids, paths
    against the cycle direction): Lemma 11 is false. PatrolEvent then sends the first
    robot, in IsolatedEvent's order, whose detour crosses nobody and still fits."""
    from mjpatrol.area.placement import shortest_paths

    printed_collides = avoided = 0
    for plan, tau, cell, t, _rng in small_grid_events(60):
        C = plan.cycle.cost
        n = _numbers(plan, tau, cell, t)
        if n["d_nmin"] - n["d_min"] < 1e-6:
            continue
        T = t + n["d_min"] + 0.5 * (n["d_nmin"] - n["d_min"])
        ctl = area_scheduler.AreaScheduler(plan, tau + T + 2 * C)
        ids = ctl.alive()
        for i in ids:
            ctl.commit(i, tau)
        src = np.array([ctl.state(i)[2] for i in ids])
        dist, pred = shortest_paths(ctl.graph, src)
        lf = cell[0] * plan.area.shape[1] + cell[1]
        j = int(np.argmin([ctl.state(i)[1] - tau + dist[q, lf] for q, i in enumerate(ids)]))
        leg = ctl._detour(ids[j], pred[j], int(src[j]), lf, int(ctl.index[lf]))
        if not ctl._detour_collides(ids[j], leg):
            continue
        printed_collides += 1
        rp, ex, _ = _run(plan, Event(cell, t, float(T), tau), extra=2.0)
        if "detours without crossing anyone" in rp.events[0].reason:
            avoided += 1
            assert [c for c in ex.collisions if c.time >= tau] == []
    assert printed_collides >= 5       # counterexamples to Lemma 11
    assert avoided >= 1
