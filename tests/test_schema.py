"""The recipe JSON Schema (`gaitctl schema`) and the examples in the documentation: every
shipped recipe and every YAML example passes both the loader and, for recipes, the schema."""

from __future__ import annotations

import json
import re
import sys

import jsonschema
import pytest
import yaml
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.campaign.expand import load_campaign
from gaitctl.apps.cli import app
from gaitctl.apps.session.model import load_session
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe

# campaign files are not recipes: tests/test_campaign.py validates them
RECIPES = sorted(p for p in (ROOT / "recipes").rglob("*.yaml") if "campaigns" not in p.parts)
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_FENCE = re.compile(r"^```ya?ml\n(.*?)^```", re.M | re.S)
_PYTHON = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def examples() -> list[tuple[str, str]]:
    found = []
    for doc in DOCS:
        for i, match in enumerate(_FENCE.finditer(doc.read_text())):
            line = doc.read_text()[:match.start()].count("\n") + 2
            found.append((f"{doc.name}:{line}", match.group(1)))
    return found


def own_module(where: str, data: dict) -> tuple[str, str] | None:
    """(module, source) of a function robot's target that the example's own doc defines in a
    Python example (docs/extending.md's finbot.py), to be put beside the recipe as the doc says."""
    robot = data.get("robot") or {}
    module, _, function = str(robot.get("target", "")).partition(":")
    if robot.get("kind") != "function" or "." in module:
        return None
    doc = next(d for d in DOCS if d.name == where.partition(":")[0])
    sources = [m.group(1) for m in _PYTHON.finditer(doc.read_text()) if f"\ndef {function}(" in m.group(1)]
    return (module, sources[0]) if sources else None


@pytest.fixture(scope="module")
def validator():
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0, result.output
    schema = json.loads(result.output)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _schema_errors(validator, data) -> list[str]:
    return [f"{'.'.join(map(str, e.absolute_path))}: {e.message[:200]}" for e in validator.iter_errors(data)]


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_recipe_passes_the_loader_and_the_schema(validator, monkeypatch, path):
    monkeypatch.chdir(ROOT)
    load_recipe(path)
    assert _schema_errors(validator, yaml.safe_load(path.read_text())) == []


@pytest.mark.parametrize("where, text", examples(), ids=[w for w, _ in examples()])
def test_every_yaml_example_in_the_docs_loads(validator, tmp_path, monkeypatch, where, text):
    monkeypatch.chdir(ROOT)  # examples name the project's paths
    data = yaml.safe_load(text)
    path = tmp_path / "example.yaml"
    path.write_text(text)
    if "queue" in data:
        load_session(path)
    elif "problems" in data and "optimisers" in data:
        load_campaign(path)
    elif "robot" in data:
        module = own_module(where, data)
        if module:  # run from the folder holding the robot's module, as the doc says
            (tmp_path / f"{module[0]}.py").write_text(module[1])
            monkeypatch.chdir(tmp_path)
            monkeypatch.delitem(sys.modules, module[0], raising=False)
        try:
            load_recipe(path)
        finally:
            if module:
                sys.modules.pop(module[0], None)  # the next example's module of that name is its own
        assert _schema_errors(validator, data) == []
    elif "rig" in data and "kind" in data:
        load_profile(path)
    else:
        pytest.fail(f"{where}: not a recipe, session, campaign or profile; say which the example is")


def test_the_docs_have_examples():
    assert any(where.startswith("README.md") for where, _ in examples())


@pytest.mark.parametrize("fragment, value", [
    ("budget", {"trials": 3, "wall_clock": "2h"}),
    ("budget", {"trials": 3, "wall_clock": "1h30m"}),
    ("budget", {"trials": 3, "wall_clock": 90}),
    ("space", {"dimensions": {"k": 7, "g": ["trot", "pace"], "name": "left", "x": {"low": 0, "high": 1}}}),
])
def test_the_schema_accepts_the_loaders_shorthands(validator, tmp_path, fragment, value):
    data = {"name": "short", "robot": {"kind": "function", "target": "gaitctl.systems.functions.objectives:zero"},
            "space": {"dimensions": {"x": {"low": 0, "high": 1}}}, "optimiser": {"kind": "random"},
            "budget": {"trials": 2}, fragment: value}
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(data))
    load_recipe(path)
    assert _schema_errors(validator, data) == []


@pytest.mark.parametrize("fragment, value", [
    ("budget", {"trials": 3, "wall_clock": "soon"}),
    ("budget", {"trials": 3, "wall_clock": -1}),
    ("space", {"dimensions": {"k": True}}),
    ("robot", {"kind": "function"}),
])
def test_the_schema_still_refuses_what_the_loader_refuses(validator, fragment, value):
    data = {"name": "short", "robot": {"kind": "function", "target": "gaitctl.systems.functions.objectives:zero"},
            "space": {"dimensions": {"x": {"low": 0, "high": 1}}}, "optimiser": {"kind": "random"},
            "budget": {"trials": 2}, fragment: value}
    assert _schema_errors(validator, data)
