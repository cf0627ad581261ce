import datetime as dt
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import ROOT
from helpers import WebhookReceiver, kill_repeatedly, needs
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.apps.session.cron import installed
from gaitctl.apps.session.execute import run_session
from gaitctl.apps.session.model import Window, load_session
from gaitctl.apps.session.plan import window_bounds
from gaitctl.runs.log import LOG_NAME, read_log

TESTS = Path(__file__).resolve().parent


def recipe_text(name, target="helpers:slow_bump", trials=6, extra=""):
    return textwrap.dedent(f"""
        name: {name}
        seed: 3
        robot: {{kind: function, target: "{target}", noise_std: 0.05}}
        space:
          dimensions:
            x: {{low: 0, high: 1}}
            y: {{low: 0, high: 1, step: 0.1}}
        optimiser: {{kind: random}}
        budget: {{trials: {trials}}}
        output: "runs/{name}/seed-{{seed}}"
        """) + extra


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rigs").mkdir()
    for rig in ("bench-a", "bench-b"):
        (tmp_path / "rigs" / f"{rig}.yaml").write_text(f"rig: {rig}\nkind: sim\nsimulated: true\n")
    return tmp_path


def write_real_rig(workdir):
    """rigs/coils.yaml: the real coil rig's profile. The sessions on it run function robots,
    which need none of its hardware, so the tests hold it without a board."""
    (workdir / "rigs" / "coils.yaml").write_text((ROOT / "hardware_profiles" / "millirobot_rig.yaml").read_text())


def session_file(folder, name, queue, rig="bench-a", extra=""):
    items = "".join(f"  - {item}\n" for item in queue)
    path = folder / f"{name}.yaml"
    path.write_text(f"name: {name}\nrig: rigs/{rig}.yaml\nresults: summaries\nqueue:\n{items}{extra}")
    return path


def env(**extra):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT)]), **extra}


def completed(run_dir):
    return [r for r in read_log(Path(run_dir) / LOG_NAME).records if r["type"] == "trial" and r["status"] == "completed"]


def test_a_session_runs_its_queue_and_writes_the_morning_summary(workdir):
    (workdir / "a.yaml").write_text(recipe_text("a"))
    (workdir / "b.yaml").write_text(recipe_text("b", trials=4))
    path = session_file(workdir, "night", ["{recipe: a.yaml, seeds: [1, 2]}", "{recipe: b.yaml, repeats: 2}"])
    result = run_session(load_session(path), quiet=True)
    assert result.exit_code == 0
    dirs = ["runs/a/seed-1", "runs/a/seed-2", "runs/b/seed-3/repeat-1", "runs/b/seed-3/repeat-2"]
    assert [o["run_dir"] for o in result.outcomes] == dirs
    assert all(o["outcome"] == "completed" for o in result.outcomes)
    assert [len(completed(d)) for d in dirs] == [6, 6, 4, 4]
    folder = workdir / "summaries" / dt.date.today().isoformat() / "night"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["needs_attention"] is False and summary["exit_code"] == 0 and len(summary["runs"]) == 4
    page = (folder / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 4 and "http" not in page and 'src="file' not in page
    log = (folder / "session.log").read_text()
    assert "\x1b[" not in log, log
    assert sum(line.startswith("trial ") for line in log.splitlines()) == 20
    assert "| runs/a/seed-1 |" in (folder / "summary.md").read_text()


def test_the_morning_summary_shows_an_online_learners_recent_mean_not_its_best_step(workdir):
    from test_biped_runs import RECIPE

    (workdir / "walk.yaml").write_text(RECIPE % ("", 12) + 'output: "runs/walk"\n')
    (workdir / "a.yaml").write_text(recipe_text("a", trials=3))
    path = session_file(workdir, "night", ["{recipe: walk.yaml}", "{recipe: a.yaml}"])
    result = run_session(load_session(path), quiet=True)
    assert result.exit_code == 0
    scores = [r["score"] for r in completed("runs/walk")]
    text = (workdir / "summaries" / dt.date.today().isoformat() / "night" / "summary.md").read_text()
    assert "best score (online: mean of last 100)" in text
    walk = next(line for line in text.splitlines() if line.endswith("| runs/walk |"))
    assert f"| {sum(scores) / len(scores):.4g} (of 12) |" in walk and f"{max(scores):.4g}" not in walk
    a = next(line for line in text.splitlines() if line.endswith("| runs/a/seed-3 |"))
    assert f"| {max(r['score'] for r in completed('runs/a/seed-3')):.4g} |" in a


def test_unfinished_runs_are_resumed_first_and_complete_ones_skipped(workdir):
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.runner import run

    (workdir / "a.yaml").write_text(recipe_text("a"))
    (workdir / "b.yaml").write_text(recipe_text("b"))
    run(load_recipe("b.yaml"), Path("runs/b/seed-3"))
    log = Path("runs/b/seed-3") / LOG_NAME
    log.write_bytes(b"".join(log.read_bytes().splitlines(keepends=True)[:7]))  # b stopped half way
    path = session_file(workdir, "night", ["{recipe: a.yaml}", "{recipe: b.yaml}"])
    plan = CliRunner().invoke(app, ["session", "run", str(path), "--dry-run"]).stdout
    assert "1. b.yaml (seed 3) -> runs/b/seed-3: resume at 3/6 trials, about" in plan
    assert "2. a.yaml (seed 3) -> runs/a/seed-3: new run, duration unknown" in plan  # nothing of a logged yet
    windowed = session_file(workdir, "windowed", ["{recipe: a.yaml}", "{recipe: b.yaml}"],
                            extra="window: {start: '00:00', stop: '23:59'}\n")
    timed = CliRunner().invoke(app, ["session", "run", str(windowed), "--dry-run"]).stdout
    assert "whether the others do is unknown" in timed and "; fits in the" not in timed  # a's run has no estimate
    assert not Path("runs/a").exists() and not Path("summaries").exists()  # a dry run touches nothing
    outcomes = run_session(load_session(path), quiet=True).outcomes
    assert [o["run_dir"] for o in outcomes] == ["runs/b/seed-3", "runs/a/seed-3"]
    again = run_session(load_session(path), quiet=True).outcomes
    assert [o["outcome"] for o in again] == ["complete", "complete"]


def test_a_failing_run_is_retried_then_the_queue_goes_on_or_stops_by_policy(workdir):
    (workdir / "bad.yaml").write_text(recipe_text("bad", target="helpers:explodes"))
    (workdir / "good.yaml").write_text(recipe_text("good", trials=3))
    path = session_file(workdir, "night", ["{recipe: bad.yaml}", "{recipe: good.yaml}"],
                        extra="failure: {max_retries: 2}\n")
    result = run_session(load_session(path), quiet=True)
    bad, good = result.outcomes
    assert bad["outcome"] == "failed" and len(bad["errors"]) == 3 and "simulator diverged" in bad["errors"][0]
    assert good["outcome"] == "completed" and result.exit_code == 1
    stop = session_file(workdir, "strict", ["{recipe: bad.yaml}", "{recipe: good.yaml, seeds: [9]}"],
                        extra="failure: {on_failure: stop, max_retries: 0}\n")
    outcomes = run_session(load_session(stop), quiet=True).outcomes
    assert [o["outcome"] for o in outcomes] == ["failed", "not started"]
    assert "failure policy is stop" in outcomes[1]["reason"]
    summary = (workdir / "summaries" / dt.date.today().isoformat() / "strict" / "summary.md").read_text()
    assert "needs attention" in summary and "What failed" in summary


def test_a_trial_that_would_cross_the_end_of_the_window_is_not_started(workdir, monkeypatch):
    monkeypatch.setenv("GAITCTL_TEST_SLEEP", "0.3")
    (workdir / "slow.yaml").write_text(recipe_text("slow", target="helpers:sleepy", trials=50))
    path = session_file(workdir, "night", ["{recipe: slow.yaml}"], extra="window: {start: '05:00', stop: '06:00'}\n")
    # it is 05:59:58.8: the window closes in 1.2 s, each trial takes 0.3 s
    fake_now = dt.datetime(2026, 12, 14, 5, 59, 58, 800000)
    began = time.monotonic()
    result = run_session(load_session(path), quiet=True, now=lambda: fake_now + dt.timedelta(seconds=time.monotonic() - began))
    (outcome,) = result.outcomes
    assert outcome["outcome"] == "stopped" and "time window" in outcome["reason"]
    assert 2 <= outcome["trials"] <= 4 and result.exit_code == 0
    end = read_log(Path("runs/slow/seed-3") / LOG_NAME).records[-1]
    assert end["type"] == "end" and end["status"] == "stopped"
    assert time.monotonic() - began < 3


@pytest.mark.parametrize("now, window, opening, closing", [
    ("2026-12-13 21:00", ("22:00", "06:30"), "2026-12-13 22:00", "2026-12-14 06:30"),
    ("2026-12-13 23:00", ("22:00", "06:30"), None, "2026-12-14 06:30"),
    ("2026-12-14 02:00", ("22:00", "06:30"), None, "2026-12-14 06:30"),
    ("2026-12-14 07:00", ("22:00", "06:30"), "2026-12-14 22:00", "2026-12-15 06:30"),
    ("2026-12-13 09:00", ("10:00", "17:00"), "2026-12-13 10:00", "2026-12-13 17:00"),
    ("2026-12-13 18:00", ("10:00", "17:00"), "2026-12-14 10:00", "2026-12-14 17:00"),
    ("2026-12-13 18:00", (None, "06:00"), None, "2026-12-14 06:00"),
    ("2026-12-13 18:00", ("20:00", None), "2026-12-13 20:00", None),
    ("2026-12-13 18:00", (None, None), None, None),
])
def test_window_bounds(now, window, opening, closing):
    parse = lambda text: dt.datetime.strptime(text, "%Y-%m-%d %H:%M") if text else None
    spec = Window.model_validate({"start": window[0], "stop": window[1]})
    assert window_bounds(spec, parse(now)) == (parse(opening), parse(closing))


def test_a_session_waits_for_its_window_to_open(workdir):
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], extra="window: {start: '22:00'}\n")
    slept = []
    result = run_session(load_session(path), quiet=True, now=lambda: dt.datetime(2026, 12, 13, 21, 59, 30),
                         sleep=slept.append)
    assert slept == [30.0] and result.outcomes[0]["outcome"] == "completed"


def test_a_needed_intervention_parks_the_run_and_the_queue_goes_on(workdir):
    (workdir / "manual.yaml").write_text(recipe_text("manual", extra="tracker: {kind: manual}\n"))
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    path = session_file(workdir, "night", ["{recipe: manual.yaml}", "{recipe: a.yaml}"])
    result = subprocess.run([sys.executable, "-m", "gaitctl", "session", "run", str(path)], env=env(),
                            capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=60)
    assert result.returncode == 1
    assert "\x1b[" not in result.stdout + result.stderr
    summary = json.loads(next(Path("summaries").glob("*/night/summary.json")).read_text())
    manual, plain = summary["runs"]
    assert manual["outcome"] == "paused" and "not a terminal" in manual["reason"] and plain["outcome"] == "completed"


MILLIROBOT = """
name: {name}
robot: {{kind: millirobot, profile: rigs/coils.yaml}}
space:
  dimensions:
    B_max: {{low: 5, high: 12, step: 1, unit: mT}}
    f: {{low: 2, high: 20, step: 2, unit: Hz}}
    alpha1: {{value: 30, unit: deg}}
    alpha2: {{value: 60, unit: deg}}
optimiser: {{kind: random}}
budget: {{trials: {trials}}}
output: runs/{name}
"""


def test_one_rig_one_user_and_different_rigs_side_by_side(workdir):
    # a rig with real hardware is exclusive (a simulated one is shared: tests/test_parallel_runs.py)
    write_real_rig(workdir)
    (workdir / "long.yaml").write_text(recipe_text("long", target="helpers:gate_file_bump", trials=3))
    (workdir / "short.yaml").write_text(recipe_text("short", trials=3))
    (workdir / "on-rig.yaml").write_text(MILLIROBOT.format(name="on-rig", trials=3))
    (workdir / "other.yaml").write_text(recipe_text("other", trials=3))
    first = session_file(workdir, "first", ["{recipe: long.yaml}"], rig="coils")
    second = session_file(workdir, "second", ["{recipe: short.yaml}"], rig="coils")
    patient = session_file(workdir, "patient", ["{recipe: short.yaml}"], rig="coils", extra="rig_wait: 60s\n")
    elsewhere = session_file(workdir, "elsewhere", ["{recipe: other.yaml}"], rig="bench-b")
    command = [sys.executable, "-m", "gaitctl", "session", "run"]
    gate = workdir / "gate"  # the first session's trials wait for it
    holder = subprocess.Popen(command + [str(first), "-q"], env=env(GAITCTL_TEST_GATE=str(gate)),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 20
    while not Path("runs/long/seed-3/log.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert Path("runs/long/seed-3/log.jsonl").exists(), "the first session never started its run: " + (
        holder.stderr.read().decode() if holder.poll() is not None else "it is still running")
    refused = subprocess.run(command + [str(second), "-q"], env=env(), capture_output=True, text=True, timeout=60)
    assert refused.returncode == 75
    assert "rig 'millirobot-coils' is in use by pid" in refused.stderr and "(session first)" in refused.stderr
    interactive = subprocess.run([sys.executable, "-m", "gaitctl", "run", "on-rig.yaml", "--rig-wait", "0.5", "-q"],
                                 env=env(), capture_output=True, text=True, timeout=60)
    assert interactive.returncode == 75 and "waited 0.5 s" in interactive.stderr
    assert not Path("runs/on-rig").exists() and not Path("runs/short").exists()
    beside = subprocess.run(command + [str(elsewhere), "-q"], env=env(), capture_output=True, text=True, timeout=60)
    assert beside.returncode == 0, beside.stderr
    assert holder.poll() is None, "the first session should still be running"
    waiter = subprocess.Popen(command + [str(patient), "-q"], env=env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    gate.touch()
    assert holder.wait(timeout=120) == 0
    assert waiter.wait(timeout=60) == 0
    assert len(completed("runs/short/seed-3")) == 3 and len(completed("runs/long/seed-3")) == 3


@pytest.mark.parametrize("kills", [4, pytest.param(14, marks=pytest.mark.slow)])
def test_sigkill_at_random_moments_loses_nothing_across_the_queue(workdir, kills):
    for name, trials in (("a", 60), ("b", 60), ("c", 60)):
        (workdir / f"{name}.yaml").write_text(recipe_text(name, trials=trials))
    path = session_file(workdir, "night", ["{recipe: a.yaml, seeds: [1, 2]}", "{recipe: b.yaml}", "{recipe: c.yaml}"])
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.runner import run
    reference = {}
    for name, seed in (("a", 1), ("a", 2), ("b", 3), ("c", 3)):
        out = workdir / "reference" / f"{name}-{seed}"
        run(load_recipe(f"{name}.yaml", {"seed": seed}), out)
        reference[f"runs/{name}/seed-{seed}"] = [(r["trial"], r["params"], r["score"]) for r in completed(out)]
    command = [sys.executable, "-m", "gaitctl", "session", "run", str(path), "-q"]
    assert kill_repeatedly(command, env(), kills, workdir / "runs", seed=7) == kills
    final = subprocess.run([sys.executable, "-m", "gaitctl", "session", "run", str(path), "-q"], env=env(),
                           capture_output=True, text=True, timeout=120)
    assert final.returncode == 0, final.stderr
    for run_dir, want in reference.items():
        got = [(r["trial"], r["params"], r["score"]) for r in completed(run_dir)]
        assert got == want, run_dir
        assert read_log(Path(run_dir) / LOG_NAME).records[-1]["status"] == "completed"


def test_install_list_and_uninstall_with_cron(workdir, monkeypatch):
    monkeypatch.setenv("GAITCTL_CRONTAB", str(workdir / "crontab"))
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    path = session_file(workdir, "night", ["{recipe: a.yaml}"])
    runner = CliRunner()
    shown = runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *", "--print"])
    assert shown.exit_code == 0 and shown.stdout.startswith("0 22 * * * mkdir -p ")
    assert f"cd {workdir}" in shown.stdout and f"{sys.executable} -m gaitctl session run {path.resolve()}" in shown.stdout
    assert "PATH=" in shown.stdout and "cron-night.log 2>&1" in shown.stdout
    monkeypatch.setenv("PYTHONPATH", "/opt/lab/gaitctl")  # a checkout the lab runs its sessions from
    carried = runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *", "--print"])
    assert "PYTHONPATH=/opt/lab/gaitctl " in carried.stdout
    assert not (workdir / "crontab").exists() or "night" not in (workdir / "crontab").read_text()
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *"]).exit_code == 0
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "30 21 * * 1-5"]).exit_code == 0
    assert (workdir / "crontab").read_text().count("gaitctl-session:night") == 1  # reinstalling replaces
    run_session(load_session(path), quiet=True)
    listing = runner.invoke(app, ["session", "list"]).stdout
    assert "night: '30 21 * * 1-5', next " in listing and "last: ok" in listing
    bad = runner.invoke(app, ["session", "install", str(path), "--cron", "every night"])
    assert bad.exit_code == 2 and "not a cron schedule" in bad.stderr
    seconds = runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * * *"])  # croniter's sixth field
    assert seconds.exit_code == 2 and "not a cron schedule" in seconds.stderr
    summary = next(Path(workdir).rglob("night/summary.json"))
    summary.write_text(summary.read_text()[:40])  # a session killed while writing it
    listed = runner.invoke(app, ["session", "list"])
    assert listed.exit_code == 0 and "night: '30 21 * * 1-5'" in listed.stdout and "unreadable:" in listed.stdout
    assert runner.invoke(app, ["session", "uninstall", "night"]).exit_code == 0
    assert "no sessions installed" in runner.invoke(app, ["session", "list"]).stdout
    assert runner.invoke(app, ["session", "uninstall", "night"]).exit_code == 2


def test_every_shipped_session_validates(monkeypatch):
    monkeypatch.chdir(ROOT)
    for path in sorted((ROOT / "sessions").glob("*.yaml")):
        session = load_session(path)
        assert session.experiments, path


def _lock_is_free(profile_path):
    """Whether another process could take the rig now (flock conflicts across open files)."""
    import fcntl

    from gaitctl.core.profiles import load_profile
    from gaitctl.runs.riglock import lock_path

    path = lock_path(load_profile(profile_path))
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(fh, fcntl.LOCK_UN)
        return True


@pytest.mark.parametrize("signum, code, ending", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_session_waits_for_its_window_without_the_rig_and_a_signal_still_writes_the_summary(workdir, signum, code, ending):
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    write_real_rig(workdir)  # exclusive, so holding it would show
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], rig="coils",
                        extra="window: {start: '22:00', stop: '23:00'}\n")
    seen = []

    def wait(seconds):  # the signal lands while the session waits, as from cron's kill or an operator
        seen.append((seconds, _lock_is_free(workdir / "rigs" / "coils.yaml")))
        os.kill(os.getpid(), signum)

    result = run_session(load_session(path), quiet=True, now=lambda: dt.datetime(2026, 12, 13, 1, 0), sleep=wait)
    assert seen == [(21 * 3600.0, True)], "the session must wait for its window without holding the rig"
    assert result.exit_code == code and not Path("runs/a").exists()
    summary = json.loads((result.folder / "summary.json").read_text())
    assert summary["exit_code"] == code and summary["needs_attention"] is True
    assert [(r["outcome"], r["reason"]) for r in summary["runs"]] == [("not started", f"the session was {ending}")]
    assert "waiting until 2026-12-13 22:00" in (result.folder / "session.log").read_text()


def test_a_night_the_rig_was_busy_is_summarised_and_listed(workdir, monkeypatch):
    import fcntl

    from gaitctl.core.profiles import load_profile
    from gaitctl.runs.riglock import lock_path

    monkeypatch.setenv("GAITCTL_CRONTAB", str(workdir / "crontab"))
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    write_real_rig(workdir)  # a simulated rig is shared: only real hardware is ever busy
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], rig="coils")
    runner = CliRunner()
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *"]).exit_code == 0
    lock = lock_path(load_profile(workdir / "rigs" / "coils.yaml"))
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a+") as other_user:  # another process's hold on the rig
        fcntl.flock(other_user, fcntl.LOCK_EX)
        busy = runner.invoke(app, ["session", "run", str(path), "-q"])
    assert busy.exit_code == 75 and "is in use by" in busy.stderr
    summary = json.loads(next(Path("summaries").glob("*/night/summary.json")).read_text())
    assert summary["exit_code"] == 75 and summary["needs_attention"] is True
    assert summary["runs"][0]["outcome"] == "not started" and "the rig was busy" in summary["runs"][0]["reason"]
    assert "last: rig busy (" in runner.invoke(app, ["session", "list"]).stdout
    assert not Path("runs/a").exists()


def test_the_first_ctrl_c_ends_a_sessions_wait_for_a_busy_rig(workdir, monkeypatch):
    import fcntl

    from gaitctl.core.profiles import load_profile
    from gaitctl.runs import lockwait
    from gaitctl.runs.riglock import lock_path

    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    write_real_rig(workdir)
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], rig="coils", extra="rig_wait: 1h\n")
    polls = []

    def poll(seconds):  # Ctrl-C while the session waits for the rig
        polls.append(seconds)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(lockwait, "_sleep", poll)
    lock = lock_path(load_profile(workdir / "rigs" / "coils.yaml"))
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a+") as other_user:  # another process's hold on the rig
        fcntl.flock(other_user, fcntl.LOCK_EX)
        result = run_session(load_session(path), quiet=True)
    assert len(polls) == 1, "the wait must end on the first Ctrl-C"
    assert result.exit_code == 130
    summary = json.loads((result.folder / "summary.json").read_text())
    assert [(r["outcome"], r["reason"]) for r in summary["runs"]] == [("not started", "the session was interrupted")]
    assert not Path("runs/a").exists()


def test_install_replaces_the_session_of_that_name_from_anywhere_and_escapes_percent(workdir, monkeypatch):
    monkeypatch.setenv("GAITCTL_CRONTAB", str(workdir / "crontab"))
    (workdir / "a.yaml").write_text(recipe_text("a", trials=2))
    path = workdir / "night.yaml"  # paths in it are absolute, so it can be installed from anywhere
    path.write_text(f"name: night\nrig: {workdir}/rigs/bench-a.yaml\nresults: summaries\n"
                    f"queue:\n  - {{recipe: {workdir}/a.yaml}}\n")
    runner = CliRunner()
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *"]).exit_code == 0
    elsewhere = workdir / "lab 100%"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # installed again from another folder, so its results go elsewhere
    shown = runner.invoke(app, ["session", "install", str(path), "--cron", "0 23 * * *", "--print"])
    assert shown.exit_code == 0 and "lab 100\\%" in shown.stdout
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "0 23 * * *"]).exit_code == 0
    text = (workdir / "crontab").read_text()
    assert text.count("gaitctl-session:night ") == 1 and text.startswith("0 23 * * * ")
    assert "lab 100\\%" in text and "100%" not in text.replace("100\\%", "")  # cron reads a bare % as a newline
    assert [e.name for e in installed()] == ["night"]
    run_session(load_session(path), quiet=True)
    assert "last: ok" in runner.invoke(app, ["session", "list"]).stdout  # its summaries found under the % folder


def test_a_sessions_rig_fault_and_its_summary_reach_the_operator(workdir):
    needs("apprise", "notify")
    (workdir / "falls.yaml").write_text(recipe_text("falls", target="helpers:FlakyOnce", trials=4))
    with WebhookReceiver() as receiver:
        path = session_file(workdir, "night", ["{recipe: falls.yaml}"],
                            extra=f"notify: {{urls: ['{receiver.url}'], events: [fault, summary]}}\n")
        result = run_session(load_session(path), quiet=True)
    titles = [n["title"] for n in receiver.received]
    faults = [n for n in receiver.received if "rig fault" in n["title"]]
    assert faults and all("link dropped" in n["message"] for n in faults), titles
    assert "session night: falls" in faults[0]["title"]
    summaries = [n for n in receiver.received if n["title"].startswith("gaitctl: session night:")]
    assert len(summaries) == 1 and "falls" in summaries[0]["message"]
    fault_events = [r for r in read_log(Path(result.outcomes[0]["run_dir"]) / LOG_NAME).records
                    if r["type"] == "event" and r["event"] == "fault"]
    assert len(faults) == len(fault_events)  # one notification per fault the log holds


def test_a_notify_url_apprise_does_not_understand_is_refused_at_its_line(workdir):
    needs("apprise", "notify")
    (workdir / "a.yaml").write_text(recipe_text("a"))
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], extra="notify:\n  urls: ['json://localhost/', 'nosuch://x']\n")
    result = CliRunner().invoke(app, ["session", "run", str(path), "--dry-run"])
    assert result.exit_code == 2
    assert "night.yaml:7" in result.stderr and "notify.urls[1]" in result.stderr and "nosuch://x" in result.stderr


def test_a_session_killed_mid_night_is_listed_by_its_start_as_not_finished(workdir, monkeypatch):
    monkeypatch.setenv("GAITCTL_CRONTAB", str(workdir / "crontab"))
    (workdir / "a.yaml").write_text(recipe_text("a", target="helpers:gate_file_bump", trials=2))
    path = session_file(workdir, "night", ["{recipe: a.yaml}"])
    runner = CliRunner()
    assert runner.invoke(app, ["session", "install", str(path), "--cron", "0 22 * * *"]).exit_code == 0
    night = subprocess.Popen([sys.executable, "-m", "gaitctl", "session", "run", str(path), "-q"],
                             env=env(GAITCTL_TEST_GATE=str(workdir / "never")), stdout=subprocess.DEVNULL)
    try:
        log = Path("runs/a/seed-3/log.jsonl")  # the session's run has begun: it waits at its gate
        while night.poll() is None and not (log.exists() and b'"trial_start"' in log.read_bytes()):
            time.sleep(0.01)
        assert night.poll() is None, "the session ended before its first trial"
        (begun,) = [json.loads(p.read_text()) for p in Path("summaries").glob("*/night/started.json")]
        listing = runner.invoke(app, ["session", "list"]).stdout
        assert f"last: running since {begun['started']} (pid {night.pid})" in listing, listing
    finally:
        night.kill()
        night.wait()
    listing = runner.invoke(app, ["session", "list"]).stdout
    assert f"last: started {begun['started']}, did not finish" in listing and "never run" not in listing, listing
    (workdir / "open").touch()
    monkeypatch.setenv("GAITCTL_TEST_GATE", str(workdir / "open"))
    run_session(load_session(path), quiet=True)  # the next night, whose trials do not wait, finishes
    assert "last: ok (" in runner.invoke(app, ["session", "list"]).stdout


def test_the_notifying_observer_passes_on_everything_a_run_tells_its_observer():
    from gaitctl.apps.notify import NotifyingObserver
    from gaitctl.runs.runner import RunObserver

    told = [name for name in vars(RunObserver) if not name.startswith("_") and callable(getattr(RunObserver, name))]
    assert told and all(name in vars(NotifyingObserver) for name in told), told


def test_a_notify_section_naming_no_service_is_refused(workdir):
    needs("apprise", "notify")
    (workdir / "a.yaml").write_text(recipe_text("a"))
    path = session_file(workdir, "night", ["{recipe: a.yaml}"], extra="notify: {events: [summary]}\n")
    result = CliRunner().invoke(app, ["session", "run", str(path), "--dry-run"])
    assert result.exit_code == 2 and "night.yaml:6" in result.stderr
    assert "name the services to notify: urls (apprise URLs) or config (an apprise file)" in result.stderr


def test_a_session_run_again_the_same_day_keeps_the_earlier_summary(tmp_path):
    import json as json_

    from gaitctl.apps.session import summary

    folder = tmp_path / "2026-12-25" / "bench"
    first = {"name": "bench", "rig": "r.yaml", "started": "2026-12-25T01:00:00", "ended": "2026-12-25T02:00:00",
             "window": "", "exit_code": 0}
    summary.write(folder, first, [])
    summary.write(folder, {**first, "started": "2026-12-25T09:30:00", "ended": "2026-12-25T09:31:00", "exit_code": 1}, [])
    kept = folder / "earlier" / "2026-12-25T010000"
    assert sorted(p.name for p in kept.iterdir()) == ["report.html", "summary.json", "summary.md"]
    assert json_.loads((kept / "summary.json").read_text())["started"] == "2026-12-25T01:00:00"
    assert json_.loads((folder / "summary.json").read_text())["started"] == "2026-12-25T09:30:00"
    summary.write(folder, {**first, "started": "2026-12-25T09:30:00", "exit_code": 0}, [])  # the same session again
    assert sorted(p.name for p in (folder / "earlier").iterdir()) == ["2026-12-25T010000"]
    for night in ("night 1", "night 2"):  # summaries that cannot be read are kept, each in a folder of its own
        (folder / "summary.json").write_text("{not json")
        (folder / "summary.md").write_text(night)
        summary.write(folder, {**first, "started": "2026-12-25T12:00:00"}, [])
    kept = sorted((folder / "earlier").rglob("summary.md"))
    assert sorted(p.read_text() for p in kept if p.read_text().startswith("night")) == ["night 1", "night 2"]


def test_a_summary_is_written_though_a_run_s_log_cannot_be_read(tmp_path):
    from gaitctl.apps.session import summary

    run_dir = tmp_path / "runs" / "a"
    run_dir.mkdir(parents=True)
    (run_dir / "log.jsonl").write_bytes(b'{"seq":0')  # a log another process is beginning to write
    record = {"name": "night", "rig": "r.yaml", "started": "2026-12-25T01:00:00", "ended": "2026-12-25T01:00:01",
              "window": "", "exit_code": 1}
    outcome = {"job": "a.yaml", "outcome": "failed", "reason": "its log cannot be read", "trials": 0, "budget": 2,
               "best": None, "run_dir": str(run_dir)}
    written = summary.write(tmp_path / "s", record, [outcome])
    assert [p.name for p in written] == ["summary.json", "summary.md", "report.html"]
    assert "its log cannot be read" in written[1].read_text()
