"""Every registered optimiser passes the optimiser contract; built-in robots the robot one."""

import helpers
import pytest

from gaitctl.core import registry
from gaitctl.core.extras import missing
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.systems.biped.contract import ANKLE_POLICY, ankle_policy_bump, blind_policy
from gaitctl.testing import OptimiserContract, RobotContract

OPTIONS: dict[str, dict] = {  # per-kind options for kinds whose defaults do not suffice
    # the GP peers refit on every ask: a short design and few asks keep the contract quick
    "optuna_gp": {"n_startup_trials": 3},
    "skopt_gp": {"n_initial_points": 3, "acq_optimizer": "sampling", "acq_func": "EI"},
}
TRIALS = {"optuna_gp": 8, "skopt_gp": 6}  # per-kind asks per drive, where the default 30 is slow
# Learns from its robot's recordings, not from scores alone, so a bump objective cannot drive
# it; test_cpg_bootstrap.py runs it through the runner (same seed, same gaits; resume).
MODEL_BASED = {"cpg_bootstrap"}


class PolicyContract(OptimiserContract):
    """The contract with a tile-coded ankle policy's space too, driven by the biped's own objective."""

    def spaces(self):
        return {**super().spaces(), "ankle-policy": ParameterSpace.from_spec(SpaceSpec.model_validate(ANKLE_POLICY))}

    def objective(self, space):
        return ankle_policy_bump() if "policy" in space.dimensions else super().objective(space)

    def guess(self, space, rng):
        return blind_policy(rng) if "policy" in space.dimensions else super().guess(space, rng)


@pytest.mark.parametrize("kind", [k for k in registry.names("optimisers") if k not in MODEL_BASED])
@pytest.mark.parametrize("check", [name for name in dir(OptimiserContract) if name.startswith("test_")])
def test_every_registered_optimiser_meets_the_contract(kind, check):
    cls = registry.resolve("optimisers", kind)
    needed = missing(*cls.needs(cls.Config(**OPTIONS.get(kind, {}))))  # an optional extra not installed
    if needed:
        helpers.unavailable(f"{kind} {needed}")
    contract = type(f"Contract_{kind}", (PolicyContract,),
                    {"kind": kind, "options": OPTIONS.get(kind, {}), "trials": TRIALS.get(kind, 30)})()
    getattr(contract, check)()


class TestFunctionRobot(RobotContract):
    kind = "function"
    options = {"target": "helpers:noisy", "noise_std": 0.1}
    space_spec = {"dimensions": {"x": {"low": 0, "high": 1}, "y": {"low": 0, "high": 1, "step": 0.5}}}


def test_the_contract_catches_a_nondeterministic_optimiser(monkeypatch):
    import numpy as np

    from gaitctl.optimisers.random_search import RandomSearch

    hidden = np.random.default_rng()
    monkeypatch.setattr(RandomSearch, "ask", lambda self, rng: self.space.sample(hidden))
    contract = type("C", (OptimiserContract,), {"kind": "random"})()
    with pytest.raises(AssertionError, match="not deterministic"):
        contract.test_same_seed_gives_same_sequence()


def test_the_contract_catches_an_optimiser_that_ignores_constraints(monkeypatch):
    from gaitctl.optimisers.random_search import RandomSearch

    monkeypatch.setattr(RandomSearch, "ask", lambda self, rng: self.space.decode(rng.random(len(self.space.free))))
    contract = type("C", (OptimiserContract,), {"kind": "random"})()
    with pytest.raises(AssertionError, match="violates constraint"):
        contract.test_stays_inside_space_and_constraints()


def test_the_contract_catches_an_optimiser_that_does_not_search(monkeypatch):
    from gaitctl.optimisers.random_search import RandomSearch

    worst = {}

    def stuck(self, rng):
        if id(self.space) not in worst:
            rng0 = np.random.default_rng(0)
            worst[id(self.space)] = min((self.space.sample(rng0) for _ in range(300)),
                                        key=lambda p: -np.abs(self.space.encode(p) - 0.5).sum())
        return worst[id(self.space)]

    import numpy as np
    monkeypatch.setattr(RandomSearch, "ask", stuck)
    contract = type("C", (OptimiserContract,), {"kind": "random"})()
    with pytest.raises(AssertionError, match="blind guess"):
        contract.test_beats_nothing_at_all_on_a_smooth_bump()
