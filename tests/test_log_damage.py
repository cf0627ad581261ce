"""Damage in a run's log: only a torn tail is cut by itself; anything else is refused until
`gaitctl repair` keeps every valid record, and every recovery is said on the console."""

import json

from conftest import BASIC
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.runs.log import LOG_NAME, read_log


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def completed_run(tmp_path, write, trials=40):
    recipe = write(BASIC.replace("trials: 12", f"trials: {trials}"))
    run_dir = tmp_path / "run"
    assert invoke("run", recipe, "--output", run_dir, "-q").exit_code == 0
    return recipe, run_dir


def flip(run_dir, seq):
    """Flip one bit inside record `seq` (a complete, newline-ended line); its byte offset."""
    path = run_dir / LOG_NAME
    data = bytearray(path.read_bytes())
    offset = sum(len(line) for line in bytes(data).splitlines(keepends=True)[:seq])
    data[offset + 12] ^= 0x04
    path.write_bytes(bytes(data))
    return offset


def trial_seq(run_dir, trial):
    return next(r["seq"] for r in read_log(run_dir / LOG_NAME).records
                if r["type"] == "trial" and r["trial"] == trial)


def test_a_damaged_record_with_valid_records_after_it_is_refused_and_nothing_changes(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write)
    seq = trial_seq(run_dir, 3)
    offset = flip(run_dir, seq)
    before = (run_dir / LOG_NAME).read_bytes()
    for command in (["resume", run_dir], ["run", recipe, "--output", run_dir, "--resume"]):
        result = invoke(*command)
        assert result.exit_code == 2, result.output
        assert f"damaged at record {seq} (byte {offset}, after seq {seq - 1})" in result.stderr
        assert f"the first with seq {seq + 1}" in result.stderr and "gaitctl repair" in result.stderr
        assert "Traceback" not in result.output and len(result.stderr.splitlines()) <= 6
    assert (run_dir / LOG_NAME).read_bytes() == before
    assert not (run_dir / "quarantine").exists()
    report = invoke("report", run_dir, "--format", "json")
    assert report.exit_code == 0 and f"damaged at record {seq}" in report.stderr and "ends in" not in report.stderr


def test_a_damaged_header_is_refused_and_never_starts_a_new_run(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write, trials=5)
    flip(run_dir, 0)
    before = (run_dir / LOG_NAME).read_bytes()
    result = invoke("run", recipe, "--output", run_dir, "--resume")
    assert result.exit_code == 2 and "damaged at record 0 (byte 0, the header)" in result.stderr
    assert invoke("resume", run_dir).exit_code == 2
    repaired = invoke("repair", run_dir)
    assert repaired.exit_code == 2 and "the header (record 0, byte 0) is damaged" in repaired.stderr
    assert (run_dir / LOG_NAME).read_bytes() == before and not (run_dir / "quarantine").exists()


def test_repair_keeps_every_valid_record_and_the_resume_reruns_only_the_lost_trial(tmp_path, write):
    _, run_dir = completed_run(tmp_path, write)
    original = read_log(run_dir / LOG_NAME).records
    seq = trial_seq(run_dir, 3)
    offset = flip(run_dir, seq)
    damaged = (run_dir / LOG_NAME).read_bytes()
    dry = invoke("repair", run_dir, "--dry-run")
    assert dry.exit_code == 0 and f"byte {offset}:" in dry.stdout and f"seq {seq}" in dry.stdout
    assert "nothing changed" in dry.stdout and (run_dir / LOG_NAME).read_bytes() == damaged
    done = invoke("repair", run_dir)
    assert done.exit_code == 0 and f"gaitctl resume {run_dir}" in done.stdout
    contents = read_log(run_dir / LOG_NAME)
    assert contents.damage is None
    records = contents.records
    assert records[:seq] == original[:seq] and records[seq + 1:len(original)] == original[seq + 1:]
    assert records[seq]["event"] == "damaged" and records[seq]["offset"] == offset
    assert records[-1]["event"] == "repaired" and records[-1]["lost_seqs"] == [seq]
    kept = sorted((run_dir / "quarantine").glob("log-before-repair-*.bin"))
    assert kept[0].read_bytes() == damaged
    note = json.loads(next((run_dir / "quarantine").glob("repair-*.json")).read_text())
    assert note["removed"][0]["offset"] == offset and note["kept"] == len(original) - 1
    resumed = invoke("resume", run_dir, "-q")
    assert resumed.exit_code == 0, resumed.output
    after = read_log(run_dir / LOG_NAME).records[len(records):]
    rerun = [r for r in after if r["type"] == "trial"]
    assert [(r["trial"], r["status"], r.get("cause")) for r in rerun] == [(3, "failed", "crash"), (3, "completed", None)]
    assert after[-1]["type"] == "end" and after[-1]["finished"] == 40


def test_repair_takes_out_garbage_and_repeated_lines_without_renumbering(tmp_path, write):
    _, run_dir = completed_run(tmp_path, write, trials=4)
    path = run_dir / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:3] + [b"\x00garbage\n", lines[2]] + lines[3:]))
    assert invoke("resume", run_dir).exit_code == 2
    assert invoke("repair", run_dir).exit_code == 0
    records = read_log(path).records
    assert [json.loads(line)["seq"] for line in lines] == [r["seq"] for r in records[:-1]]
    assert not any(r.get("event") == "damaged" for r in records) and records[-1]["removed"] == 2
    assert invoke("repair", run_dir).stdout.endswith("nothing to repair\n")


def test_a_torn_tail_is_cut_and_the_recovery_is_said_on_the_console(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write, trials=5)
    path = run_dir / LOG_NAME
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 20])  # the end record, torn
    result = invoke("run", recipe, "--output", run_dir, "--resume", "-q")
    assert result.exit_code == 0
    assert "warning: recovered" in result.stderr and "quarantine/log-tail-at-" in result.stderr
    events = [r for r in read_log(path).records if r["type"] == "event" and r["event"] == "recovered"]
    assert len(events) == 1 and events[0]["bytes"] == len(data) - 20 - events[0]["offset"]


def test_a_valid_last_record_after_a_lost_one_is_not_a_torn_tail(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write, trials=3)
    path = run_dir / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:-2] + lines[-1:]))  # the last trial record lost, the end kept
    result = invoke("run", recipe, "--output", run_dir, "--resume")
    assert result.exit_code == 2 and f"seq {len(lines) - 1} where {len(lines) - 2} was expected" in result.stderr
    assert path.read_bytes() == b"".join(lines[:-2] + lines[-1:])
    assert invoke("repair", run_dir).exit_code == 0
    records = read_log(path).records
    assert records[-3]["event"] == "damaged" and records[-2]["type"] == "end" and records[-1]["lost_seqs"] == [len(lines) - 2]
