"""SIGTERM at random moments of a run, timed by the log's progress: whatever record it lands
in, the log, the runner's state and the end record agree, and no attempt is left open."""

import os
import random
import signal
import threading
import time

from conftest import BASIC

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.state import RunState


def sigterm_after(path, size, delay):
    """From another thread: SIGTERM this process once the log at `path` holds `size` bytes
    beyond its header (so the run's loop, with its signal handlers, is under way), `delay` s later."""
    def watch():
        while not path.exists() or b"\n" not in path.read_bytes():
            time.sleep(0.0002)
        header = path.read_bytes().index(b"\n") + 1
        while path.stat().st_size < header + size:
            time.sleep(0.0002)
        time.sleep(delay)
        os.kill(os.getpid(), signal.SIGTERM)
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_sigterm_landing_anywhere_in_the_loop_keeps_log_state_and_end_record_in_agreement(tmp_path, write):
    # a zero-cost robot: most of a trial's time is spent writing and fsyncing its records
    experiment = load_recipe(write(BASIC.replace("trials: 12", "trials: 3000")))
    chooser = random.Random(1415)
    previous = signal.signal(signal.SIGTERM, lambda *_: None)  # the runner installs its own while it runs
    try:
        for k in range(25):
            path = tmp_path / f"run-{k}" / LOG_NAME
            thread = sigterm_after(path, chooser.randint(1, 8000), chooser.uniform(0, 0.003))
            result = run(experiment, path.parent)
            thread.join(timeout=30)
            assert (result.status, result.exit_code) == ("aborted", 143)
            contents = read_log(path)
            assert contents.damage is None
            *records, end = contents.records
            assert end["type"] == "end" and end["status"] == "aborted"
            state = RunState.from_records(records)
            assert end["finished"] == len(state.final), f"run {k}: the end record misses a trial"
            assert state.open_starts == [], f"run {k}: a trial_start was left open"
            best = state.best
            assert end["best"] == ({"trial": best["trial"], "params": best["params"], "score": best["score"]}
                                   if best else None)
    finally:
        signal.signal(signal.SIGTERM, previous)
