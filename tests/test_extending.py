"""The worked example of docs/extending.md: a plugin package installed with pip, found by its
entry points, meeting the contract suites and running a recipe; and the contract's word to a
plugin that cannot serve a structured space."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gaitctl import registry
from gaitctl.optimisers.base import Optimiser
from gaitctl.testing import OptimiserContract, contract_spaces

from conftest import ROOT

EXAMPLE = ROOT / "examples" / "gaitctl-example-plugin"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The example installed with pip into a folder of its own (no network, no build isolation)."""
    work = tmp_path_factory.mktemp("plugin")
    shutil.copytree(EXAMPLE, work / "source")  # pip's build leaves nothing in the repository
    target = work / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(work / "source")], check=True, timeout=300)
    return work, target


def test_the_example_plugin_installs_registers_passes_the_contracts_and_runs(installed, monkeypatch):
    work, target = installed
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}
    contracts = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(work / "source" / "tests")],
                               cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert contracts.returncode == 0, contracts.stdout[-3000:]
    assert "7 passed" in contracts.stdout  # four optimiser checks, three robot checks
    ran = subprocess.run([sys.executable, "-m", "gaitctl", "run", str(work / "source" / "recipe.yaml"), "--output",
                          str(work / "run")], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr
    assert "end completed" in ran.stdout and "stiffness=" in ran.stdout
    report = subprocess.run([sys.executable, "-m", "gaitctl", "report", str(work / "run"), "--format", "json"],
                            cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert '"score_unit": "m/s"' in report.stdout


class Simple(Optimiser):
    """What a first plugin looks like: numbers and choices only, no check() of its own."""

    def ask(self, rng):
        return self.space.sample(rng)


class Overconfident(Simple):
    @classmethod
    def check(cls, config, space):
        return []  # forgets super().check(): accepts structured spaces it cannot serve


def _contract(monkeypatch, cls):
    monkeypatch.setattr(registry, "resolve", lambda group, kind: cls)
    return type("C", (OptimiserContract,), {"kind": "simple"})()


def test_a_simple_plugin_is_tested_on_the_spaces_it_can_serve(monkeypatch):
    contract = _contract(monkeypatch, Simple)
    structured = {name for name, space in contract_spaces().items() if not space.is_vector}
    assert structured and set(contract.supported_spaces()) == set(contract_spaces()) - structured
    for name in dir(contract):
        if name.startswith("test_"):
            getattr(contract, name)()
    problems = Simple.check(Simple.Config(), contract_spaces()["controller"])
    assert problems and "structured" in problems[0][1]  # a recipe error, before anything runs


def test_a_plugin_that_accepts_a_space_it_cannot_serve_is_told_what_to_implement(monkeypatch):
    contract = _contract(monkeypatch, Overconfident)
    with pytest.raises(AssertionError, match=r"handles_structured.*super\(\)\.check"):
        contract.test_stays_inside_space_and_constraints()
