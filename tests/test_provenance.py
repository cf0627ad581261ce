"""What a run's header says it was made with: plugins by distribution and version, and the
source of a function robot's target, whose change is refused on resume like a changed recipe."""

from __future__ import annotations

import importlib.metadata
import sys
import textwrap

import pytest
from conftest import BASIC
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core import registry
from gaitctl.core.errors import InputError, RunStateError
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run


class _Dist:
    name, version = "gaitctl-centre", "1.4.2"


def _entry(name: str, value: str) -> importlib.metadata.EntryPoint:
    entry = importlib.metadata.EntryPoint(name, value, "gaitctl.optimisers")
    return entry._for(_Dist())


@pytest.fixture
def plugins(monkeypatch):
    def install(*entries):
        monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in entries if e.group == group])
        registry._plugins.cache_clear()
    yield install
    registry._plugins.cache_clear()


def test_a_plugin_that_shadows_a_built_in_kind_is_an_error(plugins, write):
    plugins(_entry("random", "helpers:CentreSearch.Impl"))
    result = CliRunner().invoke(app, ["validate", str(write(BASIC))])
    assert result.exit_code == 2
    assert "optimiser kind 'random' is built in, but the plugin helpers:CentreSearch.Impl (gaitctl-centre 1.4.2) " \
           "registers it too" in result.stderr


def test_two_plugins_with_one_kind_is_an_error(plugins, write):
    plugins(_entry("centre", "helpers:CentreSearch.Impl"), _entry("centre", "other:Centre"))
    with pytest.raises(InputError, match="registered by more than one plugin"):
        load_recipe(write(BASIC.replace("kind: random", "kind: centre")))


def test_the_header_records_the_plugin_and_the_target_source(plugins, write, tmp_path):
    plugins(_entry("centre", "helpers:CentreSearch.Impl"))
    run(load_recipe(write(BASIC.replace("kind: random", "kind: centre"))), tmp_path / "run")
    components = read_log(tmp_path / "run" / LOG_NAME).records[0]["components"]
    assert components["optimiser"] == {"kind": "centre", "entry_point": "helpers:CentreSearch.Impl",
                                       "distribution": "gaitctl-centre", "version": "1.4.2"}
    assert components["robot"]["kind"] == "function" and len(components["robot"]["target_source_sha256"]) == 64
    assert components["tracker"] == {"kind": "sim"}  # built in: gaitctl's version is in the header's versions


def test_a_changed_objective_is_refused_on_resume(tmp_path, monkeypatch, write):
    module = tmp_path / "objective_under_test.py"
    module.write_text("def score(params):\n    return params['x']\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    recipe = write(textwrap.dedent(BASIC).replace("helpers:bump", "objective_under_test:score")
                   .replace("trials: 12", "trials: 4"))
    run(load_recipe(recipe), tmp_path / "run")
    module.write_text("def score(params):\n    return -params['x']\n")
    sys.modules.pop("objective_under_test", None)
    with pytest.raises(RunStateError, match=r"(?s)the target's source changed since the run began \(function .* --force"):
        run(load_recipe(recipe), tmp_path / "run", resume=True)

