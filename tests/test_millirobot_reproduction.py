"""The paper's acceptance on the simulator, through the shipped recipes and the report."""

import json
import shutil
import subprocess
import sys

from typer.testing import CliRunner

from gaitctl.cli import app

from conftest import ROOT


def test_reproduction_transferred_prior_helps_every_robot_and_learning_beats_hand_tuning(tmp_path, monkeypatch):
    for folder in ("recipes", "hardware_profiles"):
        shutil.copytree(ROOT / folder, tmp_path / folder, symlinks=True)
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def gaitctl(*args):
        result = runner.invoke(app, list(args))
        assert result.exit_code == 0, result.stderr
        return result

    # the runs of recipes/millirobot/reproduce.sh, in its order
    for robot in (1, 2, 3):
        gaitctl("run", f"recipes/millirobot/freq_sweep_robot{robot}.yaml", "--resume", "-q")
    gaitctl("run", "recipes/millirobot/prior_generation.yaml", "--resume", "-q")
    for robot in (1, 2, 3):
        for seed in (1, 2, 3):
            for kind in ("no_prior", "prior"):
                gaitctl("run", f"recipes/millirobot/{kind}_robot{robot}.yaml", "--seed", str(seed), "--resume", "-q")
    gaitctl("run", "recipes/millirobot/rough_robot1.yaml", "--resume", "-q")
    data = json.loads(gaitctl("report", "results/millirobot", "--format", "json", "--out", "out").stdout)
    paper = data["millirobot"]
    for robot in ("1", "2", "3"):
        p_lr = paper["p_lr"][robot]
        assert p_lr["prior"]["mean"] > p_lr["no prior"]["mean"], robot
        assert p_lr["prior"]["n"] == p_lr["no prior"]["n"] == 60
    rows = {r["row"]: r for r in paper["table1"]}
    for robot in (1, 2, 3):
        hand = rows[f"robot {robot}, hand-tuned"]["mean"]
        for kind in ("no prior", "prior"):
            assert rows[f"robot {robot}, {kind}"]["mean"] > hand
            assert rows[f"robot {robot}, {kind}"]["n"] == 5
    table2 = {r["row"]: r for r in paper["table2"]}
    assert table2["smooth parameters on rough"]["mean"] < table2["smooth"]["mean"]
    assert table2["rough"]["mean"] > table2["smooth parameters on rough"]["mean"]
    made = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"fig4_gp_projections.png", "fig7_p_lr.png", "fig3_fig5_learning_curves.png", "table1.csv",
            "table2.csv", "p_lr.csv", "millirobot.md"} <= made


def test_the_main_job_produces_what_it_needs_on_a_fresh_checkout(tmp_path):
    for folder in ("recipes", "hardware_profiles"):
        shutil.copytree(ROOT / folder, tmp_path / folder, symlinks=True)
    result = subprocess.run([sys.executable, "-m", "gaitctl", "run", "recipes/bo_prior.yaml"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "results/millirobot/prior-generation/robot1 is needed first" in result.stdout
    assert "results/millirobot/freq-sweep/robot1 is needed first" in result.stdout
    assert (tmp_path / "results/millirobot/prior/robot2/seed-1/log.jsonl").exists()
    again = subprocess.run([sys.executable, "-m", "gaitctl", "run", "recipes/bo_prior.yaml", "--resume"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "already complete" in again.stdout and "needed first" not in again.stdout
