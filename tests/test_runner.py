
import numpy as np
import pytest
from conftest import BASIC

from gaitctl.core.errors import OptimiserError, RunStateError
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.identity import _unshown_input_changes
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.state import RunState, finished_trial
from gaitctl.systems.functions.robot import TargetError

NOISY = BASIC.replace('target: "helpers:bump"}', 'target: "helpers:bump", noise_std: 0.05}\ntracker: {kind: sim, noise_std: 0.02}')


def records(run_dir, kind=None):
    found = read_log(run_dir / LOG_NAME).records
    return [r for r in found if kind is None or r["type"] == kind]


def trials(run_dir, status="completed"):
    return [r for r in records(run_dir, "trial") if r["status"] == status]


def test_a_run_logs_header_trials_and_end(tmp_path, basic_recipe):
    result = run(load_recipe(basic_recipe), tmp_path / "run")
    assert (result.status, result.exit_code) == ("completed", 0)
    log = records(tmp_path / "run")
    header = log[0]
    assert header["type"] == "header" and header["seed"] == 4 and len(header["recipe_hash"]) == 64
    assert header["recipe"]["tracker"] == {"kind": "sim", "noise_std": 0.0}
    assert {"python", "numpy", "pydantic"} <= set(header["versions"])
    done = trials(tmp_path / "run")
    assert [r["trial"] for r in done] == list(range(12))
    for r in done:
        assert isinstance(r["trial"], int) and isinstance(r["params"], dict)
        assert isinstance(r["score"], float) and isinstance(r["repeats"], list) and r["ask_seconds"] >= 0
    assert log[-1]["type"] == "end" and log[-1]["status"] == "completed"
    assert log[-1]["best"]["score"] == max(r["score"] for r in done)


def test_resume_after_a_cut_at_every_record_gives_the_uninterrupted_run(tmp_path, write):
    recipe = write(NOISY.replace("trials: 12", "trials: 6") + "measure: {repeats: 2}\nconfirm: {repeats: 2}\n")
    experiment = load_recipe(recipe)
    run(experiment, tmp_path / "reference")
    reference = read_log(tmp_path / "reference" / LOG_NAME)
    want = [(r["trial"], r["params"], r["score"]) for r in trials(tmp_path / "reference")]
    data = (tmp_path / "reference" / LOG_NAME).read_bytes()
    cuts = [i + 1 for i, b in enumerate(data) if b == ord("\n")][:-2]
    for k, cut in enumerate(cuts):
        run_dir = tmp_path / f"cut-{k}"
        run_dir.mkdir()
        (run_dir / LOG_NAME).write_bytes(data[:cut] + b'{"torn')
        result = run(experiment, run_dir, resume=True)
        assert result.status == "completed"
        got = [(r["trial"], r["params"], r["score"]) for r in trials(run_dir)]
        assert got == want, f"cut after record {k}"
        confirms = records(run_dir, "confirm")
        assert len(confirms) == 1 and confirms[0]["mean"] == records(tmp_path / "reference", "confirm")[0]["mean"]
    assert reference.problem is None


def test_started_but_unfinished_trial_is_closed_as_crash_and_rerun_first(tmp_path, basic_recipe):
    experiment = load_recipe(basic_recipe)
    run(experiment, tmp_path / "reference")
    data = (tmp_path / "reference" / LOG_NAME).read_bytes().splitlines(keepends=True)
    starts = [i for i, line in enumerate(data) if b'"type":"trial_start"' in line]
    cut = starts[4] + 1  # the log ends just after trial 4 started
    run_dir = tmp_path / "crashed"
    run_dir.mkdir()
    (run_dir / LOG_NAME).write_bytes(b"".join(data[:cut]))
    run(experiment, run_dir, resume=True)
    crash = [r for r in records(run_dir, "trial") if r["status"] == "failed"]
    assert len(crash) == 1 and crash[0]["trial"] == 4 and crash[0]["cause"] == "crash"
    rerun = [r for r in trials(run_dir) if r["trial"] == 4][0]
    assert rerun["attempt"] == 2 and rerun["params"] == crash[0]["params"]
    assert [r["params"] for r in trials(run_dir)] == [r["params"] for r in trials(tmp_path / "reference")]


def test_a_complete_run_is_left_alone_on_resume(tmp_path, basic_recipe):
    experiment = load_recipe(basic_recipe)
    run(experiment, tmp_path / "run")
    before = (tmp_path / "run" / LOG_NAME).read_bytes()
    result = run(experiment, tmp_path / "run", resume=True)
    assert result.reason == "the run was already complete"
    assert (tmp_path / "run" / LOG_NAME).read_bytes() == before


def test_starting_over_an_unfinished_run_is_refused_and_a_complete_one_is_said_to_be_complete(tmp_path, write,
                                                                                              basic_recipe):
    experiment = load_recipe(basic_recipe)
    run(experiment, tmp_path / "run")
    log = (tmp_path / "run" / LOG_NAME).read_bytes()
    again = run(experiment, tmp_path / "run")  # the same command twice: nothing to do, and it says so
    assert again.status == "completed" and again.reason == "the run was already complete" and again.exit_code == 0
    assert (tmp_path / "run" / LOG_NAME).read_bytes() == log
    bigger = load_recipe(write(BASIC.replace("trials: 12", "trials: 15"), "bigger.yaml"))
    with pytest.raises(RunStateError, match="already holds a run"):  # not complete under this recipe
        run(bigger, tmp_path / "run")


def test_changed_recipe_is_refused_unless_forced(tmp_path, write, basic_recipe):
    run(load_recipe(basic_recipe), tmp_path / "run")
    bigger = load_recipe(write(BASIC.replace("trials: 12", "trials: 15"), "bigger.yaml"))
    with pytest.raises(RunStateError, match="--force") as refused:
        run(bigger, tmp_path / "run", resume=True)
    assert str(refused.value).splitlines()[1:-1] == ["  recipe budget.trials: 12 -> 15"]
    result = run(bigger, tmp_path / "run", resume=True, force=True)
    assert result.status == "completed" and len(trials(tmp_path / "run")) == 15
    forced = [r for r in records(tmp_path / "run", "event") if r["event"] == "force"]
    assert len(forced) == 1 and forced[0]["recipe"]["budget"]["trials"] == 15
    # the forced recipe is now the run's own: resuming with it needs no --force
    assert run(bigger, tmp_path / "run", resume=True).reason == "the run was already complete"


def test_a_refused_resume_names_a_changed_option_once(tmp_path, write):
    recipe = BASIC.replace("{kind: random}", "{kind: bayesian, xi: 0.01}").replace("trials: 12", "trials: 2")
    run(load_recipe(write(recipe)), tmp_path / "run")
    changed = load_recipe(write(recipe.replace("xi: 0.01", "xi: 0.05"), "changed.yaml"))
    with pytest.raises(RunStateError, match="--force") as refused:  # the optimiser's record of xi changed too
        run(changed, tmp_path / "run", resume=True)
    assert str(refused.value).splitlines()[1:-1] == ["  recipe optimiser.xi: 0.01 -> 0.05"]


def test_failed_attempts_are_retried_with_the_same_parameters(tmp_path, write):
    recipe = write(BASIC.replace("helpers:bump", "helpers:FlakyOnce").replace("trials: 12", "trials: 4"))
    run(load_recipe(recipe), tmp_path / "run")
    log = records(tmp_path / "run", "trial")
    assert [(r["trial"], r["attempt"], r["status"]) for r in log] == [
        (i, a, s) for i in range(4) for a, s in ((1, "failed"), (2, "completed"))]
    for failed, done in zip(log[::2], log[1::2]):
        assert failed["params"] == done["params"] and failed["reason"] == "link dropped"
    faults = [r for r in records(tmp_path / "run", "event") if r["event"] == "fault"]
    assert [r["trial"] for r in faults] == [0, 1, 2, 3]


def test_trials_that_keep_faulting_are_abandoned_and_count_against_the_budget(tmp_path, write):
    recipe = write(BASIC.replace("helpers:bump", "helpers:faulty_on_high_x").replace("trials: 12", "trials: 30")
                   + "measure: {max_retry: 1}\n")
    run(load_recipe(recipe), tmp_path / "run")
    abandoned = trials(tmp_path / "run", "abandoned")
    assert abandoned and all(r["params"]["x"] > 0.8 and r["attempt"] == 2 for r in abandoned)
    assert len(abandoned) + len(trials(tmp_path / "run")) == 30
    state = RunState.from_records(records(tmp_path / "run"))
    assert finished_trial(abandoned[0], tmp_path / "run").score is None
    assert len(state.final) == 30


def test_repeats_are_recorded_separately_and_aggregated(tmp_path, write):
    recipe = write(NOISY + "measure: {repeats: 3, aggregate: median}\n")
    run(load_recipe(recipe), tmp_path / "run")
    for r in trials(tmp_path / "run"):
        scores = [x["score"] for x in r["repeats"]]
        assert len(scores) == 3 and len(set(scores)) == 3
        assert r["score"] == float(np.median(scores))


def test_confirmation_remeasures_the_best_parameters(tmp_path, write):
    recipe = write(NOISY + "confirm: {repeats: 5}\n")
    run(load_recipe(recipe), tmp_path / "run")
    (confirm,) = records(tmp_path / "run", "confirm")
    best = max(trials(tmp_path / "run"), key=lambda r: r["score"])
    scores = [x["score"] for x in confirm["repeats"]]
    assert confirm["source_trial"] == best["trial"] and confirm["params"] == best["params"]
    assert confirm["n"] == 5 and confirm["mean"] == pytest.approx(np.mean(scores))
    assert confirm["std"] == pytest.approx(np.std(scores, ddof=1))


def test_online_shape_thousands_of_steps_with_resets_as_events(tmp_path, write):
    recipe = write("""
        name: walker
        robot: {kind: function, target: "helpers:Walker"}
        space: {dimensions: {gain: {low: 0, high: 1}}}
        optimiser: {kind: random}
        budget: {trials: 2000}
        """)
    run(load_recipe(recipe), tmp_path / "run")
    done = trials(tmp_path / "run")
    resets = [r for r in records(tmp_path / "run", "event") if r["event"] == "reset"]
    assert len(done) == 2000
    assert {r["reason"] for r in resets} == {"halted", "every 10 steps"}
    assert all(isinstance(r["trial"], int) for r in resets)
    assert all("state" in r["repeats"][0]["observations"] for r in done)


def test_model_based_shape_stores_recordings_as_checked_artifacts(tmp_path, write):
    recipe = write("""
        name: recorder
        robot: {kind: function, target: "helpers:recorder"}
        space: {dimensions: {x: {low: 0.1, high: 1}}}
        optimiser: {kind: random}
        budget: {trials: 5}
        """)
    run(load_recipe(recipe), tmp_path / "run")
    done = trials(tmp_path / "run")
    refs = [r["repeats"][0]["artifacts"][0] for r in done]
    assert all(ref["name"] == "pressure" and ref["shape"] == [200] for ref in refs)
    assert len({ref["sha256"] for ref in refs}) == 5
    told = finished_trial(done[2], tmp_path / "run")
    trace = told.repeats[0].artifacts["pressure"]
    assert trace.shape == (200,) and float(-np.var(trace)) == pytest.approx(done[2]["score"])


def test_confirmation_repeats_draw_tracker_noise_of_their_own_not_the_first_trials(tmp_path, write):
    recipe = write(BASIC + "tracker: {kind: sim, noise_std: 0.02}\nconfirm: {repeats: 5}\n")
    run(load_recipe(recipe), tmp_path / "run")

    def noise(repeat):  # to 1e-9: (truth + noise) - truth is the noise only to rounding
        return round(repeat["score"] - repeat["observations"]["truth"], 9)

    (confirm,) = records(tmp_path / "run", "confirm")
    confirm_noise = [noise(r) for r in confirm["repeats"]]
    trial_noise = [noise(t["repeats"][0]) for t in trials(tmp_path / "run")]
    assert len(set(confirm_noise)) == 5 and all(n != 0 for n in confirm_noise)
    assert not set(confirm_noise) & set(trial_noise)


def test_wall_clock_budget_stops_starting_trials(tmp_path, write):
    recipe = write(BASIC.replace("helpers:bump", "helpers:slow_bump").replace("trials: 12", "trials: 100000")
                   .replace("budget: {", "budget: {wall_clock: 0.15s, "))
    result = run(load_recipe(recipe), tmp_path / "run")
    assert result.status == "completed" and "wall-clock" in result.reason
    assert 3 <= len(trials(tmp_path / "run")) < 200


def test_wall_clock_budget_sums_the_segments_not_the_time_between_a_stop_and_the_resume(tmp_path, write,
                                                                                       monkeypatch):
    import time
    from types import SimpleNamespace

    import gaitctl.runs.log

    recipe = write(BASIC.replace("helpers:bump", "helpers:slow_bump").replace("trials: 12", "trials: 100000")
                   .replace("budget: {", "budget: {wall_clock: 1.5s, "))
    experiment = load_recipe(recipe)
    first = run(experiment, tmp_path / "run", deadline=time.time() + 0.4)
    assert first.status == "stopped"
    before = len(trials(tmp_path / "run"))
    for later in (60, 120):  # each resume comes a minute after the stop (by the log's clock): breaks, not run time
        monkeypatch.setattr(gaitctl.runs.log, "time", SimpleNamespace(time=lambda: time.time() + later,
                                                                    strftime=time.strftime))
        result = run(experiment, tmp_path / "run", resume=True, deadline=time.time() + 0.4 if later == 60 else None)
    assert result.status == "completed" and "wall-clock budget of 1.5 s" in result.reason
    assert len(trials(tmp_path / "run")) > before
    state = RunState.from_records(records(tmp_path / "run"))
    assert 1.5 <= state.elapsed < 30


def test_an_optimiser_leaving_the_space_fails_the_run_clearly(tmp_path, basic_recipe, monkeypatch):
    from gaitctl.optimisers.random_search import RandomSearch

    monkeypatch.setattr(RandomSearch, "ask", lambda self, rng: {"x": 5.0, "y": 0.5})
    with pytest.raises(OptimiserError, match="outside the space"):
        run(load_recipe(basic_recipe), tmp_path / "run")
    assert records(tmp_path / "run")[-1]["status"] == "failed"


def test_safe_state_on_normal_end_and_on_an_unexpected_error(tmp_path, write, monkeypatch):
    probe = tmp_path / "probe.txt"
    monkeypatch.setenv("GAITCTL_TEST_PROBE", str(probe))
    recipe = write(BASIC.replace("helpers:bump", "helpers:SafeStateProbe").replace("trials: 12", "trials: 4"))
    run(load_recipe(recipe), tmp_path / "ok")
    assert probe.read_text().split()[-2:] == ["safe_state", "close"]
    probe.unlink()
    monkeypatch.setenv("GAITCTL_TEST_MODE", "crash")
    with pytest.raises(TargetError, match="the target helpers:SafeStateProbe raised ZeroDivisionError: simulator blew up"):
        run(load_recipe(recipe), tmp_path / "crash")
    assert probe.read_text().split() == ["execute"] * 3 + ["safe_state", "safe_state", "close"]
    failed = [r for r in records(tmp_path / "crash", "trial") if r["status"] == "failed"]
    assert failed[0]["cause"] == "error" and "simulator blew up" in failed[0]["reason"]
    assert records(tmp_path / "crash")[-1]["status"] == "failed"


def test_one_answer_to_is_this_run_complete_for_runner_needed_runs_and_sessions(tmp_path, write, basic_recipe):
    from gaitctl.apps.session.plan import Job
    from gaitctl.runs.identity import is_complete

    experiment = load_recipe(basic_recipe)
    run(experiment, tmp_path / "run")
    state = RunState.from_records(read_log(tmp_path / "run" / LOG_NAME).records)
    bigger = load_recipe(write(BASIC.replace("trials: 12", "trials: 15"), "bigger.yaml"))
    assert is_complete(state, experiment) and not is_complete(state, bigger)
    job = lambda e: Job(0, "r.yaml", 4, None, tmp_path / "run", e)  # noqa: E731
    assert job(experiment).status() == "complete"
    assert job(bigger).status() == "changed"  # a changed recipe is not done: its resume is refused, not skipped


def test_a_refused_resume_names_each_changed_optimiser_field_once_even_when_two_share_their_values():
    changed = ["recipe optimiser.xi: 0.1 -> 0.05"]
    logged = {"kind": "bayesian", "xi": 0.1, "kappa": 0.1}
    described = {"kind": "bayesian", "xi": 0.05, "kappa": 0.05}
    assert _unshown_input_changes(changed, logged, described) == ["kappa: 0.1 -> 0.05"]


def test_a_needed_run_made_with_other_inputs_than_its_recipe_is_refused_where_it_is_named(tmp_path, write, monkeypatch):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    monkeypatch.chdir(tmp_path)
    write(BASIC, "source.yaml")
    reader = write(BASIC.replace("optimiser: {kind: random}", "optimiser:\n  kind: bayesian\n  initial_best_of:\n"
                                 "    - made\n    - {run: made, recipe: source.yaml}"), "reader.yaml")
    assert CliRunner().invoke(app, ["run", "source.yaml", "--output", "made", "-q", "--set", "budget.trials=5"]).exit_code == 0
    result = CliRunner().invoke(app, ["run", str(reader), "--output", "read", "--force"])
    assert result.exit_code == 2, result.output + result.stderr
    assert result.stderr.startswith(f"error: {reader}:13:7: optimiser.initial_best_of[1]: made, the run this reads, "
                                    "was made with other inputs than source.yaml"), result.stderr
    assert "recipe budget.trials: 5 -> 12" in result.stderr and "is needed first" not in result.output
    assert not (tmp_path / "read").exists()


def test_a_forced_longer_run_killed_after_its_resume_is_unfinished_to_resume_and_to_the_report(tmp_path, write):
    from gaitctl.report.extract import extract
    from gaitctl.runs.identity import is_complete

    short, run_dir = write(BASIC.replace("trials: 12", "trials: 3"), "short.yaml"), tmp_path / "run"
    run(load_recipe(short), run_dir)
    longer = load_recipe(write(BASIC.replace("trials: 12", "trials: 6"), "longer.yaml"))
    run(longer, run_dir, resume=True, force=True)
    lines = (run_dir / LOG_NAME).read_bytes().splitlines(keepends=True)
    resumed = next(i for i, line in enumerate(lines) if b'"event":"resume"' in line)
    cut = next(i for i in range(resumed, len(lines)) if b'"type":"trial"' in lines[i])
    (run_dir / LOG_NAME).write_bytes(b"".join(lines[:cut + 1]))  # killed after one trial of the longer run
    state = RunState.from_records(read_log(run_dir / LOG_NAME).records)
    assert not is_complete(state, longer)
    assert extract(run_dir).status == "unfinished"
    result = run(longer, run_dir, resume=True)
    assert result.status == "completed" and len(trials(run_dir)) == 6
