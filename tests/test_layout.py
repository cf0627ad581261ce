"""The package layout is the architecture (docs/architecture.md): layers import only the layers
below them, no system imports another, no file imports one that imports it back."""

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gaitctl"
LAYERS = ("core", "runs", "bo", "optimisers", "rigs", "report", "systems", "apps", "testing")


def _lint_imports(source: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(source)}
    command = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"
    return subprocess.run([sys.executable, "-c", command, "--config", str(cwd / "pyproject.toml")],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_import_contracts_hold():
    result = _lint_imports(ROOT, ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


@pytest.mark.parametrize("violation", [
    ("core/errors.py", "from gaitctl.apps import cli as _cli  # noqa\n"),           # a layer importing one above
    ("systems/biped/tiles.py", "from gaitctl.systems.millirobot import model  # noqa\n"),  # one system another
])
def test_a_deliberate_violation_breaks_the_contract(tmp_path, violation):
    shutil.copytree(PACKAGE, tmp_path / "src" / "gaitctl", ignore=shutil.ignore_patterns("__pycache__", "static"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    file, line = violation
    with open(tmp_path / "src" / "gaitctl" / file, "a") as f:
        f.write(line)
    result = _lint_imports(tmp_path / "src", tmp_path)
    assert result.returncode != 0 and "BROKEN" in result.stdout.upper(), result.stdout


def test_no_file_imports_a_file_that_imports_it_back():
    graph = grimp.build_graph("gaitctl", exclude_type_checking_imports=True)
    modules = sorted(graph.modules)
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(module):
        state[module] = 1
        stack.append(module)
        for imported in sorted(graph.find_modules_directly_imported_by(module)):
            if state.get(imported) == 1:
                cycles.append(stack[stack.index(imported):] + [imported])
            elif imported not in state:
                visit(imported)
        stack.pop()
        state[module] = 2

    for module in modules:
        if module not in state:
            visit(module)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_the_top_level_is_a_handful_of_packages_that_name_their_layer():
    entries = sorted(p.name for p in PACKAGE.iterdir() if p.name != "__pycache__")
    assert entries == sorted(["__init__.py", "__main__.py", *LAYERS])
    for name in LAYERS:
        doc = importlib.import_module(f"gaitctl.{name}").__doc__
        assert doc and "layer" in doc.lower(), f"gaitctl.{name}'s docstring does not say its layer"


def test_each_system_is_found_under_one_folder():
    from importlib.metadata import distribution

    entries = [e for e in distribution("gaitctl").entry_points if e.group.startswith("gaitctl.")]
    systems = {"millirobot", "quadratot", "biped", "soft_arm"}
    for system in systems:
        own = [e.value for e in entries if e.name == system and e.group in ("gaitctl.robots", "gaitctl.reports")]
        assert len(own) == 2 and all(v.startswith(f"gaitctl.systems.{system}.") for v in own), own
    for kind, system in {"actor_critic": "biped", "biped_feedback": "biped", "cpg_bootstrap": "soft_arm",
                         "hyperneat": "quadratot"}.items():
        (value,) = [e.value for e in entries if e.group == "gaitctl.optimisers" and e.name == kind]
        assert value.startswith(f"gaitctl.systems.{system}."), value


@pytest.mark.parametrize("old, name, new", [
    ("gaitctl.robots.base", "Robot", "gaitctl.core.robot"),
    ("gaitctl.optimisers.base", "Optimiser", "gaitctl.core.optimiser"),
    ("gaitctl.trackers.base", "Tracker", "gaitctl.core.tracker"),
    ("gaitctl.profiles", "CoilProfile", "gaitctl.systems.millirobot.profile"),
    ("gaitctl.profiles", "load_profile", "gaitctl.core.profiles"),
    ("gaitctl.trial", "Execution", "gaitctl.core.trial"),
    ("gaitctl.errors", "RobotFault", "gaitctl.core.errors"),
    ("gaitctl.rigcheck", "Check", "gaitctl.rigs.check"),
    ("gaitctl.functions", "RandomBump", "gaitctl.systems.quadratot.bump"),
])
def test_the_old_import_paths_plugins_use_still_import_with_a_warning(old, name, new):
    script = (f"import warnings; warnings.simplefilter('error')\n"
              f"try:\n    from {old} import {name}\nexcept DeprecationWarning as w:\n    print('warned', w)\n"
              f"warnings.simplefilter('ignore')\nfrom {old} import {name} as found\n"
              f"import {new}\nassert found is {new}.{name}\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"warned {old} moved to" in result.stdout and new in result.stdout


def test_a_recipe_naming_a_moved_target_runs_and_is_told_its_new_path(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    monkeypatch.chdir(tmp_path)
    recipe = (ROOT / "recipes" / "functions" / "branin.yaml").read_text()
    (tmp_path / "old.yaml").write_text(recipe.replace("gaitctl.systems.functions.objectives:", "gaitctl.functions:"))
    result = CliRunner().invoke(app, ["run", "old.yaml", "--output", "run", "--set", "budget.trials=2", "-q"])
    assert result.exit_code == 0, result.output
    assert "robot.target: gaitctl.functions has moved: write gaitctl.systems.functions.objectives:branin" in result.stderr
