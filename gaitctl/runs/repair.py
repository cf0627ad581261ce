"""`gaitctl repair`: make a damaged log readable again while keeping every valid record.

A record in the middle of a log can be damaged (a flipped bit on the disk, a copy gone wrong)
with acknowledged records after it. Opening such a log refuses it (runlog.read_intact);
repairing it keeps every CRC-valid record in sequence, byte for byte, and puts a `damaged`
event in place of each record that was lost, so the sequence numbers still count every
record the run wrote and the later records keep their own. Lines that are damaged, torn or
out of sequence go to quarantine/, with the whole log as it was and a note of what was done.
The header holds the recipe and its hash, so a damaged header cannot be repaired here.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core.errors import RunStateError, StorageError, first_step, os_error_words

from .log import LOG_NAME, QUARANTINE, RunLock, encode_record, fsync_dir, quarantine, split_lines, try_decode


@dataclass
class Repair:
    """What a repair keeps and takes out; `lines` is the repaired log, line by line."""

    lines: list[bytes] = field(default_factory=list)
    kept: int = 0
    removed: list[dict[str, Any]] = field(default_factory=list)  # {offset, bytes, reason}
    lost: list[int] = field(default_factory=list)  # seqs with no valid record: a `damaged` event each

    @property
    def needed(self) -> bool:
        return bool(self.removed or self.lost)

    def summary(self, run_dir: Path) -> list[str]:
        if not self.needed:
            return [f"{run_dir}/{LOG_NAME}: no damage; {self.kept} records, nothing to repair"]
        out = [f"{run_dir}/{LOG_NAME}: {self.kept} valid records kept"]
        for item in self.removed:
            out.append(f"  byte {item['offset']}: {item['bytes']} bytes taken out ({item['reason']})")
        if self.lost:
            out.append(f"  records lost (a `damaged` event stands in for each): seq {_ranges(self.lost)}")
        return out


def plan(data: bytes) -> Repair:
    """The repair of a log's bytes; refuses when the header is not the first valid record."""
    repair, region, last_t = Repair(), [], None
    for offset, line, complete in split_lines(data):
        record, reason = try_decode(line, complete)
        seq = record.get("seq") if record is not None else None
        if record is not None and not (isinstance(seq, int) and seq >= len(repair.lines)):
            record, reason = None, f"seq {seq!r} again or out of order after seq {len(repair.lines) - 1}"
        if record is None:
            repair.removed.append({"offset": offset, "bytes": len(line) + complete, "reason": reason})
            region.append(offset)
            continue
        if not repair.lines and (record.get("type") != "header" or seq != 0):
            raise _damaged_header(repair)
        while len(repair.lines) < seq:  # records lost in the damaged region before this one
            lost = len(repair.lines)
            repair.lost.append(lost)
            repair.lines.append(encode_record({"seq": lost, "t": last_t, "type": "event", "event": "damaged",
                                               "offset": region[0] if region else offset}))
        region = []
        repair.lines.append(line + b"\n")
        repair.kept += 1
        last_t = record["t"]
    if repair.removed and not repair.lines:
        raise _damaged_header(repair)
    return repair


def _damaged_header(repair: Repair) -> RunStateError:
    reason = repair.removed[0]["reason"] if repair.removed else "the first record is not a header"
    return RunStateError(f"the header (record 0, byte 0) is damaged: {reason}. It holds the recipe and its hash, "
                         "which the other records cannot rebuild, so nothing was changed; restore the log's first "
                         "line from a copy of the run")


def repair(run_dir: Path, *, dry_run: bool = False) -> Repair:
    """Repair RUN_DIR's log under its run lock (or only say what would be done)."""
    run_dir = Path(run_dir)
    path = run_dir / LOG_NAME
    if not path.is_file():
        raise RunStateError(f"{run_dir}: no {LOG_NAME} here")
    lock = RunLock(run_dir)
    try:
        data = path.read_bytes()
        result = plan(data)
        if dry_run or not result.needed:
            return result
        try:  # the log is replaced last, in one rename: until then it is as it was
            stamp = time.strftime("%Y%m%dT%H%M%S")
            before = quarantine(run_dir, "log-before-repair", data)
            for item in result.removed:
                quarantine(run_dir, f"log-damaged-at-{item['offset']}",
                           data[item["offset"]:item["offset"] + item["bytes"]])
            note = {"repaired": stamp, "kept": result.kept, "removed": result.removed, "lost_seqs": result.lost,
                    "original": str(before.relative_to(run_dir))}
            (run_dir / QUARANTINE / f"repair-{stamp}.json").write_text(json.dumps(note, indent=2) + "\n")
            result.lines.append(encode_record({"seq": len(result.lines), "t": round(time.time(), 6), "type": "event",
                                               "event": "repaired", "kept": result.kept,
                                               "removed": len(result.removed), "lost_seqs": result.lost,
                                               "quarantine": str(before.relative_to(run_dir))}))
            _replace(path, b"".join(result.lines))
        except OSError as error:
            done = "The log was not changed" if path.read_bytes() == data else "The log was repaired but not synced"
            raise StorageError(f"could not repair {path}: {os_error_words(error)}.\n  {done}. "
                               f"{first_step(error)}, then repair again:  gaitctl repair {run_dir}",
                               error) from error
        return result
    finally:
        lock.release()


def _replace(path: Path, data: bytes) -> None:
    temporary = path.with_suffix(".repair")
    try:
        with open(temporary, "wb") as fh:
            fh.write(data)
            os.fsync(fh.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def _ranges(values: list[int]) -> str:
    parts, start = [], None
    for i, v in enumerate(values):
        if start is None:
            start = v
        if i + 1 == len(values) or values[i + 1] != v + 1:
            parts.append(str(start) if start == v else f"{start}-{v}")
            start = None
    return ", ".join(parts)
