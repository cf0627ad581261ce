"""A robot that is a Python callable: for trying strategies in simulation and plugging in
simulators of one's own.

The callable receives {parameter name: value} (and the repeat's `rng` if it has a parameter
of that name) and returns a score, higher being better, or a mapping with `score` and any of
`observations` (dict), `artifacts` ({name: array}) and `events` (list of dicts such as
{"event": "reset", "reason": "halted"}). Raising gaitctl.core.errors.RobotFault fails the attempt
(retried, as a rig's fault is); any other exception ends the run with an error naming the target.
If the target is a class it is instantiated once per run (with the run's `seed` if its
constructor takes one), so it can keep state between trials, as an online learner's robot does; its `safe_state()` and `close()` methods, if it
has them, are called when the runner applies the safe state and closes the robot.

The target's module is looked for in the working directory first, then on the import path
(PYTHONPATH, installed packages), under `gaitctl` as under `python -m gaitctl`. `score_unit`
names the unit of what it returns, for reports and the live view.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import math
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core import registry, sourcehash
from gaitctl.core.errors import GaitctlError, RobotFault
from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution

_RESULT_KEYS = {"score", "observations", "artifacts", "events"}


class TargetError(GaitctlError):
    """The user's target raised an exception of its own: a fault in their code, not a
    trial's (which the target says by raising RobotFault) nor gaitctl's."""


class FunctionRobotConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    target: str = Field(pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$",
                        description='"package.module:callable"')
    noise_std: float = Field(0.0, ge=0.0, description="trial-to-trial variation added to the score")
    arguments: dict[str, Any] = Field(default_factory=dict, description="keyword arguments for the target "
                                                                        "(for a class: its constructor)")
    score_unit: str = Field("", max_length=40, description='the unit of the score the target returns ("mm/s"), '
                                                           "shown by reports and the live view")


@contextmanager
def _working_directory_importable() -> Iterator[None]:
    """The working directory on the import path while a target is imported, as `python -m
    gaitctl` has it and the `gaitctl` console script (whose path starts at its bin/) has not."""
    cwd = os.getcwd()
    if any(os.path.abspath(entry or os.curdir) == cwd for entry in sys.path):
        yield
        return
    sys.path.insert(0, cwd)
    try:
        yield
    finally:
        sys.path.remove(cwd)


def load_target(reference: str) -> Any:
    """The object "module:attribute" names; a module found neither in the working directory nor
    on the import path is an ImportError saying where it was looked for."""
    module = reference.partition(":")[0]
    try:
        with _working_directory_importable():
            return registry.load(reference)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
            raise  # a module the target's module imports is missing: its own message says which
        pythonpath = os.environ.get("PYTHONPATH")
        raise ModuleNotFoundError(
            f"no module {exc.name!r} in the working directory ({os.getcwd()}), on PYTHONPATH "
            f"({pythonpath if pythonpath else 'not set'}) or among the installed packages; run gaitctl from the "
            f"folder that holds {exc.name.replace('.', '/')}.py, or add that folder to PYTHONPATH",
            name=exc.name) from None


def _target_module(reference: str):
    with _working_directory_importable():
        return importlib.import_module(reference.partition(":")[0])


class FunctionRobot(Robot):
    Config = FunctionRobotConfig
    provides_truth = True
    labels = frozenset({"score_unit"})

    @classmethod
    def check(cls, config: FunctionRobotConfig, space) -> list[tuple[tuple, str]]:
        try:
            target = load_target(config.target)
        except (ImportError, AttributeError) as exc:
            return [(("target",), f"cannot load {config.target!r}: {exc}")]
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the module is the user's and may fail any way on import
            return [(("target",), f"cannot load {config.target!r}: its module raised {type(exc).__name__}: {exc}")]
        if not callable(target):
            return [(("target",), f"{config.target!r} is not callable")]
        check_space = getattr(target, "check_space", None)  # a standard problem: gaitctl.systems.functions.objectives.Problem
        return [(("target",), message) for message in check_space(space)] if callable(check_space) else []

    @classmethod
    def warnings(cls, config: FunctionRobotConfig, space) -> list[tuple[tuple, str]]:
        module_name, _, name = config.target.partition(":")
        try:
            moved = getattr(_target_module(config.target), "__homes__", None)  # an old path of a moved module
            home = load_target(config.target).__module__ if moved else None
        except (Exception, SystemExit):  # noqa: BLE001 - check() reports a target that cannot be loaded
            return []
        if home is None:
            return []
        return [(("target",), f"{module_name} has moved: write {home}:{name}")]

    @classmethod
    def identity(cls, config: FunctionRobotConfig) -> dict[str, Any]:
        """The hash of the file that defines the target: an edited objective is a new experiment."""
        try:
            module = _target_module(config.target)
            if getattr(module, "__file__", None) is None:  # a moved module's old path: hash where it lives now
                module = importlib.import_module(load_target(config.target).__module__)
            source = inspect.getsourcefile(module)
            if not source:
                return {}
            return {"target_source_sha256": sourcehash.source_sha256([Path(source)], Path(source).parent)}
        except (Exception, SystemExit):  # noqa: BLE001 - a target that cannot be loaded is reported by check()
            return {}

    @classmethod
    def score_unit(cls, config: FunctionRobotConfig) -> str:
        return config.score_unit

    def connect(self) -> None:
        target = self._guarded(load_target, self.config.target)
        arguments = self.config.arguments
        if inspect.isclass(target):
            if "seed" in inspect.signature(target).parameters and "seed" not in arguments:
                arguments = {**arguments, "seed": self.seed}  # a simulator of one's own, seeded by the run
            self._call: Callable[..., Any] = self._guarded(target, **arguments)
        else:
            self._call = functools.partial(target, **arguments) if arguments else target
        try:
            self._wants_rng = "rng" in inspect.signature(self._call).parameters
        except (TypeError, ValueError):
            self._wants_rng = False

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        result = self._guarded(self._call, dict(params), **({"rng": rng} if self._wants_rng else {}))
        if isinstance(result, Mapping):
            unknown = set(result) - _RESULT_KEYS
            if "score" not in result or unknown:
                raise GaitctlError(f"{self.config.target} returned a mapping with keys {sorted(result)}; "
                                   f"it needs 'score' and may have {sorted(_RESULT_KEYS - {'score'})}")
            score = result["score"]
        else:
            result, score = {}, result
        if isinstance(score, bool) or not isinstance(score, (int, float, np.floating, np.integer)):
            raise GaitctlError(f"{self.config.target} returned score {score!r}; expected a number")
        if not math.isfinite(score):
            raise RobotFault(f"{self.config.target} returned a non-finite score ({score})")
        noise = rng.normal(0.0, self.config.noise_std) if self.config.noise_std else 0.0
        return Execution(
            truth=float(score) + noise,
            observations=dict(result.get("observations", {})),
            artifacts={k: np.asarray(v) for k, v in result.get("artifacts", {}).items()},
            events=[dict(e) for e in result.get("events", [])],
        )

    def _guarded(self, call: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """call(...), with the user's own exceptions told as the target's, not gaitctl's; gaitctl's
        errors (a RobotFault, a signal's Aborted) pass as they are."""
        try:
            return call(*args, **kwargs)
        except GaitctlError:
            raise
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the target is the user's code and may fail any way
            raise TargetError(f"the target {self.config.target} raised {type(exc).__name__}: {exc}") from exc

    def safe_state(self) -> None:
        self._delegate("safe_state")

    def close(self) -> None:
        self._delegate("close")

    def _delegate(self, method: str) -> None:
        """A class target may define safe_state() and close() of its own."""
        found = getattr(getattr(self, "_call", None), method, None)
        if callable(found):
            self._guarded(found)
