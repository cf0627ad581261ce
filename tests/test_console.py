"""What a run shows on the console: help that reads as flags, shell completion, one end line,
and on a terminal one live line with an ETA instead of a line per trial."""

import io
import os
import re
import subprocess
import sys

from conftest import ROOT
from rich.console import Console
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.progress import PlainObserver, RichObserver, eta_seconds
from gaitctl.runs.runner import run


def gaitctl(*args, env=None, **kwargs):
    return subprocess.run([sys.executable, "-m", "gaitctl", *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}, timeout=120, **kwargs)


def test_help_shows_flags_as_flags():
    text = CliRunner().invoke(app, ["run", "--help"], env={"COLUMNS": "100"}).stdout
    assert re.search(r"--resume\s+Continue", text) and re.search(r"-q, --quiet\s+Print", text)
    assert "<bool>" not in text and "--set PATH=VALUE" in text


def test_every_commands_help_names_its_arguments_in_capitals():
    import typer.main

    def commands(group, path):
        for name, command in group.commands.items():
            yield from commands(command, [*path, name]) if hasattr(command, "commands") else [[*path, name]]
    for path in commands(typer.main.get_command(app), []):
        usage = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "100"}).stdout.splitlines()[0]
        arguments = re.findall(r"[{\[]([A-Za-z_]+)[}\]]", usage.split("[OPTIONS]")[1])
        assert all(a.isupper() for a in arguments), usage


def test_every_commands_summary_is_a_whole_sentence_at_80_columns():
    import typer.main

    def groups(group, path):
        yield path
        for name, command in group.commands.items():
            if hasattr(command, "commands"):
                yield from groups(command, [*path, name])
    for path in groups(typer.main.get_command(app), []):
        text = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "80"}).stdout
        summaries = [line.split(None, 1)[1] for line in text.split("Commands:")[1].splitlines() if line.strip()]
        assert summaries and all(s.endswith(".") and not s.endswith("...") for s in summaries), text
    assert "calibrate" in CliRunner().invoke(app, ["rig", "--help"]).stdout.split("Options:")[0]


def test_shell_completion_installs_and_completes(tmp_path):
    # from a bash prompt, as a user types it: typer finds the shell among the parent processes
    # (`; exit $?` keeps bash from replacing itself with the command)
    installed = subprocess.run(["bash", "-c", f"{sys.executable} -m gaitctl --install-completion; exit $?"],
                               capture_output=True, text=True, timeout=120,
                               env={**os.environ, "PYTHONPATH": str(ROOT), "HOME": str(tmp_path)})
    assert installed.returncode == 0, installed.stderr
    assert "_GAITCTL_COMPLETE" in (tmp_path / ".bash_completions" / "gaitctl.sh").read_text()
    assert "gaitctl.sh" in (tmp_path / ".bashrc").read_text()
    completed = gaitctl(env={"_GAITCTL_COMPLETE": "complete_bash", "COMP_WORDS": "gaitctl re", "COMP_CWORD": "1"})
    assert set(completed.stdout.split()) == {"repair", "report", "resume"}


def test_one_end_line_per_run(tmp_path, basic_recipe):
    result = CliRunner().invoke(app, ["run", str(basic_recipe), "--output", str(tmp_path / "run")])
    assert result.exit_code == 0, result.stderr
    assert sum("budget of 12 trials reached" in line for line in result.stdout.splitlines()) == 1
    assert result.stdout.rstrip().endswith(f"report with: gaitctl report {tmp_path / 'run'}")
    again = CliRunner().invoke(app, ["run", str(basic_recipe), "--output", str(tmp_path / "run"), "--resume"])
    assert again.stdout.count("already complete") == 1


def test_on_a_terminal_one_live_line_with_an_eta_replaces_the_trial_lines(tmp_path, basic_recipe):
    screen = io.StringIO()
    console = Console(file=screen, force_terminal=True, width=120, color_system=None)
    run(load_recipe(basic_recipe), tmp_path / "run", observer=RichObserver(console))
    text = screen.getvalue()
    assert not re.search(r"^trial \d", text, re.MULTILINE)  # no line per trial
    assert "\r" in text or "\x1b[" in text  # redrawn in place
    assert re.search(r"basic .* 6/12 ETA \d:\d\d:\d\d best", text)  # the live line, mid-run
    assert text.count("end completed") == 1
    plain = io.StringIO()
    run(load_recipe(basic_recipe), tmp_path / "plain", observer=PlainObserver(plain))
    lines = plain.getvalue().splitlines()
    assert sum(line.startswith("trial ") for line in lines) == 12 and "\x1b[" not in plain.getvalue()


def test_eta_from_the_pace_so_far_bounded_by_the_wall_clock():
    assert eta_seconds(10.0, 0, 20) is None
    assert eta_seconds(10.0, 5, 20) == 30.0
    assert eta_seconds(10.0, 5, 20, wall_clock=25.0) == 15.0
    assert eta_seconds(10.0, 20, 20) == 0.0
