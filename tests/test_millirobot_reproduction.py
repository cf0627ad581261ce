"""The paper's acceptance on the simulator, through the shipped recipes and the report."""

import json
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.bo import priors
from gaitctl.optimisers import bayesian
from gaitctl.runs.sources import read_run


@pytest.fixture
def each_prior_once(monkeypatch):
    """The transferred prior memoised on its source logs' checksums and the space's candidates:
    the nine prior runs and the rough one transfer the same GP of the prior generation, whose
    computation took half the test's time. Its arrays are read-only, so a run that changed
    the shared prior would fail."""
    computed = {}
    compute = priors.transferred_prior

    def once(paths, space, depth=0, trials=None):
        key = (tuple(read_run(p).log_sha256 for p in paths), tuple(space.names),
               tuple(tuple(level) for level in space.levels()), space.flat_indices().tobytes(), depth, trials)
        if key not in computed:
            prior = computed[key] = compute(paths, space, depth, trials)
            for array in (prior.at_grid, prior.gp.mean, prior.gp.variance):
                array.flags.writeable = False
        return computed[key]

    monkeypatch.setattr(priors, "transferred_prior", once)
    monkeypatch.setattr(bayesian, "transferred_prior", once)


# 35 s: its fast subset in the suite is the reproduction's witness (tests/test_reproduction_witness.py,
# the no-prior runs of robots 1 and 3 made again), the model's own points are tests/test_millirobot.py's
@pytest.mark.slow
def test_reproduction_learning_beats_hand_tuning_on_every_calibrated_robot_and_surface(tmp_path, monkeypatch,
                                                                                       each_prior_once):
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
    rows = {r["row"]: r for r in paper["table1"]}
    for robot in (1, 2, 3):
        p_lr = paper["p_lr"][str(robot)]
        assert p_lr["prior"]["n"] == p_lr["no prior"]["n"] == 60
        hand = rows[f"robot {robot}, hand-tuned"]  # the replica's own, not [14]'s robot
        for kind in ("no prior", "prior"):
            # learning beats hand tuning on its confirmed optimum, never reaching the body length
            assert hand["mean"] + 0.5 < rows[f"robot {robot}, {kind}"]["mean"] < 3.7
            assert rows[f"robot {robot}, {kind}"]["n"] == 5
    table2 = {r["row"]: r for r in paper["table2"]}
    # the smooth optimum loses more than half its stride on sandpaper; adapting wins it back
    assert table2["smooth parameters on rough"]["mean"] < 0.5 * table2["smooth"]["mean"]
    assert table2["rough"]["mean"] > table2["smooth parameters on rough"]["mean"]
    assert table2["rough"]["mean"] == pytest.approx(1.15, abs=0.3)
    report = (tmp_path / "out" / "millirobot.md").read_text()
    assert "## P_LR gain of the transferred prior, 95 % intervals" in report and "+35.5" in report
    made = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"fig2b_stride_vs_f.png", "fig4_gp_projections.png", "fig7_p_lr.png", "fig3_fig5_learning_curves.png",
            "table1.csv", "table2.csv", "p_lr.csv", "millirobot.md"} <= made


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
