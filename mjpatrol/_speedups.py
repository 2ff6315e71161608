"""Optional compiled speedups (docs/architecture.md, "Compiled speedups").

At install time ``setup.py`` compiles the modules of :data:`COMPILED` with Cython from
their unchanged ``.py`` sources (pure-Python mode: same code, same semantics, same
floating-point operations) and writes :data:`MANIFEST`: each source's SHA-256 as built.
Python imports an extension module before a ``.py`` of the same name, so a compiled
module that no longer matches its source (edited after the build) would run stale code;
:class:`StaleGuard`, installed by ``mjpatrol/__init__.py``, imports the ``.py`` instead
whenever the recorded hash differs, or when ``MJPATROL_PURE=1``. Without a compiler (or
Cython) the install is pure Python and everything runs the same, only slower.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from pathlib import Path

#: the modules compiled at install time (the kinematic formation engine's hot path)
COMPILED = (
    "mjpatrol.sim.formation_kinematic",
    "mjpatrol.formation.lpsi",
    "mjpatrol.formation.leader",
    "mjpatrol.formation.followers",
    "mjpatrol.formation.comm",
    "mjpatrol.formation.combine",
    "mjpatrol.formation.geometry",
    "mjpatrol.formation.interface",
    "mjpatrol.formation.course",
    "mjpatrol.locomotion.noise",
    "mjpatrol.fence.bus",
)
ROOT = Path(__file__).resolve().parent
#: {module: sha256 of the source it was compiled from}, written by setup.py
MANIFEST = ROOT / "_compiled.json"
PURE_ENV = "MJPATROL_PURE"


def source_path(name: str) -> Path:
    """The ``.py`` file of module ``name`` (``mjpatrol.a.b`` -> ``<package>/a/b.py``)."""
    return ROOT.joinpath(*name.split(".")[1:]).with_suffix(".py")


def source_hash(path: Path) -> str:
    """SHA-256 of a module's ``.py`` and, where it has one, its ``.pxd`` (C types)."""
    h = hashlib.sha256(path.read_bytes())
    pxd = path.with_suffix(".pxd")
    if pxd.exists():
        h.update(pxd.read_bytes())
    return h.hexdigest()


def _built() -> dict[str, str]:
    try:
        return json.loads(MANIFEST.read_text())
    except (OSError, ValueError):
        return {}


def _extension(name: str) -> Path | None:
    src = source_path(name)
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = src.with_name(src.stem + suffix)
        if p.exists():
            return p
    return None


def state(name: str) -> str:
    """What runs for module ``name`` of :data:`COMPILED`: "compiled" (its extension),
    "stale" (an extension whose source changed since the build: the .py runs), "pure" (no
    extension, or ``MJPATROL_PURE=1``)."""
    if _extension(name) is None or os.environ.get(PURE_ENV) == "1":
        return "pure"
    return "compiled" if _built().get(name) == source_hash(source_path(name)) else "stale"


def status() -> dict[str, str]:
    """:func:`state` of every module of :data:`COMPILED`."""
    return {name: state(name) for name in COMPILED}


def in_use() -> bool:
    """True when every module of :data:`COMPILED` runs compiled."""
    return all(s == "compiled" for s in status().values())


class StaleGuard:
    """A meta-path finder that sends a compiled module's import to its ``.py`` source
    when the extension is stale or ``MJPATROL_PURE=1`` (else it lets the normal finders
    import the extension, or the .py where there is none)."""

    _warned = False

    def find_spec(self, name, path=None, target=None):
        if name not in COMPILED or _extension(name) is None:
            return None
        st = state(name)
        if st == "compiled":
            return None
        if st == "stale" and not StaleGuard._warned:
            StaleGuard._warned = True
            print(f"mjpatrol: the compiled {name} does not match its source; running "
                  "the pure-Python code (rebuild with: pip install -e .)", file=sys.stderr)
        return importlib.util.spec_from_file_location(name, source_path(name))


def install() -> None:
    if not any(isinstance(f, StaleGuard) for f in sys.meta_path):
        sys.meta_path.insert(0, StaleGuard())
