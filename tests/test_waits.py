"""Long waits are said on standard error while they last: the transferred prior's computation
before a run's trials, and the biped report's reference controllers, policies and figures."""

import functools
import io
import threading

import pytest
from test_bayesian import recipe
from test_biped_runs import write as biped_recipe
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs import progress
from gaitctl.runs.runner import run
from gaitctl.systems.biped import report as biped


@pytest.fixture
def at_once(monkeypatch):
    """Plain lines said as a wait begins: the small computations here end within 2 s."""
    monkeypatch.setattr(progress, "PLAIN_AFTER_S", 0, raising=False)


def prior_recipes(tmp_path, write):
    source = recipe(write, "source", "kind: bayesian\nmode: paper", trials=4)
    run(load_recipe(source), tmp_path / "source")
    target = recipe(write, "target", f'kind: bayesian\nmode: paper\nprior_mean: {{from_runs: ["{tmp_path / "source"}"]}}',
                    trials=2)
    return target, load_recipe(target).space.grid_size()


def test_the_transferred_priors_computation_is_said_before_the_trials(tmp_path, write, at_once):
    target, points = prior_recipes(tmp_path, write)
    result = CliRunner().invoke(app, ["run", str(target), "--output", str(tmp_path / "target")])
    assert result.exit_code == 0, result.output
    assert (f"computing the transferred prior mean: the GP posterior of {tmp_path / 'source'} over {points:,} grid "
            "points ...") in result.stderr.splitlines()
    assert "starting target" in result.stdout and "end completed" in result.stdout
    quiet = CliRunner().invoke(app, ["run", str(target), "--output", str(tmp_path / "quiet"), "--quiet"])
    assert quiet.exit_code == 0 and quiet.stderr == ""


def test_a_quick_wait_gets_no_plain_line(tmp_path, write, monkeypatch):
    target, _ = prior_recipes(tmp_path, write)
    monkeypatch.setattr(progress, "PLAIN_AFTER_S", 3600)
    result = CliRunner().invoke(app, ["run", str(target), "--output", str(tmp_path / "target")])
    assert result.exit_code == 0 and "computing" not in result.stderr


class Said(io.StringIO):
    """A stream that can be waited on until some text was written to it."""

    def __init__(self, terminal: bool = False):
        super().__init__()
        self.terminal, self.changed = terminal, threading.Condition()

    def isatty(self) -> bool:
        return self.terminal

    def write(self, text: str) -> int:
        with self.changed:
            written = super().write(text)
            self.changed.notify_all()
        return written

    def shows(self, text: str) -> bool:
        with self.changed:
            return self.changed.wait_for(lambda: text in self.getvalue(), timeout=60)


def test_a_plain_line_comes_once_the_wait_has_lasted(monkeypatch):
    monkeypatch.setattr(progress, "PLAIN_AFTER_S", 0.05)
    stream = Said()
    with progress.status("computing the prior", stream):
        assert stream.shows("computing the prior ...")  # the wait goes on until the line is there
    assert stream.getvalue() == "computing the prior ...\n"


def test_on_a_terminal_a_spinner_and_a_bar_show():
    stream = Said(terminal=True)
    with progress.status("computing the prior", stream):
        assert stream.shows("computing the prior")
        with progress.status("computing its reference", stream):  # one live display at a time: on its line
            assert stream.shows("computing its reference")
        assert list(progress.counted([1, 2], "drawing figures", stream)) == [1, 2]
    assert list(progress.counted([1, 2, 3], "drawing curves", stream)) == [1, 2, 3]
    assert "drawing curves" in stream.getvalue() and "100%" in stream.getvalue()


def test_the_biped_report_says_what_it_computes_and_draws(tmp_path, monkeypatch, at_once):
    monkeypatch.setenv("GAITCTL_CACHE_DIR", str(tmp_path / "cache"))  # nothing computed yet
    monkeypatch.setattr(biped, "extract", functools.partial(biped.extract, trials=3, crossings=8, start_trials=2,
                                                            seeds=(0,)))
    run(load_recipe(biped_recipe(tmp_path, trials=30)), tmp_path / "run")
    first = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--format", "md"])
    assert first.exit_code == 0, first.output
    references = ("computing the reference controllers on the simulator (passive walking, the hand-designed law at "
                  f"5 gains, 3 walks of 8 steps each at 1 evaluation seed; kept for later reports in {tmp_path / 'cache'}) ...")
    said = ["reading the runs' logs (1) ...", "computing the biped paper's tables ...", references,
            "computing the learned policies' eigenvalues at 1 evaluation seed and start-ups (1 run) ...",
            "drawing the learning curves (1) ...", "drawing the biped paper's figures ..."]
    lines = first.stderr.splitlines()
    assert [line for line in lines if line in said] == said  # in the order they are waited for
    again = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--format", "md"])
    assert again.exit_code == 0 and references not in again.stderr  # kept: nothing to wait for
    assert "computing the learned policies' eigenvalues at 1 evaluation seed and start-ups (1 run) ..." in again.stderr
