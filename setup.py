"""Build: the pure-Python package, plus Cython-compiled copies of the modules listed in
mjpatrol/_speedups.py (optional: without Cython or a C compiler, or with
MJPATROL_NO_COMPILE=1, the install is pure Python). See docs/architecture.md."""

import importlib.util
import json
import os
from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
# the module list and the source hash, from the package itself (stdlib only)
_spec = importlib.util.spec_from_file_location("_speedups", HERE / "mjpatrol" / "_speedups.py")
SPEEDUPS = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(SPEEDUPS)
MODULES = SPEEDUPS.COMPILED


class OptionalBuildExt(build_ext):
    """build_ext that falls back to pure Python when compiling fails."""

    def run(self):
        try:
            super().run()
        except Exception as e:  # noqa: BLE001 - any build failure means "pure Python"
            print(f"mjpatrol: compiled speedups not built ({e}); installing pure Python")
            return
        manifest = {m: SPEEDUPS.source_hash(SPEEDUPS.source_path(m)) for m in MODULES}
        for root in {Path(self.build_lib), HERE} if self.inplace else {Path(self.build_lib)}:
            out = root / "mjpatrol" / "_compiled.json"
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(manifest, indent=1) + "\n")

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as e:  # noqa: BLE001
            raise RuntimeError(f"{ext.name}: {e}") from e


def extensions():
    if os.environ.get("MJPATROL_NO_COMPILE") == "1":
        return []
    try:
        from Cython.Build import cythonize
    except ImportError:
        print("mjpatrol: Cython not available; installing pure Python")
        return []
    from setuptools import Extension
    exts = [Extension(m, [str(SPEEDUPS.source_path(m).relative_to(HERE))]) for m in MODULES]
    # annotation_typing off: hints say what a value means, not its C type; C types come
    # from explicit @cython.locals only. cpow: a C double ** a C double is libm's pow, as
    # Python's float ** (else Cython goes through complex pow: other last bits). force:
    # a change of directives rebuilds too
    directives = {"language_level": 3, "annotation_typing": False, "cpow": True}
    return cythonize(exts, compiler_directives=directives, quiet=True, force=True,
                     nthreads=os.cpu_count() or 1)


setup(ext_modules=extensions(), cmdclass={"build_ext": OptionalBuildExt})
