"""Compiled speedups (mjpatrol/_speedups.py): a stale extension never runs, and the
compiled modules give exactly the numbers of their .py sources."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjpatrol import _speedups

NAME = "mjpatrol.formation.lpsi"


def test_every_listed_module_has_its_source():
    for name in _speedups.COMPILED:
        assert _speedups.source_path(name).is_file(), name
    assert set(_speedups.status()) == set(_speedups.COMPILED)


def test_guard_imports_the_source_when_the_extension_is_stale(monkeypatch, tmp_path):
    src = _speedups.source_path(NAME)
    fake = tmp_path / "lpsi.so"
    fake.write_bytes(b"")
    monkeypatch.setattr(_speedups, "_extension", lambda name: fake)
    guard = _speedups.StaleGuard()
    monkeypatch.delenv(_speedups.PURE_ENV, raising=False)
    # built from this very source: the normal finders import the extension
    monkeypatch.setattr(_speedups, "_built", lambda: {NAME: _speedups.source_hash(src)})
    assert guard.find_spec(NAME) is None
    assert _speedups.status()[NAME] == "compiled"
    # built from another source: the .py is imported
    monkeypatch.setattr(_speedups, "_built", lambda: {NAME: "0" * 64})
    spec = guard.find_spec(NAME)
    assert spec is not None and Path(spec.origin) == src
    assert _speedups.status()[NAME] == "stale"
    # asked for pure Python: the .py, whatever was built
    monkeypatch.setattr(_speedups, "_built", lambda: {NAME: _speedups.source_hash(src)})
    monkeypatch.setenv(_speedups.PURE_ENV, "1")
    assert Path(guard.find_spec(NAME).origin) == src
    assert _speedups.status()[NAME] == "pure"
    # modules that are not compiled are none of its business
    assert guard.find_spec("mjpatrol.formation.shape") is None


def test_guard_leaves_a_pure_install_alone(monkeypatch):
    monkeypatch.setattr(_speedups, "_extension", lambda name: None)
    assert _speedups.StaleGuard().find_spec(NAME) is None
    assert set(_speedups.status().values()) == {"pure"}


_DUMP = """
import sys
import numpy as np
from mjpatrol import _speedups
from mjpatrol.formation.course import parse_course
from mjpatrol.formation.shape import triangle
from mjpatrol.formation.course import Circle, Course, Rect
from mjpatrol.sim.formation_kinematic import run_formation_kinematic
out = {"status": np.array(sorted(_speedups.status().items()))}
f = triangle()
# an obstacle course with waypoints: IR rays, contacts, the leader's avoidance
odd = Course((("straight", 3.0), ("waypoints", ((1.2, 0.3), (1.6, 1.0))), ("turn", 0.6),
              ("straight", 8.0)), obstacles=(Circle(1.2, 0.35, 0.12),
                                             Rect(2.6, -0.5, 0.2, 0.1, 0.4)), name="odd")
runs = (("visual", parse_course("turn:30"), 20.0, {}),
        ("fusing", parse_course("turn:90"), 30.0, {"drop": 0.3}),
        ("adaptive", parse_course("straight"), 10.0, {"start_offsets": {1: (0.1, 0, 0.2)}}),
        ("communication", parse_course("turn:60"), 0.0, {}),
        ("multiplexing", odd, 20.0, {}))
for ctl, course, noise, extra in runs:
    log = run_formation_kinematic(f, course, ctl, 40.0, noise=noise, seed=3, **extra)
    for k in ("true", "odom", "cmd", "seen"):
        out[f"{ctl}_{k}"] = getattr(log, k)
    out[f"{ctl}_modes"] = np.array([str(m) for ms in log.modes for m in ms])
    out[f"{ctl}_ir"] = np.array([str(h) for h in log.ir_hits])
np.savez(sys.argv[1], **out)
"""


def _dump(path: Path, pure: bool) -> dict:
    env = dict(os.environ)
    env.pop(_speedups.PURE_ENV, None)
    if pure:
        env[_speedups.PURE_ENV] = "1"
    subprocess.run([sys.executable, "-c", _DUMP, str(path)], env=env, check=True)
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.skipif(not _speedups.in_use(), reason="this install has no compiled speedups "
                    "(no C compiler or Cython at install time): nothing to compare")
def test_compiled_engine_gives_exactly_the_numbers_of_its_source(tmp_path):
    # found a real difference once: Cython's default ** of two C doubles is complex pow
    # (other last bits than Python's float **), hence the cpow directive in setup.py
    compiled = _dump(tmp_path / "c.npz", pure=False)
    pure = _dump(tmp_path / "p.npz", pure=True)
    assert {v for _, v in compiled.pop("status")} == {"compiled"}
    assert {v for _, v in pure.pop("status")} == {"pure"}
    assert compiled.keys() == pure.keys()
    for k in compiled:
        np.testing.assert_array_equal(compiled[k], pure[k], err_msg=k)


def test_manifest_names_only_listed_modules():
    if not _speedups.MANIFEST.exists():
        pytest.skip("pure-Python install: no manifest")
    built = json.loads(_speedups.MANIFEST.read_text())
    assert set(built) == set(_speedups.COMPILED)
