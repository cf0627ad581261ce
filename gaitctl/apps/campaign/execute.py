"""Running a campaign's runs: each one the way `gaitctl run RECIPE --resume` runs it, in a process
of its own (a local pool) or on a Dask cluster; runs on real hardware one at a time, here.

Workers write their run directories themselves, so the cluster's workers must see the same
file system as the client (a shared disk); nothing but a short outcome comes back.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
import threading
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from gaitctl.core.errors import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, GaitctlError, InputError
from gaitctl.runs.identity import run_status
from gaitctl.runs.online import is_online, recent_text

from ..notify import Notifier, NotifyingObserver
from .expand import MANIFEST, Campaign, PlannedRun, exclusive
from .model import ClusterSpec


@dataclass(frozen=True)
class Task:
    """What a worker needs to run one run: plain, picklable values, and the client's working
    directory, against which the recipe's relative paths (robot.profile, a prior's run) resolve."""

    recipe: str
    overrides: dict[str, Any]
    origins: dict[str, str]
    run_dir: str
    cwd: str
    force: bool = False  # resume a run begun with other inputs (logged), as `gaitctl run --force` does

    @classmethod
    def of(cls, planned: PlannedRun, force: bool = False) -> Task:
        return cls(planned.recipe, planned.overrides, planned.origins, str(planned.run_dir.resolve()), os.getcwd(),
                   force)


@dataclass(frozen=True)
class Outcome:
    run_dir: str
    status: str
    reason: str
    exit_code: int
    best: float | None = None
    standing: str = ""  # how the run ended up, for its line: "best 1.23", or an online learner's recent mean


_stopping = {"worker": False, "asked": False}  # in a pool worker: Ctrl-C or SIGTERM came, so no further run starts here
STOPPED = (EXIT_INTERRUPTED, EXIT_TERMINATED)  # a run's exit codes that stop the campaign


class Stop(Exception):
    """The campaign stops for a signal: Ctrl-C (130) or SIGTERM (143)."""

    def __init__(self, exit_code: int):
        super().__init__(exit_code)
        self.exit_code = exit_code


def run_task(task: Task, observer: Any = None) -> Outcome:
    """One run, as `gaitctl run RECIPE --set ... --output RUN_DIR --resume [--force]` runs it:
    resumed if a killed campaign left it unfinished, said to be complete if it is."""
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.runner import RunObserver, run

    if _stopping["asked"]:
        return Outcome(task.run_dir, "not started", "interrupted before it started", EXIT_INTERRUPTED)
    if os.getcwd() != task.cwd:  # a Dask worker started elsewhere (one task per worker process: see _check_threads)
        os.chdir(task.cwd)
    try:
        experiment = load_recipe(task.recipe, task.overrides, task.origins)
        result = run(experiment, Path(task.run_dir), resume=True, force=task.force, observer=observer or RunObserver(),
                     holder=f"gaitctl campaign run {task.run_dir}")
    except GaitctlError as exc:  # the run's own trouble is its outcome, not the campaign's end
        return Outcome(task.run_dir, "error", str(exc), exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - likewise: the other runs go on, and this one is listed
        return Outcome(task.run_dir, "error", f"internal error: {type(exc).__name__}: {exc}", EXIT_FAILURE)
    if _stopping["worker"] and result.exit_code in STOPPED:
        _stopping["asked"] = True
    best = result.best["score"] if result.best else None
    if is_online(experiment.optimiser.kind):  # its best trial is one lucky step (online.py)
        standing = recent_text(result.recent)
    else:
        standing = f"best {best:.4g}" if best is not None else ""
    return Outcome(task.run_dir, result.status, result.reason, result.exit_code, best, standing)


def _worker_init() -> None:
    """A pool worker: Ctrl-C reaches the run it is running (which stops after its trial), and
    between runs only keeps the next from starting, never breaks the worker; it dies with the campaign (a SIGKILL of the campaign kills its
    runs, never leaves them running without it). Its BLAS keeps the thread count a run started
    by `gaitctl run` has: a different count sums in another order, and a fitted GP's last digits,
    then its proposals, would differ from a serial run's."""
    _stopping["worker"] = True
    for signum in (signal.SIGINT, signal.SIGTERM):  # the SIGTERM the campaign forwards (see _on_pool)
        signal.signal(signum, lambda signum, frame: _stopping.update(asked=True))
    if sys.platform == "linux":
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def write_manifest(campaign: Campaign) -> None:
    """ROOT/campaign.json: each run's labels (problem, optimiser, seed, budget, optimum), for the report."""
    campaign.root.mkdir(parents=True, exist_ok=True)
    data = {"campaign": campaign.spec.name, "source": campaign.source,
            "runs": [{"run": str(r.run_dir.relative_to(campaign.root)), **r.labels()} for r in campaign.runs]}
    temporary = campaign.root / f".{MANIFEST}.{os.getpid()}"
    temporary.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(temporary, campaign.root / MANIFEST)


def read_manifest(root: Path) -> dict[str, Any] | None:
    path = Path(root) / MANIFEST
    return json.loads(path.read_text()) if path.is_file() else None


def run_campaign(campaign: Campaign, *, workers: int | None = None, scheduler: str | None = None,
                 force: bool = False, say: Callable[[str], None] = lambda line: None) -> int:
    """Run every run that is not complete; the exit code: 0 when all are complete. A run begun
    with other inputs (`run_status` "changed") is refused, as its resume is, unless `force`.
    With `notify:`, the operator hears of the rig faults of the runs made here, of runs that
    wait for them, and of how the campaign ended."""
    notifier = Notifier(campaign.spec.notify, say) if campaign.spec.notify is not None else None
    outcomes: list[Outcome] = []
    code = _run_campaign(campaign, workers, scheduler, force, say, outcomes, notifier)
    if notifier is not None:
        notifier.send("summary", *_ending(campaign, outcomes, code))
    return code


def _ending(campaign: Campaign, outcomes: list[Outcome], code: int) -> tuple[str, str]:
    """A campaign's end in a title and a body: how many runs ended how, and those that did not complete."""
    counts = Counter(o.status for o in outcomes)
    tally = ", ".join(f"{n} {status}" for status, n in sorted(counts.items())) or "nothing to run"
    verdict = "all complete" if code == EXIT_OK else "needs attention"
    lines = [f"campaign {campaign.spec.name} in {campaign.root}: {tally} (exit {code})"]
    lines += [f"{o.run_dir}: {o.status} ({o.reason})" for o in outcomes if o.status != "completed"]
    return f"gaitctl: campaign {campaign.spec.name}: {verdict}", "\n".join(lines)


def _run_campaign(campaign: Campaign, workers: int | None, scheduler: str | None, force: bool,
                  say: Callable[[str], None], outcomes: list[Outcome], notifier: Notifier | None) -> int:
    statuses = [run_status(r.run_dir, r.experiment) for r in campaign.runs]
    todo = [r for r, status in zip(campaign.runs, statuses) if status != "complete"]
    changed, skipped = statuses.count("changed"), statuses.count("complete")
    refused = f" ({changed} changed since they began: refused without --force)" if changed and not force else ""
    say(f"campaign {campaign.spec.name}: {len(campaign.runs)} runs in {campaign.root}, {skipped} complete, "
        f"{len(todo)} to run{refused}")
    tasks = [(Task.of(r, force), exclusive(r.experiment)) for r in todo]
    alone = [task for task, on_rig in tasks if on_rig]
    fanned = [task for task, on_rig in tasks if not on_rig]
    queue = campaign.spec.cluster if fanned else None
    # a missing extra, an unreachable scheduler or a bad interface is said before anything is written
    client, cluster = (_dask_client(scheduler), None) if scheduler else \
        _queue_client(queue, len(fanned), campaign, say) if queue else (None, None)
    try:
        write_manifest(campaign)
        _prerequisites(todo, say)
    except BaseException:
        _close(client, cluster)
        raise
    shown = {task.run_dir: str(r.run_dir) for (task, _), r in zip(tasks, todo)}  # as the user named it
    report = _reporter(len(todo), outcomes, say, shown, notifier)
    here = threading.current_thread() is threading.main_thread()  # only there can a handler be set
    previous = signal.signal(signal.SIGTERM, _terminate) if here else None  # a run here sets its own, then this again
    try:
        if client is not None:
            _on_dask(client, fanned, alone, report, notifier)
        elif (workers or os.cpu_count() or 1) > 1 and len(fanned) > 1:
            _on_pool(workers or os.cpu_count() or 1, fanned, alone, report, notifier)
        else:
            _run_here(fanned + alone, report, notifier)
    except KeyboardInterrupt:
        say("interrupted: the runs in progress stopped after their trial; run the campaign again to resume")
        return EXIT_INTERRUPTED
    except Stop as stop:
        said = "stopped after their trial" if stop.exit_code == EXIT_INTERRUPTED else "aborted their trial"
        say(f"{'interrupted' if stop.exit_code == EXIT_INTERRUPTED else 'terminated (SIGTERM)'}: the runs in "
            f"progress {said} and wrote their end; run the campaign again to resume")
        return stop.exit_code
    finally:
        if here:
            signal.signal(signal.SIGTERM, previous)
        _close(client, cluster)
    for code in STOPPED:
        if any(o.exit_code == code for o in outcomes):
            return code
    if any(o.status == "failed" for o in outcomes):
        say("a worker died; run the campaign again to resume the runs it had")
    return EXIT_OK if all(o.status == "completed" for o in outcomes) else EXIT_FAILURE


def _terminate(signum, frame) -> None:  # noqa: ANN001 - signal API
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the clean-up that follows is not cut short
    raise Stop(EXIT_TERMINATED)


def _reporter(total: int, outcomes: list[Outcome], say: Callable[[str], None],
              shown: dict[str, str], notifier: Notifier | None = None) -> Callable[[Outcome], None]:
    def report(outcome: Outcome) -> None:
        outcomes.append(outcome)
        standing = f", {outcome.standing}" if outcome.standing else ""
        said = "" if outcome.status == "completed" else f" ({outcome.reason})"
        run_dir = shown.get(outcome.run_dir, outcome.run_dir)
        say(f"[{len(outcomes)}/{total}] {run_dir}: {outcome.status}{standing}{said}")
        if notifier is not None and outcome.status == "paused":  # a run in a worker: its end is all there is
            notifier.send("operator", f"gaitctl: {run_dir} waits for the operator",
                          f"{outcome.reason}\nresume it with: gaitctl resume {run_dir}")
    return report


def _prerequisites(todo: list[PlannedRun], say: Callable[[str], None]) -> None:
    """Runs that runs read (a prior's source) are produced first, here, once each: two workers
    must never race to produce the same one."""
    from gaitctl.runs.runner import RunObserver, run_prerequisites

    for planned in todo:
        if planned.experiment.prerequisites():  # those already complete are skipped
            run_prerequisites(planned.experiment, RunObserver, announce=say)


def _run_here(tasks: list[Task], report: Callable[[Outcome], None], notifier: Notifier | None = None) -> None:
    """Runs in this process, one at a time (the serial executor, and runs on a real rig); a
    run that stopped for Ctrl-C or SIGTERM stops the campaign with the signal's exit code.
    Their rig faults reach the operator as they happen (`notify:`)."""
    from gaitctl.runs.runner import RunObserver

    for task in tasks:
        watch = NotifyingObserver(RunObserver(), notifier, task.run_dir, paused=False) if notifier else None
        outcome = run_task(task, watch)
        report(outcome)
        if outcome.exit_code in STOPPED:
            raise Stop(outcome.exit_code)


def _on_pool(workers: int, fanned: list[Task], alone: list[Task], report, notifier: Notifier | None) -> None:
    # spawn, not fork: a worker starts from a clean interpreter whatever threads the client has
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(fanned)), mp_context=context,
                             initializer=_worker_init) as pool:
        tasks = {pool.submit(run_task, task): task for task in fanned}
        futures = set(tasks)
        try:
            _run_here(alone, report, notifier)  # the rig's runs, here, while the pool works through the rest
            while futures:
                done, futures = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    report(_result(future, tasks[future]))
        except KeyboardInterrupt:  # the workers' runs stop after their trial; none starts after them
            for future in futures:
                future.cancel()
            raise
        except Stop as stop:
            for future in futures:
                future.cancel()
            if stop.exit_code == EXIT_TERMINATED:  # each worker's run aborts its trial and writes its end
                for process in list(pool._processes.values()):  # the pool names no public way to its workers
                    if process.is_alive():
                        os.kill(process.pid, signal.SIGTERM)
            for future in wait([f for f in futures if not f.cancelled()]).done:
                report(_result(future, tasks[future]))
            raise


def _result(future: Future, task: Task) -> Outcome:
    """A run's outcome; a worker that died (killed, out of memory) fails its runs, not the campaign."""
    try:
        return future.result()
    except BrokenProcessPool as exc:
        return Outcome(task.run_dir, "failed", f"worker died: {exc}", EXIT_FAILURE)


def _dask_client(address: str):
    try:
        import distributed
    except ImportError:
        raise InputError(f"--scheduler {address}: running on a Dask cluster needs Dask: "
                         "pip install 'gaitctl[dask]'") from None
    try:
        client = distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise GaitctlError(f"--scheduler {address}: cannot reach the Dask scheduler ({exc})") from None
    try:
        _check_threads(client, address)
    except InputError:
        client.close()
        raise
    return client


def job_options(queue: ClusterSpec, name: str) -> dict[str, Any]:
    """dask-jobqueue's options for the queue's jobs: `cores` worker processes of one thread each
    (one run at a time per process, see _check_threads); unset fields left to its configuration."""
    options = {"cores": queue.cores, "processes": queue.cores, "memory": queue.memory, "job_name": f"gaitctl-{name}",
               "job_extra_directives": list(queue.job_extra), "job_script_prologue": list(queue.prologue)}
    options.update({key: value for key in ("queue", "account", "walltime", "interface")
                    if (value := getattr(queue, key)) is not None})
    return options


def _cluster_class(queue: ClusterSpec):
    import dask_jobqueue

    return {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[queue.kind]


def job_script(queue: ClusterSpec, name: str) -> str:
    """The job script each job runs, as dask-jobqueue writes it (`cluster.job_script()`), with the
    scheduler's address left out: it is known once the scheduler starts."""
    job = _cluster_class(queue).job_cls("tcp://SCHEDULER:PORT", name="WORKER", **job_options(queue, name))
    return job.job_script()


def _queue_client(queue: ClusterSpec, runs: int, campaign: Campaign, say: Callable[[str], None]):
    """A scheduler here and jobs on the queue whose workers connect to it: (client, cluster)."""
    import distributed

    needed = -(-runs // queue.cores)  # every run at once
    jobs = min(queue.jobs or needed, needed)
    try:
        cluster = _cluster_class(queue)(**job_options(queue, campaign.spec.name))
    except (ValueError, RuntimeError) as exc:  # its scheduler cannot start here
        cause = exc.__cause__ if isinstance(exc.__cause__, ValueError) else exc
        error = InputError if isinstance(cause, ValueError) else GaitctlError  # ValueError: an interface this host lacks
        raise error(f"{campaign.source}: cluster: {cause}") from None
    say(f"submitting {jobs} {queue.kind} job{'s' if jobs > 1 else ''} of {queue.cores} core"
        f"{'s' if queue.cores > 1 else ''} to {queue.queue or 'the default queue'}; runs start as jobs do "
        f"(scheduler {cluster.scheduler_address})")
    try:
        cluster.scale(jobs=jobs)
        client = distributed.Client(cluster)
    except Exception:
        cluster.close()
        raise
    return client, cluster


def _close(client, cluster) -> None:
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()  # cancels every job it submitted (scancel, qdel)


def _check_threads(client, address: str) -> None:
    """Each worker runs one task at a time: a run sets its process's BLAS thread count
    (threadpoolctl, process-wide) and working directory, which two tasks at once would share."""
    threads = {w.get("name", key): w["nthreads"] for key, w in client.scheduler_info()["workers"].items()}
    many = {name: n for name, n in threads.items() if n != 1}
    if many:
        raise InputError(f"--scheduler {address}: workers {sorted(map(str, many))} run {sorted(set(many.values()))} "
                         "threads each; start them with one (dask worker ... --nthreads 1) so runs measure what "
                         "serial runs measure")


def _on_dask(client, fanned: list[Task], alone: list[Task], report, notifier: Notifier | None) -> None:
    from distributed import as_completed

    # Ctrl-C here releases the futures: the cluster starts no more of them (runs going on finish)
    futures = {client.submit(run_task, task, pure=False): task for task in fanned}
    _run_here(alone, report, notifier)
    for future in as_completed(futures):
        try:
            report(future.result())
        except Exception as exc:  # noqa: BLE001 - a worker died under it (a job's walltime, a node lost)
            report(Outcome(futures[future].run_dir, "failed", f"worker died: {type(exc).__name__}: {exc}",
                           EXIT_FAILURE))
