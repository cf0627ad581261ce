"""What a session will do: its jobs in order, their state, and the time window."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

from gaitctl.core.recipe import Experiment, load_recipe, run_dir_for
from gaitctl.runs.identity import changes_in_brief, run_status
from gaitctl.runs.state import RunState, read_state

from .model import Session, Window

RESUMED = ("unfinished", "changed")  # runs that exist and are not complete; a changed one resumes only forced


@dataclass
class Job:
    position: int  # in the queue
    recipe: str
    seed: int
    repeat: int | None
    run_dir: Path
    experiment: Experiment

    def state(self) -> RunState:
        return read_state(self.run_dir).state

    def status(self) -> str:
        return run_status(self.run_dir, self.experiment)

    def remaining_trials(self) -> int:
        return max(0, self.experiment.recipe.budget.trials - len(self.state().final))

    def label(self) -> str:
        repeat = f", repeat {self.repeat}" if self.repeat else ""
        return f"{self.recipe} (seed {self.seed}{repeat})"


def jobs(session: Session) -> list[Job]:
    """Every run of the queue: unfinished (and changed) runs first, then the rest in queue order."""
    found = []
    for position, (item, experiment) in enumerate(zip(session.spec.queue, session.experiments)):
        for seed in item.seeds or [experiment.recipe.seed]:
            seeded = load_recipe(item.recipe, {**item.set, "seed": seed}) if seed != experiment.recipe.seed else experiment
            base = run_dir_for(seeded.recipe)
            for repeat in range(1, item.repeats + 1):
                run_dir = base / f"repeat-{repeat}" if item.repeats > 1 else base
                found.append(Job(position, item.recipe, seed, repeat if item.repeats > 1 else None, run_dir, seeded))
    return sorted(found, key=lambda job: job.status() not in RESUMED)


def estimate_seconds(job: Job, all_jobs: list[Job]) -> float | None:
    """Time the job's remaining trials should take, from durations logged by this run or,
    failing that, by other runs of the same recipe; None when nothing has been logged."""
    per_trial = job.state().mean_trial_seconds
    if not per_trial:
        others = [j.state().mean_trial_seconds for j in all_jobs if j.recipe == job.recipe and j is not job]
        per_trial = max(others, default=0.0)
    if not per_trial:
        return None
    confirm = job.experiment.recipe.confirm.repeats / job.experiment.recipe.measure.repeats
    return per_trial * (job.remaining_trials() + (confirm if job.state().confirm is None else 0))


def window_bounds(window: Window, now: dt.datetime) -> tuple[dt.datetime | None, dt.datetime | None]:
    """The window this session runs in: its opening (None: now) and closing (None: never)."""
    start, stop = window.start, window.stop
    day = now.date()

    def at(time: dt.time, offset_days: int = 0) -> dt.datetime:
        return dt.datetime.combine(day + dt.timedelta(days=offset_days), time)

    if start and stop:
        if start < stop:
            opening, closing = at(start), at(stop)
            if now >= closing:
                opening, closing = at(start, 1), at(stop, 1)
        elif now < at(stop):  # after midnight, inside the window that opened yesterday
            opening, closing = at(start, -1), at(stop)
        else:
            opening, closing = at(start), at(stop, 1)
        return (opening if now < opening else None), closing
    if start:
        return (at(start) if now < at(start) else None), None
    if stop:
        return None, at(stop) if now < at(stop) else at(stop, 1)
    return None, None


def describe(session: Session, now: dt.datetime, force: bool = False) -> list[str]:
    """The plan as lines, touching nothing: order, what resumes, estimates, whether it fits;
    a run begun with other inputs is refused (and takes no time) unless `force`."""
    opening, closing = window_bounds(session.spec.window, now)
    begin = opening or now
    lines = [f"session {session.spec.name} on rig {session.spec.rig}",
             f"window: starts {'now' if opening is None else f'{opening:%Y-%m-%d %H:%M}'}, "
             f"ends {'never' if closing is None else f'{closing:%Y-%m-%d %H:%M}'}"]
    queue = jobs(session)
    elapsed, unknown = 0.0, False
    for number, job in enumerate(queue, start=1):
        status = job.status()
        if status == "complete":
            lines.append(f"{number}. {job.label()} -> {job.run_dir}: complete, skipped")
            continue
        done = job.experiment.recipe.budget.trials - job.remaining_trials()
        what = f"resume at {done}/{job.experiment.recipe.budget.trials} trials" if status in RESUMED else "new run"
        if status == "changed":
            changed = f"changed since it began ({changes_in_brief(job.state(), job.experiment)})"
            if not force:
                lines.append(f"{number}. {job.label()} -> {job.run_dir}: {changed}: refused without --force")
                continue
            what += f" under --force, {changed}"
        estimate = estimate_seconds(job, queue)
        if estimate is None:
            unknown = True
            shown = "duration unknown (nothing logged yet)"
        else:
            elapsed += estimate
            shown = f"about {_duration(estimate)}"
        lines.append(f"{number}. {job.label()} -> {job.run_dir}: {what}, {shown}")
    total = f"about {_duration(elapsed)}" + (" plus runs of unknown duration" if unknown else "")
    if closing is None:
        fits = "no end of window"
    else:
        room = (closing - begin).total_seconds()
        if elapsed > room:
            fits = f"does not fit in the {_duration(room)} window: runs that do not fit are left resumable"
        elif unknown:  # what has no estimate cannot be said to fit
            fits = f"the runs estimated fit in the {_duration(room)} window; whether the others do is unknown"
        else:
            fits = f"fits in the {_duration(room)} window"
    lines.append(f"total {total}; {fits}")
    return lines


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours} h {minutes:02d} min" if hours else (f"{minutes} min {secs:02d} s" if minutes else f"{secs} s")
