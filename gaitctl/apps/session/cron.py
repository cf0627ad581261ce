"""Sessions in the user's crontab (python-crontab), with next run times (croniter).

Entries carry the comment `gaitctl-session:NAME results=DIR`, which is how `list` and
`uninstall` find them. GAITCTL_CRONTAB names a crontab file to use instead of the user's.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shlex
import shutil
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

from gaitctl.core.errors import EXIT_BUSY, EXIT_INTERRUPTED, EXIT_TERMINATED, GaitctlError, InputError

from .model import Session
from .summary import START

_TAG = "gaitctl-session:"
_ENVIRONMENT = ("PATH", "HOME", "LANG", "GAITCTL_LOCK_DIR", "VIRTUAL_ENV", "PYTHONPATH")  # the gaitctl it imports


def _tab():
    from crontab import CronTab

    tabfile = os.environ.get("GAITCTL_CRONTAB")
    if tabfile:
        Path(tabfile).touch()
        return CronTab(tabfile=tabfile)
    if shutil.which("crontab") is None:
        raise GaitctlError("the crontab command is missing; install cron (Debian: apt-get install cron)")
    return CronTab(user=True)


def command(session: Session) -> str:
    """The crontab command: absolute paths, the environment it needs, output to a log file."""
    workdir = Path.cwd().resolve()
    results = (workdir / session.spec.results).resolve()
    env = " ".join(f"{k}={shlex.quote(os.environ[k])}" for k in _ENVIRONMENT if k in os.environ)
    log = results / f"cron-{session.spec.name}.log"
    return (f"mkdir -p {shlex.quote(str(results))} && cd {shlex.quote(str(workdir))} && env {env} "
            f"{shlex.quote(sys.executable)} -m gaitctl session run {shlex.quote(str(Path(session.source).resolve()))} "
            f">> {shlex.quote(str(log))} 2>&1")


def entry(session: Session, schedule: str) -> str:
    """The line `install` would write (python-crontab escapes the `%` cron reads as a newline)."""
    from crontab import CronTab

    return str(_add(CronTab(tab=""), session, schedule))


def install(session: Session, schedule: str) -> str:
    """Install the session, replacing any entry of the same name (whatever its results folder
    or the directory it was installed from)."""
    tab = _tab()
    for job in _named(tab, session.spec.name):
        tab.remove(job)
    job = _add(tab, session, schedule)
    tab.write()
    return str(job)


def uninstall(name: str) -> int:
    tab = _tab()
    found = _named(tab, name)
    for job in found:
        tab.remove(job)
    tab.write()
    return len(found)


def _add(tab, session: Session, schedule: str):  # noqa: ANN001, ANN202 - python-crontab's types
    _check_schedule(schedule)
    job = tab.new(command=command(session), comment=_comment(session))
    job.setall(schedule)
    return job


def _named(tab, name: str) -> list:  # noqa: ANN001 - python-crontab's CronTab
    return [job for job in tab if job.comment.startswith(f"{_TAG}{name} ")]


@dataclass(frozen=True)
class Installed:
    name: str
    schedule: str
    next_run: dt.datetime
    last_outcome: str


def installed(now: dt.datetime | None = None) -> list[Installed]:
    from croniter import croniter

    now = now or dt.datetime.now()
    out = []
    for job in _tab():
        if not job.comment.startswith(_TAG):
            continue
        name, _, results = job.comment[len(_TAG):].partition(" results=")
        results = results.replace("\\%", "%")
        schedule = str(job.slices)
        out.append(Installed(name, schedule, croniter(schedule, now).get_next(dt.datetime), _last_outcome(name, results)))
    return out


_ENDINGS = {EXIT_BUSY: "rig busy", EXIT_INTERRUPTED: "interrupted", EXIT_TERMINATED: "terminated"}


def _read(path: Path) -> dict | None:
    """A session's JSON file, or None when it cannot be read (cut short by a kill, edited)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _last_outcome(name: str, results: str) -> str:
    start = _latest(results, name, START)
    if start is not None:
        begun = _read(start)
        if begun is None or not {"started", "pid"} <= begun.keys():
            return f"unreadable: {start} (remove it, or run the session again)"
        ended = start.with_name("summary.json")
        summary = _read(ended) if ended.exists() else None
        if ended.exists() and summary is None:
            return f"unreadable: {ended} (a session killed while writing it, or an edit)"
        # its summary, if it has one, names the same start; else the session is running or was killed
        if summary is None or summary.get("started") != begun["started"]:
            if _alive(begun):
                return f"running since {begun['started']} (pid {begun['pid']})"
            return f"started {begun['started']}, did not finish (no summary: the process was killed or crashed)"
    summary = _latest(results, name, "summary.json")
    if summary is None:
        return "never run"
    data = _read(summary)
    if data is None or not {"exit_code", "needs_attention", "ended"} <= data.keys():
        return f"unreadable: {summary} (a session killed while writing it, or an edit)"
    verdict = _ENDINGS.get(data["exit_code"], "needs attention" if data["needs_attention"] else "ok")
    return f"{verdict} ({data['ended']}, exit {data['exit_code']})"


def _latest(results: str, name: str, file: str) -> Path | None:
    found = sorted(Path(results).glob(f"*/{name}/{file}"), key=lambda p: p.stat().st_mtime)
    return found[-1] if found else None


def _alive(begun: dict) -> bool:
    """Whether the session's process still runs: only known on the host that started it."""
    if begun.get("host") != socket.gethostname() or not isinstance(begun.get("pid"), int):
        return False
    try:
        os.kill(begun["pid"], 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _comment(session: Session) -> str:
    # cron reads the whole line, comment included, and sends what follows a bare % to stdin
    results = str((Path.cwd() / session.spec.results).resolve()).replace("%", "\\%")
    return f"{_TAG}{session.spec.name} results={results}"


def _check_schedule(schedule: str) -> None:
    from croniter import croniter

    # five fields, as crontab takes them: croniter also takes a sixth (seconds), which crontab does not
    if len(schedule.split()) != 5 or not croniter.is_valid(schedule):
        raise InputError(f"--cron {schedule!r} is not a cron schedule; e.g. \"0 22 * * *\" for 22:00 every day")
