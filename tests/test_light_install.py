"""The base install (`pip install gaitctl`, no extras) imports and runs without any extra's
packages, and a component that needs one says which extra to install (exit 2)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gaitctl.apps.cli import app

ROOT = Path(__file__).resolve().parents[1]
# Every import name the extras of pyproject.toml bring (not the base's dependencies).
EXTRA_MODULES = ("mujoco", "neat", "dynamixel_sdk", "cv2", "optuna", "torch", "skopt", "dask", "distributed",
                 "dask_jobqueue", "plotly", "pandas", "apprise")
BASE_LAYERS = ("core", "runs", "bo", "optimisers", "report")

# Put before the code a subprocess runs: importing any extra's package raises ImportError there,
# as it does in a base install, and every attempt is recorded.
BLOCKER = f"""
import importlib.abc, sys
class _NoExtras(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {EXTRA_MODULES!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked: an extra's package)", name=name)
        return None
sys.meta_path.insert(0, _NoExtras())
"""


def _python(code: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", BLOCKER + code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return _python(f"import sys, runpy; sys.argv = ['gaitctl', *{list(args)!r}]; "
                   "runpy.run_module('gaitctl', run_name='__main__')", cwd)


def test_the_blocker_blocks():
    result = _python("import mujoco")
    assert result.returncode == 1 and "blocked: an extra's package" in result.stderr


def test_the_cli_and_every_base_module_import_without_the_extras():
    code = f"""
import importlib, pkgutil
import gaitctl, gaitctl.apps.cli
failed = []
for layer in {BASE_LAYERS!r}:
    package = importlib.import_module("gaitctl." + layer)
    for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        try:
            importlib.import_module(module.name)
        except ImportError as exc:
            failed.append(f"{{module.name}}: {{exc}}")
print("\\n".join(failed) or "ok")
"""
    result = _python(code)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stdout + result.stderr


def test_the_quick_start_runs_and_reports_without_the_extras(tmp_path):
    run_dir = tmp_path / "quickstart"
    result = _cli("run", "recipes/quickstart.yaml", "--output", str(run_dir), "--quiet")
    assert result.returncode == 0, result.stderr
    end = json.loads((run_dir / "log.jsonl").read_text().splitlines()[-1])
    assert end["type"] == "end" and end["status"] == "completed"
    report = _cli("report", str(run_dir), "--format", "json")
    assert report.returncode == 0, report.stderr
    assert '"status": "completed"' in report.stdout


@pytest.mark.parametrize("recipe, blocked, error", [
    ("recipes/quadratot/sim_random.yaml", "mujoco", "robot.kind: quadratot needs MuJoCo: pip install 'gaitctl[quadratot]'"),
    ("recipes/quadratot/sim_hyperneat.yaml", "neat",
     "optimiser.kind: hyperneat needs neat-python: pip install 'gaitctl[quadratot]'"),
])
def test_a_component_without_its_extra_is_an_error_at_its_kind(monkeypatch, recipe, blocked, error):
    assert CliRunner().invoke(app, ["validate", recipe]).exit_code == 0
    monkeypatch.setitem(sys.modules, blocked, None)  # import raises ImportError, find_spec ValueError
    result = CliRunner().invoke(app, ["validate", recipe])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert error in result.stderr
    line = next(i for i, text in enumerate((ROOT / recipe).read_text().splitlines(), 1)
                if text.startswith(error.split(".")[0] + ":"))
    assert f"{recipe}:{line}:" in result.stderr


def test_a_camera_tracker_without_opencv_names_the_camera_extra(tmp_path, monkeypatch):
    recipe = tmp_path / "camera.yaml"
    recipe.write_text((ROOT / "recipes/quickstart.yaml").read_text()
                      .replace("tracker: {kind: sim, noise_std: 0.01}", "tracker: {kind: camera, device: 0}"))
    monkeypatch.setitem(sys.modules, "cv2", None)
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    line = recipe.read_text().splitlines().index("tracker: {kind: camera, device: 0}") + 1
    assert result.exit_code == 2
    assert f"camera.yaml:{line}:17: tracker.kind: camera needs OpenCV: pip install 'gaitctl[camera]'" in result.stderr


def test_a_real_servo_bus_without_the_sdk_names_the_servo_extra(tmp_path, monkeypatch):
    profile = tmp_path / "quadratot_rig.yaml"
    profile.write_text((ROOT / "hardware_profiles/quadratot_sim.yaml").read_text()
                       .replace("simulated: true", "simulated: false\nport: /dev/ttyUSB7"))
    recipe = tmp_path / "rig.yaml"
    recipe.write_text((ROOT / "recipes/quadratot/sim_random.yaml").read_text()
                      .replace("robot: {kind: quadratot", f"robot: {{kind: quadratot, profile: {profile}"))
    monkeypatch.setitem(sys.modules, "dynamixel_sdk", None)
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2
    assert "robot.kind: quadratot needs the Dynamixel SDK: pip install 'gaitctl[servo]'" in result.stderr
    check = CliRunner().invoke(app, ["rig", "check", str(profile)])
    assert check.exit_code == 2 and "Traceback" not in check.output
    assert "the servo bus /dev/ttyUSB7 needs the Dynamixel SDK: pip install 'gaitctl[servo]'" in check.stderr


def test_every_extra_named_is_in_pyproject_in_all_and_blocked_above():
    import tomllib

    from gaitctl.apps.campaign.expand import DASK_JOBQUEUE
    from gaitctl.apps.notify import APPRISE
    from gaitctl.optimisers.optuna_peers import OPTUNA, OPTUNA_GP
    from gaitctl.optimisers.skopt_gp import SkoptGP
    from gaitctl.rigs.dynamixel import DYNAMIXEL_SDK
    from gaitctl.rigs.trackers.camera import OPENCV
    from gaitctl.systems.quadratot.hyperneat import NEAT
    from gaitctl.systems.quadratot.robot import MUJOCO
    from gaitctl.systems.soft_arm.forward_model import TORCH

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    in_all = declared["all"][0].removeprefix("gaitctl[").removesuffix("]").split(",")
    assert sorted(in_all) == sorted(set(declared) - {"all", "test"})
    for extra in (APPRISE, DASK_JOBQUEUE, OPTUNA, OPTUNA_GP, SkoptGP.requires, DYNAMIXEL_SDK, OPENCV, NEAT, MUJOCO,
                  TORCH):
        assert extra.name in in_all, extra
        assert set(extra.modules) <= set(EXTRA_MODULES), extra


def test_every_data_file_in_the_package_is_installed_with_it():
    """A wheel holds a package's .py files and what pyproject.toml's package-data names: a data
    file left out (a calibration) is missing from every non-editable install."""
    import fnmatch
    import tomllib

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    data = [p for p in (ROOT / "gaitctl").rglob("*") if p.is_file() and p.suffix not in (".py", ".pyc")
            and "__pycache__" not in p.parts]
    assert data  # the calibrations, at least
    missing = []
    for path in data:
        package = path.parent
        while not (package / "__init__.py").exists():
            package = package.parent
        name = ".".join(package.relative_to(ROOT).parts)
        inside = path.relative_to(package).as_posix()
        if not any(fnmatch.fnmatch(inside, pattern) for pattern in declared.get(name, [])):
            missing.append(f"{path.relative_to(ROOT)} (package {name})")
    assert not missing, f"not in [tool.setuptools.package-data]: {missing}"


def test_the_3d_biped_refuses_to_run_without_its_calibration(monkeypatch, tmp_path):
    from gaitctl.core.errors import GaitctlError
    from gaitctl.systems.biped import body3d

    monkeypatch.setattr(body3d, "CALIBRATION", tmp_path / "calibration3d.json")
    with pytest.raises(GaitctlError, match="calibration .* cannot be read .*calibrate_3d.py"):
        body3d.calibrated()
