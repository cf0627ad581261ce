"""`gaitctl repair`: make a damaged log readable again while keeping every valid record.

A record in the middle of a log can be damaged (a flipped bit on the disk, a copy gone wrong)
with acknowledged records after it. Opening such a log refuses it (runs.log.read_intact);
repairing it keeps every CRC-valid record in sequence, byte for byte, and puts a `damaged`
event in place of each record that was lost, so the sequence numbers still count every
record the run wrote and the later records keep their own. Lines that are damaged, torn or
out of sequence go to quarantine/, with the whole log as it was and a note of what was done.
The header holds the recipe and its hash, so a damaged header cannot be repaired here.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core.errors import RunStateError, StorageError, first_step, header_advice, os_error_words

from .log import (
    LOG_NAME,
    QUARANTINE,
    AttemptCheck,
    RunLock,
    check_format,
    encode_record,
    quarantine,
    shape_problem,
    split_lines,
    try_decode,
    write_whole,
)


@dataclass
class Repair:
    """What a repair keeps and takes out; `lines` is the repaired log, line by line."""

    lines: list[bytes] = field(default_factory=list)
    kept: int = 0
    removed: list[dict[str, Any]] = field(default_factory=list)  # {offset, bytes, reason}
    lost: list[int] = field(default_factory=list)  # seqs with no valid record: a `damaged` event each
    moved: list[int] = field(default_factory=list)  # seqs of valid records put back in their place

    @property
    def needed(self) -> bool:
        return bool(self.removed or self.lost or self.moved)

    def summary(self, run_dir: Path) -> list[str]:
        if not self.needed:
            return [f"{run_dir}/{LOG_NAME}: no damage; {self.kept} records, nothing to repair"]
        out = [f"{run_dir}/{LOG_NAME}: {self.kept} valid records kept"]
        for item in self.removed:
            out.append(f"  byte {item['offset']}: {item['bytes']} bytes taken out ({item['reason']})")
        if self.moved:
            out.append(f"  records out of order put back in their place: seq {ranges(self.moved)}")
        if self.lost:
            out.append(f"  records lost (a `damaged` event stands in for each): seq {ranges(self.lost)}")
        return out


@dataclass
class _Line:
    offset: int
    line: bytes
    record: dict[str, Any]


def plan(data: bytes, where: str = LOG_NAME) -> Repair:
    """The repair of a log's bytes: every CRC-valid record in its place by seq, a `damaged`
    event for each seq with none. Refuses a damaged header, a log of a newer format and a seq
    written twice with different contents (which of them is the run's cannot be told)."""
    repair = Repair()
    valid = _valid_lines(data, repair, where)
    if not valid and not repair.removed:  # an empty log: nothing to repair
        return repair
    header = valid.get(0)
    if header is not None and header.record.get("type") == "header":
        check_format(header.record, where)  # a newer format's header is refused as such, before its shape
    if header is None or header.record.get("type") != "header" or shape_problem(header.record):
        if header is not None and header.record.get("type") == "header":
            repair.removed.insert(0, {"offset": 0, "bytes": len(header.line) + 1, "reason": shape_problem(header.record)})
        raise _damaged_header(repair, where)
    check_format(header.record, where)
    _refuse_implausible(valid, where)
    attempts, furthest, after, last_t = AttemptCheck(), -1, 0, None
    for seq in range(max(valid) + 1):
        found = valid.get(seq)
        problem = (shape_problem(found.record) or attempts.problem(found.record)) if found else ""
        if found and problem:
            repair.removed.append({"offset": found.offset, "bytes": len(found.line) + 1, "reason": problem})
        if found and not problem:
            repair.moved += [seq] if found.offset < furthest else []
            furthest = max(furthest, found.offset)
            repair.lines.append(found.line + b"\n")
            repair.kept += 1
            last_t = found.record["t"]
            attempts.add(found.record)
        else:  # the damaged region begins where the record before it in seq ends
            damaged = {"seq": seq, "t": last_t, "type": "event", "event": "damaged",
                       "offset": found.offset if found else after}
            repair.lost.append(seq)
            repair.lines.append(encode_record(damaged))
            attempts.add(damaged)
        after = found.offset + len(found.line) + 1 if found else after
    return repair


def _refuse_implausible(valid: dict[int, _Line], where: str) -> None:
    """A seq that would leave more records lost than kept is an edit, not damage: a `damaged`
    event for each would swamp the log, so nothing is changed."""
    last = valid[max(valid)]
    lost = last.record["seq"] + 1 - len(valid)
    if lost > len(valid):
        raise RunStateError(f"{where}: the record at byte {last.offset} has seq {last.record['seq']}, which would "
                            f"leave {lost} records lost beside the {len(valid)} kept; nothing was changed. "
                            "Correct or take out that line by hand, then repair again")


def _valid_lines(data: bytes, repair: Repair, where: str) -> dict[int, _Line]:
    """The CRC-valid records by seq; every other line, and exact copies, noted as removed."""
    valid: dict[int, _Line] = {}
    for offset, line, complete in split_lines(data):
        record, reason = try_decode(line, complete)
        seq = record.get("seq") if record is not None else None
        if record is not None and (not isinstance(seq, int) or isinstance(seq, bool) or seq < 0):
            record, reason = None, f"seq {seq!r} is not a sequence number"
        if record is not None and seq in valid:
            if valid[seq].line != line:
                raise RunStateError(f"{where}: seq {seq} is written twice with different contents (bytes "
                                    f"{valid[seq].offset} and {offset}), so which one the run wrote cannot be told; "
                                    "nothing was changed. Take the wrong one out by hand, then repair again")
            record, reason = None, f"a copy of seq {seq} (byte {valid[seq].offset})"
        if record is None:
            repair.removed.append({"offset": offset, "bytes": len(line) + complete, "reason": reason})
        else:
            valid[seq] = _Line(offset, line, record)
    return valid


def _damaged_header(repair: Repair, where: str) -> RunStateError:
    reason = repair.removed[0]["reason"] if repair.removed else "the first record is not a header"
    return RunStateError(f"{where}: the header (record 0, byte 0) is damaged: {reason}.\n"
                         + header_advice(Path(where).parent))


def repair(run_dir: Path, *, dry_run: bool = False) -> Repair:
    """Repair RUN_DIR's log under its run lock (or only say what would be done)."""
    run_dir = Path(run_dir)
    path = run_dir / LOG_NAME
    if not path.is_file():
        raise RunStateError(f"{run_dir}: no {LOG_NAME} here")
    lock = RunLock(run_dir)
    try:
        data = path.read_bytes()
        result = plan(data, str(path))
        if dry_run or not result.needed:
            return result
        try:  # the log is replaced last, in one rename: until then it is as it was
            stamp = time.strftime("%Y%m%dT%H%M%S")
            before = quarantine(run_dir, "log-before-repair", data)
            for item in result.removed:
                quarantine(run_dir, f"log-damaged-at-{item['offset']}",
                           data[item["offset"]:item["offset"] + item["bytes"]])
            note = {"repaired": stamp, "kept": result.kept, "removed": result.removed, "lost_seqs": result.lost,
                    "moved_seqs": result.moved, "original": str(before.relative_to(run_dir))}
            (run_dir / QUARANTINE / f"repair-{stamp}.json").write_text(json.dumps(note, indent=2) + "\n")
            result.lines.append(encode_record({"seq": len(result.lines), "t": round(time.time(), 6), "type": "event",
                                               "event": "repaired", "kept": result.kept,
                                               "removed": len(result.removed), "lost_seqs": result.lost,
                                               "moved_seqs": result.moved,
                                               "quarantine": str(before.relative_to(run_dir))}))
            write_whole(path, b"".join(result.lines))
        except OSError as error:
            done = "The log was not changed" if path.read_bytes() == data else "The log was repaired but not synced"
            raise StorageError(f"could not repair {path}: {os_error_words(error)}.\n  {done}. "
                               f"{first_step(error)}, then repair again:  gaitctl repair {run_dir}",
                               error) from error
        return result
    finally:
        lock.release()


def ranges(values: list[int]) -> str:
    parts, start = [], None
    for i, v in enumerate(values):
        if start is None:
            start = v
        if i + 1 == len(values) or values[i + 1] != v + 1:
            parts.append(str(start) if start == v else f"{start}-{v}")
            start = None
    return ", ".join(parts)
