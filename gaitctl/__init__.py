"""gaitctl: an experiment runner for learning gait controllers on robots and their simulators.

The package is layered (docs/architecture.md). The import paths of the layout before it, which
plugins and recipes name (`gaitctl.robots.base`, `gaitctl.functions:branin`, ...), still import,
with a DeprecationWarning naming the new one."""

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gaitctl")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+source"


def load_run(path):
    """The run in a run directory, for analysis: `.header`, `.recipe`, `.trials` (final trial
    records), `.confirm`, `.status` and `.trials_frame()` (a pandas DataFrame, one row per
    trial). Reads the log without locking it, so a run in progress can be loaded."""
    from gaitctl.report.run import load_run as load

    return load(path)


#: Old module -> the modules its public names now live in, searched in order.
_MOVED = {
    "gaitctl.errors": ("gaitctl.core.errors",),
    "gaitctl.trial": ("gaitctl.core.trial",),
    "gaitctl.space": ("gaitctl.core.space",),
    "gaitctl.recipe": ("gaitctl.core.recipe",),
    "gaitctl.registry": ("gaitctl.core.registry",),
    "gaitctl.profiles": ("gaitctl.core.profiles", "gaitctl.rigs.servo_profile", "gaitctl.systems.millirobot.profile"),
    "gaitctl.rigcheck": ("gaitctl.rigs.check",),
    "gaitctl.robots": (),
    "gaitctl.robots.base": ("gaitctl.core.robot",),
    "gaitctl.trackers": (),
    "gaitctl.trackers.base": ("gaitctl.core.tracker",),
    "gaitctl.optimisers.base": ("gaitctl.core.optimiser",),
    "gaitctl.functions": ("gaitctl.systems.functions.objectives", "gaitctl.systems.quadratot.bump"),
}


class _Moved(types.ModuleType):
    """An old module path: each name is taken from where it lives now."""

    def __getattr__(self, name):
        for home in self.__homes__:
            module = importlib.import_module(home)
            if hasattr(module, name):
                return getattr(module, name)
        raise AttributeError(f"module {self.__name__!r} (moved to {', '.join(self.__homes__)}) has no {name!r}")


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Last on sys.meta_path: asked only for names no file answers."""

    def find_spec(self, name, path=None, target=None):
        if name not in _MOVED:
            return None
        return importlib.machinery.ModuleSpec(name, self, is_package=name in ("gaitctl.robots", "gaitctl.trackers"))

    def create_module(self, spec):
        module = _Moved(spec.name)
        module.__homes__ = _MOVED[spec.name]
        if spec.submodule_search_locations is not None:
            module.__path__ = []
        return module

    def exec_module(self, module):
        if module.__homes__:
            warnings.warn(f"{module.__name__} moved to {' and '.join(module.__homes__)}: import it from there",
                          DeprecationWarning, stacklevel=2)


if not any(isinstance(finder, _MovedFinder) for finder in sys.meta_path):
    sys.meta_path.append(_MovedFinder())
