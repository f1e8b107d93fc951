"""Optional compiled build of the simulator's and controller's hot modules (Cython).

The project is pure Python and runs as such. A regular install (``pip install .``) also
compiles the modules below with Cython, from the same ``.py`` files: the interpreter's work
per float operation goes, and where a ``.pxd`` beside a module declares its locals as C
doubles (``sitl_model/physics.pxd``), the arithmetic runs unboxed. The compiled modules
compute the same floats as the interpreted ones (``-ffp-contract=off``: no fused
multiply-add; annotations never become C types), which ``tests/test_compiled_build.py``
checks. Everything else stays interpreted.

Nothing is compiled when:

- ``COMPANION_PURE_PYTHON=1`` is set at install time;
- the install is editable (``pip install -e .``): an extension beside its source would
  shadow every later edit of that source, so a working tree always runs its ``.py`` files;
- there is no C compiler, or any module fails to build (then none is installed compiled: the
  install goes on, interpreted).

At run time ``COMPANION_INTERPRETED=1`` runs an installed compiled build interpreted
(``companion/__init__.py``); ``companion --version`` says which modules run compiled and
``companion bench sim`` measures both builds. The math module's functions are still called
through Python from compiled code, so they raise as they do interpreted.
"""

from __future__ import annotations

import importlib.machinery
import os
import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext

# the modules a simulated flight and a control step spend their time in (scripts/profile_sim.py)
COMPILED_MODULES = [
    "companion/control/linalg3.py",
    "companion/control/so3.py",
    "companion/control/attitude.py",
    "companion/control/position.py",
    "companion/control/filters.py",
    "companion/control/discretize.py",
    "companion/control/disturbance.py",
    "companion/control/paper_controller.py",
    "companion/control/lee.py",
    "companion/control/derivative_sources.py",
    "companion/control/thrust.py",
    "companion/records/tracking.py",
    "companion/reference/sampler.py",
    "companion/reference/trajectories.py",
    "companion/vehicle/allocation.py",
    "companion/vehicle/model.py",
    "companion/tools/sim.py",
    "sitl_model/physics.py",
]


class OptionalBuildExt(build_ext):
    """Builds the extensions for a regular install only, and never fails the install: all of
    them or none (a compiled module calls its compiled neighbours at C level, so a partial
    build would not import)."""

    def finalize_options(self) -> None:
        # Cython's translation happens here, before setuptools prepares each extension
        self.distribution.ext_modules = self._translated(self.distribution.ext_modules or [])
        super().finalize_options()

    def _translated(self, extensions: list) -> list:
        if self.inplace or getattr(self, "editable_mode", False):
            print("companion: editable install, the modules stay interpreted")
            return []
        if os.environ.get("COMPANION_PURE_PYTHON", "") not in ("", "0"):
            print("companion: COMPANION_PURE_PYTHON is set, the modules stay interpreted")
            return []
        try:
            from Cython.Build import cythonize

            # the generated C goes to the build folder, never beside the sources
            return cythonize(
                extensions, quiet=True, nthreads=os.cpu_count() or 1,
                build_dir=os.path.join("build", "cython"),
                compiler_directives={
                    "language_level": 3,
                    # type hints document; only .pxd files declare C types
                    "annotation_typing": False,
                })
        except Exception as exc:  # no Cython (e.g. --no-build-isolation), a Cython error
            print(f"companion: not compiled ({exc}); the modules stay interpreted")
            return []

    def run(self) -> None:
        self.parallel = self.parallel or os.cpu_count() or 1
        try:
            super().run()
        except Exception as exc:  # no compiler, no Python headers: run interpreted
            self.extensions = []
            print(f"companion: compiled modules not built ({exc}); the modules run interpreted")
        self._remove_stale_extensions()

    def _remove_stale_extensions(self) -> None:
        """Delete every extension module in the build folder that this build did not make
        (one of an earlier build with another module list, or of a failed one): the wheel
        takes the whole folder, and a stale extension would shadow its newer source."""
        keep = {os.path.abspath(path) for path in self.get_outputs()}
        suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
        for package in ("companion", "sitl_model"):
            for folder, _, names in os.walk(os.path.join(self.build_lib, package)):
                for name in names:
                    path = os.path.abspath(os.path.join(folder, name))
                    if name.endswith(suffixes) and path not in keep:
                        os.remove(path)


def _extensions() -> list:
    from setuptools import Extension

    # no debugging symbols in the installed modules on Linux (30 MB against 5 MB on disk)
    link_args = ["-s"] if sys.platform.startswith("linux") else []
    return [Extension(path[:-3].replace("/", "."), [path],
                      extra_compile_args=["-O2", "-ffp-contract=off"],
                      extra_link_args=link_args)
            for path in COMPILED_MODULES]


setup(ext_modules=_extensions(), cmdclass={"build_ext": OptionalBuildExt})
