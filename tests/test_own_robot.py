"""Your own robot as a Python function (docs/extending.md's example): found in the working
directory under `gaitctl` as under `python -m gaitctl`, its score unit in every report and in
the live view, and its GP posterior served once its module is gone."""

import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import urllib.request

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.apps.serve.server import LiveView
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run

SECTION = "## Your own robot as a Python function\n"
# what pip writes for the console script: its folder, not the working directory, starts sys.path
CONSOLE_SCRIPT = "import sys\nfrom gaitctl.apps.cli import main\nsys.argv[0] = 'gaitctl'\nsys.exit(main())\n"
ENTRY_POINTS = ("python -m gaitctl", "gaitctl")


def docs_example(folder):
    """finbot.py and finbot.yaml as the docs' section gives them."""
    section = (ROOT / "docs" / "extending.md").read_text().split(SECTION)[1].split("\n## ")[0]
    blocks = dict(re.findall(r"```(python|yaml)\n(.*?)```", section, re.S))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "finbot.py").write_text(blocks["python"])
    (folder / "finbot.yaml").write_text(blocks["yaml"])
    return folder


def command(entry_point, folder):
    if entry_point == "python -m gaitctl":
        return [sys.executable, "-m", "gaitctl"]
    script = folder.parent / "bin" / "gaitctl"
    script.parent.mkdir(exist_ok=True)
    script.write_text(CONSOLE_SCRIPT)
    return [sys.executable, str(script)]


def gaitctl(entry_point, folder, *args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # gaitctl importable, the folder not
    return subprocess.run([*command(entry_point, folder), *args], cwd=folder, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def finbot_runs(tmp_path_factory):
    """The docs' recipe run from its folder under each entry point, and each one's reports."""
    found = {}
    for entry_point in ENTRY_POINTS:
        folder = docs_example(tmp_path_factory.mktemp("finbot") / "finbot")
        ran = gaitctl(entry_point, folder, "run", "finbot.yaml", "--quiet")
        reports = {form: gaitctl(entry_point, folder, "report", "results/finbot/seed-1", "--format", form)
                   for form in ("table", "json")}
        found[entry_point] = (folder, ran, reports)
    return found


@pytest.mark.parametrize("entry_point", ENTRY_POINTS)
def test_the_docs_example_runs_from_its_folder_under_either_entry_point(finbot_runs, entry_point):
    folder, ran, reports = finbot_runs[entry_point]
    assert ran.returncode == 0, ran.stderr
    data = json.loads(reports["json"].stdout)["runs"][0]
    assert data["status"] == "completed" and data["trials"] == 20 and data["confirm"]["n"] == 3
    assert data["best"]["score"] > 25  # finbot's fastest gait swims 33 mm/s: the optimiser got near it


@pytest.mark.parametrize("entry_point", ENTRY_POINTS)
def test_every_report_names_the_score_unit(finbot_runs, entry_point, monkeypatch):
    folder, _, reports = finbot_runs[entry_point]
    assert all(r.returncode == 0 for r in reports.values()), [r.stderr for r in reports.values()]
    assert "(scores in mm/s)" in reports["table"].stdout
    assert json.loads(reports["json"].stdout)["runs"][0]["score_unit"] == "mm/s"
    monkeypatch.chdir(folder)
    md = CliRunner().invoke(app, ["report", "results/finbot/seed-1", "--format", "md"])
    assert "| best score (mm/s) | confirmed (mm/s) |" in md.stdout
    (row,) = csv.DictReader(io.StringIO(CliRunner().invoke(app, ["report", "results/finbot/seed-1",
                                                                  "--format", "csv"]).stdout))
    assert row["score_unit"] == "mm/s"


def test_the_learning_curves_score_axis_names_the_unit(finbot_runs, monkeypatch):
    from matplotlib.figure import Figure

    from gaitctl.report import extract, render

    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda figure, *args, **kwargs: drawn.append(figure))
    render.learning_curve_png(extract(finbot_runs["gaitctl"][0] / "results" / "finbot" / "seed-1"))
    assert drawn[0].axes[0].get_ylabel() == "score (mm/s)"


def test_the_live_view_carries_the_score_unit(finbot_runs):
    folder, _, _ = finbot_runs["gaitctl"]
    server = LiveView(folder / "results", port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with urllib.request.urlopen(server.url + "api/runs", timeout=60) as answer:
            (summary,) = json.loads(answer.read())["runs"]
        with urllib.request.urlopen(server.url + f"api/run?id={summary['id']}", timeout=60) as answer:
            detail = json.loads(answer.read())
    finally:
        server.shutdown()
        server.server_close()
    assert summary["score_unit"] == "mm/s" and detail["score_unit"] == "mm/s"


def test_the_posterior_is_served_when_the_robots_module_is_gone(finbot_runs, tmp_path, monkeypatch):
    """The posterior needs the optimiser and the log only: the robot's target is never imported."""
    folder = shutil.copytree(finbot_runs["gaitctl"][0], tmp_path / "finbot")
    (folder / "finbot.py").unlink()
    monkeypatch.chdir(folder)  # where the module was looked for
    monkeypatch.delitem(sys.modules, "finbot", raising=False)  # nor imported before
    server = LiveView(folder / "results", port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with urllib.request.urlopen(server.url + "api/posterior?id=finbot/seed-1", timeout=120) as answer:
            posterior = json.loads(answer.read())["posterior"]
    finally:
        server.shutdown()
        server.server_close()
    assert "unavailable" not in posterior, posterior
    assert set(posterior["dimensions"]) == {"amplitude", "frequency", "phase_lag"}
    assert all(len(d["mean"]) == len(d["x"]) == len(d["std"]) > 1 for d in posterior["dimensions"].values())
    assert "finbot" not in sys.modules


def test_a_module_found_nowhere_is_an_error_saying_where_it_was_looked_for(tmp_path, monkeypatch):
    recipe = docs_example(tmp_path / "recipes") / "finbot.yaml"
    monkeypatch.chdir(tmp_path)  # not the folder holding finbot.py
    monkeypatch.setenv("PYTHONPATH", "/opt/elsewhere")
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert f"finbot.yaml:3:33: robot.target: cannot load 'finbot:swim': no module 'finbot' in the working " \
           f"directory ({tmp_path}), on PYTHONPATH (/opt/elsewhere)" in result.stderr
    assert "run gaitctl from the folder that holds finbot.py" in result.stderr


def test_a_module_the_target_imports_that_is_missing_is_named_as_itself(tmp_path, monkeypatch):
    docs_example(tmp_path)
    (tmp_path / "finbot.py").write_text("import finbot_hydrodynamics\n\ndef swim(params):\n    return 0.0\n")
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["validate", "finbot.yaml"])
    assert result.exit_code == 2
    assert "cannot load 'finbot:swim': No module named 'finbot_hydrodynamics'" in result.stderr
    assert "working directory" not in result.stderr


def test_the_score_unit_is_a_label_not_part_of_the_run(tmp_path, write, basic_recipe):
    """Adding score_unit to a recipe whose run is done leaves it done: the hash is the same."""
    plain = load_recipe(basic_recipe)
    labelled = load_recipe(basic_recipe, {"robot.score_unit": "mm/s"})
    assert labelled.robot.config.score_unit == "mm/s" and labelled.hash() == plain.hash()
    assert run(plain, tmp_path / "run").status == "completed"
    again = run(labelled, tmp_path / "run", resume=True)
    assert again.reason == "the run was already complete"
    assert load_recipe(basic_recipe, {"robot.noise_std": 0.1}).hash() != plain.hash()  # an option that measures
