"""The run log: an append-only JSONL file that is the single source of truth of a run.

Each line is one strict-JSON record with a sequence number `seq`, a wall-clock time `t` and
a CRC32 of the rest of the record. A record is acknowledged once written, flushed and
fsynced. Reading stops at the first line that is torn, unparsable, fails its CRC, breaks
the sequence or closes an attempt that was not started: everything before it is the exact
prefix of acknowledged records. A log whose header names a newer format is not read at all.
Opening a log for writing cuts a torn tail (no valid record after the bad bytes: a write the
process did not finish) off, after copying it to quarantine/, under the run lock. Damage
with valid records after it is refused: only `gaitctl repair` (repair.py) changes such a log.

Records are written unbuffered. When the OS refuses part of a record (a full disk: the kernel
takes some bytes, then ENOSPC), the log is cut back to its size before that record (when an
fsync is refused, to its last fsynced record) and the RunLog refuses every later append
(LogWriteFailed): no half line stays behind, nothing waits in a buffer to be written later,
and no record can follow with the same seq.
"""

from __future__ import annotations

import copy
import errno
import fcntl
import gzip
import hashlib
import io
import json
import math
import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gaitctl.core.errors import (
    BusyError,
    DamagedLog,
    LogWriteFailed,
    NewerFormat,
    RunStateError,
    StorageError,
    first_step,
    os_error_words,
)
from gaitctl.core.trial import TrialStatus

from .lockwait import acquire, holder_of
from .provenance import FORMAT

LOG_NAME = "log.jsonl"
LOCK_NAME = ".lock"
ARTIFACTS = "artifacts"
QUARANTINE = "quarantine"
COMPRESS_FROM = 64 * 1024  # bytes of .npy from which an artifact is stored compressed
_CRC_KEY = b',"crc":'


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not strict JSON")


def encode_record(record: dict[str, Any]) -> bytes:
    """One log line: compact strict JSON of `record` (key order kept, so dimensions stay in
    recipe order) with the CRC32 of those bytes appended as "crc"."""
    body = json.dumps(record, separators=(",", ":"), allow_nan=False, default=_jsonable)
    return f'{body[:-1]},"crc":{zlib.crc32(body.encode())}}}\n'.encode()


def decode_record(line: bytes) -> dict[str, Any]:
    """The record on one line (without its trailing newline); ValueError if it is damaged.

    The CRC covers the exact bytes written, so it is checked before any JSON is parsed.
    """
    cut = line.rfind(_CRC_KEY)
    if cut < 0 or not line.endswith(b"}"):
        raise ValueError("not a record")
    body = line[:cut] + b"}"
    try:
        crc = int(line[cut + len(_CRC_KEY):-1])
    except ValueError:
        raise ValueError("not a record") from None
    if zlib.crc32(body) != crc:
        raise ValueError("CRC mismatch")
    record = json.loads(body, parse_constant=_reject_constant)
    if not isinstance(record, dict):
        raise ValueError("not a record")
    return record


@dataclass(frozen=True)
class Damage:
    """Where a log stops being readable, and whether valid records follow (then it is not a
    torn tail, and cutting it would throw acknowledged records away)."""

    offset: int  # byte at which the good prefix ends
    record: int  # the seq the damaged record should have had
    reason: str
    valid_after: int  # CRC-valid complete lines from the offset on (a record out of sequence is one)
    next_seq: int | None  # the seq of the first of them

    @property
    def torn(self) -> bool:
        return self.valid_after == 0

    def __str__(self) -> str:
        where = f"record {self.record} (byte {self.offset}"
        where += f", after seq {self.record - 1})" if self.record else ", the header)"
        if self.torn:
            return f"torn at {where}: {self.reason}; no valid record follows"
        valid = "1 valid record" if self.valid_after == 1 else f"{self.valid_after} valid records"
        return f"damaged at {where}: {self.reason}; {valid} from there on, the first with seq {self.next_seq}"


@dataclass(frozen=True)
class LogContents:
    records: list[dict[str, Any]]
    good_bytes: int
    tail: bytes
    damage: Damage | None
    sha256: str  # of the bytes read: the records' and the tail's

    @property
    def problem(self) -> str | None:
        return str(self.damage) if self.damage else None


def split_lines(data: bytes) -> list[tuple[int, bytes, bool]]:
    """(byte offset, line without its newline, whether the newline was written) for each line."""
    lines, position = [], 0
    while position < len(data):
        end = data.find(b"\n", position)
        if end < 0:
            lines.append((position, data[position:], False))
            break
        lines.append((position, data[position:end], True))
        position = end + 1
    return lines


def try_decode(line: bytes, complete: bool) -> tuple[dict[str, Any] | None, str]:
    """The record on a line, or None and why not (a line without its newline is torn)."""
    if not complete:
        return None, "the line was never finished"
    try:
        return decode_record(line), ""
    except (ValueError, UnicodeDecodeError) as exc:
        return None, str(exc)


def read_log(path: Path) -> LogContents:
    """Parse a log without modifying it; safe on a log that another process is writing.
    NewerFormat when its header says a newer gaitctl wrote it (nothing after it is read)."""
    data = path.read_bytes() if path.exists() else b""
    records, _, good, damage = parse_records(data, 0, 0, AttemptCheck(), path)
    return LogContents(records, good, data[good:], damage, hashlib.sha256(data).hexdigest())


def parse_records(data: bytes, offset: int, seq: int, attempts: AttemptCheck,
                  path: Path | str) -> tuple[list[dict[str, Any]], list[bytes], int, Damage | None]:
    """The records in `data`, bytes of the log at `path` from byte `offset` on whose first record
    should have `seq`, each checked against the attempts opened before it (`attempts`, carried
    on from the records before `data`): (records, their lines without the newline, bytes they
    take, the damage that stops them or None)."""
    records: list[dict[str, Any]] = []
    kept: list[bytes] = []
    lines = split_lines(data)
    for index, (position, line, complete) in enumerate(lines):
        record, reason = try_decode(line, complete)
        if record is not None and seq + len(records) == 0 and record.get("seq") == 0:
            check_format(record, path)  # a newer format's header is refused as such, before its shape is judged
        if record is not None:
            reason = sequence_problem(record, seq + len(records)) or shape_problem(record) or attempts.problem(record)
            record = None if reason else record
        if record is None:
            after = [r for r, _ in (try_decode(l, c) for _, l, c in lines[index:]) if r is not None]
            damage = Damage(offset + position, seq + len(records), reason, len(after),
                            after[0].get("seq") if after else None)
            return records, kept, position, damage
        if seq + len(records) == 0:
            check_format(record, path)
        attempts.add(record)
        records.append(record)
        kept.append(line)
    return records, kept, len(data), None


FOLLOW_CHUNK = 1 << 20  # bytes parsed at a time: a long log is never all in memory at once


class LogFollower:
    """A log read as it grows: each `read` parses only the bytes appended since the last one,
    from the end of the last whole record read. A log rewritten (another file in its place,
    as a repair leaves it) or cut back (shorter than that, or that record's bytes changed) is
    read whole again."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._reset()

    def _reset(self) -> None:
        self.offset = 0  # byte after the last whole record read
        self.count = 0  # records read: the seq the next must have
        self.sha256 = hashlib.sha256()  # of the bytes read up to offset
        self._last = b""  # the last record's line and newline, which end at offset
        self._attempts = AttemptCheck()  # the attempts the records read so far opened
        self._file: tuple[int, int] | None = None  # (device, inode) of the log read

    def read(self, start: Callable[[], None], add: Callable[[dict[str, Any], bytes], None]) -> Damage | None:
        """Hand each record new since the last read to `add` with its line, in order, after
        calling `start` when the log is read from its beginning again; the damage that stops
        the reading, or None. OSError if the log cannot be read."""
        with open(self.path, "rb") as fh:
            info = os.fstat(fh.fileno())
            if not self._continues(fh, info):
                self._reset()
                self._file = (info.st_dev, info.st_ino)
                start()
            fh.seek(self.offset)
            carry = b""
            while True:
                chunk = fh.read(FOLLOW_CHUNK)
                data = carry + chunk
                cut = data.rfind(b"\n") + 1 if chunk else len(data)  # whole lines, till the end
                records, lines, good, damage = parse_records(data[:cut], self.offset, self.count, self._attempts,
                                                             self.path)
                for record, line in zip(records, lines):
                    add(record, line)
                self._advance(data[:good], lines)
                if damage is not None and chunk:  # what follows it decides what it is: read it all
                    damage = parse_records(data[good:] + fh.read(), self.offset, self.count,
                                           copy.deepcopy(self._attempts), self.path)[3]
                if damage is not None or not chunk:
                    return damage
                carry = data[cut:]

    def _advance(self, data: bytes, lines: list[bytes]) -> None:
        self.sha256.update(data)
        self.offset += len(data)
        self.count += len(lines)
        if lines:
            self._last = lines[-1] + b"\n"

    def _continues(self, fh: Any, info: os.stat_result) -> bool:
        if self._file != (info.st_dev, info.st_ino) or info.st_size < self.offset:
            return False
        fh.seek(self.offset - len(self._last))
        return fh.read(len(self._last)) == self._last


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_index(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


# What each record type must carry for the code that reads it (runs/state, identity, report):
# a record whose CRC holds but whose fields do not (an edit by hand, another tool's line) is
# damage, like a CRC mismatch, never an internal error in whatever reads it next.
_CHECKS: dict[str, Callable[[Any], bool]] = {"dict": lambda v: isinstance(v, dict), "str": lambda v: isinstance(v, str),
                                             "index": _is_index, "list": lambda v: isinstance(v, list)}
_FIELDS = {"header": {"recipe": "dict", "recipe_hash": "str"},
           "trial_start": {"trial": "index", "attempt": "index", "params": "dict"},
           "trial": {"trial": "index", "attempt": "index", "status": "str", "params": "dict"},
           "learnt": {"trial": "index"}, "confirm": {}, "end": {}, "event": {"event": "str"}}
_EVENT_FIELDS = {"force": {"recipe": "dict", "recipe_hash": "str"}, "repaired": {"lost_seqs": "list"}}
_STATUSES = tuple(status.value for status in TrialStatus)


def shape_problem(record: dict[str, Any]) -> str:
    """Why a decoded record cannot be read as its type's record ("" if it can): a field missing
    or of the wrong type, an unknown type or status, a completed trial without a score."""
    kind = record.get("type")
    if kind not in _FIELDS:
        return f"a record of unknown type {kind!r} (the types are {', '.join(_FIELDS)})"
    if not _is_number(record.get("t")):
        return f"its time t is {record.get('t')!r}, not a number"
    fields = {**_FIELDS[kind], **(_EVENT_FIELDS.get(record.get("event"), {}) if kind == "event" else {})}
    for name, check in fields.items():
        if name not in record:
            return f"a {kind} record without its field {name!r}"
        if not _CHECKS[check](record[name]):
            return f"a {kind} record whose {name} is {record[name]!r}, not {'an' if check == 'index' else 'a'} {check}"
    if kind == "trial":
        if record["status"] not in _STATUSES:
            return f"a trial record whose status is {record['status']!r}, not one of {', '.join(_STATUSES)}"
        if record["status"] == "completed" and not _is_number(record.get("score")):
            return f"a completed trial record whose score is {record.get('score')!r}, not a number"
        if not isinstance(record.get("repeats", []), list) or not all(
                isinstance(r, dict) and (r.get("score") is None or _is_number(r.get("score")))
                for r in record.get("repeats", [])):
            return "a trial record whose repeats are not a list of measurements with number scores"
    return ""


def sequence_problem(record: dict[str, Any], expected: int) -> str:
    return "" if record.get("seq") == expected else f"seq {record.get('seq')} where {expected} was expected"


def check_format(header: dict[str, Any], path: Path | str) -> None:
    """Refuse a log a newer gaitctl wrote: its records may mean what this code cannot know.
    A header without `format` predates the field: format 1."""
    found = header.get("format", 1) if header.get("type") == "header" else 1
    if not isinstance(found, int) or isinstance(found, bool) or found > FORMAT:
        raise NewerFormat(path, found, FORMAT)


class AttemptCheck:
    """Each `trial` record closes the attempt its `trial_start` opened: while attempts are open
    it must name one of them (trial and attempt) with the same params. Trials are numbered in
    the order they begin, so no record names one beyond the next. Each record lost (a `damaged`
    event) may have begun a trial or opened an attempt, so each lets one more through."""

    def __init__(self) -> None:
        self.open: dict[tuple[Any, Any], Any] = {}  # (trial, attempt) -> params
        self.next = 0  # the next trial's index
        self.lost = 0  # records lost before this point

    def problem(self, record: dict[str, Any]) -> str:
        """Why `record` contradicts the attempts opened before it ("" if it does not)."""
        kind, trial, attempt = record.get("type"), record.get("trial"), record.get("attempt")
        if kind not in ("trial_start", "trial"):
            return ""
        if kind == "trial" and self.open and (trial, attempt) not in self.open and not self.lost:
            started = ", ".join(f"trial {t} attempt {a}" for t, a in self.open)
            return f"a trial record of trial {trial} attempt {attempt}, which was never started (open: {started})"
        if kind == "trial" and (trial, attempt) in self.open and self.open[(trial, attempt)] != record.get("params"):
            return f"trial {trial} attempt {attempt}'s record has other params than its trial_start"
        if not isinstance(trial, int) or isinstance(trial, bool) or not 0 <= trial <= self.next + self.lost:
            return f"a {kind} record of trial {trial!r}, where the next trial is {self.next}"
        return ""

    def add(self, record: dict[str, Any]) -> None:
        """Note a record that passed `problem`."""
        kind, key = record.get("type"), (record.get("trial"), record.get("attempt"))
        if kind in ("trial_start", "trial"):
            self.next = max(self.next, key[0] + 1)
        if kind == "trial_start":
            self.open[key] = record.get("params")
        elif kind == "trial":
            self.open.pop(key, None)
        elif kind == "event" and record.get("event") == "damaged":
            self.lost += 1


def read_intact(run_dir: Path) -> LogContents:
    """A run's log before it is continued: DamagedLog when the damage is more than a torn tail."""
    contents = read_log(Path(run_dir) / LOG_NAME)
    if contents.damage and not contents.damage.torn:
        raise DamagedLog(run_dir, contents.damage)
    return contents


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class RunLock:
    """An exclusive advisory lock on a run directory; the kernel drops it if the process dies.
    With `wait` it waits until the holder lets go (a run another process is producing), telling
    `on_wait` once whom it waits for; a signal ends the wait."""

    def __init__(self, run_dir: Path, *, wait: bool = False, on_wait: Callable[[str], None] | None = None):
        run_dir.mkdir(parents=True, exist_ok=True)
        self._fh = open(run_dir / LOCK_NAME, "a+")
        told = (lambda pid: on_wait(f"waiting for pid {pid or 'unknown'}, which is producing {run_dir}")) if on_wait else None
        try:
            taken = acquire(self._fh, math.inf if wait else 0.0, told)
        except BaseException:
            self._fh.close()
            raise
        if not taken:
            holder = holder_of(self._fh) or "unknown"
            self._fh.close()
            raise BusyError(f"{run_dir} is in use by another gaitctl process (pid {holder}); "
                            "wait for it to finish or stop it first")
        self._fh.seek(0)
        self._fh.truncate()
        try:  # the pid only tells others whom they wait for: a full disk must not stop the run here
            os.write(self._fh.fileno(), str(os.getpid()).encode())
        except OSError:
            pass

    def release(self) -> None:
        if not self._fh.closed:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()


class RunLog:
    """Appends records to RUN_DIR/log.jsonl while holding the run lock."""

    def __init__(self, run_dir: Path, lock: RunLock, records: list[dict[str, Any]]):
        self.run_dir = run_dir
        self.path = run_dir / LOG_NAME
        self._lock = lock
        # unbuffered: a write the OS refused leaves nothing behind to be written by a later flush
        self._fh = open(self.path, "ab", buffering=0)
        self._size = self._synced = os.fstat(self._fh.fileno()).st_size  # bytes written; of them fsynced
        self.records = records
        self.recovered: dict[str, Any] | None = None
        self.failure: LogWriteFailed | None = None  # set once a write failed: no append after it

    @classmethod
    def open(cls, run_dir: Path, *, wait: bool = False, on_wait: Callable[[str], None] | None = None,
             lock: RunLock | None = None) -> RunLog:
        """Lock `run_dir` (waiting for another holder with `wait`, as RunLock says; or take over
        `lock`, already held) and open its log, cutting a torn tail into quarantine first.

        A fresh directory gets an empty log. The records read are in `.records`; when a tail
        was cut, `.recovered` holds the fields of the `recovered` event the caller should log.
        Raises DamagedLog, changing nothing, when valid records follow the damage.
        """
        run_dir = Path(run_dir)
        lock = lock or RunLock(run_dir, wait=wait, on_wait=on_wait)
        try:
            path = run_dir / LOG_NAME
            contents = read_intact(run_dir)
            if contents.tail:
                try:  # the copy first: if it cannot be kept, nothing is cut
                    saved = quarantine(run_dir, f"log-tail-at-{contents.good_bytes}", contents.tail)
                except OSError as error:
                    raise StorageError(
                        f"{path} ends in a torn tail ({contents.damage}), which is copied into {run_dir}/{QUARANTINE}/ "
                        f"before it is cut off, and the copy could not be written: {os_error_words(error)}.\n"
                        "  Nothing was cut, written or run: every acknowledged record is still in the log.\n"
                        f"  {first_step(error)}, then resume with:  gaitctl resume {run_dir}", error) from error
                with open(path, "r+b") as fh:
                    fh.truncate(contents.good_bytes)
                    os.fsync(fh.fileno())
            log = cls(run_dir, lock, list(contents.records))
        except BaseException:
            lock.release()
            raise
        if contents.tail:
            log.recovered = {"reason": str(contents.damage), "offset": contents.good_bytes,
                             "bytes": len(contents.tail), "quarantine": str(saved.relative_to(run_dir))}
        return log

    def append(self, type: str, *, durable: bool = True, **fields: Any) -> dict[str, Any]:
        """Write one record; with `durable` it is fsynced (acknowledged) before returning.

        When the OS refuses the write or the fsync (OSError), the log is cut back (see _fail)
        and LogWriteFailed is raised, now and on every later append of this RunLog."""
        if self.failure is not None:
            raise self.failure
        record = {"seq": len(self.records), "t": round(time.time(), 6), "type": type, **fields}
        line = encode_record(record)
        try:
            _write_all(self._fh, line)
        except OSError as error:
            raise self._fail(error, self._size, record) from error
        self._size += len(line)
        if durable:
            try:
                os.fsync(self._fh.fileno())
                if record["seq"] == 0:
                    fsync_dir(self.run_dir)
            except OSError as error:
                # what was written since the last good fsync may never reach the disk: none of it was acknowledged
                raise self._fail(error, self._synced, record) from error
            self._synced = self._size
        self.records.append(record)
        return record

    def _fail(self, error: OSError, size: int, record: dict[str, Any]) -> LogWriteFailed:
        """Cut the log back to `size` bytes (a whole number of acknowledged or written records)
        and refuse every later append."""
        cut_back = True
        try:
            os.ftruncate(self._fh.fileno(), size)
        except OSError:
            cut_back = False  # a torn tail then: the next open cuts it into quarantine
        try:
            os.fsync(self._fh.fileno())
        except OSError:
            pass
        self._size = self._synced = size
        header = self.records[0] if self.records else record
        self.failure = LogWriteFailed(self.path, error, record=record, cut_back=cut_back,
                                      recipe_path=header.get("recipe_path") if header.get("type") == "header" else None)
        return self.failure

    def close(self) -> None:
        try:
            if not self._fh.closed:
                try:
                    if self.failure is None and self._size > self._synced:  # records written without fsync
                        try:
                            os.fsync(self._fh.fileno())
                        except OSError as error:
                            raise self._fail(error, self._synced, self.records[-1]) from error
                        self._synced = self._size
                finally:
                    self._fh.close()
        finally:
            self._lock.release()


def _write_all(fh: Any, data: bytes) -> None:
    """Write all of `data` to the unbuffered file `fh`, however many writes the OS takes."""
    view = memoryview(data)
    while view:
        written = fh.write(view)
        if not written:  # None or 0: the OS took nothing and said nothing
            raise OSError(errno.EIO, "the write made no progress")
        view = view[written:]


def write_whole(path: Path, data: bytes) -> None:
    """Write `path` durably and whole: under a temporary name, fsynced, then renamed, so it is
    never seen empty or short; when the OS refuses any of it, no temporary file is left."""
    temporary = path.with_name(path.name + ".tmp")
    try:
        with open(temporary, "wb", buffering=0) as fh:
            _write_all(fh, data)
            os.fsync(fh.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def quarantine(run_dir: Path, stem: str, data: bytes) -> Path:
    """Keep `data` (bytes taken out of a log) durably under RUN_DIR/quarantine/.

    The copy is written whole and fsynced under a temporary name before it takes its own, so
    a quarantine file is never empty or short; when it cannot be written (OSError, a full
    disk) nothing of it is left behind and the caller must not cut what it was to keep."""
    folder = run_dir / QUARANTINE
    created = not folder.exists()
    folder.mkdir(exist_ok=True)
    saved = folder / f"{stem}-{time.strftime('%Y%m%dT%H%M%S')}.bin"
    try:
        write_whole(saved, data)
    except BaseException:
        if created:
            try:
                folder.rmdir()  # only when empty: the copy, if it got its name, stays
            except OSError:
                pass
        raise
    return saved


def _artifact_path(run_dir: Path, ref: dict[str, Any]) -> Path:
    return Path(run_dir) / ARTIFACTS / (f"{ref['sha256']}.npy" + (".gz" if ref.get("encoding") == "gzip" else ""))


def store_artifact(run_dir: Path, name: str, array: np.ndarray) -> dict[str, Any]:
    """Save `array` content-addressed under artifacts/ (durably) and return its reference.

    Arrays of COMPRESS_FROM bytes or more (recordings) are stored gzip-compressed (`.npy.gz`,
    no timestamp in the header, so equal arrays still give equal files and checksums)."""
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    data = buffer.getvalue()
    compressed = len(data) >= COMPRESS_FROM
    if compressed:
        data = gzip.compress(data, compresslevel=6, mtime=0)
    digest = hashlib.sha256(data).hexdigest()
    ref = {"name": name, "sha256": digest, "shape": list(np.shape(array)), "dtype": str(np.asarray(array).dtype),
           **({"encoding": "gzip"} if compressed else {})}
    folder = run_dir / ARTIFACTS
    folder.mkdir(exist_ok=True)
    path = _artifact_path(run_dir, ref)
    if not path.exists():
        try:
            write_whole(path, data)  # a partial artifact never takes its name: nothing to keep
        except OSError as exc:
            raise StorageError(f"could not store {name!r} in {folder}: {os_error_words(exc)}.\n"
                               "  The trial it belongs to was not recorded, so nothing acknowledged was lost; it is "
                               "run again when the run is resumed.\n"
                               f"  {first_step(exc)}, then resume with:  gaitctl resume {run_dir}", exc) from None
    return ref


def load_artifact(run_dir: Path, ref: dict[str, Any]) -> np.ndarray:
    """The array behind a reference, checked against its checksum."""
    path = _artifact_path(run_dir, ref)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RunStateError(f"artifact {ref['name']!r} ({path}) is missing") from None
    if hashlib.sha256(data).hexdigest() != ref["sha256"]:
        raise RunStateError(f"artifact {ref['name']!r} ({path}) does not match its checksum")
    if ref.get("encoding") == "gzip":
        data = gzip.decompress(data)
    return np.load(io.BytesIO(data), allow_pickle=False)
