"""Offboard companion running the Kumar-Roy-Sujit geometric tracking controller.

A regular install compiles the hot modules (setup.py, docs/design.md "Compiled build");
``COMPANION_INTERPRETED=1`` in the environment makes this process run every module of
``companion`` and ``sitl_model`` from its ``.py`` file instead, without reinstalling (to
compare the two, or to rule the compiled build out).
"""

import os as _os

__version__ = "0.1.0"

INTERPRETED_ENV = "COMPANION_INTERPRETED"


def interpreted_asked() -> bool:
    """Whether this process was asked to run every module interpreted."""
    return _os.environ.get(INTERPRETED_ENV, "") not in ("", "0")


class _SourceOnlyFinder:
    """A meta path finder that loads this project's modules from their ``.py`` files only
    (ahead of the compiled extensions beside them); every other module as usual."""

    _PREFIXES = ("companion.", "sitl_model.")

    @classmethod
    def find_spec(cls, name, path, target=None):
        if not name.startswith(cls._PREFIXES) or not path:
            return None
        from importlib.machinery import SOURCE_SUFFIXES, FileFinder, SourceFileLoader

        for entry in path:
            spec = FileFinder(entry, (SourceFileLoader, SOURCE_SUFFIXES)).find_spec(name)
            if spec is not None:
                return spec
        return None


def _install_source_only_finder() -> None:
    import sys

    if interpreted_asked() and _SourceOnlyFinder not in sys.meta_path:
        sys.meta_path.insert(0, _SourceOnlyFinder)


_install_source_only_finder()
