"""Damage in a run's log: only a torn tail is cut by itself; anything else is refused until
`gaitctl repair` keeps every valid record, and every recovery is said on the console."""

import json

import pytest
from conftest import BASIC
from typer.testing import CliRunner

import gaitctl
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
    for command in (["run", recipe, "--output", run_dir, "--resume"], ["resume", run_dir], ["report", run_dir],
                    ["repair", run_dir]):
        result = invoke(*command)
        assert result.exit_code == 2 and "Traceback" not in result.output and len(result.stderr.splitlines()) <= 6
        assert "damaged at record 0 (byte 0, the header)" in result.stderr or command[0] == "repair"
        # advice that can be followed: never the repair that refuses a header
        assert "gaitctl repair" not in result.stderr.replace("`gaitctl repair` cannot mend it", "")
        assert "from a backup of the run" in result.stderr and "quarantine" not in result.stderr  # it has none
        assert "start a new run in another directory" in result.stderr
    assert "the header (record 0, byte 0) is damaged" in result.stderr
    assert (run_dir / LOG_NAME).read_bytes() == before and not (run_dir / "quarantine").exists()
    (run_dir / "quarantine").mkdir()  # what an earlier repair left: a copy that may hold the header
    (run_dir / "quarantine" / "log.jsonl.1").write_bytes(before)
    assert f"from a copy in {run_dir}/quarantine/ whose header is intact" in invoke("resume", run_dir).stderr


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


def _lines_of(run_dir):
    return (run_dir / LOG_NAME).read_bytes().splitlines(keepends=True)


def _reencoded(record):
    from gaitctl.runs.log import encode_record

    return encode_record({k: v for k, v in record.items() if k != "crc"})


def _trial_lines(records, trial):
    """The line indices of a trial's trial_start and trial records."""
    return [r["seq"] for r in records if r["type"] in ("trial_start", "trial") and r["trial"] == trial]


def swap(lines, records):  # a trial's record moved after the next trial's start
    _, end = _trial_lines(records, 5)
    return lines[:end] + [lines[end + 1], lines[end]] + lines[end + 2:]


def duplicate(lines, records):
    _, end = _trial_lines(records, 5)
    return lines[:end + 1] + [lines[end]] + lines[end + 1:]


def delete_pair(lines, records):
    start, end = _trial_lines(records, 5)
    return lines[:start] + lines[end + 1:]


def seq_gap(lines, records):  # every record from trial 5's start on numbered one higher
    start, _ = _trial_lines(records, 5)
    return lines[:start] + [_reencoded({**r, "seq": r["seq"] + 1}) for r in records[start:]]


def renumber_trial(lines, records):
    _, end = _trial_lines(records, 5)
    return lines[:end] + [_reencoded({**records[end], "trial": 99})] + lines[end + 1:]


def edit_params(lines, records):
    _, end = _trial_lines(records, 5)
    return lines[:end] + [_reencoded({**records[end], "params": {"x": 0.6, "y": 0.6}})] + lines[end + 1:]


def renumber_pair(lines, records):  # trial 5's start and record both claim trial 99
    start, end = _trial_lines(records, 5)
    return (lines[:start] + [_reencoded({**records[start], "trial": 99}), _reencoded({**records[end], "trial": 99})]
            + lines[end + 1:])


def newer_format(lines, records):
    # a newer format may reshape its header too: it is refused as newer, never called damaged
    header = {k: v for k, v in records[0].items() if k != "recipe_hash"}
    return [_reencoded({**header, "format": 2, "wire_schema": "v2"})] + lines[1:]


# edit, what the repair says, what the report's repair line says, whether trial 5 runs again
HAND_EDITS = {
    "swap": (swap, "records out of order put back in their place", "1 record put back in order", False),
    "duplicate": (duplicate, "a copy of seq", "1 line taken out", False),
    "delete_pair": (delete_pair, "records lost", "2 records lost", True),
    "seq_gap": (seq_gap, "records lost", "1 record lost", False),
    "renumber_trial": (renumber_trial, "which was never started", "1 record lost", True),
    "edit_params": (edit_params, "record has other params than its trial_start", "1 record lost", True),
    "renumber_pair": (renumber_pair, "a trial_start record of trial 99, where the next trial is 5", "2 records lost",
                      True),
}


@pytest.mark.parametrize("case", [*HAND_EDITS, "newer_format"])
def test_every_hand_edit_is_refused_or_repaired_and_only_trials_whose_records_are_gone_run_again(
        tmp_path, write, monkeypatch, case):
    executions = tmp_path / "executions.jsonl"
    monkeypatch.setenv("GAITCTL_TEST_EXECUTIONS", str(executions))
    recipe = write(BASIC.replace("helpers:bump", "helpers:notes_params").replace("trials: 12", "trials: 10"))
    run_dir = tmp_path / "run"
    assert invoke("run", recipe, "--output", run_dir, "-q").exit_code == 0
    executions.unlink()
    lines, records = _lines_of(run_dir), read_log(run_dir / LOG_NAME).records
    edit = newer_format if case == "newer_format" else HAND_EDITS[case][0]
    edited = edit(lines, records)
    (run_dir / LOG_NAME).write_bytes(b"".join(edited))
    at = sum(len(line) for line in edited[:next(i for i, (a, b) in enumerate(zip(edited, lines)) if a != b)])

    refused = invoke("resume", run_dir)
    assert refused.exit_code == 2 and "Traceback" not in refused.output and len(refused.stderr.splitlines()) <= 6
    assert f"{run_dir}/{LOG_NAME}" in refused.stderr
    if case == "newer_format":
        for command in (["repair", run_dir], ["report", run_dir], ["run", recipe, "--output", run_dir, "--resume"]):
            result = invoke(*command)
            assert result.exit_code == 2, (command, result.output)
            assert "log format 2, made by a newer gaitctl (this one reads format 1): upgrade" in result.stderr
        assert (run_dir / LOG_NAME).read_bytes() == b"".join(edited) and not executions.exists()
        return
    _, said, noted, reruns = HAND_EDITS[case]
    assert f"(byte {at}," in refused.stderr, refused.stderr
    repaired = invoke("repair", run_dir)
    assert repaired.exit_code == 0 and said in repaired.stdout, repaired.output
    before = invoke("report", run_dir)
    waiting = "trials lost and not yet run again (resume runs them): 5" in before.stderr
    assert before.exit_code == 0 and waiting == (case in ("delete_pair", "renumber_pair")), before.stderr
    assert invoke("resume", run_dir, "-q").exit_code == 0
    ran = [json.loads(line) for line in executions.read_text().splitlines()] if executions.exists() else []
    final = {r["trial"]: r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"}
    assert sorted(final) == list(range(10)) and all(r["status"] == "completed" for r in final.values())
    assert ran == ([final[5]["params"]] if reruns else [])
    if case in ("renumber_trial", "edit_params"):  # the trial whose record was edited, measured again as it began
        assert ran == [records[_trial_lines(records, 5)[0]]["params"]]
    report = invoke("report", run_dir, "--format", "json")
    assert report.exit_code == 0 and f"note: {run_dir}: log.jsonl was repaired (1 repair): " in report.stderr
    assert noted in report.stderr and ("trials run again since: 5" in report.stderr) == reruns
    assert "not yet run again" not in report.stderr
    summary = json.loads(report.stdout)["runs"][0]
    assert summary["status"] == "completed" and summary["trials"] == 10 and noted in summary["repaired"]
    assert summary["repaired"] in repr(gaitctl.load_run(run_dir))


def test_repair_refuses_a_seq_that_would_leave_more_records_lost_than_kept(tmp_path, write):
    _, run_dir = completed_run(tmp_path, write, trials=3)
    lines, records = _lines_of(run_dir), read_log(run_dir / LOG_NAME).records
    edited = [*lines[:-1], _reencoded({**records[-1], "seq": 10**6})]
    (run_dir / LOG_NAME).write_bytes(b"".join(edited))
    result = invoke("repair", run_dir)
    offset = sum(map(len, lines[:-1]))
    assert result.exit_code == 2 and f"the record at byte {offset} has seq 1000000" in result.stderr
    assert (run_dir / LOG_NAME).read_bytes() == b"".join(edited) and not (run_dir / "quarantine").exists()


def edit_record(run_dir, seq, change):
    """Edit record `seq` by hand and write its CRC anew, as a careful edit would: the line is valid."""
    from gaitctl.runs.log import decode_record, encode_record

    path = run_dir / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    record = decode_record(lines[seq].rstrip(b"\n"))
    record.pop("crc", None)
    change(record)
    lines[seq] = encode_record(record)
    path.write_bytes(b"".join(lines))


@pytest.mark.parametrize("change, said", [
    (lambda r: r.pop("score"), "a completed trial record whose score is None, not a number"),
    (lambda r: r.update(score="high"), "a completed trial record whose score is 'high', not a number"),
    (lambda r: r.update(status="weird"), "a trial record whose status is 'weird'"),
    (lambda r: r.update(type="bogus"), "a record of unknown type 'bogus'"),
    (lambda r: r.update(params=[1, 2]), "a trial record whose params is [1, 2], not a dict"),
])
def test_a_record_whose_crc_holds_but_whose_fields_do_not_is_damage_not_an_internal_error(tmp_path, write, change,
                                                                                          said):
    recipe, run_dir = completed_run(tmp_path, write, trials=8)
    seq = trial_seq(run_dir, 3)
    edit_record(run_dir, seq, change)
    before = (run_dir / LOG_NAME).read_bytes()
    resumed = invoke("resume", run_dir)
    assert resumed.exit_code == 2 and said in resumed.stderr and f"damaged at record {seq}" in resumed.stderr
    reported = invoke("report", run_dir)
    assert reported.exit_code == 0 and said in reported.stderr and "only the records before it" in reported.stderr
    assert (run_dir / LOG_NAME).read_bytes() == before  # neither changed the log
    repaired = invoke("repair", run_dir)
    assert repaired.exit_code == 0 and said in repaired.output, repaired.output
    assert invoke("resume", run_dir).exit_code == 0  # the lost trial run again
    trials = [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]
    assert sorted({r["trial"] for r in trials}) == list(range(8))


def test_a_header_without_its_recipe_is_a_damaged_header(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write, trials=4)
    edit_record(run_dir, 0, lambda r: r.pop("recipe"))
    for command in (["report", run_dir], ["resume", run_dir], ["repair", run_dir]):
        result = invoke(*command)
        assert result.exit_code == 2 and "a header record without its field 'recipe'" in result.stderr, result.output


def test_a_torn_tail_after_a_complete_run_is_said_on_resume_and_left_as_it_is(tmp_path, write):
    recipe, run_dir = completed_run(tmp_path, write, trials=3)
    with open(run_dir / LOG_NAME, "ab") as log:
        log.write(b"\xff\xfe\x00garbage")
    before = (run_dir / LOG_NAME).read_bytes()
    result = invoke("resume", run_dir)
    assert result.exit_code == 0 and "already complete" in result.output
    assert "torn at record" in result.stderr and f"gaitctl repair {run_dir}` cuts it" in result.stderr
    assert (run_dir / LOG_NAME).read_bytes() == before
