"""Top layer, beside the applications: contract suites that every optimiser and robot must pass,
shipped for plugin authors too.

Subclass in a test module and set the class attributes; pytest collects the `test_` methods:

    class TestMyOptimiser(OptimiserContract):
        kind = "my-optimiser"
        options = {"step": 0.1}
"""

from __future__ import annotations

import json
import math
from typing import Any, Callable, ClassVar

import numpy as np

from gaitctl.core import registry
from gaitctl.core.optimiser import Optimiser, ask_rng
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus
from gaitctl.runs.online import is_online

Objective = Callable[[dict[str, Any]], float]


def contract_spaces() -> dict[str, ParameterSpace]:
    """Spaces of each shape the runner can hand an optimiser."""
    specs = {
        "continuous-constrained": {"dimensions": {"x": {"low": -1, "high": 3, "unit": "mm"},
                                                  "y": {"low": 0, "high": 1}},
                                   "constraints": ["x + 2*y <= 3.5", "x - y >= -1.5"]},
        "grid-constrained": {"dimensions": {"a": {"low": 0, "high": 12, "step": 1},
                                            "b": {"segments": [{"low": 0.5, "high": 2, "step": 0.25},
                                                               {"low": 2, "high": 20, "step": 2}]},
                                            "c": {"choices": [1, 2, 4, 8]},
                                            "d": {"value": 30}},
                             "constraints": ["b - a >= -6"]},
        "mixed": {"dimensions": {"x": {"low": 0, "high": 1}, "n": {"low": 0, "high": 10, "step": 2},
                                 "gait": {"choices": ["trot", "pace", "bound"]}, "k": 7}},
        "controller": {"dimensions": {"weights": {"structured": True}, "genome": {"structured": True}}},
    }
    return {name: ParameterSpace.from_spec(SpaceSpec.model_validate(spec)) for name, spec in specs.items()}


def bump(space: ParameterSpace) -> Objective:
    """A smooth Gaussian bump peaking inside the feasible set (in unit-cube coordinates; for a
    controller space, around a fixed 9 x 3 weight matrix). A space of another structure (a
    tile-coded policy) needs its system's own objective: `OptimiserContract.objective`."""
    if not space.is_vector:
        if "weights" not in space.dimensions:
            raise NotImplementedError(f"no generic bump over {', '.join(space.names)}: override "
                                      "OptimiserContract.objective and guess for this space")
        target = np.random.default_rng(12345).uniform(-1.5, 1.5, (9, 3))
        return lambda params: math.exp(-float(np.mean((np.asarray(params["weights"]) - target) ** 2)) / 2)
    centre = space.encode(space.sample(np.random.default_rng(12345)))

    def objective(params: dict[str, Any]) -> float:
        u = space.encode(params)
        return math.exp(-float(np.sum((u - centre) ** 2)) / (2 * 0.25**2))
    return objective


def blind_guess(space: ParameterSpace, rng: np.random.Generator) -> dict[str, Any]:
    """A point chosen with no search at all: the baseline every optimiser must beat."""
    if not space.is_vector:
        return {"weights": rng.uniform(-3, 3, (9, 3)).tolist(), "genome": {}}
    return space.sample(rng)


def drive(optimiser: Optimiser, objective: Objective, n: int, seed: int,
          start: int = 0) -> list[tuple[dict[str, Any], float]]:
    """Ask/tell `n` times as the runner does, with perfect measurements."""
    history = []
    for index in range(start, start + n):
        if optimiser.stop_reason() is not None:
            break
        params = optimiser.ask(ask_rng(seed, index))
        score = objective(params)
        optimiser.tell(completed(index, params, score))
        history.append((params, score))
    return history


def completed(index: int, params: dict[str, Any], score: float) -> FinishedTrial:
    return FinishedTrial(index, dict(params), TrialStatus.COMPLETED, score, (Measurement(score),))


class OptimiserContract:
    kind: ClassVar[str]
    options: ClassVar[dict[str, Any]] = {}
    trials: ClassVar[int] = 30

    def make(self, space: ParameterSpace, seed: int = 7) -> Optimiser:
        cls = registry.resolve("optimisers", self.kind)
        return cls(cls.Config.model_validate(self.options), space=space, seed=seed)

    def supported_spaces(self) -> dict[str, ParameterSpace]:
        """The contract spaces the optimiser's `check` accepts: it is tested on those only, so
        `check` must refuse what `ask` cannot serve (the base class refuses structured spaces
        unless `handles_structured` is set)."""
        cls = registry.resolve("optimisers", self.kind)
        config = cls.Config.model_validate(self.options)
        offered = self.spaces()
        spaces = {name: s for name, s in offered.items() if not cls.check(config, s)}
        if not spaces:
            raise AssertionError(f"{self.kind}: its check() refuses every contract space "
                                 f"({', '.join(offered)}); it must accept at least one, or the contract "
                                 "must offer the space it searches (override spaces(), objective() and guess())")
        return spaces

    def spaces(self) -> dict[str, ParameterSpace]:
        """The spaces offered: `contract_spaces()`, and a subclass's own (a tile-coded policy)."""
        return contract_spaces()

    def objective(self, space: ParameterSpace) -> Objective:
        """What the optimiser is driven on in `space`: `bump`, unless a subclass knows better."""
        return bump(space)

    def guess(self, space: ParameterSpace, rng: np.random.Generator) -> dict[str, Any]:
        """A point of `space` chosen with no search: `blind_guess`, unless a subclass knows better."""
        return blind_guess(space, rng)

    def drive(self, name: str, space: ParameterSpace, seed: int) -> list[tuple[dict[str, Any], float]]:
        try:
            return drive(self.make(space, seed=seed), self.objective(space), self.trials, seed=seed)
        except Exception as exc:
            if space.is_vector or isinstance(exc, NotImplementedError):  # the contract's own gap: said as it is
                raise
            raise AssertionError(
                f"{self.kind} failed on the {name!r} space, which has structured dimensions ({exc}); its check() "
                "accepted that space, so either make ask() build structured values (and set handles_structured) "
                "or let check() start from super().check(config, space), which refuses such spaces") from exc

    def test_stays_inside_space_and_constraints(self) -> None:
        for name, space in self.supported_spaces().items():
            for params, _ in self.drive(name, space, seed=7):
                problem = space.violation(params)
                assert problem is None, f"{self.kind} on {name}: {problem}"

    def test_same_seed_gives_same_sequence(self) -> None:
        for name, space in self.supported_spaces().items():
            first = self.drive(name, space, seed=3)
            second = self.drive(name, space, seed=3)
            assert [p for p, _ in first] == [p for p, _ in second], f"{self.kind} on {name} is not deterministic"

    def test_replayed_history_gives_same_next_ask(self) -> None:
        for name, space in self.supported_spaces().items():
            history = self.drive(name, space, seed=5)
            for cut in sorted({0, 1, 4, len(history) // 2, len(history) - 1}):
                rebuilt = self.make(space, seed=5)
                for index, (params, score) in enumerate(history[:cut]):
                    rebuilt.tell(completed(index, params, score))
                assert rebuilt.ask(ask_rng(5, cut)) == history[cut][0], (
                    f"{self.kind} on {name}: ask {cut} after replay differs from the uninterrupted run")

    def test_beats_nothing_at_all_on_a_smooth_bump(self) -> None:
        for name, space in self.supported_spaces().items():
            objective = self.objective(space)
            rng = np.random.default_rng(99)
            baseline = float(np.median([objective(self.guess(space, rng)) for _ in range(500)]))
            best = max(score for _, score in self.drive(name, space, seed=11))
            assert best > baseline, f"{self.kind} on {name}: best {best:.3f} <= a blind guess's median {baseline:.3f}"


    def test_only_an_online_learner_has_final_parameters_and_they_are_of_its_space(self) -> None:
        for name, space in self.supported_spaces().items():
            if not is_online(self.kind):
                assert self.make(space).final_params() is None, f"{self.kind} is not online: final_params is None"
                continue
            optimiser = self.make(space, seed=3)
            drive(optimiser, self.objective(space), self.trials, seed=3)
            final = optimiser.final_params()
            assert final and set(final) <= set(space.names), f"{self.kind} on {name}: final parameters {final}"
            assert all(space.dimensions[k].contains(v) for k, v in final.items()), f"{self.kind} on {name}: {final}"
            json.dumps(final)  # the runner writes them into the end record


class RobotContract:
    kind: ClassVar[str]
    options: ClassVar[dict[str, Any]] = {}
    space_spec: ClassVar[dict[str, Any]]

    def make(self):
        cls = registry.resolve("robots", self.kind)
        space = ParameterSpace.from_spec(SpaceSpec.model_validate(self.space_spec))
        return cls(cls.Config.model_validate(self.options), space=space, seed=1), space

    def test_safe_state_and_close_are_idempotent_even_unconnected(self) -> None:
        robot, _ = self.make()
        for _ in range(2):
            robot.safe_state()
            robot.close()

    def test_same_generator_gives_same_execution(self) -> None:
        results = []
        for _ in range(2):
            robot, space = self.make()
            robot.connect()
            try:
                params = space.sample(np.random.default_rng(0))
                results.append(robot.execute(params, np.random.default_rng(42)))
            finally:
                robot.safe_state()
                robot.close()
        assert results[0].truth == results[1].truth
        assert results[0].observations == results[1].observations

    def test_truth_matches_provides_truth(self) -> None:
        robot, space = self.make()
        robot.connect()
        try:
            execution = robot.execute(space.sample(np.random.default_rng(1)), np.random.default_rng(2))
        finally:
            robot.close()
        if robot.provides_truth:
            assert execution.truth is not None and math.isfinite(execution.truth)
        else:
            assert execution.truth is None, "a robot without provides_truth must not fill truth"
