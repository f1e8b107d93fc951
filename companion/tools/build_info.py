"""Which of the package's modules run compiled (the optional Cython build of ``setup.py``).

A regular install compiles the simulator's and controller's hot modules from their own
``.py`` files; an editable install, ``COMPANION_PURE_PYTHON=1`` at install or a machine
without a C compiler leaves everything interpreted, and ``COMPANION_INTERPRETED=1`` at run
time runs an installed compiled build interpreted (``companion/__init__.py``). Both compute
the same floats; the compiled build is faster (``companion bench sim`` measures both).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
from pathlib import Path

import companion

_PACKAGES = ("companion", "sitl_model")


def compiled_modules() -> list[str]:
    """Dotted names of the modules that run compiled in this process, sorted: none when
    ``COMPANION_INTERPRETED=1``, else the installed compiled extensions (found on disk:
    nothing is imported, so asking does not load the SITL)."""
    if companion.interpreted_asked():
        return []
    return compiled_on_disk()


def compiled_on_disk() -> list[str]:
    """Dotted names of the installed modules that have a compiled extension, sorted."""
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    names = []
    for package in _PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            continue
        for location in spec.submodule_search_locations:
            root = Path(location)
            for path in root.rglob("*"):
                if path.name.endswith(suffixes):
                    stem = path.name.split(".", 1)[0]
                    parts = path.relative_to(root).parent.parts
                    names.append(".".join((package, *parts, stem)))
    return sorted(names)


def build_description() -> str:
    """One line for ``--version``: the version and which build runs."""
    from companion import __version__

    compiled = compiled_modules()
    if not compiled:
        on_disk = compiled_on_disk()
        if on_disk:
            return (f"companion {__version__} (interpreted: {companion.INTERPRETED_ENV} is set; "
                    f"{len(on_disk)} modules are installed compiled)")
        return f"companion {__version__} (interpreted)"
    return f"companion {__version__} ({len(compiled)} modules compiled: {', '.join(compiled)})"
