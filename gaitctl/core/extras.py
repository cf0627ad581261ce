"""Optional packages: what a component needs beyond the base install, and the extra of gaitctl
that brings it (`pip install 'gaitctl[quadratot]'`).

A component names its needs (`Component.needs`); the recipe check reports a missing one at the
component's `kind` before anything runs, and code that reaches such a package outside a recipe
(a rig check, a calibration) calls `require` first. Nothing here imports the packages: finding
them is enough, so the base install stays light.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

from .errors import EXIT_BAD_INPUT, GaitctlError


@dataclass(frozen=True)
class Extra:
    """Modules (import names) that an extra of gaitctl installs, and what a person calls them."""

    name: str  # the extra: pip install 'gaitctl[name]'
    modules: tuple[str, ...]
    label: str  # "MuJoCo", "Optuna and PyTorch"


class MissingExtra(GaitctlError):
    """An optional package is not installed: bad input for this install (exit 2)."""

    exit_code = EXIT_BAD_INPUT


def installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # ValueError: blocked in sys.modules (set to None)
        return False


def missing(*extras: Extra) -> str | None:
    """'needs MuJoCo: pip install 'gaitctl[quadratot]'' for the first extra with a module not
    installed here, or None when every one is."""
    for extra in extras:
        if not all(installed(m) for m in extra.modules):
            return f"needs {extra.label}: pip install 'gaitctl[{extra.name}]'"
    return None


def require(what: str, *extras: Extra) -> None:
    """Raise MissingExtra ("`what` needs ...") unless every extra is installed."""
    why = missing(*extras)
    if why:
        raise MissingExtra(f"{what} {why}")
