"""Campaigns: the matrix expanded into ordinary runs, run in parallel, resumed after a kill."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import helpers
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.campaign.execute import run_campaign
from gaitctl.apps.campaign.expand import load_campaign
from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log

TESTS = Path(__file__).resolve().parent

RECIPE = """
name: hill
seed: 0
robot: {kind: function, target: "helpers:bump", noise_std: 0.05}
space:
  dimensions:
    x: {low: 0, high: 1}
    y: {low: 0, high: 1, step: 0.05}
optimiser: {kind: random}
budget: {trials: 30}
"""

CAMPAIGN = """
name: small
root: camp
problems:
  - recipe: hill.yaml
optimisers:
  - {kind: random}
  - {kind: nelder_mead, initial_step: 0.3}
seeds: [1, 2]
evaluations: {evaluations}
"""


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "hill.yaml").write_text(textwrap.dedent(RECIPE).lstrip())
    return tmp_path


def campaign_file(folder, text=CAMPAIGN, evaluations="6", name="small.yaml"):
    path = folder / name
    path.write_text(textwrap.dedent(text).lstrip().replace("{evaluations}", evaluations))
    return path


def trials(run_dir):
    return [r for r in read_log(Path(run_dir) / LOG_NAME).records if r["type"] == "trial"]


def measured(run_dir):
    """The completed trials' parameters and scores, as bytes: what must not depend on the executor."""
    return json.dumps([(r["trial"], r["params"], r["score"]) for r in trials(run_dir)
                       if r["status"] == "completed"]).encode()


def env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT)])}


def test_the_matrix_expands_into_one_run_directory_each_in_a_readable_layout(workdir):
    text = CAMPAIGN + textwrap.dedent("""
        variants:
          - {name: quiet, set: {robot.noise_std: 0.0}}
          - {name: loud, set: {robot.noise_std: 0.2}}
        """)
    campaign = load_campaign(campaign_file(workdir, text, evaluations="[4, 8]"))
    dirs = [str(r.run_dir) for r in campaign.runs]
    assert len(dirs) == len(set(dirs)) == 1 * 2 * 2 * 2 * 2  # problems x variants x optimisers x budgets x seeds
    assert dirs[:3] == ["camp/hill-quiet/random/trials-4/seed-1", "camp/hill-quiet/random/trials-4/seed-2",
                        "camp/hill-quiet/random/trials-8/seed-1"]
    loud_nm = next(r for r in campaign.runs if str(r.run_dir) == "camp/hill-loud/nelder_mead/trials-8/seed-2")
    recipe = loud_nm.experiment.recipe
    assert (recipe.seed, recipe.budget.trials, recipe.name, recipe.output) == (2, 8, "hill-loud", str(loud_nm.run_dir))
    assert loud_nm.experiment.robot.config.noise_std == 0.2
    assert loud_nm.experiment.optimiser.as_dict()["initial_step"] == 0.3
    single = load_campaign(campaign_file(workdir, evaluations="5"), root=workdir / "elsewhere")
    assert [str(r.run_dir.relative_to(workdir)) for r in single.runs] == [
        "elsewhere/hill/random/seed-1", "elsewhere/hill/random/seed-2",
        "elsewhere/hill/nelder_mead/seed-1", "elsewhere/hill/nelder_mead/seed-2"]
    ranged = load_campaign(campaign_file(workdir, CAMPAIGN.replace("[1, 2]", "{start: 5, count: 3}")))
    assert sorted({r.seed for r in ranged.runs}) == [5, 6, 7]
    only = CAMPAIGN.replace("  - recipe: hill.yaml\n", "  - recipe: hill.yaml\n  - {recipe: hill.yaml, name: "
                            "steep, optimisers: [nelder_mead], set: {robot.noise_std: 0.0}}\n")
    restricted = load_campaign(campaign_file(workdir, only, evaluations="5"))
    assert [(r.problem, r.optimiser) for r in restricted.runs if r.seed == 1] == [
        ("hill", "random"), ("hill", "nelder_mead"), ("steep", "nelder_mead")]


def test_dry_run_lists_the_runs_and_their_state_and_writes_nothing(workdir):
    path = campaign_file(workdir)
    run_campaign(load_campaign(path, root="done"), workers=1)  # one complete campaign to compare with
    before = sorted(p for p in workdir.rglob("*"))
    shown = CliRunner().invoke(app, ["campaign", "run", str(path), "--dry-run"])
    assert shown.exit_code == 0, shown.output
    assert "new        camp/hill/random/seed-1" in shown.stdout and "4 runs; dry run" in shown.stdout
    done = CliRunner().invoke(app, ["campaign", "run", str(path), "--root", "done", "--dry-run"]).stdout
    assert done.count("complete ") == 4
    assert sorted(p for p in workdir.rglob("*")) == before


BAD = [
    ("name: small\nproblems: [{recipe: hill.yaml}]\noptimisers: [{kind: random}]\nseeds: [1]\nbudgte: 3\n",
     "small.yaml:5:1: budgte: unknown field 'budgte'"),
    ("name: small\nproblems: [{recipe: hill.yaml}]\noptimisers: [{kind: random}]\nseeds: [1, 1]\n",
     "small.yaml:4:8: seeds: seeds must be distinct"),
    ("name: small\nproblems: [{recipe: hill.yaml}]\noptimisers:\n  - {kind: nelder_mead, initial_step: 5}\nseeds: [1]\n",
     "small.yaml:4:39: optimiser.initial_step: Input should be less than or equal to 1"),
    ("name: small\nproblems: [{recipe: hill.yaml}]\noptimisers:\n  - {kind: simplex}\nseeds: [1]\n",
     "small.yaml:4:12: optimiser.kind: unknown optimiser kind 'simplex'"),
    ("name: small\nproblems:\n  - {recipe: hill.yaml, set: {robot.noise: 1}}\noptimisers: [{kind: random}]\nseeds: [1]\n",
     "small.yaml:3:31: robot.noise: unknown field 'noise'"),
    ("name: small\nproblems:\n  - {recipe: nowhere.yaml}\noptimisers: [{kind: random}]\nseeds: [1]\n",
     "small.yaml:3:14: problems[0].recipe: nowhere.yaml is not a valid recipe:\nerror: nowhere.yaml: no such file"),
    ("name: small\nproblems: [{recipe: hill.yaml}]\noptimisers: [{kind: random}, {kind: random}]\nseeds: [1]\n",
     "optimisers need distinct names"),
    ("name: small\nproblems:\n  - {recipe: hill.yaml, optimisers: [random, bayesian]}\noptimisers: [{kind: random}]\n"
     "seeds: [1]\n", "small.yaml:3:37: problems[0].optimisers: 'bayesian': not among the campaign's optimisers ['random']"),
]


@pytest.mark.parametrize("text, expected", BAD)
def test_a_bad_campaign_file_is_exit_2_naming_file_line_and_field_and_writes_nothing(workdir, text, expected):
    (workdir / "small.yaml").write_text(text)
    before = sorted(p for p in workdir.rglob("*"))
    result = CliRunner().invoke(app, ["campaign", "run", "small.yaml"])
    assert result.exit_code == 2, result.output
    assert expected in result.stderr
    assert "Traceback" not in result.output
    assert sorted(p for p in workdir.rglob("*")) == before


def test_a_run_campaign_is_complete_and_run_again_everything_is_skipped(workdir):
    path = campaign_file(workdir)
    first = CliRunner().invoke(app, ["campaign", "run", str(path), "--workers", "1"])
    assert first.exit_code == 0, first.output
    assert "4 runs in camp, 0 complete, 4 to run" in first.stdout
    logs = {p: p.read_bytes() for p in workdir.rglob(LOG_NAME)}
    assert len(logs) == 4 and all(len(trials(p.parent)) == 6 for p in logs)
    again = CliRunner().invoke(app, ["campaign", "run", str(path)])
    assert again.exit_code == 0 and "4 complete, 0 to run" in again.stdout
    assert {p: p.read_bytes() for p in workdir.rglob(LOG_NAME)} == logs
    # each is an ordinary run: report and resume work on it
    one = "camp/hill/nelder_mead/seed-2"
    assert CliRunner().invoke(app, ["report", one, "--format", "csv"]).exit_code == 0
    resumed = CliRunner().invoke(app, ["resume", one])
    assert resumed.exit_code == 0 and "already complete" in resumed.stdout


def test_a_local_pool_and_a_dask_cluster_measure_byte_for_byte_what_serial_runs_measure(workdir):
    distributed = helpers.needs("distributed", "dask")
    # a fitted GP too: its proposals change with the last digit of a sum, such as another BLAS thread count sums
    text = CAMPAIGN.replace("seeds:", "  - {kind: bayesian, initial_design: 5, restarts: 1}\nseeds:")
    path = campaign_file(workdir, text)
    assert run_campaign(load_campaign(path, root="serial"), workers=1) == 0
    assert run_campaign(load_campaign(path, root="pool"), workers=2) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert run_campaign(load_campaign(path, root="dask"), scheduler=cluster.scheduler_address) == 0
    runs = [r.run_dir.relative_to("serial") for r in load_campaign(path, root="serial").runs]
    assert len(runs) == 6
    for run in runs:
        reference = measured(workdir / "serial" / run)
        assert len(trials(workdir / "serial" / run)) == 6
        assert measured(workdir / "pool" / run) == reference, run
        assert measured(workdir / "dask" / run) == reference, run


def test_without_dask_a_scheduler_is_exit_2_saying_what_to_install(workdir, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    result = CliRunner().invoke(app, ["campaign", "run", str(campaign_file(workdir)), "--scheduler", "tcp://h:8786"])
    assert result.exit_code == 2
    assert "pip install 'gaitctl[dask]'" in result.stderr
    assert not (workdir / "camp").exists()


def slow_campaign(workdir, trials):
    text = CAMPAIGN.replace("seeds: [1, 2]", "seeds: [1, 2, 3]")
    (workdir / "hill.yaml").write_text(textwrap.dedent(RECIPE).lstrip().replace("helpers:bump", "helpers:slow_bump"))
    return campaign_file(workdir, text, evaluations=str(trials))


def start_and_wait_for_trials(command, workdir, **options):
    """The campaign started, once two of its runs' logs hold trials (it is then mid-campaign)."""
    process = subprocess.Popen(command, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **options)
    deadline = time.monotonic() + 60
    started = False
    while process.poll() is None and time.monotonic() < deadline:
        counts = [len(trials(p.parent)) for p in (workdir / "camp").rglob(LOG_NAME)] if (workdir / "camp").exists() else []
        started = len([c for c in counts if c >= 3]) >= 2
        if started:
            break
        time.sleep(0.002)
    assert process.poll() is None, process.stderr.read().decode()
    assert started, "no two runs held 3 trials within 60 s"
    return process


def assert_whole_and_as_serial(workdir, path):
    """Every run of the campaign in camp/ as a serial campaign measures it: no trial run twice or lost."""
    reference = load_campaign(path, root="reference")
    assert run_campaign(reference, workers=1) == 0
    for planned in reference.runs:
        run_dir = workdir / "camp" / planned.run_dir.relative_to("reference")
        records = read_log(run_dir / LOG_NAME).records
        assert [r["seq"] for r in records] == list(range(len(records)))
        assert sum(r["type"] == "header" for r in records) == 1
        completed = [r for r in trials(run_dir) if r["status"] == "completed"]
        assert [r["trial"] for r in completed] == list(range(len(completed)))
        assert len(completed) == planned.budget or planned.optimiser == "nelder_mead"  # a converged simplex stops early
        assert measured(run_dir) == measured(planned.run_dir), run_dir


def test_a_campaign_killed_with_sigkill_and_run_again_loses_and_duplicates_no_run(workdir):
    path = slow_campaign(workdir, 40)
    command = [sys.executable, "-m", "gaitctl", "campaign", "run", str(path), "--workers", "2", "-q"]
    process = start_and_wait_for_trials(command, workdir)
    process.send_signal(signal.SIGKILL)  # the campaign alone: its workers die with it
    process.wait()
    logs = [read_log(p).records for p in (workdir / "camp").rglob(LOG_NAME)]
    # killed in the middle of runs (a log opened a moment before the kill may hold no record yet)
    assert any(not records or records[-1]["type"] != "end" for records in logs)
    final = subprocess.run(command, env=env(), capture_output=True, text=True, timeout=120)
    assert final.returncode == 0, final.stderr
    assert_whole_and_as_serial(workdir, path)


def test_ctrl_c_stops_the_runs_after_their_trial_starts_no_other_and_run_again_finishes(workdir):
    path = slow_campaign(workdir, 100)
    command = [sys.executable, "-m", "gaitctl", "campaign", "run", str(path), "--workers", "2"]
    process = start_and_wait_for_trials(command, workdir, start_new_session=True)
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the campaign and its workers
    assert process.wait(timeout=60) == 130, process.stderr.read().decode()
    ends = [read_log(p).records[-1] for p in (workdir / "camp").rglob(LOG_NAME)]
    assert ends and {e.get("status") for e in ends} == {"interrupted"}  # each run started was stopped, none left open
    assert len(ends) < 6  # and the runs not started stay so
    final = subprocess.run(command, env=env(), capture_output=True, text=True, timeout=120)
    assert final.returncode == 0, final.stderr
    assert_whole_and_as_serial(workdir, path)


def test_every_shipped_campaign_validates(monkeypatch):
    monkeypatch.chdir(ROOT)
    shipped = sorted((ROOT / "recipes" / "campaigns").glob("*.yaml"))
    assert shipped
    for path in shipped:
        assert load_campaign(path).runs, path
    assert (ROOT / "recipes/campaigns/quick.yaml").read_text() in (ROOT / "docs/campaign.md").read_text()
    optima = {r.problem: r.optimum for r in load_campaign(ROOT / "recipes/campaigns/functions.yaml").runs}
    assert optima == {"branin": -0.397887, "hartmann6-noisy": 3.32237}  # the problems' own: scores are -f


def test_runs_on_a_real_rig_run_here_one_at_a_time_and_the_rest_go_to_the_pool(workdir, monkeypatch):
    from gaitctl.apps.campaign import execute

    (workdir / "hill.yaml").write_text(textwrap.dedent(RECIPE).lstrip().replace("helpers:bump", "helpers:notes_pid"))
    pids = workdir / "pids"
    monkeypatch.setenv("GAITCTL_TEST_PIDS", str(pids))
    path = campaign_file(workdir)
    on_rig = {"nelder_mead"}  # as if its runs' robot named a real rig's profile
    monkeypatch.setattr(execute, "exclusive", lambda experiment: experiment.optimiser.kind in on_rig)
    assert run_campaign(load_campaign(path), workers=2) == 0
    here = [p for p in pids.read_text().split()].count(str(os.getpid()))
    assert here == 2 * 6  # both nelder_mead runs, in this process; the random ones elsewhere
    assert len(set(pids.read_text().split())) > 1
    spans = sorted((r["t"], p.parent.name) for p in (workdir / "camp/hill/nelder_mead").rglob(LOG_NAME)
                   for r in read_log(p).records if r["type"] in ("header", "end"))
    assert [name for _, name in spans] == ["seed-1", "seed-1", "seed-2", "seed-2"]  # one after the other


def test_exclusive_asks_the_rig_profile(workdir, monkeypatch):
    from gaitctl.apps.campaign.execute import exclusive

    function = load_campaign(campaign_file(workdir)).runs[0].experiment
    monkeypatch.chdir(ROOT)
    on_sim = load_recipe(ROOT / "recipes/millirobot/no_prior_robot1.yaml")
    on_rig = load_recipe(ROOT / "recipes/millirobot/no_prior_robot1.yaml",
                         {"robot.profile": str(ROOT / "hardware_profiles/millirobot_rig.yaml")})
    assert (exclusive(on_sim), exclusive(on_rig), exclusive(function)) == (False, True, False)


def test_sigterm_to_a_campaign_running_its_runs_here_stops_it_with_143(workdir, monkeypatch):
    (workdir / "hill.yaml").write_text(textwrap.dedent(RECIPE).lstrip().replace("helpers:bump", "helpers:sigterm_once"))
    monkeypatch.setenv("GAITCTL_TEST_SIGTERM", str(workdir / "sent"))
    said = []
    assert run_campaign(load_campaign(campaign_file(workdir)), workers=1, say=said.append) == 143
    logs = list((workdir / "camp").rglob(LOG_NAME))
    assert len(logs) == 1, said  # the next run never started
    assert read_log(logs[0]).records[-1]["type"] == "end"
    assert "SIGTERM" in said[-1]


def test_sigterm_to_a_pooled_campaign_ends_every_run_it_started_and_run_again_finishes(workdir):
    path = slow_campaign(workdir, 40)
    command = [sys.executable, "-m", "gaitctl", "campaign", "run", str(path), "--workers", "2"]
    process = start_and_wait_for_trials(command, workdir)
    process.send_signal(signal.SIGTERM)  # the campaign alone, as a service manager stops it
    assert process.wait(timeout=60) == 143, process.stderr.read().decode()
    ends = [read_log(p).records[-1] for p in (workdir / "camp").rglob(LOG_NAME)]
    assert len(ends) >= 2 and {e["type"] for e in ends} == {"end"}  # no trial left open
    final = subprocess.run(command, env=env(), capture_output=True, text=True, timeout=120)
    assert final.returncode == 0, final.stderr
    assert_whole_and_as_serial(workdir, path)


def test_a_pool_worker_that_dies_fails_its_runs_and_the_others_are_listed(workdir):
    (workdir / "dead.yaml").write_text(textwrap.dedent(RECIPE).lstrip().replace("helpers:bump", "helpers:dies")
                                       .replace("name: hill", "name: dead"))
    text = CAMPAIGN.replace("  - recipe: hill.yaml\n", "  - recipe: hill.yaml\n  - recipe: dead.yaml\n")
    said = []
    assert run_campaign(load_campaign(campaign_file(workdir, text)), workers=2, say=said.append) == 1
    listed = [line for line in said if line.startswith("[")]
    assert len(listed) == 8, said  # every run's outcome, the dead ones too
    assert any("worker died" in line for line in listed)
    assert "run the campaign again" in said[-1]


def test_a_root_that_is_a_file_is_exit_2_naming_the_option_and_writes_nothing(workdir):
    path = campaign_file(workdir)
    (workdir / "taken").write_text("")
    before = sorted(workdir.rglob("*"))
    result = CliRunner().invoke(app, ["campaign", "run", str(path), "--root", "taken/camp"])
    assert result.exit_code == 2, result.output
    assert "--root: taken/camp is under" in result.stderr and "taken, a file, not a folder" in result.stderr
    assert "Traceback" not in result.output and sorted(workdir.rglob("*")) == before


def test_a_bad_hardware_profile_is_found_when_the_campaign_is_expanded(workdir, monkeypatch):
    from gaitctl.apps.campaign import expand
    from gaitctl.core.errors import InputError

    def bad_profile(experiment):
        raise InputError("rig.yaml:1:1: kind: unknown profile kind")
    monkeypatch.setattr(expand, "exclusive", bad_profile)
    with pytest.raises(InputError, match="unknown profile kind"):
        load_campaign(campaign_file(workdir))


def test_a_worker_runs_a_task_in_the_clients_working_directory(workdir, monkeypatch):
    from gaitctl.apps.campaign.execute import Task, run_task

    planned = load_campaign(campaign_file(workdir)).runs[0]
    task = Task("hill.yaml", planned.overrides, planned.origins, str(workdir / "one"), str(workdir))
    (workdir / "elsewhere").mkdir()
    monkeypatch.chdir(workdir / "elsewhere")  # a worker started in another folder
    assert run_task(task).status == "completed"
    assert os.getcwd() == str(workdir)


def test_dask_workers_with_more_than_one_thread_are_refused_before_anything_is_written(workdir):
    distributed = helpers.needs("distributed", "dask")
    from gaitctl.core.errors import InputError

    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        with pytest.raises(InputError, match="--nthreads 1"):
            run_campaign(load_campaign(campaign_file(workdir)), scheduler=cluster.scheduler_address)
    assert not (workdir / "camp").exists()


def test_a_campaign_line_shows_an_online_learners_recent_mean_not_its_best_step(workdir):
    from test_biped_runs import RECIPE

    (workdir / "walk.yaml").write_text(RECIPE % ("", 8))
    path = campaign_file(workdir, "name: walks\nroot: camp\nproblems: [{recipe: walk.yaml}]\noptimisers: [{kind: actor_critic}]\n"
                                  "seeds: {start: 1, count: 1}\nevaluations: 8\n")
    said = []
    assert run_campaign(load_campaign(path), workers=1, say=said.append) == 0
    scores = [r["score"] for r in read_log(next((workdir / "camp").rglob(LOG_NAME))).records if r["type"] == "trial"]
    line = next(line for line in said if line.startswith("[1/1]"))
    assert line.endswith(f"completed, mean {sum(scores) / len(scores):.4g} over the last 8 trials"), line


def test_a_campaigns_rig_faults_and_its_end_reach_the_operator(workdir):
    helpers.needs("apprise", "notify")
    (workdir / "flaky.yaml").write_text(textwrap.dedent(RECIPE).lstrip().replace("helpers:bump", "helpers:FlakyOnce")
                                        .replace("trials: 30", "trials: 3"))
    with helpers.WebhookReceiver() as receiver:
        text = CAMPAIGN.replace("hill.yaml", "flaky.yaml") + f"notify: {{urls: ['{receiver.url}']}}\n"
        code = run_campaign(load_campaign(campaign_file(workdir, text, "3")), workers=1)
    assert code == 0
    faults = [n for n in receiver.received if "rig fault" in n["title"]]
    logged = [r for run_dir in (workdir / "camp").glob("*/*/seed-*") for r in read_log(run_dir / LOG_NAME).records
              if r["type"] == "event" and r["event"] == "fault"]
    assert faults and len(faults) == len(logged)  # each fault the logs hold, as it happened
    assert all("link dropped" in n["message"] for n in faults)
    (end,) = [n for n in receiver.received if n["title"].startswith("gaitctl: campaign small")]
    assert end["title"] == "gaitctl: campaign small: all complete" and "4 completed" in end["message"]


def test_two_problems_whose_folders_coincide_are_refused(workdir):
    from gaitctl.core.errors import InputError

    text = CAMPAIGN.replace("  - recipe: hill.yaml\n", "  - {recipe: hill.yaml, name: a}\n  - {recipe: hill.yaml, name: a-b}\n")
    text += "variants:\n  - {name: c, set: {robot.noise_std: 0.0}}\n  - {name: b-c, set: {robot.noise_std: 0.1}}\n"
    with pytest.raises(InputError, match="problem a-b with variant c makes the folder a-b-c, as problem a with "
                                         "variant b-c does: give one of them another name"):
        load_campaign(campaign_file(workdir, text))
