"""A 2-run smoke sweep of every Chapter 9 spec through the runner, report included, and
the scenarios' own checks (same seed, same numbers; bad parameters fail as data)."""

from __future__ import annotations

from pathlib import Path

import pytest

from mjpatrol.runner import run_sweep, spec_from_dict
from mjpatrol.runner.report import write_report
from mjpatrol.runner.store import ResultStore

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
SPECS = ["ch9_obstacles", "ch9_sim_course", "ch9_precision", "ch9_timeout"]


def _two_runs(name: str) -> dict:
    """The spec cut to two runs: the two groups of its first two-group test (or of its
    first series) and the first value of every other grid param, one repetition."""
    import tomllib

    data = tomllib.loads((EXPERIMENTS / f"{name}.toml").read_text())
    tests = data.get("tests", [])
    by = next((t for t in tests if "by" in t), None)
    keep = {by["by"]: by["groups"]} if by else {}
    grid = {}
    for k, vals in data["grid"].items():
        grid[k] = keep.get(k, vals[:1])
    if by is None:  # no test: two values of the first figure's series
        fig = data["figures"][0]
        k = fig.get("series", next(iter(grid)))
        grid[k] = data["grid"][k][:2]
    # keep the tests whose groups survive the cut
    data["tests"] = [t for t in tests if "by" not in t
                     or all(g in grid[t["by"]] for g in t["groups"])]
    for t in data["tests"] + data.get("figures", []):
        t.pop("where", None)
    data["grid"], data["repetitions"] = grid, 1
    return data


@pytest.mark.parametrize("name", SPECS)
def test_two_run_smoke_sweep(name, tmp_path):
    spec = spec_from_dict(_two_runs(name), source=name)
    assert len(spec.tasks()) == 2
    res = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert res.failed == 0
    rows = list(ResultStore(tmp_path / "results.jsonl").latest().values())
    assert len(rows) == 2
    for r in rows:
        for k, v in r["metrics"].items():
            assert v is None or isinstance(v, (int, float)), k
        if "undetected" in r["metrics"]:
            u = r["metrics"]["undetected"]
            assert u is None or 0.0 <= u <= 1.0
        if "mean_abs_error" in r["metrics"]:
            e = r["metrics"]["mean_abs_error"]
            assert e is None or 0.0 <= e < 5.0
    summary = write_report(tmp_path)
    assert summary.exists() and list((tmp_path / "figures").glob("*.png"))


def test_same_seed_same_numbers_and_the_low_course_is_missed():
    from mjpatrol.scenarios.ch9 import obstacle_trial

    a = obstacle_trial("right", "communication", 20.0, 5)
    assert a == obstacle_trial("right", "communication", 20.0, 5)
    assert a["assigned"] == 1
    # communication scans all the time: the obstacle in its path is seen; the same course
    # with a 0.08 m obstacle is invisible to the level rays and is never seen
    low = obstacle_trial("right_low", "communication", 20.0, 5)
    assert a["undetected"] == 0.0 and low["undetected"] == 1.0 and low["avoided"] == 0


def test_bad_parameters_fail():
    from mjpatrol.scenarios.ch9 import ch9_precision

    with pytest.raises(ValueError, match="controller"):
        ch9_precision({"controller": "magic", "turn": 0.0, "noise": 0.0, "timeout": 8.0,
                       "engine": "kinematic"}, 1)
