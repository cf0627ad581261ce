"""Runs loaded into Python and pandas, trials as CSV, and docs/logs.md covering every record."""

import csv
import re

import pytest
from conftest import BASIC, ROOT
from typer.testing import CliRunner

import gaitctl
from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, RunLog, read_log
from gaitctl.runs.runner import run

FAULTY = BASIC.replace("helpers:bump", "helpers:faulty_on_high_x") + "confirm: {repeats: 2}\n"


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def faulty_run(tmp_path, write):
    run(load_recipe(write(FAULTY)), tmp_path / "run")
    return tmp_path / "run"


def test_load_run_gives_header_trials_and_a_frame_with_a_column_per_parameter(faulty_run):
    loaded = gaitctl.load_run(faulty_run)
    records = read_log(faulty_run / LOG_NAME).records
    assert loaded.header == records[0] and loaded.status == "completed" and loaded.confirm["n"] == 2
    finals = [r for r in records if r["type"] == "trial" and r["status"] != "failed"]
    assert [t["trial"] for t in loaded.trials] == sorted(r["trial"] for r in finals) == list(range(12))
    frame = loaded.trials_frame()
    assert list(frame.columns[:3]) == ["trial", "x", "y"]
    assert {"score", "status", "duration_s", "attempts", "finished_at"} <= set(frame.columns)
    assert len(frame) == 12
    abandoned = frame[frame.status == "abandoned"]
    assert len(abandoned) and abandoned.score.isna().all() and (abandoned.x > 0.8).all()
    assert (abandoned.attempts == 3).all() and (abandoned.reason == "robot fell over").all()
    completed = frame[frame.status == "completed"]
    assert completed.score.max() == pytest.approx(loaded.best["score"])
    assert (frame.duration_s >= 0).all() and str(frame.finished_at.dtype).startswith("datetime64")


def test_the_frame_sorts_and_groups_by_trial_and_finds_a_trial_by_its_number(faulty_run):
    frame = gaitctl.load_run(faulty_run).trials_frame()
    assert list(frame.sort_values("trial", ascending=False).trial) == list(range(11, -1, -1))
    assert frame.groupby("trial").size().to_dict() == {trial: 1 for trial in range(12)}
    assert frame.loc[5, "trial"] == 5


def test_report_csv_trials_is_the_same_table_as_a_file(faulty_run, tmp_path, write):
    other = tmp_path / "other"
    run(load_recipe(write(BASIC, "other.yaml")), other)
    result = invoke("report", faulty_run, other, "--format", "csv", "--trials")
    assert result.exit_code == 0, result.stderr
    rows = list(csv.DictReader(result.stdout.splitlines()))
    assert len(rows) == 24 and {r["run"] for r in rows} == {str(faulty_run), str(other)}
    frame = gaitctl.load_run(faulty_run).trials_frame()
    mine = [r for r in rows if r["run"] == str(faulty_run)]
    assert [float(r["x"]) for r in mine] == list(frame.x)
    assert [r["status"] for r in mine] == list(frame.status)
    assert invoke("report", faulty_run, "--trials").exit_code == 2  # only with --format csv


def test_docs_logs_md_names_every_record_type_and_field_a_run_writes(faulty_run, tmp_path, write):
    # a crash inside a trial, a damaged tail, a forced resume: every kind of record there is
    log = RunLog.open(faulty_run)
    log.append("trial_start", trial=12, attempt=1, params={"x": 0.1, "y": 0.5}, ask_seconds=0.0)
    log.close()
    with open(faulty_run / LOG_NAME, "ab") as fh:
        fh.write(b'{"seq": 99, "torn')
    changed = load_recipe(write(FAULTY.replace("trials: 12", "trials: 14"), "more.yaml"))
    run(changed, faulty_run, resume=True, force=True)
    walker = write(BASIC.replace("helpers:bump", "helpers:Walker").replace(
        "x: {low: 0, high: 1, unit: mm}\n    y: {low: 0, high: 1, step: 0.1}", "gain: {low: 0, high: 1}")
        .replace('constraints: ["x + y >= 0.3"]', "constraints: []"), "walker.yaml")
    run(load_recipe(walker), tmp_path / "walker")
    docs = (ROOT / "docs" / "logs.md").read_text()
    documented = set(re.findall(r"`([a-z_0-9]+)`", docs))
    seen: dict[str, set[str]] = {}
    for folder in (faulty_run, tmp_path / "walker"):
        for record in read_log(folder / LOG_NAME).records:
            kind = record["event"] if record["type"] == "event" else record["type"]
            seen.setdefault(kind, set()).update(record)
            for repeat in record.get("repeats", []):
                seen[kind].update(repeat)
    assert {"header", "trial_start", "trial", "confirm", "end", "resume", "recovered", "force", "fault"} <= set(seen)
    missing = {kind: fields - documented for kind, fields in seen.items() if (fields | {kind}) - documented}
    assert not missing, f"docs/logs.md does not describe {missing}"
    causes = {r.get("cause") for r in read_log(faulty_run / LOG_NAME).records if r["type"] == "trial"} - {None}
    assert causes <= documented and "crash" in causes


def test_a_log_of_a_newer_format_is_refused_by_load_run_and_left_out_of_the_live_view(faulty_run, capsys):
    from gaitctl.apps.serve.runs import RunIndex
    from gaitctl.core.errors import NewerFormat
    from gaitctl.runs.log import encode_record

    path = faulty_run / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    header = {k: v for k, v in read_log(path).records[0].items() if k != "crc"}
    path.write_bytes(b"".join([encode_record({**header, "format": 2}), *lines[1:]]))
    with pytest.raises(NewerFormat, match=rf"{path}: log format 2, made by a newer gaitctl \(this one reads format 1\)"):
        gaitctl.load_run(faulty_run)
    index = RunIndex(faulty_run.parent)
    assert index.overview() == [] and index.overview() == []
    assert capsys.readouterr().err.count(f"warning: not shown: {path}: log format 2") == 1
