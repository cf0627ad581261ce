import csv
import json
import subprocess
import sys
from importlib.metadata import EntryPoint

import pytest
from conftest import BASIC, ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core import registry
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.riglock import rig_lock


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_run_then_report_in_every_format(tmp_path, write):
    recipe = write(BASIC + "confirm: {repeats: 3}\n")
    result = invoke("run", recipe, "--output", tmp_path / "run")
    assert result.exit_code == 0, result.stderr
    assert "end completed" in result.output and "\x1b[" not in result.output
    data = json.loads(invoke("report", tmp_path / "run", "--format", "json").stdout)
    (summary,) = data["runs"]
    records = read_log(tmp_path / "run" / LOG_NAME).records
    best = max((r for r in records if r["type"] == "trial"), key=lambda r: r["score"])
    assert summary["trials"] == 12 and summary["best"]["score"] == best["score"]
    assert summary["best"]["params"] == best["params"] and summary["confirm"]["n"] == 3
    md = invoke("report", tmp_path / "run", "--format", "md").stdout
    assert md.startswith("| run |") and "x=" in md and " mm" in md
    rows = list(csv.DictReader(invoke("report", tmp_path / "run", "--format", "csv").stdout.splitlines()))
    assert float(rows[0]["best_score"]) == best["score"] and rows[0]["x"] == str(best["params"]["x"])
    table = invoke("report", tmp_path / "run")
    assert table.exit_code == 0 and "random" in table.output
    png = tmp_path / "run" / "report" / "basic-run-learning-curve.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_out_dir_gets_tables_and_figures(tmp_path, basic_recipe):
    invoke("run", basic_recipe, "--output", tmp_path / "a", "-q")
    invoke("run", basic_recipe, "--output", tmp_path / "b", "--seed", 9, "-q")
    result = invoke("report", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "out", "--format", "md")
    assert result.exit_code == 0, result.stderr
    assert {p.name for p in (tmp_path / "out").iterdir()} == {
        "report.md", "report.csv", "report.json", "basic-a-learning-curve.png", "basic-b-learning-curve.png"}
    assert len(json.loads((tmp_path / "out" / "report.json").read_text())["runs"]) == 2


def test_report_of_a_non_run_is_bad_input(tmp_path, write):
    result = invoke("report", tmp_path)
    assert result.exit_code == 2 and "a folder, not a run directory (no log.jsonl), and holds no run" in result.stderr
    missing = invoke("report", tmp_path / "gone")
    assert missing.exit_code == 2 and f"{tmp_path / 'gone'}: no such file or directory" in missing.stderr
    recipe = write(BASIC.replace("trials: 12", "trials: 2"))
    assert invoke("run", recipe, "--output", tmp_path / "run", "-q").exit_code == 0
    log = invoke("report", tmp_path / "run" / "log.jsonl")
    assert log.exit_code == 2 and f"is a run's log: give its run directory, {tmp_path / 'run'}" in log.stderr


def test_report_warns_about_a_damaged_tail_and_reports_the_prefix(tmp_path, basic_recipe):
    invoke("run", basic_recipe, "--output", tmp_path / "run", "-q")
    with open(tmp_path / "run" / LOG_NAME, "ab") as fh:
        fh.write(b'{"seq": 99, "torn')
    result = invoke("report", tmp_path / "run", "--format", "json")
    assert result.exit_code == 0 and "log.jsonl torn at record" in result.stderr and "reported up to it" in result.stderr
    assert json.loads(result.stdout)["runs"][0]["trials"] == 12


def test_seed_override_and_default_output(tmp_path, monkeypatch, basic_recipe):
    monkeypatch.chdir(tmp_path)
    assert invoke("run", basic_recipe, "--seed", 77, "-q").exit_code == 0
    header = read_log(tmp_path / "results" / "basic" / "seed-77" / LOG_NAME).records[0]
    assert header["seed"] == 77


def test_a_complete_run_run_again_says_so_and_an_unfinished_one_needs_resume(tmp_path, basic_recipe):
    invoke("run", basic_recipe, "--output", tmp_path / "run", "-q")
    again = invoke("run", basic_recipe, "--output", tmp_path / "run")  # the Quick start, twice
    assert again.exit_code == 0 and "already complete" in again.output
    log = tmp_path / "run" / "log.jsonl"
    log.write_bytes(b"".join(log.read_bytes().splitlines(keepends=True)[:-1]))  # killed before its end record
    unfinished = invoke("run", basic_recipe, "--output", tmp_path / "run")
    assert unfinished.exit_code == 2 and "--resume" in unfinished.stderr
    resumed = invoke("run", basic_recipe, "--output", tmp_path / "run", "--resume")
    assert resumed.exit_code == 0 and "completed" in resumed.output


def test_resume_of_an_empty_directory_says_how_to_start(tmp_path):
    result = invoke("resume", tmp_path)
    assert result.exit_code == 2 and "gaitctl run RECIPE" in result.stderr


def test_resume_with_a_time_stamped_output_needs_an_explicit_directory(tmp_path, write):
    recipe = write(BASIC + "output: 'results/{name}-{time}'\n")
    result = invoke("run", recipe, "--resume")
    assert result.exit_code == 2 and "--output" in result.stderr


def test_validate_summarises_the_millirobot_space():
    result = invoke("validate", ROOT / "recipes" / "millirobot_space.yaml")
    assert result.exit_code == 0, result.stderr
    assert "parameter sets: 203,520" in result.output
    assert "B_max (mT): 8 values, 5 .. 12" in result.output
    assert "f (Hz): 16 values, 0.5 .. 20\n" in result.output  # as the recipe writes it, not 20.0
    assert "budget: 20 trials x 1 repeat; confirm 0 repeats" in result.output
    assert "constraint: alpha2 - alpha1 >= 3" in result.output


def test_validate_names_the_values_of_choices(write):
    recipe = write("""
        name: choices
        robot: {kind: function, target: "helpers:bump"}
        space:
          dimensions:
            gait: {choices: [trot, pace, bound]}
            f: {choices: [0.5, 1, 2], unit: Hz}
            shape: {choices: [a, b, c, d, e, f, g, h, i, j, k, l]}
            x: {low: 0, high: 1}
        optimiser: {kind: random}
        budget: {trials: 3}
        """)
    result = invoke("validate", recipe)
    assert result.exit_code == 0, result.stderr
    assert "  - gait: trot, pace, bound\n" in result.output and "  - f (Hz): 0.5, 1, 2\n" in result.output
    assert "  - shape: a, b, c, d, e, f, ..., l (12 values)\n" in result.output


def test_validate_shows_every_components_options_as_the_run_will_use_them():
    result = invoke("validate", ROOT / "recipes" / "biped" / "terrain.yaml")
    assert result.exit_code == 0, result.stderr
    out = " ".join(line.strip() for line in result.output.splitlines())  # options wrap over lines
    assert "optimiser actor_critic: sigma: 0.02, eta_w: 2.0, eta_v: 0.1, gamma: 0.1," in out  # defaults filled in
    assert "terrain_changes: [{from_step: 1500, lateral_slope: 0.02, ramp: null, rolling_damping: 0.02, bumps_mm: 2.0}]" in out
    assert max(len(line) for line in result.output.splitlines()) <= 100


def test_every_shipped_recipe_validates():
    recipes = sorted(p for p in (ROOT / "recipes").rglob("*.yaml") if "campaigns" not in p.parts)
    assert recipes
    result = invoke("validate", *recipes)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.count(": ok") == len(recipes) and "structured (built by the optimiser)" in result.stdout


def test_schema_lists_component_options():
    schema = json.loads(invoke("schema").output)
    robots = schema["properties"]["robot"]["oneOf"]
    function = next(r for r in robots if r["properties"]["kind"]["const"] == "function")
    assert {"target", "noise_std"} <= set(function["properties"]) and function["additionalProperties"] is False
    assert schema["additionalProperties"] is False
    assert "B_max" not in json.dumps(schema)


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0 and result.output.startswith("gaitctl ")


@pytest.fixture
def plugin(monkeypatch):
    entries = [EntryPoint("centre", "helpers:CentreSearch.Impl", "gaitctl.optimisers"),
               EntryPoint("broken", "no_such_module:Thing", "gaitctl.optimisers")]
    monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in entries if e.group == group])
    registry._plugins.cache_clear()
    yield
    registry._plugins.cache_clear()


def test_entry_point_plugins_are_registered_lazily(plugin, tmp_path, write):
    assert {"centre", "broken", "random"} <= set(registry.names("optimisers"))
    recipe = write(BASIC.replace("kind: random", "kind: centre"))
    assert invoke("run", recipe, "--output", tmp_path / "run", "-q").exit_code == 0
    first = next(r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial")
    assert first["params"] == {"x": 0.5, "y": 0.5}
    assert invoke("schema").exit_code == 0  # the broken plugin does not break the schema


def test_import_csv_groups_repeats_and_feeds_report(tmp_path, basic_recipe):
    table = tmp_path / "past.csv"
    table.write_text("x,y,score,temperature\n0.5,0.5,1.0,21\n0.5,0.5,1.2,22\n0.25,0.1,0.3,21\n")
    result = invoke("import", "csv", table, "--recipe", basic_recipe, "--output", tmp_path / "imported")
    assert result.exit_code == 0, result.stderr
    assert "imported 3 rows as 2 trials" in result.output
    records = read_log(tmp_path / "imported" / LOG_NAME).records
    trials = [r for r in records if r["type"] == "trial"]
    assert trials[0]["score"] == pytest.approx(1.1) and len(trials[0]["repeats"]) == 2
    assert trials[0]["repeats"][1]["observations"] == {"temperature": 22.0}
    assert trials[0]["source_lines"] == [2, 3]
    assert records[0]["imported"]["rows"] == 3 and len(records[0]["imported"]["sha256"]) == 64
    summary = json.loads(invoke("report", tmp_path / "imported", "--format", "json").stdout)["runs"][0]
    assert summary["best"]["params"] == {"x": 0.5, "y": 0.5}


def test_import_csv_keeps_text_in_extra_columns(tmp_path, basic_recipe):
    table = tmp_path / "past.csv"
    table.write_text("x,y,score,note,temperature\n0.5,0.5,1.0,new battery,21\n0.25,0.1,0.3,,inf\n")
    result = invoke("import", "csv", table, "--recipe", basic_recipe, "--output", tmp_path / "imported")
    assert result.exit_code == 0, result.stderr
    trials = [r for r in read_log(tmp_path / "imported" / LOG_NAME).records if r["type"] == "trial"]
    assert [t["repeats"][0]["observations"] for t in trials] == [{"note": "new battery", "temperature": 21.0},
                                                                  {"temperature": "inf"}]


def test_import_csv_reports_every_bad_row_and_writes_nothing(tmp_path, basic_recipe):
    table = tmp_path / "past.csv"
    table.write_text("x,y,score\n0.5,0.5,1.0\n0.5,0.55,1.0\nfoo,0.5,1\n0.1,0.1,0.2\n0.5,0.5,nan\n2,0.5,1\n")
    result = invoke("import", "csv", table, "--recipe", basic_recipe, "--output", tmp_path / "imported")
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert [line.split(":")[2] for line in lines] == ["3", "4", "5", "6", "7"]
    assert "'0.55' is not a value of y" in lines[0] and "violates constraint" in lines[2]
    assert not (tmp_path / "imported").exists()
    skipped = invoke("import", "csv", table, "--recipe", basic_recipe, "--output", tmp_path / "imported",
                     "--skip-bad")
    assert skipped.exit_code == 0 and skipped.stderr.count("skipped:") == 5
    header = read_log(tmp_path / "imported" / LOG_NAME).records[0]
    assert len(header["imported"]["skipped"]) == 5


def test_import_csv_needs_every_parameter_column(tmp_path, basic_recipe):
    table = tmp_path / "past.csv"
    table.write_text("x,score\n0.5,1\n")
    result = invoke("import", "csv", table, "--recipe", basic_recipe, "--output", tmp_path / "imported")
    assert result.exit_code == 2 and "missing column(s) y" in result.stderr and ":1:" in result.stderr


def test_a_second_runner_on_a_busy_directory_exits_75_at_once(tmp_path, basic_recipe):
    from gaitctl.runs.log import RunLog

    holder = RunLog.open(tmp_path / "run")
    try:
        result = invoke("run", basic_recipe, "--output", tmp_path / "run", "--resume")
    finally:
        holder.close()
    assert result.exit_code == 75 and "in use by another gaitctl process" in result.stderr


def test_rig_check_waits_for_no_one_a_rig_in_use_exits_75():
    real, simulated = (ROOT / "hardware_profiles" / name for name in ("millirobot_rig.yaml", "millirobot_sim.yaml"))
    with rig_lock(real, holder="a session"), rig_lock(simulated, holder="a session"):
        result = subprocess.run([sys.executable, "-m", "gaitctl", "rig", "check", str(real)],
                                capture_output=True, text=True, timeout=60)
        shared = invoke("rig", "check", simulated)  # a simulator holds no device: nothing to wait for
    assert result.returncode == 75 and "in use by pid" in result.stderr and "a session" in result.stderr
    assert shared.exit_code == 0


def test_resume_continues_a_run_of_bayesian_in_its_default_fitted_mode(tmp_path, write):
    recipe = write(BASIC.replace("optimiser: {kind: random}", "optimiser: {kind: bayesian}").replace("trials: 12", "trials: 6"))
    assert invoke("run", recipe, "--output", tmp_path / "reference", "-q").exit_code == 0
    log = (tmp_path / "reference" / LOG_NAME).read_bytes().splitlines(keepends=True)
    (tmp_path / "cut").mkdir()  # as a run stopped after its fourth trial left it
    (tmp_path / "cut" / LOG_NAME).write_bytes(b"".join(log[:9]))
    result = invoke("resume", tmp_path / "cut", "-q")  # its header's recipe lists every option, defaults too
    assert result.exit_code == 0, result.stderr
    params = [[r["params"] for r in read_log(d / LOG_NAME).records if r["type"] == "trial"] for d in
              (tmp_path / "reference", tmp_path / "cut")]
    assert params[0] == params[1] and len(params[1]) == 6


@pytest.fixture
def exiting_plugins(monkeypatch, tmp_path):
    """Optimiser plugins whose modules exit or raise when imported."""
    (tmp_path / "exits_on_import.py").write_text("import sys\nsys.exit(3)\n")
    (tmp_path / "raises_on_import.py").write_text("raise RuntimeError('no licence server')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = [EntryPoint("exits", "exits_on_import:Thing", "gaitctl.optimisers"),
               EntryPoint("raises", "raises_on_import:Thing", "gaitctl.optimisers")]
    monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in entries if e.group == group])
    registry._plugins.cache_clear()
    yield
    registry._plugins.cache_clear()


@pytest.mark.parametrize("kind, raised", [("exits", "SystemExit: 3"), ("raises", "RuntimeError: no licence server")])
def test_a_plugin_that_exits_or_raises_on_import_is_a_located_error(exiting_plugins, write, kind, raised):
    recipe = write(BASIC.replace("kind: random", f"kind: {kind}"))
    result = invoke("validate", recipe)
    assert result.exit_code == 2, result.output + result.stderr
    assert f"{recipe}:9:" in result.stderr and f"({kind}_on_import:Thing) cannot be loaded" in result.stderr
    assert f"importing it raised {raised}" in result.stderr and "Traceback" not in result.stderr


def test_the_schema_leaves_a_plugin_that_exits_on_import_out_with_a_warning(exiting_plugins):
    result = invoke("schema")
    assert result.exit_code == 0, result.stderr
    kinds = {o["properties"]["kind"]["const"] for o in json.loads(result.stdout)["properties"]["optimiser"]["oneOf"]}
    assert "random" in kinds and "bayesian" in kinds and not {"exits", "raises"} & kinds
    assert "warning: left out of the schema: optimiser kind 'exits' (exits_on_import:Thing) cannot be loaded: " \
           "importing it raised SystemExit: 3" in result.stderr
    assert "optimiser kind 'raises'" in result.stderr


def test_a_target_that_raises_is_named_and_is_no_internal_error(tmp_path, monkeypatch, write):
    (tmp_path / "faulty_objective.py").write_text("def f(params):\n    raise ValueError('x must be positive')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    recipe = write(BASIC.replace("helpers:bump", "faulty_objective:f"))
    result = invoke("run", recipe, "--output", tmp_path / "run", "-q")
    assert result.exit_code == 1, result.stderr
    assert "the target faulty_objective:f raised ValueError: x must be positive" in result.stderr
    assert "internal error" not in result.stderr and "Traceback" not in result.stderr
    records = read_log(tmp_path / "run" / LOG_NAME).records
    (failed,) = [r for r in records if r["type"] == "trial"]
    assert failed["cause"] == "error" and "faulty_objective:f raised ValueError" in failed["reason"]
    assert records[-1]["type"] == "end" and records[-1]["status"] == "failed"


def test_a_target_module_that_exits_on_import_is_the_recipes_problem(tmp_path, monkeypatch, write):
    (tmp_path / "exiting_objective.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    recipe = write(BASIC.replace("helpers:bump", "exiting_objective:f"))
    result = invoke("validate", recipe)
    assert result.exit_code == 2, result.output + result.stderr
    assert f"{recipe}:3:" in result.stderr and "its module raised SystemExit: 3" in result.stderr


@pytest.mark.parametrize("args, said", [
    (["--output", "{file}"], "--output: {file} is a file, not a folder"),
    (["--output", "{file}/sub"], "--output: {file}/sub is under {file}, a file, not a folder"),
    (["--rig-wait", "-5"], "--rig-wait: -5 is not a time in seconds"),
    (["--rig-wait", "nan"], "--rig-wait: nan is not a time in seconds"),
    (["--output", "{file}x" + "y" * 300], "File name too long"),
])
def test_an_output_that_is_a_file_or_a_bad_rig_wait_is_refused_at_its_option(tmp_path, write, args, said):
    recipe = write(BASIC)
    file = tmp_path / "notes.txt"
    file.write_text("mine\n")
    args = [a.format(file=file) for a in args]
    result = CliRunner().invoke(app, ["run", str(recipe), *args] + ([] if "--output" in args else
                                                                    ["--output", str(tmp_path / "run")]))
    assert result.exit_code == 2 and said.format(file=file) in result.stderr, result.output
    assert "Traceback" not in result.output and file.read_text() == "mine\n" and not (tmp_path / "run").exists()


def test_a_report_out_that_is_a_file_is_refused_at_its_option(tmp_path, write):
    recipe = write(BASIC.replace("trials: 12", "trials: 2"))
    assert CliRunner().invoke(app, ["run", str(recipe), "--output", str(tmp_path / "run"), "-q"]).exit_code == 0
    file = tmp_path / "notes.txt"
    file.write_text("mine\n")
    result = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--out", str(file)])
    assert result.exit_code == 2 and f"--out: {file} is a file, not a folder" in result.stderr, result.output


def test_validate_shows_the_defaults_paper_mode_computes_as_the_run_uses_them(tmp_path):
    result = invoke("validate", ROOT / "recipes" / "bo_prior.yaml")
    assert result.exit_code == 0, result.output
    shown = " ".join(result.stdout.split())
    assert "mode: paper, xi: 0.1," in shown and "signal_variance: 1.85," in shown and "xi: null" not in shown
