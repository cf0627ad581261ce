"""The run log: an append-only JSONL file that is the single source of truth of a run.

Each line is one strict-JSON record with a sequence number `seq`, a wall-clock time `t` and
a CRC32 of the rest of the record. A record is acknowledged once written, flushed and
fsynced. Reading stops at the first line that is torn, unparsable, fails its CRC or breaks
the sequence: everything before it is the exact prefix of acknowledged records. Opening a
log for writing cuts such a tail off (after copying it to quarantine/) under the run lock.
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import BusyError, RunStateError

LOG_NAME = "log.jsonl"
LOCK_NAME = ".lock"
ARTIFACTS = "artifacts"
QUARANTINE = "quarantine"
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
class LogContents:
    records: list[dict[str, Any]]
    good_bytes: int
    tail: bytes
    problem: str | None


def read_log(path: Path) -> LogContents:
    """Parse a log without modifying it; safe on a log that another process is writing."""
    data = path.read_bytes() if path.exists() else b""
    records: list[dict[str, Any]] = []
    position, problem = 0, None
    while position < len(data):
        end = data.find(b"\n", position)
        if end < 0:
            problem = f"torn record at byte {position}"
            break
        try:
            record = decode_record(data[position:end])
        except (ValueError, UnicodeDecodeError) as exc:
            problem = f"damaged record at byte {position} ({exc})"
            break
        if record.get("seq") != len(records):
            problem = f"record at byte {position} has seq {record.get('seq')}, expected {len(records)}"
            break
        records.append(record)
        position = end + 1
    return LogContents(records, position, data[position:], problem)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class RunLock:
    """An exclusive advisory lock on a run directory; the kernel drops it if the process dies."""

    def __init__(self, run_dir: Path):
        run_dir.mkdir(parents=True, exist_ok=True)
        self._fh = open(run_dir / LOCK_NAME, "a+")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._fh.seek(0)
            holder = self._fh.read().strip() or "unknown"
            self._fh.close()
            raise BusyError(f"{run_dir} is in use by another gaitctl process (pid {holder}); "
                            "wait for it to finish or stop it first") from None
        self._fh.seek(0)
        self._fh.truncate()
        self._fh.write(str(os.getpid()))
        self._fh.flush()

    def release(self) -> None:
        if not self._fh.closed:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()


class RunLog:
    """Appends records to RUN_DIR/log.jsonl while holding the run lock."""

    def __init__(self, run_dir: Path, lock: RunLock, records: list[dict[str, Any]]):
        self.run_dir = run_dir
        self._lock = lock
        self._fh = open(run_dir / LOG_NAME, "ab")
        self.records = records
        self.recovered: dict[str, Any] | None = None

    @classmethod
    def open(cls, run_dir: Path) -> RunLog:
        """Lock `run_dir` and open its log, cutting any damaged tail into quarantine first.

        A fresh directory gets an empty log. The records read are in `.records`; when a tail
        was cut, `.recovered` holds the fields of the `recovered` event the caller should log.
        """
        run_dir = Path(run_dir)
        lock = RunLock(run_dir)
        try:
            path = run_dir / LOG_NAME
            contents = read_log(path)
            if contents.tail:
                saved = cls._quarantine(run_dir, contents)
                with open(path, "r+b") as fh:
                    fh.truncate(contents.good_bytes)
                    os.fsync(fh.fileno())
            log = cls(run_dir, lock, list(contents.records))
        except BaseException:
            lock.release()
            raise
        if contents.tail:
            log.recovered = {"reason": contents.problem, "bytes": len(contents.tail),
                             "quarantine": str(saved.relative_to(run_dir))}
        return log

    @staticmethod
    def _quarantine(run_dir: Path, contents: LogContents) -> Path:
        folder = run_dir / QUARANTINE
        folder.mkdir(exist_ok=True)
        saved = folder / f"log-tail-at-{contents.good_bytes}-{time.strftime('%Y%m%dT%H%M%S')}.bin"
        with open(saved, "wb") as fh:
            fh.write(contents.tail)
            os.fsync(fh.fileno())
        _fsync_dir(folder)
        return saved

    def append(self, type: str, *, durable: bool = True, **fields: Any) -> dict[str, Any]:
        """Write one record; with `durable` it is fsynced (acknowledged) before returning."""
        record = {"seq": len(self.records), "t": round(time.time(), 6), "type": type, **fields}
        line = encode_record(record)
        self._fh.write(line)
        self._fh.flush()
        if durable:
            os.fsync(self._fh.fileno())
            if record["seq"] == 0:
                _fsync_dir(self.run_dir)
        self.records.append(record)
        return record

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
        self._lock.release()


def store_artifact(run_dir: Path, name: str, array: np.ndarray) -> dict[str, Any]:
    """Save `array` content-addressed under artifacts/ (durably) and return its reference."""
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    data = buffer.getvalue()
    digest = hashlib.sha256(data).hexdigest()
    folder = run_dir / ARTIFACTS
    folder.mkdir(exist_ok=True)
    path = folder / f"{digest}.npy"
    if not path.exists():
        temporary = path.with_suffix(".tmp")
        with open(temporary, "wb") as fh:
            fh.write(data)
            os.fsync(fh.fileno())
        os.replace(temporary, path)
        _fsync_dir(folder)
    return {"name": name, "sha256": digest, "shape": list(np.shape(array)), "dtype": str(np.asarray(array).dtype)}


def load_artifact(run_dir: Path, ref: dict[str, Any]) -> np.ndarray:
    """The array behind a reference, checked against its checksum."""
    path = Path(run_dir) / ARTIFACTS / f"{ref['sha256']}.npy"
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RunStateError(f"artifact {ref['name']!r} ({path}) is missing") from None
    if hashlib.sha256(data).hexdigest() != ref["sha256"]:
        raise RunStateError(f"artifact {ref['name']!r} ({path}) does not match its checksum")
    return np.load(io.BytesIO(data), allow_pickle=False)
