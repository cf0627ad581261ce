import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gaitctl.core.errors import BusyError, RunStateError
from gaitctl.runs.log import LOG_NAME, RunLog, decode_record, encode_record, load_artifact, read_log, store_artifact


def write_log(run_dir, n):
    log = RunLog.open(run_dir)
    log.append("header", recipe={"name": "x"}, recipe_hash="0" * 64)
    for i in range(n):
        log.append("trial", trial=i, attempt=0, status="completed", score=i * 0.5, params={"x": i / 10})
    log.close()
    return (run_dir / LOG_NAME).read_bytes()


def boundaries(data):
    return [0] + [i + 1 for i, b in enumerate(data) if b == ord("\n")]


def test_records_are_strict_json_with_crc_and_sequence(tmp_path):
    data = write_log(tmp_path, 3)
    lines = data.splitlines()
    assert len(lines) == 4
    for seq, line in enumerate(lines):
        raw = json.loads(line)
        assert raw["seq"] == seq and isinstance(raw["crc"], int)
        assert decode_record(line)["seq"] == seq


def test_nan_is_never_written():
    with pytest.raises(ValueError):
        encode_record({"seq": 0, "score": float("nan")})


@pytest.mark.parametrize("damage", ["torn", "missing", "garbage", "flipped"])
def test_recovery_yields_the_exact_prefix_at_every_record_boundary(tmp_path, damage):
    reference = write_log(tmp_path / "reference", 6)
    cuts = boundaries(reference)
    expected_all = read_log(tmp_path / "reference" / LOG_NAME).records
    for k, cut in enumerate(cuts[:-1]):
        next_end = cuts[k + 1]
        if damage == "torn":
            data = reference[: cut + (next_end - cut) // 2]
        elif damage == "missing":
            data = reference[:cut]
        elif damage == "garbage":
            data = reference[:cut] + os.urandom(37) + b"\n" + os.urandom(11)
        else:  # one bit flipped inside the next record, which then fails its CRC
            flipped = bytearray(reference[:next_end])
            flipped[cut + 5] ^= 0x01
            data = bytes(flipped)
        run_dir = tmp_path / f"{damage}-{k}"
        run_dir.mkdir()
        (run_dir / LOG_NAME).write_bytes(data)
        log = RunLog.open(run_dir)
        try:
            assert log.records == expected_all[:k]
            assert (run_dir / LOG_NAME).read_bytes() == reference[:cut]
            tail = data[cut:]
            if tail:
                assert log.recovered["bytes"] == len(tail)
                assert (run_dir / log.recovered["quarantine"]).read_bytes() == tail
            else:
                assert log.recovered is None
            log.append("event", event="after-recovery")
        finally:
            log.close()
        again = read_log(run_dir / LOG_NAME)
        assert again.problem is None and len(again.records) == k + 1


def test_out_of_sequence_record_ends_the_good_prefix(tmp_path):
    data = write_log(tmp_path, 3)
    lines = data.splitlines(keepends=True)
    contents_path = tmp_path / "dup"
    contents_path.mkdir()
    (contents_path / LOG_NAME).write_bytes(lines[0] + lines[1] + lines[1] + lines[2])
    contents = read_log(contents_path / LOG_NAME)
    assert len(contents.records) == 2 and "seq 1 where 2 was expected" in contents.problem
    assert not contents.damage.torn and (contents.damage.valid_after, contents.damage.next_seq) == (2, 1)


def test_second_writer_on_the_same_directory_is_refused_at_once(tmp_path):
    log = RunLog.open(tmp_path)
    try:
        code = "from gaitctl.runs.log import RunLog; import sys; RunLog.open(sys.argv[1])"
        result = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True,
                                timeout=30)
        assert result.returncode != 0 and "BusyError" in result.stderr and str(os.getpid()) in result.stderr
        with pytest.raises(BusyError, match="in use by another gaitctl process"):
            RunLog.open(tmp_path)
    finally:
        log.close()
    RunLog.open(tmp_path).close()  # released


def test_artifacts_are_content_addressed_and_checked(tmp_path):
    array = np.linspace(0, 1, 50)
    ref = store_artifact(tmp_path, "trace", array)
    assert ref["shape"] == [50] and ref["name"] == "trace"
    assert np.array_equal(load_artifact(tmp_path, ref), array)
    path = tmp_path / "artifacts" / f"{ref['sha256']}.npy"
    path.write_bytes(path.read_bytes()[:-8] + b"\x00" * 8)
    with pytest.raises(RunStateError, match="does not match its checksum"):
        load_artifact(tmp_path, ref)
    path.unlink()
    with pytest.raises(RunStateError, match="missing"):
        load_artifact(tmp_path, ref)


def test_a_busy_run_is_refused_before_its_log_is_read(tmp_path, write, monkeypatch):
    from conftest import BASIC
    from typer.testing import CliRunner

    import gaitctl.runs.log as runlog
    from gaitctl.apps.cli import app
    from gaitctl.runs.log import RunLock

    recipe, run_dir = write(BASIC.replace("trials: 12", "trials: 3")), tmp_path / "run"
    assert CliRunner().invoke(app, ["run", str(recipe), "--output", str(run_dir), "-q"]).exit_code == 0
    path = run_dir / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)[:-1]  # no end record: unfinished, so resumable
    filler = (encode_record({"seq": seq, "t": 0.0, "type": "event", "event": "note"})
              for seq in range(len(lines), 200_000))
    path.write_bytes(b"".join([*lines, *filler]))

    def parsed(*args):
        raise AssertionError("the log was read before the lock was tried")

    monkeypatch.setattr(runlog, "split_lines", parsed)
    held = RunLock(run_dir)
    try:
        for command in (["resume", run_dir], ["run", recipe, "--output", run_dir, "--resume"]):
            result = CliRunner().invoke(app, [str(c) for c in command])
            assert result.exit_code == 75, result.output
            assert f"{run_dir} is in use by another gaitctl process (pid {os.getpid()})" in result.stderr
    finally:
        held.release()
