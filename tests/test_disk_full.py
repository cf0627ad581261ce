"""A disk that fills up while a run writes its log: the kernel takes part of a
record and returns ENOSPC. The log is cut back to its last whole record, nothing is left in a
buffer to be written later, no record follows with the same seq, the CLI says what happened
and how to go on, and once there is space again the resume continues a clean log."""

import errno
import gc
import io
import os
import random
import signal

import pytest
from conftest import BASIC
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import LogWriteFailed
from gaitctl.core.recipe import load_recipe
from gaitctl.runs import log as runlog
from gaitctl.runs.log import LOG_NAME, RunLog, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.state import RunState

_open = open


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


class Disk:
    """The disk under every binary file gaitctl.runs.log writes (the log, quarantine copies),
    at the level of the kernel's write(2): `fill_after(n, share)` lets n more writes through,
    then takes the first `share` of the next one's bytes and returns that short count, and
    refuses the writes after it with ENOSPC until `free()`, or until it has refused
    `refusals` of them (space freed by someone else). With `fsync` the filling write goes
    through whole and the fsyncs report ENOSPC instead."""

    def __init__(self, monkeypatch):
        self.left = None  # writes that still get through; None: space enough
        self.share = 0.0
        self.fsync = False
        self.signal = False
        self.full = False
        self.refusals = None
        self.failed = 0  # writes and fsyncs refused
        self.written = 0  # writes that got through

        def fake_open(file, mode="r", buffering=-1, **kwargs):
            if "b" not in mode or not set(mode) & set("wa"):
                return _open(file, mode, buffering, **kwargs)
            raw = _Raw(_open(file, mode, buffering=0, **kwargs), self)
            return raw if buffering == 0 else io.BufferedWriter(raw)  # as open() builds a buffered file

        def fake_fsync(fd):
            if self.full and self.fsync:
                self.refuse()
            os.fstat(fd)  # the kernel's EBADF for a closed fd, without a flush this simulated disk has no use for

        monkeypatch.setattr(runlog, "open", fake_open, raising=False)
        monkeypatch.setattr(os, "fsync", fake_fsync)

    def fill_after(self, writes, share=0.0, *, refusals=None, fsync=False, signal=False):
        self.left, self.share, self.fsync, self.signal, self.full = writes, share, fsync, signal, False
        self.refusals = refusals

    def free(self):
        self.left, self.full = None, False

    def refuse(self):
        self.failed += 1
        if self.refusals is not None:
            self.refusals -= 1
            if self.refusals <= 0:
                self.free()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def write(self, fh, data):
        if self.full:
            self.refuse()
        if self.left is None or self.left > 0:
            if self.left is not None:
                self.left -= 1
            self.written += 1
            return fh.write(data)
        self.full = True
        if self.signal:  # a SIGTERM arrives while the record is being written
            os.kill(os.getpid(), signal.SIGTERM)
        if self.fsync:
            return fh.write(data)
        taken = int(self.share * len(data))
        if taken == 0:
            self.refuse()
        self.written += 1
        return fh.write(bytes(data[:taken]))  # a short write: the caller must try the rest again


class _Raw(io.RawIOBase):
    def __init__(self, fh, disk):
        self._fh, self._disk = fh, disk

    def writable(self):
        return True

    def fileno(self):
        return self._fh.fileno()

    def write(self, data):
        return self._disk.write(self._fh, data)

    def close(self):
        if not self.closed:
            self._fh.close()
        super().close()


@pytest.fixture
def disk(monkeypatch):
    # The tests' gc.collect() need scan only what the test makes: the objects from before it hold
    # none of its files, and in a full suite's heap one collection of everything takes a second.
    gc.freeze()
    yield Disk(monkeypatch)
    gc.unfreeze()


@pytest.fixture
def appended(monkeypatch):
    """(record, durable) for every record a RunLog.append returned, that is wrote."""
    returned = []
    original = RunLog.append

    def spy(self, type, *, durable=True, **fields):
        record = original(self, type, durable=durable, **fields)
        returned.append((record, durable))
        return record

    monkeypatch.setattr(RunLog, "append", spy)
    return returned


def outcome(records):
    return [(r["trial"], r["params"], r["score"]) for r in records if r["type"] == "trial" and r["status"] == "completed"]


def test_a_disk_filling_at_any_byte_of_any_record_loses_nothing_and_the_resume_reads_clean(tmp_path, write, disk,
                                                                                           appended):
    experiment = load_recipe(write(BASIC.replace("trials: 12", "trials: 400")))
    reference = outcome(read_log(run(experiment, tmp_path / "reference").run_dir / LOG_NAME).records)
    run_dir = tmp_path / "run"
    path = run_dir / LOG_NAME
    chooser = random.Random(3101)
    kept = []  # the log's records after the last failure: each later log starts with them
    for k in range(50):
        appended.clear()
        fsync = chooser.random() < 0.2
        refusals = chooser.choice([None, 1, 2])  # None: full until freed below; else freed by itself
        disk.fill_after(chooser.randint(0, 12), chooser.random(), refusals=refusals, fsync=fsync)
        refused = disk.failed
        with pytest.raises(LogWriteFailed) as failed:
            run(experiment, run_dir, resume=True)
        assert str(path) in str(failed.value) and disk.failed > refused
        written = disk.written
        del failed
        gc.collect()  # no file object is left to flush anything later...
        disk.free()
        gc.collect()  # ...even once there is space again
        assert disk.written == written, f"round {k}: bytes were written after the refusal"
        contents = read_log(path)
        assert contents.damage is None, f"round {k}: {contents.problem}"
        records = contents.records
        assert [r["seq"] for r in records] == list(range(len(records))), f"round {k}"
        assert records[:len(kept)] == kept, f"round {k}: an acknowledged record changed or went"
        new = records[len(kept):]
        returned = [record for record, _ in appended]
        acknowledged = max((i + 1 for i, (_, durable) in enumerate(appended) if durable), default=0)
        assert new == returned[:len(new)] and len(new) >= acknowledged, f"round {k}"
        if not fsync:  # a refused write takes out only the record it was writing
            assert new == returned, f"round {k}"
        kept = records
    gc.unfreeze()  # and one collection of everything, the test's objects among the suite's
    gc.collect()
    assert disk.written == written, "bytes were written after the refusals"
    assert RunState.from_records(kept).last_end is None  # the budget was not reached in the 50 rounds
    resumed = invoke("resume", run_dir, "-q")
    assert resumed.exit_code == 0, resumed.output
    contents = read_log(path)
    assert contents.damage is None and contents.records[:len(kept)] == kept
    records = contents.records
    assert [r["seq"] for r in records] == list(range(len(records)))
    assert not any(r.get("event") == "recovered" for r in records) and not (run_dir / "quarantine").exists()
    assert outcome(records) == reference  # every trial once, as the uninterrupted run measured it
    assert records[-1]["type"] == "end" and records[-1]["status"] == "completed" and records[-1]["finished"] == 400


def test_a_log_that_refused_a_write_takes_no_more_records_and_leaves_nothing_to_write_later(tmp_path, disk):
    log = RunLog.open(tmp_path)
    try:
        log.append("header", recipe={"name": "x"}, recipe_hash="0" * 64)
        log.append("trial_start", durable=False, trial=0, attempt=0, params={"x": 0.5})
        before = (tmp_path / LOG_NAME).read_bytes()
        disk.fill_after(0, 0.6)
        with pytest.raises(LogWriteFailed, match="the disk is full"):
            log.append("trial", trial=0, score=1.0, params={"x": 0.5})
        assert (tmp_path / LOG_NAME).read_bytes() == before
        disk.free()
        with pytest.raises(LogWriteFailed):  # refused even with space again: the seq is not given twice
            log.append("end", status="failed")
        assert len(log.records) == 2
    finally:
        log.close()
    gc.collect()
    assert (tmp_path / LOG_NAME).read_bytes() == before
    assert read_log(tmp_path / LOG_NAME).damage is None


def test_a_refused_fsync_cuts_the_log_back_to_its_last_fsynced_record(tmp_path, disk):
    log = RunLog.open(tmp_path)
    log.append("header", recipe={"name": "x"}, recipe_hash="0" * 64)
    synced = (tmp_path / LOG_NAME).read_bytes()
    disk.fill_after(0, fsync=True)  # the writes get through; the fsyncs then report ENOSPC
    log.append("trial_start", durable=False, trial=0, attempt=0, params={"x": 0.5})
    with pytest.raises(LogWriteFailed, match="the disk is full"):
        log.close()
    disk.free()
    assert (tmp_path / LOG_NAME).read_bytes() == synced
    RunLog.open(tmp_path).close()  # the lock was released


@pytest.mark.parametrize("writes", [3, 4])  # trial 1's trial_start, or its trial record, is refused
def test_after_a_refused_write_the_runner_appends_nothing_more_and_the_rig_is_left_safe(tmp_path, write, disk,
                                                                                       monkeypatch, writes):
    probe = tmp_path / "probe.txt"
    monkeypatch.setenv("GAITCTL_TEST_PROBE", str(probe))
    attempted = []
    original = RunLog.append
    monkeypatch.setattr(RunLog, "append", lambda self, type, **fields: (attempted.append(type),
                                                                         original(self, type, **fields))[1])
    experiment = load_recipe(write(BASIC.replace("helpers:bump", "helpers:SafeStateProbe")))
    disk.fill_after(writes, 0.5)
    with pytest.raises(LogWriteFailed):
        run(experiment, tmp_path / "run")
    assert attempted == ["header", "trial_start", "trial", "trial_start", "trial"][:writes + 1]  # no end record
    assert probe.read_text().split() == {3: ["execute", "safe_state", "safe_state", "close"],  # the attempt's, the rig's
                                         4: ["execute", "execute", "safe_state", "close"]}[writes]


def test_a_full_disk_is_said_on_one_screen_with_the_resume_command_and_exit_1(tmp_path, write, disk):
    recipe = write(BASIC)
    run_dir = tmp_path / "run"
    disk.fill_after(9, 0.5)
    result = invoke("run", recipe, "--output", run_dir)
    assert result.exit_code == 1, result.output
    said = result.stderr
    assert f"could not write to {run_dir}/{LOG_NAME}: the disk is full (No space left on device)" in said
    assert "every acknowledged trial is kept and nothing was lost" in said and "run again" in said
    assert f"resume with:  gaitctl resume {run_dir}" in said
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert len(said.splitlines()) <= 6
    disk.free()
    resumed = invoke("resume", run_dir, "-q")
    assert resumed.exit_code == 0, resumed.output
    contents = read_log(run_dir / LOG_NAME)
    assert contents.damage is None and not (run_dir / "quarantine").exists()
    assert sorted(t for t, _, _ in outcome(contents.records)) == list(range(12))


def test_a_full_disk_before_the_header_is_written_says_to_start_the_run_again(tmp_path, write, disk):
    recipe = write(BASIC)
    run_dir = tmp_path / "run"
    disk.fill_after(0, 0.3)
    result = invoke("run", recipe, "--output", run_dir)
    assert result.exit_code == 1 and "nothing was run, so nothing was lost" in result.stderr
    assert f"gaitctl run {recipe} --output {run_dir}" in result.stderr and "Traceback" not in result.output
    assert (run_dir / LOG_NAME).read_bytes() == b""
    disk.free()
    assert invoke("run", recipe, "--output", run_dir, "-q").exit_code == 0


def test_a_sigterm_held_during_the_refused_write_ends_the_run_on_the_log_failure_without_an_end(tmp_path, write,
                                                                                               disk):
    experiment = load_recipe(write(BASIC))
    run_dir = tmp_path / "run"
    disk.fill_after(6, 0.4, signal=True)
    previous = signal.signal(signal.SIGTERM, lambda *_: None)  # the runner installs its own while it runs
    try:
        with pytest.raises(LogWriteFailed):
            run(experiment, run_dir)
    finally:
        signal.signal(signal.SIGTERM, previous)
    disk.free()
    contents = read_log(run_dir / LOG_NAME)
    assert contents.damage is None and not any(r["type"] == "end" for r in contents.records)
    result = run(experiment, run_dir, resume=True)
    assert result.status == "completed"
    assert read_log(run_dir / LOG_NAME).damage is None


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_a_torn_tail_on_a_full_disk_is_not_cut_and_leaves_no_empty_quarantine_file(tmp_path, write, disk, share):
    recipe = write(BASIC.replace("trials: 12", "trials: 5"))
    run_dir = tmp_path / "run"
    assert invoke("run", recipe, "--output", run_dir, "-q").exit_code == 0
    path = run_dir / LOG_NAME
    path.write_bytes(path.read_bytes()[:-20])  # the end record, torn by a crash
    torn = path.read_bytes()
    disk.fill_after(0, share)  # the quarantine copy gets none or half of its bytes
    result = invoke("resume", run_dir)
    assert result.exit_code == 1, result.output
    said = result.stderr
    assert f"{path} ends in a torn tail" in said and "the copy could not be written: the disk is full" in said
    assert "Nothing was cut, written or run" in said and f"gaitctl resume {run_dir}" in said
    assert "Traceback" not in result.output and len(said.splitlines()) <= 6
    assert path.read_bytes() == torn
    quarantine = run_dir / "quarantine"
    assert not quarantine.exists() or list(quarantine.iterdir()) == []
    disk.free()
    resumed = invoke("resume", run_dir, "-q")
    assert resumed.exit_code == 0 and "warning: recovered" in resumed.stderr, resumed.output
    (saved,) = quarantine.iterdir()
    (recovered,) = [r for r in read_log(path).records if r.get("event") == "recovered"]
    assert saved.read_bytes() == torn[recovered["offset"]:] and recovered["quarantine"] == f"quarantine/{saved.name}"


def test_a_repair_on_a_full_disk_changes_nothing_and_says_so(tmp_path, write, disk):
    recipe = write(BASIC.replace("trials: 12", "trials: 4"))
    run_dir = tmp_path / "run"
    assert invoke("run", recipe, "--output", run_dir, "-q").exit_code == 0
    path = run_dir / LOG_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:2] + [b"\x00garbage\n"] + lines[2:]))
    damaged = path.read_bytes()
    disk.fill_after(0, 0.5)
    result = invoke("repair", run_dir)
    assert result.exit_code == 1 and f"could not repair {path}: the disk is full" in result.stderr
    assert "The log was not changed" in result.stderr and f"gaitctl repair {run_dir}" in result.stderr
    assert "Traceback" not in result.output and path.read_bytes() == damaged
    assert not (run_dir / "quarantine").exists() and not path.with_name(path.name + ".tmp").exists()
    disk.free()
    assert invoke("repair", run_dir).exit_code == 0 and read_log(path).damage is None


def test_an_artifact_that_cannot_be_stored_records_no_trial_leaves_no_partial_file_and_resumes(tmp_path, write,
                                                                                              monkeypatch):
    recipe = write(BASIC.replace("helpers:bump", "helpers:recorder"))
    run_dir = tmp_path / "run"
    stored = []
    real_fsync = os.fsync

    def full_after_three(fd):  # the disk fills while the fourth recording is being stored
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".tmp"):
            stored.append(fd)
            if len(stored) > 3:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_after_three)
    result = invoke("run", recipe, "--output", run_dir)
    assert result.exit_code == 1, result.output
    assert f"could not store 'pressure' in {run_dir}/artifacts: the disk is full" in result.stderr
    assert "nothing acknowledged was lost" in result.stderr and f"gaitctl resume {run_dir}" in result.stderr
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert not list((run_dir / "artifacts").glob("*.tmp"))
    assert sorted(t for t, _, _ in outcome(read_log(run_dir / LOG_NAME).records)) == [0, 1, 2]
    monkeypatch.setattr(os, "fsync", real_fsync)
    resumed = invoke("resume", run_dir, "-q")
    assert resumed.exit_code == 0, resumed.output
    contents = read_log(run_dir / LOG_NAME)
    assert contents.damage is None
    assert sorted(t for t, _, _ in outcome(contents.records)) == list(range(12))


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB tmpfs of its own: a real file system that fills up."""
    import subprocess

    import helpers

    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True, text=True)
    if made.returncode != 0:
        helpers.unavailable(f"cannot mount a tmpfs here ({made.stderr.strip()})")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)


def test_a_real_disk_filling_at_random_points_of_50_appends_loses_nothing_and_resumes_without_repair(
        small_disk, write):
    recipe = write(BASIC.replace("trials: 12", "trials: 50"))
    rng = random.Random(31)
    full_size, filled = None, 0
    for attempt in range(6):
        run_dir = small_disk / f"run-{attempt}"
        ballast = small_disk / "ballast"
        if full_size is not None:  # leave room for a random share of a whole run's log
            free = os.statvfs(small_disk).f_bavail * os.statvfs(small_disk).f_frsize
            ballast.write_bytes(b"\0" * max(0, free - rng.randint(4096, full_size)))
        first = invoke("run", recipe, "--output", run_dir, "-q")
        ballast.unlink(missing_ok=True)  # space comes back
        if full_size is None:  # the first run measures how much a whole run writes
            assert first.exit_code == 0, first.output
            full_size = sum(p.stat().st_size for p in run_dir.rglob("*") if p.is_file())
            continue
        assert first.exit_code in (0, 1), first.output
        assert "Traceback" not in first.output and "internal error" not in first.output
        if first.exit_code == 1:
            assert "the disk is full" in first.stderr
            filled += 1
        resumed = invoke("resume", run_dir, "-q") if (run_dir / LOG_NAME).exists() and read_log(
            run_dir / LOG_NAME).records else invoke("run", recipe, "--output", run_dir, "-q")
        assert resumed.exit_code == 0, resumed.output
        contents = read_log(run_dir / LOG_NAME)
        assert contents.damage is None and not (run_dir / "quarantine").exists()
        seqs = [r["seq"] for r in contents.records]
        assert seqs == list(range(len(seqs)))
        assert sorted(t for t, _, _ in outcome(contents.records)) == list(range(50))
    assert filled >= 3  # most runs met a full disk part of the way
