"""Telling the operator, wherever they are, what an unattended night needs them to know: a rig
fault, a run that waits for them, the morning summary (sessions) or a campaign's end.

Delivery goes through apprise (the `notify` extra), which speaks email, Matrix, Slack, Telegram,
ntfy, webhooks and many more from one URL each. A notification that cannot be delivered is said
on the console and never stops the session or campaign that sent it.
"""

from __future__ import annotations

import stat
from pathlib import Path
from typing import Any, Callable, Literal

from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError, Problem
from gaitctl.core.extras import Extra, missing
from gaitctl.runs.runner import Progress, RunObserver

APPRISE = Extra("notify", ("apprise",), "apprise")
Event = Literal["fault", "operator", "summary"]
EVENTS: tuple[Event, ...] = ("fault", "operator", "summary")


class NotifySpec(BaseModel):
    """A session's or campaign's `notify:` section."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    urls: list[str] = Field(default_factory=list, description="apprise URLs (mailto://..., matrix://..., "
                                                              "slack://..., ntfy://..., json://host/path)")
    config: str | None = Field(None, description="an apprise configuration file (owner-only: its URLs hold "
                                                 "secrets), read when the session or campaign starts")
    events: list[Event] = Field(default_factory=lambda: list(EVENTS),
                                description="fault (a trial's rig fault), operator (a run paused for the "
                                            "operator), summary (the morning summary, a campaign's end)")


class Notifier:
    """Sends the events `spec.events` names to every service of `spec`; `say` reports delivery failures."""

    def __init__(self, spec: NotifySpec, say: Callable[[str], None]):
        self.apprise, problems = _services(spec)
        if problems:
            raise InputError([Problem(None, message, "notify." + ".".join(map(str, path))) for path, message in problems])
        self.spec, self.say = spec, say

    def send(self, event: Event, title: str, body: str) -> None:
        if event not in self.spec.events:
            return
        try:
            delivered = self.apprise.notify(title=title, body=body)
        except Exception as exc:  # noqa: BLE001 - a broken service must not end the night
            delivered, why = False, f": {type(exc).__name__}: {exc}"
        else:
            why = ""
        if not delivered:
            self.say(f"warning: the {event} notification ({title!r}) could not be delivered to every service{why}")


def notify_problems(spec: NotifySpec) -> list[tuple[tuple, str]]:
    """What is wrong with a notify section, as (field path within it, message): checked when the
    session or campaign file is loaded, so a bad URL is refused before the night, at its line."""
    return _services(spec)[1]


def _services(spec: NotifySpec):
    needed = missing(APPRISE)
    if needed:
        return None, [((), needed)]
    import apprise

    services, problems = apprise.Apprise(), []
    if not spec.urls and spec.config is None:
        problems.append(((), "name the services to notify: urls (apprise URLs) or config (an apprise file)"))
    for index, url in enumerate(spec.urls):
        if not services.add(url):
            problems.append((("urls", index), f"apprise does not understand the URL {url!r}"))
    if spec.config is not None:
        readable = _owner_only(spec.config)
        config = apprise.AppriseConfig()
        if readable is not True:
            problems.append((("config",), readable))
        elif not config.add(str(Path(spec.config).resolve())) or not services.add(config):
            problems.append((("config",), f"apprise cannot read {spec.config}"))
    return services, problems


def _owner_only(path: str) -> str | bool:
    """True, or why the configuration file cannot be used."""
    try:
        mode = Path(path).stat().st_mode
    except OSError as exc:
        return f"cannot read {path}: {exc.strerror}"
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        return f"{path} holds secrets: make it readable only by its owner (chmod 600)"
    return True


class NotifyingObserver(RunObserver):
    """Passes everything to `inner` and notifies a run's rig faults and its pause for the operator."""

    def __init__(self, inner: RunObserver, notifier: Notifier, label: str, paused: bool = True):
        self.inner, self.notifier, self.label = inner, notifier, label
        self.paused = paused  # False where the caller says a paused run's end itself (a campaign)
        self.run_dir = None

    def started(self, run_dir, experiment, state) -> None:
        self.run_dir = run_dir
        self.inner.started(run_dir, experiment, state)

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        self.inner.record(record, progress)
        if record["type"] == "event" and record.get("event") == "fault":
            self.notifier.send("fault", f"gaitctl: rig fault in {self.label}",
                               f"trial {record.get('trial')}: {record.get('reason', '')}")
        elif record["type"] == "end" and record.get("status") == "paused" and self.paused:
            self.notifier.send("operator", f"gaitctl: {self.label} waits for the operator",
                               f"{record.get('reason', '')}\nresume it with: gaitctl resume {self.run_dir}")

    def stop_requested(self) -> None:
        self.inner.stop_requested()

    def warn(self, message: str) -> None:
        self.inner.warn(message)

    def interrupted_display(self):
        return self.inner.interrupted_display()

    def working(self, what: str):
        return self.inner.working(what)

    def log_failed(self, error) -> None:
        self.inner.log_failed(error)
